"""Imported once by the sweep's fork server, before it forks the worker processes.

Loading numba and the compiled simulation kernels from their on-disk cache costs
about half a second per process; done here once, every worker inherits them.
"""

import os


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
