"""Imported first by a sweep's fork server: one BLAS thread in every worker it forks,
and freed memory kept for reuse (:mod:`ilcrun._memory`).

See :mod:`ilcrun._blas`; it must run before the fork server
imports numpy, so this module comes first in its preload list.
"""

from ilcrun._blas import one_blas_thread
from ilcrun._memory import keep_freed_memory

one_blas_thread()
keep_freed_memory()
