"""Plant models for design: from a rig profile or from a model YAML file.

A model is a discrete transfer function ``(b, a)`` in z^-1 from the command
(DAC volts) to the measurement (sensor volts), the units the learning laws see.

Model YAML (what ``ilcrun identify`` writes, what ``--model`` reads)::

    name: lee2008-12bit-arx        # free text
    fs_hz: 1000.0                  # sample rate the coefficients belong to (required)
    b: [0.0, -0.0823, -0.0068, 0.0564]   # numerator in z^-1 (required)
    a: [1.0, -0.873]                     # denominator in z^-1, a[0] != 0 (required)
    input_units: V (DAC)
    output_units: V (sensor)
    fit: {nrmse_pct: 1.4, method: arx, excitation: {...}}   # optional, informative
    feedback: {b: [...], a: [...]}   # optional: a real-time controller C_fb (q-filter design)

A rig profile gives a model in one of two ways (:func:`plant_model`):

* its ``model`` section, ``{b, a}`` or ``{plant: {b, a}, feedback: {b, a}}`` (the identified
  model, DAC V -> sensor V, and the controller designed on it), when present;
* otherwise the nominal model of its simulated chain: amplifier gain x plant ``b/a``
  x plant gain (with its extra modes and delay) x sensor gain. Converter
  quantization, limits, noise and hysteresis are left out (small-signal model).
  For ``lee2008-12bit`` this is Gp(z) of Lee 2008 section 7.1.2.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ilcrun.errors import ConfigError


@dataclass
class PlantModel:
    """A plant model ``(b, a)`` in z^-1 with its sample rate and provenance."""

    b: np.ndarray
    a: np.ndarray
    fs_hz: float | None
    name: str = ""
    input_units: str = "V (DAC)"
    output_units: str = "V (sensor)"
    fit: dict = field(default_factory=dict)
    source: str = ""
    feedback: tuple | None = None

    @property
    def tf(self):
        return self.b, self.a

    def to_dict(self) -> dict:
        out = {"name": self.name, "fs_hz": None if self.fs_hz is None else float(self.fs_hz),
               "b": [float(x) for x in self.b], "a": [float(x) for x in self.a],
               "input_units": self.input_units, "output_units": self.output_units}
        if self.fit:
            out["fit"] = self.fit
        if self.feedback is not None:
            out["feedback"] = {"b": [float(x) for x in self.feedback[0]], "a": [float(x) for x in self.feedback[1]]}
        return out


def _coeffs(value, key: str, where: str):
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(f"'{key}' must be a non-empty list of numbers", where=where)
    try:
        arr = np.array([float(v) for v in value if not isinstance(v, bool)], dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"'{key}' must be a list of numbers, got {value!r}", where=where) from None
    if arr.size != len(value) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"'{key}' must be a list of finite numbers", where=where)
    return arr


def _tf_from_mapping(raw, where: str):
    if not isinstance(raw, dict):
        raise ConfigError("a model must be a mapping with keys b and a", where=where)
    for key in ("b", "a"):
        if key not in raw:
            raise ConfigError(f"model has no '{key}' (coefficients in z^-1)", where=where)
    b = _coeffs(raw["b"], "b", where)
    a = _coeffs(raw["a"], "a", where)
    if a[0] == 0:
        raise ConfigError("a[0] must be non-zero", where=where)
    return b, a


def _trim(c):
    c = np.asarray(c, float)
    nz = np.flatnonzero(c)
    return c[: nz[-1] + 1] if nz.size else c[:1]


def nominal_model(profile: dict):
    """The nominal small-signal model of a simulated rig's chain, DAC V -> sensor V, as ``(b, a)``."""
    from ilcrun.drivers.kernel import Chain

    if "plant" not in profile or "amplifier" not in profile or "sensor" not in profile:
        raise ConfigError(f"rig '{profile.get('name', '?')}' (driver {profile.get('driver', 'sim')}) has no "
                          f"amplifier -> plant -> sensor chain to take a small-signal model from; give --model "
                          f"MODEL.yaml (as 'ilcrun identify' writes)")
    chain = Chain.from_profile(profile)
    k = profile["amplifier"]["gain"] * profile["sensor"]["gain_v_per_um"]
    return _trim(k * chain.b), _trim(chain.a)


def plant_model(profile: dict):
    """The design model ``(b, a)`` (z^-1, DAC V -> sensor V) of a validated rig profile.

    The profile's ``model`` section when it has one, else :func:`nominal_model`.
    """
    raw = profile.get("model")
    if raw:
        where = f"rig '{profile.get('name', '?')}': model"
        if isinstance(raw, dict) and "plant" in raw and "b" not in raw:
            return _tf_from_mapping(raw["plant"], where + ".plant")
        return _tf_from_mapping(raw, where)
    return nominal_model(profile)


def profile_feedback(profile: dict):
    """The rig's fixed controller ``C_fb`` as ``(b, a)``: the profile's ``feedback``, else ``model.feedback``; or None."""
    where = f"rig '{profile.get('name', '?')}'"
    fb = profile.get("feedback")
    if fb:
        return _tf_from_mapping(fb, where + ": feedback")
    model = profile.get("model")
    if isinstance(model, dict) and model.get("feedback"):
        return _tf_from_mapping(model["feedback"], where + ": model.feedback")
    return None


def model_from_profile(profile: dict) -> PlantModel:
    """:func:`plant_model` as a :class:`PlantModel` (with the profile's sample rate)."""
    b, a = plant_model(profile)
    has = bool(profile.get("model"))
    fb = profile_feedback(profile)
    return PlantModel(b=b, a=a, fs_hz=float(profile["fs_hz"]), name=profile.get("name", ""), feedback=fb,
                      source=f"rig {profile.get('name', '?')} ({'model section' if has else 'nominal chain'})")


def load_model(path) -> PlantModel:
    """Read and check a model YAML file (format in the module docstring)."""
    from ilcrun.config.yamlsrc import load_text, read_text

    p = Path(path)
    where = str(p)
    if not p.is_file():
        raise ConfigError("model file not found", where=where)
    try:
        raw = load_text(read_text(p), where)
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read model file: {exc}", where=where) from None
    b, a = _tf_from_mapping(raw, where)
    fs = raw.get("fs_hz")
    if isinstance(fs, bool) or not isinstance(fs, (int, float)) or not fs > 0:
        raise ConfigError(f"'fs_hz' must be a positive number (the sample rate of b, a), got {fs!r}", where=where)
    fit = raw.get("fit") or {}
    if not isinstance(fit, dict):
        raise ConfigError("'fit' must be a mapping", where=where)
    fb = raw.get("feedback")
    fb = _tf_from_mapping(fb, f"{where}: feedback") if fb is not None else None
    return PlantModel(b=b, a=a, fs_hz=float(fs), name=str(raw.get("name") or p.stem), feedback=fb,
                      input_units=str(raw.get("input_units", "V (DAC)")),
                      output_units=str(raw.get("output_units", "V (sensor)")), fit=fit, source=str(p))


def save_model(model: PlantModel, path) -> Path:
    """Write a model YAML file that :func:`load_model` reads back."""
    import yaml

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(yaml.safe_dump(model.to_dict(), sort_keys=False), encoding="utf-8")
    return p
