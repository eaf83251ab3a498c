"""The ``excitation`` law: a fixed identification input, no learning, no feedback.

``start()`` returns the excitation as the feedforward ``u_ff`` and ``update()``
keeps it, so an experiment with this law and ``iterations: 0`` is one recorded
open-loop trial (the law has no feedback and declines a rig's fixed controller) of the excitation through the driver: the runner stays the only
loop and the run file is a standard one (``ilcrun identify`` uses it that way).

The signal, in DAC volts, for a record of N samples at fs:

    0 ... settle_s            raised-cosine ramp from 0 to offset_v, then hold
    settle_s ... end          offset_v + excitation, faded in and out over fade_s

* ``chirp``: logarithmic sine sweep from band_hz[0] to band_hz[1], constant
  amplitude ``amplitude_v`` (Feng 2017 section IV.A: 200 mV, 0.1 ... 500 Hz).
* ``multisine``: Schroeder-phase sum of the harmonics of ``period_s`` inside
  band_hz, equal amplitudes, peak scaled to ``amplitude_v``, whole periods.
"""

from __future__ import annotations

import numpy as np

from ilcrun.config.schema import Field, Section
from ilcrun.controllers.base import LearningLaw, Record, Task, fit_length

KINDS = ("chirp", "multisine")
#: The most multisine lines: each costs a cosine over a whole period.
MAX_LINES = 10_000


