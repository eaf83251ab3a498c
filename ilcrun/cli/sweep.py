"""ilcrun sweep."""

from __future__ import annotations

from pathlib import Path

import click


def _bar(quiet: bool):
    """The progress line over points on a terminal (stderr), and its ``progress`` callback (None off a terminal)."""
    from ilcrun.cli._progress import ProgressLine

    line = ProgressLine("sweep", unit="point", quiet=quiet)
    counts: dict = {}

    def show(done, total, row):
        if row is not None:
            counts[row["status"]] = counts.get(row["status"], 0) + 1
        line.update(done, total, "  ".join(f"{s} {n}" for s, n in sorted(counts.items())))

    return line, (show if line.enabled else None)


@click.command()
@click.argument("spec", metavar="SPEC")
@click.option("--jobs", "-j", type=int, default=None, help="Points run at the same time on this machine "
              "(default: the spec's 'jobs', else 1).")
@click.option("--out", "-o", type=click.Path(file_okay=False), help="Sweep folder (default runs/sweeps/NAME).")
@click.option("--check", is_flag=True, help="Evaluate the spec's 'check' assertions; exit 1 when a point fails one.")
@click.option("--dask", "dask_address", metavar="ADDRESS", help="Run the points on the Dask scheduler at ADDRESS.")
@click.option("--dry-run", is_flag=True, help="Validate the spec and every point, list the points, run nothing.")
@click.option("--quiet", "-q", is_flag=True, help="No progress line and no table.")
def sweep(spec, jobs, out, check, dask_address, dry_run, quiet):
    """Run one experiment per point of the sweep SPEC and write a summary table.

    SPEC is a sweep YAML file or the name of a ready sweep (configs/sweeps/). Each
    point's run goes to OUT/runs/NAME-HASH.h5 (NAME from its parameters, HASH of its
    resolved config); OUT/summary.csv and OUT/summary.json are replaced after every
    finished point. Running the same sweep again skips points already complete and
    re-runs failed, aborted or interrupted ones. One Ctrl-C starts no new point and
    lets the running ones stop after their current iteration; a second stops at once.
    On a terminal one progress line (stderr) shows the points done, their rate,
    the time left and the statuses so far; --quiet prints the summary lines only.
    `ilcrun analyze OUT` then draws every point's convergence in one figure.

    \b
    Examples:
      ilcrun sweep scilc-gain-robustness --jobs 2 --check
      ilcrun sweep my-sweep.yaml --out runs/sweeps/b --dask tcp://10.0.0.5:8786
      ilcrun analyze runs/sweeps/scilc-gain-robustness
    """
    from threadpoolctl import threadpool_limits

    from ilcrun.sweep import expand, load_sweep, run_sweep

    threadpool_limits(1, user_api="blas")   # for points run in this process (see the worker's initializer)
    sw = load_sweep(spec)
    points = expand(sw)
    if check and not sw.checks:
        raise click.UsageError(f"--check: the spec {sw.source} has no 'check' assertions")
    out_dir = Path(out or Path("runs") / "sweeps" / sw.name)
    if dry_run:
        for p in points:
            click.echo(f"{p.index:4d}  {p.filename}")
        click.echo(f"{len(points)} points, valid")
        return 0
    executor = "dask" if dask_address else sw.executor
    line, show = _bar(quiet)
    with line:
        result = run_sweep(sw, out_dir, jobs=jobs, executor=executor, check=check, dask_address=dask_address,
                           progress=show, points=points)
    from ilcrun.sweep import sweep_report

    rep = sweep_report(result, sw, points, out_dir, table=not quiet)
    click.echo(rep.text)
    for line in rep.errors:
        click.echo(line, err=True)
    return rep.exit_code
