"""The experiment config: schema, loading, overrides and resolution.

Units are explicit in key names: ``_hz``, ``_um``, ``_s``, ``_v``, ``_pct``.
"""

from __future__ import annotations

from pathlib import Path

from ilcrun.config.names import Name, default_name
from ilcrun.config.schema import Context, Field, ListOf, Optional, Section, Tagged
from ilcrun.config.yamlsrc import parse_yaml, read_yaml
from ilcrun.errors import ConfigError


def controller_schema() -> Tagged:
    """The ``controller`` section: one variant per registered learning law."""
    from ilcrun.config.schema import LazyVariants
    from ilcrun.controllers import available_laws, law_class

    # Only the law a config names is imported to validate it; the JSON Schema imports all.
    laws = LazyVariants({name: (lambda n=name: law_class(n).CONFIG) for name in available_laws()})
    return Tagged("law", laws, doc="the learning law and its parameters")


#: The most learning iterations of one run.
MAX_ITERATIONS = 100_000
#: The largest seed: the run file stores it as a signed 64-bit integer.
MAX_SEED = 2**63 - 1


def experiment_schema() -> Section:
    from ilcrun.config.drive import DRIVE_SCHEMA
    from ilcrun.trajectories import TRAJECTORY_SCHEMA

    schedule_item = Section({
        "iteration": Field("int", doc="first iteration (0 = initial) from which this reference applies", min=0,
                           max=MAX_ITERATIONS),
        "delay_s": Field("float", 0.0, "delay of the reference in s (first value held), shorter than its record",
                         min=0, max=1e6),
        "scale": Field("float", 1.0, "scale of the reference about its offset (the result must stay within the "
                       "rig's stroke)", min=-1e3, max=1e3),
        "trajectory": Field("any", None, "a new trajectory (same keys as 'trajectory'); default: the base one",
                            nullable=True),
    }, doc="a change of the reference from a given iteration on (Feng 2017 Fig. 11)")
    return Section({
        "name": Name(default=None, doc="experiment name (default: the config file name)", nullable=True),
        "description": Field("str", "", "free text"),
        "seed": Field("int", 0, "seed of every random stream (noise of iteration i from (seed, i)); a 64-bit "
                      "signed integer >= 0, as the run file stores it", min=0, max=MAX_SEED),
        "rig": Field("str", doc="rig profile: a built-in name (see 'ilcrun drivers') or a path to a YAML profile"),
        "trajectory": Optional(TRAJECTORY_SCHEMA),
        "drive": Optional(DRIVE_SCHEMA),
        "schedule": ListOf(schedule_item, doc="reference changes between iterations"),
        "iterations": Field("int", 50, "learning iterations after the initial one", min=0, max=MAX_ITERATIONS),
        "controller": controller_schema(),
        "convergence": Section({
            "noise_floor_factor": Field("float", 2.0, "converged when RMS <= this multiple of the rig's noise floor",
                                        nullable=True, min=0, exclusive_min=True, max=1e6),
            "rms_pct_below": Field("float", None, "or when RMS <= this % of stroke", nullable=True,
                                   min=0, exclusive_min=True, max=1e6),
            "patience": Field("int", 3, "consecutive iterations the rule must hold", min=1, max=MAX_ITERATIONS + 1),
            "stop": Field("bool", False, "stop the run as soon as it has converged"),
        }, doc="convergence rule: status 'converged' when it holds at the end (or at an early stop)"),
        "watchdog": Section({
            "rise_over_best": Field("float", 3.0, "diverged when RMS > this multiple of the lowest RMS so far",
                                    nullable=True, min=1, exclusive_min=True, max=1e12),
            "rise_over_initial": Field("float", 2.0, "diverged when RMS > this multiple of the initial RMS",
                                       nullable=True, min=1, exclusive_min=True, max=1e12),
            "saturation_share": Field("float", 0.2, "diverged when more than this share of samples is clipped "
                                      "or saturated", nullable=True, min=0, max=1),
            "grace_iterations": Field("int", 2, "iterations after the initial one before the rise rules apply",
                                      min=0, max=MAX_ITERATIONS),
            "abort_on_clip": Field("bool", False, "diverged as soon as any command sample is clipped to the "
                                   "rig's limits (limits.command_v, limits.slew_v_per_s)"),
        }, doc="stops a diverging run with status 'diverged'; non-finite values always stop it"),
    }, doc="an ilcrun experiment")


