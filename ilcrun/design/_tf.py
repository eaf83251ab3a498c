"""Small helpers for discrete transfer functions in z^-1 (scipy.signal.lfilter convention).

A transfer function is a pair ``(b, a)`` of coefficient arrays,
``G(z) = (b[0] + b[1] z^-1 + ...) / (a[0] + a[1] z^-1 + ...)``, exactly as
``scipy.signal.freqz`` and ``scipy.signal.lfilter`` take them.
"""

from __future__ import annotations

import numpy as np


def as_tf(tf, name: str = "plant"):
    """``(b, a)`` as two 1-D float arrays; raises ValueError on a malformed pair."""
    try:
        b, a = tf
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (b, a) of coefficient arrays in z^-1") from None
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    if b.ndim != 1 or a.ndim != 1 or b.size == 0 or a.size == 0:
        raise ValueError(f"{name}: b and a must be non-empty 1-D coefficient arrays")
    if a[0] == 0:
        raise ValueError(f"{name}: a[0] must be non-zero")
    return b, a


def poly_response(c, f_cps):
    """``sum_k c[k] e^{-j 2 pi f k}`` for any shape of ``f_cps`` (cycles/sample)."""
    f = np.asarray(f_cps, dtype=float)
    zinv = np.exp(-2j * np.pi * f)
    out = np.zeros(f.shape, dtype=complex)
    for ck in np.asarray(c, dtype=float)[::-1]:  # Horner in z^-1
        out = out * zinv + ck
    return out


def tf_response(tf, f_cps):
    """Frequency response ``G(e^{j 2 pi f})`` of ``tf = (b, a)`` at ``f_cps`` (any shape)."""
    b, a = as_tf(tf)
    return poly_response(b, f_cps) / poly_response(a, f_cps)


def poly_add(p, q):
    """Sum of two polynomials in z^-1 (coefficients aligned at z^0)."""
    n = max(len(p), len(q))
    out = np.zeros(n)
    out[: len(p)] += p
    out[: len(q)] += q
    return out


def process_sensitivity(plant, feedback=None):
    """``S P = P / (1 + C P)`` as ``(b, a)`` (Feng 2017, eq. 5-6); ``P`` itself when ``feedback`` is None.

    With ``P = bp/ap`` and ``C = bc/ac``: ``S P = (bp ac) / (ap ac + bp bc)``.
    """
    bp, ap = as_tf(plant, "plant")
    if feedback is None:
        return bp, ap
    bc, ac = as_tf(feedback, "feedback")
    return np.convolve(bp, ac), poly_add(np.convolve(ap, ac), np.convolve(bp, bc))
