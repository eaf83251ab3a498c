"""The highest hardware-timed single-point rate the nidaqmx driver's Python loop keeps up with.

    python benchmarks/bench_single_point.py            # search and print the rate
    python benchmarks/bench_single_point.py --quick    # shorter trials (a smoke run)

Against the card double of the test suite (tests/nidaqmx_double.py) in real time: the
double's sample clock ticks on the wall clock, each read waits for its tick, and a read
that arrives after the next tick is late (DAQmx warning 209800), which fails the trial
as on a card. The loop per sample is the driver's own: nidaqmx's reader and writer, the
feedback law C(z) (Lee 2008's K = -5, through scipy.signal.lfilter), the limit check,
plus the double's chain step (on a card the DAQmx call instead). A rate counts as kept
up with when ``trials`` trials of ``seconds`` each run without one late sample; the
search doubles the rate until a trial fails, then bisects.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import numpy as np  # noqa: E402


def keeps_up(fs: float, seconds: float, trials: int, *, realtime: bool = True) -> bool:
    """Whether ``trials`` single-point trials at ``fs`` run without a late sample (``realtime``
    False: the double's clock never waits nor reports lateness, for :func:`loop_cost_us`)."""
    import nidaqmx.utils
    from nidaqmx_double import CardDouble

    from ilcrun.drivers import FeedbackLaw, Task
    from ilcrun.drivers.daqmx import NiDaqmx
    from ilcrun.drivers.limits import limited
    from ilcrun.drivers.profile import load_profile
    from ilcrun.errors import DriverFault

    sim, _ = load_profile("lee2008-12bit")
    sim["fs_hz"] = fs
    hw, _ = load_profile("lee2008-12bit-daqmx-sp")
    hw["fs_hz"] = fs
    card = CardDouble(sim, realtime=realtime)
    original = nidaqmx.utils._select_interpreter
    nidaqmx.utils._select_interpreter = lambda grpc_options=None, interpreter=None: card
    n = max(int(fs * seconds), 10)
    t = np.arange(n) / fs
    r_um = 16.0 + 16.0 * np.sin(2 * np.pi * 10.0 * t)
    task = Task(0, t, -0.025 * r_um, r_um, fs)
    u = np.clip(r_um / 30.0, -1.0, 5.0)
    try:
        with limited(NiDaqmx(hw)) as rig:
            for _ in range(trials):
                try:
                    rig.trial(u, task, feedback=FeedbackLaw.proportional(-5.0))
                except DriverFault as exc:
                    if "209800" in str(exc):
                        return False
                    raise
    finally:
        nidaqmx.utils._select_interpreter = original
    return True


def highest_rate(seconds: float = 1.0, trials: int = 3, start: float = 1000.0) -> float:
    """The highest rate (Hz, within 5 %) at which every trial keeps up."""
    lo, hi = None, start
    while keeps_up(hi, seconds, trials):
        lo, hi = hi, 2 * hi
        if hi > 1e6:
            return lo
    if lo is None:
        lo = 0.0
    while hi - lo > 0.05 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if keeps_up(mid, seconds, trials) else (lo, mid)
    return lo


def loop_cost_us(n: int = 5000) -> float:
    """Mean wall time per sample of the loop when it never waits for the clock, in us (its
    ceiling is 1e6 / this rate; the scheduler's jitter decides how close a rate may come)."""
    t0 = time.perf_counter()
    keeps_up(1000.0, n / 1000.0, 1, realtime=False)
    return (time.perf_counter() - t0) / n * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter trials, one each")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rate = highest_rate(*((0.3, 1) if args.quick else (1.0, 3)))
    print(f"single-point loop keeps up to {rate:.0f} S/s (nidaqmx driver, Lee 2008 SCILC K = -5, card double; "
          f"searched in {time.perf_counter() - t0:.0f} s); loop cost {loop_cost_us():.0f} us per sample "
          f"without waiting")
    return rate


if __name__ == "__main__":
    main()
