"""The simulation kernel: one place for the sample-by-sample physics of a simulated rig.

Chain per sample n (Lee 2008 section 2, Feng 2017 section IV.A)::

    command ─► limits (range, slew) ─► DAC (bits, range) ─► amplifier (gain, limits)
            ─► hysteresis (Bouc-Wen or Prandtl-Ishlinskii) ─► plant P(z) (strictly proper) ─► sensor (gain, offset, noise)
            ─► ADC (bits, range) ─► measured y(n)

With a feedback law C(z) the command is ``u(n) = u_ff(n) + C(z)[r(n) - y(n)]``,
closed inside the trial; the plant is strictly proper, so y(n) depends only on
commands before n and the loop has no algebraic loop.

:func:`open_loop` is vectorized (``scipy.signal.lfilter``) except for the two
recursions that cannot be (the slew limit and the hysteresis);
:func:`closed_loop` steps sample by sample through :func:`closed_loop_kernel`.
The loop kernels (:func:`closed_loop_kernel`, :func:`slew_limit_kernel`,
:func:`bouc_wen_kernel`, :func:`play_hysteresis_kernel`) are plain loops over float
arrays compiled by ``numba.njit(cache=True)``: compiled on first use, then loaded
from numba's on-disk cache (``__pycache__`` beside this file, or the user's cache
folder when that is not writable; ``NUMBA_CACHE_DIR`` overrides both). Each keeps its
Python definition as ``.py_func``. One kernel serves every rig.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import numba


@dataclass(frozen=True)
class Chain:
    """Numeric parameters of a simulated rig, built once from a validated profile."""

    b: np.ndarray            # plant numerator in z^-1, a[0] = 1, includes gain, delay and extra modes
    a: np.ndarray
    dac_bits: int
    dac_lo: float
    dac_hi: float
    adc_bits: int
    adc_lo: float
    adc_hi: float
    amp_gain: float
    amp_lo: float
    amp_hi: float
    sensor_gain: float
    sensor_offset: float
    noise_rms: float
    cmd_lo: float
    cmd_hi: float
    slew_step: float         # largest command change per sample in DAC volts (inf: none)
    hyst: np.ndarray         # [0] none; [1, alpha, beta, gamma] Bouc-Wen; [2, n, w0, r_1..r_n, w_1..w_n] plays

    @classmethod
    def from_profile(cls, prof: dict) -> "Chain":
        pl = prof["plant"]
        b = np.asarray(pl["b"], float) * pl["gain"]
        a = np.asarray(pl["a"], float)
        for mode in pl.get("extra_modes") or []:
            # convolve, not polymul: polymul strips the leading zero of b (the plant's delay)
            b = np.convolve(b, np.asarray(mode["b"], float))
            a = np.convolve(a, np.asarray(mode["a"], float))
        if pl["delay_samples"]:
            b = np.concatenate([np.zeros(pl["delay_samples"]), b])
        b, a = b / a[0], a / a[0]
        n = max(b.size, a.size)
        b = np.pad(b, (0, n - b.size))
        a = np.pad(a, (0, n - a.size))
        hyst = hysteresis_vector(pl["hysteresis"])
        slew = prof["limits"]["slew_v_per_s"]
        return cls(
            b=b, a=a,
            dac_bits=prof["dac"]["bits"], dac_lo=prof["dac"]["range_v"][0], dac_hi=prof["dac"]["range_v"][1],
            adc_bits=prof["adc"]["bits"], adc_lo=prof["adc"]["range_v"][0], adc_hi=prof["adc"]["range_v"][1],
            amp_gain=prof["amplifier"]["gain"], amp_lo=prof["amplifier"]["limits_v"][0],
            amp_hi=prof["amplifier"]["limits_v"][1],
            sensor_gain=prof["sensor"]["gain_v_per_um"], sensor_offset=prof["sensor"]["offset_v"],
            noise_rms=prof["sensor"]["noise_v_rms"],
            cmd_lo=prof["limits"]["command_v"][0], cmd_hi=prof["limits"]["command_v"][1],
            slew_step=np.inf if slew is None else slew / prof["fs_hz"],
            hyst=hyst,
        )

    @property
    def adc_lsb(self) -> float:
        return (self.adc_hi - self.adc_lo) / (2 ** self.adc_bits - 1)

    @property
    def dac_lsb(self) -> float:
        return (self.dac_hi - self.dac_lo) / (2 ** self.dac_bits - 1)


def hysteresis_vector(h: dict) -> np.ndarray:
    """The ``hyst`` vector of :class:`Chain` for a profile's ``plant.hysteresis`` section."""
    if h["kind"] == "bouc_wen":
        return np.array([1.0, h["alpha"], h["beta"], h["gamma"]])
    if h["kind"] == "prandtl_ishlinskii":
        r, w = np.asarray(h["radii_v"], float), np.asarray(h["weights"], float)
        return np.concatenate(([2.0, r.size, 1.0 - w.sum()], r, w))
    return np.zeros(4)


