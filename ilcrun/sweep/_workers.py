"""The start method of a sweep's local worker processes, and starting their fork server early.

Kept apart from :mod:`ilcrun.sweep.execute` and light to import (no JSON, CSV or
YAML): ``ilcrun sweep --jobs N`` starts the fork server before anything else, and
every millisecond before that start delays the first point.
"""

import os

PRELOAD = ["ilcrun.sweep._threads", "ilcrun.runner", "ilcrun.sweep.execute", "ilcrun.reader", "h5py",
           "ilcrun.sweep._preload"]


BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """Ask the BLAS libraries this process (and its children) load from now on for one thread.

    A sweep with ``--jobs N`` runs N points in N processes, about one per core. numpy's
    and scipy's OpenBLAS libraries would each start a thread per core in every process
    as well, and those threads spin for a while after they start: on a 2-core machine
    0.1-0.25 s of CPU per process, competing with the fork server's preload (the
    critical path of a sweep's start) and later with the other worker. The points do
    not gain from threaded BLAS (their matrices are small). The libraries read these
    variables when they load, so this has to run before numpy is imported: the fork
    server imports :mod:`ilcrun.sweep._threads` first, spawned workers call it from
    their initializer, and ``ilcrun sweep --jobs N`` calls it for its own process, which
    runs no point. Values the user set are kept.
    """
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


def context(method=None):
    """The multiprocessing context of the workers and its start method's name.

    ``method`` (else ``ILCRUN_SWEEP_START_METHOD``, else "forkserver"); "spawn" where
    the method does not exist. A fork server imports :data:`PRELOAD` once, so every
    worker forked from it starts with the imports and the warm kernels.
    """
    import multiprocessing

    method = method or os.environ.get("ILCRUN_SWEEP_START_METHOD") or "forkserver"
    if method not in multiprocessing.get_all_start_methods():
        method = "spawn"
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(PRELOAD)
    return ctx, method


def start_workers_early(method=None):
    """Start the fork server of the local worker processes now, in the background.

    Its preload (imports, numba and the cached kernels, most of a second) then runs
    while this process still validates and expands the sweep, instead of after it;
    :func:`ilcrun.sweep.run_sweep` with ``jobs > 1`` uses the running server. Returns
    at once. Nothing happens for other start methods or when the server cannot start
    (the pool then starts it, or reports the problem, as before).
    """
    try:
        _, method = context(method)
        if method == "forkserver":
            from multiprocessing import forkserver

            forkserver.ensure_running()
    except Exception:
        pass
