"""Wavelet location of high-frequency error content (Feng et al. 2017, sec. III.A-B).

A ``p``-level discrete wavelet transform (DWT, ``pywt.wavedec``) splits the
error into approximation ``cA_p`` and details ``cD_1..cD_p`` whose nominal
sub-bands are given by Feng eq. (17)-(18).  The modulus maxima (eq. 19) of a
chosen detail ``cD_q`` mark where high-frequency content sits in time; the
curve through them, smoothed by its Hilbert envelope (Feng Fig. 5), peaks at
the high-frequency locations used to build a time-varying Q-filter.

Coefficient-to-sample mapping
-----------------------------
With ``pywt`` (any mode except ``"periodization"``) one DWT stage computes
``y[k] = sum_j f[j] x[2k + 1 - j]``.  Chaining ``q`` stages gives
``cD_q[k] = sum_u h_q[u] x[2**q k + (2**q - 1) - u]`` with the equivalent
level-``q`` detail filter ``h_q`` (the ``dec_hi`` filter after ``q - 1``
upsampled ``dec_lo`` filters).  Coefficient ``k`` is therefore centred on
sample::

    n(k) = 2**q * k + (2**q - 1) - c_q

where ``c_q = sum_u u h_q[u]**2 / sum_u h_q[u]**2`` is the energy centroid
(delay) of ``h_q``.  For ``db1`` (Haar) ``c_q = (2**q - 1) / 2``, so
``n(k) = 2**q k + (2**q - 1)/2``: the middle of the ``2**q`` samples that
``cD_q[k]`` differences.
"""

from __future__ import annotations

import numpy as np
import pywt

__all__ = [
    "subband_ranges",
    "dwt_details",
    "modulus_maxima",
    "coefficient_to_sample",
    "modulus_maximum_curve",
    "high_frequency_locations",
]

_MODE = "symmetric"


def subband_ranges(fs, level):
    """Nominal sub-band of each DWT output in Hz, Feng et al. (2017) eq. (17)-(18).

    Returns a dict ``{"cA<p>": (0, fs / 2**(p+1)), "cD<q>": (fs / 2**(q+1), fs / 2**q)}``
    for ``q = 1..p`` (``p = level``), e.g. ``"cA4"`` and ``"cD1".."cD4"``.
    The bands are those of ideal half-band filters; real wavelet filters
    overlap their neighbours.
    """
    fs = float(fs)
    p = int(level)
    if not fs > 0:
        raise ValueError(f"fs must be positive, got {fs!r}")
    if p < 1:
        raise ValueError(f"level must be >= 1, got {level!r}")
    ranges = {f"cA{p}": (0.0, fs * 2.0 ** -(p + 1))}  # eq. (17)
    for q in range(1, p + 1):
        ranges[f"cD{q}"] = (fs * 2.0 ** -(q + 1), fs * 2.0 ** -q)  # eq. (18)
    return ranges


