"""Sweep specs: a base experiment config plus axes over its keys.

A spec (YAML)::

    name: scilc-gain-robustness
    base: ../lee2008-scilc-bsn.yaml     # a config file (relative to this spec) or an inline mapping
    set: {iterations: 30}               # fixed overrides for every point
    grid:                               # Cartesian product, first key varies slowest
      controller.filter.half_width: {start: 3, stop: 6, step: 1}
    zip:                                # paired lists of equal length: one axis
      controller.learning_gain: [-3, -4, -5]
      controller.feedback_gain: [-3, -4, -5]
    seeds: [0, 1, 2]                    # an axis over 'seed' (fastest)
    check:                              # assertions for --check (see ilcrun.sweep.checks)
      - status == converged

Errors name the key path and file:line, like experiment configs; each point's
resolved config is validated and its errors name the point's parameters.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ilcrun.config.names import Name, default_name
from ilcrun.config.schema import REQUIRED, Context, Field, ListOf, Section, Tagged, _show
from ilcrun.config.yamlsrc import read_yaml
from ilcrun.errors import ConfigError

MAX_POINTS = 100000


class Axis:
    """Values of one axis: a non-empty list, or a range ``{start, stop, step}`` / ``{start, stop, num}``.

    ``stop`` is included when the steps land on it.
    """

    doc = "a list of values, or a range {start, stop, step} or {start, stop, num} (stop included)"
    default = REQUIRED
    RANGE = Section({
        "start": Field("float", doc="first value"),
        "stop": Field("float", doc="last value (included when the steps land on it)"),
        "step": Field("float", None, "distance between values (sign follows stop - start)", nullable=True),
        "num": Field("int", None, "number of evenly spaced values (like numpy.linspace)", nullable=True, min=1,
                     max=MAX_POINTS),
    })

    def validate(self, v, path, ctx):
        if isinstance(v, list):
            if not v:
                raise ctx.error(path, "an axis needs at least one value")
            return list(v)
        if not isinstance(v, dict):
            raise ctx.error(path, f"expected a list of values or a range mapping, got {_show(v)}")
        r = self.RANGE.validate(v, path, ctx)
        ints = all(isinstance(v.get(k), int) and not isinstance(v.get(k), bool)
                   for k in ("start", "stop", "step") if v.get(k) is not None) and r["num"] is None
        start, stop = r["start"], r["stop"]
        if (r["step"] is None) == (r["num"] is None):
            raise ctx.error(path, "a range needs exactly one of 'step' or 'num'")
        if r["num"] is not None:
            n = r["num"]
            vals = [start] if n == 1 else [start + (stop - start) * k / (n - 1) for k in range(n)]
        else:
            step = r["step"]
            if step == 0:
                raise ctx.error(path + ("step",), "step must not be 0")
            if stop != start and (stop - start) * step < 0:
                raise ctx.error(path + ("step",), f"step {step:g} goes away from stop {stop:g}")
            n = int(math.floor((stop - start) / step + 1e-9)) + 1
            if n > MAX_POINTS:
                raise ctx.error(path, f"the range has {n} values (at most {MAX_POINTS})")
            vals = [start + k * step for k in range(n)]
        vals = [float(f"{x:.12g}") for x in vals]
        if ints:
            vals = [int(round(x)) for x in vals]
        return vals

    def json_schema(self):
        return {"description": self.doc, "oneOf": [{"type": "array", "minItems": 1}, self.RANGE.json_schema()]}


@dataclass
class MapOf:
    """A mapping of config key paths (``controller.learning_gain``) to nodes of one kind."""

    item: object
    doc: str = ""
    default: object = field(default_factory=dict)

    def validate(self, v, path, ctx):
        if v is None:
            return {}
        if not isinstance(v, dict):
            raise ctx.error(path, f"expected a mapping of config keys, got {_show(v)}")
        return {k: self.item.validate(x, path + (k,), ctx) for k, x in v.items()}

    def json_schema(self):
        s = {"type": "object", "additionalProperties": self.item.json_schema(), "default": {}}
        if self.doc:
            s["description"] = self.doc
        return s


SWEEP_SCHEMA = Section({
    "name": Name(default=None, doc="sweep name (default: the spec file name)", nullable=True),
    "description": Field("str", "", "free text"),
    "base": Field("any", doc="the base experiment: a config file (relative to the spec), a ready experiment's "
                             "name, or an inline config mapping"),
    "set": MapOf(Field("any"), doc="fixed overrides applied to every point: key.path: value"),
    "grid": MapOf(Axis(), doc="axes combined as a Cartesian product (the first key varies slowest)"),
    "zip": MapOf(Axis(), doc="paired axes of equal length, varied together as one axis"),
    "seeds": Field("any", None, "seeds as an axis over 'seed' (a list or a range); varies fastest", nullable=True),
    "check": ListOf(Field("str"), doc="assertions checked by --check, e.g. 'final_rms_pct < 0.3'"),
    "executor": Field("str", "local", "where points run: local processes or an existing Dask scheduler",
                      choices=("local", "dask")),
    "jobs": Field("int", 1, "points run at the same time (local executor)", min=1, max=1024),
    "dask_address": Field("str", None, "scheduler address for executor: dask, e.g. tcp://10.0.0.5:8786",
                          nullable=True),
    "parallel_hardware": Field("bool", False, "allow more than one job when the rig's driver drives hardware (is not simulated) "
                                              "(only when every job drives a device of its own)"),
}, doc="an ilcrun sweep: one run per point")


@dataclass
class Sweep:
    """A validated sweep spec (:func:`load_sweep`)."""

    name: str
    description: str
    source: str
    base_raw: dict
    base_lines: dict
    base_source: str
    fixed: dict                  # key path (tuple) -> value
    axes: list                   # [[(key path tuple, [values]), ...], ...]: one entry per axis, zip axes grouped
    checks: list                 # [ilcrun.sweep.checks.Check]
    executor: str = "local"
    jobs: int = 1
    dask_address: str | None = None
    parallel_hardware: bool = False
    lines: dict = field(default_factory=dict)   # config key path -> spec file:line of the value
    spec: dict = field(default_factory=dict)


@dataclass
class Point:
    """One run of a sweep: its parameters, its resolved config and the hash that identifies it."""

    index: int
    params: dict                 # "key.path" -> value, in axis order
    name: str                    # readable, filesystem-safe
    config: dict                 # resolved
    hash: str                    # sha256 of the resolved config and rig profile
    rig_text: str = ""

    @property
    def filename(self) -> str:
        return f"{self.name}-{self.hash[:10]}.h5"


def _dotted(key: str) -> tuple:
    return tuple(k for k in str(key).split("."))


def _no_key(ctx, where_path, done, k, known):
    guess = difflib.get_close_matches(k, list(known), n=1, cutoff=0.6)
    hint = f" (did you mean '{guess[0]}'?)" if guess else f" (known keys: {', '.join(sorted(known))})"
    inside = f" in '{'.'.join(done)}'" if done else ""
    return ctx.error(where_path, f"no config key '{k}'{inside}{hint}")


def _check_key_path(keys: tuple, node, ctx: Context, where_path: tuple):
    """The config schema must have this key path (in some variant); errors point at the spec key."""
    done = ()
    for k in keys:
        if isinstance(node, Tagged):
            names = {node.tag: Field("str")}
            for sec in node.variants.values():
                names.update(sec.fields)
            if k not in names:
                raise _no_key(ctx, where_path, done, k, names)
            node = names[k]
        elif isinstance(node, Section):
            if k not in node.fields:
                raise _no_key(ctx, where_path, done, k, node.fields)
            node = node.fields[k]
        elif isinstance(node, ListOf):
            if not k.isdigit():
                raise ctx.error(where_path, f"'{'.'.join(done)}' is a list: expected an index, got '{k}'")
            node = node.item
        elif isinstance(node, Field):
            if node.type == "any":
                return
            raise ctx.error(where_path, f"'{'.'.join(done)}' is a value, it has no key '{k}'")
        done += (k,)


def load_sweep(path) -> Sweep:
    """Read and validate a sweep spec file (or a ready sweep's name); returns a :class:`Sweep`."""
    from ilcrun.config.experiment import experiment_schema

    path = find_sweep(path)
    raw, lines, source = read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError("a sweep spec must be a mapping of keys", where=source)
    ctx = Context(lines, source)
    spec = SWEEP_SCHEMA.validate(raw, (), ctx)
    schema = experiment_schema()

    # The base config.
    base = spec["base"]
    if isinstance(base, str):
        from ilcrun.config.experiment import find_config, path_exists

        cand = Path(source).parent / base
        try:
            bpath = cand if path_exists(cand) else find_config(base)
            braw, blines, bsource = read_yaml(bpath)
        except ConfigError as exc:
            raise ConfigError(f"base: {exc.message}", where=ctx.where(("base",))) from None
        if not isinstance(braw, dict):
            raise ctx.error(("base",), f"{bpath} is not a mapping of config keys")
    elif isinstance(base, dict):
        braw = base
        blines = {p[1:]: w for p, w in lines.items() if p[:1] == ("base",)}
        bsource = source
    else:
        raise ctx.error(("base",), f"expected a config file name or an inline config mapping, got {_show(base)}")

    # Axes and fixed keys: each key must name a config key.
    seen: dict = {}
    cfg_lines: dict = {}

    def claim(section, key):
        keys = _dotted(key)
        _check_key_path(keys, schema, ctx, (section, key))
        if keys in seen:
            raise ctx.error((section, key), f"'{key}' is already set by '{seen[keys]}'")
        seen[keys] = f"{section}.{key}"
        return keys

    fixed = {}
    for key, value in spec["set"].items():
        keys = claim("set", key)
        fixed[keys] = value
        cfg_lines[keys] = ctx.where(("set", key))
    axes = []
    for key, values in spec["grid"].items():
        keys = claim("grid", key)
        axes.append([(keys, values)])
        cfg_lines[keys] = ctx.where(("grid", key))
    if spec["zip"]:
        group = []
        n0 = None
        for key, values in spec["zip"].items():
            keys = claim("zip", key)
            if n0 is None:
                n0 = (key, len(values))
            elif len(values) != n0[1]:
                raise ctx.error(("zip", key), f"has {len(values)} values but '{n0[0]}' has {n0[1]}; "
                                              "zipped axes need the same length")
            group.append((keys, values))
            cfg_lines[keys] = ctx.where(("zip", key))
        axes.append(group)
    if spec["seeds"] is not None:
        seeds = Axis().validate(spec["seeds"], ("seeds",), ctx)
        keys = claim("seeds", "seed") if ("seed",) not in seen else None
        if keys is None:
            raise ctx.error(("seeds",), f"'seed' is already set by '{seen[('seed',)]}'")
        for i, s in enumerate(seeds):
            Field("int", min=0).validate(s, ("seeds", i), ctx)
        axes.append([(("seed",), seeds)])
        cfg_lines[("seed",)] = ctx.where(("seeds",))
    n = 1
    for group in axes:
        n *= len(group[0][1])
    if n > MAX_POINTS:
        raise ctx.error((), f"the sweep has {n} points (at most {MAX_POINTS})")

    from ilcrun.sweep.checks import parse_check

    checks = [parse_check(text, ctx.where(("check", i)), f"check[{i}]") for i, text in enumerate(spec["check"])]
    if spec["executor"] == "dask" and not spec["dask_address"]:
        raise ctx.error(("dask_address",), "executor: dask needs dask_address (e.g. tcp://host:8786)")
    return Sweep(name=spec["name"] or default_name(Path(source).stem, ctx), description=spec["description"], source=source,
                 base_raw=braw, base_lines=blines, base_source=bsource, fixed=fixed, axes=axes, checks=checks,
                 executor=spec["executor"], jobs=spec["jobs"], dask_address=spec["dask_address"],
                 parallel_hardware=spec["parallel_hardware"], lines=cfg_lines, spec=spec)


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "+".join(_fmt(x) for x in v)
    return str(v)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_") or "_"


def point_name(params: dict) -> str:
    """A readable, filesystem-safe name from the parameters: ``learning_gain=-3_feedback_gain=-3``."""
    if not params:
        return "base"
    last = [k.split(".")[-1] for k in params]
    short = [s if last.count(s) == 1 else k for s, k in zip(last, params)]
    return "_".join(f"{_safe(s)}={_safe(_fmt(v))}" for s, v in zip(short, params.values()))[:200]


def _set(raw: dict, keys: tuple, value):
    node = raw
    for depth, k in enumerate(keys):
        if isinstance(node, list) and not (k.isdigit() and int(k) < len(node)):
            # the base config holds a list where the key path needs a mapping (or a shorter list)
            raise ConfigError(f"{'.'.join(keys[:depth])}: expected a mapping or a longer list to set "
                              f"'{'.'.join(keys)}', got {len(node)} list entries")
        if depth == len(keys) - 1:
            break
        nxt = node[int(k)] if isinstance(node, list) else node.get(k)
        if not isinstance(nxt, (dict, list)):
            nxt = {}
            node[int(k) if isinstance(node, list) else k] = nxt
        node = nxt
    if isinstance(node, list):
        node[int(keys[-1])] = value
    else:
        node[keys[-1]] = value


def config_hash(config_text: str, rig_text: str) -> str:
    return hashlib.sha256((config_text + "\0" + rig_text).encode()).hexdigest()


def expand(sweep: Sweep) -> list:
    """All points of a sweep, each with its validated, resolved config (errors name the point)."""
    import copy

    from ilcrun.config.experiment import resolve
    from ilcrun.drivers.profile import load_profile
    from ilcrun.runner import config_text

    groups = [list(zip(*[[(keys, v) for v in values] for keys, values in group])) for group in sweep.axes]
    points = []
    names: dict = {}
    rigs: dict = {}
    for index, combo in enumerate(itertools.product(*groups)):
        raw = copy.deepcopy(sweep.base_raw)
        lines = dict(sweep.base_lines)
        try:
            for keys, value in sweep.fixed.items():
                _set(raw, keys, copy.deepcopy(value))
        except ConfigError as exc:
            raise ConfigError(f"base: {exc.message}", where=sweep.base_source) from None
        params = {}
        for entry in combo:
            for keys, value in entry:
                try:
                    _set(raw, keys, copy.deepcopy(value))
                except ConfigError as exc:
                    raise ConfigError(f"base: {exc.message}", where=sweep.base_source) from None
                params[".".join(keys)] = value
        for keys, where in sweep.lines.items():
            lines = {p: w for p, w in lines.items() if p[:len(keys)] != keys}
            lines[keys] = where
        name = point_name(params)
        shown = ", ".join(f"{k}={_fmt(v)}" for k, v in params.items()) or "the base config"
        try:
            cfg = resolve(raw, lines, sweep.base_source)
            if cfg["_rig_path"] not in rigs:
                rigs[cfg["_rig_path"]] = load_profile(cfg["_rig_path"])[1]
            rig_text = rigs[cfg["_rig_path"]]
        except ConfigError as exc:
            # an inline base is part of the spec: name its keys from the spec's top level
            msg = f"base.{exc.message}" if isinstance(sweep.spec.get("base"), dict) else exc.message
            raise ConfigError(f"sweep point {index} ({shown}): {msg}", where=exc.where) from None
        if name in names:
            name = f"{name}_{index}"
        names[name] = index
        points.append(Point(index, params, name, cfg, config_hash(config_text(cfg), rig_text), rig_text))
    return points


def builtin_sweeps() -> dict:
    """Name -> path of the ready sweeps shipped with ilcrun."""
    here = Path(__file__).resolve()
    for d in (here.parents[1] / "experiments" / "sweeps", here.parents[2] / "configs" / "sweeps"):
        if d.is_dir():
            return {p.stem: p for p in sorted(d.glob("*.yaml"))}
    return {}


def find_sweep(path_or_name) -> Path:
    from ilcrun.config.experiment import find_named

    return find_named(path_or_name, builtin_sweeps(), "sweep spec")


def json_schema() -> dict:
    s = SWEEP_SCHEMA.json_schema()
    s["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    s["title"] = "ilcrun sweep spec"
    return s
