"""Time stamps of a sweep's phases, for finding where its serial seconds go.

With ``ILCRUN_TIMELINE=FILE`` in the environment, every process of a sweep (the
sweep process, the fork server, the workers) appends one line per event to FILE:
``UNIX_TIME PID CPU_S EVENT``, CPU_S being the CPU time of the process so far
(other load on the machine inflates it less than the wall time). Lines from
several processes interleave safely (one ``O_APPEND`` write each). Without the
variable, :func:`mark` does nothing. ``tests/benchmarks/bench_sweep.py --timeline``
prints them relative to process start.
"""

import os
import time

_PATH = os.environ.get("ILCRUN_TIMELINE")


def mark(event: str) -> None:
    """Record that ``event`` happens now in this process (when ILCRUN_TIMELINE is set)."""
    if not _PATH:
        return
    line = f"{time.time():.6f} {os.getpid()} {time.process_time():.4f} {event}\n".encode()
    fd = os.open(_PATH, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)
    finally:
        os.close(fd)
