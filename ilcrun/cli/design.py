"""ilcrun design bsn / design q-filter / identify: each prints what one function of ilcrun.design returns."""

from __future__ import annotations

import json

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


#: JSON fields of ``ilcrun design norm-optimal`` (printed by --json, written to DIR/norm-optimal.json).
NORM_OPTIMAL_FIELDS = {
    "model": "plant model used: source, name, fs_hz, b, a (z^-1, DAC V -> sensor V)",
    "feedback": "C_fb as {b, a} (z^-1), or null: the learning model is S P = P / (1 + C_fb P)",
    "learning_model": "S P as {b, a} (z^-1), its order and delay (leading zero Markov parameters)",
    "fs_hz, n_samples, band_hz": "sample rate, trial length N of the lifted rate, band of the minima (Hz)",
    "f_hz, g_mag": "frequency grid of the curves (Hz) and |S P| on it",
    "designs": "one entry per --r: q, r, s; rate (||L||, lifted, on samples delay..N-1), e0_norm, converged, "
               "applications (O(N) updates used), n_samples, delay, linear_part_only (s > 0: rate of the linear "
               "part, the error tends to a nonzero limit); factor_max, radius_min, phase_margin_min_deg, "
               "gain_margin_min ({value, f_hz} over band_hz; null value = unbounded); curves: factor, radius, "
               "phase_margin_deg, gain_margin, limit_fraction over f_hz; with --against-chain, chain: "
               "factor_max, f_hz, delta_abs, monotone, curves {factor, delta_abs}",
    "files": "json: this file; plots: the PNG files written",
}


def _fields_help(fields: dict) -> str:
    return "\b\nJSON fields:\n" + "\n".join(f"  {k}: {v}" for k, v in fields.items())


@click.group()
def design():
    """Size learning filters before an experiment (Lee 2008 BSN, Feng 2017 Q-filter, norm-optimal ILC weights)."""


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
    from ilcrun.cli._progress import LONG_WORK_S, ProgressLine
    from ilcrun.design.report import design_bsn

    with ProgressLine("design bsn", unit="root", delay=LONG_WORK_S, start=0) as line:
        rep = design_bsn(rig, model_path, learning_gain=learning_gain, feedback_gain=feedback_gain,
                         half_width=half_width, law=law, threshold_db=threshold_db, a_points=a_points, band=band,
                         from_run=from_run, iteration=iteration, wvd_threshold=wvd_threshold, out_dir=out_dir,
                         no_plots=no_plots, progress=line.hook())
    click.echo(json.dumps(rep.data, indent=1) if as_json else rep.text)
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
    from ilcrun.cli._progress import LONG_WORK_S, ProgressLine
    from ilcrun.design.report import design_q_filter

    with ProgressLine("eq. 27 power iteration", delay=LONG_WORK_S, start=0) as line:
        rep = design_q_filter(rig, model_path, order=order, cutoff_hz=cutoff_hz, learning=learning,
                              no_feedback=no_feedback, ltv=ltv, locations=locations, samples=samples,
                              smooth_hz=smooth_hz, profile_from=profile_from, trim=trim, max_iter=max_iter,
                              out_dir=out_dir, no_plots=no_plots,
                              progress=line.hook(lambda sigma: f"sigma_max >= {sigma:.4g}"))
    click.echo(json.dumps(rep.data, indent=1) if as_json else rep.text)
    return 0


@design.command("norm-optimal", epilog=_fields_help(NORM_OPTIMAL_FIELDS))
@click.option("--rig", metavar="PROFILE", help="Rig profile: model section (else nominal chain) and feedback section.")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), metavar="MODEL.yaml",
              help="Model YAML; its optional 'feedback' entry is C_fb.")
@click.option("--q", "q", type=float, default=1.0, show_default=True, metavar="Q",
              help="Weight of the next error, ||e_(k+1)||_Q^2 (scalar, > 0).")
@click.option("--r", "r", cls=MultiValue, type=float, required=True, metavar="R [R ...]",
              help="Weight(s) of the input change, ||u_(k+1) - u_k||_R^2 (> 0): one design each, "
                   "e.g. --r 1e-4 1e-3 1e-2. Only r/q and s/q matter; smaller r learns faster.")
@click.option("--s", "s", type=float, default=0.0, show_default=True, metavar="S",
              help="Weight of the input, ||u_(k+1)||_S^2 (>= 0): robustness for a nonzero limit error.")
