"""Shared filters for the learnable error and the feedforward.

Every learning law takes its filter from here; none carries a copy.

* :func:`bsn_filter` / :func:`bsn_network` - the second-order B-spline network
  (Lee et al. 2008, eq. 6-20), and :func:`bsn_frequency_response` (eq. 19).
* :func:`zero_phase_butter` - a forward-backward (zero-phase) Butterworth low-pass.
* :func:`zpetc` - Tomizuka's zero-phase-error tracking controller, an approximate
  stable inverse usable in the frequency and (non-causally) in the time domain.
* :func:`ltv_zero_phase_butter` - Feng et al. 2017's LTV zero-phase Butterworth.
* :func:`make_error_filter` - builds the filter a config names.
* :mod:`ilcrun.filters.wavelet` - where the high-frequency error sits in time (Feng et al.
  2017, sec. III.A-B), for the LTV Q-filter and for ``ilcrun analyze dwt``; imported on its
  own (it imports PyWavelets).
"""

from ilcrun.filters.bsn import bsn_filter, bsn_frequency_response, bsn_network
from ilcrun.filters.butter import zero_phase_butter
from ilcrun.filters.ltv import ltv_zero_phase_butter, ltv_zero_phase_butter_adjoint
from ilcrun.filters.registry import ErrorFilter, make_error_filter
from ilcrun.filters.zpetc import Zpetc, zpetc

__all__ = [
    "bsn_filter",
    "bsn_network",
    "bsn_frequency_response",
    "zero_phase_butter",
    "ltv_zero_phase_butter",
    "ltv_zero_phase_butter_adjoint",
    "Zpetc",
    "zpetc",
    "ErrorFilter",
    "make_error_filter",
]
