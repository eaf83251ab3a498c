"""Freed memory kept for reuse in ilcrun's processes (glibc's malloc).

A simulated iteration allocates and frees arrays of a record's length many times
(1e5 samples: 800 kB each). By default glibc maps allocations above its mmap
threshold (adjusted on the fly, up to 32 MB) freshly from the system and hands
freed memory at the top of its heap back beyond a trim threshold (128 kB). The
same memory is then mapped again and again, and the first touch of every new page
is a page fault: some microseconds each on a virtual machine that reports free
pages to its host. The piezo-stepper walking experiment (6 x 1e5 samples) took
about 6000 such faults per run, 10 % of its time.

:func:`keep_freed_memory` raises both limits, so freed memory stays in the heap and
is used again; the process keeps its peak size until it exits. The ``ilcrun``
command calls it for experiments and sweeps (workers included), as it calls
:func:`ilcrun._blas.one_blas_thread`; importing ilcrun as a library changes nothing.
Elsewhere than on glibc it does nothing.
"""

#: mallopt parameters (glibc's malloc.h)
M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
#: the largest mmap threshold glibc accepts on 64-bit systems
MMAP_THRESHOLD_MAX = 32 << 20

_done = False


def keep_freed_memory() -> bool:
    """Let this process's malloc keep freed memory (see the module notes); True when it could.

    Allocations up to 32 MB come from the heap, the heap is trimmed only above 1 GB of
    free memory at its top, and it grows 16 MB at a time. Calling it again does nothing.
    """
    global _done
    if _done:
        return True
    try:
        import ctypes

        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
        if not hasattr(libc, "gnu_get_libc_version"):
            return False
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    ok = (mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX) == 1) & (mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1) \
        & (mallopt(M_TOP_PAD, 16 << 20) == 1)
    _done = bool(ok)
    return _done
