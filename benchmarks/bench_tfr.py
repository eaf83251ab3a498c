"""Benchmark: our SPWVD against tftb's reference implementation.

Run as ``python benchmarks/bench_tfr.py`` (not collected by pytest).

Both get the same analytic signal (2048 samples), the same windows
(Hamming, 511-point lag/frequency window, 205-point time window) and 2048
frequency bins.  tftb's own defaults for 2048 bins would be a Hamming lag
window of 2048//4 -> 513 points and a time window of 2048//10 -> 205 points.
tftb 0.2 exposes the SPWVD as the function
``tftb.processing.smoothed_pseudo_wigner_ville`` (there is no class of that
name in this release).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from scipy.signal import hilbert
from scipy.signal.windows import hamming

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from ilcrun.analysis.tfr import wigner_ville  # noqa: E402


def _best_of(fn, repeat):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(n=2048, lf=511, lt=205):
    try:
        from tftb.processing import smoothed_pseudo_wigner_ville
    except ImportError:  # pragma: no cover
        print("tftb is not installed (pip install --no-deps tftb: its metadata asks for numpy < 2, which "
              "would replace this environment's numpy); nothing to compare against")
        return 1
    rng = np.random.default_rng(0)
    k = np.arange(n)
    x = np.cos(2 * np.pi * (0.05 * k + 0.1 * k**2 / (2 * n))) + 0.1 * rng.standard_normal(n)
    z = hilbert(x)

    ours_s, ours = _best_of(lambda: wigner_ville(z, 1.0, kind="spwvd", time_window=lt,
                                                 freq_window=lf, n_freq=n, analytic=False)[0], 5)
    ref_s, ref = _best_of(lambda: smoothed_pseudo_wigner_ville(
        z, timestamps=np.arange(1, n + 1), freq_bins=n,
        twindow=hamming(lt), fwindow=hamming(lf)), 1)

    # Where each puts a pure tone at 0.1 fs (expected bin 2 * n * 0.1).
    tone = np.exp(2j * np.pi * 0.1 * k)
    mid = n // 2
    ours_tone = wigner_ville(tone, 1.0, kind="spwvd", time_window=lt, freq_window=lf,
                             n_freq=n, times=np.array([mid]), analytic=False)[0][:, 0]
    ref_tone = smoothed_pseudo_wigner_ville(tone, timestamps=np.array([mid + 1]), freq_bins=n,
                                            twindow=hamming(lt), fwindow=hamming(lf))[:, 0]

    print(f"SPWVD, N={n}, freq window {lf}, time window {lt}, {n} bins, {n} times")
    print(f"{'implementation':<34}{'time [s]':>10}{'speed-up':>10}")
    print(f"{'ilcrun.analysis.wigner_ville':<34}{ours_s:>10.3f}{ref_s / ours_s:>9.1f}x")
    print(f"{'tftb smoothed_pseudo_wigner_ville':<34}{ref_s:>10.3f}{1.0:>9.1f}x")
    print(f"tone at 0.1 fs, expected peak bin {2 * n * 0.1:.1f}: "
          f"ilcrun {int(np.argmax(ours_tone))}, tftb {int(np.argmax(ref_tone))}")
    print(f"output shapes: ilcrun {ours.shape}, tftb {ref.shape}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
