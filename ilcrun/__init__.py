"""ilcrun - iterative learning control experiments on precision-motion rigs.

Public API (imported lazily, so ``ilcrun --help`` starts fast)::

    from ilcrun import load_config, run_experiment, resume_experiment, open_run

Every command of the CLI is a thin shell over one of these functions, so a notebook
can do what the CLI does: ``ilcrun drivers`` is :func:`catalog`, ``ilcrun schema`` :func:`json_schema`,
``ilcrun inspect`` :func:`inspect_run`, ``ilcrun analyze``
(with ``wvd``, ``dwt``, ``--errors-at``, several runs, a sweep folder) is :func:`analyze`
(:func:`analyze_wvd`, :func:`analyze_dwt`, :func:`analyze_errors_at`, :func:`analyze_compare`,
:func:`analyze_sweep`), ``ilcrun design bsn`` / ``design q-filter`` are :func:`design_bsn` /
:func:`design_q_filter`, ``ilcrun identify`` is :func:`identify_rig`, ``ilcrun sweep`` is
:func:`run_sweep` and what it prints :func:`sweep_report`, ``ilcrun report`` is :func:`lab_report`.
"""

__version__ = "0.1.0"

_LAZY = {
    "load_config": "ilcrun.config:load_config",
    "resolve_config": "ilcrun.config:resolve",
    "run_experiment": "ilcrun.experiment:run_experiment",
    "resume_experiment": "ilcrun.experiment:resume_experiment",
    "open_run": "ilcrun.reader:open_run",
    "make_driver": "ilcrun.drivers:make_driver",
    "check_experiment": "ilcrun.runner:check_experiment",
    "load_profile": "ilcrun.drivers.profile:load_profile",
    "rms_convergence": "ilcrun.analysis.run:rms_convergence",
    "wvd_report": "ilcrun.analysis.run:wvd_report",
    "dwt_report": "ilcrun.analysis.run:dwt_report",
    "dwt_locations": "ilcrun.analysis.run:dwt_locations",
    "sweep_convergence": "ilcrun.analysis.run:sweep_convergence",
    "compare_runs": "ilcrun.analysis.run:compare_runs",
    "errors_at": "ilcrun.analysis.run:errors_at",
    "inspect_run": "ilcrun.analysis.summary:inspect_run",
    "analyze": "ilcrun.analysis.report:analyze",
    "analyze_wvd": "ilcrun.analysis.report:analyze_wvd",
    "analyze_dwt": "ilcrun.analysis.report:analyze_dwt",
    "analyze_errors_at": "ilcrun.analysis.report:analyze_errors_at",
    "analyze_compare": "ilcrun.analysis.report:analyze_compare",
    "analyze_sweep": "ilcrun.analysis.report:analyze_sweep",
    "write_figure_bundle": "ilcrun.analysis.report:write_figure_bundle",
    "parse_iterations": "ilcrun.analysis.report:parse_iterations",
    "design_bsn": "ilcrun.design.report:design_bsn",
    "design_q_filter": "ilcrun.design.report:design_q_filter",
    "identify_rig": "ilcrun.design.report:identify_rig",
    "run_sweep": "ilcrun.sweep.execute:run_sweep",
    "sweep_report": "ilcrun.sweep.report:sweep_report",
    "lab_report": "ilcrun.report_page:lab_report",
    "catalog": "ilcrun.config:catalog",
    "json_schema": "ilcrun.config:json_schema",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        mod, _, attr = _LAZY[name].partition(":")
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'ilcrun' has no attribute {name!r}")
