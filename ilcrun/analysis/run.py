"""Analysis of a recorded run: convergence, WVD and DWT reports per iteration.

These functions take a run (a :class:`ilcrun.reader.Run` or a path to one)
and return plain dicts of numbers and arrays; the analyses of ``ilcrun analyze``
(:mod:`ilcrun.analysis.report`) call them and draw the figures.  Nothing here
writes to the run file.

* :func:`rms_convergence` - per-iteration RMS / MAX (Lee et al. 2008, Fig. 12),
  the reference id and drive frequency of each iteration and where they changed.
* :func:`wvd_report` - the WVD / PWVD / SPWVD of one error record with its
  instantaneous frequency, energy density spectrum and energy bands (Lee Fig. 8).
* :func:`dwt_report` - detail coefficients with their Hz ranges, the
  modulus-maximum curve and the high-frequency locations (Feng et al. 2017,
  Fig. 4 and 5).
* :func:`dwt_locations` - the high-frequency locations over several
  iterations (Feng Fig. 15).
* :func:`sweep_convergence` - every point of a sweep folder: its RMS error per
  iteration, final RMS and MAX, status and ``--check`` verdict.
* :func:`compare_runs` - the same for runs side by side (Lee Fig. 12a-c, Feng Fig. 13).
* :func:`errors_at` - the errors of runs at one iteration, side by side (Feng Fig. 14).
"""

from __future__ import annotations

import math
import os

import numpy as np

from ilcrun.analysis.tfr import energy_bands, energy_density, instantaneous_frequency, wigner_ville
from ilcrun.filters.wavelet import dwt_details, high_frequency_locations, modulus_maximum_curve
from ilcrun.errors import IlcrunError

__all__ = ["error_unit", "rms_convergence", "wvd_report", "dwt_report", "dwt_locations", "sweep_convergence", "compare_runs", "errors_at"]

DEFAULT_MAX_TIMES = 1024
DEFAULT_N_FREQ = 1024


def _open(run):
    if isinstance(run, (str, os.PathLike)):
        from ilcrun.reader import open_run

        return open_run(run)
    return run


