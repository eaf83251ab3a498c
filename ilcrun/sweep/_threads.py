"""Imported first by a sweep's fork server: one BLAS thread in every worker it forks.

See :mod:`ilcrun._blas`; it must run before the fork server
imports numpy, so this module comes first in its preload list.
"""

from ilcrun._blas import one_blas_thread

one_blas_thread()
