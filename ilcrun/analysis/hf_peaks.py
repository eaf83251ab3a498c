"""Reference locations of high-frequency error, independent of the DWT (for checking Feng 2017 Fig. 12).

Feng et al. 2017 compare the DWT modulus-maximum locations with the high-frequency
regions of a piece-wise Wigner-Ville distribution (Fig. 12b). Here the reference is
a plain Fourier-domain one: the error band-passed to the sub-band the DWT looks at
(``cD_q``: ``[fs 2^-(q+1), fs 2^-q]``, eq. 18) by a forward-backward Butterworth, its
Hilbert envelope, and the ``count`` highest envelope peaks at least ``min_separation``
samples apart (or every peak within ``rel_height`` of the highest: where a record has
more nearly equal high-frequency regions than the locator is asked for, which of them
are "the highest" is left to noise).
"""

from __future__ import annotations

import numpy as np


def band_envelope(e, fs_hz: float, band_hz, order: int = 4) -> np.ndarray:
    """Hilbert envelope of ``e`` band-passed to ``band_hz`` (zero-phase Butterworth, zeros added at the ends)."""
    from scipy import signal

    e = np.asarray(e, float)
    lo, hi = band_hz
    sos = signal.butter(int(order), [lo, min(hi, 0.999 * fs_hz / 2)], btype="band", fs=fs_hz, output="sos")
    pad = e.size // 2
    x = np.concatenate([np.zeros(pad), e, np.zeros(pad)])
    x = signal.sosfilt(sos, signal.sosfilt(sos, x)[::-1])[::-1][pad:pad + e.size]
    return np.abs(signal.hilbert(x))


def envelope_peaks(e, fs_hz: float, level: int = 2, count: int | None = 5, min_separation: int = 31,
                   order: int = 4, rel_height: float | None = None) -> np.ndarray:
    """Sample indices (sorted) of the highest peaks of the ``cD_level`` band envelope of ``e``.

    ``count``: how many, highest first (None: all); ``rel_height``: only peaks at least
    this fraction of the highest (None: no such limit). Peaks are ``min_separation``
    samples apart at least.
    """
    from scipy import signal

    band = (fs_hz * 2.0 ** -(level + 1), fs_hz * 2.0 ** -level)
    env = band_envelope(e, fs_hz, band, order)
    peaks, _ = signal.find_peaks(env, distance=max(1, int(min_separation)))
    peaks = peaks[np.argsort(env[peaks])[::-1]]
    if rel_height is not None and peaks.size:
        peaks = peaks[env[peaks] >= float(rel_height) * env[peaks[0]]]
    if count is not None:
        peaks = peaks[:int(count)]
    return np.sort(peaks)


def match_offsets(found, reference) -> np.ndarray:
    """For each found location, the signed offset (samples) to the nearest reference location."""
    found = np.asarray(found, int)
    ref = np.asarray(reference, int)
    if not ref.size:
        return np.full(found.size, np.iinfo(int).max)
    d = found[:, None] - ref[None, :]
    return d[np.arange(found.size), np.argmin(np.abs(d), axis=1)]
