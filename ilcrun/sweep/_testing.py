"""Hooks for tests of crash handling, passed as ``run_sweep(..., point_hook=...)`` only."""

from __future__ import annotations

import os
import signal


class KillWhen:
    """Kill the process that runs a point whose parameter ``key`` equals ``value`` (SIGKILL, no cleanup)."""

    def __init__(self, key: str, value):
        self.key = key
        self.value = value

    def __call__(self, params: dict):
        if params.get(self.key) == self.value:
            os.kill(os.getpid(), signal.SIGKILL)
