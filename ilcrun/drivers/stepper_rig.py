"""The ``stepper`` driver: a four-channel, open-loop piezo-stepper rig (Aarnoudse 2019).

Profile (``drivers/piezo-stepper.yaml``): the actuator parameters of
:class:`ilcrun.drivers.stepper.StepperParams` with units in the key names, the
voltage limits of the four amplifier channels and the encoder (resolution,
noise; sampled at ``fs_hz``, 10 kHz in the thesis).

One trial (:meth:`StepperRig.trial`) takes the learned compensating input
``command`` [V] and the task's commutation angle ``alpha`` and drive frequency
(``task.extras``, from the config's ``drive`` section, :class:`ilcrun.tasks.DriveTasks`)
and builds the channel voltages itself: the standard waveforms of Fig. 1.3 (shears
at 0 V for clamping, Definition 1.2) plus the compensation on the shear channels -
the per-channel waveforms of the learning law (``channels``, waveform enhancement
eq. 5.1) when it gives them, else ``command`` on both shears. The rig runs open
loop (``info.can_feedback`` is False). Every channel voltage is clipped to its
amplifier's ``limits_v``; ``clipped`` counts the samples on which any channel was
clipped. Nothing beyond the limits reaches the (simulated) amplifiers. The noise
of iteration i comes from the run's seed and i.

Returned: ``y`` = encoder position in counts (one count = ``resolution_nm``),
``u`` = the compensation ``u_ff``, and in ``channels`` the applied voltages
``clamp1, shear1, clamp2, shear2`` [V], ``alpha`` [rad] and ``drive_hz`` [Hz].
"""

from __future__ import annotations

import math

import numpy as np

from ilcrun.config.schema import Field, Section
from ilcrun.drivers.base import Driver, DriverInfo, Task, Trial, iteration_rng
from ilcrun.drivers.stepper import CHANNELS, PiezoStepper, StepperParams, contact_events, experiment_voltages

#: Voltages a stepper profile may name, in V (its amplifiers' range is below 1 kV).
MAX_VOLTS = 1e4
#: Displacements a stepper profile may name, in um.
MAX_UM = 1e3
_PAIR = lambda doc, lim=MAX_VOLTS: Field("floats", doc=doc, length=2, min=-lim, max=lim)  # noqa: E731

PROFILE_SCHEMA = Section({
    "name": Field("str", doc="profile name"),
    "description": Field("str", "", "what real setup this models, with its source"),
    "driver": Field("str", "stepper", "driver that runs this profile"),
    "fs_hz": Field("float", 10_000.0, "encoder sample rate in Hz", min=0, exclusive_min=True, max=1e7),
    "actuator": Section({
        "step_um": Field("float", 2.10, "step with standard waveforms, low drive frequency, no hysteresis [um]",
                         min=0, exclusive_min=True, max=MAX_UM),
        "shear_waveform_v": _PAIR("standard shear waveform range [low, high] in V"),
        "clamp_waveform_v": _PAIR("standard clamp waveform range [low, high] in V"),
        "sitoff_v": _PAIR("sitoff voltage of clamp groups 1, 2 in V (Table 4.1)"),
        "liftoff_v": _PAIR("liftoff voltage of clamp groups 1, 2 in V (Table 4.1)"),
        "rate_kappa": Field("float", 0.10, "relative step loss at high drive frequency (section 4.5)", min=0, max=1),
        "rate_fc_hz": Field("float", 8.0, "corner frequency of the rate dependence in Hz", min=0,
                            exclusive_min=True, max=1e6),
        "hysteresis_w0": Field("float", 0.70, "linear weight w0 of the Prandtl-Ishlinskii shear hysteresis "
                               "H = w0 s + sum w_i P_i (w0 + sum w_i <= 1)", min=0, exclusive_min=True, max=1),
        "hysteresis_radii_v": Field("floats", [8.0, 25.0, 60.0], "play-operator radii in V, each > 0",
                                    min=0, exclusive_min=True, max=MAX_VOLTS, max_length=100),
        "hysteresis_weights": Field("floats", [0.14, 0.10, 0.06], "play-operator weights, each in [0, 1]",
                                    min=0, max=1, max_length=100),
        "tilt_sitoff_um": _PAIR("tilted-clamp displacement after sitoff of groups 1, 2 in um", MAX_UM),
        "tilt_liftoff_um": _PAIR("tilted-clamp displacement after liftoff of groups 1, 2 in um", MAX_UM),
        "tilt_width_rad": Field("float", 0.10, "width of the tilt displacement edges in rad (at most pi)", min=0,
                                exclusive_min=True, max=math.pi),
        "tilt_lag_rad": Field("float", 0.20, "lag of the tilt displacement after its event in rad (at most pi)",
                              min=0, max=math.pi),
        "slip_positive": Field("floats", [1.0, 1.0], "take-over slip (relative gain change), groups 1, 2, f > 0; "
                               "each in [-1, 1]", length=2, min=-1, max=1),
        "slip_negative": Field("floats", [-0.9, -0.6], "take-over slip, groups 1, 2, f < 0; each in [-1, 1]",
                               length=2, min=-1, max=1),
        "slip_width_rad": Field("float", 0.12, "width of the take-over slip in rad (at most pi)", min=0,
                                exclusive_min=True, max=math.pi),
    }, doc="the simulated actuator (see ilcrun.drivers.stepper)"),
    "limits_v": Section({
        "clamp": _PAIR("allowed clamp voltages [low, high] in V; beyond: clipped and counted"),
        "shear": _PAIR("allowed shear voltages [low, high] in V; beyond: clipped and counted"),
    }, doc="amplifier voltage limits per channel"),
    "encoder": Section({
        "resolution_nm": Field("float", 1.0, "one count in nm", min=1e-6, max=1e6),
        "noise_nm": Field("float", 1.0, "white position noise before quantisation, std in nm", min=0, max=1e6),
    }, doc="the position encoder (sampled at fs_hz)"),
}, doc="a piezo-stepper rig profile")


