"""Linear time-varying (LTV) zero-phase Butterworth low-pass, Feng et al. 2017 section III.B.

Feng's moving-window scheme: pad the record with zeros, and for every sample k take
a window of ``window`` samples centred on k, forward-backward filter it
(``filtfilt``) with a Butterworth of cutoff ``Omega(k)`` (the bandwidth profile of
eq. 20), and keep the centre value. Done literally that costs one filtfilt of
``window`` samples per point, O(N W) (the tests do that as the reference).

:func:`ltv_zero_phase_butter` quantises the profile to
``resolution_hz`` and, for each distinct cutoff c, runs one forward-backward pass
over the span of samples that use c (plus ``window // 2`` samples either side),
keeping the output at those samples. Cost O(sum over cutoffs of span length),
at most O(N x number of distinct cutoffs).

Why the two agree. Let ``h_c`` be the impulse response of the one-way filter and
``T`` the lower-triangular Toeplitz matrix of ``h_c``. Forward-backward filtering
from rest (zero initial state, zero padding) is ``J T J T = T^T T``, the matrix with
entries ``K(k, j) = sum_{m >= max(k, j)} h_c(m - k) h_c(m - j)``. The windowed
filtfilt at k uses the same sum restricted to samples ``m, j`` in
``[k - W/2, k + W/2]``; the terms it drops all contain a factor ``h_c(l)`` with
``l > W/2``. So the two outputs differ by at most
``max|x| * sum_{l > W/2} |h_c(l)| * sum_l |h_c(l)|``: zero to rounding once the window
is longer than twice the decay of the slowest filter. The default window is chosen
that way (impulse response below 1e-10 of its peak), so the grouped filter is the windowed
filter up to ~1e-9 relative, not a different filter. Each per-cutoff operator
``T^T T`` is symmetric, which :func:`ltv_zero_phase_butter_adjoint` uses.

Ends: as in Feng (zeros added before and after the record), not the odd
extension of :func:`ilcrun.filters.zero_phase_butter`; away from the first and
last ``window // 2`` samples the two agree.
"""

from __future__ import annotations

import numpy as np


def _sos(cutoff_hz: float, fs_hz: float, order: int):
    from scipy.signal import butter

    return butter(int(order), cutoff_hz, fs=fs_hz, output="sos")


def default_window(min_cutoff_hz: float, fs_hz: float, order: int = 4, rel_tol: float = 1e-10) -> int:
    """Odd window length twice the decay time of the slowest filter (|h| < rel_tol * peak) plus one."""
    from scipy.signal import sosfilt

    sos = _sos(min_cutoff_hz, fs_hz, order)
    n = 64
    while True:
        imp = np.zeros(n)
        imp[0] = 1.0
        h = np.abs(sosfilt(sos, imp))
        big = np.flatnonzero(h > rel_tol * h.max())
        if big[-1] < n // 2 or n > 2**22:
            return 2 * int(big[-1] + 1) + 1
        n *= 2


def _fb(sos, x):
    """Forward-backward from rest: ``T^T T x``."""
    from scipy.signal import sosfilt

    return sosfilt(sos, sosfilt(sos, x)[::-1])[::-1]


def quantised_cutoff(cutoff_hz, resolution_hz: float | None = 1.0):
    """The cutoffs the filter designs: ``cutoff_hz`` rounded to ``resolution_hz`` (None or 0: as given)."""
    c = np.asarray(cutoff_hz, dtype=float)
    return np.round(c / resolution_hz) * resolution_hz if resolution_hz is not None and resolution_hz > 0 else c


def cutoff_problem(cutoff_hz, fs_hz: float, resolution_hz: float | None = 1.0) -> str | None:
    """Why a cutoff (or profile) cannot be designed at ``fs_hz`` - outside ``(0, fs / 2)`` once
    quantised (:func:`quantised_cutoff`) - or None when it can. For checks before filtering."""
    q = quantised_cutoff(cutoff_hz, resolution_hz)
    if np.any(q <= 0) or np.any(q >= fs_hz / 2):
        return (f"must lie in (0, {fs_hz / 2:g}) Hz, below the Nyquist frequency at fs = {fs_hz:g} Hz"
                + (f", after rounding to {resolution_hz:g} Hz" if resolution_hz else ""))
    return None


