"""Second-order B-spline network (BSN) filtering, Lee, Wang & Chien 2008, section 4.

Triangular B-splines of half support width ``B`` samples (support ``D = 2B``) are
placed every ``B`` samples, spline ``k`` centred on sample ``k*B``. The network
output at sample ``n`` is a blend of the two splines active there,

    k1 = floor(n/B),  k2 = k1 + 1,  a = n/B - k1 in [0, 1)        (eq. 10, 12)
    mu_k1(n) = 1 - a,  mu_k2(n) = a                                 (eq. 13)

so the filter it realises, H(a, z), depends on where n falls between two knots
(eq. 18): the BSN is a time-varying, in general non-zero-phase filter.

The same operator is implemented twice on purpose:

* :func:`bsn_network` - weights tuned by the input and read back through the
  memberships (eq. 6-7 with gamma = 1/B, i.e. gamma_d = gamma*B = 1);
* :func:`bsn_filter` - the filter form (eq. 15-18, 20): a triangular zero-phase
  FIR H_zp (eq. 16) sampled at the knots and interpolated linearly.

They agree to rounding; the tests check it. Both are O(N).
"""

from __future__ import annotations

import numpy as np


def _check_half_width(half_width) -> int:
    b = int(half_width)
    if b != half_width or b < 1:
        raise ValueError(f"half_width must be a positive integer number of samples, got {half_width!r}")
    return b


def bsn_frequency_response(half_width: int, a, f):
    """Frequency response H(a, f) of the BSN filter, Lee et al. 2008 eq. (19).

    Parameters
    ----------
    half_width : int
        Half support width ``B`` in samples.
    a : float or array_like
        Normalised time fraction in [0, 1] (eq. 12).
    f : array_like
        Digital frequency in cycles/sample (0 ... 0.5).

    Returns
    -------
    H : ndarray, complex
        ``H(a, f) = (1/B) [(1-a) e^{-j2 pi f aB} + a e^{j2 pi f (1-a)B}]
        * sum_{l=-B}^{B} (1 - |l|/B) e^{-j2 pi f l}``, broadcast over ``a`` and ``f``.
        ``H(a, 0) = 1`` for every ``a``.
    """
    b = _check_half_width(half_width)
    a = np.asarray(a, dtype=float)
    f = np.asarray(f, dtype=float)
    w = 2j * np.pi * f
    lags = np.arange(-b, b + 1)
    # H_zp(e^{j2 pi f}) of eq. (16): real, since the triangle is symmetric.
    hzp = np.sum((1.0 - np.abs(lags) / b) * np.cos(2 * np.pi * f[..., None] * lags), axis=-1)
    shift = (1.0 - a) * np.exp(-w * a * b) + a * np.exp(w * (1.0 - a) * b)
    return shift * hzp / b


def _active_splines(x, half_width):
    """(x, B, k1, a, M+1): the left active spline k1 = floor(n/B) and fraction a of every
    sample (eq. 10, 12), and the number of splines covering samples 0..N-1."""
    b = _check_half_width(half_width)
    x = np.asarray(x, dtype=float)
    n = np.arange(x.size)
    k1 = n // b
    return x, b, k1, n / b - k1, (x.size - 1) // b + 2


def bsn_network(x, half_width: int):
    """BSN output read through the network, eq. (6)-(7) with gamma = 1/B.

    Weights ``w_k = (1/B) sum_m mu_k(m) x(m)`` (eq. 7, one learning step from zero
    weights), output ``y(n) = sum_k mu_k(n) w_k`` (eq. 6).
    """
    x, b, k1, a, m = _active_splines(x, half_width)
    w = np.bincount(k1, weights=(1.0 - a) * x, minlength=m) + np.bincount(k1 + 1, weights=a * x, minlength=m)
    w /= b
    return (1.0 - a) * w[k1] + a * w[k1 + 1]


def bsn_filter(x, half_width: int):
    """Filter ``x`` with the BSN filter h(a, n) of eq. (18), as eq. (20) does.

    ``y(n) = (1/B) [(1-a) c(k1*B) + a c(k2*B)]`` with ``c = h_zp * x`` the
    triangular zero-phase FIR of eq. (16) (zero outside 0..N-1), i.e. the
    delay ``z^{-aB}`` and advance ``z^{(1-a)B}`` of eq. (15) land on the two
    knots around ``n``. Unity gain at zero frequency away from the record ends.

    Parameters
    ----------
    x : array_like, shape (N,)
        Signal, one trial.
    half_width : int
        Half support width ``B`` in samples.
    """
    x, b, k1, a, m = _active_splines(x, half_width)
    tri = 1.0 - np.abs(np.arange(-b + 1, b)) / b  # the l = +-B taps are zero
    c = np.convolve(np.concatenate([x, np.zeros(m * b - x.size + b)]), tri)  # c[j + b-1] = (h_zp*x)(j)
    ck = c[np.arange(m) * b + b - 1]
    return ((1.0 - a) * ck[k1] + a * ck[k1 + 1]) / b
