"""ilcrun analyze: each form prints what one function of ilcrun.analysis.report returns."""

from __future__ import annotations

from pathlib import Path

import click

from ilcrun.analysis import report as A
from ilcrun.errors import EnvironmentProblem, IlcrunError


def _emit(text, out):
    if out is None:
        click.echo(text, nl=not text.endswith("\n"))
        return
    try:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(text if text.endswith("\n") else text + "\n")
    except OSError as exc:
        raise EnvironmentProblem(f"cannot write {out}: {exc.strerror or exc}") from None


def _print(rep, as_json, out, as_csv=False):
    """The report as JSON or its table (stdout or ``--out``); then the files written, unless JSON / CSV went to stdout."""
    for note in rep.notes:
        click.echo(f"ilcrun: {note}", err=True)
    _emit(rep.to_json() if as_json else A.convergence_csv(rep.numbers) if as_csv else rep.text, out)
    if not (as_json or as_csv) or out is not None:
        for p in rep.files:
            click.echo(f"wrote    {p}")
    return 0


def _figure_options(f):
    f = click.option("--no-figure", is_flag=True, default=None,
                     help="Draw no figure and write no files beside it.")(f)
    f = click.option("--out-dir", type=click.Path(file_okay=False),
                     help="Folder for the figures and their numbers (default: RUN-stem.analysis/ beside the run).")(f)
    f = click.option("--figure", "figure", type=click.Path(dir_okay=False),
                     help="Figure path; the extension picks the format (.png default, .svg, .pdf). "
                          "The numbers go beside it (.json, .npz).")(f)
    f = click.option("--out", type=click.Path(dir_okay=False),
                     help="Write the table / JSON / CSV to this file instead of stdout.")(f)
    f = click.option("--json", "as_json", is_flag=True, help="Print the numbers as JSON.")(f)
    return f


_VALUE_OPTIONS = ("--out", "--figure", "--out-dir")


class _AnalyzeGroup(click.Group):
    """A group whose options may follow RUN: ``analyze RUN --json``, ``analyze RUN wvd ...``.

    The arguments up to the first subcommand name are the group's (options
    and RUN in any order); the rest belong to the subcommand.
    """

    def parse_args(self, ctx, args):
        wants_help = any(a in ("--help", "-h") for a in args)
        sub = next((i for i, a in enumerate(args) if a in self.commands and (i == 0 or args[i - 1] not in _VALUE_OPTIONS)),
                   None)
        if wants_help and sub is not None and not any(
                not a.startswith("-") and (i == 0 or args[i - 1] not in _VALUE_OPTIONS) for i, a in enumerate(args[:sub])):
            args = [*args[:sub], "RUN", *args[sub:]]   # 'analyze [--json] wvd --help': the subcommand's help
        idx = next((i for i, a in enumerate(args)
                    if i > 0 and a in self.commands and args[i - 1] not in _VALUE_OPTIONS), None)
        head, tail = (list(args), []) if idx is None else (list(args[:idx]), list(args[idx:]))
        ctx.allow_interspersed_args = True
        rest = super().parse_args(ctx, head)
        if rest or getattr(ctx, "_protected_args", None) or (not hasattr(ctx, "_protected_args") and ctx.protected_args):
            extra = (getattr(ctx, "_protected_args", None) or []) + list(rest)
            ctx.fail(f"unexpected argument {extra[0]!r}; subcommands are: {', '.join(self.commands)}")
        # the subcommand's --help needs no run file: the group's callback skips opening it
        ctx.meta["ilcrun.analyze.help"] = wants_help and bool(tail)
        if tail:
            if hasattr(ctx, "_protected_args"):
                ctx._protected_args = tail[:1]
            else:
                ctx.protected_args = tail[:1]
            ctx.args = tail[1:]
        return ctx.args


@click.group("analyze", cls=_AnalyzeGroup, invoke_without_command=True, subcommand_metavar="[wvd|dwt] [OPTIONS]")
@click.argument("runs", metavar="RUN", type=click.Path(), nargs=-1, required=True)
@_figure_options
@click.option("--csv", "as_csv", is_flag=True, help="Print the per-iteration table as CSV.")
@click.option("--log/--linear", "log_scale", default=None,
              help="RMS axis of the convergence plot  [default: logarithmic when the RMS spans more than a decade].")
@click.option("--errors-at", "errors_at", type=click.IntRange(min=0), metavar="K",
              help="The runs' tracking errors at iteration K, side by side with a zoomed view "
                   "(Feng 2017 Fig. 14), and their RMS and MAX (Table II).")
@click.option("--zoom", metavar="T0:T1",
              help="With --errors-at: the zoomed window in s [default: a tenth of the record around the "
                   "largest error].")
