"""Shared filters for the learnable error and the feedforward.

Every learning law takes its filter from here; none carries a copy.

* :func:`bsn_filter` / :func:`bsn_network` - the second-order B-spline network
  (Lee et al. 2008, eq. 6-20), and :func:`bsn_frequency_response` (eq. 19).
* :func:`zero_phase_butter` - a forward-backward (zero-phase) Butterworth low-pass.
* :func:`make_error_filter` - builds the filter a config names.
"""

from ilcrun.filters.bsn import bsn_filter, bsn_frequency_response, bsn_network
from ilcrun.filters.butter import zero_phase_butter
from ilcrun.filters.registry import ErrorFilter, make_error_filter

__all__ = [
    "bsn_filter",
    "bsn_network",
    "bsn_frequency_response",
    "zero_phase_butter",
    "ErrorFilter",
    "make_error_filter",
]
