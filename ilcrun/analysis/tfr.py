"""Wigner-Ville time-frequency analysis of tracking errors.

Implements the time-frequency tools of Lee et al. (2008), section 6: the
Wigner-Ville distribution (WVD, eq. 36), the instantaneous frequency as the
first frequency moment of the distribution (eq. 37), the energy density
spectrum as its frequency marginal (eq. 38) and the smoothed pseudo WVD
(SPWVD, eq. 39).  ``energy_bands`` turns the energy density spectrum into the
frequency bands that hold the error energy, the reading of Lee's Fig. 8 used
to place the cut-off of the learning filter.

Discrete conventions (shared by every function here)
----------------------------------------------------
Samples ``x[n]``, ``n = 0..N-1`` at rate ``fs``; the signal is taken as zero
outside the record.  The discrete WVD uses integer lags ``m`` and the kernel
``x[n+m] x*[n-m]`` (a lag of ``2m`` samples, i.e. ``tau/2 = m/fs`` in eq. 36)::

    W[k, n] = (1/M) * sum_m  h[m] * R[n, m] * exp(-2j*pi*k*m/M)
    R[n, m] = sum_p g[p] x[n-p+m] x*[n-p-m]          (SPWVD, eq. 39)
    R[n, m] = x[n+m] x*[n-m]                           (WVD and PWVD)

with ``M = n_freq`` frequency bins.  Because the kernel advances by two
samples per lag step, bin ``k`` sits at ``f_k = k * fs / (2*M)``: the ``M``
bins cover ``[0, fs/2)``, not ``[0, fs)``.  A real signal is replaced by its
analytic signal (``analytic=True``), whose spectrum is zero at negative
frequencies; that is what makes the half-band axis unambiguous (no aliasing
of ``-f`` onto ``fs/2 - f``).

Scaling: the ``1/M`` factor makes ``W`` an energy per time sample and per
frequency bin:

* time marginal    ``sum_k W[k, n] = |x[n]|**2``               (WVD, exact)
* frequency marginal ``sum_n W[k, n] = (|X(f_k)|**2 + |X(f_k + fs/2)|**2) / (2*M)``
  (WVD, exact) with the DTFT ``X(f) = sum_n x[n] exp(-2j*pi*f*n/fs)``; for an
  analytic signal the second term is the negligible negative-frequency part,
  so the marginal is ``|X(f_k)|**2 / (2*M)`` on ``0..fs/2`` (eq. 38).
* energy           ``sum_{k,n} W[k, n] = sum_n |x[n]|**2``       (WVD, exact)

The PWVD keeps the time marginal exactly (its lag window is scaled so
``h[0] = 1``); the SPWVD keeps the energy up to the time smoothing at the
record ends (its time window is scaled so ``sum g = 1`` and, unlike tftb,
is not renormalised where it overhangs the record).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "analytic_signal",
    "wigner_ville",
    "instantaneous_frequency",
    "energy_density",
    "energy_bands",
]

# Complex elements per working block; bounds memory to ~ 16 * _BLOCK bytes per
# temporary, independently of the record length.
_BLOCK = 1 << 19


def analytic_signal(x):
    """Analytic signal ``x + j H{x}`` of a real record (``scipy.signal.hilbert``).

    The spectrum of the result is zero at negative frequencies (on the
    ``N``-point DFT grid) and doubled at positive ones, so its energy is
    twice that of a zero-mean real ``x``.  Complex input is returned as is.
    """
    from scipy import signal

    x = np.asarray(x)
    if x.ndim != 1:
        raise ValueError(f"x must be one-dimensional, got shape {x.shape}")
    if np.iscomplexobj(x):
        return x.astype(complex)
    return signal.hilbert(x.astype(float))


def _window(w, name):
    """Odd, symmetric smoothing window from an int length (Hamming) or an array."""
    from scipy import signal

    if w is None:
        return None
    if np.isscalar(w):
        length = int(w)
        if length < 1 or length % 2 == 0:
            raise ValueError(f"{name} length must be a positive odd integer, got {w!r}")
        return signal.windows.hamming(length, sym=True)
    w = np.asarray(w, dtype=float)
    if w.ndim != 1 or w.size % 2 == 0:
        raise ValueError(f"{name} must be a 1-D array of odd length, got shape {w.shape}")
    return w


def _default_length(n, divisor):
    length = max(n // divisor, 1)
    return length + 1 - (length % 2)


def wigner_ville(x, fs, kind="wvd", time_window=None, freq_window=None,
                 n_freq=None, times=None, analytic=True, progress=None):
    """Wigner-Ville distribution and its pseudo / smoothed pseudo variants.

    Parameters
    ----------
    x : array_like, shape (N,)
        Record (real or complex).
    fs : float
        Sample rate in Hz.
    kind : {"wvd", "pwvd", "spwvd"}
        ``"wvd"``: the discrete WVD, Lee et al. (2008) eq. (36), with every lag
        the record supports.  ``"pwvd"``: pseudo WVD, the lag kernel weighted
        by ``freq_window`` (smoothing in frequency only).  ``"spwvd"``:
        smoothed pseudo WVD, eq. (39): lag window ``freq_window`` (``w`` in
        eq. 39) and time smoothing ``time_window`` (``v`` in eq. 39).
    time_window, freq_window : int or array_like, optional
        Odd length of a Hamming window, or the window itself (odd length,
        symmetric).  ``freq_window`` is the lag window, normalised to
        ``h[0] = 1`` at its centre; ``time_window`` is normalised to unit sum.
        Defaults follow tftb / the Time-Frequency Toolbox: ``freq_window`` a
        Hamming window of ``n_freq//4`` points and ``time_window`` one of
        ``n_freq//10`` points (each rounded up to odd; 513 and 205 points for
        2048 bins).  Ignored where ``kind`` does not use
        them.
    n_freq : int, optional
        Number of frequency bins ``M`` (FFT length over the lag axis); default
        ``N``.  The lag window must fit: ``len(freq_window) <= M``.  For
        ``"wvd"`` lags are limited to ``|m| <= (M-1)//2``; ``M >= N`` keeps all
        of them (needed for the exact marginals).
    times : array_like of int, optional
        Sample indices at which to evaluate (time decimation); default all
        ``0..N-1``.
    analytic : bool
        Replace a real ``x`` by its analytic signal first (default True).
    progress : callable, optional
        Called as ``progress(done, total)`` after each block of evaluation times (``done`` of
        the ``total = len(times)`` columns are computed).

    Returns
    -------
    tfr : ndarray, shape (n_freq, len(times)), float
        Distribution, ``tfr[k, i]`` at frequency ``f_hz[k]`` and time
        ``t_s[i]``.
    t_s : ndarray
        Evaluation times in seconds, ``times / fs``.
    f_hz : ndarray
        Bin frequencies ``f_k = k * fs / (2 * n_freq)``, ``k = 0..n_freq-1``:
        the axis covers ``[0, fs/2)`` because of the ``tau/2`` lags.

    Notes
    -----
    See the module docstring for the exact formula and scaling (energy per
    sample per bin: sum over frequency is ``|x[n]|**2``, sum over everything
    is the record energy, sum over time is ``|X(f)|**2 / (2M)``).

    Cost and memory: the lag kernel is built for blocks of evaluation times
    and transformed with one batched FFT per block, so work is
    ``O(T * M log M + T * L * G)`` and memory is the output ``M x T`` plus
    bounded working blocks; an ``N x N`` array is never formed unless it is
    the requested output (``times`` of length N and ``n_freq = N``).  For a
    long record pass decimated ``times``, a moderate ``n_freq`` and explicit
    windows.  What is traded: the lag window (length ``2L+1``) limits the
    frequency resolution to about ``fs / (2L+1)`` and in return removes cross
    terms between components far apart in time; the time window removes
    oscillating cross terms between components far apart in frequency at the
    cost of time resolution.  Decimating ``times`` only skips columns (the
    ones kept are exact), so features shorter than the time step can be
    missed and the marginal over time must be weighted by the step (see
    :func:`energy_density`).
    """
    from scipy import signal

    if kind not in ("wvd", "pwvd", "spwvd"):
        raise ValueError(f"kind must be 'wvd', 'pwvd' or 'spwvd', got {kind!r}")
    fs = float(fs)
    if not fs > 0:
        raise ValueError(f"fs must be positive, got {fs!r}")
    z = np.asarray(x)
    if z.ndim != 1 or z.size == 0:
        raise ValueError(f"x must be a non-empty 1-D array, got shape {z.shape}")
    z = analytic_signal(z) if analytic else z.astype(complex)
    n = z.size
    m_bins = n if n_freq is None else int(n_freq)
    if m_bins < 1:
        raise ValueError(f"n_freq must be positive, got {n_freq!r}")
    if times is None:
        times = np.arange(n)
    else:
        times = np.asarray(times)
        if times.ndim != 1 or not np.issubdtype(times.dtype, np.integer):
            raise ValueError("times must be a 1-D array of integer sample indices")
        if times.size and (times.min() < 0 or times.max() >= n):
            raise ValueError(f"times must lie in [0, {n - 1}]")

    # Lag window h[0..L] (one-sided; the distribution is Hermitian in the lag).
    if kind == "wvd":
        lag_max = min((m_bins - 1) // 2, (n - 1) // 2)
        h = np.ones(lag_max + 1)
    else:
        hw = _window(freq_window, "freq_window")
        if hw is None:
            hw = signal.windows.hamming(_default_length(m_bins, 4))
        if hw.size > m_bins:
            raise ValueError(f"freq_window ({hw.size} points) is longer than n_freq ({m_bins})")
        lag_max = (hw.size - 1) // 2
        centre = hw[lag_max]
        if centre == 0:
            raise ValueError("freq_window must be non-zero at its centre")
        h = hw[lag_max:] / centre
    if kind == "spwvd":
        g = _window(time_window, "time_window")
        if g is None:
            g = signal.windows.hamming(_default_length(m_bins, 10))
        g = g / g.sum()
    else:
        g = np.ones(1)
    lg = (g.size - 1) // 2

    # Zero padding so every index n - p +- m is valid.
    pad = lag_max + lg
    zp = np.concatenate([np.zeros(pad, complex), z, np.zeros(pad, complex)])
    lags = np.arange(lag_max + 1)
    tfr = np.empty((m_bins, times.size))

    # Block of evaluation times: consecutive entries whose span fits the budget.
    rows_budget = max(_BLOCK // max(lags.size, 1), 2 * lg + 1)
    col_budget = max(_BLOCK // m_bins, 1)
    start = 0
    while start < times.size:
        stop = start + 1
        lo = hi = int(times[start])
        while stop < times.size and stop - start < col_budget:
            nlo, nhi = min(lo, int(times[stop])), max(hi, int(times[stop]))
            if nhi - nlo + 2 * lg + 1 > rows_budget:
                break
            lo, hi = nlo, nhi
            stop += 1
        tb = times[start:stop]
        if lg == 0:
            c = tb[:, None] + pad
            kern = zp[c + lags] * np.conj(zp[c - lags])
        else:
            span = np.arange(lo - lg, hi + lg + 1) + pad
            raw = zp[span[:, None] + lags] * np.conj(zp[span[:, None] - lags])
            # Time smoothing, eq. (39): convolution with v along time, per lag.
            smooth = signal.oaconvolve(raw, g[:, None].astype(complex), mode="valid", axes=0)
            kern = smooth[tb - lo]
        kern = kern * h
        # Hermitian in the lag: W = 2 Re FFT(one-sided) - R[0].
        buf = np.zeros((tb.size, m_bins), complex)
        buf[:, : lags.size] = kern
        spec = np.fft.fft(buf, axis=1)
        tfr[:, start:stop] = (2.0 * spec.real - kern[:, :1].real).T / m_bins
        start = stop
        if progress is not None:
            progress(stop, times.size)

    f_hz = np.arange(m_bins) * fs / (2.0 * m_bins)
    return tfr, times / fs, f_hz


def instantaneous_frequency(tfr, f_hz, circular=False):
    """Instantaneous frequency per time, Lee et al. (2008) eq. (37).

    ``IF[n] = sum_k f_k W[k, n] / sum_k W[k, n]``: the first moment of the
    distribution in frequency, in Hz (``f_hz`` as returned by
    :func:`wigner_ville`).  Columns whose total (the time marginal, ``|x[n]|**2``
    for the WVD) is not positive give NaN.

    On the finite axis ``[0, fs/2)`` the moment of the *plain* discrete WVD
    is biased by the sinc ripple of its rectangular lag truncation (a few
    bins for a chirp); the PWVD / SPWVD taper the lags and give the IF of a
    linear chirp within a bin.  For a real record the DFT analytic signal of
    a truncated chirp ripples as well; the time smoothing of the SPWVD
    averages that out, so use the SPWVD for real error records (as Lee does
    in Fig. 8).  ``circular=True`` uses the circular first
    moment instead, ``(fs/2) * a / (2 pi)`` with
    ``a = arg(sum_k W[k, n] exp(2j*pi*k/M))`` taken in ``[0, 2 pi)``; since
    ``sum_k W[k, n] exp(2j*pi*k/M) = h[1] R[n, 1]``, for the WVD this is the
    phase of ``x[n+1] x*[n-1]`` times ``fs/(4 pi)``, exact for a linear chirp.
    """
    tfr = np.asarray(tfr, dtype=float)
    f_hz = np.asarray(f_hz, dtype=float)
    if tfr.ndim != 2 or tfr.shape[0] != f_hz.size:
        raise ValueError(f"tfr must have shape (len(f_hz), T), got {tfr.shape}")
    den = tfr.sum(axis=0)
    tiny = np.finfo(float).tiny
    scale = np.max(np.abs(den)) if den.size else 0.0
    ok = den > max(1e-12 * scale, tiny)
    out = np.full(den.shape, np.nan)
    if circular:
        m_bins = f_hz.size
        f_max = m_bins * (f_hz[1] - f_hz[0]) if m_bins > 1 else 1.0
        phasor = np.exp(2j * np.pi * np.arange(m_bins) / m_bins) @ tfr
        out[ok] = np.mod(np.angle(phasor[ok]), 2 * np.pi) / (2 * np.pi) * f_max
        return out
    num = f_hz @ tfr
    out[ok] = num[ok] / den[ok]
    return out


def energy_density(tfr, f_hz, times=None):
    """Energy density spectrum, the frequency marginal, Lee et al. (2008) eq. (38).

    ``EDS[k] = sum_n W[k, n]``.  With the scaling of :func:`wigner_ville` and
    the plain WVD over all samples this equals ``|X(f_k)|**2 / (2M)`` for an
    analytic signal, and ``sum_k EDS[k]`` is the record energy.  When the
    distribution was evaluated at decimated ``times`` (sample indices), each
    column is weighted by its share of the time axis (``np.gradient(times)``,
    i.e. the step for uniform decimation) so the result estimates the
    undecimated sum.
    """
    tfr = np.asarray(tfr, dtype=float)
    f_hz = np.asarray(f_hz)
    if tfr.ndim != 2 or tfr.shape[0] != f_hz.size:
        raise ValueError(f"tfr must have shape (len(f_hz), T), got {tfr.shape}")
    if times is None or tfr.shape[1] < 2:
        return tfr.sum(axis=1)
    times = np.asarray(times, dtype=float)
    if times.shape != (tfr.shape[1],):
        raise ValueError("times must have one entry per tfr column")
    return tfr @ np.gradient(times)


def energy_bands(f_hz, eds, threshold=0.02, smooth_bins=None, merge_gap_hz=None):
    """Frequency bands holding the energy of an energy density spectrum.

    Rule (robust against ripple and isolated bins):

    1. negative values (possible for smoothed distributions) are set to 0;
    2. the EDS is smoothed by a moving average of ``smooth_bins`` bins
       (default: 2% of the bins, at least 3, odd);
    3. a band is a contiguous run of bins where the smoothed EDS is at least
       ``threshold`` times its peak (default 0.02, i.e. -17 dB);
    4. bands separated by a gap narrower than ``merge_gap_hz`` (default 5% of
       the axis span, i.e. 0.025 fs) are merged.

    The threshold is relative to the peak, so a weak broadband band next to
    strong narrow tones may need a lower ``threshold`` (or more smoothing).

    Parameters
    ----------
    f_hz : array_like, shape (K,)
        Uniform frequency axis (from :func:`wigner_ville`).
    eds : array_like, shape (K,)
        Energy density spectrum (from :func:`energy_density`).

    Returns
    -------
    list of (f_lo_hz, f_hi_hz, share)
        Bands in increasing frequency: edges are the first and last bin
        frequencies inside the band; ``share`` is the fraction of the total
        (clipped, unsmoothed) EDS energy that lies in the band's bins.  In Lee
        et al. (2008) Fig. 8 this gives a low band below about 0.08 fs
        (reference-driven, learnable) and a high band above about 0.15 fs
        (disturbances).
    """
    f_hz = np.asarray(f_hz, dtype=float)
    e = np.clip(np.asarray(eds, dtype=float), 0.0, None)
    if f_hz.shape != e.shape or f_hz.ndim != 1 or f_hz.size < 2:
        raise ValueError("f_hz and eds must be 1-D arrays of the same length (>= 2)")
    if not 0 < threshold < 1:
        raise ValueError(f"threshold must lie in (0, 1), got {threshold!r}")
    total = e.sum()
    if total <= 0:
        return []
    k = f_hz.size
    if smooth_bins is None:
        smooth_bins = max(3, k // 50)
    smooth_bins = int(smooth_bins) | 1
    sm = np.convolve(e, np.ones(smooth_bins) / smooth_bins, mode="same")
    above = sm >= threshold * sm.max()
    # Runs of True.
    d = np.diff(np.concatenate([[0], above.astype(int), [0]]))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1) - 1
    df = f_hz[1] - f_hz[0]
    if merge_gap_hz is None:
        merge_gap_hz = 0.05 * (f_hz[-1] - f_hz[0])
    runs = []
    for a, b in zip(starts, stops):
        if runs and (f_hz[a] - f_hz[runs[-1][1]] - df) < merge_gap_hz:
            runs[-1][1] = b
        else:
            runs.append([a, b])
    return [(float(f_hz[a]), float(f_hz[b]), float(e[a: b + 1].sum() / total)) for a, b in runs]
