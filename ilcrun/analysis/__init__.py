"""Analysis of tracking errors: time-frequency and wavelet routines, per-run reports, the analyses of ``ilcrun analyze``.

* :mod:`ilcrun.analysis.tfr`, and the wavelet routines of :mod:`ilcrun.filters.wavelet` (which the
  Feng 2017 laws use too): pure functions, arrays in, arrays out.
* :mod:`ilcrun.analysis.run`: the same applied to a recorded run, plain dicts of numbers and arrays.
* :mod:`ilcrun.analysis.report`: one function per ``ilcrun analyze`` form (:func:`analyze`,
  :func:`analyze_wvd`, :func:`analyze_dwt`, ...): numbers, the printed table and the figure files.

Plotting lives in :mod:`ilcrun.analysis.plots` and :mod:`ilcrun.analysis.run_plots` and is
imported only when a figure is drawn, so importing this package does not import matplotlib;
the names below are imported from their modules on first use.
"""

import importlib

# Names resolve on first use (PEP 562): a notebook that needs only the wavelet routines
# does not import the time-frequency ones or the run reports.
_WHERE = {
    "compare_runs": "run", "dwt_locations": "run", "dwt_report": "run", "rms_convergence": "run",
    "sweep_convergence": "run", "wvd_report": "run", "errors_at": "run",
    "analyze": "report", "analyze_compare": "report", "analyze_dwt": "report", "analyze_errors_at": "report",
    "analyze_sweep": "report", "analyze_wvd": "report", "AnalysisReport": "report", "convergence_csv": "report",
    "convergence_table": "report", "detail_energies": "report", "jsonable": "report", "parse_iterations": "report",
    "parse_zoom": "report", "write_figure_bundle": "report", "inspect_run": "summary", "InspectReport": "summary",
    "analytic_signal": "tfr", "energy_bands": "tfr", "energy_density": "tfr", "instantaneous_frequency": "tfr",
    "wigner_ville": "tfr",
    **dict.fromkeys(["coefficient_to_sample", "dwt_details", "high_frequency_locations", "modulus_maxima",
                     "modulus_maximum_curve", "subband_ranges"], "ilcrun.filters.wavelet"),
}


def __getattr__(name):
    if name in _WHERE:
        where = _WHERE[name]
        value = getattr(importlib.import_module(where if "." in where else f"ilcrun.analysis.{where}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ilcrun.analysis' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_WHERE))


__all__ = [
    "analytic_signal",
    "wigner_ville",
    "instantaneous_frequency",
    "energy_density",
    "energy_bands",
    "subband_ranges",
    "dwt_details",
    "modulus_maxima",
    "coefficient_to_sample",
    "modulus_maximum_curve",
    "high_frequency_locations",
    "rms_convergence",
    "wvd_report",
    "dwt_report",
    "dwt_locations",
    "sweep_convergence",
    "compare_runs",
    "errors_at",
    "analyze",
    "analyze_sweep",
    "analyze_compare",
    "analyze_errors_at",
    "analyze_wvd",
    "analyze_dwt",
    "AnalysisReport",
    "convergence_table",
    "convergence_csv",
    "detail_energies",
    "parse_iterations",
    "parse_zoom",
    "jsonable",
    "write_figure_bundle",
    "inspect_run",
    "InspectReport",
]