def quantize(v, bits: int, lo: float, hi: float):
    """Ideal converter: clip to [lo, hi], round to the nearest of 2**bits codes; return volts."""
    lsb = (hi - lo) / (2 ** bits - 1)
    inv = 1.0 / lsb  # the closed-loop kernel multiplies by the same reciprocal
    code = np.clip(np.floor((np.asarray(v, float) - lo) * inv + 0.5), 0, 2 ** bits - 1)
    return lo + code * lsb


def limit_command(u, lo: float, hi: float, slew_step: float, u0: float = 0.0):
    """Clip a command to [lo, hi] and to a slew of ``slew_step`` per sample; return (u, n_clipped)."""
    u = np.asarray(u, float)
    out = np.clip(u, lo, hi)
    if np.isfinite(slew_step) and out.size and np.any(np.abs(np.diff(out, prepend=u0)) > slew_step):
        slew_limit_kernel(out, float(u0), float(slew_step))
    return out, int(np.count_nonzero(out != u))


@numba.njit(cache=True)
def slew_limit_kernel(out, u0, step):
    """In place: limit each sample's change from the previous (limited) one to +-step."""
    prev = u0
    for n in range(out.shape[0]):
        v = min(max(out[n], prev - step), prev + step)
        out[n] = v
        prev = v


@numba.njit(cache=True)
def bouc_wen_kernel(v, alpha, beta, gamma, h):
    """Fill ``h`` with the Bouc-Wen hysteresis state of the record ``v`` (see :func:`bouc_wen`)."""
    hp = 0.0
    vp = 0.0
    for n in range(v.shape[0]):
        dv = v[n] - vp
        m = (beta + abs(gamma)) * abs(dv)
        if m <= 1.0:
            hp = hp + alpha * dv - beta * abs(dv) * hp - gamma * dv * abs(hp)
        else:  # split the step (see bouc_wen)
            k = int(np.ceil(m))
            d = dv / k
            for _ in range(k):
                hp = hp + alpha * d - beta * abs(d) * hp - gamma * d * abs(hp)
        h[n] = hp
        vp = v[n]


def bouc_wen(v, alpha: float, beta: float, gamma: float):
    """Rate-independent Bouc-Wen hysteresis (exponent 1) on a voltage record; returns h(n).

    h(n) = h(n-1) + alpha dv - beta |dv| h(n-1) - gamma dv |h(n-1)|, dv = v(n) - v(n-1):
    the explicit step of dh = alpha dv - beta |dv| h - gamma dv |h|. A step moves h towards
    its asymptote alpha / (beta +- gamma) by the fraction m = (beta +- gamma) |dv|; for
    m > 1 it would overshoot (and for m > 2 grow without bound), so a sample whose
    (beta + |gamma|) |dv| exceeds 1 is taken in ceil of that many equal sub-steps. Commands
    slow enough for one step (every calibrated operating point) are not affected.
    """
    v = np.ascontiguousarray(v, float)
    h = np.empty_like(v)
    bouc_wen_kernel(v, float(alpha), float(beta), float(gamma), h)
    return h


