"""Benchmark: a 16-point sweep with --jobs 1 and --jobs 2, whole-process wall times side by side.

Not collected by pytest (no test_ prefix). Run from the repository root:

    python benchmarks/bench_sweep.py [--repeat 2] [--methods default,forkserver,spawn,fork]

Each measurement is a fresh ``python -m ilcrun sweep SPEC --jobs N --out NEW_DIR -q`` process,
so interpreter start-up, imports, worker start-up and the summary are all counted. The
runs alternate (jobs 1, jobs 2 per start method, ...) so drifts of the machine hit both;
besides the ratio of the medians, each --jobs 2 run is compared with the --jobs 1 run
just before it ("run by run").

"cpu" is the CPU time of the processes the sweep reaps (RUSAGE_CHILDREN): with the
forkserver start method the workers are children of the fork server, which is not
reaped, so their CPU time is missing there. Other load on the machine (the load
average is printed before each run) takes cores away from --jobs 2 and lowers the ratio;
on a virtual machine, so does the host ("steal": the share of CPU time the hypervisor
gave to others during the run). A first, uncounted run fills the kernel cache.
Before and after each sweep's runs, the machine's parallel capacity is measured: how
much faster two processes of a fixed Python loop finish at once than one after the
other (2.00x on two free cores; less where the host shares them), the ceiling of the
--jobs 2 speed-up beside it. So is the "point capacity": the same with two one-point sweeps
of the spec's first point (the sweep's own work, with no pool and no queue between points).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Two 16-point sweeps: tiny points (Lee 2008, 51 x 500 samples, ~0.07 s each: fixed costs
# such as interpreter start-up and loading the compiled kernel weigh) and points of more
# cost (Feng 2017 projection ILC, 31 x 500 samples, ~0.15 s each), plus, for scale, the Lee
# sweep with 20x longer trajectories.
SPECS = {
    "lee": """\
name: bench16-lee
description: 16 points, SCILC + BSN on the simulated Lee 2008 rig
base: {root}/configs/lee2008-scilc-bsn.yaml
grid:
  controller.filter.half_width: [3, 4, 5, 6]
seeds: [0, 1, 2, 3]
""",
    "feng": """\
name: bench16-feng
description: 16 points, projection ILC (C3) on the simulated Feng 2017 rig
base: {root}/configs/feng2017-c3.yaml
grid:
  controller.q_cutoff_hz: [100, 120, 140, 160]
seeds: [0, 1, 2, 3]
""",
    # For scale, not the 16-point benchmark itself: the Lee sweep with 20x longer trajectories
    # (51 x 10 000 samples per point), where the fixed costs of a process weigh less.
    "lee-long": """\
name: bench16-lee-long
description: 16 points, SCILC + BSN on the simulated Lee 2008 rig, 100-cycle trajectories
base: {root}/configs/lee2008-scilc-bsn.yaml
set:
  trajectory.cycles: 100
grid:
  controller.filter.half_width: [3, 4, 5, 6]
seeds: [0, 1, 2, 3]
""",
    # Also for scale: the paper's C4 experiment (wavelet LTV Q-filter projection ILC, the
    # costliest law, ~0.3 s per point), omega_h over four values.
    "feng-c4": """\
name: bench16-feng-c4
description: 16 points, wavelet LTV Q-filter projection ILC (C4) on the simulated Feng 2017 rig
base: {root}/configs/feng2017-c4.yaml
grid:
  controller.omega_h_hz: [220, 240, 250, 260]