@click.pass_context
def analyze(ctx, runs, as_json, out, figure, out_dir, no_figure, as_csv, log_scale, errors_at, zoom):
    """Analyse the tracking errors recorded in RUN.

    Without a subcommand: per-iteration RMS and MAX (sensor V, um, % of
    stroke) as a table and the convergence plot (Lee 2008 Fig. 12): RMS %
    vs iteration, the rig's noise floor, and a mark where the schedule
    changed the reference or the drive frequency.

    \b
      ilcrun analyze RUN [--json | --csv] [--log | --linear]
      ilcrun analyze RUN wvd [--iteration K] [--kind spwvd]   (Lee 2008 Fig. 8)
      ilcrun analyze RUN dwt [--iteration K]                  (Feng 2017 Fig. 4, 5)
      ilcrun analyze RUN dwt --iterations A:B                 (Feng 2017 Fig. 15)

    Options of `analyze` itself go before the subcommand. Works on a run that
    is still being written (the iterations completed so far) and on stopped
    runs. The run file is only read.

    RUN may also be a sweep folder (what `ilcrun sweep --out DIR` wrote): a
    table of its points and one figure of them all, every point's RMS error
    vs iteration and its final RMS and MAX, points that failed a `--check`
    dashed (default figure DIR/analysis/sweep.png). Several RUNs are
    compared the same way, like Lee 2008 Fig. 12 or Feng 2017 Fig. 13
    (default figure FIRST-RUN-stem.analysis/compare.png):

    \b
      ilcrun analyze runs/c1.h5 runs/c2.h5 runs/c3.h5 runs/c4.h5

    `--errors-at K` draws the errors of the RUNs (one or several) at iteration
    K instead, the whole record and a zoomed view (Feng 2017 Fig. 14; default
    figure FIRST-RUN-stem.analysis/errors-K.png), and prints each run's RMS and
    MAX error there:

    \b
      ilcrun analyze runs/c1.h5 runs/c3.h5 runs/c4.h5 --errors-at 20
    """
    from ilcrun.reader import open_run

    if ctx.meta.get("ilcrun.analyze.help"):
        return 0
    if zoom is not None and errors_at is None:
        raise IlcrunError("--zoom is for --errors-at K")
    if errors_at is not None:
        if ctx.invoked_subcommand is not None:
            raise IlcrunError(f"--errors-at and 'analyze ... {ctx.invoked_subcommand}' exclude each other")
        if as_csv or log_scale is not None:
            raise IlcrunError(f"{'--csv' if as_csv else _scale_flag(log_scale)} is for the convergence table, "
                              f"not --errors-at")
        return _print(A.analyze_errors_at(runs, errors_at, A.parse_zoom(zoom), figure=figure, out_dir=out_dir,
                                          no_figure=bool(no_figure)), as_json, out)
    if len(runs) > 1:
        if ctx.invoked_subcommand is not None:
            raise IlcrunError(f"'analyze ... {ctx.invoked_subcommand}' works on one run; {len(runs)} were given")
        if as_csv or log_scale is not None:
            raise IlcrunError(f"{'--csv' if as_csv else _scale_flag(log_scale)} is for one run; {len(runs)} were given")
        return _print(A.analyze_compare(runs, figure=figure, out_dir=out_dir, no_figure=bool(no_figure)),
                      as_json, out)
    run = runs[0]
    if Path(run).is_dir():
        if ctx.invoked_subcommand is not None:
            raise IlcrunError(f"{run} is a sweep folder; 'analyze ... {ctx.invoked_subcommand}' works on one run "
                              f"file (e.g. {Path(run) / 'runs'}/NAME.h5)")
        if as_csv or log_scale is not None:
            raise IlcrunError(f"{'--csv' if as_csv else _scale_flag(log_scale)} is for one run; {run} is a sweep folder")
        return _print(A.analyze_sweep(Path(run), figure=figure, out_dir=out_dir, no_figure=bool(no_figure)),
                      as_json, out)
    r = open_run(run)
    ctx.obj = {"run": r, "out_dir": out_dir, "no_figure": bool(no_figure)}
    if ctx.invoked_subcommand is not None:
        return 0
    if as_json and as_csv:
        raise IlcrunError("--json and --csv exclude each other")
    rep = A.analyze(r, log=log_scale, figure=figure, out_dir=out_dir, no_figure=bool(no_figure))
    return _print(rep, as_json, out, as_csv)


def _scale_flag(log_scale):
    return "--log" if log_scale else "--linear"


def _settings(ctx, out_dir, no_figure):
    """The run the group opened, and the figure options given to the group unless the subcommand has its own."""
    obj = ctx.obj or {}
    return (obj["run"], out_dir if out_dir is not None else obj.get("out_dir"),
            bool(no_figure) if no_figure is not None else obj.get("no_figure", False))


WVD_HELP = """Time-frequency analysis of one iteration's error (Lee 2008 Fig. 8).

Draws (a) the error record, (b) the instantaneous frequency (eq. 37), (c) the
energy density spectrum (eq. 38) and (d) the distribution (eq. 36 / 39) with
time in s and frequency in Hz, and lists the frequency bands that hold the
error energy (Hz, fraction of fs, share of the EDS energy, and the share of
the record's periodogram in the same range as a cross-check).

\b
Long records (e.g. 10^5 samples) run in bounded memory: the distribution is
evaluated at --max-times evenly spaced instants (the columns kept are exact;
features shorter than the step N/max-times can be missed) on --n-freq bins
over 0..fs/2 (bin width fs/(2 n-freq)); the lag window --freq-window limits
the frequency resolution to about fs/freq-window and in return suppresses
cross terms between components far apart in time; the time window
--time-window suppresses cross terms between components far apart in
frequency at the cost of time resolution. Output memory is n-freq x
max-times doubles (8 MB with the defaults) plus working blocks of bounded size.
"""


