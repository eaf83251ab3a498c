"""ilcrun design bsn / design q-filter / identify."""

from __future__ import annotations

import json
from pathlib import Path

import click

from ilcrun.cli._options import MultiValue

#: JSON fields of ``ilcrun design bsn`` (printed by --json, written to DIR/bsn.json); docs/reference/design.md has the same table.
BSN_FIELDS = {
    "model": "plant model used: source, fs_hz, b, a (z^-1, DAC V -> sensor V)",
    "learning_gain, feedback_gain": "L and K (DAC V per sensor V)",
    "law": "scilc (Lee eq. 4) or cite (eq. 3)",
    "threshold_db": "level that defines the BSN cutoff f_c (dB, -8 in the paper)",
    "half_widths": "the B values designed, in the order of every per-B array",
    "a_grid": "normalised time fraction a of every f_b/f_c column, [0, 1]",
    "f_b_cps": "[B][a] convergence bandwidth f_b(a), eq. 34, cycles/sample",
    "f_c_cps": "[B][a] BSN cutoff f_c(a), cycles/sample",
    "f_b_min_cps, f_b_max_cps": "[B] min and max of f_b over a (Fig. 7)",
    "f_c_min_cps, f_c_max_cps": "[B] min and max of f_c over a (Fig. 11)",
    "condition_35": "[B] f_c(a) < f_b(a) for every a (eq. 35)",
    "f_plot_cps": "frequency grid of the curves below, cycles/sample",
    "a_plot": "the a values of the curves below",
    "rho_plot": "[B][a_plot][f] convergence rate rho(a, f), eq. 32 (Figs. 5-6)",
    "h_plot_db, h_plot_phase_deg": "[B][a_plot][f] |H(a, f)| in dB and its phase in degrees, eq. 19 (Figs. 9-10)",
    "plant": "b, a of the plant (same as model.b, model.a)",
    "selection": "null, or the section 7.1.4 choice: band_cps [signal edge, disturbance edge], from "
                 "('band' or the run and iteration), wvd_bands (from a run: [f_lo_hz, f_hi_hz, share]), "
                 "half_width (chosen B or null), reasons (one line per B and a verdict)",
    "files": "json: this file; plots: the PNG files written",
}

QF_FIELDS = {
    "model": "plant model used: source, fs_hz, b, a",
    "feedback": "C_fb as {b, a} (z^-1), or null (--no-feedback, or none in the profile)",
    "fs_hz, q_order, learning": "sample rate, one-way Butterworth order of Q, learning filter (L = ZPETC(P) + C_fb)",
    "lti": "one entry per --cutoff-hz: q_cutoff_hz, norm_inf = max_f |Q(1 - L S P)| (Feng eq. 5), f_peak_hz, "
           "holds (norm_inf < 1), fail_bands_hz, and the curves f_hz, q_mag, value, lsp_mag, lsp_phase_deg",
    "ltv": "null, or the eq. 27 check: profile (source, samples, omega_l_hz, omega_h_hz, width, locations, "
           "smooth_hz, min_hz, max_hz), sigma_max (power-iteration estimate of sigma_max(Q_LTV (I - L S P))), "
           "holds, converged, iterations, n_samples, n_cutoffs, window, trim, history",
    "files": "json: this file; plots: the PNG files written",
}


def _fields_help(fields: dict) -> str:
    return "\b\nJSON fields:\n" + "\n".join(f"  {k}: {v}" for k, v in fields.items())


def _model(rig, model):
    from ilcrun.design.model import load_model, model_from_profile
    from ilcrun.drivers.profile import load_profile
    from ilcrun.errors import ConfigError

    if bool(rig) == bool(model):
        raise ConfigError("give exactly one of --rig PROFILE or --model MODEL.yaml")
    if model:
        return load_model(model)
    profile, _ = load_profile(rig)
    return model_from_profile(profile)


def _model_dict(m) -> dict:
    return {"source": m.source, "name": m.name, "fs_hz": m.fs_hz, "b": [float(x) for x in m.b],
            "a": [float(x) for x in m.a]}


def _out_dir(out):
    from ilcrun.errors import EnvironmentProblem

    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot create output folder: {exc}", where=str(d)) from None
    return d


def _write_json(path: Path, data: dict):
    from ilcrun.errors import EnvironmentProblem

    try:
        path.write_text(json.dumps(data, indent=1), encoding="utf-8")
    except OSError as exc:
        raise EnvironmentProblem(f"cannot write: {exc}", where=str(path)) from None