def _set_path(raw: dict, lines: dict, dotted: str, value_text: str):
    if "=" in dotted and value_text is None:
        dotted, value_text = dotted.split("=", 1)
    keys = [k for k in dotted.strip().split(".") if k]
    if not keys:
        raise ConfigError(f"--set needs key.path=value, got '{dotted}'")
    try:
        value, _ = parse_yaml(value_text, "--set")
    except ConfigError:
        value = value_text
    label = f"--set {dotted}={value_text}"
    label = label if label.isprintable() else repr(label)
    node = raw
    path = ()
    for k in keys[:-1]:
        path += (k,)
        if not isinstance(node.get(k), dict):
            if k not in node:
                lines.setdefault(path, label)   # a section the option made: an error in it points here
            node[k] = {}
        node = node[k]
    node[keys[-1]] = value
    lines[tuple(keys)] = label


def resolve(raw, lines: dict | None = None, source: str = "<config>", overrides=(), *,
            rig_text: str | None = None) -> dict:
    """Validate a raw config mapping (with overrides "key.path=value") and fill every default.

    Nothing runs: the rig profile is only read and validated. With ``rig_text``
    (a run file's stored profile) that text is validated instead of looking the
    rig up by name, and ``cfg["_rig_path"]`` is None.
    """
    lines = dict(lines or {})
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError("an experiment config must be a mapping of keys", where=source)
    raw = _deep_copy(raw)
    for ov in overrides:
        if "=" not in ov:
            raise ConfigError(f"--set needs key.path=value, got '{ov}'")
        k, v = ov.split("=", 1)
        _set_path(raw, lines, k, v)
    ctx = Context(lines, source)
    # Every mistake at once: the schema's, the rig profile's and the cross-key checks' (those run
    # on a config whose keys all passed, as they read several of them).
    with ctx.collecting():
        cfg = None
        with ctx.attempt():
            cfg = experiment_schema().validate(raw, (), ctx)
        rig_path = None
        if isinstance(raw.get("rig"), str) or rig_text is not None:
            with ctx.attempt():
                rig_path = _check_rig(raw.get("rig"), ctx, source, rig_text)
        if cfg is not None:
            _cross_checks(cfg, ctx)
    # where every key came from, for errors found later (building the law: see config_location)
    cfg["_lines"], cfg["_source"] = lines, source
    if cfg["name"] is None:
        cfg["name"] = default_name(Path(source).stem, ctx) if source and not source.startswith("<") else "experiment"
    cfg["_rig_path"] = rig_path
    return cfg


def _cross_checks(cfg: dict, ctx: Context) -> None:
    """The checks that read several keys of a config whose keys are each valid."""
    # What the iterations track: a position trajectory or a drive-frequency schedule.
    if (cfg["trajectory"] is None) == (cfg["drive"] is None):
        ctx.report(ctx.error((), "give exactly one of 'trajectory' (a position reference) and 'drive' "
                             "(a drive-frequency schedule of a commutated actuator)"))
    if cfg["drive"] is not None:
        from ilcrun.config.drive import drive_profiles

        with ctx.attempt():
            drive_profiles(cfg["drive"], ctx)
        if cfg["schedule"]:
            ctx.report(ctx.error(("schedule",), "reference changes apply to a 'trajectory'; a 'drive' section "
                                 "schedules its own frequencies"))
    # Schedule entries: validate their trajectories, keep them ordered.
    from ilcrun.trajectories import TRAJECTORY_SCHEMA

    for i, item in enumerate(cfg["schedule"]):
        if item["trajectory"] is not None:
            with ctx.attempt():
                item["trajectory"] = TRAJECTORY_SCHEMA.validate(item["trajectory"], ("schedule", i, "trajectory"),
                                                                ctx)
    its = [s["iteration"] for s in cfg["schedule"]]
    if its != sorted(its) or len(set(its)) != len(its):
        ctx.report(ctx.error(("schedule",), "entries must have increasing, distinct 'iteration' values"))


