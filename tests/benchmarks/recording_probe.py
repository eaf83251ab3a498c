"""Run one experiment through the CLI and print the seconds spent recording (JSON, last line of stdout).

Used by ``run.py`` to measure recording against the wall time of a whole process:

    python tests/benchmarks/recording_probe.py CONFIG OUT [ilcrun experiment options ...]
"""

import json
import sys
import time

T0 = time.perf_counter()


def main():
    cfg, out, *opts = sys.argv[1:]
    from ilcrun import store
    from ilcrun.cli import main as cli

    acc = {"rec": 0.0}
    for meth in ("write_iteration", "write_index"):
        orig = getattr(store.RunWriter, meth)

        def timed(self, *a, _orig=orig, **k):
            t0 = time.perf_counter()
            try:
                return _orig(self, *a, **k)
            finally:
                acc["rec"] += time.perf_counter() - t0

        setattr(store.RunWriter, meth, timed)
    try:
        cli(["experiment", cfg, "--out", out, "--force", "-q", *opts])
    except SystemExit as exc:
        if exc.code not in (0, 1, None):
            raise
    # the last line of stdout
    print(json.dumps({"rec": acc["rec"], "in_process": time.perf_counter() - T0}))


if __name__ == "__main__":
    main()
