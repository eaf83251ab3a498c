"""Imported once by the sweep's fork server, before it forks the worker processes.

Loading numba and the compiled simulation kernels from their on-disk cache costs
about half a second per process; done here once, every worker inherits them.

The fork server itself ends when the sweep process does, and the sweep's output
pipes stay open until it has; its exit skips the final garbage collection for the
same reason as the command's (see :func:`ilcrun.cli.skip_final_collection`). The
workers end through ``os._exit`` and never run it.
"""

import atexit
import gc
import os

from ilcrun.sweep._timeline import mark

mark("preload kernels")
atexit.register(gc.freeze)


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