@click.group()
def design():
    """Size learning filters before an experiment (Lee 2008 BSN, Feng 2017 Q-filter)."""


@design.command("bsn", epilog=_fields_help(BSN_FIELDS))
@click.option("--rig", metavar="PROFILE", help="Rig profile: its model section, else its nominal chain model.")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), metavar="MODEL.yaml",
              help="Model YAML (as written by 'ilcrun identify').")
@click.option("--learning-gain", "-L", type=float, required=True, help="L, DAC V per sensor V (Lee: -5).")
@click.option("--feedback-gain", "-K", type=float, required=True, help="K, DAC V per sensor V (Lee: -5).")
@click.option("--half-width", "-B", cls=MultiValue, type=click.IntRange(1, 1000), required=True, metavar="B [B ...]",
              help="BSN half support widths to design, e.g. --half-width 3 4 5 6.")
@click.option("--law", type=click.Choice(["scilc", "cite"]), default="scilc", show_default=True)
@click.option("--threshold-db", type=float, default=-8.0, show_default=True, help="Cutoff level of f_c (< 0).")
@click.option("--a-points", type=click.IntRange(2, 10001), default=101, show_default=True,
              help="Points of the a grid on [0, 1].")
@click.option("--band", nargs=2, type=float, metavar="LOW HIGH",
              help="Signal-band edge and disturbance-band edge, cycles/sample: choose B (section 7.1.4).")
@click.option("--from-run", type=click.Path(dir_okay=False), metavar="RUN",
              help="Read the two bands from the WVD energy density of a run's error, then choose B.")
@click.option("--iteration", type=int, default=None, help="Iteration of --from-run (default: the last).")
@click.option("--wvd-threshold", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=0.02,
              show_default=True, help="--from-run: a band is where the smoothed energy density is >= this x its peak.")
@click.option("--out", "out_dir", default="design", show_default=True, type=click.Path(file_okay=False),
              help="Folder for the plots and bsn.json.")
@click.option("--no-plots", is_flag=True, help="Write only the JSON.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON instead of the summary.")
def bsn(rig, model_path, learning_gain, feedback_gain, half_width, law, threshold_db, a_points, band, from_run,
        iteration, wvd_threshold, out_dir, no_plots, as_json):
    """Convergence bandwidth f_b(a) and BSN cutoff f_c(a) of a BSN-filtered SCILC / CITE-ILC.

    For each B: rho(a, f) (Lee 2008 eq. 32), f_b(a) (eq. 34), |H(a, f)| and its
    phase (eq. 19), f_c(a) at --threshold-db, their min and max over a, and
    eq. (35). With --band or --from-run it proposes B by the rule of section 7.1.4
    (see ilcrun.design.select_half_width) and prints the reasoning. Plots like Lee
    Figs. 5-7 and 9-11 and bsn.json go to --out.

    \b
    Example (Lee 2008 section 7.1, picks B = 4):
      ilcrun design bsn --rig lee2008-12bit -L -5 -K -5 --half-width 3 4 5 6 --band 0.08 0.15
    """
    import numpy as np

    from ilcrun.design import bsn_design, select_half_width
    from ilcrun.errors import ConfigError

    m = _model(rig, model_path)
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
                       threshold_db=threshold_db, law=law)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    reasons = []
    if selection is not None:
        chosen, reasons = select_half_width(d, *selection["band_cps"])
        selection.update(half_width=chosen, reasons=pre_lines + reasons)
    out = _out_dir(out_dir)
    data = {"model": _model_dict(m), **d.to_dict(), "selection": selection}
    plots = []
    if not no_plots:
        from ilcrun.design import plots as P

        for b in d.half_widths:
            plots.append(str(P.plot_convergence_rate(d, b, out / f"bsn-rho-B{b}.png")))
            plots.append(str(P.plot_bsn_response(d, b, out / f"bsn-H-B{b}.png")))
        plots.append(str(P.plot_convergence_bandwidth(d, out / "bsn-fb.png")))
        sel = selection["band_cps"] if selection else (None, None)
        plots.append(str(P.plot_cutoff(d, out / "bsn-fc.png", *sel)))
    json_path = out / "bsn.json"
    data["files"] = {"json": str(json_path), "plots": plots}
    _write_json(json_path, data)
    if as_json:
        click.echo(json.dumps(data, indent=1))
        return 0
    click.echo(f"model    {m.source}: b = {[round(float(x), 6) for x in m.b]}, a = {[round(float(x), 6) for x in m.a]}")
    click.echo(f"law      {law}  L = {learning_gain:g}  K = {feedback_gain:g}  f_c at {threshold_db:g} dB  "
               f"(cycles/sample, over {a_points} values of a)")
    click.echo(f"{'B':>4} {'min f_b':>8} {'max f_b':>8} {'min f_c':>8} {'max f_c':>8}  eq.35")
    for i, b in enumerate(d.half_widths):
        click.echo(f"{b:>4} {d.f_b_min[i]:8.4f} {d.f_b_max[i]:8.4f} {d.f_c_min[i]:8.4f} {d.f_c_max[i]:8.4f}  "
                   f"{'holds' if d.condition_35[i] else 'FAILS'}")
    if selection is not None:
        click.echo(f"selection (band {selection['band_cps'][0]:.4f} / {selection['band_cps'][1]:.4f}):")
        for line in selection["reasons"]:
            click.echo(f"  {line}")
    click.echo(f"wrote    {json_path}" + (f" and {len(plots)} plots in {out}" if plots else ""))
    return 0


