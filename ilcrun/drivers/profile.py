"""Rig profiles: YAML descriptions of real setups, validated like configs.

Built-in profiles live in the repository's ``drivers/`` folder (installed as the
``ilcrun.rigs`` package data); a profile may also be given as a path.
"""

from __future__ import annotations

import copy
from pathlib import Path

from ilcrun.config.names import Name
from ilcrun.config.schema import Context, Field, ListOf, Optional, Section, Tagged
from ilcrun.config.yamlsrc import parse_yaml, read_text, read_yaml
from ilcrun.errors import ConfigError

#: The fastest sample clock a profile may declare, in Hz (10 MHz: beyond any DAQ card of
#: motion rigs; a trial's cost grows with it).
MAX_FS_HZ = 1e7
#: The most coefficients of a transfer function's numerator or denominator (order 63): each costs
#: a multiply-add per sample of every trial.
MAX_TF_COEFFICIENTS = 64
#: Voltages a profile may name, in V (a piezo amplifier's output range is below 1 kV).
MAX_VOLTS = 1e4
#: Positions a profile may name, in um (1 m of travel).
MAX_UM = 1e6
#: The largest magnitude of a transfer-function coefficient.
MAX_COEFFICIENT = 1e12
_COEF = dict(min=-MAX_COEFFICIENT, max=MAX_COEFFICIENT)
#: Poles this far outside the unit circle count as on it (the printed digits of a published
#: integrator, e.g. C_fb of Feng 2017 eq. 29, put its pole at |z| = 1 within rounding).
POLE_TOLERANCE = 1e-9

_V = dict(min=-MAX_VOLTS, max=MAX_VOLTS)
_UM = dict(min=-MAX_UM, max=MAX_UM)

_CONVERTER = lambda doc: Section({  # noqa: E731
    "bits": Field("int", doc=f"{doc} resolution in bits", min=4, max=32),
    "range_v": Field("floats", doc=f"{doc} input/output range [low, high] in V", length=2, **_V),
}, doc=doc)

#: A discrete transfer function in z^-1: finite coefficients, at most MAX_TF_COEFFICIENTS each.
TF_SCHEMA = Section({
    "b": Field("floats", doc="numerator coefficients in z^-1", min_length=1, max_length=MAX_TF_COEFFICIENTS,
               **_COEF),
    "a": Field("floats", doc="denominator coefficients in z^-1 (a[0] != 0; no pole outside the unit circle)",
               min_length=1, max_length=MAX_TF_COEFFICIENTS, **_COEF),
}, doc="a discrete transfer function {b, a} in z^-1")

HYSTERESIS_SCHEMA = Tagged("kind", {
    "none": Section({}),
    "bouc_wen": Section({
        "alpha": Field("float", doc="Bouc-Wen alpha (hysteresis gain, dimensionless), |alpha| <= 10",
                       min=-10, max=10),
        "beta": Field("float", doc="Bouc-Wen beta (1/V), |beta| <= 1000", min=-1000, max=1000),
        "gamma": Field("float", doc="Bouc-Wen gamma (1/V), |gamma| <= 1000", min=-1000, max=1000),
    }, doc="rate-independent Bouc-Wen hysteresis on the amplifier voltage: "
           "h(n) = h(n-1) + alpha dv - beta |dv| h(n-1) - gamma dv |h(n-1)|, plant input v - h "
           "(a sample with (beta + |gamma|) |dv| > 1 is split into sub-steps)"),
    "prandtl_ishlinskii": Section({
        "radii_v": Field("floats", doc="play-operator radii r_i in V (amplifier voltage), each > 0",
                         min=0, exclusive_min=True, max=MAX_VOLTS, min_length=1, max_length=100),
        "weights": Field("floats", doc="play-operator weights w_i, each >= 0, one per radius, sum < 1",
                         min=0, max=1, exclusive_max=True, min_length=1, max_length=100),
    }, doc="rate-independent Prandtl-Ishlinskii hysteresis on the amplifier voltage: plant input "
           "w0 v + sum_i w_i p_i(n), p_i(n) = min(max(p_i(n-1), v - r_i), v + r_i), p_i = 0 at the start, "
           "w0 = 1 - sum_i w_i; linear for reversals smaller than 2 min r_i"),
}, default={"kind": "none"})