def params_from_profile(prof: dict) -> StepperParams:
    """The :class:`StepperParams` a validated ``stepper`` profile describes."""
    a, lim, enc = prof["actuator"], prof["limits_v"], prof["encoder"]
    return StepperParams(
        fs_hz=prof["fs_hz"], step_um=a["step_um"], shear_v=tuple(a["shear_waveform_v"]),
        clamp_v=tuple(a["clamp_waveform_v"]), shear_limit_v=tuple(lim["shear"]), clamp_limit_v=tuple(lim["clamp"]),
        sitoff_v=tuple(a["sitoff_v"]), liftoff_v=tuple(a["liftoff_v"]), rate_kappa=a["rate_kappa"],
        rate_fc_hz=a["rate_fc_hz"], hyst_w0=a["hysteresis_w0"], hyst_radii_v=tuple(a["hysteresis_radii_v"]),
        hyst_weights=tuple(a["hysteresis_weights"]),
        tilt_sitoff_m=tuple(v / 1e6 for v in a["tilt_sitoff_um"]),
        tilt_liftoff_m=tuple(v / 1e6 for v in a["tilt_liftoff_um"]),
        tilt_width_rad=a["tilt_width_rad"], tilt_lag_rad=a["tilt_lag_rad"], slip_pos=tuple(a["slip_positive"]),
        slip_neg=tuple(a["slip_negative"]), slip_width_rad=a["slip_width_rad"],
        encoder_resolution_nm=enc["resolution_nm"], noise_nm=enc["noise_nm"])


