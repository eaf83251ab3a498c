"""The progress line of long commands: one tqdm bar on stderr when it is a terminal.

The public functions report progress through plain callbacks (``progress=``); a command
binds one :class:`ProgressLine` to them. With ``--quiet``, or when stderr is not a
terminal (a pipe, a file, CI logs), it draws nothing and tqdm is not even imported.
"""

from __future__ import annotations

import os
import sys


class ProgressLine:
    """One updating line: count, rate, elapsed < remaining time and a short postfix.

    ``update(done, total, postfix)`` moves it to ``done`` of ``total``. The bar starts at
    the first call, at ``done`` (work done before, e.g. by a resumed run or a re-run sweep,
    does not count in the rate). Use it as a context manager, or call :meth:`close`, so
    the line ends before the command prints its summary.
    """

    def __init__(self, desc: str, unit: str = "it", quiet: bool = False):
        self.desc, self.unit = desc, unit
        self.enabled = not quiet and sys.stderr.isatty()
        self.bar = None

    def update(self, done: int, total: int | None, postfix: str | None = None):
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            class _Bar(tqdm):
                monitor_interval = 0    # no monitor thread (sweeps may fork worker processes)

            try:
                known = min(os.get_terminal_size(sys.stderr.fileno())) > 0
            except (OSError, ValueError):
                known = False
            # a terminal that reports no size (a bare pseudo-terminal) gets a line of 100 columns
            size = {"dynamic_ncols": True} if known else {"ncols": 100, "nrows": 24}
            self.bar = _Bar(total=total, initial=done, desc=self.desc, unit=self.unit, file=sys.stderr,
                            leave=True, **size)
        elif total != self.bar.total:
            self.bar.total = total
        if postfix is not None:
            self.bar.set_postfix_str(postfix, refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
