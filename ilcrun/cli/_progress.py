"""The progress line of long commands: one tqdm bar on stderr when it is a terminal.

The public functions report progress through plain callbacks (``progress=``); a command
binds one :class:`ProgressLine` to them. With ``--quiet``, or when stderr is not a
terminal (a pipe, a file, CI logs), it draws nothing and tqdm is not even imported.
"""

from __future__ import annotations

import os
import sys
import time

#: Work of design, identify and analysis commands shorter than this (s) draws no line.
LONG_WORK_S = 1.0


class ProgressLine:
    """One updating line: count, rate, elapsed < remaining time and a short postfix.

    ``update(done, total, postfix)`` moves it to ``done`` of ``total``. The line counts
    from ``start`` (of the line, else of the first call, else the first ``done``: work done
    before, by a resumed run or a re-run sweep, does not count in the rate); its clock
    starts when the line is made, just before the work. With ``delay`` (s) it is drawn
    only once the work has lasted that long: short work prints nothing. Use it as a
    context manager, or call :meth:`close`, so the line ends before the command prints
    its summary.
    """

    def __init__(self, desc: str, unit: str = "it", quiet: bool = False, delay: float = 0.0,
                 start: int | None = None):
        self.desc, self.unit, self.delay, self.start = desc, unit, delay, start
        self.enabled = not quiet and sys.stderr.isatty()
        self.bar = None
        self.t0 = time.time()        # the clock of the line starts with the command's work

    def hook(self, postfix=None):
        """A ``progress(done, total, *more)`` callback for the public functions, None off a terminal;
        ``postfix(*more)`` gives the text after the counts."""
        if not self.enabled:
            return None
        return lambda done, total, *more: self.update(done, total, postfix(*more) if postfix else None)

    def update(self, done: int, total: int | None, postfix: str | None = None, start: int | None = None):
        if not self.enabled:
            return
        if self.bar is None:
            if self.start is None:
                self.start = start if start is not None else done
            if time.time() - self.t0 < self.delay:
                return                  # short work so far: no line (and no tqdm import) yet
            from tqdm import tqdm

            class _Bar(tqdm):
                monitor_interval = 0    # no monitor thread (sweeps may fork worker processes)

            try:
                known = min(os.get_terminal_size(sys.stderr.fileno())) > 0
            except (OSError, ValueError):
                known = False
            # a terminal that reports no size (a bare pseudo-terminal) gets a line of 100 columns
            size = {"dynamic_ncols": True} if known else {"ncols": 100, "nrows": 24}
            self.bar = _Bar(total=total, initial=self.start, desc=self.desc, unit=self.unit, file=sys.stderr,
                            leave=True, **size)
            self.bar.start_t = self.bar.last_print_t = self.t0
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
