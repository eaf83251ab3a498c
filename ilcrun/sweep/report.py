"""What ``ilcrun sweep`` prints about a finished sweep: the summary table and the lines under it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ilcrun.sweep.execute import FINAL

__all__ = ["SweepReport", "sweep_report", "summary_table"]


def _fmt(v, spec=".4f"):
    if v is None or v == "":
        return "-"
    return format(v, spec) if isinstance(v, float) else str(v)


def summary_table(rows, param_keys) -> list:
    """One line per point: its parameters, status, final RMS and MAX, convergence, iterations, wall time.

    Parameters
    ----------
    rows : list of dict
        The summary rows of a sweep (``SweepResult.rows``, or ``summary.json``'s ``rows``).
    param_keys : list of str
        The swept key paths; each column is headed by the path's last part.

    Returns
    -------
    list of str
        The header line, then one line per row, columns right-aligned.
    """
    short = [k.split(".")[-1] for k in param_keys]
    head = ["#", *short, "status", "RMS um", "RMS %", "MAX um", "MAX %", "conv@", "iters", "wall s"]
    body = []
    for r in rows:
        body.append([str(r["index"]), *(_fmt(r["params"].get(k), "g") for k in param_keys), r["status"],
                     _fmt(r.get("final_rms_um")), _fmt(r.get("final_rms_pct"), ".3f"),
                     _fmt(r.get("final_max_um")), _fmt(r.get("final_max_pct"), ".3f"),
                     _fmt(r.get("converged_at")), _fmt(r.get("iterations")), _fmt(r.get("wall_s"), ".1f")])
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    return ["  ".join(x.rjust(w) for x, w in zip(line, widths)) for line in [head, *body]]


@dataclass
class SweepReport:
    """What :func:`sweep_report` returns: the lines for stdout and the point errors for stderr."""

    lines: list
    errors: list = field(default_factory=list)
    exit_code: int = 0

    @property
    def text(self) -> str:
        return "\n".join(self.lines)


def sweep_report(result, sweep, points, out_dir=None, table: bool = True) -> SweepReport:
    """The report of a finished :func:`ilcrun.sweep.run_sweep`: table, summary files, counts, checks.

    Parameters
    ----------
    result : SweepResult
        What :func:`ilcrun.sweep.run_sweep` returned.
    sweep : Sweep
        The spec it ran (its ``checks`` are counted in the check line).
    points : list of Point
        The expanded points; their parameter keys head the table's columns.
    out_dir : path, optional
        The sweep folder as the user gave it, for the summary line [default: ``result.out_dir``].
    table : bool
        Start with the :func:`summary_table`.

    Returns
    -------
    SweepReport
        ``lines``: the table, ``summary CSV JSON``, ``points N status, ...`` (and, after a
        ``check=True`` run, which points failed which assertion); ``errors``: one line per
        point that did not finish, with its error; ``exit_code``: as ``result.exit_code``.
    """
    out_dir = Path(result.out_dir if out_dir is None else out_dir)
    lines = summary_table(result.rows, list(points[0].params) if points else []) if table else []
    lines.append(f"summary  {out_dir / result.summary_csv.name}  {out_dir / result.summary_json.name}")
    counts: dict = {}
    for r in result.rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    lines.append("points   " + ", ".join(f"{n} {s}" for s, n in counts.items())
                 + ("  (stopped by Ctrl-C)" if result.interrupted else ""))
    errors = [f"  {r['name']}: {r['status']}: {r['error']}" for r in result.rows
              if r["status"] not in FINAL and r.get("error")]
    if result.checked:
        if result.failures:
            lines.append(f"check    FAILED on {len(result.failures)} of {len(result.rows)} points:")
            lines += [f"  #{r['index']} {r['name']} ({r['status']}): " + "; ".join(why) for r, why in result.failures]
        else:
            lines.append(f"check    passed on all {len(result.rows)} points ({len(sweep.checks)} assertions)")
    return SweepReport(lines, errors, result.exit_code)
