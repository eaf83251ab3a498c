"""The analyses of ``ilcrun analyze``, each as one function: numbers, a text table and figure files.

Every ``ilcrun analyze`` form is a call of one function here, with the same
name and the same options as keywords, so a notebook gets what the command
prints and writes:

* :func:`analyze` - per-iteration RMS and MAX of one run and the convergence
  plot (Lee et al. 2008, Fig. 12);
* :func:`analyze_sweep` / :func:`analyze_compare` - several runs side by side
  (a sweep folder, or runs compared like Lee Fig. 12 and Feng et al. 2017 Fig. 13);
* :func:`analyze_errors_at` - the runs' errors at one iteration (Feng Fig. 14, Table II);
* :func:`analyze_wvd` - time-frequency analysis of one error record (Lee Fig. 8);
* :func:`analyze_dwt` - wavelet analysis of one error record (Feng Figs. 4, 5)
  or of several iterations (Feng Fig. 15).

Each returns an :class:`AnalysisReport`. A figure is written with its numbers
beside it (:func:`write_figure_bundle`: ``NAME.png``, ``NAME.json``,
``NAME.npz``), in ``out_dir`` (default ``RUN-stem.analysis/`` beside the run)
unless ``figure`` names the path, and not at all with ``no_figure=True``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ilcrun.errors import EnvironmentProblem, IlcrunError, RunFileError

__all__ = ["AnalysisReport", "jsonable", "write_figure_bundle", "figure_path", "check_figure_path",
           "parse_iterations", "parse_zoom", "detail_energies", "convergence_table", "convergence_csv",
           "analyze", "analyze_sweep", "analyze_compare", "analyze_errors_at", "analyze_wvd", "analyze_dwt"]

#: columns of :func:`convergence_csv`
CSV_COLUMNS = ("iteration", "reference_id", "drive_frequency_hz", "rms_v", "max_v", "rms_um", "max_um",
               "rms_pct", "max_pct", "clipped", "saturated")


@dataclass
class AnalysisReport:
    """What one analysis gives.

    Attributes
    ----------
    numbers : dict
        The numbers of the analysis, as written to the figure's ``.json``.
    text : str
        The table ``ilcrun analyze`` prints.
    files : list of Path
        The files written (figures, then their ``.json`` and ``.npz``), in order.
    notes : list of str
        Remarks for the user (e.g. no figure because the run holds no iteration yet).
    """

    numbers: dict
    text: str
    files: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def to_json(self) -> str:
        """``numbers`` and the ``figures`` written, as strict JSON (what ``--json`` prints)."""
        return json.dumps(jsonable(dict(self.numbers, figures=[str(p) for p in self.files])), indent=2)


def jsonable(obj):
    """``obj`` with arrays as lists, numpy scalars as Python numbers and NaN / inf as None (strict JSON).

    Parameters
    ----------
    obj : dict, list, tuple, ndarray, numpy scalar or any JSON value
        Nested containers are converted element by element; dict keys become strings.

    Returns
    -------
    A value ``json.dumps`` accepts without ``NaN`` or ``Infinity``.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def check_figure_path(path) -> None:
    """Refuse a figure path whose extension matplotlib cannot write (:class:`IlcrunError`).

    Parameters
    ----------
    path : str, Path or None
        The figure path; None or a path without extension pass (PNG). The formats are
        matplotlib's (``FigureCanvasBase.get_supported_filetypes``).
    """
    if path is None:
        return
    ext = Path(path).suffix.lstrip(".").lower()
    if not ext:
        return
    from matplotlib.backend_bases import FigureCanvasBase

    if ext not in FigureCanvasBase.get_supported_filetypes():
        raise IlcrunError(f"--figure {path}: unsupported figure format {ext!r}; use .png, .svg or .pdf")


