"""The scipy routines a run needs, without importing scipy.signal or scipy.ndimage.

Importing scipy.signal takes about half a second (it imports scipy.stats and much
else), more than a whole Feng 2017 experiment computes, and scipy.ndimage a fifth of
one. A run needs six routines of the one and one of the other, given here with their
names, argument conventions and numbers (tests compare every one with scipy's):

* :func:`lfilter` - direct form II transposed, ``a[0]`` normalised away, as
  ``scipy.signal.lfilter`` (from rest, along one axis); the same operations in the
  same order, so the same numbers bit for bit;
* :func:`sosfilt`, :func:`sosfilt_zi`, :func:`sosfiltfilt` - second-order sections
  (rows ``[b0, b1, b2, 1, a1, a2]``), the forward-backward filter with odd extension
  at the ends, each pass started in the steady state of its first sample (as
  ``scipy.signal.sosfiltfilt``), bit for bit;
* :func:`butter_sos` - a digital Butterworth low-pass as second-order sections:
  ``N`` analog prototype poles ``-exp(j pi m / 2N)``, ``m = -N+1, -N+3, ..., N-1``,
  pre-warped to ``4 tan(pi Wn / 2)`` (``Wn`` the cutoff over Nyquist) and mapped by
  the bilinear transform ``z = (4 + s) / (4 - s)``, all zeros at ``z = -1``
  (``scipy.signal.butter(N, Wn, output="sos")``: the same poles, paired with zeros
  into sections as its ``zpk2sos`` does, nearest the unit circle last, the gain in
  the first; bit for bit);
* :func:`gaussian_filter1d` - ``scipy.ndimage.gaussian_filter1d`` (order 0), bit for bit;
* :func:`hilbert` - the analytic signal by the FFT (numpy's, equal to scipy's to rounding);
* :func:`find_peaks` - local maxima (plateaus by their middle), thinned to a minimum
  distance by height, then kept by prominence, as ``scipy.signal.find_peaks`` with
  ``distance`` and ``prominence``.

The filter and peak loops are compiled kernels (:mod:`ilcrun._jit`).
"""

from __future__ import annotations

import numpy as np

from ilcrun._jit import compiled


# -- kernels --------------------------------------------------------------------------------------
def lfilter_kernel(b, a, x, y, z):
    """Direct form II transposed of ``x`` into ``y``; ``a[0] = 1``, ``len(a) = len(b) = len(z) + 1``,
    ``z`` the delays (zero for a start from rest), updated in place."""
    nb = b.size
    for k in range(x.size):
        xn = x[k]
        if nb > 1:
            yn = z[0] + b[0] * xn
            for n in range(nb - 2):
                z[n] = z[n + 1] + xn * b[n + 1] - yn * a[n + 1]
            z[nb - 2] = xn * b[nb - 1] - yn * a[nb - 1]
        else:
            yn = xn * b[0]
        y[k] = yn


def sosfilt_kernel(sos, x, zi):
    """Second-order sections ``sos`` (rows ``b0 b1 b2 1 a1 a2``) over ``x`` in place, delays ``zi``
    (``n_sections x 2``) updated in place."""
    n_sections = sos.shape[0]
    for n in range(x.size):
        x_cur = x[n]
        for s in range(n_sections):
            x_new = sos[s, 0] * x_cur + zi[s, 0]
            zi[s, 0] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[s, 1]
            zi[s, 1] = sos[s, 2] * x_cur - sos[s, 5] * x_new
            x_cur = x_new
        x[n] = x_cur


lfilter_jit = compiled(lfilter_kernel, size_arg=2, aot=[("f8[::1]",) * 5])
sosfilt_jit = compiled(sosfilt_kernel, size_arg=1, aot=[("f8[:, ::1]", "f8[::1]", "f8[:, ::1]")])


