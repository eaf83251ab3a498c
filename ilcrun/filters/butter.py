"""Zero-phase Butterworth low-pass (forward-backward filtering)."""

from __future__ import annotations

import numpy as np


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

    ``scipy.signal.sosfiltfilt`` on second-order sections: odd extension at the ends, each
    pass started in the steady state of its first sample, as MATLAB's ``filtfilt``. The
    extension is ``3 (2 n_sections + 1)`` samples, shortened to ``N - 1`` for short records.
    """
    from scipy import signal

    if not 0 < cutoff_hz < fs_hz / 2:
        raise ValueError(f"cutoff_hz must lie in (0, {fs_hz / 2:g}) Hz, got {cutoff_hz!r}")
    sos = signal.butter(int(order), cutoff_hz, fs=fs_hz, output="sos")
    x = np.asarray(x, dtype=float)
    padlen = min(3 * (2 * len(sos) + 1), x.size - 1)
    return signal.sosfiltfilt(sos, x, padlen=max(padlen, 0))
