"""Rig profiles: YAML descriptions of real setups, validated like configs.

Built-in profiles live in the repository's ``drivers/`` folder (installed as the
``ilcrun.rigs`` package data); a profile may also be given as a path.
"""

from __future__ import annotations

import copy
from pathlib import Path

from ilcrun.config.names import Name
from ilcrun.config.schema import Context, Field, Section, Tagged
from ilcrun.config.yamlsrc import parse_yaml, read_text, read_yaml
from ilcrun.errors import ConfigError

_CONVERTER = lambda doc: Section({  # noqa: E731
    "bits": Field("int", doc=f"{doc} resolution in bits", min=4, max=32),
    "range_v": Field("floats", doc=f"{doc} input/output range [low, high] in V", length=2),
}, doc=doc)

HYSTERESIS_SCHEMA = Tagged("kind", {
    "none": Section({}),
    "bouc_wen": Section({
        "alpha": Field("float", doc="Bouc-Wen alpha (hysteresis gain, dimensionless)"),
        "beta": Field("float", doc="Bouc-Wen beta (1/V), |beta| <= 1000", min=-1000, max=1000),
        "gamma": Field("float", doc="Bouc-Wen gamma (1/V), |gamma| <= 1000", min=-1000, max=1000),
    }, doc="rate-independent Bouc-Wen hysteresis on the amplifier voltage: "
           "h(n) = h(n-1) + alpha dv - beta |dv| h(n-1) - gamma dv |h(n-1)|, plant input v - h "
           "(a sample with (beta + |gamma|) |dv| > 1 is split into sub-steps)"),
    "prandtl_ishlinskii": Section({
        "radii_v": Field("floats", doc="play-operator radii r_i in V (amplifier voltage), each > 0"),
        "weights": Field("floats", doc="play-operator weights w_i, each >= 0, one per radius, sum < 1"),
    }, doc="rate-independent Prandtl-Ishlinskii hysteresis on the amplifier voltage: plant input "
           "w0 v + sum_i w_i p_i(n), p_i(n) = min(max(p_i(n-1), v - r_i), v + r_i), p_i = 0 at the start, "
           "w0 = 1 - sum_i w_i; linear for reversals smaller than 2 min r_i"),
}, default={"kind": "none"})

RIG_SCHEMA = Section({
    "name": Name(doc="profile name"),
    "description": Field("str", "", "what real setup this models, with its source"),
    "driver": Field("str", "sim", "driver that runs this profile (entry point in group ilcrun.drivers)"),
    "fs_hz": Field("float", doc="sample clock in Hz", min=0, exclusive_min=True),
    "dac": _CONVERTER("D/A converter"),
    "amplifier": Section({
        "gain": Field("float", doc="voltage gain (amplifier V per DAC V)"),
        "limits_v": Field("floats", doc="output voltage limits [low, high] in V", length=2),
    }),
    "plant": Section({
        "b": Field("floats", doc="numerator coefficients in z^-1 (b[0] must be 0: strictly proper)"),
        "a": Field("floats", doc="denominator coefficients in z^-1 (a[0] != 0)"),
        "gain": Field("float", 1.0, "scale applied to b (um per amplifier V overall)"),
        "delay_samples": Field("int", 0, "extra input delay in samples (at most 1000)", min=0, max=1000),
        "hysteresis": HYSTERESIS_SCHEMA,
        "extra_modes": Field("any", [], "list of {b, a} discrete TFs added in series (unmodelled dynamics)"),
    }, doc="actuator dynamics from amplifier volts to position um"),
    "sensor": Section({
        "gain_v_per_um": Field("float", doc="sensor gain in V per um"),
        "offset_v": Field("float", 0.0, "sensor output at 0 um in V"),
        "noise_v_rms": Field("float", 0.0, "white sensor noise, RMS in V", min=0),
    }),
    "adc": _CONVERTER("A/D converter"),
    "stroke_um": Field("floats", doc="actuator travel [low, high] in um", length=2),
    "limits": Section({
        "command_v": Field("floats", None, "allowed command range [low, high] in DAC volts "
                           "(default: amplifier limits / gain, within the DAC range)", nullable=True, length=2),
        "slew_v_per_s": Field("float", None, "largest allowed command rate in DAC volts per second",
                              nullable=True, min=0, exclusive_min=True),
    }),
    "feedback": Field("any", None, "a fixed real-time controller of this rig, {b, a} in z^-1 on e = r - y "
                      "(DAC V per sensor V); closed in the trial when the law declares none of its own",
                      nullable=True),
    "model": Field("any", None, "what was identified, for model-based laws: {description, plant: {b, a}, "
                   "feedback: {b, a} or null}, in z^-1, DAC V -> sensor V (never the simulated plant)",
                   nullable=True),
}, doc="a rig profile")