# -- filtering ------------------------------------------------------------------------------------
def lfilter(b, a, x, axis=-1, zi=None):
    """Filter ``x`` along ``axis`` with ``b(z^-1) / a(z^-1)`` from rest (``scipy.signal.lfilter(b, a, x, axis)``).

    ``zi`` (1-D ``x`` only): the initial delays, ``max(len(a), len(b)) - 1`` of them, as
    scipy's; then ``(y, zf)`` is returned, ``zf`` the final delays, so that a signal can
    be filtered block by block.
    """
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    x = np.asarray(x, dtype=float)
    if b.ndim != 1 or a.ndim != 1 or not b.size or not a.size:
        raise ValueError("b and a must be non-empty 1-D coefficient arrays")
    if a[0] == 0:
        raise ValueError("a[0] must not be zero")
    if zi is not None:
        if x.ndim != 1:
            raise ValueError("zi is supported for 1-D x only")
        n = max(a.size, b.size)
        z = np.array(zi, dtype=float).reshape(-1)
        if z.size != n - 1:
            raise ValueError(f"zi must hold {n - 1} delays, got {z.size}")
        bb = np.zeros(n)
        aa = np.zeros(n)
        bb[:b.size] = b / a[0]
        aa[:a.size] = a / a[0]
        y = np.empty(x.size)
        if n == 1:
            return x * bb[0], z
        lfilter_jit(bb, aa, np.ascontiguousarray(x), y, z)
        return y, z
    if x.ndim != 1:
        rows = np.ascontiguousarray(np.moveaxis(x, axis, -1))    # one copy, not one per row
        out = np.empty(rows.shape)
        for idx in np.ndindex(rows.shape[:-1]):
            out[idx] = lfilter(b, a, rows[idx])
        return np.moveaxis(out, -1, axis)
    if a.size == 1:   # FIR: scipy convolves
        return np.convolve(b / a[0], x)[:x.size]
    n = max(a.size, b.size)
    bb = np.zeros(n)
    aa = np.zeros(n)
    bb[:b.size] = b / a[0]
    aa[:a.size] = a / a[0]
    y = np.empty(x.size)
    lfilter_jit(bb, aa, np.ascontiguousarray(x), y, np.zeros(n - 1))
    return y


def _as_sos(sos) -> np.ndarray:
    sos = np.ascontiguousarray(np.atleast_2d(np.asarray(sos, dtype=float)))
    if sos.ndim != 2 or sos.shape[1] != 6:
        raise ValueError("sos must have shape (n_sections, 6)")
    if not np.all(sos[:, 3] == 1.0):
        raise ValueError("sos[:, 3] must be 1 (normalised sections)")
    return sos


def sosfilt(sos, x, zi=None):
    """Filter the 1-D record ``x`` with second-order sections (``scipy.signal.sosfilt``).

    ``zi`` (``n_sections x 2``): initial delays; then ``(y, zf)`` is returned, else ``y``.
    """
    sos = _as_sos(sos)
    y = np.array(x, dtype=float)   # a copy: filtered in place
    if y.ndim != 1:
        raise ValueError("x must be 1-D")
    z = np.zeros((sos.shape[0], 2)) if zi is None else np.array(zi, dtype=float).reshape(sos.shape[0], 2)
    sosfilt_jit(sos, y, z)
    return y if zi is None else (y, z)


def lfilter_zi(b, a):
    """Steady-state delays of :func:`lfilter` for a unit step (``scipy.signal.lfilter_zi``)."""
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    while a.size > 1 and a[0] == 0.0:
        a = a[1:]
    if a[0] != 1.0:
        b = b / a[0]
        a = a / a[0]
    n = max(a.size, b.size)
    a = np.concatenate([a, np.zeros(n - a.size)])
    b = np.concatenate([b, np.zeros(n - b.size)])
    companion = np.zeros((n - 1, n - 1))
    companion[0] = -a[1:] / a[0]
    companion[np.arange(1, n - 1), np.arange(n - 2)] = 1.0
    return np.linalg.solve(np.eye(n - 1) - companion.T, b[1:] - a[1:] * b[0])


def sosfilt_zi(sos):
    """Steady-state delays of :func:`sosfilt` for a unit step (``scipy.signal.sosfilt_zi``)."""
    sos = _as_sos(sos)
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s in range(sos.shape[0]):
        b, a = sos[s, :3], sos[s, 3:]
        zi[s] = scale * lfilter_zi(b, a)
        scale *= b.sum() / a.sum()
    return zi


