"""Batch sweeps: one experiment config, many points, one run per point and a summary table.

    from ilcrun.sweep import load_sweep, expand, run_sweep, sweep_report

    sweep = load_sweep("configs/sweeps/scilc-gain-robustness.yaml")
    points = expand(sweep)                 # [Point(index, params, name, config, hash)]
    result = run_sweep(sweep, "runs/sweeps/gains", jobs=2, check=True)
    result.rows, result.failures, result.exit_code
    print(sweep_report(result, sweep, points).text)   # what `ilcrun sweep` prints

The names are imported on first use.
"""

_LAZY = {
    "load_sweep": "ilcrun.sweep.spec",
    "expand": "ilcrun.sweep.spec",
    "run_sweep": "ilcrun.sweep.execute",
    "Sweep": "ilcrun.sweep.spec",
    "Point": "ilcrun.sweep.spec",
    "SweepResult": "ilcrun.sweep.execute",
    "row_from_run": "ilcrun.sweep.execute",
    "builtin_sweeps": "ilcrun.sweep.spec",
    "find_sweep": "ilcrun.sweep.spec",
    "json_schema": "ilcrun.sweep.spec",
    "sweep_report": "ilcrun.sweep.report",
    "SweepReport": "ilcrun.sweep.report",
    "summary_table": "ilcrun.sweep.report",
}

__all__ = list(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'ilcrun.sweep' has no attribute {name!r}")
