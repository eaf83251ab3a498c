"""The start method of a sweep's local worker processes, and starting their fork server early.

On Linux the workers are forked from the sweep process itself ("fork"): a fork costs
milliseconds, and there is no second interpreter, no resource tracker and nothing
left running after the sweep. Through a fork server, which imports numpy, h5py and
the kernels while the sweep process reads its spec, the first point of a 16-point
sweep started about 0.1 s later on a 2-core machine; the whole sweeps took about the
same (Feng C4, five series each: 1.70x-1.77x against 1.64x-1.80x faster than with
one job). Forking is safe only from a process with one thread, so when the sweep
process runs other threads (Python's or native ones), and on other systems, the
workers come from a fork server ("forkserver"), or are spawned where there is none.

Kept apart from :mod:`ilcrun.sweep.execute` and light to import (no JSON, CSV or
YAML): with a fork server, ``ilcrun sweep --jobs N`` starts it before anything else,
and every millisecond before that start delays the first point.
"""

import os
import sys

PRELOAD = ["ilcrun.runner", "ilcrun.sweep.execute", "ilcrun.reader", "h5py"]


def thread_count() -> int:
    """Threads of this process as the OS sees them (BLAS and other native threads included).

    ``/proc/self/task`` on Linux; elsewhere the threads Python knows of.
    """
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        threading = sys.modules.get("threading")
        return 1 if threading is None else threading.active_count()


def start_method(method=None) -> str:
    """The start method asked for: ``method``, else ``ILCRUN_SWEEP_START_METHOD``, else the default.

    The default is "fork" on Linux while this process runs a single thread (native
    threads such as a threaded BLAS's count: a thread holding a lock at the fork would
    leave the lock held in the child), else "forkserver". Cheap: imports nothing.
    """
    method = method or os.environ.get("ILCRUN_SWEEP_START_METHOD")
    if method:
        return method
    return "fork" if sys.platform.startswith("linux") and thread_count() == 1 else "forkserver"


def context(method=None):
    """The multiprocessing context of the workers and its start method's name.

    :func:`start_method` of ``method``; "spawn" where that method does not exist. A
    fork server imports :data:`PRELOAD` once, so every worker forked from it starts
    with the imports and the warm kernels; forked workers start with what this
    process has imported and import the rest in parallel, each in its first point.
    """
    import multiprocessing

    method = start_method(method)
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
    if start_method(method) != "forkserver":
        return
    try:
        _, method = context(method)
        if method == "forkserver":
            from multiprocessing import forkserver

            forkserver.ensure_running()
    except Exception:
        pass
