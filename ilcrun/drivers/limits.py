"""The command limits, enforced once for every driver: :func:`limited` wraps a driver.

The runner only calls drivers through this wrapper. Before the driver sees a trial's
command (and each per-channel feedforward), it is clipped to the rig's
``info.command_range_v`` and to a slew of ``info.slew_v_per_s`` (non-finite samples
are held at the previous sample); the changed samples are counted in ``Trial.clipped``.
After the trial the applied command the driver reports is checked against the same
limits (within ``info.command_quantum_v``) and the record lengths against the
command's: a driver that breaks them stops the run with a :class:`DriverFault`.
"""

from __future__ import annotations

import numpy as np

from ilcrun.drivers.base import DriverInfo, FeedbackLaw, Task, Trial
from ilcrun.errors import DriverFault


def limit_sample(cmd: float, previous: float, info: DriverInfo) -> float:
    """One command sample within the range and within the slew step of the previous sample
    (for drivers that close feedback sample by sample)."""
    lo, hi = info.command_range_v
    step = info.slew_step_v
    if not np.isfinite(cmd):
        cmd = previous
    v = min(max(cmd, lo), hi)
    return min(max(v, previous - step), previous + step)


def limit_command(u: np.ndarray, info: DriverInfo, u0: float = 0.0) -> tuple[np.ndarray, int]:
    """A whole command record within the limits (the rig starts at ``u0``); returns (u, n_changed)."""
    from ilcrun.drivers.kernel import limit_command as clip

    lo, hi = info.command_range_v
    u = np.asarray(u, dtype=float)
    bad = ~np.isfinite(u)
    if bad.any():
        u = u.copy()
        for n in np.flatnonzero(bad):
            u[n] = u[n - 1] if n else u0
    out, _ = clip(u, lo, hi, info.slew_step_v, u0)
    return out, int(np.count_nonzero(bad | (out != u)))


class Limited:
    """A driver behind the limit check: the same protocol (see the module doc)."""

    def __init__(self, driver):
        self.driver = driver
        self.info: DriverInfo = driver.info

    def __enter__(self):
        self.driver.__enter__()
        return self

    def __exit__(self, *exc):
        return self.driver.__exit__(*exc)

    def trial(self, command: np.ndarray, task: Task, *, feedback: FeedbackLaw | None = None,
              channels: dict | None = None) -> Trial:
        command = np.asarray(command, dtype=float)
        if command.ndim != 1:
            raise DriverFault(f"a trial takes a 1-D command record, got shape {command.shape}")
        if feedback is not None and not self.info.can_feedback:
            raise DriverFault(f"driver '{_name(self.driver)}' cannot close a feedback law inside the trial")
        safe, n_changed = limit_command(command, self.info)
        if channels:
            channels = {c: limit_command(v, self.info)[0] for c, v in channels.items()}
        tr = self.driver.trial(safe, task, feedback=feedback, channels=channels or None)
        self._check(tr, command.size)
        tr.clipped = int(min(command.size, n_changed + int(tr.clipped)))
        return tr

    def _check(self, tr: Trial, n: int):
        u = np.asarray(tr.u, dtype=float)
        if u.shape != (n,) or np.shape(tr.y) != (n,):
            raise DriverFault(f"driver '{_name(self.driver)}' returned {u.size} applied and {np.size(tr.y)} "
                              f"measured samples for a command of {n}")
        lo, hi = self.info.command_range_v
        step = self.info.slew_step_v
        tol = float(self.info.command_quantum_v) + 1e-9 * max([1.0, *(abs(x) for x in (lo, hi) if np.isfinite(x))])
        if u.size and (not np.all(np.isfinite(u)) or u.min() < lo - tol or u.max() > hi + tol
                       or (np.isfinite(step) and np.max(np.abs(np.diff(u, prepend=0.0))) > step + tol)):
            raise DriverFault(f"driver '{_name(self.driver)}' reports an applied command outside the rig's limits "
                              f"[{lo:g}, {hi:g}] V (slew step {step:g} V); a driver that closes feedback "
                              f"must clip every sample with ilcrun.drivers.limits.limit_sample")


def limited(driver) -> Limited:
    """``driver`` behind the limit check (the runner's only way to run a trial)."""
    return driver if isinstance(driver, Limited) else Limited(driver)


def _name(driver) -> str:
    return getattr(driver, "name", type(driver).__name__)