class StepperRig(Driver):
    """Simulated piezo-stepper rig behind the driver protocol (see the module doc)."""

    name = "stepper"
    #: units of the extra channels of a trial (the run file's ``channels/``)
    channel_units = {**{c: ("V", f"applied voltage {c} (V)") for c in CHANNELS},
                     "alpha": ("rad", "commutation angle alpha (rad)"), "drive_hz": ("Hz", "drive frequency (Hz)")}
    simulated = True
    can_feedback = False
    PROFILE_SCHEMA = PROFILE_SCHEMA
    sensor_units = "counts"

    @classmethod
    def check_profile(cls, prof: dict, ctx) -> dict:
        a = prof["actuator"]
        with ctx.collecting():        # every failing check is reported
            for at in (("limits_v", "clamp"), ("limits_v", "shear"), ("actuator", "shear_waveform_v"),
                       ("actuator", "clamp_waveform_v")):
                lo, hi = prof[at[0]][at[1]]
                if not hi > lo:
                    ctx.report(ctx.error(at, f"high must exceed low, got [{lo:g}, {hi:g}]"))
            if abs(sum(a["tilt_sitoff_um"]) + sum(a["tilt_liftoff_um"])) > 1e-9:
                ctx.report(ctx.error(("actuator", "tilt_liftoff_um"), "the four tilt displacements must sum to 0 "
                                     "(the disturbance repeats every step)"))
            if len(a["hysteresis_radii_v"]) != len(a["hysteresis_weights"]):
                ctx.report(ctx.error(("actuator", "hysteresis_weights"), f"needs one weight per radius: "
                                     f"{len(a['hysteresis_weights'])} weights, {len(a['hysteresis_radii_v'])} in "
                                     f"actuator.hysteresis_radii_v"))
            elif a["hysteresis_w0"] + sum(a["hysteresis_weights"]) > 1 + 1e-9:
                ctx.report(ctx.error(("actuator", "hysteresis_w0"), f"w0 + sum of hysteresis_weights must be at "
                                     f"most 1, got {a['hysteresis_w0'] + sum(a['hysteresis_weights']):.6g}"))
        try:
            params = params_from_profile(prof)
        except ValueError as exc:
            raise ctx.error(("actuator",), str(exc)) from None
        try:        # both clamps must hold and release the mover once per step (Fig. 1.3)
            contact_events(params, +1)
        except ValueError as exc:
            raise ctx.error(("actuator", "sitoff_v"), f"{exc} (sitoff_v with actuator.liftoff_v and "
                                                      f"actuator.clamp_waveform_v)") from None
        return prof

    @classmethod
    def describe(cls, profile: dict) -> DriverInfo:
        """Encoder counts (one count = ``resolution_nm``); noise floor sqrt(noise^2 + resolution^2 / 12)
        in counts; the compensation itself has no range or slew limit (the channels have theirs)."""
        enc = profile["encoder"]
        return DriverInfo(fs_hz=float(profile["fs_hz"]), sensor_units=cls.sensor_units,
                          sensor_gain_per_um=1e-6 / (1e-9 * enc["resolution_nm"]),
                          noise_floor=float(np.hypot(enc["noise_nm"], enc["resolution_nm"] / np.sqrt(12.0))
                                            / enc["resolution_nm"]),
                          can_feedback=cls.can_feedback, simulated=cls.simulated)

    def __init__(self, profile: dict, *, seed: int = 0):
        super().__init__(profile)
        self.seed = int(seed)
        self.params = params_from_profile(profile)
        self.stepper = PiezoStepper(self.params)

    def voltages(self, u_ff, alpha, experiment: str, channels_ff: dict | None = None):
        """Channel voltages before the limits: standard waveforms plus the compensation."""
        u_ff = np.asarray(u_ff, dtype=float)
        if channels_ff:
            comp = (channels_ff["shear1"], channels_ff["shear2"])
        else:
            comp = (u_ff, u_ff)
        return experiment_voltages(alpha, experiment, comp, self.params)

    def trial(self, command, task: Task, *, feedback=None, channels=None) -> Trial:
        ex = task.extras
        if "alpha" not in ex:
            raise ValueError("the stepper driver needs a 'drive' section (commutation angle per sample)")
        alpha, drive_hz = ex["alpha"], ex["drive_hz"]
        v = self.voltages(command, alpha, ex["experiment"], channels)
        limited = np.zeros(alpha.size, dtype=bool)
        for c in CHANNELS:
            lo, hi = self.profile["limits_v"]["clamp" if c.startswith("clamp") else "shear"]
            limited |= (v[c] < lo) | (v[c] > hi)
            v[c] = np.clip(v[c], lo, hi)
        y = self.stepper.simulate(v, alpha, drive_hz, iteration_rng(self.seed, task.iteration), counts=True)
        channels = {c: v[c] for c in CHANNELS}
        channels.update(alpha=np.asarray(alpha, float), drive_hz=np.asarray(drive_hz, float))
        return Trial(u=np.asarray(command, float).copy(), y=y, clipped=int(limited.sum()), saturated=0,
                     channels=channels)
