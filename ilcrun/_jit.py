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

Ahead of time: a kernel declared with ``aot=`` argument types is also compiled when
the package is built (``ilcrun/_aot_build.py``, numba.pycc, into the extension
module ``ilcrun._aot``, which needs neither numba nor a compiler to run). Where that
module is present, a call whose arguments have exactly one declared set of types
(dtype, dimensions, C order; checked on every call, since the compiled module does
not check) runs it: no numba import, no Python budget. Any other call takes the
path above, and so does every call of a kernel whose Python definition differs from
the one the module was built from (:func:`kernel_fingerprint`; an edited source tree
with an older in-place build). The three paths give the same numbers bit for bit
(tested).
``ILCRUN_AOT=never`` leaves the module unused. Argument type codes: ``f8``, ``i8``
(scalars), ``f8[::1]``, ``i8[::1]``, ``b1[::1]`` (C-ordered 1-D arrays),
``f8[:, ::1]`` (C-ordered 2-D).
"""

from __future__ import annotations

import functools
import os
import warnings

import numpy as np

PYTHON_BUDGET = 50_000  # samples per kernel and process run as plain Python before compiling

#: every kernel made by :func:`compiled`, in definition order (the build compiles those with ``aot``)
KERNELS: list = []
_AOT_MODULE = None          # the ahead-of-time module, False when absent or not to be used

_ARRAY_CODES = {"f8[::1]": (np.dtype(np.float64), 1), "i8[::1]": (np.dtype(np.int64), 1),
                "b1[::1]": (np.dtype(np.bool_), 1), "f8[:, ::1]": (np.dtype(np.float64), 2)}
_SCALAR_CODES = ("f8", "i8")


def aot_module():
    """The ahead-of-time compiled kernels (module ``ilcrun._aot``), or None."""
    global _AOT_MODULE
    if _AOT_MODULE is None:
        _AOT_MODULE = False
        if os.environ.get("ILCRUN_AOT", "auto") != "never" and os.environ.get("ILCRUN_JIT", "auto") != "never":
            try:
                from ilcrun import _aot

                _AOT_MODULE = _aot
            except ImportError:
                pass
    return _AOT_MODULE or None


def aot_name(fn, k: int) -> str:
    """The name of variant ``k`` of kernel ``fn`` in the ahead-of-time module."""
    return f"{fn.__name__}__{k}"


def kernel_fingerprint(fn) -> int:
    """A signed 64-bit digest of ``fn``'s bytecode, names and constants.

    The ahead-of-time module holds each kernel's fingerprint from when it was built
    (``<name>__fingerprint()``); a kernel whose Python definition has changed since (an
    edited source tree with an older in-place build) is not taken from the module.
    """
    import hashlib

    h = hashlib.sha256()

    def feed(code):
        h.update(code.co_code)
        h.update(repr((code.co_names, code.co_varnames, code.co_argcount)).encode())
        for c in code.co_consts:
            if hasattr(c, "co_code"):
                feed(c)
            else:
                h.update(repr(c).encode())

    feed(fn.__code__)
    return int.from_bytes(h.digest()[:8], "little", signed=True)


def _matches(codes, args) -> bool:
    if len(codes) != len(args):
        return False
    for code, a in zip(codes, args):
        spec = _ARRAY_CODES.get(code)
        if spec is not None:
            if not (isinstance(a, np.ndarray) and a.dtype == spec[0] and a.ndim == spec[1]
                    and a.flags.c_contiguous):
                return False
        elif code == "f8":
            if isinstance(a, (bool, np.bool_)) or not isinstance(a, (float, int, np.floating, np.integer)):
                return False
        elif code == "i8":
            if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, np.integer)):
                return False
        else:
            return False
    return True


class _Lazy:
    def __init__(self, fn, size_arg=0, python_budget=PYTHON_BUDGET, error_model="python", aot=()):
        self.py_func = fn
        self._options = {"nogil": True, "error_model": error_model}
        self._impl = None
        self._size_arg = size_arg
        self._budget = python_budget
        for codes in aot:
            unknown = [c for c in codes if c not in _ARRAY_CODES and c not in _SCALAR_CODES]
            if unknown:
                raise ValueError(f"{fn.__name__}: unknown ahead-of-time argument types {unknown}")
        #: the argument types of the ahead-of-time variants
        self.aot_signatures = [tuple(codes) for codes in aot]
        self._aot_funcs = None
        functools.update_wrapper(self, fn)
        KERNELS.append(self)

    def aot_variants(self) -> list:
        """``[(argument type codes, compiled function)]`` present in the ahead-of-time module."""
        if self._aot_funcs is None:
            m = aot_module()
            found = []
            built = getattr(m, f"{self.py_func.__name__}__fingerprint", None) if m is not None else None
            if built is None or built() != kernel_fingerprint(self.py_func):
                m = None                 # built from another definition of the kernel, or not at all
            for k, codes in enumerate(self.aot_signatures):
                f = getattr(m, aot_name(self.py_func, k), None) if m is not None else None
                if f is not None:
                    found.append((codes, f))
            self._aot_funcs = found
        return self._aot_funcs

    def aot_function(self, *args):
        """The ahead-of-time variant a call with ``args`` runs, or None (then: the JIT)."""
        for codes, f in self.aot_variants():
            if _matches(codes, args):
                return f
        return None

    @property
    def jit(self):
        """The numba JIT dispatcher, whatever else is present (for comparisons)."""
        if self._impl is None:
            self._impl = self._build()
        return self._impl

    def _dispatch(self, *args):
        """The ahead-of-time variant whose types the arguments have, else the JIT-compiled kernel."""
        for codes, f in self._aot_funcs:
            if _matches(codes, args):
                return f(*args)
        if self._impl is None:
            self._impl = self._build()
        return self._impl(*args)

    def _use_python(self, args) -> bool:
        return self.wants_python(len(args[self._size_arg]))

    def wants_python(self, n: int) -> bool:
        """Whether a call on ``n`` samples should take the Python path (and spend budget on it).

        For callers that keep an equivalent numpy implementation of a kernel next to it.
        """
        mode = os.environ.get("ILCRUN_JIT", "auto")
        if mode == "never":
            return True
        if self._impl is not None or mode == "always" or self.aot_variants():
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
        """The compiled kernel: ahead of time where the arguments fit, else the JIT dispatcher
        (or the Python function when numba is missing)."""
        if self.aot_variants():
            return self._dispatch
        if self._impl is None:
            self._impl = self._build()
        return self._impl

    def __call__(self, *args):
        if self._use_python(args):
            return self.py_func(*args)
        if self._aot_funcs:
            return self._dispatch(*args)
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


def compiled(fn, size_arg=0, python_budget=PYTHON_BUDGET, error_model="python", aot=()):
    """A lazily numba-compiled version of ``fn`` (``.py_func`` is ``fn``); see the module notes.

    ``aot``: argument type codes of the variants compiled ahead of time, e.g.
    ``[("f8[::1]", "f8", "f8")]``.

    ``error_model="numpy"`` lets a float division by zero give inf/nan, as numpy does,
    instead of raising; without the zero check numba can vectorise loops that divide.
    Only for kernels whose divisors cannot be zero (or whose Python reference works on
    numpy floats), so that both paths still give the same numbers.
    """
    return _Lazy(fn, size_arg, python_budget, error_model, aot)