def figure_path(figure, out_dir, default_name: str) -> Path:
    """Where a figure goes: ``figure`` (``.png`` added when it has no extension), else ``out_dir/default_name.png``.

    Parameters
    ----------
    figure : str, Path or None
        The path asked for.
    out_dir : str or Path
        The folder of figures with default names.
    default_name : str
        The figure's file name without extension.

    Returns
    -------
    Path
    """
    if figure is not None:
        p = Path(figure)
        return p if p.suffix else p.with_suffix(".png")
    return Path(out_dir) / f"{default_name}.png"


def _out_dir(run_path, out_dir) -> Path:
    """``out_dir``, else ``RUN-stem.analysis/`` beside ``run_path``."""
    run_path = Path(run_path)
    return Path(out_dir) if out_dir else run_path.with_name(run_path.stem + ".analysis")


def write_figure_bundle(fig_path, draw, numbers: dict, arrays: dict | None = None, also=()) -> list:
    """Draw a figure and write its numbers beside it: ``NAME.ext``, ``NAME.json`` and ``NAME.npz``.

    Parameters
    ----------
    fig_path : str or Path
        The figure file; its folder is created. The extension picks the format.
    draw : callable
        ``draw(fig_path)`` draws and saves the figure (and those of ``also``).
    numbers : dict
        Written as strict JSON (:func:`jsonable`) to ``NAME.json``.
    arrays : dict of array_like, optional
        Written to ``NAME.npz`` (``numpy.savez_compressed``); nothing when empty.
    also : sequence of path
        Further figure files ``draw`` writes, listed after ``fig_path``.

    Returns
    -------
    list of Path
        The files written, in order: figure(s), ``.json``, ``.npz``.

    Raises
    ------
    IlcrunError
        The figure cannot be drawn from these numbers (exit 2).
    EnvironmentProblem
        A file cannot be written (exit 3).
    """
    fig_path = Path(fig_path)
    written = []
    try:
        fig_path.parent.mkdir(parents=True, exist_ok=True)
        try:
            draw(fig_path)
        except ValueError as exc:
            raise IlcrunError(f"{fig_path}: {exc}") from None
        written += [fig_path, *(Path(p) for p in also)]
        js = fig_path.with_suffix(".json")
        js.write_text(json.dumps(jsonable(numbers), indent=2) + "\n")
        written.append(js)
        if arrays:
            npz = fig_path.with_suffix(".npz")
            np.savez_compressed(npz, **{k: np.asarray(v) for k, v in arrays.items()})
            written.append(npz)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot write {fig_path}: {exc.strerror or exc}") from None
    return written


def parse_iterations(spec: str, n: int) -> list:
    """Iterations selected by ``spec``: ``A:B`` (inclusive), ``A:B:STEP``, ``A:`` (to the last) or ``a,b,c``.

    Parameters
    ----------
    spec : str
        The selection, as ``ilcrun analyze RUN dwt --iterations`` takes it.
    n : int
        Number of iterations in the run (valid ones: ``0 .. n-1``).

    Returns
    -------
    list of int

    Raises
    ------
    IlcrunError
        ``spec`` is malformed, selects nothing or an iteration outside the run.
    """
    spec = spec.strip()
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) > 3:
                raise ValueError
            a = int(parts[0]) if parts[0] else 0
            b = int(parts[1]) if len(parts) > 1 and parts[1] else n - 1
            s = int(parts[2]) if len(parts) > 2 and parts[2] else 1
            if s < 1:
                raise ValueError
            its = list(range(a, b + 1, s))
        else:
            its = [int(x) for x in spec.split(",") if x.strip()]
    except ValueError:
        raise IlcrunError(f"--iterations {spec!r}: use A:B (inclusive), A:B:STEP, A: or a,b,c") from None
    if not its:
        raise IlcrunError(f"--iterations {spec!r} selects no iteration")
    bad = [i for i in its if not 0 <= i < n]
    if bad:
        raise IlcrunError(f"--iterations {spec!r}: iteration {bad[0]} is not in the run (it holds 0..{n - 1})")
    return its