def dwt_details(x, fs, wavelet="db1", level=4):
    """``level``-stage DWT of ``x`` (``pywt.wavedec``, mode ``"symmetric"``).

    Returns
    -------
    details : dict
        ``{"cD1": array, ..., "cD<level>": array}``; ``cD_q`` has about
        ``N / 2**q`` coefficients.
    cA : ndarray
        Approximation coefficients ``cA_<level>``.
    ranges_hz : dict
        :func:`subband_ranges` for ``fs`` and ``level`` (same keys plus
        ``"cA<level>"``).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"x must be one-dimensional, got shape {x.shape}")
    level = int(level)
    max_level = pywt.dwt_max_level(x.size, pywt.Wavelet(wavelet).dec_len)
    if level < 1 or level > max(max_level, 1):
        raise ValueError(f"level must lie in [1, {max_level}] for {x.size} samples and {wavelet!r}")
    coeffs = pywt.wavedec(x, wavelet, mode=_MODE, level=level)
    details = {f"cD{q}": coeffs[-q] for q in range(1, level + 1)}
    return details, coeffs[0], subband_ranges(fs, level)


def modulus_maxima(cD):
    """Indices of the modulus maxima of detail coefficients, Feng et al. (2017) eq. (19).

    ``k`` is a modulus maximum when ``|c[k]| >= |c[k-1]|`` and
    ``|c[k]| >= |c[k+1]|``, with at least one of the two strict.  Only
    interior indices qualify (the endpoints lack a neighbour).
    """
    a = np.abs(np.asarray(cD))
    if a.ndim != 1:
        raise ValueError("cD must be one-dimensional")
    if a.size < 3:
        return np.array([], dtype=int)
    mid, left, right = a[1:-1], a[:-2], a[2:]
    ok = (mid >= left) & (mid >= right) & ((mid > left) | (mid > right))
    return np.flatnonzero(ok) + 1


def _equivalent_delay(wavelet, q):
    """Energy centroid of the equivalent level-q detail filter (see module notes)."""
    w = pywt.Wavelet(wavelet)
    lo = np.asarray(w.dec_lo, dtype=float)
    hi = np.asarray(w.dec_hi, dtype=float)
    heq = np.ones(1)
    for stage in range(q):
        f = hi if stage == q - 1 else lo
        up = np.zeros((f.size - 1) * 2**stage + 1)
        up[:: 2**stage] = f
        heq = np.convolve(heq, up)
    e = heq**2
    return float(np.sum(np.arange(e.size) * e) / e.sum())


def coefficient_to_sample(k, q, wavelet="db1"):
    """Original-sample position (float) on which coefficient ``k`` of ``cD_q`` is centred.

    ``n(k) = 2**q * k + (2**q - 1) - c_q`` with ``c_q`` the energy centroid of
    the equivalent level-``q`` detail filter (module notes).
    """
    q = int(q)
    return 2.0**q * np.asarray(k, dtype=float) + (2.0**q - 1.0) - _equivalent_delay(wavelet, q)


def _select_level(fs, level, band, decomposition_level):
    if band is None:
        q = int(level)
    else:
        lo, hi = (float(b) for b in band)
        ranges = subband_ranges(fs, decomposition_level)
        best, q = -1.0, None
        for qq in range(1, decomposition_level + 1):
            a, b = ranges[f"cD{qq}"]
            overlap = min(b, hi) - max(a, lo)
            if overlap > best:
                best, q = overlap, qq
        if best <= 0:
            raise ValueError(f"band {band!r} Hz overlaps no detail sub-band")
    if not 1 <= q <= decomposition_level:
        raise ValueError(f"level must lie in [1, {decomposition_level}], got {q!r}")
    return q


def modulus_maximum_curve(e, fs, level=2, band=None, envelope=True, wavelet="db1",
                          decomposition_level=4):
    """Modulus-maximum curve of ``cD_q`` (Feng et al. 2017, Fig. 5 and 12c).

    The values ``|cD_q|`` at the modulus maxima (eq. 19) are linearly
    interpolated over the coefficient axis; with ``envelope`` the curve is
    smoothed by its Hilbert envelope as MATLAB's ``envelope`` does:
    ``mean(c) + |hilbert(c - mean(c))|``.

    Parameters
    ----------
    e : array_like, shape (N,)
        Error record.
    fs : float
        Sample rate in Hz.
    level : int
        Detail level ``q`` (Feng uses ``cD_2``; ``cD_1`` is mostly noise).
    band : (f_lo_hz, f_hi_hz), optional
        Alternative to ``level``: the detail whose eq. (18) sub-band overlaps
        this band most.
    envelope : bool
        Smooth by the Hilbert envelope (default True).
    wavelet, decomposition_level :
        DWT wavelet and number of stages ``p``.

    Returns
    -------
    n_samples : ndarray of float
        Original-sample position of each coefficient (module notes).
    curve : ndarray
        Modulus-maximum curve, one value per coefficient of ``cD_q``.
    q : int
        The detail level used.
    """
    q = _select_level(fs, level, band, int(decomposition_level))
    details, _, _ = dwt_details(e, fs, wavelet=wavelet, level=decomposition_level)
    c = np.abs(details[f"cD{q}"])
    idx = modulus_maxima(c)
    k = np.arange(c.size)
    if idx.size == 0:
        curve = c.copy()
    elif idx.size == 1:
        # one maximum: linear from the record's ends to it, so that the curve keeps its place
        # (a constant would put the strongest region at the first coefficient)
        i = int(idx[0])
        at = sorted({0, i, c.size - 1})
        curve = np.interp(k, at, c[at])
    else:
        curve = np.interp(k, idx, c[idx])
    if envelope and curve.size > 1:
        from scipy.signal import hilbert

        mean = curve.mean()
        curve = mean + np.abs(hilbert(curve - mean))
    return coefficient_to_sample(k, q, wavelet), curve, q


def high_frequency_locations(e, fs, level=2, band=None, count=5, envelope=True, wavelet="db1",
                             decomposition_level=4, min_separation=None, min_prominence=0.05):
    """Sample indices of the ``count`` strongest high-frequency regions of ``e``.

    Feng et al. (2017), sec. III.B: peaks of the (Hilbert-envelope smoothed)
    modulus-maximum curve of ``cD_q``, see :func:`modulus_maximum_curve`.
    The ``count`` highest local peaks at least ``min_separation`` samples
    apart (default ``4 * 2**q``) and standing out by a prominence of at
    least ``min_prominence`` times the curve's range (default 0.05, which
    rejects shoulders on the flank of a larger peak) are kept, fewer if the
    curve has fewer such peaks; each peak is refined to the
    energy centroid of ``|cD_q|**2`` over the ``+-(separation/2)``
    coefficients around it, and mapped to the original record by
    ``n = 2**q k + (2**q - 1) - c_q`` (module notes: ``2**q`` downsampling
    and the filter delay ``c_q``), then rounded and clipped to ``[0, N-1]``.

    Returns
    -------
    ndarray of int
        Up to ``count`` sample indices into ``e``, sorted in time.
    """
    from scipy.signal import find_peaks

    e = np.asarray(e, dtype=float)
    n_samples, curve, q = modulus_maximum_curve(e, fs, level=level, band=band, envelope=envelope,
                                                wavelet=wavelet,
                                                decomposition_level=decomposition_level)
    count = int(count)
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count!r}")
    if min_separation is None:
        min_separation = 4 * 2**q
    distance = max(1, int(np.ceil(min_separation / 2**q)))
    span = float(np.ptp(curve)) if curve.size else 0.0
    peaks, _ = find_peaks(curve, distance=distance, prominence=min_prominence * span)
    if peaks.size == 0:
        peaks = np.array([int(np.argmax(curve))])
    peaks = peaks[np.argsort(curve[peaks])[::-1][:count]]
    # Sub-coefficient refinement: energy centroid of the raw |cD_q|**2 within
    # +-r coefficients of each peak (robust to the phase of the oscillation,
    # which decides which single coefficient is largest).
    c2 = np.abs(dwt_details(e, fs, wavelet=wavelet, level=decomposition_level)[0][f"cD{q}"]) ** 2
    r = max(1, distance // 2)
    pos = peaks.astype(float)
    for i in range(pos.size):
        for _ in range(2):  # re-centre the window once on the first centroid
            p = int(np.rint(pos[i]))
            lo, hi = max(0, p - r), min(c2.size, p + r + 1)
            w = c2[lo:hi]
            if w.sum() > 0:
                pos[i] = np.sum(np.arange(lo, hi) * w) / w.sum()
    samples = coefficient_to_sample(pos, q, wavelet)
    out = np.clip(np.rint(samples).astype(int), 0, e.size - 1)
    return np.sort(out)