def _check_tf(tf, path, ctx, what):
    if not isinstance(tf, dict) or set(tf) - {"b", "a"} or "b" not in tf or "a" not in tf:
        raise ctx.error(path, f"{what} must be a mapping {{b: [...], a: [...]}}")
    for k in ("b", "a"):
        v = tf[k]
        if not isinstance(v, list) or not v or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                      for x in v):
            raise ctx.error(path + (k,), "expected a non-empty list of numbers")
    if tf["a"][0] == 0:
        raise ctx.error(path + ("a",), "a[0] must be non-zero")


def builtin_dir() -> Path:
    """The folder of built-in rig profiles (installed package data, or the source tree)."""
    installed = Path(__file__).resolve().parents[1] / "rigs"
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "drivers"


def builtin_profiles() -> dict:
    """Name -> path of every built-in rig profile."""
    d = builtin_dir()
    return {p.stem: p for p in sorted(d.glob("*.yaml"))} if d.is_dir() else {}


def profile_schema(driver: str, where: str | None = None):
    """The profile schema and check of a driver: its ``PROFILE_SCHEMA``, or the simulated chain's."""
    from ilcrun.drivers import driver_class

    cls = driver_class(driver, where=where)
    schema = getattr(cls, "PROFILE_SCHEMA", None)
    if schema is None:
        return RIG_SCHEMA, _check_chain
    return schema, cls.check_profile


def _validate(raw, lines, source) -> dict:
    ctx = Context(lines, source)
    driver = raw.get("driver", "sim") if isinstance(raw, dict) else "sim"
    if not isinstance(driver, str):
        raise ctx.error(("driver",), f"expected a driver name, got {driver!r}")
    schema, check = profile_schema(driver, where=ctx.where(("driver",)))
    prof = check(schema.validate(raw, (), ctx), ctx)
    prof["_source"], prof["_lines"] = source, lines      # for profile_location
    return prof


def profile_location(profile: dict, key: tuple) -> str:
    """``file:line`` of ``key`` (or of the nearest section around it) in the rig profile a
    validated profile came from; the profile's name when it was built in code."""
    where = Context(profile.get("_lines"), profile.get("_source") or "<rig>").where(tuple(key))
    return f"rig profile '{profile.get('name', '?')}'" if where.startswith("<") else where


