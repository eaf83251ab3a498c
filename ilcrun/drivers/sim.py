"""The simulated rig: a faithful model of a DAQ + amplifier + actuator + sensor chain."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ilcrun.drivers.base import Driver, DriverInfo, FeedbackLaw, Task, Trial, iteration_rng
from ilcrun.drivers.kernel import Chain, closed_loop, open_loop


class SimulatedRig(Driver):
    """A rig profile simulated block by block (see :mod:`ilcrun.drivers.kernel`).

    Parameters
    ----------
    profile : dict
        A validated rig profile (:func:`ilcrun.drivers.profile.load_profile`).
    seed : int
        The run's seed: the sensor noise of iteration i comes from (seed, i).
    """

    name = "sim"
    simulated = True
    can_feedback = True

    def __init__(self, profile: dict, *, seed: int = 0):
        self.profile = profile
        self.seed = int(seed)
        self.chain = Chain.from_profile(profile)
        self.info = self.describe(profile, self.chain)

    @classmethod
    def describe(cls, profile: dict, chain: Chain | None = None) -> DriverInfo:
        """The standard info; noise floor sqrt(sensor noise^2 + ADC quantization noise^2) in sensor
        volts, command resolution one DAC LSB; positions: the stroke, within what the A/D converter
        reads through the sensor."""
        chain = chain or Chain.from_profile(profile)
        s = profile["sensor"]
        read = sorted((v - s.get("offset_v", 0.0)) / s["gain_v_per_um"] for v in profile["adc"]["range_v"])
        lo, hi = profile["stroke_um"]
        return replace(super().describe(profile), command_quantum_v=chain.dac_lsb,
                       position_range_um=(max(float(lo), read[0]), min(float(hi), read[1])),
                       noise_floor=float(np.hypot(chain.noise_rms, chain.adc_lsb / np.sqrt(12.0))))

    def trial(self, command, task: Task, *, feedback: FeedbackLaw | None = None, channels=None) -> Trial:
        u_ff = np.asarray(command, dtype=float)
        noise = self.chain.noise_rms * iteration_rng(self.seed, task.iteration).standard_normal(u_ff.size)
        if feedback is None:
            y, u, clipped, sat = open_loop(self.chain, u_ff, noise)
        else:
            y, u, clipped, sat = closed_loop(self.chain, u_ff, task.r, noise, feedback.b, feedback.a)
        return Trial(u=u, y=y, clipped=clipped, saturated=sat)