@click.option("--samples", type=click.IntRange(4, 10_000_000), metavar="N",
              help="Trial length of the lifted rate [default: one second of samples].")
@click.option("--band-hz", nargs=2, type=float, metavar="LO HI",
              help="Band of the reported minima and maxima, Hz [default: 0 to Nyquist].")
@click.option("--max-iter", type=click.IntRange(1, 100000), default=2000, show_default=True,
              help="Restart cap of the Lanczos iteration for ||L||.")
@click.option("--against-chain", is_flag=True,
              help="With --rig: run each design (long trial) on the rig's simulated chain instead of its model "
                   "and report the worst |lambda| (> 1: diverges there).")
@click.option("--out", "out_dir", default="design", show_default=True, type=click.Path(file_okay=False),
              help="Folder for norm-optimal.json and the margin plot.")
@click.option("--no-plots", is_flag=True, help="Write only the JSON.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON instead of the summary.")
def norm_optimal(rig, model_path, q, r, s, samples, band_hz, max_iter, against_chain, out_dir, no_plots, as_json):
    """Predicted convergence rate and robustness margins of norm-optimal ILC (Amann, Owens & Rogers 1996).

    The law 'norm_optimal' minimises ||e_(k+1)||_Q^2 + ||u_(k+1) - u_k||_R^2 +
    ||u_(k+1)||_S^2 each iteration on the learning model G = S P (the rig's model
    and fixed feedback). For each --r this reports:

    \b
    ||L||      the rate of the lifted error norm on the model: on an exact model
               ||e_(k+1) - e_inf|| <= ||L|| ||e_k - e_inf|| for every error, with
               L = r (q G G^T + r + s)^-1, found by Lanczos (a Krylov power
               iteration) on the O(N) update of the law, no N x N matrix. s = 0:
               e_inf = 0 and ||L|| < 1 is monotonic convergence. s > 0: the
               error tends to a nonzero limit and ||L|| (<= r/(r + s)) is the
               rate of the linear part. A model with a zero near the unit circle
               (an integrator in C_fb makes S P zero at DC) gives ||L|| near 1.
    max r/m    long trial: the largest share of the error at a frequency of
               --band-hz left after one iteration, r / (q |G|^2 + r + s).
    margins    long trial, true model G (1 + Delta): the update stays monotone
               for |Delta| < 1 + s / (q |G|^2) of any phase (1 when s = 0), for a
               phase error below the phase margin (>= 60 deg) and for a true gain
               up to the gain margin (>= 2x the model's); minima over --band-hz.

    --against-chain runs each design on the rig's simulated chain (the true
    axis, small-signal) and reports the worst per-frequency factor |lambda|.

    Choosing the weights: smaller r/q learns faster (max r/m falls) but pushes the
    phase margin toward 60 deg and the gain margin toward 2x; s > 0 widens all
    margins where |G| is small, at the price of a nonzero limit error there.
    The derivation is in ilcrun/design/norm_optimal.py. The margin plot
    (factor, phase margin, |Delta| radius and gain margin vs Hz) and
    norm-optimal.json go to --out.

    \b
    Example (the Feng 2017 axis under C_fb, reference band up to 300 Hz; s = 0.01
    keeps its unmodelled 924 Hz mode inside the margin):
      ilcrun design norm-optimal --rig feng2017-p561-pci6289 --r 1e-4 1e-3 --s 1e-2 \\
          --band-hz 5 300 --against-chain
    """
    from ilcrun.design.norm_optimal import design_norm_optimal

    rep = design_norm_optimal(rig, model_path, q=q, r=r, s=s, samples=samples, band_hz=band_hz, max_iter=max_iter,
                              against_chain=against_chain, out_dir=out_dir, no_plots=no_plots)
    click.echo(json.dumps(rep.data, indent=1) if as_json else rep.text)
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
    from ilcrun.cli._progress import LONG_WORK_S, ProgressLine
    from ilcrun.design.report import identify_rig

    with ProgressLine("identify", unit="step", delay=LONG_WORK_S, start=0) as line:
        rep = identify_rig(rig, order, excitation=excitation, band=band, amplitude_v=amplitude_v,
                           offset_v=offset_v, duration_s=duration_s, settle_s=settle_s, refine=refine, seed=seed,
                           out=out, force=force, model_out=model_out, no_plot=no_plot,
                           progress=line.hook(lambda step: step))
    click.echo(json.dumps(rep.data, indent=1) if as_json else rep.text)
    return 0
