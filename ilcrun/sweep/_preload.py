"""Imported once by the sweep's fork server, before it forks the worker processes.

Loading numba and the compiled simulation kernels from their on-disk cache costs
about half a second per process; done here once, every worker inherits them.

The fork server ends when the sweep process does (its last client), and whoever
reads the sweep's output waits for it too: it holds the same stdout and stderr.
Tearing down an interpreter with numpy, scipy, h5py and numba loaded takes tens
of milliseconds, for nothing here, so the server leaves through ``os._exit`` at
exit, as the worker processes forked from it do anyway (they never run its exit
handlers).
"""

import atexit
import os
import sys

from ilcrun.sweep._timeline import mark


def _exit_now():
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    os._exit(0)


mark("preload kernels")
atexit.register(_exit_now)


def _warm_kernels():
    import numpy as np

    from ilcrun.drivers import kernel as k

    z = np.zeros(2)
    p = np.array([12, -1, 1, 12, -1, 1, 1, -1, 1, 1, 0, -1, 1, np.inf], float)
    k.closed_loop_jit.impl(z, z, z, np.array([0.0, 1.0]), np.array([1.0, -0.5]), np.ones(1), np.ones(1), p,
                           np.zeros(4), np.zeros(2), np.zeros(2))
    k.slew_limit_jit.impl(np.zeros(2), 0.0, 1.0)
    k.bouc_wen_jit.impl(np.zeros(2), 0.1, 0.1, 0.1, np.zeros(2))


if os.environ.get("ILCRUN_JIT", "auto") != "never":
    try:
        _warm_kernels()
    except Exception:  # a worker without a warm kernel still runs, only slower
        pass
mark("preload done")
