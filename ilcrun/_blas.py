"""One BLAS thread for ilcrun's processes, unless the user asks for more.

numpy's and scipy's BLAS libraries (OpenBLAS, MKL) start a thread per core when they
load. ilcrun's matrices are small (a few hundred rows of basis functions or FIR taps),
where threads only cost: they spin for a while after each call, competing with the
simulation and, in a sweep, with the other workers. Threaded BLAS also adds up its
partial sums in an order that depends on the number of threads, so the last digits
of a result would depend on the machine's core count. The libraries read these
variables once, when they load, so :func:`one_blas_thread` must run before numpy is
imported: the ``ilcrun`` command does it first thing. Importing ilcrun as a library
changes nothing (the calling program owns its threads).
"""

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """Ask the BLAS libraries this process (and its children) load from now on for one
    thread; variables the user set are kept."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
