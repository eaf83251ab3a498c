"""The driver protocol: one trial = write the command waveform(s), read the measured waveform(s).

A driver is anything with these four members (:class:`DriverProtocol`)::

    with driver:                                  # __enter__ opens the rig, __exit__ always closes it
        info = driver.info                        # DriverInfo: fs, units, limits, sensor gain, noise, feedback
        trial = driver.trial(command, task, feedback=None, channels=None)   # -> Trial

plus a classmethod ``describe(profile) -> DriverInfo`` that declares the same
``info`` from the rig profile alone, without opening anything (``ilcrun validate``
and the checks before a run use it). A driver is constructed with its validated
rig profile; a simulating driver (``info.simulated``) also with the run's ``seed``.

``trial`` runs one iteration on the sample clock:

* ``command`` - the feedforward in command volts, one sample per sample of the trial;
* ``task`` - what the iteration must do (:class:`Task`): ``task.r`` is the
  reference the feedback error ``r - y`` is formed with, ``task.iteration`` the
  iteration index (a simulator draws the noise of iteration i from (seed, i):
  :func:`iteration_rng`), ``task.extras`` the task data some drivers need (the
  stepper: the commutation angle and drive frequency per sample);
* ``feedback`` - a real-time feedback law to close sample by sample inside the
  trial, ``u(n) = u_ff(n) + C(z)[r(n) - y(n)]``, or None; only passed to a driver
  whose ``info.can_feedback`` is True (the runner refuses the run otherwise);
* ``channels`` - per-channel feedforward (channel -> samples) for multi-channel
  drivers, or None.

It returns a :class:`Trial` of as many samples as ``command``. The driver does
not enforce the command limits itself: the runner only ever calls it through
:func:`ilcrun.drivers.limits.limited`, which clips the command (and every
per-channel feedforward) to ``info.command_range_v`` / ``info.slew_v_per_s``,
counts the changed samples and checks the applied command the driver reports.
A driver that closes feedback must keep each applied sample within those limits
itself (:func:`ilcrun.drivers.limits.limit_sample`).

:class:`Driver` is an optional base class giving the context manager (``open`` /
``close`` hooks), ``info`` from ``describe``, and the standard ``describe`` of a
profile with ``fs_hz``, ``sensor`` and ``limits`` sections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ilcrun.problem import DriverInfo, FeedbackLaw, Task, iteration_rng  # noqa: F401  (the driver's vocabulary)


@dataclass
class Trial:
    """What one trial returned.

    ``u`` is the command actually applied (after the rig's limits and the DAC), in
    command volts; ``y`` the measured input in sensor units; ``clipped`` the number
    of samples the limits changed; ``saturated`` the number of samples at an
    amplifier or converter limit. ``channels`` holds extra per-channel records
    for multi-channel drivers.
    """

    u: np.ndarray
    y: np.ndarray
    clipped: int = 0
    saturated: int = 0
    channels: dict = field(default_factory=dict)


@runtime_checkable
class DriverProtocol(Protocol):
    """The members the runner uses (see the module doc)."""

    info: DriverInfo

    def __enter__(self): ...

    def __exit__(self, *exc): ...

    def trial(self, command: np.ndarray, task: Task, *, feedback: FeedbackLaw | None = None,
              channels: dict | None = None) -> Trial: ...


class Driver:
    """Optional base class of a driver: the context manager, ``info`` and a standard ``describe``.

    Subclasses implement :meth:`trial`, and :meth:`open` / :meth:`close` when they hold
    hardware. ``PROFILE_SCHEMA`` is the rig-profile schema of the driver (an
    ``ilcrun.config.schema.Section``); None means the simulated-chain schema of
    :mod:`ilcrun.drivers.profile`.
    """

    PROFILE_SCHEMA = None
    #: whether this driver closes a feedback law inside the trial (``DriverInfo.can_feedback``)
    can_feedback = False
    #: whether this driver simulates its rig (``DriverInfo.simulated``)
    simulated = False
    #: units of the measurement ``y`` (``DriverInfo.sensor_units``)
    sensor_units = "V"

    def __init__(self, profile: dict):
        self.profile = profile
        self.info = self.describe(profile)

    @classmethod
    def describe(cls, profile: dict) -> DriverInfo:
        """The :class:`DriverInfo` of a validated profile with ``fs_hz``, ``sensor`` and ``limits``."""
        lim = profile.get("limits") or {}
        rng = lim.get("command_v")
        slew = lim.get("slew_v_per_s")
        sensor = profile["sensor"]
        return DriverInfo(
            fs_hz=float(profile["fs_hz"]), sensor_units=cls.sensor_units,
            sensor_gain_per_um=float(sensor["gain_v_per_um"]), sensor_offset=float(sensor.get("offset_v", 0.0)),
            command_range_v=(-math.inf, math.inf) if rng is None else (float(rng[0]), float(rng[1])),
            slew_v_per_s=math.inf if slew is None else float(slew),
            noise_floor=sensor.get("noise_v_rms"), can_feedback=cls.can_feedback, simulated=cls.simulated)

    @classmethod
    def check_profile(cls, prof: dict, ctx) -> dict:
        """Cross-field checks of a validated profile; raise ``ctx.error(path, message)``."""
        return prof

    def open(self):
        """Connect to the rig (called on ``with driver:``)."""

    def close(self):
        """Release the rig; always called when the ``with`` block ends."""

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def trial(self, command: np.ndarray, task: Task, *, feedback: FeedbackLaw | None = None,
              channels: dict | None = None) -> Trial:
        raise NotImplementedError