def _check_chain(prof: dict, ctx) -> dict:
    """Cross-field checks of the simulated-chain profile (and the default command limits)."""
    for conv in ("dac", "adc"):
        lo, hi = prof[conv]["range_v"]
        if not hi > lo:
            raise ctx.error((conv, "range_v"), f"high must exceed low, got [{lo:g}, {hi:g}]")
    lo, hi = prof["amplifier"]["limits_v"]
    if not hi > lo:
        raise ctx.error(("amplifier", "limits_v"), f"high must exceed low, got [{lo:g}, {hi:g}]")
    b, a = prof["plant"]["b"], prof["plant"]["a"]
    if not a or a[0] == 0:
        raise ctx.error(("plant", "a"), "a[0] must be non-zero")
    if not b or b[0] != 0:
        raise ctx.error(("plant", "b"), "b[0] must be 0 (the plant must be strictly proper)")
    h = prof["plant"]["hysteresis"]
    if h["kind"] == "prandtl_ishlinskii":
        at = ("plant", "hysteresis")
        r, w = h["radii_v"], h["weights"]
        if not r:
            raise ctx.error(at + ("radii_v",), "needs at least one play radius")
        if len(w) != len(r):
            raise ctx.error(at + ("weights",), f"one weight per radius: {len(r)} radii but {len(w)} weights")
        if min(r) <= 0:
            raise ctx.error(at + ("radii_v",), f"radii must be positive, got {min(r):g}")
        if min(w) < 0 or sum(w) >= 1:
            raise ctx.error(at + ("weights",), f"weights must be >= 0 and sum to less than 1 (w0 = 1 - sum), "
                                              f"got sum {sum(w):g}")
    if prof["sensor"]["gain_v_per_um"] == 0:
        raise ctx.error(("sensor", "gain_v_per_um"), "must be non-zero")
    if prof["feedback"] is not None:
        _check_tf(prof["feedback"], ("feedback",), ctx, "feedback")
    model = prof["model"]
    if model is not None:
        if not isinstance(model, dict) or set(model) - {"description", "plant", "feedback"} or "plant" not in model:
            raise ctx.error(("model",), "model must be a mapping with 'plant' (and optional 'feedback', 'description')")
        _check_tf(model["plant"], ("model", "plant"), ctx, "model.plant")
        if model.get("feedback") is not None:
            _check_tf(model["feedback"], ("model", "feedback"), ctx, "model.feedback")
    if prof["limits"]["command_v"] is None:
        g = prof["amplifier"]["gain"]
        la, ha = sorted((lo / g, hi / g))
        dl, dh = prof["dac"]["range_v"]
        prof["limits"]["command_v"] = [max(la, dl), min(ha, dh)]
    return prof


def load_profile(name_or_path: str, *, where: str | None = None, key: str | None = None) -> tuple[dict, str]:
    """Load and validate a rig profile by built-in name or path; return (profile, YAML text).

    ``key`` (e.g. "rig") prefixes errors about the reference itself (unknown name,
    missing file) with the config key that holds it.
    """
    pre = f"{key}: " if key else ""
    builtins = builtin_profiles()
    if name_or_path in builtins:
        path = builtins[name_or_path]
    else:
        path = Path(name_or_path)
        if not path.suffix:
            known = ", ".join(builtins) or "none"
            raise ConfigError(f"{pre}unknown rig {name_or_path!r} (built-in rigs: {known}; "
                              f"or give a path to a YAML profile)", where=where)
        try:
            exists = path.is_file()
        except (OSError, ValueError):
            exists = False
        if not exists:
            raise ConfigError(f"{pre}rig profile not found: {str(path)!r}", where=where)
    try:
        text = read_text(path)
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{pre}cannot read the rig profile {str(path)!r}: {exc}", where=where) from None
    key = (str(path), text)
    if key not in _validated:
        raw, lines = parse_yaml(text, str(path))
        if len(_validated) >= 32:
            _validated.clear()
        _validated[key] = _validate(raw, lines, str(path))
    return copy.deepcopy(_validated[key]), text


# (path, YAML text) -> validated profile. Parsing and validating a measured rig's profile
# costs ~5 ms, and a sweep loads it once per point while expanding and again in every
# run; the file is still read every time, so an edited profile is parsed afresh.
_validated: dict = {}


def profile_from_text(text: str, source: str = "<rig>") -> dict:
    raw, lines = parse_yaml(text, source)
    return _validate(raw, lines, source)


__all__ = ["RIG_SCHEMA", "load_profile", "profile_from_text", "profile_location", "builtin_profiles", "builtin_dir", "read_yaml"]