@numba.njit(cache=True)
def play_hysteresis_kernel(v, hyst, out):
    """Fill ``out`` with the Prandtl-Ishlinskii output of the record ``v`` (see :func:`play_hysteresis`)."""
    n_play = int(hyst[1])
    play = np.zeros(max(n_play, 1))
    for n in range(v.shape[0]):
        vn = v[n]
        o = hyst[2] * vn
        for i in range(n_play):
            r = hyst[3 + i]
            p = min(max(play[i], vn - r), vn + r)
            play[i] = p
            o += hyst[3 + n_play + i] * p
        out[n] = o


def play_hysteresis(v, hyst):
    """Rate-independent Prandtl-Ishlinskii hysteresis on a voltage record: ``w0 v + sum_i w_i p_i``.

    ``p_i(n) = min(max(p_i(n-1), v(n) - r_i), v(n) + r_i)``, ``p_i = 0`` before the first
    sample; ``hyst`` = ``[2, n, w0, r_1..r_n, w_1..w_n]`` (:func:`hysteresis_vector`). Below
    the smallest radius a reversal is answered linearly, with gain ``w0``.
    """
    v = np.ascontiguousarray(v, float)
    out = np.empty_like(v)
    play_hysteresis_kernel(v, np.ascontiguousarray(hyst, float), out)
    return out


def open_loop(chain: Chain, u_ff, noise):
    """Vectorized open-loop trial; returns (y_v, u_applied_v, n_clipped, n_saturated)."""
    c = chain
    u, clipped = limit_command(u_ff, c.cmd_lo, c.cmd_hi, c.slew_step)
    v_dac = quantize(u, c.dac_bits, c.dac_lo, c.dac_hi)
    v_raw = c.amp_gain * v_dac
    v_amp = np.clip(v_raw, c.amp_lo, c.amp_hi)
    if c.hyst[0] == 1.0:
        v_amp = v_amp - bouc_wen(v_amp, c.hyst[1], c.hyst[2], c.hyst[3])
    elif c.hyst[0] == 2.0:
        v_amp = play_hysteresis(v_amp, c.hyst)
    from scipy.signal import lfilter

    x_um = lfilter(c.b, c.a, v_amp)
    v_s = c.sensor_offset + c.sensor_gain * x_um + noise
    y = quantize(v_s, c.adc_bits, c.adc_lo, c.adc_hi)
    sat = int(np.count_nonzero((v_raw != np.clip(v_raw, c.amp_lo, c.amp_hi)) | (v_s < c.adc_lo) | (v_s > c.adc_hi)))
    return y, v_dac, clipped, sat


