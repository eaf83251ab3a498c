"""Run one experiment through the CLI and print the seconds spent recording (JSON, last line of stdout).

Used by ``run.py`` to measure recording against the wall time of a whole process:

    python tests/benchmarks/recording_probe.py CONFIG OUT [ilcrun experiment options ...]
"""

import json
import sys
import time

T0 = time.perf_counter()


def time_recording(acc: dict):
    """Add the seconds spent in RunWriter.write_iteration + write_index to ``acc["rec"]``;
    returns a function that undoes it."""
    from ilcrun import store

    saved = {}
    for meth in ("write_iteration", "write_index"):
        orig = saved[meth] = getattr(store.RunWriter, meth)

        def timed(self, *a, _orig=orig, **k):
            t0 = time.perf_counter()
            try:
                return _orig(self, *a, **k)
            finally:
                acc["rec"] += time.perf_counter() - t0

        setattr(store.RunWriter, meth, timed)
    return lambda: [setattr(store.RunWriter, m, f) for m, f in saved.items()]


def main():
    cfg, out, *opts = sys.argv[1:]
    from ilcrun.cli import main as cli

    acc = {"rec": 0.0}
    time_recording(acc)
    try:
        cli(["experiment", cfg, "--out", out, "--force", "-q", *opts])
    except SystemExit as exc:
        if exc.code not in (0, 1, None):
            raise
    # the last line of stdout
    print(json.dumps({"rec": acc["rec"], "in_process": time.perf_counter() - T0}))


if __name__ == "__main__":
    main()
