"""One norm-optimal ILC update: unconstrained at N = 1e6, constrained at N = 1e5.

    python benchmarks/bench_norm_optimal.py            # print the figures
    python benchmarks/bench_norm_optimal.py --quick    # one repeat each (a smoke run)

* unconstrained: :func:`ilcrun.controllers.norm_optimal.norm_optimal_step` at N = 1e6 on the
  Feng 2017 axis (``S P`` of eq. 28 under the C_fb of eq. 29, a state of order 8) and on a
  random stable model of order 7 (target: under 1 s each);
* constrained: :func:`~ilcrun.controllers.norm_optimal.constrained_step` at N = 1e5 on the Lee
  2008 plant (order 3, plus the state ADMM's slew row adds), a 10 Hz sine whose free update
  leaves command bounds (10 % of its samples below, 10 % above) and slew bounds (20 % of
  its steps) active, cold and warm-started from the same problem (target: under 5 s).

Wall time (best of a few) and CPU time of this process; numba's kernels loaded from the cache
first. BLAS runs one thread (threadpoolctl). Other load on the machine slows every row.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402


def timed(fn, repeat):
    """(best wall s, best CPU s, last result) over ``repeat`` calls."""
    wall = cpu = math.inf
    out = None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = min(wall, time.perf_counter() - w0), min(cpu, time.process_time() - c0)
    return wall, cpu, out


def feng_model():
    import yaml

    from ilcrun.controllers.norm_optimal import process_model

    prof = yaml.safe_load((ROOT / "drivers" / "feng2017-p561-pci6289.yaml").read_text())
    return process_model(prof["model"], prof["model"]["feedback"], prof["fs_hz"])


def random_model(n=7, seed=7):
    from ilcrun.controllers.norm_optimal import realise

    rng = np.random.default_rng(seed)
    poles = list(rng.uniform(0.5, 0.98, 3) * np.exp(1j * rng.uniform(0.05, 2.5, 3)))
    poles = poles + [np.conj(p) for p in poles] + [0.9]
    return realise(np.r_[0.0, rng.normal(size=n)], np.real(np.poly(poles[:n])), 10000.0)


def main(argv=None):
    from ilcrun.controllers.norm_optimal import constrained_step, norm_optimal_step, process_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else 3
    rows = []
    N = 10 ** 6
    rng = np.random.default_rng(0)
    e, u = rng.standard_normal(N), np.zeros(N)
    for label, model in (("Feng 2017 axis S P, n = 8", feng_model()), ("random stable, n = 7", random_model())):
        norm_optimal_step(model, e[:100], u[:100])                          # the kernels from the cache
        wall, cpu, _ = timed(lambda: norm_optimal_step(model, e, u, q=1.0, r=1e-3), repeat)
        rows.append((f"unconstrained, N = 1e6, {label}", wall, cpu, 1.0, ""))

    N = 10 ** 5
    lee = process_model({"b": [0.0, -0.0823, -0.0068, 0.0564], "a": [1.0, -0.873]}, None, 1000.0)
    t = np.arange(N) / 1000.0
    e, u = 0.8 * np.sin(2 * np.pi * 10 * t) - 0.2, np.zeros(N)
    free = norm_optimal_step(lee, e, u, r=1e-4)
    lo, hi = np.quantile(free, [0.1, 0.9])
    step = float(np.quantile(np.abs(np.diff(free, prepend=0.0)), 0.8))
    constrained_step(lee, e[:200], u[:200], r=1e-4, command_v=(0, 0.1), slew_v_per_sample=0.01)
    cases = (("command", dict(command_v=(lo, hi))), ("slew", dict(slew_v_per_sample=step)),
             ("command + slew", dict(command_v=(lo, hi), slew_v_per_sample=step)))
    for label, kw in cases:
        wall, cpu, (x, info) = timed(lambda: constrained_step(lee, e, u, r=1e-4, **kw), repeat)
        note = (f"{info['status']}, {info['iterations']} ADMM iterations, {info['at_command_bound']} samples at "
                f"the command bound, {info['at_slew_bound']} at the slew bound")
        rows.append((f"constrained ({label}), N = 1e5, Lee 2008 plant, cold", wall, cpu, 5.0, note))
        warm = info["warm"]
        wall, cpu, (x, info) = timed(lambda: constrained_step(lee, e, u, r=1e-4, warm=warm, **kw), repeat)
        rows.append((f"constrained ({label}), N = 1e5, warm start", wall, cpu, 5.0,
                     f"{info['status']}, {info['iterations']} ADMM iterations"))
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'update':62s} {'wall':>9s} {'cpu':>9s} {'target':>8s}  ok   notes")
    for label, wall, cpu, target, note in rows:
        print(f"{label:62s} {wall:8.3f}s {cpu:8.3f}s {target:7.1f}s  {'yes' if wall <= target else 'NO ':4s} {note}")
    return rows


if __name__ == "__main__":
    with threadpool_limits(1):
        main()
