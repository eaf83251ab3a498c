"""Figures for the error analysis (Lee et al. 2008 Fig. 8; Feng et al. 2017 Fig. 4, 5).

Every function draws one :class:`matplotlib.figure.Figure` and returns it; when
``path`` is given the figure is also written there, the format following the
extension (``.png``, ``.svg``, ``.pdf``, ...; a PNG without an extension).
matplotlib is imported lazily and figures are drawn on the Agg canvas without
pyplot, so nothing here touches a display or global figure state, and a
figure is freed when the last reference to it goes.

Physical units: the error records arrive in the rig's sensor units (``V``,
``counts``); ``scale`` converts them into ``unit`` (for an error in um:
``scale = 1 / sensor_gain_v_per_um`` of the run, what
:func:`ilcrun.analysis.run.error_unit` gives). Time is in s, frequency in Hz.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["plot_wvd", "plot_dwt", "plot_modulus_maxima"]


def _figure(figsize):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path):
    """Write ``fig`` to ``path`` (format from the extension, PNG without one); return ``fig``.

    ``path`` None writes nothing. An extension matplotlib cannot write raises ValueError.
    """
    if path is None:
        return fig
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lstrip(".").lower()
    fmt = ext or "png"
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise ValueError(f"unsupported figure format {fmt!r}; use one of {sorted(supported)}")
    fig.savefig(path, format=fmt, dpi=150)
    return fig


def _legend(ax, outside=False, **kw):
    """A legend of the entries that have a label, none without; ``outside`` puts it right of the axes.

    Inside, matplotlib's ``loc="best"`` picks the corner with the least data under it; outside,
    the constrained layout makes room for it, so it never covers data.
    """
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    kw.setdefault("fontsize", 8)
    if outside:
        return ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)
    return ax.legend(handles, labels, loc="best", **kw)


def _sq(unit):
    """``unit`` squared, as a label: ``um²``, ``(m/s)²``."""
    return f"({unit})²" if any(c in unit for c in "/ ") else f"{unit}²"


def _db(values, db_range):
    """``10 log10(values)`` floored at ``db_range`` dB below the peak (negative values, e.g. WVD cross
    terms, and zeros sit at the floor). Returns ``(db, floor, peak)``."""
    v = np.asarray(values, dtype=float)
    pos = v[np.isfinite(v) & (v > 0)]
    peak = float(pos.max()) if pos.size else 1.0
    floor = peak * 10.0 ** (-float(db_range) / 10.0)
    return 10.0 * np.log10(np.maximum(np.nan_to_num(v, nan=floor), floor)), 10 * np.log10(floor), 10 * np.log10(peak)


def plot_wvd(e, fs, tfr, t_s, f_hz, if_hz, eds, path=None, title="WVD analysis of tracking error",
             error_label=None, unit="V", scale=1.0, db=False, db_range=60.0):
    """Four-panel WVD analysis of an error record, like Lee et al. (2008) Fig. 8.

    (a) the error record over time, (b) the instantaneous-frequency estimate
    (eq. 37), (c) the energy density spectrum (eq. 38) and (d) the
    distribution (e.g. the SPWVD, eq. 39) as an image with a colour bar; time
    in s, frequency in Hz.

    Parameters
    ----------
    e : array_like
        The error record, in the units of ``tfr`` (the rig's sensor units).
    fs : float
        Sample rate, Hz.
    tfr, t_s, f_hz, if_hz, eds
        Outputs of :func:`~ilcrun.analysis.wigner_ville`,
        :func:`~ilcrun.analysis.instantaneous_frequency` and
        :func:`~ilcrun.analysis.energy_density` (``tfr`` in energy per sample per bin).
    path : path, optional
        Where to write the figure (format from the extension); None writes nothing.
    title : str
    error_label : str, optional
        The y label of panel (a); default ``"error [UNIT]"``.
    unit, scale : str, float
        The unit of the axes, and the factor from the record's units to it (an error in V
        and ``scale = 1 / (V per um)`` gives um). The map is drawn as an energy density in
        ``unit²/Hz`` (``tfr * scale² / df``, df = fs / (2 n_freq) the bin width: its integral
        over frequency is ``|z[n]|²``, z the analytic error), the spectrum (c) in ``unit²·s/Hz``
        (``eds * scale² / (df fs)``, its integral over frequency is the record's energy).
    db, db_range : bool, float
        Draw (c) and (d) in dB re 1 ``unit²/Hz`` (resp. ``unit²·s/Hz``), the colour scale
        spanning ``db_range`` dB below the peak; values below (and the negative values of
        the WVD's cross terms) sit at the floor.

    Returns
    -------
    matplotlib.figure.Figure
        Axes ``fig.axes[0:4]`` are panels (a)-(d), ``fig.axes[4]`` the colour bar.
    """
    scale = float(scale)
    e = np.asarray(e, dtype=float) * scale
    tfr = np.asarray(tfr, dtype=float)
    t_s, f_hz = np.asarray(t_s, dtype=float), np.asarray(f_hz, dtype=float)
    df = f_hz[1] - f_hz[0] if f_hz.size > 1 else fs / 2
    dt = t_s[1] - t_s[0] if t_s.size > 1 else 1 / fs
    density = tfr * scale ** 2 / df                                   # unit^2 / Hz
    spectrum = np.asarray(eds, dtype=float) * scale ** 2 / (df * float(fs))   # unit^2 s / Hz
    u2 = _sq(unit)
    fig = _figure((10, 7))
    fig.suptitle(title)
    ax = fig.subplots(2, 2)
    t_e = np.arange(e.size) / float(fs)
    t_span = (0.0, max(t_e[-1] if t_e.size else 0.0, t_s[-1] if t_s.size else 0.0) or 1.0 / fs)
    ax[0, 0].plot(t_e, e, lw=0.8)
    ax[0, 0].set(title="(a) error record", xlabel="time [s]", ylabel=error_label or f"error [{unit}]",
                 xlim=t_span)
    ax[0, 1].plot(t_s, if_hz, lw=0.8)
    ax[0, 1].set(title="(b) instantaneous frequency (eq. 37)", xlabel="time [s]",
                 ylabel="frequency [Hz]", ylim=(0, fs / 2), xlim=t_span)
    if db:
        spec_db, lo, hi = _db(spectrum, db_range)
        ax[1, 0].plot(f_hz, spec_db, lw=0.8)
        shown = spec_db[spec_db > lo]
        ax[1, 0].set(ylabel=f"energy spectral density [dB re 1 {u2}·s/Hz]",
                     ylim=(max(lo, float(shown.min()) - 3) if shown.size else lo, hi + 3))
    else:
        ax[1, 0].plot(f_hz, spectrum, lw=0.8)
        ax[1, 0].set(ylabel=f"energy spectral density [{u2}·s/Hz]")
    ax[1, 0].set(title="(c) energy density spectrum (eq. 38)", xlabel="frequency [Hz]", xlim=(0, fs / 2))
    extent = (t_s[0] - dt / 2, t_s[-1] + dt / 2, f_hz[0] - df / 2, f_hz[-1] + df / 2)
    if db:
        img, lo, hi = _db(density, db_range)
        im = ax[1, 1].imshow(img, origin="lower", aspect="auto", extent=extent, cmap="viridis",
                             interpolation="nearest", vmin=lo, vmax=hi)
        label = f"energy density [dB re 1 {u2}/Hz]"
    else:
        im = ax[1, 1].imshow(density, origin="lower", aspect="auto", extent=extent, cmap="viridis",
                             interpolation="nearest")
        label = f"energy density [{u2}/Hz]"
    ax[1, 1].set(title="(d) time-frequency distribution", xlabel="time [s]", ylabel="frequency [Hz]",
                 xlim=t_span, ylim=(0, fs / 2))
    fig.colorbar(im, ax=ax[1, 1], label=label)
    return _save(fig, path)


def _band_label(name, ranges, unit):
    lo, hi = ranges.get(name, (np.nan, np.nan))
    return f"{name} [{unit}]\n{lo:g}-{hi:g} Hz"


def _fs_from_ranges(ranges):
    """fs from the sub-bands of eq. (18): cD1 spans fs/4 .. fs/2."""
    if "cD1" not in ranges:
        raise ValueError("give fs: the sub-band ranges hold no cD1 to read it from")
    return 2.0 * float(ranges["cD1"][1])


def plot_dwt(details, ranges, path=None, title="Wavelet detail coefficients", fs=None, wavelet="db1",
             unit="V", scale=1.0):
    """Detail coefficients ``cD_1..cD_p`` stacked against time, like Feng et al. (2017) Fig. 4.

    Parameters
    ----------
    details, ranges : dict
        The first and third outputs of :func:`~ilcrun.analysis.dwt_details`; each panel is
        labelled with its name, unit and eq. (18) sub-band in Hz.
    path : path, optional
        Where to write the figure; None writes nothing.
    title : str
    fs : float, optional
        Sample rate in Hz (default: twice the top of cD1's band, eq. 18).
    wavelet : str
        The wavelet of the decomposition: coefficient ``k`` of ``cD_q`` is drawn at the time of
        the sample it is centred on (:func:`~ilcrun.analysis.coefficient_to_sample`).
    unit, scale : str, float
        The coefficients' unit and the factor from the record's units to it (an orthogonal
        wavelet's coefficients carry the record's unit).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per detail, ``cD1`` at the top, sharing the time axis.
    """
    from ilcrun.filters.wavelet import coefficient_to_sample

    fs = _fs_from_ranges(ranges) if fs is None else float(fs)
    names = list(details)
    fig = _figure((9, 1.8 * len(names) + 1))
    fig.suptitle(title)
    axes = np.atleast_1d(fig.subplots(len(names), 1, sharex=True))
    t_end = 0.0
    for ax, name in zip(axes, names):
        c = np.asarray(details[name], dtype=float) * float(scale)
        q = int(name[2:]) if name[2:].isdigit() else 1
        t = coefficient_to_sample(np.arange(c.size), q, wavelet) / fs
        ax.plot(t, c, lw=0.8)
        ax.set_ylabel(_band_label(name, ranges, unit))
        ax.grid(True, alpha=0.3)
        t_end = max(t_end, c.size * 2.0 ** q / fs)
    axes[0].set_xlim(0.0, t_end)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_modulus_maxima(curve, locations, path=None, title="Smoothed modulus-maximum curve",
                        ylabel=None, reference=None, fs=None, unit="V", scale=1.0):
    """Modulus-maximum curve with the located peaks, like Feng et al. (2017) Fig. 5.

    Parameters
    ----------
    curve : tuple or array_like
        The output of :func:`~ilcrun.analysis.modulus_maximum_curve` (``(n_samples, curve, q)``);
        a bare 1-D array is plotted against the coefficient index instead.
    locations : array_like
        Sample indices (from :func:`~ilcrun.analysis.high_frequency_locations`), marked and
        labelled ``t1..tn``.
    path : path, optional
        Where to write the figure; None writes nothing.
    ylabel : str, optional
        Default ``"|cDq| at modulus maxima [UNIT]"``.
    reference : array_like, optional
        Sample indices found without the DWT (the band-envelope peaks of
        :func:`~ilcrun.analysis.hf_peaks.envelope_peaks`), drawn as dotted lines.
    fs : float, optional
        Sample rate in Hz: the time axis in s (else sample indices).
    unit, scale : str, float
        The curve's unit and the factor from the record's units to it (its magnitude: the
        curve is of ``|cD|``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    scale = abs(float(scale))       # the curve is of magnitudes |cD|
    to_x = (lambda n: np.asarray(n, dtype=float) / float(fs)) if fs else (lambda n: np.asarray(n, dtype=float))
    if isinstance(curve, tuple):
        x, y = to_x(curve[0]), np.asarray(curve[1], dtype=float) * scale
        q = curve[2] if len(curve) > 2 else None
        xlabel = "time [s]" if fs else "sample index n"
    else:
        y = np.asarray(curve, dtype=float) * scale
        x, q, xlabel = np.arange(y.size, dtype=float), None, "coefficient index k"
    fig = _figure((9, 4))
    ax = fig.subplots()
    ax.plot(x, y, lw=1.0, label="modulus-maximum curve" + (f" of cD{q}" if q else ""))
    locations = np.asarray(locations, dtype=float)
    if locations.size:
        lx = to_x(locations) if isinstance(curve, tuple) else locations
        yl = np.interp(lx, x, y)
        ax.plot(lx, yl, "v", color="C3", label="high-frequency locations")
        for i, (px, py) in enumerate(zip(lx, yl), start=1):
            text = f"t{i}={px:.4g} s" if fs and isinstance(curve, tuple) else f"t{i}={int(px)}"
            ax.annotate(text, (px, py), textcoords="offset points", xytext=(0, 6), ha="center", fontsize=8)
    if reference is not None and np.size(reference) and isinstance(curve, tuple):
        for j, n in enumerate(to_x(reference)):
            ax.axvline(n, color="0.5", ls=":", lw=1.0, label="band-envelope peaks (no DWT)" if j == 0 else None)
    ax.set(title=title, xlabel=xlabel,
           ylabel=ylabel or f"|cD{q or ''}| at modulus maxima [{unit}]")
    if x.size:
        ax.set_xlim(float(x.min()), float(x.max()))
    top = float(np.nanmax(y)) if y.size else 0.0
    ax.set_ylim(0.0, 1.15 * top if top > 0 else 1.0)   # room for the t1..tn labels
    ax.grid(True, alpha=0.3)
    _legend(ax, outside=True)
    return _save(fig, path)
