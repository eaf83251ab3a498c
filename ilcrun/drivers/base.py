"""The driver interface: one trial = write output waveform(s), read input waveform(s).

A driver runs a trial on the sample clock: it writes the commanded output
waveform(s), reads the input waveform(s), and - when asked - closes a declared
real-time feedback law sample by sample inside the trial
(``u(n) = u_ff(n) + C(z)[r(n) - y(n)]``). Commands beyond the rig's limits are
clipped at this boundary and counted; no sample outside them reaches hardware.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FeedbackLaw:
    """A real-time feedback law on the error e = r - y: C(z) = b(z^-1)/a(z^-1).

    Proportional feedback is ``FeedbackLaw.proportional(k)`` (b = [k], a = [1]).
    Units: command volts per measured volt.
    """

    b: tuple
    a: tuple = (1.0,)

    @classmethod
    def proportional(cls, gain: float) -> "FeedbackLaw":
        return cls((float(gain),), (1.0,))

    @property
    def is_proportional(self) -> bool:
        return len(self.b) == 1 and len(self.a) == 1


@dataclass
class Trial:
    """What one trial returned.

    ``u`` is the command actually applied (after the rig's limits and the DAC), in
    command volts; ``y`` the measured input in sensor volts; ``clipped`` the number
    of samples the limits changed; ``saturated`` the number of samples at an
    amplifier or converter limit. ``channels`` holds extra per-channel records
    for multi-channel drivers.
    """

    u: np.ndarray
    y: np.ndarray
    clipped: int = 0
    saturated: int = 0
    channels: dict = field(default_factory=dict)


class Driver:
    """Base class of all drivers (simulated rigs and hardware backends).

    Subclasses set ``fs_hz`` and ``profile`` and implement :meth:`trial`.
    ``to_um(v)`` converts measured sensor volts to micrometres.
    """

    fs_hz: float
    profile: dict
    #: The rig-profile schema of this driver (an ``ilcrun.config.schema.Section``);
    #: None means the simulated-chain schema of :mod:`ilcrun.drivers.profile`.
    PROFILE_SCHEMA = None
    #: Units of the measurement ``y`` (and of ``r`` and ``e``) in the run file.
    sensor_units = "V"

    @classmethod
    def check_profile(cls, prof: dict, ctx) -> dict:
        """Cross-field checks of a validated profile; raise ``ctx.error(path, message)``."""
        return prof

    def run_task(self, task, u_ff: np.ndarray, *, feedback: FeedbackLaw | None = None,
                 rng: np.random.Generator | None = None, channels_ff: dict | None = None) -> Trial:
        """The trial of one runner task. Drivers that need more of the task than its
        reference (``task.extras``) or per-channel feedforward override this."""
        return self.trial(u_ff, reference=task.r, feedback=feedback, rng=rng)

    def extra_metrics(self, task, trial: Trial, e: np.ndarray) -> dict:
        """Driver-specific per-iteration metrics (floats), recorded beside RMS and MAX."""
        return {}

    @property
    def sensor_gain_per_um(self) -> float:
        """Sensor units per um."""
        return float(self.profile["sensor"]["gain_v_per_um"])

    def trial(self, u_ff: np.ndarray, *, reference: np.ndarray | None = None,
              feedback: FeedbackLaw | None = None, rng: np.random.Generator | None = None) -> Trial:
        raise NotImplementedError

    # Sensor conversions ----------------------------------------------------------------
    def um_to_sensor(self, x_um):
        s = self.profile["sensor"]
        return s["offset_v"] + s["gain_v_per_um"] * np.asarray(x_um, dtype=float)

    def sensor_to_um(self, v):
        s = self.profile["sensor"]
        return (np.asarray(v, dtype=float) - s["offset_v"]) / s["gain_v_per_um"]

    @property
    def fixed_feedback(self) -> FeedbackLaw | None:
        """The rig's own real-time controller (profile ``feedback``), or None."""
        fb = self.profile.get("feedback")
        return None if not fb else FeedbackLaw(tuple(map(float, fb["b"])), tuple(map(float, fb["a"])))

    @property
    def noise_floor_v(self) -> float | None:
        """RMS of the measurement noise in sensor volts (sensor noise and ADC quantization)."""
        return None

    def close(self):
        pass