def parse_zoom(text):
    """``"T0:T1"`` (seconds) -> ``(t0, t1)``; None -> None.

    Raises
    ------
    IlcrunError
        Not two finite numbers separated by ``:``.
    """
    if text is None:
        return None
    try:
        t0, t1 = (float(x) for x in str(text).split(":"))
    except ValueError:
        raise IlcrunError(f"--zoom {text}: expected T0:T1 in seconds, e.g. 0.05:0.07") from None
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise IlcrunError(f"--zoom {text}: expected finite times")
    return t0, t1


def detail_energies(details: dict) -> dict:
    """Energy of each set of DWT coefficients, ``E_j = sum_n cD_j[n]^2`` (V^2).

    With an orthogonal wavelet (db1 = Haar, Feng et al. 2017 section 3.2) the
    energies of ``cD1 .. cDp`` and ``cAp`` add up to the record's energy
    ``sum_n e[n]^2`` (Parseval), so each says how much of the error lies in the
    band of eq. (18).

    Parameters
    ----------
    details : dict of array_like
        ``{"cD1": coefficients, ...}`` as :func:`ilcrun.analysis.dwt_details` returns.

    Returns
    -------
    dict of float
        Same keys, the energy of each in V^2.
    """
    return {name: float(np.sum(np.asarray(c, dtype=float) ** 2)) for name, c in details.items()}


def _fmt(v, spec):
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def _pct(v):
    return "-" if v is None else f"{v:.3f}"


def _csv_value(v):
    v = v.item() if isinstance(v, np.generic) else v
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return v


def convergence_table(conv: dict) -> str:
    """The table ``ilcrun analyze RUN`` prints, from :func:`ilcrun.analysis.rms_convergence`'s dict."""
    c = conv
    lines = [f"run        {c['path']}",
             f"name       {c['name']}   status {c['status']}   fs {_fmt(c['fs_hz'], 'g')} Hz   "
             f"stroke {_fmt(c['stroke_um'], 'g')} um",
             f"noise floor {_fmt(c['noise_floor_um'], '.4f')} um ({_fmt(c['noise_floor_pct'], '.3f')} % of stroke)",
             "reference changes at " + (", ".join(map(str, c["reference_changes"])) or "-")
             + "   drive frequency changes at " + (", ".join(map(str, c["frequency_changes"])) or "-")]
    if not len(c["iteration"]):
        lines.append("no completed iteration yet")
        return "\n".join(lines)
    lines.append("  iter      RMS V    RMS um   RMS %       MAX V    MAX um   MAX %  ref   f Hz")
    changed = set(int(i) for i in c["reference_changes"]) | set(int(i) for i in c["frequency_changes"])
    for k, i in enumerate(c["iteration"]):
        mark = "*" if int(i) in changed else " "
        lines.append(f"{mark} {i:4d}  {c['rms_v'][k]:9.6f} {c['rms_um'][k]:9.4f} {c['rms_pct'][k]:7.3f}   "
                     f"{c['max_v'][k]:9.6f} {c['max_um'][k]:9.4f} {c['max_pct'][k]:7.3f}  "
                     f"{c['reference_id'][k]:3d}  {_fmt(c['drive_frequency_hz'][k], '5.1f')}")
    best = int(np.nanargmin(c["rms_pct"]))
    lines.append(f"RMS initial {c['rms_pct'][0]:.3f} %   final {c['rms_pct'][-1]:.3f} %   "
                 f"best {c['rms_pct'][best]:.3f} % at iteration {c['iteration'][best]}"
                 + ("   (* schedule change)" if changed else ""))
    return "\n".join(lines)