seeds: [0, 1, 2, 3]
""",
}


def _cpu_ticks() -> tuple[int, int]:
    """(steal, total) CPU ticks of the machine so far, from /proc/stat (zeros elsewhere).

    Steal is time the hypervisor gave this virtual machine's CPUs to others: a run
    with a few per cent of it was slowed by the host, not by ilcrun.
    """
    try:
        with open("/proc/stat") as fh:
            f = [int(x) for x in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (f[7] if len(f) > 7 else 0), sum(f[:8])


def _loop_time() -> float:
    """Seconds of a fixed pure-Python loop (fastest of 3): the machine's speed at the moment.

    Printed before and after the sweeps, so runs on one machine at different times can be
    told apart by the host's load as well as by ilcrun's code.
    """
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        s = 0
        for i in range(2_000_000):
            s += i
        best = min(best, time.perf_counter() - t0)
    return best


_LOOP = "s = 0\nfor i in range(3_000_000):\n    s += i\n"


def _parallel_capacity(rounds: int = 7) -> float:
    """How much two cores give here: 2 x (one loop process alone) / (two at once), median of rounds.

    2.00 on two free cores. A virtual machine whose host also runs other guests gives
    less, and varies: it is the ceiling of any --jobs 2 speed-up measured beside it.
    """
    def wall(n):
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-S", "-c", _LOOP]) for _ in range(n)]
        for p in procs:
            p.wait()
        return time.perf_counter() - t0

    return statistics.median(2 * wall(1) / wall(2) for _ in range(rounds))


def _point_capacity(spec: Path, tmp: Path, rounds: int = 7) -> float:
    """The same as :func:`_parallel_capacity` for the sweep's own work: 2 x (a one-point sweep
    of the spec's first point alone) / (two of them at once), median of rounds.

    No pool, no queue, no summary of many points between them: what two processes of
    exactly this work get from this machine's two cores, the ceiling of the sweep's ratio.
    """
    one = spec.with_name(spec.stem + "-one-point.yaml")
    one.write_text(re.sub(r"\[([^,\]]+)(,[^\]]*)?\]", r"[\1]", spec.read_text()))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    k = [0]

    def wall(n):
        t0 = time.perf_counter()
        procs = []
        for _ in range(n):
            k[0] += 1
            procs.append(subprocess.Popen([sys.executable, "-m", "ilcrun", "sweep", str(one), "--jobs", "1", "--out",
                                           str(tmp / f"one{k[0]}"), "-q"], cwd=ROOT, env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for p in procs:
            if p.wait() != 0:
                sys.exit(f"one-point sweep {one} failed")
        return time.perf_counter() - t0

    return statistics.median(2 * wall(1) / wall(2) for _ in range(rounds))


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(spec: Path, out: Path, jobs: int, method: str | None) -> tuple[float, float, float]:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("ILCRUN_SWEEP_START_METHOD", None)
    if method and method != "default":
        env["ILCRUN_SWEEP_START_METHOD"] = method
    c0 = _children_cpu()
    s0 = _cpu_ticks()
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "ilcrun", "sweep", str(spec), "--jobs", str(jobs), "--out", str(out),
                        "-q"], cwd=ROOT, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    s1 = _cpu_ticks()
    steal = (s1[0] - s0[0]) / max(1, s1[1] - s0[1])
    if r.returncode != 0:
        sys.exit(f"sweep failed (exit {r.returncode}): {r.stderr.strip()}")
    return dt, _children_cpu() - c0, steal


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--methods", default="default",
                    help="start methods of the worker processes for --jobs 2 (default: the sweep's own choice)")
    ap.add_argument("--tmp", default=None, help="folder for the runs (e.g. /dev/shm to leave out disk flushes)")
    ap.add_argument("--sweeps", default="lee,feng,lee-long", help="which 16-point sweeps: lee, feng, lee-long, feng-c4")
    args = ap.parse_args()
    print(f"machine speed: a fixed Python loop takes {_loop_time():.3f} s")
    for name in [x for x in args.sweeps.split(",") if x]:
        bench(name, args)
    print(f"machine speed: a fixed Python loop takes {_loop_time():.3f} s")


def bench(name, args):
    methods = [m for m in args.methods.split(",") if m]
    with tempfile.TemporaryDirectory(prefix="ilcrun-bench-", dir=args.tmp) as tmp:
        tmp = Path(tmp)
        spec = tmp / f"bench16-{name}.yaml"
        spec.write_text(SPECS[name].format(root=ROOT))
        print(f"{spec.stem}:")
        times: dict = {"jobs 1": []} | {f"jobs 2 ({m})": [] for m in methods}
        run(spec, tmp / "warm-up", 1, None)   # not counted: fills the kernel cache of a new install
        capacity = [_parallel_capacity()]
        point_capacity = [_point_capacity(spec, tmp)]
        k = 0
        for _ in range(args.repeat):
            for label in times:
                k += 1
                jobs = 1 if label == "jobs 1" else 2
                method = None if jobs == 1 else label.split("(")[1].rstrip(")")
                load = os.getloadavg()[0]
                dt, cpu, steal = run(spec, tmp / f"out{k}", jobs, method)
                times[label].append(dt)
                print(f"  {label:20s} wall {dt:6.2f} s  cpu {cpu:6.2f} s  (load average before: {load:.1f}, "
                      f"steal {100 * steal:.0f} %)", flush=True)
        capacity.append(_parallel_capacity())
        point_capacity.append(_point_capacity(spec, tmp))
        base = statistics.median(times["jobs 1"])
        print(f"\n{spec.stem}: 16 points, {os.cpu_count()} CPUs, runs in {tmp.parent}, load average {os.getloadavg()[0]:.1f}, "
              f"median of {args.repeat}:")
        for label, ts in times.items():
            med = statistics.median(ts)
            line = f"  {label:20s} {med:6.2f} s   speed-up {base / med:4.2f}x"
            if label != "jobs 1":
                # each --jobs 2 run against the --jobs 1 run just before it: a drift of the
                # machine between repeats moves both runs of a pair
                pairs = sorted(a / b for a, b in zip(times["jobs 1"], ts))
                line += (f"   run by run {statistics.median(pairs):4.2f}x (range {pairs[0]:4.2f}-{pairs[-1]:4.2f}, "
                         f"{sum(r >= 1.7 for r in pairs)} of {len(pairs)} at 1.7x or more)")
            print(line)
        print(f"  parallel capacity before / after: {capacity[0]:.2f}x / {capacity[1]:.2f}x "
              f"(two loop processes at once against one alone; 2.00x on two free cores)")
        print(f"  point capacity before / after: {point_capacity[0]:.2f}x / {point_capacity[1]:.2f}x "
              f"(two one-point sweeps of the first point at once against one alone)")


if __name__ == "__main__":
    main()
