"""Errors a user can cause, and the exit codes the CLI maps them to.

Exit codes (documented in the README and in ``ilcrun --help``):

====  =====================================================================
0     completed (or converged)
1     the experiment ran but was stopped: diverged, aborted, failed check
2     bad input: config, rig profile, run file, command-line arguments
3     the environment: output path not writable, disk full, driver missing
====  =====================================================================
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_STOPPED = 1
EXIT_BAD_INPUT = 2
EXIT_ENVIRONMENT = 3


class IlcrunError(Exception):
    """An error with a one-line message meant for the user, and an exit code."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, *, where: str | None = None):
        self.message = message
        self.where = where
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return f"{self.where}: {self.message}" if self.where else self.message


class ConfigError(IlcrunError):
    """A config, sweep spec, rig profile or model file is wrong."""


class RunFileError(IlcrunError):
    """A run file is missing, corrupt, foreign or of an unknown format version."""


class EnvironmentProblem(IlcrunError):
    """Something outside the input stops the work: unwritable path, full disk."""

    exit_code = EXIT_ENVIRONMENT


class DriverFault(IlcrunError):
    """A driver broke its contract (e.g. reported a command beyond the rig's limits)."""

    exit_code = EXIT_STOPPED
