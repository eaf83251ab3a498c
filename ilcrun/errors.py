"""Errors a user can cause, and the exit codes the CLI maps them to.

Exit codes (listed by ``ilcrun --help``):

====  =====================================================================
0     completed (or converged)
1     the experiment ran but was stopped: diverged, aborted, failed check
2     bad input: config, rig profile, run file, command-line arguments
3     the environment: output path not writable, disk full, Dask missing or unreachable
====  =====================================================================
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_STOPPED = 1
EXIT_BAD_INPUT = 2
EXIT_ENVIRONMENT = 3


def one_line(text: str) -> str:
    """``text`` with line breaks and other control characters written as escapes (``\\n``)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class IlcrunError(Exception):
    """An error with a one-line message meant for the user, and an exit code.

    Values quoted in a message come from the user's input and may hold line breaks
    (a YAML string, a file name): they are escaped, so the message stays one line.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, *, where: str | None = None, key: tuple | None = None):
        self.message = one_line(str(message))
        self.where = None if where is None else one_line(str(where))
        #: the config key path the error is about (e.g. ``("controller", "n_functions")``), when
        #: the code that raises it knows it and not the file: the runner adds its file:line
        self.key = None if key is None else tuple(key)
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return f"{self.where}: {self.message}" if self.where else self.message

    def lines(self) -> list[str]:
        """The error as the lines the CLI prints, one per mistake (here: one)."""
        return [str(self)]


class ConfigError(IlcrunError):
    """A config, sweep spec, rig profile or model file is wrong."""


class ConfigErrors(ConfigError):
    """Several mistakes found in one pass over a config (or a rig profile): all of them.

    ``errors`` lists each as its own :class:`ConfigError` (nested lists are flattened);
    :meth:`lines` gives one line per mistake, ``str()`` the first one and how many more.
    """

    def __init__(self, errors):
        flat: list = []
        for e in errors:
            flat.extend(e.errors if isinstance(e, ConfigErrors) else [e])
        self.errors = flat
        first = flat[0]
        more = f" (and {len(flat) - 1} more error{'s' if len(flat) > 2 else ''})" if len(flat) > 1 else ""
        super().__init__(first.message + more, where=first.where, key=first.key)

    #: the most lines :meth:`lines` gives; a last line counts the rest
    MAX_LINES = 50

    def lines(self) -> list[str]:
        out = [str(e) for e in self.errors]
        if len(out) > self.MAX_LINES:
            rest = len(out) - (self.MAX_LINES - 1)
            out = out[:self.MAX_LINES - 1] + [f"... and {rest} more errors"]
        return out


class RunFileError(IlcrunError):
    """A run file is missing, corrupt, foreign or of an unknown format version."""


class EnvironmentProblem(IlcrunError):
    """Something outside the input stops the work: unwritable path, full disk."""

    exit_code = EXIT_ENVIRONMENT


class DriverFault(IlcrunError):
    """A driver broke its contract (e.g. reported a command beyond the rig's limits)."""

    exit_code = EXIT_STOPPED