@numba.njit(cache=True)
def closed_loop_kernel(u_ff, r, noise, b, a, cb, ca, p, hyst, y, u):
    """Sample-by-sample closed loop. Fills ``y`` (sensor V) and ``u`` (DAC V); returns [clipped, saturated].

    ``p`` = [dac_bits, dac_lo, dac_hi, adc_bits, adc_lo, adc_hi, amp_gain, amp_lo, amp_hi,
    sensor_gain, sensor_offset, cmd_lo, cmd_hi, slew_step]. ``b, a`` (a[0] = 1, b[0] = 0)
    is the plant and ``cb, ca`` (ca[0] = 1) the feedback law, both in direct form II
    transposed. ``hyst``: the hysteresis on the amplifier voltage (:func:`hysteresis_vector`).
    """
    n_s = u_ff.shape[0]
    nx = b.shape[0] - 1
    nc = cb.shape[0] - 1
    sx = np.zeros(max(nx, 1))
    sc = np.zeros(max(nc, 1))
    dac_lsb = (p[2] - p[1]) / (2.0 ** p[0] - 1.0)
    adc_lsb = (p[5] - p[4]) / (2.0 ** p[3] - 1.0)
    dac_inv = 1.0 / dac_lsb  # a multiply instead of a divide on the loop's critical path
    adc_inv = 1.0 / adc_lsb
    dac_max = 2.0 ** p[0] - 1.0
    adc_max = 2.0 ** p[3] - 1.0
    clipped = 0
    saturated = 0
    u_prev = 0.0
    h = 0.0
    v_prev = 0.0
    n_play = int(hyst[1]) if hyst[0] == 2.0 else 0
    play = np.zeros(max(n_play, 1))
    for n in range(n_s):
        # plant output at n from past inputs (strictly proper), sensor, ADC
        x = sx[0] if nx > 0 else 0.0
        vs = p[10] + p[9] * x + noise[n]
        if vs < p[4] or vs > p[5]:
            saturated += 1
        code = np.floor((vs - p[4]) * adc_inv + 0.5)
        code = min(max(code, 0.0), adc_max)
        yn = p[4] + code * adc_lsb
        y[n] = yn
        # feedback law on e = r - y (DF2T, direct term allowed)
        e = r[n] - yn
        fb = cb[0] * e + (sc[0] if nc > 0 else 0.0)
        for k in range(nc - 1):
            sc[k] = sc[k + 1] + cb[k + 1] * e - ca[k + 1] * fb
        if nc > 0:
            sc[nc - 1] = cb[nc] * e - ca[nc] * fb
        cmd = u_ff[n] + fb
        # limits at the driver boundary
        lim = min(max(cmd, p[11]), p[12])
        lim = min(max(lim, u_prev - p[13]), u_prev + p[13])
        if lim != cmd:
            clipped += 1
        u_prev = lim
        # DAC, amplifier
        code = np.floor((lim - p[1]) * dac_inv + 0.5)
        code = min(max(code, 0.0), dac_max)
        vd = p[1] + code * dac_lsb
        u[n] = vd
        va = p[6] * vd
        if va < p[7] or va > p[8]:
            saturated += 1
            va = min(max(va, p[7]), p[8])
        if hyst[0] == 1.0:      # Bouc-Wen
            dv = va - v_prev
            m = (hyst[2] + abs(hyst[3])) * abs(dv)
            if m <= 1.0:
                h = h + hyst[1] * dv - hyst[2] * abs(dv) * h - hyst[3] * dv * abs(h)
            else:  # split the step (see bouc_wen)
                k = int(np.ceil(m))
                d = dv / k
                for _ in range(k):
                    h = h + hyst[1] * d - hyst[2] * abs(d) * h - hyst[3] * d * abs(h)
            v_prev = va
            va = va - h
        elif hyst[0] == 2.0:    # Prandtl-Ishlinskii (as play_hysteresis_kernel)
            o = hyst[2] * va
            for i in range(n_play):
                rp = hyst[3 + i]
                pp = min(max(play[i], va - rp), va + rp)
                play[i] = pp
                o += hyst[3 + n_play + i] * pp
            va = o
        # plant state update with input va (DF2T, b[0] = 0)
        for k in range(nx - 1):
            sx[k] = sx[k + 1] + b[k + 1] * va - a[k + 1] * x
        if nx > 0:
            sx[nx - 1] = b[nx] * va - a[nx] * x
    return clipped, saturated


def kernel_params(c: Chain) -> np.ndarray:
    """The ``p`` vector of :func:`closed_loop_kernel` for a chain."""
    return np.array([c.dac_bits, c.dac_lo, c.dac_hi, c.adc_bits, c.adc_lo, c.adc_hi, c.amp_gain, c.amp_lo,
                     c.amp_hi, c.sensor_gain, c.sensor_offset, c.cmd_lo, c.cmd_hi, c.slew_step], float)


def closed_loop(chain: Chain, u_ff, r, noise, cb, ca):
    """Closed-loop trial under C(z) = cb/ca; returns (y_v, u_applied_v, n_clipped, n_saturated)."""
    c = chain
    cb = np.asarray(cb, float) / ca[0]
    ca = np.asarray(ca, float) / ca[0]
    m = max(cb.size, ca.size)
    cb, ca = np.pad(cb, (0, m - cb.size)), np.pad(ca, (0, m - ca.size))
    p = kernel_params(c)
    u_ff = np.ascontiguousarray(u_ff, float)
    y = np.empty_like(u_ff)
    u = np.empty_like(u_ff)
    clipped, sat = closed_loop_kernel(u_ff, np.ascontiguousarray(r, float), np.ascontiguousarray(noise, float),
                                      c.b, c.a, cb, ca, p, c.hyst, y, u)
    return y, u, int(clipped), int(sat)