def _float_or_none(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


def error_unit(run) -> tuple:
    """``(scale, unit)`` that turn a run's error (sensor units) into a position error.

    ``scale = 1 / sensor_gain_v_per_um`` and ``unit = "um"`` when the run records a non-zero
    sensor gain (the rig's ``sensor_gain_per_um``, negative on Lee's rig; e = r - y, so the
    sensor offset cancels);
    else ``(1.0, sensor_units)`` (``"V"`` when the run names none): the figures then stay in
    the sensor's own unit.
    """
    run = _open(run)
    gain = _float_or_none(run.attrs.get("sensor_gain_v_per_um"))
    if gain and math.isfinite(gain):
        return 1.0 / gain, "um"
    return 1.0, str(run.attrs.get("sensor_units") or "V")


def _drive_frequencies(run, reference_id):
    """Drive frequency [Hz] of each iteration from the resolved config (NaN if the trajectory has none)."""
    cfg = run.config or {}
    base = cfg.get("trajectory") or {}
    schedule = cfg.get("schedule") or []
    out = np.full(len(reference_id), np.nan)
    for i, rid in enumerate(reference_id):
        traj = base
        if 0 < rid <= len(schedule):
            traj = schedule[rid - 1].get("trajectory") or base
        f = _float_or_none(traj.get("frequency_hz"))
        out[i] = np.nan if f is None else f
    return out


def _changes(values):
    """Iterations (positions > 0) where ``values`` differ from the previous entry."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return np.zeros(0, dtype=int)
    a, b = v[1:], v[:-1]
    diff = ~((a == b) | (np.isnan(a) & np.isnan(b)))
    return np.flatnonzero(diff) + 1


def rms_convergence(run) -> dict:
    """Per-iteration tracking-error RMS and MAX of a run (Lee et al. 2008, Fig. 12).

    Returns a dict of arrays with one entry per completed iteration:
    ``iteration``, ``rms_v``, ``max_v`` (sensor V), ``rms_um``, ``max_um``,
    ``rms_pct``, ``max_pct`` (% of stroke), ``clipped``, ``saturated``,
    ``reference_id``, ``drive_frequency_hz``; the iterations where the
    schedule changed the reference (``reference_changes``) or the drive
    frequency (``frequency_changes``); and the scalars ``name``, ``status``,
    ``fs_hz``, ``stroke_um``, ``noise_floor_v``, ``noise_floor_um``,
    ``noise_floor_pct`` (``None`` when the rig's noise floor is unknown).
    """
    run = _open(run)
    s = run.summary
    n = len(s.get("iteration", []))
    out = {"name": run.name, "status": run.status, "path": str(run.path)}
    for k in ("iteration", "clipped", "saturated", "reference_id"):
        out[k] = np.asarray(s.get(k, np.zeros(n)), dtype=int)
    for k in ("rms_v", "max_v", "rms_um", "max_um", "rms_pct", "max_pct"):
        out[k] = np.asarray(s.get(k, np.full(n, np.nan)), dtype=float)
    out["drive_frequency_hz"] = _drive_frequencies(run, out["reference_id"])
    out["reference_changes"] = out["iteration"][_changes(out["reference_id"])]
    out["frequency_changes"] = out["iteration"][_changes(out["drive_frequency_hz"])]
    for k in ("fs_hz", "stroke_um", "noise_floor_v", "noise_floor_um", "noise_floor_pct"):
        out[k] = _float_or_none(run.attrs.get(k))
    return out


def _iteration(run, iteration):
    n = len(run.iterations)
    if n == 0:
        raise IlcrunError(f"{run.path} holds no completed iteration yet")
    i = int(iteration)
    if not 0 <= i < n:
        raise IlcrunError(f"iteration {i} is not in {run.path} (it holds 0..{n - 1})")
    it = run.iterations[i]
    if it.e.size == 0:
        raise IlcrunError(f"iteration {i} of {run.path} has no error record")
    return it


def _fs(run):
    fs = _float_or_none(run.attrs.get("fs_hz"))
    if not fs or fs <= 0:
        raise IlcrunError(f"{run.path} has no valid fs_hz attribute")
    return fs


def wvd_report(run, iteration, kind="spwvd", max_times=DEFAULT_MAX_TIMES, n_freq=None,
               time_window=None, freq_window=None, threshold=0.02, remove_mean=True, progress=None) -> dict:
    """Time-frequency analysis of the error of one iteration (Lee et al. 2008, Fig. 8).

    Parameters
    ----------
    run : Run or path
    iteration : int
    kind : {"wvd", "pwvd", "spwvd"}
        See :func:`ilcrun.analysis.wigner_ville`.
    max_times : int
        At most this many evaluation times, evenly spaced over the record
        (time decimation; the columns kept are exact).  ``None`` keeps all.
    n_freq : int, optional
        Frequency bins over ``[0, fs/2)``; default ``min(N, 1024)``.
    time_window, freq_window : int, optional
        Odd Hamming window lengths (SPWVD time smoothing, PWVD / SPWVD lag
        window); default those of :func:`wigner_ville` for ``n_freq``.
    threshold : float
        Relative EDS level that defines an energy band (:func:`energy_bands`).
    remove_mean : bool
        Subtract the record's mean first (default).  A DC offset in the error sits at
        bin 0, and the lag-window smoothing spreads it circularly onto the top
        bins (just below fs/2), where it shows as a spurious band; the
        ``periodogram_share`` of such a band is near 0.
    progress : callable, optional
        ``progress(done, total)`` over the distribution's columns (:func:`wigner_ville`).

    Returns
    -------
    dict with ``tfr`` (n_freq x T), ``t_s``, ``f_hz``, ``times`` (sample
    indices), ``if_hz`` (eq. 37), ``eds`` (eq. 38), ``e_v`` and ``t`` (the
    record), ``bands`` (list of dicts ``f_lo_hz, f_hi_hz, f_lo_fs, f_hi_fs,
    share`` - of the EDS energy - and ``periodogram_share`` - of the
    record's periodogram energy in the same Hz range, a cross-check), ``error_unit`` and
    ``error_scale`` (:func:`error_unit`: the figures' unit and the factor from the sensor
    units to it) and the parameters used (``kind, n_freq, time_window,
    freq_window, max_times, fs_hz, iteration, reference_id, name``).
    """
    run = _open(run)
    it = _iteration(run, iteration)
    fs = _fs(run)
    e = np.asarray(it.e, dtype=float)
    if remove_mean:
        e = e - e.mean()
    n = e.size
    m = int(n_freq) if n_freq else min(n, DEFAULT_N_FREQ)
    if max_times is None or int(max_times) >= n:
        times = np.arange(n)
    else:
        if int(max_times) < 2:
            raise IlcrunError(f"max_times must be >= 2, got {max_times!r}")
        times = np.unique(np.rint(np.linspace(0, n - 1, int(max_times))).astype(int))
    try:
        tfr, t_s, f_hz = wigner_ville(e, fs, kind=kind, time_window=time_window, freq_window=freq_window,
                                      n_freq=m, times=times, progress=progress)
    except ValueError as exc:
        raise IlcrunError(str(exc)) from None
    if_hz = instantaneous_frequency(tfr, f_hz)
    eds = energy_density(tfr, f_hz, times=times)
    # Cross-check of each band against the periodogram of the record: the
    # EDS of a distribution on the half-band axis wraps the smoothed image of
    # a strong component near 0 Hz onto the top of the axis (near fs/2).
    spec = np.abs(np.fft.rfft(e)) ** 2
    f_spec = np.fft.rfftfreq(n, 1.0 / fs)
    spec_total = spec.sum() or 1.0
    bands = []
    for lo, hi, share in energy_bands(f_hz, eds, threshold=threshold):
        df = f_hz[1] - f_hz[0] if f_hz.size > 1 else 0.0
        sel = (f_spec >= lo - df / 2) & (f_spec <= hi + df / 2)
        bands.append({"f_lo_hz": lo, "f_hi_hz": hi, "f_lo_fs": lo / fs, "f_hi_fs": hi / fs, "share": share,
                      "periodogram_share": float(spec[sel].sum() / spec_total)})
    scale, unit = error_unit(run)
    return {"name": run.name, "iteration": int(it.index),
            "reference_id": int(it.metrics.get("reference_id", 0)), "fs_hz": fs, "kind": kind,
            "error_unit": unit, "error_scale": scale,
            "n_samples": int(n), "n_freq": m, "max_times": None if max_times is None else int(max_times),
            "time_window": time_window, "freq_window": freq_window, "threshold": threshold,
            "remove_mean": bool(remove_mean), "t": np.asarray(it.t, dtype=float), "e_v": e, "times": times,
            "t_s": t_s, "f_hz": f_hz,
            "tfr": tfr, "if_hz": if_hz, "eds": eds, "bands": bands}


def _dwt_args(level, depth):
    if int(level) > int(depth):
        raise IlcrunError(f"detail level {level} exceeds the decomposition depth {depth}")


def dwt_report(run, iteration, level=2, count=5, wavelet="db1", depth=4) -> dict:
    """Wavelet analysis of the error of one iteration (Feng et al. 2017, Fig. 4 and 5).

    ``depth`` stages of DWT (``p``); ``level`` is the detail ``cD_q`` whose
    smoothed modulus-maximum curve locates the ``count`` strongest
    high-frequency regions (Feng uses ``p = 4``, ``q = 2``).

    Returns a dict with ``details`` (``{"cD1": array, ...}``), ``cA``,
    ``ranges_hz`` (``{"cD1": (lo, hi), ..., "cA<p>": (lo, hi)}``), ``curve_n``
    (sample position of each ``cD_q`` coefficient), ``curve``, ``level``,
    ``locations`` (sample indices), ``locations_s``, the record ``t``,
    ``e_v`` (sensor units) and ``error_unit``, ``error_scale`` (:func:`error_unit`). As a check independent of the DWT (Feng's Fig. 12 compares with a
    Wigner-Ville distribution): ``envelope_peaks``, the ``count`` highest peaks of the
    Hilbert envelope of the error band-passed to ``cD_q``'s band, ``envelope_peaks_half``,
    every such peak at least half as high as the highest
    (:func:`ilcrun.analysis.hf_peaks.envelope_peaks`), and ``offsets`` /
    ``offsets_half``: each location's signed distance in samples to the nearest of them.
    """
    run = _open(run)
    it = _iteration(run, iteration)
    fs = _fs(run)
    _dwt_args(level, depth)
    e = np.asarray(it.e, dtype=float)
    try:
        details, ca, ranges = dwt_details(e, fs, wavelet=wavelet, level=depth)
        curve_n, curve, q = modulus_maximum_curve(e, fs, level=level, wavelet=wavelet,
                                                  decomposition_level=depth)
        loc = high_frequency_locations(e, fs, level=level, count=count, wavelet=wavelet,
                                       decomposition_level=depth)
    except ValueError as exc:
        raise IlcrunError(str(exc)) from None
    from ilcrun.analysis.hf_peaks import envelope_peaks, match_offsets

    ref = envelope_peaks(e, fs, level=q, count=count)
    half = envelope_peaks(e, fs, level=q, count=None, rel_height=0.5)
    scale, unit = error_unit(run)
    return {"name": run.name, "iteration": int(it.index),
            "reference_id": int(it.metrics.get("reference_id", 0)), "fs_hz": fs, "wavelet": wavelet,
            "error_unit": unit, "error_scale": scale,
            "depth": int(depth), "level": int(q), "count": int(count),
            "t": np.asarray(it.t, dtype=float), "e_v": e, "details": details, "cA": ca,
            "ranges_hz": {k: (float(a), float(b)) for k, (a, b) in ranges.items()},
            "curve_n": curve_n, "curve": curve, "locations": loc, "locations_s": loc / fs,
            "envelope_peaks": ref, "envelope_peaks_half": half, "offsets": match_offsets(loc, ref),
            "offsets_half": match_offsets(loc, half)}


def dwt_locations(run, iterations, level=2, count=5, wavelet="db1", depth=4, progress=None) -> dict:
    """High-frequency locations of several iterations (Feng et al. 2017, Fig. 15).

    Returns ``iterations``, ``reference_id``, ``locations`` (an
    ``len(iterations) x count`` int array, ``-1`` where an iteration has fewer
    locations), ``locations_s`` (NaN there), ``curves`` (one smoothed
    modulus-maximum curve per iteration, sensor units) with ``curve_n``, ``error_unit`` and
    ``error_scale`` (:func:`error_unit`), the parameters, and per
    iteration the check of :func:`dwt_report`: ``max_offset`` / ``max_offset_half``,
    the largest distance in samples from a location to the nearest of the ``count``
    highest / of every half-height peak of the error's band envelope (``-1`` for an
    iteration without locations). ``progress``, if given, is called as ``progress(done, total)``
    after each iteration.
    """
    run = _open(run)
    its = [int(i) for i in iterations]
    if not its:
        raise IlcrunError("no iterations to compare")
    fs = _fs(run)
    count = int(count)
    locs = np.full((len(its), count), -1, dtype=int)
    rids, curves, curve_n = [], [], None
    worst = np.full((len(its), 2), -1, dtype=int)
    for row, i in enumerate(its):
        rep = dwt_report(run, i, level=level, count=count, wavelet=wavelet, depth=depth)
        locs[row, : rep["locations"].size] = rep["locations"]
        if rep["locations"].size:
            worst[row] = [int(np.max(np.abs(rep[k]))) for k in ("offsets", "offsets_half")]
        rids.append(rep["reference_id"])
        curves.append(rep["curve"])
        curve_n = rep["curve_n"] if curve_n is None else curve_n
        level_used = rep["level"]
        if progress is not None:
            progress(row + 1, len(its))
    locs_s = np.where(locs >= 0, locs / fs, np.nan)
    scale, unit = error_unit(run)
    return {"name": run.name, "fs_hz": fs, "wavelet": wavelet, "depth": int(depth), "level": level_used,
            "error_unit": unit, "error_scale": scale,
            "count": count, "iterations": np.asarray(its), "reference_id": np.asarray(rids),
            "locations": locs, "locations_s": locs_s, "curve_n": curve_n, "curves": curves,
            "max_offset": worst[:, 0], "max_offset_half": worst[:, 1]}


SWEEP_ROW_KEYS = ("index", "name", "params", "status", "check", "run", "iterations", "converged_at",
                  "noise_floor_pct", "initial_rms_pct", "best_rms_pct", "final_rms_pct", "final_max_pct")


def sweep_convergence(sweep_dir) -> dict:
    """The points of a sweep folder (what ``ilcrun sweep --out DIR`` wrote) side by side.

    Reads ``DIR/summary.json`` and, for each point, the RMS error per iteration
    from its run file's summary. Returns ``{name, spec, parameters, checks,
    rows}``; each row has :data:`SWEEP_ROW_KEYS` (``check``: "pass", "FAIL: why"
    or None without ``--check``) and ``rms_pct_series`` (% of stroke per iteration,
    empty for a point without a run file) and ``check_failed``. Nothing is written.
    """
    import json

    from ilcrun.errors import RunFileError
    from ilcrun.reader import open_run

    d = os.fspath(sweep_dir)
    summary = os.path.join(d, "summary.json")
    if not os.path.isdir(d):
        raise RunFileError(f"no sweep folder at {d}")
    try:
        with open(summary, encoding="utf-8") as fh:
            data = json.load(fh)
        rows_in = data.get("rows") if isinstance(data, dict) else None
    except FileNotFoundError:
        raise RunFileError(f"{d} is a folder without summary.json: not a sweep folder "
                           f"(ilcrun sweep --out writes one)") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RunFileError(f"{summary} cannot be read: {exc}") from None
    if not isinstance(rows_in, list) or not all(isinstance(r, dict) for r in rows_in):
        raise RunFileError(f"{summary} cannot be read: 'rows' is not a list of point rows")
    rows = []
    for k, r in enumerate(rows_in):
        row = {key: r.get(key) for key in SWEEP_ROW_KEYS}
        row["index"] = r["index"] if isinstance(r.get("index"), int) else k
        row["name"] = str(r.get("name") or f"point {row['index']}")
        row["status"] = str(r.get("status") or "unknown")
        for key in ("noise_floor_pct", "initial_rms_pct", "best_rms_pct", "final_rms_pct", "final_max_pct"):
            row[key] = _float_or_none(row[key])
        for key in ("iterations", "converged_at"):
            row[key] = row[key] if isinstance(row[key], int) and not isinstance(row[key], bool) else None
        series: list = []
        if isinstance(r.get("run"), str) and r["run"]:
            try:
                series = [float(x) for x in open_run(os.path.join(d, r["run"])).summary["rms_pct"]]
            except RunFileError:
                series = []          # a point never run, or its file is gone: the summary row still counts
        row["rms_pct_series"] = series
        row["check_failed"] = str(row["check"] or "").startswith("FAIL")
        rows.append(row)
    return {"name": data.get("sweep"), "spec": data.get("spec"), "parameters": data.get("parameters", []),
            "checks": data.get("checks", []), "rows": rows}


def compare_runs(runs) -> dict:
    """Runs side by side, like Lee et al. (2008) Fig. 12a-c or Feng et al. (2017) Fig. 13.

    ``runs``: paths or :class:`ilcrun.reader.Run` objects. Returns the structure of
    :func:`sweep_convergence` (``rows`` in the given order, ``index`` 0, 1, ...,
    ``name`` the run's name) plus ``reference_changes``: the iterations where any of
    the runs' schedules changed the reference or the drive frequency.
    """
    from ilcrun.sweep.execute import row_from_run

    rows, changes = [], set()
    for k, run in enumerate(runs):
        run = _open(run)
        conv = rms_convergence(run)
        row = {key: None for key in SWEEP_ROW_KEYS}
        row.update({key: v for key, v in row_from_run(run.path).items() if key in SWEEP_ROW_KEYS})
        row.update(index=k, name=run.name, params={}, run=str(run.path), check_failed=False,
                   rms_pct_series=[float(x) for x in conv["rms_pct"]])
        rows.append(row)
        changes |= {int(i) for i in conv["reference_changes"]} | {int(i) for i in conv["frequency_changes"]}
    return {"name": None, "spec": None, "parameters": [], "checks": [], "rows": rows,
            "reference_changes": sorted(changes)}


def errors_at(runs, iteration: int, zoom_s=None) -> dict:
    """The tracking errors of runs at one iteration, side by side (Feng et al. 2017, Fig. 14; Table II).

    ``runs``: paths or :class:`ilcrun.reader.Run` objects; every one must hold
    ``iteration``. ``zoom_s``: ``(t0, t1)`` in s, the window of the zoomed view; by
    default a tenth of the longest record (at least 20 samples) centred on the largest
    ``|e|`` of any run. Returns ``iteration``, ``zoom_s`` and ``rows``, one per run:
    ``name``, ``path``, ``reference_id``, ``t_s``, ``e_um`` (the error in um, the
    sensor reading over the rig's gain) and its ``rms_um`` and ``max_um``.
    """
    rows = []
    for run in runs:
        run = _open(run)
        it = _iteration(run, iteration)
        gain = _float_or_none(run.attrs.get("sensor_gain_v_per_um"))
        if not gain:
            raise IlcrunError(f"{run.path} records no sensor gain (sensor_gain_v_per_um): no error in um")
        e_um = np.asarray(it.e, dtype=float) / gain
        rows.append({"name": run.name, "path": str(run.path), "reference_id": int(it.metrics.get("reference_id", 0)),
                     "t_s": np.asarray(it.t, dtype=float), "e_um": e_um,
                     "rms_um": float(np.sqrt(np.mean(e_um ** 2))) if e_um.size else math.nan,
                     "max_um": float(np.max(np.abs(e_um))) if e_um.size else math.nan})
    if not rows:
        raise IlcrunError("no runs to compare")
    if zoom_s is None:
        k = int(np.argmax([np.max(np.abs(r["e_um"])) if r["e_um"].size else -1.0 for r in rows]))
        t = rows[k]["t_s"]
        if t.size:
            dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
            span = max(max(r["t_s"][-1] - r["t_s"][0] if r["t_s"].size else 0.0 for r in rows) / 10, 20 * dt)
            centre = float(t[int(np.argmax(np.abs(rows[k]["e_um"])))])
            zoom_s = (centre - span / 2, centre + span / 2)
        else:
            zoom_s = (0.0, 0.0)
    t0, t1 = (float(x) for x in zoom_s)
    if not t1 > t0:
        raise IlcrunError(f"zoom window {t0:g}:{t1:g} s: the end must come after the start")
    return {"iteration": int(iteration), "zoom_s": (t0, t1), "rows": rows}

