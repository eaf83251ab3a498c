"""The designs of ``ilcrun design``, each as one function: the JSON it writes, the summary it prints, its plots.

* :func:`design_bsn` - ``ilcrun design bsn``: f_b(a) and f_c(a) of a BSN-filtered
  SCILC / CITE-ILC for each half width B (Lee et al. 2008 eqs. 19, 32, 34, 35) and,
  given the two bands, the choice of B (section 7.1.4);
* :func:`design_q_filter` - ``ilcrun design q-filter``: the Q-filter convergence
  conditions of Feng et al. 2017, eq. (5) for LTI Q and eq. (27) for LTV Q;
* :func:`identify_rig` - ``ilcrun identify``: :func:`~ilcrun.design.identify` on one
  excitation run, the model YAML saved and its frequency response plotted.

The designs take the plant as ``rig=`` (a rig profile) or ``model=`` (a model YAML path or a
:class:`~ilcrun.design.PlantModel`), write ``DIR/bsn.json`` / ``DIR/qfilter.json`` and
the plots to ``out_dir``, and return a :class:`DesignReport`. Bad arguments raise
:class:`~ilcrun.errors.ConfigError` (exit 2), unwritable output
:class:`~ilcrun.errors.EnvironmentProblem` (exit 3).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ilcrun.errors import ConfigError, EnvironmentProblem

__all__ = ["DesignReport", "design_model", "design_bsn", "design_q_filter", "identify_rig", "parse_locations"]


@dataclass
class DesignReport:
    """What one design gives.

    Attributes
    ----------
    data : dict
        Everything, as written to the JSON file (fields listed in ``ilcrun design ... --help``).
    text : str
        The summary ``ilcrun design`` prints.
    files : list of str
        The JSON file, then the plots.
    """

    data: dict
    text: str
    files: list = field(default_factory=list)


def design_model(rig=None, model=None):
    """The plant model to design on: exactly one of a rig profile or a model.

    Parameters
    ----------
    rig : str or None
        Rig profile (built-in name or YAML path): its ``model`` section, else its
        nominal chain model (:func:`ilcrun.design.plant_model`), and its ``feedback``.
    model : str, Path, PlantModel or None
        A model YAML (as ``ilcrun identify`` writes) or a model already loaded.

    Returns
    -------
    PlantModel
    """
    from ilcrun.design.model import PlantModel, load_model, model_from_profile
    from ilcrun.drivers.profile import load_profile

    if (rig is None or rig == "") == (model is None or model == ""):
        raise ConfigError("give exactly one of --rig PROFILE or --model MODEL.yaml")
    if isinstance(model, PlantModel):
        return model
    if model:
        return load_model(model)
    profile, _ = load_profile(rig)
    return model_from_profile(profile)


def _model_dict(m) -> dict:
    return {"source": m.source, "name": m.name, "fs_hz": m.fs_hz, "b": [float(x) for x in m.b],
            "a": [float(x) for x in m.a]}


def _out_dir(out) -> Path:
    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot create output folder: {exc}", where=str(d)) from None
    return d


def _write_json(path: Path, data: dict):
    try:
        path.write_text(json.dumps(data, indent=1), encoding="utf-8")
    except OSError as exc:
        raise EnvironmentProblem(f"cannot write: {exc}", where=str(path)) from None


def parse_locations(locations, samples: int) -> list:
    """High-frequency locations (sample indices) from ``"k1,k2,..."`` or a sequence, each in ``0 .. samples-1``."""
    if isinstance(locations, str):
        try:
            locs = [int(x) for x in locations.split(",") if x.strip()]
        except ValueError:
            raise ConfigError(f"--locations must be comma-separated sample indices, got '{locations}'") from None
    else:
        locs = [int(k) for k in locations]
    if any(not 0 <= k < samples for k in locs):
        raise ConfigError(f"--locations must lie in 0 ... {samples - 1}")
    return locs


def design_bsn(rig=None, model=None, *, learning_gain: float, feedback_gain: float, half_width, law="scilc",
               threshold_db: float = -8.0, a_points: int = 101, band=None, from_run=None, iteration=None,
               wvd_threshold: float = 0.02, out_dir="design", no_plots: bool = False, progress=None) -> DesignReport:
    """Convergence bandwidth f_b(a) and BSN cutoff f_c(a) of a BSN-filtered SCILC / CITE-ILC (Lee et al. 2008).

    For each B: rho(a, f) (eq. 32), f_b(a) (eq. 34), |H(a, f)| and its phase
    (eq. 19), f_c(a) at ``threshold_db``, their min and max over a, and eq. (35)
    (:func:`ilcrun.design.bsn_design`). With ``band`` or ``from_run`` it proposes B
    by the rule of section 7.1.4 (:func:`ilcrun.design.select_half_width`).

    Parameters
    ----------
    rig, model
        The plant (:func:`design_model`).
    learning_gain, feedback_gain : float
        L and K, DAC V per sensor V (Lee: -5, -5).
    half_width : sequence of int
        The half support widths B to design.
    law : {"scilc", "cite"}
        SCILC (Lee eq. 4) or CITE-ILC (eq. 3).
    threshold_db : float
        The level that defines f_c (< 0; -8 dB in the paper).
    a_points : int
        Points of the a grid on [0, 1].
    band : (low, high), optional
        Signal-band edge and disturbance-band edge in cycles/sample.
    from_run : path, optional
        Read the two bands from the WVD energy density of this run's error instead
        (:func:`ilcrun.design.wvd.bands_from_run`), at ``iteration`` (default: the
        last) and level ``wvd_threshold``.
    out_dir : path
        Folder of ``bsn.json`` and the plots (Lee Figs. 5-7, 9-11).
    no_plots : bool
        Write only the JSON.
    progress : callable, optional
        ``progress(done, total)`` after each root search of the design (see :func:`~ilcrun.design.bsn_design`).

    Returns
    -------
    DesignReport
    """
    from ilcrun.design import bsn_design, select_half_width

    m = design_model(rig, model)
    if threshold_db >= 0:
        raise ConfigError(f"--threshold-db must be negative (an attenuation), got {threshold_db:g}")
    if band and from_run:
        raise ConfigError("give --band or --from-run, not both")
    if iteration is not None and not from_run:
        raise ConfigError("--iteration goes with --from-run")
    selection = None
    pre_lines = []
    if band:
        lo, hi = band
        if not 0 < lo < hi <= 0.5:
            raise ConfigError(f"--band needs 0 < LOW < HIGH <= 0.5 cycles/sample (Nyquist), got {lo:g} {hi:g}")
        selection = {"band_cps": [lo, hi], "from": "band", "wvd_bands": None}
    elif from_run:
        from ilcrun.design.wvd import bands_from_run
        from ilcrun.reader import open_run

        k = iteration if iteration is not None else len(open_run(from_run).iterations) - 1
        lo, hi, bands, pre_lines = bands_from_run(from_run, k, threshold=wvd_threshold)
        if hi is None:
            raise ConfigError(f"iteration {k} of {from_run}: the error's energy shows a single band "
                              f"(up to {lo:.4f} cycles/sample), no separate disturbance band; give --band")
        pre_lines.append(f"signal band up to {lo:.4f}, disturbance band from {hi:.4f} cycles/sample "
                         f"(iteration {k} of {from_run})")
        selection = {"band_cps": [lo, hi], "from": f"{from_run} iteration {k}",
                     "wvd_bands": [list(b) for b in bands]}
    a_grid = np.linspace(0.0, 1.0, a_points)
    try:
        d = bsn_design(m.tf, learning_gain, feedback_gain, list(half_width), a_grid=a_grid,
                       threshold_db=threshold_db, law=law, progress=progress)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    if selection is not None:
        chosen, reasons = select_half_width(d, *selection["band_cps"])
        selection.update(half_width=chosen, reasons=pre_lines + reasons)
    out = _out_dir(out_dir)
    data = {"model": _model_dict(m), **d.to_dict(), "selection": selection}
    plots = []
    if not no_plots:
        from ilcrun.design import plots as P

        fs = dict(fs_hz=m.fs_hz)
        for b in d.half_widths:
            plots += [str(out / f"bsn-rho-B{b}.png"), str(out / f"bsn-H-B{b}.png")]
            P.plot_convergence_rate(d, b, plots[-2], **fs)
            P.plot_bsn_response(d, b, plots[-1], **fs)
        plots.append(str(out / "bsn-fb.png"))
        P.plot_convergence_bandwidth(d, plots[-1], **fs)
        sel = selection["band_cps"] if selection else (None, None)
        plots.append(str(out / "bsn-fc.png"))
        P.plot_cutoff(d, plots[-1], *sel, **fs)
    json_path = out / "bsn.json"
    data["files"] = {"json": str(json_path), "plots": plots}
    _write_json(json_path, data)
    lines = [f"model    {m.source}: b = {[round(float(x), 6) for x in m.b]}, a = {[round(float(x), 6) for x in m.a]}",
             f"law      {law}  L = {learning_gain:g}  K = {feedback_gain:g}  f_c at {threshold_db:g} dB  "
             f"(cycles/sample, over {a_points} values of a)",
             f"{'B':>4} {'min f_b':>8} {'max f_b':>8} {'min f_c':>8} {'max f_c':>8}  eq.35"]
    for i, b in enumerate(d.half_widths):
        lines.append(f"{b:>4} {d.f_b_min[i]:8.4f} {d.f_b_max[i]:8.4f} {d.f_c_min[i]:8.4f} {d.f_c_max[i]:8.4f}  "
                     f"{'holds' if d.condition_35[i] else 'FAILS'}")
    if selection is not None:
        lines.append(f"selection (band {selection['band_cps'][0]:.4f} / {selection['band_cps'][1]:.4f}):")
        lines += [f"  {line}" for line in selection["reasons"]]
    lines.append(f"wrote    {json_path}" + (f" and {len(plots)} plots in {out}" if plots else ""))
    return DesignReport(data, "\n".join(lines), [str(json_path), *plots])


def design_q_filter(rig=None, model=None, *, order: int = 4, cutoff_hz=(), learning="zpetc",
                    no_feedback: bool = False, ltv=None, locations=None, samples=None, smooth_hz: float = 150.0,
                    profile_from=None, trim: int = 0, max_iter: int = 200, out_dir="design",
                    no_plots: bool = False, progress=None) -> DesignReport:
    """Q-filter convergence conditions of frequency-domain / projection ILC (Feng et al. 2017).

    LTI Q, for each cutoff: ``||Q (1 - L S P)||_inf < 1`` (eq. 5) with
    ``S = 1/(1 + C_fb P)`` (:func:`ilcrun.design.qfilter_condition`). LTV Q (``ltv`` or
    ``profile_from``): ``sigma_max(Q_LTV (I - L S P)) < 1`` (eq. 27) by power iteration
    (:func:`ilcrun.design.ltv_condition`), on the bandwidth profile Omega(k) of eq. (20).

    Parameters
    ----------
    rig, model
        The plant and its feedback C_fb (:func:`design_model`).
    order : int
        One-way Butterworth order of the zero-phase Q.
    cutoff_hz : sequence of float
        Cutoffs of the LTI Q to check, 0 < f < fs/2.
    learning : {"zpetc"}
        Learning filter L = ZPETC(P) + C_fb.
    no_feedback : bool
        Ignore C_fb (S = 1).
    ltv : (omega_l_hz, omega_h_hz, width), optional
        The LTV Q's low and high cutoff in Hz and its width in samples around
        ``locations`` (sample indices, a sequence or ``"k1,k2,..."``) in a record of
        ``samples``; the profile is smoothed by a zero-phase Gaussian of -3 dB cutoff
        ``smooth_hz`` (0: none) (:func:`ilcrun.design.bandwidth.bandwidth_profile`).
    profile_from : path, optional
        A bandwidth profile Omega(k) in Hz from a .npy or .csv file, instead of ``ltv``.
    trim : int
        Samples at each record end left out of the eq. (27) check.
    max_iter : int
        Power-iteration cap of the eq. (27) check (each iterate is a lower bound).
    out_dir : path
        Folder of ``qfilter.json`` and the plots.
    no_plots : bool
        Write only the JSON.
    progress : callable, optional
        ``progress(it, max_iter, sigma)`` after each power-iteration step of the eq. (27) check.

    Returns
    -------
    DesignReport
    """
    from ilcrun.design import ltv_condition, qfilter_condition

    m = design_model(rig, model)
    fs = m.fs_hz
    fb = None if no_feedback else m.feedback
    cutoff_hz = list(cutoff_hz or ())
    if not cutoff_hz and not ltv and not profile_from:
        raise ConfigError("give --cutoff-hz F [F ...] and/or an LTV profile (--ltv ... or --profile-from FILE)")
    if ltv and profile_from:
        raise ConfigError("give --ltv or --profile-from, not both")
    if (locations or samples) and not ltv:
        raise ConfigError("--locations and --samples go with --ltv")
    for f in cutoff_hz:
        if not 0 < f < fs / 2:
            raise ConfigError(f"--cutoff-hz {f:g} must lie between 0 and the Nyquist frequency {fs / 2:g} Hz")
    try:
        lti = [qfilter_condition(m.tf, fb, order, f, fs, learning=learning) for f in cutoff_hz]
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    ltv_out = None
    if ltv or profile_from:
        if ltv:
            from ilcrun.design.bandwidth import bandwidth_profile

            w_l, w_h, width = ltv
            if locations is None or samples is None:
                raise ConfigError("--ltv needs --locations k1,k2,... and --samples N")
            locs = parse_locations(locations, samples)
            for name, v in (("OMEGA_L", w_l), ("OMEGA_H", w_h)):
                if not 0 < v < fs / 2:
                    raise ConfigError(f"--ltv {name} = {v:g} Hz must lie between 0 and Nyquist {fs / 2:g} Hz")
            if width < 0 or width != int(width):
                raise ConfigError(f"--ltv W must be a whole number of samples >= 0, got {width:g}")
            if smooth_hz < 0:
                raise ConfigError("--smooth-hz must be >= 0")
            prof = bandwidth_profile(samples, locs, w_l, w_h, int(width), fs, smooth_hz or None)
            pinfo = {"source": "--ltv", "samples": int(samples), "omega_l_hz": w_l, "omega_h_hz": w_h,
                     "width": int(width), "locations": locs, "smooth_hz": smooth_hz}
        else:
            from ilcrun.design.bandwidth import load_bandwidth_profile

            prof = load_bandwidth_profile(profile_from)
            if np.max(prof) >= fs / 2:
                raise ConfigError(f"profile cutoffs must stay below Nyquist {fs / 2:g} Hz", where=profile_from)
            pinfo = {"source": str(profile_from), "samples": int(prof.size)}
        pinfo.update(min_hz=float(prof.min()), max_hz=float(prof.max()))
        try:
            res = ltv_condition(m.tf, fb, prof, fs, q_order=order, learning=learning, trim=trim, n_iter=max_iter,
                                progress=progress)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        ltv_out = {"profile": pinfo, **res.to_dict()}
    out = _out_dir(out_dir)
    plots = []
    if not no_plots:
        from ilcrun.design.plots import plot_ltv_condition, plot_qfilter_condition

        for c in lti:
            plots.append(str(out / f"qfilter-{c.q_cutoff_hz:g}hz.png"))
            plot_qfilter_condition(c, plots[-1])
        if ltv_out is not None:
            plots.append(str(out / "qfilter-ltv.png"))
            plot_ltv_condition(prof, res, fs, plots[-1])
    fb_dict = None if fb is None else {"b": [float(x) for x in fb[0]], "a": [float(x) for x in fb[1]]}
    json_path = out / "qfilter.json"
    data = {"model": _model_dict(m), "feedback": fb_dict, "fs_hz": fs, "q_order": order, "learning": learning,
            "lti": [c.to_dict() for c in lti], "ltv": ltv_out, "files": {"json": str(json_path), "plots": plots}}
    _write_json(json_path, data)
    lines = [f"model    {m.source}, fs = {fs:g} Hz; C_fb: {'none' if fb is None else 'order ' + str(len(fb[1]) - 1)}"]
    for c in lti:
        bands = ", ".join(f"{lo:.0f}-{hi:.0f} Hz" for lo, hi in c.fail_bands_hz)
        lines.append(f"LTI Q {c.q_cutoff_hz:g} Hz (order {order}): ||Q(1 - L S P)||_inf = {c.norm_inf:.4f} at "
                     f"{c.f_peak_hz:.1f} Hz: {'holds' if c.holds else 'FAILS'}" + (f" (>= 1 at {bands})" if bands else ""))
    if ltv_out is not None:
        p = ltv_out["profile"]
        lines.append(f"LTV Q {p['min_hz']:.1f}...{p['max_hz']:.1f} Hz over {p['samples']} samples"
                     f"{', trim ' + str(trim) if trim else ''}: sigma_max(Q_LTV (I - L S P)) = {ltv_out['sigma_max']:.4f}"
                     f" ({'converged' if ltv_out['converged'] else 'not converged'} after {ltv_out['iterations']} "
                     f"iterations): {'holds' if ltv_out['holds'] else 'FAILS'}")
    lines.append(f"wrote    {json_path}" + (f" and {len(plots)} plots in {out}" if plots else ""))
    return DesignReport(data, "\n".join(lines), [str(json_path), *plots])


def identify_rig(rig, order, *, excitation="chirp", band=None, amplitude_v=None, offset_v=None,
                 duration_s: float = 10.0, settle_s: float = 0.2, refine: bool = False, seed: int = 0, out=None,
                 force: bool = False, model_out=None, no_plot: bool = False, progress=None) -> DesignReport:
    """``ilcrun identify``: identify a rig's model from one recorded excitation run, save it and plot it.

    Runs :func:`ilcrun.design.identify` (ARX least squares on one excitation run,
    optionally refined to output error), writes the model YAML
    (:func:`ilcrun.design.save_model`) and the frequency-response overlay beside it
    (:func:`ilcrun.design.identify.plot_identification`).

    Parameters
    ----------
    rig : str
        Rig profile (built-in name or YAML path).
    order : "nb,na" or (nb, na)
        Numerator taps from z^-1 and poles.
    excitation, band, amplitude_v, offset_v, duration_s, settle_s, refine, seed
        As :func:`ilcrun.design.identify` takes them (``band`` is its ``band_hz``).
    out : path, optional
        Run file of the excitation (default ``runs/identify-RIG.h5``); an existing
        one is refused unless ``force``.
    model_out : path, optional
        Model YAML to write (default ``models/RIG.yaml``); the plot goes beside it (.png).
    no_plot : bool
        No frequency-response plot.
    progress : callable, optional
        ``progress(done, total, step)`` before each step of :func:`ilcrun.design.identify`.

    Returns
    -------
    DesignReport
        ``data`` is :meth:`IdentifyResult.to_dict` with ``files`` {run, model, plot}.
    """
    from ilcrun.design.identify import identify, plot_identification
    from ilcrun.design.model import save_model
    from ilcrun.drivers.profile import load_profile

    profile, _ = load_profile(rig)
    name = profile["name"]
    out = out or str(Path("runs") / f"identify-{name}.h5")
    model_out = Path(model_out or Path("models") / f"{name}.yaml")
    if Path(out).exists() and not force:
        raise ConfigError(f"{out} already exists (use --force to overwrite it, or --out another run file)")
    if amplitude_v is not None and not amplitude_v > 0:
        raise ConfigError(f"--amplitude-v must be positive, got {amplitude_v:g}")
    res = identify(rig, order, excitation=excitation, band_hz=band, amplitude_v=amplitude_v, offset_v=offset_v,
                   duration_s=duration_s, settle_s=settle_s, refine=refine, out=out, seed=seed, force=force,
                   progress=progress)
    try:
        save_model(res.model, model_out)
        plot = None
        if not no_plot:
            plot = str(model_out.with_suffix(".png"))
            plot_identification(res, plot)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot write: {exc}", where=str(model_out)) from None
    data = res.to_dict()
    data["files"] = {"run": str(res.run_path), "model": str(model_out), "plot": plot}
    exc = res.excitation
    lines = [f"run      {res.run_path}  ({exc['kind']} {exc['band_hz'][0]:g}...{exc['band_hz'][1]:g} Hz, "
             f"{exc['amplitude_v']:g} V about {exc['offset_v']:g} V, {exc['duration_s']:g} s)",
             f"model    order {res.order[0]},{res.order[1]} {res.method}: b = "
             f"{[float(f'{x:.6g}') for x in res.model.b]}, a = {[float(f'{x:.6g}') for x in res.model.a]}",
             f"fit      NRMSE {res.nrmse_pct:.3f} % of the simulated output (fit {100 - res.nrmse_pct:.2f} %)"
             + (f"; ARX alone {res.nrmse_arx_pct:.3f} %" if refine else "")]
    if "max_deviation_db" in data:
        dv = data["max_deviation_db"]
        lines.append(f"nominal  max |fitted| - |nominal| deviation up to {dv['f_max_hz']:g} Hz: {dv['db']:.3f} dB")
    lines += [f"warning  {w}" for w in res.warnings]
    lines.append(f"wrote    {model_out}" + (f" and {plot}" if plot else ""))
    return DesignReport(data, "\n".join(lines), [str(model_out), *([plot] if plot else [])])
