"""Bandwidth profiles ``Omega(k)`` for the LTV Q-filter, Feng et al. 2017 eq. (20).

``Omega(k) = omega_h`` within ``W/2`` samples of a high-frequency location ``t_h``,
``omega_l`` elsewhere (eq. 20), then smoothed by a zero-phase Gaussian low-pass
with its cutoff at 150 Hz (section III.B) so the cutoff does not switch abruptly.

The Gaussian's cutoff is its -3 dB frequency: ``|G(f)| = exp(-2 pi^2 sigma^2 f^2)``
equals ``1/sqrt(2)`` at ``f_c`` for ``sigma = sqrt(ln 2) / (2 pi f_c)`` seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ilcrun.errors import ConfigError


def gaussian_sigma_samples(cutoff_hz: float, fs_hz: float) -> float:
    """Standard deviation (samples) of the Gaussian whose -3 dB frequency is ``cutoff_hz``."""
    return float(fs_hz * np.sqrt(np.log(2.0)) / (2 * np.pi * cutoff_hz))


def bandwidth_profile(n: int, locations, omega_l_hz: float, omega_h_hz: float, width: int, fs_hz: float,
                      smooth_hz: float | None = 150.0):
    """Eq. (20) profile of ``n`` samples (Hz), smoothed by a zero-phase Gaussian at ``smooth_hz``."""
    from scipy.ndimage import gaussian_filter1d

    n = int(n)
    prof = np.full(n, float(omega_l_hz))
    half = int(width) / 2.0
    k = np.arange(n)
    for t_h in locations:
        prof[(k >= t_h - half) & (k <= t_h + half)] = float(omega_h_hz)
    if smooth_hz:
        prof = gaussian_filter1d(prof, gaussian_sigma_samples(smooth_hz, fs_hz), mode="nearest", truncate=6.0)
    return prof


def load_bandwidth_profile(path):
    """A profile ``Omega(k)`` in Hz from a ``.npy`` file or a ``.csv``/text file (one value per line, or one column)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("bandwidth profile file not found", where=str(p))
    try:
        if p.suffix.lower() == ".npy":
            prof = np.load(p, allow_pickle=False)
        else:
            prof = np.loadtxt(p, delimiter="," if p.suffix.lower() == ".csv" else None, ndmin=1)
    except (ValueError, OSError) as exc:
        raise ConfigError(f"cannot read a bandwidth profile: {exc}", where=str(p)) from None
    prof = np.asarray(prof, dtype=float)
    if prof.ndim == 2 and 1 in prof.shape:
        prof = prof.reshape(-1)
    if prof.ndim != 1 or prof.size < 2 or not np.all(np.isfinite(prof)) or np.any(prof <= 0):
        raise ConfigError("a bandwidth profile must be one column of at least 2 positive cutoffs in Hz", where=str(p))
    return prof