@analyze.command("wvd", help=WVD_HELP)
@click.option("--iteration", "-i", type=int, help="Iteration to analyse (default: the last completed one).")
@click.option("--kind", type=click.Choice(["wvd", "pwvd", "spwvd"]), default="spwvd", show_default=True,
              help="Plain WVD (eq. 36), pseudo WVD (lag window only) or smoothed pseudo WVD (eq. 39).")
@click.option("--max-times", type=click.IntRange(min=2), default=1024, show_default=True,
              help="At most this many evaluation instants (time decimation).")
@click.option("--n-freq", type=click.IntRange(min=2), default=None,
              help="Frequency bins over 0..fs/2  [default: min(N, 1024)].")
@click.option("--time-window", type=int, default=None,
              help="SPWVD time-smoothing Hamming window, odd number of samples  [default: n-freq/10].")
@click.option("--freq-window", type=int, default=None,
              help="PWVD/SPWVD lag Hamming window, odd number of lags, <= n-freq  [default: n-freq/4].")
@click.option("--threshold", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=0.02,
              show_default=True, help="EDS level, relative to its peak, that bounds an energy band.")
@click.option("--remove-mean/--keep-mean", default=True, show_default=True,
              help="Subtract the error's mean first. The discrete WVD's frequency axis is periodic over "
                   "fs/2, so a DC offset smoothed by the lag window would also show as a band just below fs/2.")
@click.option("--db", is_flag=True, help="Draw the distribution and the energy density spectrum in dB.")
@click.option("--db-range", type=click.FloatRange(min=0, min_open=True), default=60.0, show_default=True,
              help="With --db: the colour scale spans this many dB below the peak.")
@_figure_options
@click.pass_context
def wvd_cmd(ctx, iteration, kind, max_times, n_freq, time_window, freq_window, threshold, remove_mean, db,
            db_range, as_json, out, figure, out_dir, no_figure):
    from ilcrun.cli._progress import LONG_WORK_S, ProgressLine

    run, out_dir, no_figure = _settings(ctx, out_dir, no_figure)
    with ProgressLine(kind, unit="col", delay=LONG_WORK_S, start=0) as line:
        rep = A.analyze_wvd(run, iteration, kind=kind, max_times=max_times, n_freq=n_freq, time_window=time_window,
                            freq_window=freq_window, threshold=threshold, remove_mean=remove_mean, figure=figure,
                            out_dir=out_dir, no_figure=no_figure, db=db, db_range=db_range, progress=line.hook())
    return _print(rep, as_json, out)


@analyze.command("dwt")
@click.option("--iteration", "-i", type=int, help="Iteration to analyse (default: the last completed one).")
@click.option("--iterations", "spec", metavar="A:B",
              help="Compare the locations over iterations A..B (inclusive; also A:B:STEP, A:, a,b,c).")
@click.option("--level", type=click.IntRange(min=1), default=2, show_default=True,
              help="Detail cD_q whose modulus-maximum curve locates the high-frequency regions.")
@click.option("--depth", type=click.IntRange(min=1), default=4, show_default=True,
              help="Decomposition stages p (details cD1..cDp, approximation cAp).")
@click.option("--count", type=click.IntRange(min=1), default=5, show_default=True,
              help="Number of high-frequency locations to report.")
@click.option("--wavelet", default="db1", show_default=True, help="PyWavelets wavelet name (db1 = Haar).")
@_figure_options
@click.pass_context
def dwt_cmd(ctx, iteration, spec, level, depth, count, wavelet, as_json, out, figure, out_dir, no_figure):
    """Wavelet analysis of the error (Feng 2017 Fig. 4, 5; with --iterations Fig. 15).

    One iteration: the detail coefficients cD1..cDp with their Hz ranges
    (eq. 18) and the smoothed modulus-maximum curve of cD_q with the
    detected high-frequency locations (two figures: NAME.png and
    NAME-maxima.png), checked against the peaks of the error's Hilbert envelope
    in cD_q's band, which do not use the DWT. With --iterations: the locations
    of each iteration as a table and a figure.
    """
    from ilcrun.cli._progress import LONG_WORK_S, ProgressLine

    run, out_dir, no_figure = _settings(ctx, out_dir, no_figure)
    with ProgressLine("dwt", unit="it", delay=LONG_WORK_S, start=0) as line:
        rep = A.analyze_dwt(run, iteration, spec, level=level, depth=depth, count=count, wavelet=wavelet,
                            figure=figure, out_dir=out_dir, no_figure=no_figure, progress=line.hook())
    return _print(rep, as_json, out)
