"""ilcrun report: writes the page ilcrun.report_page.lab_report builds."""

from __future__ import annotations

import click


@click.command("report")
@click.argument("runs", metavar="RUN [RUN ...]", nargs=-1, required=True, type=click.Path())
@click.option("--out", "-o", type=click.Path(dir_okay=False), default="report.html", show_default=True,
              help="The HTML file to write.")
@click.option("--title", help="Page title (default: the runs' names).")
def report(runs, out, title):
    """Write one self-contained HTML page of the runs RUN ... (run files or sweep folders).

    \b
    For each run: status and stop reason, the rig profile and its limits, the config,
    the convergence figure and table, the WVD and DWT of the error at the first, best
    and last iteration, the law's state after the last iteration, and the design
    checks that apply to its law (BSN f_b / f_c and eq. 35 of Lee 2008; the Q-filter
    conditions eq. 5 and eq. 27 of Feng 2017). Two runs or more: a table of the runs
    and their convergence in one figure. A sweep folder: its table and figure.
    Figures are embedded (base64 PNG): the page needs no other file and no JavaScript.

    \b
    Exit codes: 0 written; 2 a RUN is neither a run file nor a sweep folder, or is
    damaged (one line says which); 3 the page cannot be written.
    """
    from ilcrun.report_page import lab_report

    page = lab_report(list(runs), out, title=title)
    for note in page.notes:
        click.echo(f"ilcrun: {note}", err=True)
    click.echo(f"wrote    {page.path}")
    click.echo(f"page     {page.html.count('<img ')} figures, {len(page.html) / 1e6:.1f} MB, "
               f"{page.seconds:.1f} s")
    return 0