RIG_SCHEMA = Section({
    "name": Name(doc="profile name"),
    "description": Field("str", "", "what real setup this models, with its source"),
    "driver": Field("str", "sim", "driver that runs this profile (entry point in group ilcrun.drivers)"),
    "fs_hz": Field("float", doc="sample clock in Hz", min=0, exclusive_min=True, max=MAX_FS_HZ),
    "dac": _CONVERTER("D/A converter"),
    "amplifier": Section({
        "gain": Field("float", doc="voltage gain (amplifier V per DAC V), nonzero", min=-1e4, max=1e4),
        "limits_v": Field("floats", doc="output voltage limits [low, high] in V", length=2, **_V),
    }),
    "plant": Section({
        "b": Field("floats", doc="numerator coefficients in z^-1 (b[0] must be 0: strictly proper)",
                   min_length=2, max_length=MAX_TF_COEFFICIENTS, **_COEF),
        "a": Field("floats", doc="denominator coefficients in z^-1 (a[0] != 0; no pole outside the unit circle)",
                   min_length=1, max_length=MAX_TF_COEFFICIENTS, **_COEF),
        "gain": Field("float", 1.0, "scale applied to b (um per amplifier V overall)", min=-1e6, max=1e6),
        "delay_samples": Field("int", 0, "extra input delay in samples (at most 1000)", min=0, max=1000),
        "hysteresis": HYSTERESIS_SCHEMA,
        "extra_modes": ListOf(TF_SCHEMA, doc="discrete TFs {b, a} added in series (unmodelled dynamics), "
                              "at most 16", max_length=16),
    }, doc="actuator dynamics from amplifier volts to position um"),
    "sensor": Section({
        "gain_v_per_um": Field("float", doc="sensor gain in V per um, nonzero", min=-1e6, max=1e6),
        "offset_v": Field("float", 0.0, "sensor output at 0 um in V", **_V),
        "noise_v_rms": Field("float", 0.0, "white sensor noise, RMS in V", min=0, max=MAX_VOLTS),
    }),
    "adc": _CONVERTER("A/D converter"),
    "stroke_um": Field("floats", doc="actuator travel [low, high] in um; references must stay within it "
                       "(and within what the A/D converter reads)", length=2, **_UM),
    "limits": Section({
        "command_v": Field("floats", None, "allowed command range [low, high] in DAC volts "
                           "(default: amplifier limits / gain, within the DAC range)", nullable=True, length=2,
                           **_V),
        "slew_v_per_s": Field("float", None, "largest allowed command rate in DAC volts per second",
                              nullable=True, min=0, exclusive_min=True, max=1e12),
    }),
    "feedback": Optional(TF_SCHEMA, doc="a fixed real-time controller of this rig, {b, a} in z^-1 on e = r - y "
                         "(DAC V per sensor V); closed in the trial when the law declares none of its own"),
    "model": Optional(Section({
        "description": Field("str", "", "how it was identified"),
        "plant": TF_SCHEMA,
        "feedback": Optional(TF_SCHEMA, doc="the fixed controller the model-based laws assume, or null"),
    }), doc="what was identified, for model-based laws: {description, plant: {b, a}, feedback: {b, a} or "
            "null}, in z^-1, DAC V -> sensor V (never the simulated plant)"),
}, doc="a rig profile")


def _check_tf(tf, path, ctx, what):
    """A validated {b, a}: a[0] non-zero, no pole outside the unit circle (the simulation, or a law
    filtering through a model, would grow without bound)."""
    import numpy as np

    a = tf["a"]
    if a[0] == 0:
        raise ctx.error(path + ("a", 0), "must be non-zero")
    at = np.trim_zeros(np.asarray(a, float), "b")
    if at.size > 1:
        r = float(np.max(np.abs(np.roots(at))))
        if not r <= 1 + POLE_TOLERANCE:
            raise ctx.error(path + ("a",), f"{what} has a pole at |z| = {r:.6g}, outside the unit circle: "
                                           f"it is unstable")


