"""Zero-phase Butterworth low-pass (forward-backward filtering)."""

from __future__ import annotations

import numpy as np

from ilcrun.filters.dsp import butter_sos, sosfiltfilt


def zero_phase_butter(x, cutoff_hz: float, fs_hz: float, order: int = 4):
    """Low-pass ``x`` with a Butterworth filter run forward and backward.

    Parameters
    ----------
    x : array_like, shape (N,)
    cutoff_hz : float
        -3 dB frequency of the one-way filter in Hz; must lie in (0, fs_hz/2).
    fs_hz : float
        Sample rate in Hz.
    order : int
        One-way filter order (the forward-backward magnitude is |H|^2, order 2*order).

    Uses second-order sections and odd extension at the ends (``scipy.signal.sosfiltfilt``),
    as MATLAB's ``filtfilt`` does.
    """
    if not 0 < cutoff_hz < fs_hz / 2:
        raise ValueError(f"cutoff_hz must lie in (0, {fs_hz / 2:g}) Hz, got {cutoff_hz!r}")
    sos = butter_sos(int(order), cutoff_hz, fs_hz)
    x = np.asarray(x, dtype=float)
    padlen = min(3 * (2 * len(sos) + 1), x.size - 1)
    return sosfiltfilt(sos, x, padlen=max(padlen, 0))
