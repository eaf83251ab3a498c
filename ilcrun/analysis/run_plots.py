"""Figures of a run's analysis: convergence (Lee et al. 2008, Fig. 12) and
high-frequency locations over iterations (Feng et al. 2017, Fig. 15); of runs side
by side: their errors at one iteration (Fig. 14); and of a sweep: every point's
convergence and its final error against the swept parameter.

Like :mod:`ilcrun.analysis.plots`: each function returns the
:class:`matplotlib.figure.Figure` it drew (Agg canvas, no pyplot) and writes it to
``path`` when one is given, the format from the extension.
"""

from __future__ import annotations

import math

import numpy as np

from ilcrun.analysis.plots import _figure, _legend, _save

__all__ = ["plot_convergence", "plot_locations", "plot_sweep", "plot_errors", "parameter_unit", "sweep_axis"]


def _spans(*series, factor=10.0) -> bool:
    """The positive finite values of ``series`` span more than ``factor`` (a decade by default)."""
    v = np.concatenate([np.asarray(s, dtype=float).ravel() for s in series]) if series else np.zeros(0)
    v = v[np.isfinite(v) & (v > 0)]
    return bool(v.size) and float(v.max()) > factor * float(v.min())


def plot_convergence(conv, path=None, log=None, title=None):
    """RMS error in % of stroke vs iteration, like Lee et al. (2008) Fig. 12.

    Parameters
    ----------
    conv : dict
        The output of :func:`~ilcrun.analysis.run.rms_convergence`.
    path : path, optional
        Where to write the figure; None writes nothing.
    log : bool or None
        Logarithmic RMS axis (True), linear (False), or (None, the default) logarithmic
        when the RMS spans more than a decade.
    title : str, optional

    Draws the rig's noise floor as a horizontal line when known, a vertical mark at
    every iteration where the schedule changed the reference or the drive frequency,
    and, when the stroke is known, the RMS in um on the right-hand axis.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` the RMS axes (% of stroke), ``fig.axes[1]`` the um axis when drawn.
    """
    from matplotlib.ticker import MaxNLocator

    it = np.asarray(conv["iteration"])
    rms = np.asarray(conv["rms_pct"], dtype=float)
    fig = _figure((8, 4.5))
    ax = fig.subplots()
    ax.plot(it, rms, "o-", ms=3, lw=1.0, label="RMS error")
    nf = conv.get("noise_floor_pct")
    if nf is not None and np.isfinite(nf):
        ax.axhline(nf, color="C2", ls="--", lw=1.0, label=f"noise floor {nf:.3g} %")
    ref = set(int(i) for i in conv.get("reference_changes", []))
    frq = set(int(i) for i in conv.get("frequency_changes", []))
    first = True
    for i in sorted(ref | frq):
        what = "reference and frequency" if i in ref and i in frq else ("frequency" if i in frq else "reference")
        ax.axvline(i - 0.5, color="C3", ls=":", lw=1.2, label="schedule change" if first else None)
        ax.annotate(f"{what} change @ {i}", (i - 0.5, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(3, -3), textcoords="offset points", rotation=90, va="top", fontsize=7,
                    color="C3")
        first = False
    if log is None:
        log = _spans(rms)
    if log:
        ax.set_yscale("log")
    else:
        ax.set_ylim(0.0, None)
    ax.set(xlabel="iteration", ylabel="RMS error [% of stroke]",
           title=title or f"{conv.get('name', 'run')}: RMS tracking error vs iteration")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if it.size:
        ax.set_xlim(it.min() - 0.5, it.max() + 0.5)
    stroke = conv.get("stroke_um")
    if stroke is not None and np.isfinite(stroke) and stroke > 0:
        k = float(stroke) / 100.0
        ax.secondary_yaxis("right", functions=(lambda p: p * k, lambda u: u / k)).set_ylabel("RMS error [um]")
    ax.grid(True, alpha=0.3, which="both")
    _legend(ax)
    return _save(fig, path)


def plot_locations(loc, path=None, title=None):
    """High-frequency locations over iterations, like Feng et al. (2017) Fig. 15.

    ``loc`` is the output of :func:`~ilcrun.analysis.run.dwt_locations`:
    (a) each location ``t1..tn`` (time in s) against the iteration, (b) the
    smoothed modulus-maximum curves of the iterations with their locations, in the
    run's position unit (``loc["error_unit"]``, um when the sensor gain is known).
    Returns the figure; writes it to ``path`` when given.
    """
    from matplotlib.ticker import MaxNLocator

    its = np.asarray(loc["iterations"])
    ls = np.asarray(loc["locations_s"], dtype=float)
    fs = float(loc["fs_hz"])
    scale, unit = abs(float(loc.get("error_scale", 1.0))), loc.get("error_unit", "V")   # of magnitudes
    fig = _figure((10, 7))
    fig.suptitle(title or f"{loc.get('name', 'run')}: high-frequency locations (cD{loc['level']}), "
                          f"iterations {its.min()}-{its.max()}")
    ax = fig.subplots(2, 1)
    for j in range(ls.shape[1]):
        ax[0].plot(its, ls[:, j], "o-", ms=4, lw=0.8, label=f"t{j + 1}")
    ax[0].set(xlabel="iteration", ylabel="location [s]", title="(a) locations vs iteration")
    ax[0].xaxis.set_major_locator(MaxNLocator(integer=True))
    ax[0].grid(True, alpha=0.3)
    _legend(ax[0], outside=True)
    cmap = _cmap(len(its))
    t_end = 0.0
    for row, (i, curve) in enumerate(zip(its, loc["curves"])):
        n = np.asarray(loc["curve_n"], dtype=float)
        curve = np.asarray(curve, dtype=float) * scale
        if n.size != curve.size:  # a reference of another length
            n = np.linspace(0, 2.0 ** loc["level"] * curve.size, curve.size)
        ax[1].plot(n / fs, curve, lw=0.8, color=cmap[row], label=f"iteration {i}" if len(its) <= 12 else None)
        good = ls[row][np.isfinite(ls[row])]
        ax[1].plot(good, np.interp(good, n / fs, curve), "v", color=cmap[row], ms=5)
        t_end = max(t_end, float(n[-1]) / fs if n.size else 0.0)
    ax[1].set(xlabel="time [s]", ylabel=f"|cD{loc['level']}| envelope [{unit}]",
              title="(b) smoothed modulus-maximum curves with locations (v)")
    if t_end > 0:
        ax[1].set_xlim(0.0, t_end)
    ax[1].grid(True, alpha=0.3)
    _legend(ax[1], outside=True)
    if len(its) > 12:
        _colorbar(fig, ax[1], its, "viridis", "iteration")
    return _save(fig, path)


def _cmap(n):
    from matplotlib import colormaps

    cm = colormaps["viridis"]
    return [cm(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


def _colorbar(fig, ax, values, cmap, label):
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    lo, hi = float(np.min(values)), float(np.max(values))
    fig.colorbar(ScalarMappable(Normalize(lo, hi if hi > lo else lo + 1), cmap), ax=ax, label=label, pad=0.01)


_STATUS_COLORS = {"converged": "C2", "completed": "C0", "diverged": "C3", "aborted": "C1",
                  "failed": "0.4", "interrupted": "0.4", "not run": "0.7"}

#: units of config keys that carry none in their name (DAC V per sensor V: Lee 2008's L and K)
_KEY_UNITS = {"learning_gain": "V/V", "feedback_gain": "V/V", "half_width": "samples", "iterations": None,
              "seed": None}
_SUFFIX_UNITS = (("_hz", "Hz"), ("_um", "um"), ("_nm", "nm"), ("_mv", "mV"), ("_v", "V"), ("_ms", "ms"),
                 ("_s", "s"), ("_pct", "%"), ("_db", "dB"), ("_deg", "deg"), ("_rad", "rad"))


def parameter_unit(key: str):
    """The unit of a config key path, from its name: ``controller.q_cutoff_hz`` -> ``"Hz"``.

    Names ending in ``_hz``, ``_um``, ``_v``, ``_s``, ``_pct``, ``_db``... give that unit; the
    BSN half width is in samples, the SCILC / CITE-ILC gains in DAC V per sensor V; None when
    the name says nothing (a seed, a count).
    """
    last = str(key).split(".")[-1]
    if last in _KEY_UNITS:
        return _KEY_UNITS[last]
    for suffix, unit in _SUFFIX_UNITS:
        if last.endswith(suffix):
            return unit
    return None


def _short(key: str) -> str:
    return str(key).split(".")[-1]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def _fmt(v) -> str:
    return f"{v:g}" if _is_number(v) else str(v)


def _with_unit(key):
    unit = parameter_unit(key)
    return f"{_short(key)} [{unit}]" if unit else _short(key)


def sweep_axis(conv) -> dict:
    """How the points of a sweep (or runs compared) spread along the x axis of :func:`plot_sweep` (b).

    The first parameter that varies is the axis. Parameters that vary with it one to one (a
    ``zip``) share it: one label ``a = b [unit]`` when their values are equal, else one tick
    label per value of each (``a / b``). The other varying parameters (a ``grid``, seeds)
    split the points into groups, one series each. Numbers give a numeric axis, anything else
    labelled ticks in order of appearance; runs compared are labelled by name; without
    parameters the axis is the point number.

    Returns
    -------
    dict
        ``x`` (one float per row), ``label`` (the axis label), ``ticks`` (positions and labels,
        or None for automatic ticks), ``groups`` (list of ``(label, row indices)``), ``kind``
        (``"numeric"``, ``"categorical"``, ``"run"`` or ``"index"``), ``keys`` (the axis's
        parameters) and ``varying`` (every parameter that varies).
    """
    rows = list(conv["rows"])
    everything = list(range(len(rows)))
    if not conv.get("name") and not conv.get("parameters"):      # runs compared
        return {"x": [float(k) for k in everything], "label": "run", "kind": "run", "keys": [], "varying": [],
                "ticks": (everything, [str(r.get("name")) for r in rows]), "groups": [("", everything)]}
    params = [r.get("params") if isinstance(r.get("params"), dict) else {} for r in rows]
    keys = [k for k in (conv.get("parameters") or []) if isinstance(k, str)]
    for p in params:
        keys += [k for k in p if k not in keys]

    def values(key):
        return [p.get(key) for p in params]

    varying = [k for k in keys if len({repr(v) for v in values(k)}) > 1]
    if not varying:
        idx = [float(r["index"]) if isinstance(r.get("index"), int) else float(k) for k, r in enumerate(rows)]
        return {"x": idx, "label": "point #", "kind": "index", "keys": [], "varying": [], "ticks": None,
                "groups": [("", everything)]}
    main = varying[0]
    main_v = [repr(v) for v in values(main)]

    def one_to_one(key):
        other = [repr(v) for v in values(key)]
        return len(set(zip(main_v, other))) == len(set(main_v)) == len(set(other))

    companions = [k for k in varying[1:] if one_to_one(k)]
    groupers = [k for k in varying[1:] if k not in companions]
    axis_keys = [main, *companions]
    mv = values(main)
    numeric = all(_is_number(v) for v in mv)
    if numeric:
        x = [float(v) for v in mv]
        order = sorted(set(x))
    else:
        seen = list(dict.fromkeys(repr(v) for v in mv))
        x = [float(seen.index(repr(v))) for v in mv]
        order = list(range(len(seen)))
    same = companions and all(values(k) == mv for k in companions) \
        and len({parameter_unit(k) for k in axis_keys}) == 1
    ticks = None
    if same:
        unit = parameter_unit(main)
        label = " = ".join(_short(k) for k in axis_keys) + (f" [{unit}]" if unit else "")
    elif companions:
        label = " / ".join(_with_unit(k) for k in axis_keys)
    else:
        label = _with_unit(main)
    if (companions and not same) or not numeric:
        first = {}
        for k, xv in enumerate(x):
            first.setdefault(xv, k)
        shown = axis_keys if not same else [main]
        ticks = (order, [" / ".join(_fmt(params[first[xv]].get(k)) for k in shown) for xv in order])
    elif len(order) <= 12:
        ticks = (order, [_fmt(v) for v in order])
    groups: dict = {}
    for k, p in enumerate(params):
        groups.setdefault(", ".join(f"{_short(g)}={_fmt(p.get(g))}" for g in groupers), []).append(k)
    return {"x": x, "label": label, "kind": "numeric" if numeric else "categorical", "keys": axis_keys,
            "varying": varying, "ticks": ticks, "groups": list(groups.items())}


def _point_label(r, keys):
    p = r.get("params") if isinstance(r.get("params"), dict) else {}
    shown = [k for k in keys if k in p]
    if not shown:
        return f"#{r.get('index')} {r.get('name')}"
    return f"#{r.get('index')} " + ", ".join(f"{_short(k)}={_fmt(p[k])}" for k in shown)


def plot_sweep(conv, path=None, title=None):
    """A sweep at a glance: (a) the RMS error (% of stroke, log scale) vs iteration of
    every point, (b) each point's final RMS and MAX error against the swept parameter.

    Parameters
    ----------
    conv : dict
        The output of :func:`~ilcrun.analysis.run.sweep_convergence` or
        :func:`~ilcrun.analysis.run.compare_runs` (then the points are runs, labelled by
        name in (b), and a dotted mark stands before each iteration where a schedule
        changed the reference).
    path : path, optional
        Where to write the figure; None writes nothing.
    title : str, optional

    The x axis of (b) is the swept parameter with its unit (:func:`parameter_unit`): a zip
    of parameters shows them all, categorical values are labelled ticks, the other
    parameters of a grid give one series each (:func:`sweep_axis`). Points that ended other
    than converged or completed carry a cross coloured by their status; points that failed
    a ``--check`` assertion are dashed in (a) and ringed in (b). The legends, outside the
    axes, name the points up to 12 of them (beyond, a colour bar gives the point number or
    the swept value). The rigs' noise floors are dotted lines (up to three distinct ones).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` is (a), ``fig.axes[1]`` (b).
    """
    from matplotlib import colormaps

    rows = list(conv["rows"])
    what = "point" if conv.get("name") else "run"
    axis = sweep_axis(conv)
    x = np.asarray(axis["x"], dtype=float)
    fig = _figure((12, 4.8))
    ax, bx = fig.subplots(1, 2, width_ratios=[1, 1])
    cmap = colormaps["viridis"]
    floors = sorted({round(r["noise_floor_pct"], 12) for r in rows if r.get("noise_floor_pct")})
    by_value = axis["kind"] == "numeric" and len(rows) > 12
    span = (x.min(), x.max()) if x.size else (0.0, 1.0)
    series = []
    for k, r in enumerate(rows):
        y = np.asarray(r.get("rms_pct_series") or [], float)
        if not y.size:
            continue
        series.append(y)
        where = (x[k] - span[0]) / (span[1] - span[0]) if by_value and span[1] > span[0] else k / max(1, len(rows) - 1)
        ax.plot(np.arange(y.size), y, lw=1.0, color=cmap(0.9 * where),
                ls="--" if r.get("check_failed") else "-",
                label=_point_label(r, axis["varying"]) if len(rows) <= 12 else None)
    for nf in floors if len(floors) <= 3 else []:    # runs on different rigs: each rig's floor
        ax.axhline(nf, color="k", ls=":", lw=1.0, label=f"noise floor {nf:.3g} %")
        bx.axhline(nf, color="k", ls=":", lw=1.0, label=f"noise floor {nf:.3g} %")
    for j, i in enumerate(conv.get("reference_changes") or []):
        ax.axvline(i - 0.5, color="C3", ls=":", lw=1.0, label="schedule change" if j == 0 else None)
    if series:
        ax.set_yscale("log")
    ax.set(xlabel="iteration", ylabel="RMS error [% of stroke]", title=f"(a) convergence of every {what}")
    ax.grid(True, alpha=0.3, which="both")
    _legend(ax, outside=True, fontsize=7)
    if len(rows) > 12:                           # too many for a legend: the colour says which
        if by_value:
            _colorbar(fig, ax, x, cmap, axis["label"])
        else:
            _colorbar(fig, ax, [0, len(rows) - 1], cmap, f"{what} #")

    rms = np.array([np.nan if r.get("final_rms_pct") is None else r["final_rms_pct"] for r in rows], float)
    mx = np.array([np.nan if r.get("final_max_pct") is None else r["final_max_pct"] for r in rows], float)
    several = len(axis["groups"]) > 1
    for g, (name, members) in enumerate(axis["groups"]):
        members = sorted(members, key=lambda k: x[k])
        color_rms, color_max = (f"C{g % 10}", f"C{g % 10}") if several else ("C0", "C1")
        for v, marker, ls, what_v, color in ((rms, "o", "-", "final RMS", color_rms),
                                              (mx, "^", "--", "final MAX", color_max)):
            m = [k for k in members if np.isfinite(v[k])]
            if m:
                bx.plot(x[m], v[m], marker=marker, ls=ls, lw=0.9, ms=5, color=color, zorder=3,
                        label=f"{name}: {what_v}" if several else what_v)
    for status in sorted({r["status"] for r in rows} - {"converged", "completed"}):
        m = [k for k, r in enumerate(rows) if r["status"] == status and np.isfinite(rms[k])]
        if m:
            bx.plot(x[m], rms[m], "X", ms=9, color=_STATUS_COLORS.get(status, "0.4"), ls="none", zorder=4,
                    label=status)
    bad = [k for k, r in enumerate(rows) if r.get("check_failed") and np.isfinite(rms[k])]
    if bad:
        bx.plot(x[bad], rms[bad], "o", ms=12, mfc="none", mec="C3", mew=1.2, ls="none", zorder=5,
                label="fails a check")
    if _spans(rms, mx, factor=20.0):
        bx.set_yscale("log")
    bx.set(xlabel=axis["label"], ylabel="final error [% of stroke]",
           title=f"(b) final error of every {what}")
    if axis["ticks"] is not None:
        pos, labels = axis["ticks"]
        long = axis["kind"] == "run" or max((len(s) for s in labels), default=0) > 6
        bx.set_xticks(pos, labels, rotation=25 if long else 0, ha="right" if long else "center", fontsize=8)
    if x.size:
        pad = 0.5 if axis["kind"] != "numeric" else 0.05 * (span[1] - span[0] or 1.0)
        bx.set_xlim(span[0] - pad, span[1] + pad)
    bx.grid(True, alpha=0.3, which="both")
    _legend(bx, outside=True, fontsize=7)
    if title is None:
        title = f"sweep {conv['name']}: {len(rows)} points" if conv.get("name") else f"{len(rows)} runs"
    fig.suptitle(title)
    return _save(fig, path)


def plot_errors(data, path=None, title=None):
    """The errors of runs at one iteration, like Feng et al. (2017) Fig. 14: (a) the whole
    record, the zoomed window shaded, (b) the zoomed view.

    ``data`` is the output of :func:`~ilcrun.analysis.run.errors_at`; the legend, below the
    axes, gives each run's RMS and MAX error in nm. Returns the figure; writes it to
    ``path`` when given.
    """
    rows = data["rows"]
    t0, t1 = data["zoom_s"]
    fig = _figure((11, 5))
    ax, bx = fig.subplots(1, 2, width_ratios=[3, 2])
    colors = [f"C{k}" for k in range(len(rows))] if len(rows) <= 10 else _cmap(len(rows))
    for k, r in enumerate(rows):
        label = f"{r['name']}: RMS {1000 * r['rms_um']:.4g} nm, MAX {1000 * r['max_um']:.4g} nm"
        for x in (ax, bx):
            x.plot(r["t_s"], 1000 * r["e_um"], lw=0.9, color=colors[k], label=label if x is ax else None)
    ax.axvspan(t0, t1, color="0.85", zorder=0, label="zoomed in (b)")
    inside = [1000 * r["e_um"][(r["t_s"] >= t0) & (r["t_s"] <= t1)] for r in rows]
    inside = np.concatenate(inside) if inside else np.zeros(0)
    bx.set_xlim(t0, t1)
    from matplotlib.ticker import MaxNLocator

    bx.xaxis.set_major_locator(MaxNLocator(5))
    if inside.size:
        lo, hi = float(inside.min()), float(inside.max())
        pad = 0.05 * (hi - lo) or 1.0
        bx.set_ylim(lo - pad, hi + pad)
    ends = [r["t_s"][[0, -1]] for r in rows if np.size(r["t_s"])]
    if ends:
        ax.set_xlim(min(e[0] for e in ends), max(e[1] for e in ends))
    it = data["iteration"]
    ax.set(xlabel="time [s]", ylabel="tracking error [nm]", title=title or f"(a) tracking errors at iteration {it}")
    bx.set(xlabel="time [s]", ylabel="tracking error [nm]", title=f"(b) zoomed in: {t0:.4g}-{t1:.4g} s")
    for x in (ax, bx):
        x.grid(True, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(handles), 2), fontsize=7)
    return _save(fig, path)
