"""Where the piezo-stepper walking experiment's time goes (``aarnoudse2019-walking-10s``).

    python tests/benchmarks/stepper_parts.py [--rounds 7]

Prints, not pinned (as a user runs it), best and median of ``--rounds`` in-process runs
taken in turns so that a slow spell of the machine hits every variant alike:

* ``files``      - the run as it is;
* ``no files``   - no iteration file written (the index still is): the loop alone;
* ``bytes only`` - the commit thread writes only the arrays' bytes (one ``writev``, no
  HDF5, no interpreter lock): what the bytes cost the loop from another core;
* ``objects only`` - the commit thread makes only HDF5's datasets and attributes, no
  array bytes: what the object creation costs the loop.

The last two files are not run files; they exist only for the measurement. Then one
trial and one law update on a record seen before (steady state), and the first iteration
of each of the three drive records (what a new record adds).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

from ilcrun._blas import one_blas_thread  # noqa: E402

one_blas_thread()   # as the ilcrun command does
from ilcrun._memory import keep_freed_memory  # noqa: E402

keep_freed_memory()

CONFIG = ROOT / "configs" / "aarnoudse2019-walking-10s.yaml"


def commit_variants():
    """``{name: ImageWriter.write replacement or None}`` for the variants of the module notes."""
    from ilcrun import _h5image

    def bytes_only(self, path, plan):
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            stored = [a for d, ((_, a), kind) in enumerate(zip(plan.datasets, plan.compact_pattern()))
                      if kind is None and d not in plan.external and a.nbytes]     # what the file holds
            _h5image._writev_all(fd, [memoryview(a).cast("B") for a in stored])
        finally:
            os.close(fd)

    def objects_only(self, path, plan):
        import h5py

        with h5py.File(path, "w", libver="earliest") as f:
            plan.fill(f, compact=True, deferred=[])     # the large arrays' bytes are never written

    return {"files": None, "no files": "none", "bytes only": bytes_only, "objects only": objects_only}


def run_variants(rounds: int):
    from recording_probe import no_iteration_files

    from ilcrun import _h5image, load_config, run_experiment, store

    cfg = load_config(CONFIG)
    variants = commit_variants()
    walls = {k: [] for k in variants}
    real_write, real_atomic = _h5image.ImageWriter.write, store._atomic_write
    with tempfile.TemporaryDirectory(dir=ROOT) as d:
        run_experiment(load_config(CONFIG, ["iterations=1"]), Path(d) / "warm.h5")
        for _ in range(rounds):
            for name, how in variants.items():
                try:
                    if how == "none":
                        no_iteration_files()
                    elif how is not None:
                        _h5image.ImageWriter.write = how
                    t0 = time.perf_counter()
                    run_experiment(cfg, Path(d) / "r.h5", force=True)
                    walls[name].append(time.perf_counter() - t0)
                finally:
                    _h5image.ImageWriter.write, store._atomic_write = real_write, real_atomic
    return walls


def steady_and_new_records(repeats: int = 15):
    """Times of one trial and one update on a record seen before, and of the first iteration
    (task, trial, error, metrics, update) on each of the run's three records."""
    from ilcrun import load_config
    from ilcrun.controllers import Record, make_law
    from ilcrun.drivers import open_driver
    from ilcrun.drivers.profile import load_profile
    from ilcrun.runner import make_schedule, rng_for

    cfg = load_config(CONFIG)
    profile = load_profile(cfg["_rig_path"])[0]

    def best(fn):
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    rig = open_driver(profile)
    sched = make_schedule(cfg, rig)
    law = make_law(cfg["controller"], rig)
    task, nxt = sched.task(4), sched.task(5)
    state = law.start(task)
    ff = law.channel_feedforward(state)
    trial = rig.run_task(task, state["u_ff"], rng=rng_for(cfg["seed"], 4), channels_ff=ff)
    e = sched.error(task, trial.y)
    rec = Record(u=trial.u, u_ff=state["u_ff"], y=trial.y, e=e, channels=trial.channels)
    t_trial = best(lambda: rig.run_task(task, state["u_ff"], rng=rng_for(cfg["seed"], 4), channels_ff=ff))
    t_update = best(lambda: law.update(state, task, rec, nxt))

    def first_iterations():
        rig2 = open_driver(profile)
        sch = make_schedule(cfg, rig2)
        law2 = make_law(cfg["controller"], rig2)
        for i in (0, 2, 4):       # the first iteration of each drive record
            tk = sch.task(i)
            st = law2.start(tk)
            tr = rig2.run_task(tk, st["u_ff"], rng=rng_for(cfg["seed"], i), channels_ff=law2.channel_feedforward(st))
            err = sch.error(tk, tr.y)
            rig2.extra_metrics(tk, tr, err)
            law2.update(st, tk, Record(u=tr.u, u_ff=st["u_ff"], y=tr.y, e=err, channels=tr.channels), sch.task(i + 1))

    return t_trial, t_update, best(first_iterations) if repeats else None, task.extras["alpha"].size


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    walls = run_variants(args.rounds)
    from ilcrun import load_config

    cfg = load_config(CONFIG)
    sim_s = (cfg["iterations"] + 1) * cfg["drive"]["duration_s"]
    print(f"{CONFIG.stem}, not pinned, {args.rounds} rounds taken in turns (best / median):")
    for name, w in walls.items():
        print(f"  {name:13s} {1e3 * min(w):6.1f} / {1e3 * statistics.median(w):6.1f} ms  "
              f"({sim_s / min(w):,.0f}x real time at best)")
    t_trial, t_update, t_first, n = steady_and_new_records()
    print(f"steady state, {n} samples: trial {1e3 * t_trial:.2f} ms, law update {1e3 * t_update:.2f} ms")
    print(f"first iterations of the three drive records: {1e3 * t_first:.1f} ms "
          f"(against {3e3 * (t_trial + t_update):.1f} ms for three steady ones)")


if __name__ == "__main__":
    main()
