"""Figures of a run's analysis: convergence (Lee et al. 2008, Fig. 12) and
high-frequency locations over iterations (Feng et al. 2017, Fig. 15); of runs side
by side: their errors at one iteration (Fig. 14); and of a sweep: every point's
convergence and its final error.

Like :mod:`ilcrun.analysis.plots`: Agg canvas without pyplot, format from the
extension of ``path``; each function returns the path written.
"""

from __future__ import annotations

import numpy as np

from ilcrun.analysis.plots import _figure, _save

__all__ = ["plot_convergence", "plot_locations", "plot_sweep", "plot_errors"]


def plot_convergence(conv, path, log=False, title=None):
    """RMS error in % of stroke vs iteration, like Lee et al. (2008) Fig. 12.

    ``conv`` is the output of :func:`~ilcrun.analysis.run.rms_convergence`.
    Draws the rig's noise floor as a horizontal line when known and a
    vertical mark at every iteration where the schedule changed the
    reference or the drive frequency.
    """
    it = np.asarray(conv["iteration"])
    fig = _figure((8, 4.5))
    ax = fig.subplots()
    ax.plot(it, conv["rms_pct"], "o-", ms=3, lw=1.0, label="RMS error")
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
    if log:
        ax.set_yscale("log")
    ax.set(xlabel="iteration", ylabel="RMS error [% of stroke]",
           title=title or f"{conv.get('name', 'run')}: RMS tracking error vs iteration")
    if it.size:
        ax.set_xlim(it.min() - 0.5, it.max() + 0.5)
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(loc="upper right")
    return _save(fig, path)


def plot_locations(loc, path, title=None):
    """High-frequency locations over iterations, like Feng et al. (2017) Fig. 15.

    ``loc`` is the output of :func:`~ilcrun.analysis.run.dwt_locations`:
    (a) each location ``t1..tn`` (time in s) against the iteration, (b) the
    smoothed modulus-maximum curves of the iterations with their locations.
    """
    its = np.asarray(loc["iterations"])
    ls = np.asarray(loc["locations_s"], dtype=float)
    fs = float(loc["fs_hz"])
    fig = _figure((9, 7))
    fig.suptitle(title or f"{loc.get('name', 'run')}: high-frequency locations (cD{loc['level']}), "
                          f"iterations {its.min()}-{its.max()}")
    ax = fig.subplots(2, 1)
    for j in range(ls.shape[1]):
        ax[0].plot(its, ls[:, j], "o-", ms=4, lw=0.8, label=f"t{j + 1}")
    ax[0].set(xlabel="iteration", ylabel="location [s]", title="(a) locations vs iteration")
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(loc="upper right", fontsize=7, ncol=min(ls.shape[1], 6))
    cmap = _cmap(len(its))
    for row, (i, curve) in enumerate(zip(its, loc["curves"])):
        n = np.asarray(loc["curve_n"], dtype=float)
        curve = np.asarray(curve, dtype=float)
        if n.size != curve.size:  # a reference of another length
            n = np.linspace(0, 2.0 ** loc["level"] * curve.size, curve.size)
        ax[1].plot(n / fs, curve, lw=0.8, color=cmap[row], label=f"iteration {i}")
        good = ls[row][np.isfinite(ls[row])]
        ax[1].plot(good, np.interp(good, n / fs, curve), "v", color=cmap[row], ms=5)
    ax[1].set(xlabel="time [s]", ylabel=f"|cD{loc['level']}| envelope [V]",
              title="(b) smoothed modulus-maximum curves with locations")
    if len(its) <= 12:
        ax[1].legend(loc="upper right", fontsize=7)
    return _save(fig, path)