def _prepare(n: int, cutoff_hz_profile, fs_hz: float, order: int, window, resolution_hz: float):
    prof = np.broadcast_to(np.asarray(cutoff_hz_profile, dtype=float), (n,))
    problem = cutoff_problem(prof, fs_hz, resolution_hz)
    if problem is not None:
        raise ValueError(f"cutoff profile {problem}")
    prof = quantised_cutoff(prof, resolution_hz)
    if window is None:
        window = default_window(float(prof.min()), fs_hz, order)
    window = int(window)
    if window < 3:
        raise ValueError("window must be at least 3 samples")
    if window % 2 == 0:
        window += 1
    levels, inverse = _levels(prof)
    return prof, window, levels, inverse


def _levels(prof: np.ndarray):
    """``np.unique(prof, return_inverse=True)`` for a piecewise-constant profile.

    Sorting all N samples (0.2 s at N = 1e6) is not needed: the distinct values are
    those at the starts of constant runs, and each sample's index among them is a
    binary search over those few values.
    """
    starts = np.flatnonzero(prof[1:] != prof[:-1]) + 1
    levels = np.unique(np.concatenate([prof[:1], prof[starts]]))
    return levels, np.searchsorted(levels, prof)


def _groups(n, levels, inverse, half):
    """Per distinct cutoff: (cutoff, indices, span start, span stop) with ``half`` samples of margin."""
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(len(levels) + 1))
    for g, c in enumerate(levels):
        idx = order[bounds[g]:bounds[g + 1]]
        yield c, idx, max(0, idx[0] - half), min(n, idx[-1] + half + 1)


def _span_fb(sos, seg, half):
    """Forward-backward over ``seg`` padded with ``half`` zeros each side; the unpadded part back."""
    padded = np.concatenate([np.zeros(half), seg, np.zeros(half)])
    return _fb(sos, padded)[half:half + seg.size]


def ltv_zero_phase_butter(x, cutoff_hz_profile, fs_hz: float, order: int = 4, window: int | None = None,
                          resolution_hz: float | None = 1.0):
    """Zero-phase LTV Butterworth low-pass of Feng et al. 2017 section III.B (``Q_LTV``, eq. 21).

    ``y(k) = [filtfilt_{Omega(k)}(x restricted to a window around k)](k)``, zero padded.

    Parameters
    ----------
    x : array_like, shape (N,)
    cutoff_hz_profile : float or array_like, shape (N,)
        ``Omega(k)`` in Hz (eq. 20), each in (0, fs_hz/2).
    fs_hz : float
        Sample rate in Hz.
    order : int
        One-way Butterworth order (magnitude of each zero-phase pass ``|H|^2``).
    window : int, optional
        Moving-window length in samples (made odd). Default: long enough that the
        slowest filter's impulse response has decayed to 1e-10 (:func:`default_window`).
    resolution_hz : float or None
        Quantisation of the profile before grouping (1 Hz default); None keeps it exact.
    One pass per distinct cutoff (see the module docstring); never forms an N x N matrix; memory O(N + window).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError("x must be 1-D")
    n = x.size
    prof, window, levels, inverse = _prepare(n, cutoff_hz_profile, fs_hz, order, window, resolution_hz)
    half = window // 2
    sos_by_level = [_sos(c, fs_hz, order) for c in levels]
    y = np.empty(n)
    for g, (c, idx, lo, hi) in enumerate(_groups(n, levels, inverse, half)):
        seg_out = _span_fb(sos_by_level[g], x[lo:hi], half)
        y[idx] = seg_out[idx - lo]
    return y


def ltv_zero_phase_butter_adjoint(x, cutoff_hz_profile, fs_hz: float, order: int = 4, window: int | None = None,
                                  resolution_hz: float | None = 1.0):
    """Transpose of :func:`ltv_zero_phase_butter` as a matrix, without forming it.

    The grouped filter is ``Q = sum_c D_c F_c`` with ``D_c`` the 0/1 diagonal selecting the
    samples of cutoff c and ``F_c`` the symmetric forward-backward pass over their span, so
    ``Q^T x = sum_c F_c (D_c x)``.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    prof, window, levels, inverse = _prepare(n, cutoff_hz_profile, fs_hz, order, window, resolution_hz)
    half = window // 2
    y = np.zeros(n)
    for c, idx, lo, hi in _groups(n, levels, inverse, half):
        seg = np.zeros(hi - lo)
        seg[idx - lo] = x[idx]
        y[lo:hi] += _span_fb(_sos(c, fs_hz, order), seg, half)
    return y
