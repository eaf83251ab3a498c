"""The ``ilcrun`` command's entry point (``python -m ilcrun`` too).

It imports nothing but the standard library before it hands over to
:func:`ilcrun.cli.main`, except for one case: ``ilcrun sweep ... --jobs N`` with
``N > 1`` on this machine, when the workers come from a fork server (not on Linux,
where they are forked from the sweep process; see :mod:`ilcrun.sweep._workers`).
There the fork server is started
first (:func:`ilcrun.sweep._workers.start_workers_early`), so that its imports
run on another core while this process imports the command line and reads the
spec: the fork server's start-up is the longest serial stretch of a parallel
sweep, and starting it here rather than from the ``sweep`` command saves the
time this process needs to get there (about 40 ms).
"""

from __future__ import annotations

import sys


def local_jobs(argv) -> int:
    """The ``--jobs`` of an ``ilcrun sweep`` command line that runs points on this machine, else 0.

    0 as well for ``--dask``, ``--dry-run``, ``--help`` and anything this quick look
    does not understand (the command itself then decides, and reports bad arguments).
    """
    args = list(argv)
    if not args or args[0] != "sweep":
        return 0
    jobs = 0
    rest = args[1:]
    for k, a in enumerate(rest):
        if a in ("--dask", "--dry-run", "-h", "--help") or a.startswith("--dask="):
            return 0
        value = None
        if a in ("--jobs", "-j"):
            value = rest[k + 1] if k + 1 < len(rest) else None
        elif a.startswith("--jobs="):
            value = a.partition("=")[2]
        elif a.startswith("-j") and len(a) > 2 and a[2:].isdigit():
            value = a[2:]
        if value is not None:
            try:
                jobs = int(value)
            except ValueError:
                return 0
    return jobs


def main(argv=None):
    args = sys.argv[1:] if argv is None else list(argv)
    if local_jobs(args) > 1:
        from ilcrun.sweep._workers import start_workers_early

        start_workers_early()
    from ilcrun.cli import main as cli_main

    return cli_main(argv)
