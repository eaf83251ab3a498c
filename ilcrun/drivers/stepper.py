"""Simulated piezo-stepper actuator (Aarnoudse 2019, ch. 1 and 4).

Mechanics (section 1.1, Fig. 1.1-1.3)
-------------------------------------
Two groups, each one clamp (longitudinal) element and shear elements. The
standard waveforms (:func:`standard_waveforms`, Fig. 1.3) map the commutation
angle to four channel voltages:

* clamps: trapezoids between ``clamp_v = (-150, 150)`` V; both half extended
  (0 V) at ``alpha = 0`` and ``pi``; clamp 1 fully extended on ``[pi/3, 2pi/3]``
  and retracted on ``[4pi/3, 5pi/3]``, clamp 2 the opposite (the five parts of
  section 1.1.1; linear ramps in between are the gray take-over regions);
* shears: ramp from -150 V to +150 V over the ``5 pi / 3`` rad in which their
  group can hold the mover, and reset during the ``pi / 3`` in which their clamp
  is retracted (group 1 on ``[4pi/3, 5pi/3]``, group 2 on ``[pi/3, 2pi/3]``),
  so the connected shears always move with the same rate ``300 V / (5pi/3)``
  (eq. 1.4) and the combined input ``u_s`` rises 360 V per step.

Contact follows the clamp voltage with the sitoff/liftoff voltages of Table 4.1
(group 1: -9.5 / -20.5 V, group 2: -16 / -23.5 V): a group engages when its
clamp rises above sitoff and releases when it falls below liftoff (a relay,
vectorised with running maxima of crossing indices). The mover follows the
displacement of the engaged shears (both engaged: their mean; none: it stays).

Shear gain. The thesis gives ``G^-1 = 1.67e8 V/m`` and a movement rate of
3.4e-7 m/rad (section 5.1); these agree with each other (``6.0e-9 m/V x 300 V /
(5pi/3)``) but not with the quoted "3.0e-6 m per 250 V" (1.2e-8 m/V), which
would give 6.9e-7 m/rad. The internally consistent value ``G = 6e-9 m/V`` is
used as the nominal model ``h0`` (:data:`H0_M_PER_V`). The simulated gain is
set by ``step_um``, the step with standard waveforms in the limit of low drive
frequency and without hysteresis: ``G_sim = step_um 1e-6 / 360 V``.

Rate dependence (section 4.5, Fig. 4.13): the shear displacement is multiplied
by ``k(f) = 1 - rate_kappa (1 - exp(-|f| / rate_fc_hz))`` - the step falls
slightly as the drive frequency rises and the effect flattens above ~20 Hz
(the thesis' 20-35 Hz runs converge closer to monotonically).

Shear hysteresis (section 4.1, Fig. 4.2): a rate-independent Prandtl-Ishlinskii
operator ``H[s] = w0 s + sum_i w_i P_{r_i}[s]`` with play operators of radii
``hyst_radii_v``. The play recursion ``p_n = clip(p_{n-1}, s_n - r, s_n + r)``
runs sample by sample in the compiled trial (:func:`shear_position_kernel`). The
play states start as if the current branch had been running since the last reversal.

Disturbance (ch. 4). A tilted clamp (Fig. 4.8, section 4.3) displaces the
mover at the sitoff and liftoff moments: ``d(alpha) = sum_k A_k S(wrap(alpha -
alpha_k))`` with periodic smooth steps ``S(x) = (1 + tanh((x - lag) / w)) / 2 -
x / (2 pi)``, ``x`` wrapped to ``(-pi, pi]``, just after (in time) each event angle
``alpha_k`` found from the clamp waveforms and Table 4.1. ``sum A_k = 0``, so the
ramps cancel and ``d`` is smooth and repeats every step. The largest displacement
follows the sitoff of group 1, a slightly smaller one that of group 2 (section
4.3). For negative drive frequency the same clamp events happen at ``pi -
alpha_k`` and the disturbance is ``d_neg(alpha) = -d_pos(pi - alpha)``: the
alpha-velocity ``dd/dalpha`` flipped over the y-axis and shifted by pi equals the
positive one (section 4.4, Fig. 4.11), so a compensation learned for one sign
does not fit the other. In walking the engaging group additionally slips during
take-over: the shear displacement is scaled by ``1 + m(alpha)`` with bumps at the
sitoff angles whose amplitudes differ per direction (``slip_pos``, ``slip_neg``),
larger for positive drive frequency (Fig. 4.12); during clamping the shears do not
move, so the slip has no effect there.

Sensor (section 4.2): an encoder of ``encoder_resolution_nm`` sampled at
``fs_hz = 10 kHz`` after additive white noise of ``noise_nm`` (std).

Calibration (only against the thesis' open-loop figures)
--------------------------------------------------------
With the error of Definitions 1.1/1.2 re-zeroed per step
(:func:`ilcrun.controllers.waveform_enhancement.tracking_error`):

* tilt amplitudes so that open-loop clamping at 1-15 Hz gives RMS(e) near
  2.0e-7 m (Table 5.2, basis-function ILC, clamping) with the shape of Fig. 4.4:
  near-square, high between the take-overs at ``alpha ~ 0`` and ``alpha ~ pi``;
* ``step_um``, the hysteresis weights and the slip so that open-loop walking at
  1 Hz against ``c_r = 3e-7 m/rad`` gives RMS(e) near 3.5e-7 m and a deviation
  from a per-step trend line near 7.5e-8 m (Table 5.2: 3.5e-7 and 7.4-7.7e-8);
* ``rate_kappa``, ``rate_fc_hz`` so that the slope falls by a few percent from
  1 to 10 Hz (Fig. 4.13b) and the 1-9 Hz slope spread is of the order of the
  thesis' converged walking error (5.5e-8 m, which it attributes to this slope).

Result with the defaults (3 steps, seed 0): clamping RMS(e) 2.03e-7 m at 1, 9
and 30 Hz; walking at 1 Hz RMS(e) 3.55e-7 m, trend-line deviation 8.1e-8 m,
slope 3.56e-7 m/rad (1 Hz) falling to 3.36e-7 (9 Hz) and 3.24e-7 (30 Hz). To
reach 3.5e-7 with a per-step error the open-loop slope must sit ~19 % above
``c_r``; the thesis does not give the measured slope, so this is a fitted
choice, not a thesis number. Negative walking: RMS(e) 2.0e-7, trend 7.4e-8
(smaller than positive, section 4.2.2). The bands are asserted in
``tests/test_stepper.py``. ILC outcomes were not used for tuning.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from ilcrun._arrays import freeze, frozen, same_bits
from ilcrun.commutation import same_angle_samples

TWO_PI = 2.0 * np.pi
#: Nominal shear gain of the thesis, G = 1 / 1.67e8 m/V (section 5.1).
H0_M_PER_V = 1.0 / 1.67e8
#: Reference slope for walking, c_r [m/rad] (section 5.1).
C_R_M_PER_RAD = 3.0e-7
CHANNELS = ("clamp1", "shear1", "clamp2", "shear2")


@dataclass(frozen=True)
class StepperParams:
    """Parameters of :class:`PiezoStepper`; units in the names or comments."""

    fs_hz: float = 10_000.0                 # encoder sample rate
    step_um: float = 2.10                   # step at low drive frequency, no hysteresis [um]
    shear_v: tuple = (-150.0, 150.0)        # standard shear waveform range [V]
    clamp_v: tuple = (-150.0, 150.0)        # standard clamp waveform range [V]
    shear_limit_v: tuple = (-250.0, 250.0)  # amplifier limits, applied voltages are clipped [V]
    clamp_limit_v: tuple = (-250.0, 250.0)
    sitoff_v: tuple = (-9.5, -16.0)         # Table 4.1, groups 1 and 2 [V]
    liftoff_v: tuple = (-20.5, -23.5)       # Table 4.1 [V]
    # rate dependence of the step (section 4.5)
    rate_kappa: float = 0.10                # relative step loss at high drive frequency
    rate_fc_hz: float = 8.0                 # corner of the rate dependence [Hz]
    # Prandtl-Ishlinskii shear hysteresis (section 4.1); weights normalised to sum 1 with w0
    hyst_w0: float = 0.70
    hyst_radii_v: tuple = (8.0, 25.0, 60.0)
    hyst_weights: tuple = (0.14, 0.10, 0.06)
    # tilted-clamp disturbance (sections 4.3-4.4), displacement at each event [m]
    tilt_sitoff_m: tuple = (2.0e-7, -1.75e-7)   # after sitoff of groups 1, 2
    tilt_liftoff_m: tuple = (-1.35e-7, 1.1e-7)  # after liftoff of groups 1, 2 (sum of all = 0)
    tilt_width_rad: float = 0.10
    tilt_lag_rad: float = 0.20
    # take-over slip during walking: relative gain change at sitoff of groups 1, 2
    slip_pos: tuple = (1.0, 1.0)
    slip_neg: tuple = (-0.9, -0.6)
    slip_width_rad: float = 0.12
    # sensor
    encoder_resolution_nm: float = 1.0
    noise_nm: float = 1.0

    def __post_init__(self):
        total = sum(self.tilt_sitoff_m) + sum(self.tilt_liftoff_m)
        if abs(total) > 1e-15:
            raise ValueError(f"tilt displacements must sum to zero to repeat every step, sum={total:g} m")
        if len(self.hyst_radii_v) != len(self.hyst_weights):
            raise ValueError("hyst_radii_v and hyst_weights must have equal length")
        if any(r < 0 for r in self.hyst_radii_v):
            raise ValueError(f"hyst_radii_v must be non-negative, got {self.hyst_radii_v}")
        if self.encoder_resolution_nm < 0 or self.noise_nm < 0:
            raise ValueError("encoder resolution and noise must be non-negative")

    @property
    def shear_gain_m_per_v(self) -> float:
        """Simulated shear gain [m/V]: a step moves the combined input by 1.2 x span (360 V)."""
        lo, hi = self.shear_v
        return self.step_um * 1e-6 / (1.2 * (hi - lo))


def waveform_tables(params: StepperParams | None = None):
    """Knots and voltages of the four standard waveforms of Fig. 1.3 on ``[0, 2 pi]``.

    Returns ``(xp, fp)``: one ``(knot angles, volts)`` pair per channel of
    :data:`CHANNELS`, each the corners of a piecewise-linear, 2 pi-periodic waveform.
    """
    p = params or StepperParams()
    cl, ch = p.clamp_v
    cm = 0.5 * (cl + ch)
    third = np.pi / 3.0
    knots = np.array([0, 1, 2, 4, 5, 6]) * third
    sl, sh = p.shear_v
    span = sh - sl
    xp = {"clamp1": knots, "clamp2": knots,
          "shear1": np.array([0, 4 * third, 5 * third, TWO_PI]),
          "shear2": np.array([0, third, 2 * third, TWO_PI])}
    fp = {"clamp1": np.array([cm, ch, ch, cl, cl, cm]), "clamp2": np.array([cm, cl, cl, ch, ch, cm]),
          "shear1": np.array([sl + span / 5, sh, sl, sl + span / 5]),
          "shear2": np.array([sl + 4 * span / 5, sh, sl, sl + 4 * span / 5])}
    return [xp[c] for c in CHANNELS], [fp[c] for c in CHANNELS]


def standard_waveforms(alpha, params: StepperParams | None = None, channels=CHANNELS):
    """Standard clamp and shear voltages of Fig. 1.3 at angles ``alpha`` [rad].

    Returns ``{"clamp1", "shear1", "clamp2", "shear2"}`` -> volts (periodic in alpha):
    ``np.interp(np.mod(alpha, 2 pi), knots, volts)`` per channel
    (:func:`waveform_tables`); ``channels`` selects some of them.
    """
    tables = dict(zip(CHANNELS, zip(*waveform_tables(params))))
    xp, fp = [tables[c][0] for c in channels], [tables[c][1] for c in channels]
    alpha = np.asarray(alpha, dtype=float)
    a = np.mod(alpha, TWO_PI)
    return {c: np.interp(a, x, f) for c, x, f in zip(channels, xp, fp)}


def experiment_voltages(alpha, mode: str, s_comp=None, params: StepperParams | None = None, standard=None):
    """Channel voltages for a walking (Definition 1.1) or clamping (Definition 1.2) run.

    ``s_comp = (s_comp1, s_comp2)`` (volts, per sample) are added to the shear
    channels (waveform enhancement, section 5.1.1); for clamping the standard
    shear input is 0 V. ``standard``: :func:`standard_waveforms` of ``alpha`` and
    ``params`` when the caller has them (not modified).
    """
    v = dict(standard) if standard is not None else standard_waveforms(alpha, params)
    if mode == "clamping":
        v["shear1"] = np.zeros_like(v["shear1"])
        v["shear2"] = np.zeros_like(v["shear2"])
    elif mode != "walking":
        raise ValueError(f"mode must be 'walking' or 'clamping', got {mode!r}")
    if s_comp is not None:
        v["shear1"] = v["shear1"] + np.asarray(s_comp[0], float)
        v["shear2"] = v["shear2"] + np.asarray(s_comp[1], float)
    return v


def contact_relay(v, on_v: float, off_v: float):
    """Contact state of a clamp: on above ``on_v`` (sitoff), off below ``off_v`` (liftoff).

    Before any crossing the clamp is in contact unless retracted past liftoff; a sample
    that reaches both thresholds (only if ``on_v <= off_v``) counts as off. Vectorised with
    running maxima of the crossing indices; the trial runs the same relay sample by sample
    inside :func:`shear_position_kernel`.
    """
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return np.zeros(0, dtype=bool)
    idx = np.arange(v.size)
    last_on = np.maximum.accumulate(np.where(v >= on_v, idx, -1))
    last_off = np.maximum.accumulate(np.where(v <= off_v, idx, -1))
    init = bool(v[0] > off_v)  # before any crossing: in contact unless retracted past liftoff
    never = (last_on < 0) & (last_off < 0)
    return np.where(never, init, last_on > last_off)


def contact_events(params: StepperParams | None = None, direction: int = 1, n: int = 200_001):
    """Angles [rad, in [0, 2pi)] of sitoff and liftoff of both groups for one direction.

    Found on the standard clamp waveforms and the voltages of Table 4.1.
    Returns ``{"sitoff1", "liftoff1", "sitoff2", "liftoff2"}``; the last few parameter
    sets' answers are kept (every simulated rig of a sweep asks for the same ones).
    """
    return dict(_contact_events(params or StepperParams(), int(np.sign(direction) or 1), int(n)))


@functools.lru_cache(maxsize=8)
def _contact_events(p: StepperParams, direction: int, n: int):
    a = np.linspace(0.0, 2.0 * TWO_PI, n)
    if direction < 0:
        a = -a
    w = standard_waveforms(a, p, channels=("clamp1", "clamp2"))
    out = {}
    for g in (1, 2):
        c = contact_relay(w[f"clamp{g}"], p.sitoff_v[g - 1], p.liftoff_v[g - 1])
        second = np.abs(a) >= TWO_PI  # skip the start-up transient
        on = np.flatnonzero(np.diff(c.astype(int)) == 1) + 1
        off = np.flatnonzero(np.diff(c.astype(int)) == -1) + 1
        on = on[second[on]]
        off = off[second[off]]
        if not (on.size and off.size):
            w_g = w[f"clamp{g}"]
            raise ValueError(f"clamp {g} never {'holds' if not on.size else 'releases'} the mover: its standard "
                             f"waveform ({w_g.min():g} to {w_g.max():g} V) does not reach sitoff "
                             f"{p.sitoff_v[g - 1]:g} V and liftoff {p.liftoff_v[g - 1]:g} V every step")
        out[f"sitoff{g}"] = float(np.mod(a[on[0]], TWO_PI))
        out[f"liftoff{g}"] = float(np.mod(a[off[0]], TWO_PI))
    return tuple(out.items())


def _wrap_pm_pi(x):
    return np.mod(x + np.pi, TWO_PI) - np.pi


def angle_offsets(alpha, centres):
    """``wrap(alpha - c_k)`` to ``[-pi, pi)`` for each angle ``c_k`` of ``centres``: shape ``(K, N)``."""
    a = np.asarray(alpha, dtype=float).reshape(-1)
    c = np.asarray(centres, dtype=float).reshape(-1, 1)
    return _wrap_pm_pi(a[None, :] - c)


@numba.njit(cache=True)
def shear_position_kernel(shear1, shear2, clamp1, clamp2, limits, relays, radii, weights, w0, p0, gain, d, out):
    """The mover position of :meth:`PiezoStepper.simulate` in one pass over the samples.

    Per sample ``n``: the amplifier limits (``limits = (shear low, shear high, clamp low,
    clamp high)`` [V], ``min(max(v, low), high)``), the contact relays of both clamps
    (``relays = (sitoff 1, liftoff 1, sitoff 2, liftoff 2)`` [V], as :func:`contact_relay`),
    the play operators of both shears ``p = clip(p, s - r, s + r)`` (``p0``: (2, R) states
    before sample 0), the Prandtl-Ishlinskii output ``h = w0 s + w_1 p_1 + ... + w_R p_R``
    and its increment ``dh_n = h_n - h_{n-1}`` (``h_{-1}`` the first limited voltage). The
    mover follows the mean increment of the engaged groups (weights ``w_g = c_g / (c_1 +
    c_2)``, 0 with no contact) times the shear gain, plus the tilt relative to its first
    sample: ``out = cumsum(gain (w_1 dh_1 + w_2 dh_2)) + d - d[0]`` (section 1.1).
    """
    n_r = radii.size
    p1 = np.empty(n_r)
    p2 = np.empty(n_r)
    for j in range(n_r):
        p1[j] = p0[0, j]
        p2[j] = p0[1, j]
    s_lo, s_hi, c_lo, c_hi = limits[0], limits[1], limits[2], limits[3]
    on1, off1, on2, off2 = relays[0], relays[1], relays[2], relays[3]
    st1 = min(max(clamp1[0], c_lo), c_hi) > off1
    st2 = min(max(clamp2[0], c_lo), c_hi) > off2
    h1_prev = min(max(shear1[0], s_lo), s_hi)
    h2_prev = min(max(shear2[0], s_lo), s_hi)
    acc = 0.0
    d0 = d[0]
    for i in range(shear1.size):
        v = min(max(clamp1[i], c_lo), c_hi)
        if v <= off1:
            st1 = False
        elif v >= on1:
            st1 = True
        v = min(max(clamp2[i], c_lo), c_hi)
        if v <= off2:
            st2 = False
        elif v >= on2:
            st2 = True
        s1 = min(max(shear1[i], s_lo), s_hi)
        s2 = min(max(shear2[i], s_lo), s_hi)
        h1 = w0 * s1
        h2 = w0 * s2
        for j in range(n_r):
            rj = radii[j]
            q1 = min(max(p1[j], s1 - rj), s1 + rj)
            q2 = min(max(p2[j], s2 - rj), s2 + rj)
            p1[j] = q1
            p2[j] = q2
            h1 += weights[j] * q1
            h2 += weights[j] * q2
        dh1 = h1 - h1_prev
        dh2 = h2 - h2_prev
        h1_prev = h1
        h2_prev = h2
        # w_g = c_g / (c_1 + c_2), selected: the quotients are exact (1, 1/2, 0)
        if st1:
            w1 = 0.5 if st2 else 1.0
            w2 = 0.5 if st2 else 0.0
        else:
            w1 = 0.0
            w2 = 1.0 if st2 else 0.0
        x = gain[i] * (w1 * dh1 + w2 * dh2)
        acc = x if i == 0 else acc + x
        out[i] = (acc + d[i]) - d0
    return out



def _broadcast(x, shape):
    """``x`` as floats of ``shape``: the array itself when it has that shape (so caches find it again)."""
    x = np.asarray(x, dtype=float)
    return x if x.shape == shape else np.broadcast_to(x, shape)


class RecordCache:
    """Values computed from an angle record alone, kept for the last ``size`` records.

    A trial that repeats a record sample for sample (the same drive profile, e.g. the
    two iterations per frequency of Figs. 5.2-5.12) reuses them. :meth:`get` compares
    the key arrays exactly, so a reused value is the one its computation would give.
    """

    def __init__(self, size: int = 2):
        self.size = int(size)
        self._items: list = []      # (key arrays, value), newest first

    def get(self, keys, compute):
        """The value kept for the arrays ``keys``, else ``compute()`` (then kept).

        A read-only key (:func:`ilcrun._arrays.frozen`, as a task's angles are) is kept as it
        is and found again by identity; others are kept as copies and compared bit for bit.
        """
        for kept, value in self._items:
            if all(k is a or same_bits(k, a) for k, a in zip(kept, keys)):
                return value
        value = compute()
        self._items = [(tuple(a if frozen(a) else np.array(a) for a in keys), value)] + self._items[:self.size - 1]
        return value


class PiezoStepper:
    """Simulated piezo-stepper; see the module docstring for the model and calibration."""

    def __init__(self, params: StepperParams | None = None):
        self.params = params or StepperParams()
        self._events = contact_events(self.params, +1)
        self._angle_cache = RecordCache()       # angle_terms of the last two records
        self._waveform_cache = RecordCache()    # standard waveforms of the last two records
        self._shared_cache = RecordCache()      # same_angle_samples of the last two records

    # -- alpha-domain pieces ---------------------------------------------------
    def event_offsets(self, alpha):
        """``wrap(alpha - alpha_k)`` to ``[-pi, pi)`` for each contact event ``alpha_k`` (positive direction).

        Shared by :meth:`tilt_disturbance` and :meth:`slip_modulation` (``offsets=``), which
        otherwise each compute the ones they need.
        """
        names = list(self._events)
        x = angle_offsets(alpha, [self._events[n] for n in names])
        return dict(zip(names, x))

    def tilt_disturbance(self, alpha, direction: int = 1, offsets=None):
        """Tilted-clamp displacement ``d(alpha)`` [m] for drive direction ``sign(f)``.

        ``offsets``: :meth:`event_offsets` of ``alpha`` (used for ``direction > 0`` only).
        """
        p = self.params
        a = np.asarray(alpha, dtype=float)
        if direction < 0:
            return -self.tilt_disturbance(np.pi - a, +1)
        ev = self._events
        amps = {"sitoff1": p.tilt_sitoff_m[0], "sitoff2": p.tilt_sitoff_m[1],
                "liftoff1": p.tilt_liftoff_m[0], "liftoff2": p.tilt_liftoff_m[1]}
        d = np.zeros_like(a)
        for name, amp in amps.items():
            x = offsets[name] if offsets is not None else _wrap_pm_pi(a - ev[name])
            # periodic smooth step: tanh step minus its wrapped ramp, continuous at x = +-pi
            d += amp * (0.5 * (1.0 + np.tanh((x - p.tilt_lag_rad) / p.tilt_width_rad)) - x / TWO_PI)
        return d

    def slip_modulation(self, alpha, direction: int = 1, offsets=None):
        """Relative change ``m(alpha)`` of the shear gain during take-over (walking).

        ``offsets``: :meth:`event_offsets` of ``alpha`` (used for ``direction > 0`` only).
        """
        p = self.params
        a = np.asarray(alpha, dtype=float)
        if direction < 0:
            amps, ev = p.slip_neg, {k: np.pi - v for k, v in self._events.items()}
            sgn = -1.0
        else:
            amps, ev, sgn = p.slip_pos, self._events, 1.0
        if direction < 0:
            offsets = None
        m = np.zeros_like(a)
        for g, amp in zip((1, 2), amps):
            name = f"sitoff{g}"
            x = (offsets[name] if offsets is not None else _wrap_pm_pi(a - ev[name])) - sgn * p.tilt_lag_rad
            m += amp * np.exp(-0.5 * (x / p.slip_width_rad) ** 2)
        return m

    def rate_factor(self, drive_hz):
        """Step-size factor ``k(f)`` of section 4.5 (1 at 0 Hz, falling with |f|)."""
        p = self.params
        return 1.0 - p.rate_kappa * (1.0 - np.exp(-np.abs(np.asarray(drive_hz, float)) / p.rate_fc_hz))

    def _rate_factor_runs(self, f):
        """:meth:`rate_factor` of a record of frequencies, evaluated once per run of equal ones
        (a drive profile holds its frequency for many samples) and spread to the run."""
        f = np.asarray(f, dtype=float)
        flat = f.reshape(-1)
        first = np.flatnonzero(np.concatenate(([True], flat[1:] != flat[:-1])))
        if first.size > flat.size // 4:
            return self.rate_factor(f)
        return np.repeat(self.rate_factor(flat[first]), np.diff(np.append(first, flat.size))).reshape(f.shape)

    @staticmethod
    def _by_direction(fn, a, sign):
        """``fn(a, +1)`` where ``sign > 0``, else ``fn(a, -1)``; each evaluated only if needed."""
        if np.all(sign > 0):
            return fn(a, 1)
        if not np.any(sign > 0):
            return fn(a, -1)
        return np.where(sign > 0, fn(a, 1), fn(a, -1))

    def angle_terms(self, alpha, drive_hz, split=None):
        """``(gain, d)``: the shear gain ``G_sim k(f) (1 + m(alpha))`` [m/V] and the tilt ``d(alpha)`` [m].

        They depend on the angle record and the drive frequency only, not on the
        voltages, so the last two records' terms are kept and reused when a trial
        repeats a record sample for sample (the same drive profile). Within a record,
        steps sampled at the same angles share them (:meth:`_periodic`; ``split``: as there).
        """
        a = np.asarray(alpha, dtype=float)
        f = _broadcast(drive_hz, a.shape)
        return self._angle_cache.get((a, f), lambda: self._angle_terms(a, f, split))

    def _periodic(self, a, compute, split=None):
        """``compute(index)``: values that depend on each sample's angle mod 2 pi alone, computed
        once for the steps of ``a`` sampled at the same angles and spread to the others
        (:func:`ilcrun.controllers.waveform_enhancement.same_angle_samples`). ``compute``
        returns a tuple or dict of arrays. ``split``: ``(windows, groups)`` of ``a`` when the
        caller has them (a task's ``extras["windows"]`` and ``["groups"]``), else None."""
        windows, groups = split if split is not None else (None, None)
        shared = self._shared_cache.get(
            (a,), lambda: same_angle_samples(a, windows=windows, groups=groups) if a.ndim == 1 else None)
        if shared is None:
            return compute(slice(None))
        keep, take = shared
        out = compute(keep)
        if isinstance(out, dict):
            return {k: freeze(v[take]) for k, v in out.items()}
        return tuple(freeze(v[take]) for v in out)

    def _angle_terms(self, a, f, split=None):
        # the slip and the tilt depend on the angle (and the direction, one per iteration): 1 + m
        # and d are formed on the samples _periodic keeps; the rate factor on each sample's drive
        # frequency, which also sets the next sample's angle
        one_m, d = self._periodic(a, lambda k: self._gain_factor_and_tilt(a[k], f[k]), split)
        gain = self._rate_factor_runs(f)
        gain *= self.params.shear_gain_m_per_v
        gain *= one_m
        return freeze(gain), freeze(d)

    def _gain_factor_and_tilt(self, a, f):
        """``(1 + m(alpha), d(alpha))`` at angles ``a`` driven at frequencies ``f`` (their signs
        give the direction)."""
        m, d = self._slip_and_tilt(a, np.where(f >= 0, 1, -1))
        m += 1.0
        return m, d

    def _slip_and_tilt(self, a, sign):
        if np.all(sign > 0):  # the usual case: tilt and slip share the wrapped event offsets
            offsets = self.event_offsets(a)
            return self.slip_modulation(a, 1, offsets), self.tilt_disturbance(a, 1, offsets)
        return self._by_direction(self.slip_modulation, a, sign), self._by_direction(self.tilt_disturbance, a, sign)

    def standard_waveforms(self, alpha, split=None):
        """:func:`standard_waveforms` of ``alpha`` (read-only arrays), kept for the last two records.

        ``split``: the steps of ``alpha`` and their same-angle groups, as for :meth:`_periodic`."""
        a = np.asarray(alpha, dtype=float)
        compute = lambda k: {c: freeze(w) for c, w in standard_waveforms(a[k], self.params).items()}  # noqa: E731
        return dict(self._waveform_cache.get((a,), lambda: self._periodic(a, compute, split)))

    # -- the experiment ---------------------------------------------------------
    def _position(self, v, direction: int, gain, d):
        """The mover position of :meth:`simulate` by :func:`shear_position_kernel`."""
        p = self.params
        f8 = lambda x: np.ascontiguousarray(x, dtype=float)  # noqa: E731
        if p.hyst_radii_v:
            r, w, w0 = f8(p.hyst_radii_v), f8(p.hyst_weights), float(p.hyst_w0)
        else:                   # no hysteresis: h = s (w0 = 1 is exact)
            r, w, w0 = np.zeros(0), np.zeros(0), 1.0
        s0 = [min(max(float(v[c][0]), p.shear_limit_v[0]), p.shear_limit_v[1]) for c in ("shear1", "shear2")]
        p0 = np.array([[s - np.sign(direction or 1) * ri for ri in r] for s in s0]).reshape(2, r.size)
        limits = f8(tuple(p.shear_limit_v) + tuple(p.clamp_limit_v))
        relays = f8((p.sitoff_v[0], p.liftoff_v[0], p.sitoff_v[1], p.liftoff_v[1]))
        return shear_position_kernel(f8(v["shear1"]), f8(v["shear2"]), f8(v["clamp1"]), f8(v["clamp2"]),
                                     limits, relays, r, w, w0, p0, f8(gain), f8(d), np.empty(gain.size))

    def simulate(self, voltages, alpha, drive_hz, rng: np.random.Generator, counts: bool = False, split=None):
        """Mover position [m] at the encoder samples of one experiment.

        ``voltages``: dict with ``clamp1, shear1, clamp2, shear2`` [V] per sample;
        ``alpha`` [rad] and ``drive_hz`` [Hz] per sample (from
        :func:`ilcrun.commutation.alpha_trajectory`); ``rng`` draws the
        sensor noise. The position starts at 0 (Assumption 2.1). ``counts``: the position in
        encoder counts (``round(y / resolution)``, the encoder's own output) instead of metres.
        ``split``: ``(windows, groups)`` of ``alpha`` when the caller has them (see :meth:`_periodic`).
        """
        a = np.asarray(alpha, dtype=float)
        if a.ndim != 1:
            raise ValueError(f"alpha must be one record (1-D), got shape {a.shape}")
        f = _broadcast(drive_hz, a.shape)
        missing = [c for c in CHANNELS if c not in voltages]
        if missing:
            raise ValueError(f"missing voltage channels {missing}")
        v = {c: np.broadcast_to(np.asarray(voltages[c], dtype=float), a.shape) for c in CHANNELS}
        direction = 1 if np.mean(f) >= 0 else -1
        gain, d = self.angle_terms(a, f, split)
        y = self._position(v, direction, gain, d) if a.size else np.zeros(0)
        return self._encoder(y, rng, counts)

    def _encoder(self, y, rng, counts: bool):
        """The sensor of section 4.2 on the position ``y`` [m] (an array it may overwrite): plus
        the white noise, rounded to the encoder resolution; in m, or in counts if ``counts``."""
        p = self.params
        if p.noise_nm > 0:
            y += rng.normal(0.0, p.noise_nm * 1e-9, size=y.shape)
        if p.encoder_resolution_nm > 0:
            q = p.encoder_resolution_nm * 1e-9
            np.round(np.divide(y, q, out=y), out=y)
            if not counts:
                y *= q
        elif counts:
            raise ValueError("counts need an encoder resolution > 0")
        return y