def convergence_csv(conv: dict) -> str:
    """:func:`ilcrun.analysis.rms_convergence`'s per-iteration table as CSV (columns :data:`CSV_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for k in range(len(conv["iteration"])):
        w.writerow([_csv_value(conv[c][k]) for c in CSV_COLUMNS])
    return buf.getvalue()


def _open(run):
    """The run, opened if it is a path; a folder is refused (a sweep folder is :func:`analyze_sweep`'s)."""
    from ilcrun.analysis.run import _open as open_

    if isinstance(run, (str, os.PathLike)) and Path(run).is_dir():
        raise IlcrunError(f"{run} is a folder, not a run file (a sweep folder is analysed alone: "
                          f"ilcrun analyze {run})")
    return open_(run)


def _iteration_or_last(run, iteration):
    if iteration is not None:
        return iteration
    n = len(run.iterations)
    if n == 0:
        raise IlcrunError(f"{run.path} holds no completed iteration yet")
    return n - 1


def analyze(run, log: bool | None = None, figure=None, out_dir=None, no_figure: bool = False) -> AnalysisReport:
    """Per-iteration RMS and MAX of one run and its convergence plot (Lee et al. 2008, Fig. 12).

    Parameters
    ----------
    run : Run or path
        The run (:func:`ilcrun.open_run`); a run still being written gives the
        iterations completed so far.
    log : bool or None
        RMS axis of the convergence plot: logarithmic (True), linear (False) or, None,
        logarithmic when the RMS spans more than a decade
        (:func:`ilcrun.analysis.run_plots.plot_convergence`).
    figure, out_dir, no_figure
        Where the figure goes (default ``RUN-stem.analysis/convergence.png``), or none.

    Returns
    -------
    AnalysisReport
        ``numbers`` is :func:`ilcrun.analysis.rms_convergence`'s dict;
        ``text`` its table (:func:`convergence_table`).
    """
    check_figure_path(figure)
    from ilcrun.analysis.run import rms_convergence

    from ilcrun.reader import damage_line

    run = _open(run)
    # the table reads the index; a listed iteration file that is missing, cut or not HDF5 is
    # damage to report, not to tabulate over (structural check: microseconds per file)
    damaged = damage_line(run.damaged(read=False))
    if damaged:
        raise RunFileError(damaged)
    conv = rms_convergence(run)
    files, notes = [], []
    if len(conv["iteration"]):
        if not no_figure:
            from ilcrun.analysis.run_plots import plot_convergence

            files = write_figure_bundle(figure_path(figure, _out_dir(run.path, out_dir), "convergence"),
                                        lambda p: plot_convergence(conv, p, log=log), conv)
    elif not no_figure:
        notes.append(f"{run.path} holds no completed iteration yet; no figure")
    return AnalysisReport(conv, convergence_table(conv), files, notes)


def _points(conv, fig_path, no_figure, heading) -> AnalysisReport:
    """The table and figure of several runs (a sweep's points, or runs compared)."""
    files = []
    if conv["rows"] and not no_figure:
        from ilcrun.analysis.run_plots import plot_sweep

        files = write_figure_bundle(fig_path, lambda p: plot_sweep(conv, p), conv)
    head = f"{'#':>4}  {'status':10s} {'check':5s} {'initial %':>9s} {'best %':>8s} {'final %':>8s} " \
           f"{'MAX %':>8s} {'conv@':>5s} {'iters':>5s}  name"
    lines = [heading, head]
    for r in conv["rows"]:
        check = "FAIL" if r["check_failed"] else (r.get("check") or "-")
        lines.append(f"{r['index']:4d}  {r['status']:10s} {check:5s} "
                     f"{_pct(r.get('initial_rms_pct')):>9s} {_pct(r.get('best_rms_pct')):>8s} "
                     f"{_pct(r.get('final_rms_pct')):>8s} {_pct(r.get('final_max_pct')):>8s} "
                     f"{'-' if r.get('converged_at') is None else r['converged_at']:>5} "
                     f"{'-' if r.get('iterations') is None else r['iterations']:>5}  {r['name']}")
    return AnalysisReport(conv, "\n".join(lines), files)


def analyze_sweep(sweep_dir, figure=None, out_dir=None, no_figure: bool = False) -> AnalysisReport:
    """Every point of a sweep folder: RMS error per iteration, final RMS and MAX, status and check.

    Parameters
    ----------
    sweep_dir : path
        What ``ilcrun sweep --out DIR`` wrote.
    figure, out_dir, no_figure
        Where the figure goes (default ``DIR/analysis/sweep.png``), or none.

    Returns
    -------
    AnalysisReport
        ``numbers`` is :func:`ilcrun.analysis.sweep_convergence`'s dict.
    """
    from ilcrun.analysis.run import sweep_convergence

    check_figure_path(figure)
    sweep_dir = Path(sweep_dir)
    conv = sweep_convergence(sweep_dir)
    return _points(conv, figure_path(figure, _out_dir(sweep_dir, out_dir or sweep_dir / "analysis"), "sweep"),
                   no_figure, f"sweep {conv['name']}: {len(conv['rows'])} points")


def analyze_compare(runs, figure=None, out_dir=None, no_figure: bool = False) -> AnalysisReport:
    """Runs side by side (Lee et al. 2008 Fig. 12, Feng et al. 2017 Fig. 13).

    Parameters
    ----------
    runs : sequence of Run or path
    figure, out_dir, no_figure
        Where the figure goes (default ``FIRST-RUN-stem.analysis/compare.png``), or none.

    Returns
    -------
    AnalysisReport
        ``numbers`` is :func:`ilcrun.analysis.compare_runs`'s dict.
    """
    from ilcrun.analysis.run import compare_runs

    check_figure_path(figure)
    opened = [_open(r) for r in runs]
    conv = compare_runs(opened)
    return _points(conv, figure_path(figure, _out_dir(opened[0].path, out_dir), "compare"), no_figure,
                   f"{len(opened)} runs")


def analyze_errors_at(runs, iteration: int, zoom_s=None, figure=None, out_dir=None,
                      no_figure: bool = False) -> AnalysisReport:
    """The runs' tracking errors at one iteration, whole and zoomed (Feng et al. 2017 Fig. 14, Table II).

    Parameters
    ----------
    runs : sequence of Run or path
    iteration : int
    zoom_s : (t0, t1) or None
        The zoomed window in s (default: a tenth of the record around the largest error).
    figure, out_dir, no_figure
        Where the figure goes (default ``FIRST-RUN-stem.analysis/errors-K.png``), or none.

    Returns
    -------
    AnalysisReport
        ``numbers``: ``iteration``, ``zoom_s`` and per run ``name``, ``path``,
        ``reference_id``, ``rms_um``, ``max_um``; ``text``: their RMS and MAX in nm.
    """
    from ilcrun.analysis.run import errors_at

    check_figure_path(figure)
    opened = [_open(r) for r in runs]
    data = errors_at(opened, iteration, zoom_s)
    numbers = {"iteration": data["iteration"], "zoom_s": list(data["zoom_s"]),
               "runs": [{k: r[k] for k in ("name", "path", "reference_id", "rms_um", "max_um")} for r in data["rows"]]}
    arrays = {}
    for k, r in enumerate(data["rows"]):
        arrays[f"t_s_{k}"], arrays[f"e_um_{k}"] = r["t_s"], r["e_um"]
    files = []
    if not no_figure:
        from ilcrun.analysis.run_plots import plot_errors

        files = write_figure_bundle(figure_path(figure, _out_dir(opened[0].path, out_dir), f"errors-{iteration}"),
                                    lambda p: plot_errors(data, p), numbers, arrays)
    lines = [f"tracking errors at iteration {iteration}", f"{'RMS nm':>10s} {'MAX nm':>10s} {'ref':>4s}  run"]
    for r in data["rows"]:
        lines.append(f"{1000 * r['rms_um']:10.2f} {1000 * r['max_um']:10.2f} {r['reference_id']:4d}  "
                     f"{r['name']} ({r['path']})")
    return AnalysisReport(numbers, "\n".join(lines), files)


def analyze_wvd(run, iteration=None, kind="spwvd", max_times=1024, n_freq=None, time_window=None,
                freq_window=None, threshold=0.02, remove_mean=True, figure=None, out_dir=None,
                no_figure: bool = False, db: bool = False, db_range: float = 60.0, progress=None) -> AnalysisReport:
    """Time-frequency analysis of one iteration's error (Lee et al. 2008, Fig. 8).

    The distribution (eq. 36, smoothed eq. 39), instantaneous frequency (eq. 37),
    energy density spectrum (eq. 38) and the frequency bands that hold the error
    energy: :func:`ilcrun.analysis.wvd_report`, whose keywords these are.

    Parameters
    ----------
    run : Run or path
    iteration : int, optional
        Default: the last completed one.
    figure, out_dir, no_figure
        Where the figure goes (default ``RUN-stem.analysis/wvd-KKKKK.png``), or none.
    db, db_range
        Draw the distribution and the energy density spectrum in dB, over ``db_range`` dB
        below the peak (:func:`ilcrun.analysis.plots.plot_wvd`).
    progress : callable, optional
        ``progress(done, total)`` over the distribution's columns (:func:`ilcrun.analysis.wigner_ville`).

    Returns
    -------
    AnalysisReport
        ``text`` lists the bands (Hz, fraction of fs, EDS share, periodogram share).
    """
    from ilcrun.analysis.run import wvd_report

    run = _open(run)
    check_figure_path(figure)
    k = _iteration_or_last(run, iteration)
    rep = wvd_report(run, k, kind=kind, max_times=max_times, n_freq=n_freq, time_window=time_window,
                     freq_window=freq_window, threshold=threshold, remove_mean=remove_mean, progress=progress)
    numbers = {key: rep[key] for key in ("name", "iteration", "reference_id", "fs_hz", "kind", "error_unit",
                                         "error_scale", "n_samples", "n_freq", "max_times", "time_window",
                                         "freq_window", "threshold", "remove_mean", "bands", "t_s", "f_hz",
                                         "if_hz", "eds")}
    arrays = {key: rep[key] for key in ("tfr", "t_s", "f_hz", "times", "if_hz", "eds", "t", "e_v")}

    def draw(p):
        from ilcrun.analysis.plots import plot_wvd

        plot_wvd(rep["e_v"], rep["fs_hz"], rep["tfr"], rep["t_s"], rep["f_hz"], rep["if_hz"], rep["eds"], p,
                 title=f"{rep['name']} - iteration {k}: {kind.upper()} of the tracking error",
                 unit=rep["error_unit"], scale=rep["error_scale"], db=db, db_range=db_range)

    files = [] if no_figure else write_figure_bundle(
        figure_path(figure, _out_dir(run.path, out_dir), f"wvd-{k:05d}"), draw, numbers, arrays)
    fs = rep["fs_hz"]
    lines = [f"run {run.path}  iteration {k}  {kind}  N={rep['n_samples']}  fs={fs:g} Hz  "
             f"{rep['tfr'].shape[1]} times x {rep['n_freq']} bins (df={fs / (2 * rep['n_freq']):.3g} Hz)",
             "band        f_lo Hz    f_hi Hz   f_lo/fs  f_hi/fs   EDS share  periodogram share"]
    for j, b in enumerate(rep["bands"], start=1):
        lines.append(f"{j:4d}     {b['f_lo_hz']:9.2f}  {b['f_hi_hz']:9.2f}   {b['f_lo_fs']:7.4f}  "
                     f"{b['f_hi_fs']:7.4f}   {100 * b['share']:8.2f} %  {100 * b['periodogram_share']:8.3f} %")
    if not rep["bands"]:
        lines.append("  (no energy)")
    return AnalysisReport(numbers, "\n".join(lines), files)


def analyze_dwt(run, iteration=None, iterations=None, level=2, depth=4, count=5, wavelet="db1", figure=None,
                out_dir=None, no_figure: bool = False, progress=None) -> AnalysisReport:
    """Wavelet analysis of the error (Feng et al. 2017 Figs. 4, 5; over several iterations Fig. 15).

    One iteration (:func:`ilcrun.analysis.dwt_report`): the detail coefficients
    ``cD1 .. cDp`` with their Hz ranges (eq. 18) and energies
    (:func:`detail_energies`), the smoothed modulus-maximum curve of ``cD_q`` with
    the high-frequency locations, and the check against the peaks of the error's
    band envelope, which does not use the DWT; two figures, ``NAME.png`` and
    ``NAME-maxima.png``. With ``iterations`` (:func:`ilcrun.analysis.dwt_locations`):
    the locations of each iteration as a table and one figure.

    Parameters
    ----------
    run : Run or path
    iteration : int, optional
        The iteration (default: the last completed one).
    iterations : str or sequence of int, optional
        Iterations to compare instead: a list, or a selection for :func:`parse_iterations`.
    level : int
        The detail ``q`` whose modulus maxima locate the high-frequency regions.
    depth : int
        Decomposition stages ``p``.
    count : int
        Locations to report.
    wavelet : str
        A discrete PyWavelets wavelet (db1 = Haar).
    figure, out_dir, no_figure
        Where the figures go (default ``RUN-stem.analysis/dwt-KKKKK.png`` or
        ``dwt-locations-AAAAA-BBBBB.png``), or none.
    progress : callable, optional
        With ``iterations``: ``progress(done, total)`` after each iteration analysed.

    Returns
    -------
    AnalysisReport
    """
    import pywt

    if wavelet not in pywt.wavelist(kind="discrete"):
        raise IlcrunError(f"--wavelet {wavelet!r} is not a discrete PyWavelets wavelet (e.g. db1, db2, sym4)")
    run = _open(run)
    check_figure_path(figure)
    if iterations is not None and iteration is not None:
        raise IlcrunError("--iteration and --iterations exclude each other")
    out_dir = _out_dir(run.path, out_dir)
    if iterations is not None:
        its = parse_iterations(iterations, len(run.iterations)) if isinstance(iterations, str) else list(iterations)
        return _dwt_many(run, its, level, depth, count, wavelet, figure, out_dir, no_figure, progress)
    return _dwt_one(run, _iteration_or_last(run, iteration), level, depth, count, wavelet, figure, out_dir,
                    no_figure)


def _dwt_one(run, k, level, depth, count, wavelet, figure, out_dir, no_figure):
    from ilcrun.analysis.run import dwt_report

    rep = dwt_report(run, k, level=level, count=count, wavelet=wavelet, depth=depth)
    energy = detail_energies(rep["details"])
    numbers = {key: rep[key] for key in ("name", "iteration", "reference_id", "fs_hz", "error_unit",
                                         "error_scale", "wavelet", "depth", "level", "count", "ranges_hz",
                                         "locations", "locations_s",
                                         "envelope_peaks", "envelope_peaks_half", "offsets", "offsets_half")}
    numbers["detail_sizes"] = {name: int(np.size(c)) for name, c in rep["details"].items()}
    numbers["detail_energy_v2"] = energy
    arrays = {"t": rep["t"], "e_v": rep["e_v"], "cA": rep["cA"], "curve_n": rep["curve_n"],
              "curve": rep["curve"], "locations": rep["locations"], **rep["details"]}
    title = f"{rep['name']} - iteration {k}"
    fig = figure_path(figure, out_dir, f"dwt-{k:05d}")
    maxima = fig.with_name(fig.stem + "-maxima" + fig.suffix)

    def draw(p):
        from ilcrun.analysis.plots import plot_dwt, plot_modulus_maxima

        unit = dict(unit=rep["error_unit"], scale=rep["error_scale"])
        plot_dwt(rep["details"], rep["ranges_hz"], p, fs=fs, wavelet=wavelet,
                 title=f"{title}: {depth}-level DWT ({wavelet}) detail coefficients of the error", **unit)
        q = rep["level"]
        lo, hi = rep["ranges_hz"][f"cD{q}"]
        plot_modulus_maxima((rep["curve_n"], rep["curve"], q), rep["locations"], maxima, fs=fs,
                            title=f"{title}: smoothed modulus-maximum curve of cD{q} ({lo:g}-{hi:g} Hz)",
                            reference=rep["envelope_peaks_half"], **unit)

    fs = rep["fs_hz"]
    files = [] if no_figure else write_figure_bundle(fig, draw, numbers, arrays, also=[maxima])
    lines = [f"run {run.path}  iteration {k}  wavelet {wavelet}  depth {depth}  fs={fs:g} Hz",
             "detail   f_lo Hz   f_hi Hz   coefficients   energy V^2"]
    for name, c in rep["details"].items():
        lo, hi = rep["ranges_hz"][name]
        lines.append(f"{name:6s} {lo:9.2f} {hi:9.2f}   {np.size(c):12d}   {energy[name]:.4g}")
    lines.append(f"high-frequency locations from cD{rep['level']}:")
    lines.append("  " + "  ".join(f"t{j}={n} ({n / fs:.4f} s)" for j, n in enumerate(rep["locations"], 1)))
    lo, hi = rep["ranges_hz"][f"cD{rep['level']}"]
    lines.append(f"check: peaks of the error's Hilbert envelope in {lo:g}-{hi:g} Hz (not from the DWT), "
                 "and each location's offset to the nearest [samples]:")
    for label, peaks, off in ((f"{rep['count']} highest", rep["envelope_peaks"], rep["offsets"]),
                              ("all >= half the highest", rep["envelope_peaks_half"], rep["offsets_half"])):
        lines.append(f"  {label:24s} {' '.join(str(int(n)) for n in peaks) or '-'}   "
                     f"offsets {' '.join(f'{int(d):+d}' for d in off) if len(peaks) else '-'}")
    return AnalysisReport(numbers, "\n".join(lines), files)


def _dwt_many(run, its, level, depth, count, wavelet, figure, out_dir, no_figure, progress=None):
    from ilcrun.analysis.run import dwt_locations

    loc = dwt_locations(run, its, level=level, count=count, wavelet=wavelet, depth=depth, progress=progress)
    numbers = {key: loc[key] for key in ("name", "fs_hz", "error_unit", "error_scale", "wavelet", "depth",
                                         "level", "count", "iterations",
                                         "reference_id", "locations", "locations_s", "max_offset",
                                         "max_offset_half")}
    arrays = {"iterations": loc["iterations"], "locations": loc["locations"], "locations_s": loc["locations_s"]}
    if len({np.size(c) for c in loc["curves"]}) == 1:
        arrays.update(curve_n=loc["curve_n"], curves=np.vstack(loc["curves"]))

    def draw(p):
        from ilcrun.analysis.run_plots import plot_locations

        plot_locations(loc, p)

    files = [] if no_figure else write_figure_bundle(
        figure_path(figure, out_dir, f"dwt-locations-{its[0]:05d}-{its[-1]:05d}"), draw, numbers, arrays)
    lines = [f"run {run.path}  high-frequency locations (samples) from cD{loc['level']}, wavelet {wavelet}",
             "  iter  ref  " + "  ".join(f"{'t' + str(j):>6s}" for j in range(1, count + 1))
             + "   max offset to envelope peaks: highest / half-height"]
    for row, i in enumerate(loc["iterations"]):
        cells = "  ".join(f"{n:6d}" if n >= 0 else f"{'-':>6s}" for n in loc["locations"][row])
        far = "   " + " / ".join(f"{d:d}" if d >= 0 else "-" for d in (loc["max_offset"][row],
                                                                       loc["max_offset_half"][row]))
        lines.append(f"  {i:4d}  {loc['reference_id'][row]:3d}  {cells}{far}")
    return AnalysisReport(numbers, "\n".join(lines), files)