@design.command("q-filter", epilog=_fields_help(QF_FIELDS))
@click.option("--rig", metavar="PROFILE", help="Rig profile: model section (else nominal chain) and feedback section.")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), metavar="MODEL.yaml",
              help="Model YAML; its optional 'feedback' entry is C_fb.")
@click.option("--order", type=click.IntRange(1, 12), default=4, show_default=True,
              help="One-way Butterworth order of the zero-phase Q.")
@click.option("--cutoff-hz", cls=MultiValue, type=float, metavar="F [F ...]",
              help="Cutoffs of the LTI Q to check (Feng eq. 5), e.g. --cutoff-hz 100 120 200.")
@click.option("--learning", type=click.Choice(["zpetc"]), default="zpetc", show_default=True,
              help="Learning filter: L = ZPETC(P) + C_fb (see ilcrun.design.qfilter).")
@click.option("--no-feedback", is_flag=True, help="Ignore the profile's feedback (S = 1).")
@click.option("--ltv", nargs=3, type=float, metavar="OMEGA_L OMEGA_H W",
              help="LTV Q (eq. 20, 27): low and high cutoff in Hz and width in samples around --locations.")
@click.option("--locations", metavar="k1,k2,...", help="High-frequency locations (sample indices) for --ltv.")
@click.option("--samples", type=click.IntRange(2, 10_000_000), help="Record length N for --ltv.")
@click.option("--smooth-hz", type=float, default=150.0, show_default=True,
              help="-3 dB cutoff of the zero-phase Gaussian that smooths the --ltv profile (0: none).")
@click.option("--profile-from", type=click.Path(dir_okay=False), metavar="FILE",
              help="Bandwidth profile Omega(k) in Hz from a .npy or .csv file, instead of --ltv.")
@click.option("--trim", type=click.IntRange(0), default=0, show_default=True,
              help="Samples at each record end left out of the eq. 27 check (0: Feng's whole record).")
@click.option("--max-iter", type=click.IntRange(1, 100000), default=200, show_default=True,
              help="Power-iteration cap of the eq. 27 check (each iterate is a lower bound).")