def _cmap(n):
    from matplotlib import colormaps

    cm = colormaps["viridis"]
    return [cm(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


_STATUS_COLORS = {"converged": "C2", "completed": "C0", "diverged": "C3", "aborted": "C1",
                  "failed": "0.4", "interrupted": "0.4", "not run": "0.7"}


def plot_sweep(conv, path, title=None):
    """A sweep at a glance: (a) the RMS error (% of stroke, log scale) vs iteration of
    every point, (b) each point's final RMS and MAX error, coloured by its status.

    ``conv`` is the output of :func:`~ilcrun.analysis.run.sweep_convergence` or
    :func:`~ilcrun.analysis.run.compare_runs` (then the points are runs, and a dotted
    mark stands before each iteration where a schedule changed the reference). Points
    that failed a ``--check`` assertion are dashed in (a) and ringed in (b); the
    legend names the points up to 12 of them. The rigs' noise floors are dotted
    lines (up to three distinct ones; runs of more rigs get none).
    """
    from matplotlib import colormaps

    rows = list(conv["rows"])
    what = "point" if conv.get("name") else "run"
    fig = _figure((11, 4.5))
    ax, bx = fig.subplots(1, 2, width_ratios=[3, 2])
    cmap = colormaps["viridis"]
    floors = sorted({round(r["noise_floor_pct"], 12) for r in rows if r.get("noise_floor_pct")})
    for k, r in enumerate(rows):
        y = np.asarray(r.get("rms_pct_series") or [], float)
        if not y.size:
            continue
        ax.plot(np.arange(y.size), y, lw=1.0, color=cmap(k / max(1, len(rows) - 1)),
                ls="--" if r.get("check_failed") else "-",
                label=f"#{r['index']} {r['name']}" if len(rows) <= 12 else None)
    for nf in floors if len(floors) <= 3 else []:    # runs on different rigs: each rig's floor
        ax.axhline(nf, color="k", ls=":", lw=1.0, label=f"noise floor {nf:.3g} %")
        bx.axhline(nf, color="k", ls=":", lw=1.0)
    for j, i in enumerate(conv.get("reference_changes") or []):
        ax.axvline(i - 0.5, color="C3", ls=":", lw=1.0, label="schedule change" if j == 0 else None)
    ax.set_yscale("log")
    ax.set(xlabel="iteration", ylabel="RMS error [% of stroke]", title=f"(a) convergence of every {what}")
    ax.grid(True, alpha=0.3, which="both")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper right", ncol=1 if len(rows) <= 6 else 2)
    if len(rows) > 12:                           # too many for a legend: the colour is the number
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        fig.colorbar(ScalarMappable(Normalize(0, len(rows) - 1), cmap), ax=ax, label=f"{what} #", pad=0.01)
    idx = np.array([r["index"] for r in rows])
    bad = [i for i, r in enumerate(rows) if r.get("check_failed")]
    values = []
    for key, marker, label in (("final_rms_pct", "o", "final RMS"), ("final_max_pct", "^", "final MAX")):
        v = np.array([np.nan if r.get(key) is None else r[key] for r in rows], float)
        values.append(v)
        bx.scatter(idx, v, c=[_STATUS_COLORS.get(r["status"], "0.4") for r in rows], marker=marker, s=22,
                   label=label, zorder=3)
        if bad:
            bx.scatter(idx[bad], v[bad], facecolors="none", edgecolors="C3", s=90, lw=1.2, zorder=4,
                       label="fails a check" if key == "final_rms_pct" else None)
    for status in sorted({r["status"] for r in rows}):
        bx.scatter([], [], c=_STATUS_COLORS.get(status, "0.4"), marker="s", s=22, label=status)
    v = np.concatenate(values) if values else np.zeros(0)
    v = v[np.isfinite(v) & (v > 0)]
    if v.size and v.max() > 20 * v.min():
        bx.set_yscale("log")
    bx.set(xlabel=f"{what} #", ylabel="error [% of stroke]", title=f"(b) final error of every {what}")
    if what == "run" and 0 < idx.size <= 12:
        bx.set_xticks(idx, [r["name"] for r in rows], rotation=25, ha="right", fontsize=8)
    elif 0 < idx.size <= 30:
        bx.set_xticks(idx)
    if what == "run" and 0 < idx.size <= 12:
        bx.set_xlabel("run")
    bx.grid(True, alpha=0.3, which="both")
    bx.legend(fontsize=7, loc="best")
    if title is None:
        title = f"sweep {conv['name']}: {len(rows)} points" if conv.get("name") else f"{len(rows)} runs"
    fig.suptitle(title)
    return _save(fig, path)


def plot_errors(data, path, title=None):
    """The errors of runs at one iteration, like Feng et al. (2017) Fig. 14: (a) the whole
    record, the zoomed window shaded, (b) the zoomed view.

    ``data`` is the output of :func:`~ilcrun.analysis.run.errors_at`; the legend gives
    each run's RMS and MAX error in nm.
    """
    rows = data["rows"]
    t0, t1 = data["zoom_s"]
    fig = _figure((11, 4.5))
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
    it = data["iteration"]
    ax.set(xlabel="time [s]", ylabel="tracking error [nm]", title=title or f"(a) tracking errors at iteration {it}")
    bx.set(xlabel="time [s]", ylabel="tracking error [nm]", title=f"(b) zoomed in: {t0:.4g}-{t1:.4g} s")
    for x in (ax, bx):
        x.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)

