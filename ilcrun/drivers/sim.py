"""The simulated rig: a faithful model of a DAQ + amplifier + actuator + sensor chain."""

from __future__ import annotations

import numpy as np

from ilcrun.drivers.base import Driver, FeedbackLaw, Trial
from ilcrun.drivers.kernel import Chain, closed_loop, open_loop


class SimulatedRig(Driver):
    """A rig profile simulated block by block (see :mod:`ilcrun.drivers.kernel`).

    Parameters
    ----------
    profile : dict
        A validated rig profile (:func:`ilcrun.drivers.profile.load_profile`).
    """

    simulated = True

    name = "sim"

    def __init__(self, profile: dict):
        self.profile = profile
        self.fs_hz = float(profile["fs_hz"])
        self.chain = Chain.from_profile(profile)
        self.command_quantum_v = self.chain.dac_lsb

    @property
    def noise_floor_v(self) -> float:
        """sqrt(sensor noise^2 + ADC quantization noise^2), in sensor volts."""
        return float(np.hypot(self.chain.noise_rms, self.chain.adc_lsb / np.sqrt(12.0)))

    def _trial(self, u_ff, *, reference=None, feedback: FeedbackLaw | None = None, rng=None) -> Trial:
        u_ff = np.asarray(u_ff, dtype=float)
        rng = rng if rng is not None else np.random.default_rng(0)
        noise = self.chain.noise_rms * rng.standard_normal(u_ff.size)
        if feedback is None:
            y, u, clipped, sat = open_loop(self.chain, u_ff, noise)
        else:
            if reference is None:
                raise ValueError("a closed-loop trial needs the reference")
            y, u, clipped, sat = closed_loop(self.chain, u_ff, reference, noise, feedback.b, feedback.a)
        return Trial(u=u, y=y, clipped=clipped, saturated=sat)
