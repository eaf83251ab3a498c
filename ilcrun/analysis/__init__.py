"""Analysis of tracking errors: time-frequency and wavelet routines, per-run reports, the analyses of ``ilcrun analyze``.

* :mod:`ilcrun.analysis.tfr`, and the wavelet routines of :mod:`ilcrun.filters.wavelet` (which the
  Feng 2017 laws use too): pure functions, arrays in, arrays out.
* :mod:`ilcrun.analysis.run`: the same applied to a recorded run, plain dicts of numbers and arrays.
* :mod:`ilcrun.analysis.report`: one function per ``ilcrun analyze`` form (:func:`analyze`,
  :func:`analyze_wvd`, :func:`analyze_dwt`, ...): numbers, the printed table and the figure files.

Plotting lives in :mod:`ilcrun.analysis.plots` and :mod:`ilcrun.analysis.run_plots` and is
imported only when a figure is drawn, so importing this package does not import matplotlib.
"""

from ilcrun.analysis.report import (AnalysisReport, analyze, analyze_compare, analyze_dwt, analyze_errors_at,
                                    analyze_sweep, analyze_wvd, convergence_csv, convergence_table, detail_energies,
                                    jsonable, parse_iterations, parse_zoom, write_figure_bundle)
from ilcrun.analysis.run import (compare_runs, dwt_locations, dwt_report, errors_at, rms_convergence,
                                 sweep_convergence, wvd_report)
from ilcrun.analysis.summary import InspectReport, inspect_run
from ilcrun.analysis.tfr import analytic_signal, energy_bands, energy_density, instantaneous_frequency, wigner_ville
from ilcrun.filters.wavelet import (coefficient_to_sample, dwt_details, high_frequency_locations, modulus_maxima,
                                    modulus_maximum_curve, subband_ranges)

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
