"""Batch sweeps: one experiment config, many points, one run per point and a summary table.

    from ilcrun.sweep import load_sweep, expand, run_sweep, sweep_report

    sweep = load_sweep("configs/sweeps/scilc-gain-robustness.yaml")
    points = expand(sweep)                 # [Point(index, params, name, config, hash)]
    result = run_sweep(sweep, "runs/sweeps/gains", jobs=2, check=True)
    result.rows, result.failures, result.exit_code
    print(sweep_report(result, sweep, points).text)   # what `ilcrun sweep` prints
"""

from ilcrun.sweep.execute import SweepResult, row_from_run, run_sweep
from ilcrun.sweep.report import SweepReport, summary_table, sweep_report
from ilcrun.sweep.spec import Point, Sweep, builtin_sweeps, expand, find_sweep, json_schema, load_sweep

__all__ = ["load_sweep", "expand", "run_sweep", "Sweep", "Point", "SweepResult", "row_from_run", "builtin_sweeps",
           "find_sweep", "json_schema", "sweep_report", "SweepReport", "summary_table"]