@click.option("--out", "out_dir", default="design", show_default=True, type=click.Path(file_okay=False))
@click.option("--no-plots", is_flag=True, help="Write only the JSON.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON instead of the summary.")
def q_filter(rig, model_path, order, cutoff_hz, learning, no_feedback, ltv, locations, samples, smooth_hz,
             profile_from, trim, max_iter, out_dir, no_plots, as_json):
    """Q-filter convergence conditions of frequency-domain / projection ILC (Feng 2017).

    LTI Q, for each --cutoff-hz: ||Q (1 - L S P)||_inf < 1 (eq. 5), with
    S = 1/(1 + C_fb P). LTV Q (--ltv or --profile-from): sigma_max(Q_LTV (I - L S P)) < 1
    (eq. 27) by power iteration (no N x N matrix). C_fb is the rig profile's
    'feedback' section (or the model file's 'feedback'), unless --no-feedback.

    \b
    Example:
      ilcrun design q-filter --model feng.yaml --cutoff-hz 100 150 --ltv 120 400 20 \\
          --locations 500,1500 --samples 2500
    """
    import numpy as np

    from ilcrun.design import ltv_condition, qfilter_condition
    from ilcrun.errors import ConfigError

    m = _model(rig, model_path)
    fs = m.fs_hz
    fb = None if no_feedback else m.feedback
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
            try:
                locs = [int(x) for x in locations.split(",") if x.strip()]
            except ValueError:
                raise ConfigError(f"--locations must be comma-separated sample indices, got '{locations}'") from None
            if any(not 0 <= k < samples for k in locs):
                raise ConfigError(f"--locations must lie in 0 ... {samples - 1}")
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
            res = ltv_condition(m.tf, fb, prof, fs, q_order=order, learning=learning, trim=trim, n_iter=max_iter)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        ltv_out = {"profile": pinfo, **res.to_dict()}
        ltv_res, ltv_prof = res, prof
    out = _out_dir(out_dir)
    plots = []
    if not no_plots:
        from ilcrun.design.plots import plot_qfilter_condition

        for c in lti:
            plots.append(str(plot_qfilter_condition(c, out / f"qfilter-{c.q_cutoff_hz:g}hz.png")))
        if ltv_out is not None:
            from ilcrun.design.plots import plot_ltv_condition

            plots.append(str(plot_ltv_condition(ltv_prof, ltv_res, fs, out / "qfilter-ltv.png")))
    fb_dict = None if fb is None else {"b": [float(x) for x in fb[0]], "a": [float(x) for x in fb[1]]}
    json_path = out / "qfilter.json"
    data = {"model": _model_dict(m), "feedback": fb_dict, "fs_hz": fs, "q_order": order, "learning": learning,
            "lti": [c.to_dict() for c in lti], "ltv": ltv_out, "files": {"json": str(json_path), "plots": plots}}
    _write_json(json_path, data)
    if as_json:
        click.echo(json.dumps(data, indent=1))
        return 0
    click.echo(f"model    {m.source}, fs = {fs:g} Hz; C_fb: {'none' if fb is None else 'order ' + str(len(fb[1]) - 1)}")
    for c in lti:
        bands = ", ".join(f"{lo:.0f}-{hi:.0f} Hz" for lo, hi in c.fail_bands_hz)
        click.echo(f"LTI Q {c.q_cutoff_hz:g} Hz (order {order}): ||Q(1 - L S P)||_inf = {c.norm_inf:.4f} at "
                   f"{c.f_peak_hz:.1f} Hz: {'holds' if c.holds else 'FAILS'}" + (f" (>= 1 at {bands})" if bands else ""))
    if ltv_out is not None:
        p = ltv_out["profile"]
        click.echo(f"LTV Q {p['min_hz']:.1f}...{p['max_hz']:.1f} Hz over {p['samples']} samples"
                   f"{', trim ' + str(trim) if trim else ''}: sigma_max(Q_LTV (I - L S P)) = {ltv_out['sigma_max']:.4f}"
                   f" ({'converged' if ltv_out['converged'] else 'not converged'} after {ltv_out['iterations']} "
                   f"iterations): {'holds' if ltv_out['holds'] else 'FAILS'}")
    click.echo(f"wrote    {json_path}" + (f" and {len(plots)} plots in {out}" if plots else ""))
    return 0


@click.command(epilog="\b\nJSON fields (--json): model {name, fs_hz, b, a, input_units, output_units, fit}, run, "
               "order, method, excitation, nrmse_pct, fit_pct, nrmse_arx_pct, samples, clipped, saturated, "
               "warnings, nominal {b, a} and max_deviation_db {f_max_hz, db} (simulated rigs), files")
@click.option("--rig", required=True, metavar="PROFILE", help="Rig profile (built-in name or YAML path).")
@click.option("--order", required=True, metavar="nb,na",
              help="Model order: nb numerator taps from z^-1, na poles (Lee's Gp: 3,1; Feng's P: 5,5).")
@click.option("--excitation", type=click.Choice(["chirp", "multisine"]), default="chirp", show_default=True)
@click.option("--band", nargs=2, type=float, metavar="F_LO_HZ F_HI_HZ",
              help="Excited band in Hz [default: 1 Hz (or 0.001 fs) to 0.45 fs].")
@click.option("--amplitude-v", type=float, help="Excitation amplitude, DAC V [default: 10 % of the command span].")
@click.option("--offset-v", type=float, help="Operating point, DAC V [default: centre of the command limits].")
@click.option("--duration-s", type=float, default=10.0, show_default=True, help="Record length, s.")
@click.option("--settle-s", type=float, default=0.2, show_default=True,
              help="Ramp to the operating point and hold before the excitation (not fitted), s.")
@click.option("--refine", is_flag=True, help="Output-error refinement after ARX (scipy least_squares).")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True, help="Seed of the run (noise).")
@click.option("--out", "out", type=click.Path(dir_okay=False), metavar="RUN",
              help="Run file of the excitation [default: runs/identify-RIG.h5].")
