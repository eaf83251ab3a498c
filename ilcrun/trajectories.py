"""Reference trajectories, in micrometres, sampled at the rig's rate.

Every trajectory starts at rest at ``offset_um`` and spans ``stroke_um`` peak to
peak, ``cycles`` periods of ``frequency_hz`` per iteration:

* ``sine``      r(t) = offset + stroke/2 (1 - cos 2 pi f t)                (Lee 2008 Fig. 4, solid)
* ``multisine`` a fundamental plus harmonics (default: 2nd harmonic at half amplitude,
  Lee 2008 Fig. 4, dotted), each term a (1 - cos) so it starts at rest, scaled
  to the stroke
* ``triangle``  a symmetric triangle from offset to offset + stroke and back (Feng 2017)
"""

from __future__ import annotations

import numpy as np

from ilcrun.config.schema import Field, Section, Tagged



#: The longest iteration ilcrun records, in samples (400 MB per array of float64).
MAX_SAMPLES = 50_000_000
#: Positions a config may name, in um (1 m); the rig's stroke bounds them further.
MAX_UM = 1e6


def _common(**extra):
    fields = {
        "frequency_hz": Field("float", doc="fundamental frequency in Hz, at most half the rig's sample rate",
                              min=0, exclusive_min=True, max=5e6),
        "stroke_um": Field("float", doc="peak-to-peak stroke in um, within the rig's stroke", min=0,
                           exclusive_min=True, max=2 * MAX_UM),
        "offset_um": Field("float", 0.0, "position at rest (start of every cycle) in um, within the rig's stroke",
                           min=-MAX_UM, max=MAX_UM),
        "cycles": Field("int", 5, f"periods per iteration (the iteration takes at most {MAX_SAMPLES} samples)",
                        min=1, max=MAX_SAMPLES // 2),
    }
    fields.update(extra)
    return Section(fields)


TRAJECTORY_SCHEMA = Tagged("kind", {
    "sine": _common(),
    "multisine": _common(harmonics=Field("floats", [1.0, 0.5], "relative amplitude of harmonics 1, 2, ... "
                                         "(at most 100, the highest below half the sample rate)",
                                         min=-1e6, max=1e6, min_length=1, max_length=100)),
    "triangle": _common(),
}, doc="reference trajectory")


def n_samples(spec: dict, fs_hz: float) -> int:
    """Samples of one iteration: ``cycles / frequency_hz`` seconds at ``fs_hz``, rounded."""
    return int(round(spec["cycles"] * fs_hz / spec["frequency_hz"]))


def length_problem(spec: dict, fs_hz: float) -> str | None:
    """Why a trajectory cannot be an iteration at ``fs_hz`` (fewer than 2 samples, or more than
    :data:`MAX_SAMPLES`; a frequency, or a multisine's highest harmonic, above half the sample rate),
    or None."""
    top = spec["frequency_hz"] * (len(spec["harmonics"]) if spec["kind"] == "multisine" else 1)
    if top > fs_hz / 2:
        what = f"the highest harmonic ({len(spec['harmonics'])} x {spec['frequency_hz']:g} Hz)" \
            if spec["kind"] == "multisine" and len(spec["harmonics"]) > 1 else f"{spec['frequency_hz']:g} Hz"
        return f"{what} is above half the sample rate ({fs_hz / 2:g} Hz): the rig cannot represent it"
    n = spec["cycles"] * fs_hz / spec["frequency_hz"]     # a float first: it may be too large for an int
    if 2 <= round(n) <= MAX_SAMPLES:
        return None
    return (f"{spec['cycles']} cycles of {spec['frequency_hz']:g} Hz are {n:.6g} samples at fs = {fs_hz:g} Hz; "
            f"an iteration takes 2 to {MAX_SAMPLES} samples")


def sample_times(spec: dict, fs_hz: float) -> np.ndarray:
    """Sample instants t_s (s) of one iteration: cycles/frequency seconds at fs_hz."""
    return np.arange(n_samples(spec, fs_hz)) / fs_hz


def shape(spec: dict, t_s: np.ndarray) -> np.ndarray:
    """The normalised shape in [0, 1] of a trajectory at times t_s."""
    ph = 2 * np.pi * spec["frequency_hz"] * t_s
    kind = spec["kind"]
    if kind == "sine":
        return 0.5 * (1 - np.cos(ph))
    if kind == "multisine":
        x = sum(a * (1 - np.cos((k + 1) * ph)) for k, a in enumerate(spec["harmonics"]))
        lo, hi = float(np.min(x)), float(np.max(x))
        return (x - lo) / (hi - lo) if hi > lo else np.zeros_like(t_s)
    if kind == "triangle":
        frac = (spec["frequency_hz"] * t_s) % 1.0
        return 1 - np.abs(1 - 2 * frac)
    raise ValueError(f"unknown trajectory kind {kind!r}")


def reference_um(spec: dict, t_s: np.ndarray) -> np.ndarray:
    """Reference position in um at times t_s."""
    return spec["offset_um"] + spec["stroke_um"] * shape(spec, t_s)


def delayed(r: np.ndarray, delay_samples: int) -> np.ndarray:
    """r delayed by whole samples, the first value held (a reference change of Feng 2017 Fig. 11)."""
    if delay_samples <= 0:
        return r.copy()
    d = min(delay_samples, r.size)
    return np.concatenate([np.full(d, r[0]), r[: r.size - d]])
