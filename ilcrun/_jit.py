"""``compiled(fn)``: ``numba.njit(cache=True)`` of ``fn``, for the loops of :mod:`ilcrun.filters.dsp`
and :mod:`ilcrun._linalg` until those call scipy; every other kernel is decorated where it is defined."""

import numba


def compiled(fn, error_model="python", **_):
    return numba.njit(cache=True, nogil=True, error_model=error_model)(fn)
