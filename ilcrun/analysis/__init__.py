"""Time-frequency and wavelet analysis of tracking errors.

Pure functions (arrays in, arrays out).  Plotting lives in
:mod:`ilcrun.analysis.plots` and is not imported here, so importing this
package does not import matplotlib.
"""

from ilcrun.analysis.run import (compare_runs, dwt_locations, dwt_report, rms_convergence, sweep_convergence,
                                 wvd_report)
from ilcrun.analysis.tfr import (
    analytic_signal,
    energy_bands,
    energy_density,
    instantaneous_frequency,
    wigner_ville,
)
from ilcrun.analysis.wavelet import (
    coefficient_to_sample,
    dwt_details,
    high_frequency_locations,
    modulus_maxima,
    modulus_maximum_curve,
    subband_ranges,
)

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
]