def excitation_signal(kind: str, n: int, fs_hz: float, band_hz, amplitude_v: float, offset_v: float = 0.0,
                      settle_s: float = 0.2, fade_s: float = 0.05, period_s: float = 1.0):
    """The excitation record (DAC V) and the index where the excitation part starts.

    Returns ``(u, k0)``: ``u[:k0]`` is the ramp to the operating point and the hold;
    ``u[k0:] - offset_v`` the excitation proper.
    """
    if kind not in KINDS:
        raise ValueError(f"excitation must be one of {KINDS}, got {kind!r}")
    f_lo, f_hi = (float(x) for x in band_hz)
    if not 0 < f_lo < f_hi <= fs_hz / 2:
        raise ValueError(f"band must satisfy 0 < low < high <= fs/2 = {fs_hz / 2:g} Hz, got [{f_lo:g}, {f_hi:g}]")
    k0 = int(round(settle_s * fs_hz))
    m = n - k0
    if m < 16:
        raise ValueError("the record is too short for the excitation after the settle time")
    t = np.arange(m) / fs_hz
    if kind == "chirp":
        from scipy.signal import chirp

        x = chirp(t, f0=f_lo, t1=t[-1], f1=f_hi, method="logarithmic", phi=-90.0)
        x = amplitude_v * x
    else:
        p = max(int(round(period_s * fs_hz)), 16)
        p = min(p, m)
        f0 = fs_hz / p
        ks = np.arange(max(1, int(np.ceil(f_lo / f0))), int(np.floor(f_hi / f0)) + 1)
        if ks.size == 0:
            raise ValueError(f"no multisine line of {f0:g} Hz spacing falls in the band; lengthen period_s")
        ph = -np.pi * np.arange(ks.size) * (np.arange(ks.size) + 1) / ks.size
        tp = np.arange(p) / fs_hz
        one = np.sum(np.cos(2 * np.pi * f0 * ks[:, None] * tp[None, :] + ph[:, None]), axis=0)
        one *= amplitude_v / np.max(np.abs(one))
        x = np.resize(one, m)
    nf = min(int(round(fade_s * fs_hz)), m // 4)
    if nf > 0:
        w = 0.5 * (1 - np.cos(np.pi * np.arange(nf) / nf))
        x[:nf] *= w
        x[m - nf:] *= w[::-1]
    u = np.empty(n)
    if k0:
        nr = max(k0 // 2, 1)
        ramp = 0.5 * (1 - np.cos(np.pi * np.arange(1, nr + 1) / nr))
        u[:nr] = offset_v * ramp
        u[nr:k0] = offset_v
    u[k0:] = offset_v + x
    return u, k0


class Excitation(LearningLaw):
    """A fixed identification input (see the module docstring); ``iterations: 0``."""

    name = "excitation"
    units = {**LearningLaw.units, "u_ff": ("V", "excitation (DAC V)"),
             "excitation_start": ("", "first sample of the excitation (sample index)")}
    feedback = None
    rig_feedback = False  # open loop: a rig's fixed controller would correlate u with the noise
    CONFIG = Section({
        "signal": Field("str", "chirp", "excitation: chirp (log sine sweep) or multisine (Schroeder phases)",
                        choices=KINDS),
        "band_hz": Field("floats", doc="excited band [low, high] in Hz, 0 < low < high <= fs/2", length=2,
                         min=0, exclusive_min=True, max=5e6),
        "amplitude_v": Field("float", doc="excitation amplitude (peak) in DAC volts", min=0, exclusive_min=True,
                             max=1e4),
        "offset_v": Field("float", 0.0, "operating point in DAC volts the excitation is centred on",
                          min=-1e4, max=1e4),
        "settle_s": Field("float", 0.2, "ramp to the operating point and hold before the excitation, s "
                          "(at least 16 samples of the record must follow it)", min=0, max=1e6),
        "fade_s": Field("float", 0.05, "raised-cosine fade in and out of the excitation, s", min=0, max=1e6),
        "period_s": Field("float", 1.0, f"multisine period (line spacing 1/period_s), s; at most {MAX_LINES} "
                          "lines in the band", min=0, exclusive_min=True, max=1e6),
    })

    def __init__(self, signal_kind="chirp", band_hz=(1.0, 100.0), amplitude_v=0.1, offset_v=0.0, settle_s=0.2,
                 fade_s=0.05, period_s=1.0):
        self.kw = dict(kind=signal_kind, band_hz=tuple(band_hz), amplitude_v=float(amplitude_v),
                       offset_v=float(offset_v), settle_s=float(settle_s), fade_s=float(fade_s),
                       period_s=float(period_s))

    @classmethod
    def from_config(cls, cfg: dict, problem) -> "Excitation":
        return cls(cfg["signal"], cfg["band_hz"], cfg["amplitude_v"], cfg["offset_v"], cfg["settle_s"],
                   cfg["fade_s"], cfg["period_s"])

    def preflight(self, tasks) -> None:
        """Refuse, before the run, an excitation the records cannot hold: a band beyond fs/2, a
        settle time that leaves fewer than 16 samples, more than :data:`MAX_LINES` multisine lines."""
        from ilcrun.errors import ConfigError

        kw = self.kw
        for task in tasks:
            fs, n = task.fs_hz, task.n
            f_lo, f_hi = kw["band_hz"]
            if not 0 < f_lo < f_hi <= fs / 2:
                raise ConfigError(f"controller.band_hz: must satisfy 0 < low < high <= fs/2 = {fs / 2:g} Hz, got "
                                  f"[{f_lo:g}, {f_hi:g}]", key=("controller", "band_hz"))
            if n - kw["settle_s"] * fs < 16:
                raise ConfigError(f"controller.settle_s: {kw['settle_s']:g} s leaves fewer than 16 of the {n} "
                                  f"samples of iteration {task.iteration} for the excitation",
                                  key=("controller", "settle_s"))
            if kw["kind"] == "multisine":
                p = min(max(round(kw["period_s"] * fs), 16), n - round(kw["settle_s"] * fs))
                lines = f_hi * p / fs - f_lo * p / fs
                if lines > MAX_LINES:
                    raise ConfigError(f"controller.period_s: {kw['period_s']:g} s puts about {lines:.0f} lines of "
                                      f"{fs / p:g} Hz spacing in the band (at most {MAX_LINES})",
                                      key=("controller", "period_s"))

    def start(self, task: Task) -> dict:
        u, k0 = excitation_signal(n=task.n, fs_hz=task.fs_hz, **self.kw)
        return {"u_ff": u, "excitation_start": float(k0)}

    def update(self, state: dict, task: Task, record: Record, next_task: Task) -> dict:
        return {"u_ff": fit_length(state["u_ff"], next_task.n), "excitation_start": state["excitation_start"]}
