"""Compile plain-Python loop kernels with numba, lazily and with an on-disk cache.

``compiled(fn)`` returns a callable that, on its first call, imports numba and
compiles ``fn`` with ``njit(cache=True)``; ``fn`` itself stays the pure-Python
reference. numba is imported only then, so ``import ilcrun`` and ``ilcrun --help``
never pay for it.

Cache: numba writes the machine code next to the source (``__pycache__``) or, when
that folder is not writable (a system-wide, non-editable install), in the user's
cache folder (``NUMBA_CACHE_DIR`` overrides both).

Small jobs skip numba: importing it and loading a cached kernel costs about half a
second to a second per process, more than the pure-Python kernel needs for a few
ten thousand samples. So the first ``python_budget`` samples a kernel sees in a
process (counted on argument ``size_arg``) run the Python function; the first call
that would exceed the budget compiles (or loads from the cache) and every later call
uses the compiled code. Both give the same numbers bit for bit (tested), so which
one ran never changes a result. ``ILCRUN_JIT=always`` compiles from the first call,
``ILCRUN_JIT=never`` never compiles. When no cache folder is
writable, or saving fails, the kernel is compiled without a cache - every process
then pays the compile time, results are the same. Without numba at all (not a
supported install, but possible) the pure-Python function runs, with a warning.
"""

from __future__ import annotations

import functools
import os
import warnings

PYTHON_BUDGET = 50_000  # samples per kernel and process run as plain Python before compiling


class _Lazy:
    def __init__(self, fn, size_arg=0, python_budget=PYTHON_BUDGET, error_model="python"):
        self.py_func = fn
        self._options = {"nogil": True, "error_model": error_model}
        self._impl = None
        self._size_arg = size_arg
        self._budget = python_budget
        functools.update_wrapper(self, fn)

    def _use_python(self, args) -> bool:
        return self.wants_python(len(args[self._size_arg]))

    def wants_python(self, n: int) -> bool:
        """Whether a call on ``n`` samples should take the Python path (and spend budget on it).

        For callers that keep an equivalent numpy implementation of a kernel next to it.
        """
        mode = os.environ.get("ILCRUN_JIT", "auto")
        if mode == "never":
            return True
        if self._impl is not None or mode == "always":
            return False
        if n <= self._budget:
            self._budget -= n
            return True
        return False

    def _build(self):
        try:
            import numba
        except ImportError:
            warnings.warn(f"numba is not installed: {self.py_func.__name__} runs as plain Python (slow)",
                          RuntimeWarning, stacklevel=3)
            return self.py_func
        try:
            return numba.njit(cache=True, **self._options)(self.py_func)
        except (RuntimeError, OSError):  # no writable cache folder
            return numba.njit(cache=False, **self._options)(self.py_func)

    @property
    def impl(self):
        """The compiled dispatcher (or the Python function when numba is missing)."""
        if self._impl is None:
            self._impl = self._build()
        return self._impl

    def __call__(self, *args):
        if self._use_python(args):
            return self.py_func(*args)
        impl = self.impl
        try:
            return impl(*args)
        except OSError:
            # the cache folder turned out not writable while saving: compile without it
            import numba

            if impl is self.py_func:
                raise
            self._impl = numba.njit(cache=False, **self._options)(self.py_func)
            return self._impl(*args)


def compiled(fn, size_arg=0, python_budget=PYTHON_BUDGET, error_model="python"):
    """A lazily numba-compiled version of ``fn`` (``.py_func`` is ``fn``); see the module notes.

    ``error_model="numpy"`` lets a float division by zero give inf/nan, as numpy does,
    instead of raising; without the zero check numba can vectorise loops that divide.
    Only for kernels whose divisors cannot be zero (or whose Python reference works on
    numpy floats), so that both paths still give the same numbers.
    """
    return _Lazy(fn, size_arg, python_budget, error_model)
