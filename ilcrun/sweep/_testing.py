"""Hooks for tests of crash handling, passed as ``run_sweep(..., point_hook=...)`` only."""

from __future__ import annotations

import os
import signal


class KillWhen:
    """Kill the process that runs a point whose parameters include ``match`` (SIGKILL, no cleanup)."""

    def __init__(self, **match):
        self.match = match

    def __call__(self, params: dict):
        keyed = {k.replace(".", "__"): v for k, v in params.items()}
        if all(keyed.get(k) == v for k, v in self.match.items()):
            os.kill(os.getpid(), signal.SIGKILL)
