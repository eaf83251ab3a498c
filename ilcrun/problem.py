"""What a learning law and a driver share, and the problem a law is built for.

* :class:`Task` - what one iteration must do (sample instants, the reference, extras);
* :class:`FeedbackLaw` - a real-time feedback law a driver may close inside the trial;
* :class:`DriverInfo` - what a driver declares about its rig (from the profile alone);
* :class:`Problem` - what a law may know about a run: its tasks and the rig's model, never
  the driver object.

Neither :mod:`ilcrun.drivers` nor :mod:`ilcrun.controllers` imports the other; both import
this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np


def iteration_rng(seed: int, iteration: int) -> np.random.Generator:
    """The random stream of iteration i: derived from (seed, i) only, so a resumed run equals an uninterrupted one."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(iteration)]))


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
    def is_zero(self) -> bool:
        """C(z) = 0: closing it changes nothing."""
        return not any(float(x) for x in self.b)


@dataclass(frozen=True)
class DriverInfo:
    """What a driver declares about its rig (from the profile; no hardware is opened for it).

    ``sensor_gain_per_um`` and ``sensor_offset`` convert positions to sensor units
    (``y = offset + gain x_um``); ``noise_floor`` is the RMS measurement noise in sensor
    units (None: unknown); ``command_quantum_v`` the resolution of the applied command (a
    DAC's LSB), the tolerance of the limit check; ``position_range_um`` what a reference may span. ``simulated``: runs repeat exactly from
    the config (run files are then not flushed after every iteration, and the driver is
    given the run's seed).
    """

    fs_hz: float
    sensor_units: str = "V"
    sensor_gain_per_um: float = 1.0
    sensor_offset: float = 0.0
    command_range_v: tuple = (-math.inf, math.inf)
    slew_v_per_s: float = math.inf
    command_quantum_v: float = 0.0
    #: positions [low, high] in um the rig can reach and measure (its stroke, within what its
    #: sensor reads); a reference beyond them is refused before a run
    position_range_um: tuple = (-math.inf, math.inf)
    noise_floor: float | None = None
    can_feedback: bool = False
    simulated: bool = False

    @property
    def slew_step_v(self) -> float:
        """The largest command change per sample in volts."""
        return float(self.slew_v_per_s) / float(self.fs_hz)

    def um_to_sensor(self, x_um):
        return self.sensor_offset + self.sensor_gain_per_um * np.asarray(x_um, dtype=float)

    def sensor_to_um(self, v):
        return (np.asarray(v, dtype=float) - self.sensor_offset) / self.sensor_gain_per_um


@dataclass
class Task:
    """What one iteration must do: sample instants, reference (sensor units and um), extras.

    ``extras`` holds task data beyond the reference (a drive task: the commutation angle
    ``alpha`` and drive frequency ``drive_hz`` per sample, see :class:`ilcrun.tasks.DriveTasks`).
    """

    iteration: int
    t_s: np.ndarray
    r: np.ndarray             # reference in sensor units (the units the law sees)
    r_um: np.ndarray          # the same reference in um
    fs_hz: float
    reference_id: int = 0     # which scheduled reference this iteration tracks
    extras: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.r.size


@dataclass(frozen=True)
class Problem:
    """What a law may know about the run: its tasks and the rig's model, never the driver.

    ``tasks``: one :class:`Task` per distinct reference the run uses (iteration 0's first);
    ``info``: the driver's declared :class:`DriverInfo` (sample rate,
    sensor units and gain, command limits, noise floor, ``can_feedback``); ``model``: the rig
    profile's identified ``model`` section (``plant`` and ``feedback`` transfer functions) or
    None; ``feedback``: the rig's fixed real-time controller (profile ``feedback``) or None;
    ``rig_name``: the profile's name; ``locate(key)``: the ``file:line`` of a key path of the
    rig profile, for error messages.
    """

    tasks: tuple
    info: DriverInfo
    model: dict | None = None
    feedback: FeedbackLaw | None = None
    rig_name: str = "rig"
    locate: Callable = field(default=lambda key: None, repr=False, compare=False)

    @property
    def fs_hz(self) -> float:
        return self.info.fs_hz

    @property
    def sensor_gain_per_um(self) -> float:
        return self.info.sensor_gain_per_um

    def sensor_to_um(self, v):
        return self.info.sensor_to_um(v)