def sosfiltfilt(sos, x, padlen=None):
    """Forward-backward (zero-phase) :func:`sosfilt` of the 1-D record ``x`` (``scipy.signal.sosfiltfilt``).

    The record is extended at each end by ``padlen`` samples of odd extension
    (``2 x[0] - x[padlen:0:-1]``; default ``3 (2 n_sections + 1)`` less the trailing
    zero coefficients) and each pass starts from the steady state of its first sample.
    """
    sos = _as_sos(sos)
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError("x must be 1-D")
    if padlen is None:
        ntaps = 2 * sos.shape[0] + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
        edge = 3 * ntaps
    else:
        edge = int(padlen)
    if x.size <= edge:
        raise ValueError(f"the length of x must be greater than padlen, which is {edge}")
    if edge > 0:
        ext = np.concatenate([2 * x[:1] - x[edge:0:-1], x, 2 * x[-1:] - x[-2:-(edge + 2):-1]])
    else:
        ext = x
    zi = sosfilt_zi(sos)
    y, _ = sosfilt(sos, ext, zi=zi * ext[0])
    y, _ = sosfilt(sos, y[::-1], zi=zi * y[-1])
    y = y[::-1]
    return y[edge:-edge] if edge > 0 else y


# -- design ---------------------------------------------------------------------------------------
def butter_sos(order: int, cutoff_hz: float, fs_hz: float) -> np.ndarray:
    """Digital Butterworth low-pass of ``order`` with -3 dB at ``cutoff_hz`` as second-order sections
    (``scipy.signal.butter(order, cutoff_hz, fs=fs_hz, output="sos")``; see the module notes)."""
    n = int(order)
    if n < 1:
        raise ValueError(f"order must be at least 1, got {order!r}")
    wn = 2 * float(cutoff_hz) / float(fs_hz)
    if not 0 < wn < 1:
        raise ValueError(f"cutoff_hz must lie in (0, {fs_hz / 2:g}) Hz, got {cutoff_hz!r}")
    m = np.arange(-n + 1, n, 2)
    p = -np.exp(1j * np.pi * m / (2 * n))           # analog prototype (buttap)
    warped = 2 * 2.0 * np.tan(np.pi * wn / 2.0)     # pre-warped, fs = 2
    p = warped * p
    k = warped ** n
    fs2 = 4.0
    k = k * np.real(1.0 / np.prod(fs2 - p))         # bilinear transform; n zeros at -1
    p = (fs2 + p) / (fs2 - p)
    # Sections as scipy.signal.zpk2sos pairs them ("nearest"): one pole of each conjugate
    # pair, an odd order's real pole with a pole at 0 (and a zero at 0 beside the n at -1);
    # the pole nearest the unit circle goes into the last section, with the nearest zeros.
    tiny = 100 * np.finfo(float).eps * np.abs(p)
    poles = list(p[p.imag > tiny]) + sorted(p[np.abs(p.imag) <= tiny].real) + ([0.0] if n % 2 else [])
    zeros = [-1.0] * n + ([0.0] if n % 2 else [])
    sos = np.zeros(((n + 1) // 2, 6))
    for si in range(sos.shape[0] - 1, -1, -1):
        p1 = poles.pop(int(np.argmin(np.abs(1 - np.abs(np.array(poles))))))
        if np.iscomplexobj(p1) and p1.imag != 0:
            p2 = np.conj(p1)
        else:
            reals = [i for i, q in enumerate(poles) if not (np.iscomplexobj(q) and q.imag != 0)]
            p2 = poles.pop(reals[int(np.argmin([abs(1 - abs(poles[i])) for i in reals]))])
        z1 = zeros.pop(int(np.argsort(np.abs(np.array(zeros) - p1))[0]))
        z2 = zeros.pop(int(np.argsort(np.abs(np.array(zeros) - p1))[0]))
        sos[si, :3] = np.real(np.poly([z1, z2]))
        sos[si, 3:] = np.real(np.poly([p1, p2]))
    sos[0, :3] *= k
    return sos


# -- smoothing ------------------------------------------------------------------------------------
_PAD_MODES = {"nearest": "edge", "reflect": "symmetric", "mirror": "reflect"}


def gaussian_filter1d(x, sigma: float, mode: str = "reflect", truncate: float = 4.0):
    """Gaussian smoothing of the 1-D record ``x`` (``scipy.ndimage.gaussian_filter1d``, order 0).

    Weights ``exp(-k^2 / 2 sigma^2)``, ``|k| <= int(truncate sigma + 0.5)``, normalised to
    sum 1; the ends extended by ``mode`` ("nearest": the end sample repeated, "reflect":
    mirrored about the edge, "mirror": about the end sample). Summed as scipy.ndimage
    sums a symmetric kernel (the outermost pair first), so the numbers are the same bit
    for bit. (scipy.ndimage takes a fifth of a second to import.)
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError("x must be 1-D")
    if mode not in _PAD_MODES:
        raise ValueError(f"mode must be one of {', '.join(_PAD_MODES)}, not {mode!r}")
    sd = float(sigma)
    r = int(truncate * sd + 0.5)
    k = np.arange(-r, r + 1)
    w = np.exp(-0.5 / (sd * sd) * k ** 2)
    w = w / w.sum()
    n = x.size
    xp = np.pad(x, r, mode=_PAD_MODES[mode])
    out = xp[r:r + n] * w[r]
    for j in range(r, 0, -1):
        out += (xp[r - j:r - j + n] + xp[r + j:r + j + n]) * w[r - j]
    return out


# -- analysis -------------------------------------------------------------------------------------
def hilbert(x):
    """Analytic signal ``x + j H{x}`` of the real 1-D record ``x`` (``scipy.signal.hilbert``)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    if n == 0:
        raise ValueError("x must not be empty")
    xf = np.fft.fft(x)
    if n % 2 == 0:
        xf[1:n // 2] *= 2.0
        xf[n // 2 + 1:] = 0.0
    else:
        xf[1:(n + 1) // 2] *= 2.0
        xf[(n + 1) // 2:] = 0.0
    return np.fft.ifft(xf)


def local_maxima_kernel(x, out):
    """Write the indices of the local maxima of ``x`` into ``out`` (a flat peak by its middle
    sample, rounded down); returns how many."""
    m = 0
    i = 1
    i_max = x.size - 1
    while i < i_max:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < i_max and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                out[m] = (i + ahead - 1) // 2
                m += 1
                i = ahead
        i += 1
    return m


def select_by_distance_kernel(peaks, order, distance, keep):
    """Clear ``keep`` of every peak closer than ``distance`` samples to a higher one (``order``:
    the peaks by ascending height, as ``np.argsort`` gives them)."""
    for i in range(peaks.size - 1, -1, -1):
        j = order[i]
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and peaks[j] - peaks[k] < distance:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < peaks.size and peaks[k] - peaks[j] < distance:
            keep[k] = False
            k += 1


def prominences_kernel(x, peaks, out):
    """Each peak's height above the higher of the lowest samples on either side before a higher one."""
    for n in range(peaks.size):
        pk = peaks[n]
        top = x[pk]
        i = pk
        left = top
        while i >= 0 and x[i] <= top:
            if x[i] < left:
                left = x[i]
            i -= 1
        i = pk
        right = top
        while i < x.size and x[i] <= top:
            if x[i] < right:
                right = x[i]
            i += 1
        out[n] = top - max(left, right)


local_maxima_jit = compiled(local_maxima_kernel, aot=[("f8[::1]", "i8[::1]")])
select_by_distance_jit = compiled(select_by_distance_kernel, aot=[("i8[::1]", "i8[::1]", "i8", "b1[::1]")])
prominences_jit = compiled(prominences_kernel, aot=[("f8[::1]", "i8[::1]", "f8[::1]")])


def peak_prominences(x, peaks):
    """Prominence of each peak: its height above the higher of the lowest points on either side
    before a higher sample (``scipy.signal.peak_prominences`` without a window)."""
    x = np.ascontiguousarray(x, dtype=float)
    peaks = np.ascontiguousarray(peaks, dtype=np.int64)
    out = np.empty(peaks.size)
    prominences_jit(x, peaks, out)
    return out


def find_peaks(x, distance=None, prominence=None):
    """Peaks of the 1-D record ``x`` (``scipy.signal.find_peaks(x, distance=..., prominence=...)``).

    Local maxima, then (``distance``, samples >= 1) the highest ones at least that far
    apart, then (``prominence``) those of at least that prominence. Returns ``(peaks,
    properties)``, ``properties["prominences"]`` when ``prominence`` is given.
    """
    x = np.ascontiguousarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError("x must be 1-D")
    found = np.empty(x.size // 2 + 1, dtype=np.int64)
    peaks = found[:local_maxima_jit(x, found)].copy()
    props = {}
    if distance is not None:
        if distance < 1:
            raise ValueError("distance must be at least 1")
        keep = np.ones(peaks.size, dtype=bool)
        order = np.ascontiguousarray(np.argsort(x[peaks]), dtype=np.int64)
        select_by_distance_jit(peaks, order, int(np.ceil(distance)), keep)
        peaks = peaks[keep]
    if prominence is not None:
        prom = peak_prominences(x, peaks)
        keep = prom >= prominence
        peaks = peaks[keep]
        props["prominences"] = prom[keep]
    return peaks, props
