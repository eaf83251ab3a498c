"""Time-frequency and wavelet analysis of tracking errors.

Pure functions (arrays in, arrays out).  Plotting lives in
:mod:`ilcrun.analysis.plots` and is not imported here, so importing this
package does not import matplotlib; the functions below are imported from
their modules on first use.
"""

import importlib

# Names resolve on first use (PEP 562): a learning law that needs only the wavelet
# routines does not import the time-frequency ones.
_WHERE = {
    "compare_runs": "run", "dwt_locations": "run", "dwt_report": "run", "rms_convergence": "run",
    "sweep_convergence": "run", "wvd_report": "run", "errors_at": "run",
    "analytic_signal": "tfr", "energy_bands": "tfr", "energy_density": "tfr", "instantaneous_frequency": "tfr",
    "wigner_ville": "tfr",
    "coefficient_to_sample": "wavelet", "dwt_details": "wavelet", "high_frequency_locations": "wavelet",
    "modulus_maxima": "wavelet", "modulus_maximum_curve": "wavelet", "subband_ranges": "wavelet",
}


def __getattr__(name):
    if name in _WHERE:
        value = getattr(importlib.import_module(f"ilcrun.analysis.{_WHERE[name]}"), name)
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
]