@click.option("--force", is_flag=True, help="Overwrite an existing run file.")
@click.option("--model-out", type=click.Path(dir_okay=False), metavar="MODEL.yaml",
              help="Model YAML to write [default: models/RIG.yaml]; the overlay plot goes beside it (.png).")
@click.option("--no-plot", is_flag=True, help="No frequency-response plot.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def identify_cmd(rig, order, excitation, band, amplitude_v, offset_v, duration_s, settle_s, refine, seed, out, force,
                 model_out, no_plot, as_json):
    """Identify a rig's small-signal model (DAC V -> sensor V) from one recorded excitation run.

    The excitation (a log sine sweep or a Schroeder multisine over --band, about
    --offset-v) runs through the driver as ONE standard run: the 'excitation' law
    with 'iterations: 0', so the runner is the only loop and the run file can be
    inspected like any other. ARX least squares (A y = B u + c) is fitted to the
    record after --settle-s; --refine then minimises the simulation error
    (output-error). The fit is reported as NRMSE of the simulated output, and
    the model's frequency response is plotted over the empirical estimate
    (csd/welch) and, for simulated rigs, the rig's nominal model. The model YAML
    is accepted by 'ilcrun design ... --model'.

    What is traded: the excitation must be small-signal, so that hysteresis and
    other amplitude-dependent behaviour do not enter the linear fit (Feng used
    200 mV), and it must stay inside the rig's command limits around the
    operating point (checked before anything runs). But it must be large against
    the converter steps (DAC and ADC LSB) and the sensor noise, or quantization
    and noise dominate the fit at frequencies where the plant gain is low. A
    longer --duration-s averages noise down at the cost of experiment time; a
    log chirp spends most of its time at low frequency.

    \b
    Example (Lee 2008 rig, recovers Gp of section 7.1.2):
      ilcrun identify --rig lee2008-12bit --order 3,1 --refine
    """
    from ilcrun.design.identify import identify, plot_identification
    from ilcrun.design.model import save_model
    from ilcrun.drivers.profile import load_profile
    from ilcrun.errors import ConfigError, EnvironmentProblem

    profile, _ = load_profile(rig)
    name = profile["name"]
    out = out or str(Path("runs") / f"identify-{name}.h5")
    model_out = Path(model_out or Path("models") / f"{name}.yaml")
    if Path(out).exists() and not force:
        raise ConfigError(f"{out} already exists (use --force to overwrite it, or --out another run file)")
    if amplitude_v is not None and not amplitude_v > 0:
        raise ConfigError(f"--amplitude-v must be positive, got {amplitude_v:g}")
    res = identify(rig, order, excitation=excitation, band_hz=band, amplitude_v=amplitude_v, offset_v=offset_v,
                   duration_s=duration_s, settle_s=settle_s, refine=refine, out=out, seed=seed, force=force)
    try:
        save_model(res.model, model_out)
        plot = None if no_plot else str(plot_identification(res, model_out.with_suffix(".png")))
    except OSError as exc:
        raise EnvironmentProblem(f"cannot write: {exc}", where=str(model_out)) from None
    data = res.to_dict()
    data["files"] = {"run": str(res.run_path), "model": str(model_out), "plot": plot}
    if as_json:
        click.echo(json.dumps(data, indent=1))
        return 0
    exc = res.excitation
    click.echo(f"run      {res.run_path}  ({exc['kind']} {exc['band_hz'][0]:g}...{exc['band_hz'][1]:g} Hz, "
               f"{exc['amplitude_v']:g} V about {exc['offset_v']:g} V, {exc['duration_s']:g} s)")
    click.echo(f"model    order {res.order[0]},{res.order[1]} {res.method}: b = "
               f"{[float(f'{x:.6g}') for x in res.model.b]}, a = {[float(f'{x:.6g}') for x in res.model.a]}")
    click.echo(f"fit      NRMSE {res.nrmse_pct:.3f} % of the simulated output (fit {100 - res.nrmse_pct:.2f} %)"
               + (f"; ARX alone {res.nrmse_arx_pct:.3f} %" if refine else ""))
    if "max_deviation_db" in data:
        dv = data["max_deviation_db"]
        click.echo(f"nominal  max |fitted| - |nominal| deviation up to {dv['f_max_hz']:g} Hz: {dv['db']:.3f} dB")
    for w in res.warnings:
        click.echo(f"warning  {w}")
    click.echo(f"wrote    {model_out}" + (f" and {plot}" if plot else ""))
    return 0
