"""Run one experiment through the CLI and print the seconds spent recording (JSON, last line of stdout).

Used by ``run.py`` to measure recording against the wall time of a whole process:

    python tests/benchmarks/recording_probe.py CONFIG OUT [--no-iteration-files] [ilcrun experiment options ...]

``--no-iteration-files`` runs the same experiment without writing its iteration files
(the index still is), for what recording costs a whole process.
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


def no_iteration_files():
    """Leave every iteration file unwritten (the index still is): the same run without its files."""
    from ilcrun import store

    real = store._atomic_write

    def write(final, fill, **kw):
        if final.parent.name.endswith(".h5.d"):
            return None
        return real(final, fill, **kw)

    store._atomic_write = write


def main():
    cfg, out, *opts = sys.argv[1:]
    from ilcrun.cli import main as cli

    if "--no-iteration-files" in opts:
        opts.remove("--no-iteration-files")
        no_iteration_files()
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
