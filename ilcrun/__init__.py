"""ilcrun - iterative learning control experiments on precision-motion rigs.

Public API (imported lazily, so ``ilcrun --help`` starts fast)::

    from ilcrun import load_config, run_experiment, resume_experiment, open_run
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
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        mod, _, attr = _LAZY[name].partition(":")
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'ilcrun' has no attribute {name!r}")
