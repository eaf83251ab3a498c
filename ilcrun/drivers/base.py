"""The driver interface: one trial = write output waveform(s), read input waveform(s).

A driver runs a trial on the sample clock: it writes the commanded output
waveform(s), reads the input waveform(s), and - when asked - closes a declared
real-time feedback law sample by sample inside the trial
(``u(n) = u_ff(n) + C(z)[r(n) - y(n)]``). Commands beyond the rig's limits are
clipped at this boundary and counted; no sample outside them reaches hardware.

The boundary is :meth:`Driver.trial`, the same for every driver: it clips the
feedforward to the profile's ``limits.command_v`` and ``limits.slew_v_per_s``
(non-finite samples are held at the previous sample) before the driver's own
:meth:`Driver._trial` sees it, counts the changed samples, and checks that the
command the driver reports as applied stays within the limits (a driver that
closes a feedback law inside the trial must clip every sample with
:meth:`Driver.limit_sample`). A subclass that defines ``trial`` itself, as older
drivers do, is treated as defining ``_trial``, so it is protected too.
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

    Subclasses set ``fs_hz`` and ``profile`` and implement :meth:`_trial`; callers
    use :meth:`trial`, which enforces the rig's limits for every driver.
    ``sensor_to_um(v)`` converts measured sensor volts to micrometres.
    """

    fs_hz: float
    profile: dict
    #: resolution of the applied command (e.g. a DAC's LSB): the tolerance of the check of ``Trial.u``
    command_quantum_v: float = 0.0
    #: True for drivers that simulate a rig: their runs repeat exactly from the config, so
    #: run files are not flushed to disk after every iteration (``sync="auto"`` of
    #: :func:`ilcrun.run_experiment`); hardware drivers keep the default False
    simulated: bool = False

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "trial" in cls.__dict__:           # a driver written against the plain interface
            cls._trial = cls.__dict__["trial"]
            cls.trial = Driver.trial

    # Limits ----------------------------------------------------------------------------
    @property
    def command_limits(self) -> tuple[float, float, float]:
        """(low, high, largest change per sample) of the command in DAC volts, from the profile."""
        lim = (getattr(self, "profile", None) or {}).get("limits") or {}
        rng = lim.get("command_v")
        lo, hi = (-np.inf, np.inf) if rng is None else (float(rng[0]), float(rng[1]))
        slew = lim.get("slew_v_per_s")
        step = np.inf if slew is None else float(slew) / float(self.fs_hz)
        return lo, hi, step

    def limit_sample(self, cmd: float, previous: float) -> float:
        """One command sample within the range and within the slew step of the previous sample."""
        lo, hi, step = self.command_limits
        if not np.isfinite(cmd):
            cmd = previous
        v = min(max(cmd, lo), hi)
        return min(max(v, previous - step), previous + step)

    def limit_command(self, u: np.ndarray, u0: float = 0.0) -> tuple[np.ndarray, int]:
        """A whole command record within the limits (the rig starts at ``u0``); returns (u, n_changed)."""
        from ilcrun.drivers.kernel import limit_command

        lo, hi, step = self.command_limits
        u = np.asarray(u, dtype=float)
        bad = ~np.isfinite(u)
        if bad.any():
            u = u.copy()
            for n in np.flatnonzero(bad):
                u[n] = u[n - 1] if n else u0
        out, n = limit_command(u, lo, hi, step, u0)
        return out, int(np.count_nonzero(bad | (out != u)))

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
        """Run one trial with the feedforward ``u_ff`` (DAC V), within the rig's limits.

        The feedforward is clipped to the limits before the driver sees it; the
        returned ``clipped`` counts the samples changed here plus those the driver
        reports (capped at the record length).
        """
        from ilcrun.errors import DriverFault

        u_ff = np.asarray(u_ff, dtype=float)
        if u_ff.ndim != 1:
            raise DriverFault(f"a trial takes a 1-D command record, got shape {u_ff.shape}")
        safe, n_ff = self.limit_command(u_ff)
        tr = self._trial(safe, reference=reference, feedback=feedback, rng=rng)
        lo, hi, step = self.command_limits
        u = np.asarray(tr.u, dtype=float)
        tol = float(self.command_quantum_v) + 1e-9 * max(1.0, *(abs(x) for x in (lo, hi) if np.isfinite(x)))
        if u.size and (not np.all(np.isfinite(u)) or u.min() < lo - tol or u.max() > hi + tol
                       or (np.isfinite(step) and np.max(np.abs(np.diff(u, prepend=0.0))) > step + tol)):
            name = getattr(self, "name", type(self).__name__)
            raise DriverFault(f"driver '{name}' reports an applied command outside the rig's limits "
                              f"[{lo:g}, {hi:g}] V (slew step {step:g} V); a driver that closes feedback "
                              f"must clip every sample with Driver.limit_sample")
        tr.clipped = int(min(u_ff.size, n_ff + int(tr.clipped)))
        return tr

    def _trial(self, u_ff: np.ndarray, *, reference: np.ndarray | None = None,
               feedback: FeedbackLaw | None = None, rng: np.random.Generator | None = None) -> Trial:
        """The driver's own trial; ``u_ff`` is already within the limits."""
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