def _check_rig(rig_ref: str, ctx: Context, source: str, rig_text: str | None):
    """Validate the rig profile a config names (or the run file's stored ``rig_text``); return its path
    (None for a stored one)."""
    from ilcrun.drivers.profile import load_profile, profile_from_text

    if rig_text is not None:
        profile_from_text(rig_text, f"{source}:rig")
        return None
    try:
        rp = Path(rig_ref)
        if rp.suffix and not rp.is_absolute() and source and not source.startswith("<"):
            cand = Path(source).parent / rp
            if cand.exists():
                rig_ref = str(cand)
    except (OSError, ValueError):
        pass
    load_profile(rig_ref, where=ctx.where(("rig",)), key="rig")
    return rig_ref


def config_location(cfg: dict, key: tuple) -> str | None:
    """``file:line`` of ``key`` (or of the nearest section around it) in the file a resolved
    config came from; None for a config built in code."""
    where = Context(cfg.get("_lines"), cfg.get("_source") or "<config>").where(tuple(key))
    return None if where.startswith("<") else where


def _deep_copy(x):
    if isinstance(x, dict):
        return {k: _deep_copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_deep_copy(v) for v in x]
    return x


def load_config(path_or_name, overrides=()) -> dict:
    """Read, validate and resolve an experiment config file (or a built-in experiment name)."""
    path = find_config(path_or_name)
    raw, lines, source = read_yaml(path)
    return resolve(raw, lines, source, overrides)


def builtin_configs() -> dict:
    """Name -> path of the ready experiments shipped with ilcrun."""
    d = Path(__file__).resolve().parents[1] / "experiments"
    if not d.is_dir():
        d = Path(__file__).resolve().parents[2] / "configs"
    return {p.stem: p for p in sorted(d.glob("*.yaml"))} if d.is_dir() else {}


def path_exists(p: Path) -> bool:
    """``p.exists()``, with a name the system cannot look up (too long, a NUL character) refused
    as bad input instead of raising OSError or ValueError."""
    if "\0" in str(p):                # pathlib says "does not exist", open() raises ValueError
        raise ConfigError(f"{str(p)!r} is not a file name (it holds a NUL character)")
    try:
        return p.exists()
    except OSError as exc:
        raise ConfigError(f"cannot look up {str(p)!r}: {exc.strerror or exc}") from None


def find_named(path_or_name, builtins: dict, what: str) -> Path:
    """A path as given (it exists or has a suffix), else the shipped file of that name."""
    p = Path(path_or_name)
    if path_exists(p) or p.suffix:
        return p
    if str(path_or_name) in builtins:
        return builtins[str(path_or_name)]
    raise ConfigError(f"no {what} '{path_or_name}' (ready ones: {', '.join(builtins) or 'none'})")


def find_config(path_or_name) -> Path:
    return find_named(path_or_name, builtin_configs(), "config file")


def json_schema() -> dict:
    s = experiment_schema().json_schema()
    s["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    s["title"] = "ilcrun experiment config"
    return s


def catalog() -> dict:
    """What ``ilcrun drivers`` lists: registered drivers, built-in rig profiles, ready experiments.

    Returns
    -------
    dict
        ``drivers``: name -> "module:attr" (:func:`ilcrun.drivers.available_drivers`);
        ``rigs``: profile name -> its ``driver``, ``fs_hz`` and ``description``;
        ``experiments``: name -> path of the ready config.
    """
    from ilcrun.drivers import available_drivers
    from ilcrun.drivers.profile import builtin_profiles, load_profile

    rigs = {}
    for name in builtin_profiles():
        prof, _ = load_profile(name)
        rigs[name] = {"driver": prof["driver"], "fs_hz": prof["fs_hz"], "description": prof["description"]}
    return {"drivers": available_drivers(), "rigs": rigs,
            "experiments": {k: str(v) for k, v in builtin_configs().items()}}


def catalog_text(cat: dict) -> str:
    """:func:`catalog` as ``ilcrun drivers`` prints it: one line per driver, rig profile and experiment."""
    lines = ["drivers (entry-point group ilcrun.drivers):"]
    lines += [f"  {k:14s} {v}" for k, v in cat["drivers"].items()]
    lines.append("rig profiles:")
    lines += [f"  {k:24s} {v['driver']:5s} {v['fs_hz']:8g} Hz  {v['description']}" for k, v in cat["rigs"].items()]
    lines.append("ready experiments:")
    lines += [f"  {k}" for k in cat["experiments"]]
    return "\n".join(lines)
