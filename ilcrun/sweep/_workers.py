"""The start method of a sweep's local worker processes.

On Linux the workers are forked from the sweep process itself ("fork"): a fork costs
milliseconds, and there is no second interpreter, no resource tracker and nothing
left running after the sweep. Forking is safe only from a process with one thread, so
when the sweep process runs other threads (Python's or native ones), and on other
systems, the workers come from a fork server ("forkserver"), or are spawned where
there is none.
"""

import os
import sys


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

    :func:`start_method` of ``method``; "spawn" where that method does not exist.
    """
    import multiprocessing

    method = start_method(method)
    if method not in multiprocessing.get_all_start_methods():
        method = "spawn"
    return multiprocessing.get_context(method), method
