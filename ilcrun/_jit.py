"""Compile plain-Python loop kernels with numba, lazily and with an on-disk cache.

``compiled(fn)`` returns a callable that, on its first call, imports numba and
compiles ``fn`` with ``njit(cache=True)``; ``fn`` itself stays the pure-Python
reference. numba is imported only then, so ``import ilcrun`` and ``ilcrun --help``
never pay for it.

Cache: numba writes the machine code next to the source (``__pycache__``) or, when
that folder is not writable (a system-wide, non-editable install), in the user's
cache folder (``NUMBA_CACHE_DIR`` overrides both). When no cache folder is
writable, or saving fails, the kernel is compiled without a cache - every process
then pays the compile time, results are the same. Without numba at all (not a
supported install, but possible) the pure-Python function runs, with a warning.
"""

from __future__ import annotations

import functools
import warnings


class _Lazy:
    def __init__(self, fn):
        self.py_func = fn
        self._impl = None
        functools.update_wrapper(self, fn)

    def _build(self):
        try:
            import numba
        except ImportError:
            warnings.warn(f"numba is not installed: {self.py_func.__name__} runs as plain Python (slow)",
                          RuntimeWarning, stacklevel=3)
            return self.py_func
        try:
            return numba.njit(cache=True, nogil=True)(self.py_func)
        except (RuntimeError, OSError):  # no writable cache folder
            return numba.njit(cache=False, nogil=True)(self.py_func)

    @property
    def impl(self):
        """The compiled dispatcher (or the Python function when numba is missing)."""
        if self._impl is None:
            self._impl = self._build()
        return self._impl

    def __call__(self, *args):
        impl = self.impl
        try:
            return impl(*args)
        except OSError:
            # the cache folder turned out not writable while saving: compile without it
            import numba

            if impl is self.py_func:
                raise
            self._impl = numba.njit(cache=False, nogil=True)(self.py_func)
            return self._impl(*args)


def compiled(fn):
    """A lazily numba-compiled version of ``fn`` (``.py_func`` is ``fn``)."""
    return _Lazy(fn)