def _check_closed_loop(plant, controller, path, ctx):
    """The loop of ``controller`` around ``plant`` (both validated {b, a} in z^-1) must have no pole
    outside the unit circle: characteristic polynomial a_P a_C + b_P b_C."""
    import numpy as np

    ap, bp, ac, bc = (np.asarray(plant["a"], float), np.asarray(plant["b"], float),
                      np.asarray(controller["a"], float), np.asarray(controller["b"], float))
    x, y = np.convolve(ap, ac), np.convolve(bp, bc)
    char = np.zeros(max(x.size, y.size))
    char[:x.size] += x                 # polynomials in z^-1: aligned at z^0
    char[:y.size] += y
    char = np.trim_zeros(char, "b")
    if char.size > 1 and char[0] != 0:
        r = float(np.max(np.abs(np.roots(char))))
        if not r <= 1 + POLE_TOLERANCE:
            raise ctx.error(path, f"the modelled closed loop P / (1 + C P) has a pole at |z| = {r:.6g}, outside "
                                  f"the unit circle: this controller does not stabilise the model (P: "
                                  f"model.plant.b, model.plant.a; C: model.feedback.b, model.feedback.a)")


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
    """Cross-field checks of the simulated-chain profile (and the default command limits); every
    failing one is reported."""
    with ctx.collecting():
        for key in (("dac", "range_v"), ("adc", "range_v"), ("amplifier", "limits_v"), ("stroke_um",),
                    ("limits", "command_v")):
            v = prof
            for k in key:
                v = v[k]
            if v is not None and not v[1] > v[0]:
                ctx.report(ctx.error(key, f"high must exceed low, got [{v[0]:g}, {v[1]:g}]"))
        for key in (("amplifier", "gain"), ("sensor", "gain_v_per_um"), ("plant", "gain")):
            if prof[key[0]][key[1]] == 0:
                ctx.report(ctx.error(key, "must be non-zero"))
        b = prof["plant"]["b"]
        if b[0] != 0:
            ctx.report(ctx.error(("plant", "b"), "b[0] must be 0 (the plant must be strictly proper)"))
        with ctx.attempt():
            _check_tf(prof["plant"], ("plant",), ctx, "the plant")
        for k, mode in enumerate(prof["plant"]["extra_modes"]):
            with ctx.attempt():
                _check_tf(mode, ("plant", "extra_modes", k), ctx, f"plant.extra_modes[{k}]")
        h = prof["plant"]["hysteresis"]
        if h["kind"] == "prandtl_ishlinskii":
            at = ("plant", "hysteresis")
            r, w = h["radii_v"], h["weights"]
            if len(w) != len(r):
                ctx.report(ctx.error(at + ("weights",), f"one weight per radius: {len(r)} radii in "
                                                        f"plant.hysteresis.radii_v but {len(w)} weights"))
            elif sum(w) >= 1:
                ctx.report(ctx.error(at + ("weights",), f"weights must be >= 0 and sum to less than 1 "
                                                        f"(w0 = 1 - sum), got sum {sum(w):g}"))
        if prof["feedback"] is not None:
            with ctx.attempt():
                _check_tf(prof["feedback"], ("feedback",), ctx, "feedback")
        model = prof["model"]
        if model is not None:
            with ctx.attempt():
                _check_tf(model["plant"], ("model", "plant"), ctx, "model.plant")
            if model["feedback"] is not None:
                with ctx.attempt():
                    _check_tf(model["feedback"], ("model", "feedback"), ctx, "model.feedback")
                    _check_closed_loop(model["plant"], model["feedback"], ("model", "feedback"), ctx)
    if prof["limits"]["command_v"] is None:
        lo, hi = prof["amplifier"]["limits_v"]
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
