"""The start method of a sweep's local worker processes, and starting their fork server early.

Kept apart from :mod:`ilcrun.sweep.execute` and light to import (no JSON, CSV or
YAML): ``ilcrun sweep --jobs N`` starts the fork server before anything else, and
every millisecond before that start delays the first point.
"""

import os

PRELOAD = ["ilcrun.sweep._threads", "ilcrun.runner", "ilcrun.sweep.execute", "ilcrun.reader", "h5py",
           "ilcrun.sweep._preload"]


from ilcrun._blas import BLAS_THREAD_VARIABLES, one_blas_thread  # noqa: F401  (workers' initializer)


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
