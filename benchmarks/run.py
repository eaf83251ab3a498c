"""Measure the speed figures ilcrun promises, with numba's cache warm, and print them as a table.

    python benchmarks/run.py                          # print the table
    python benchmarks/run.py --markdown table.md      # and write it as markdown
    python benchmarks/run.py --docs                   # and put it into docs/performance.md
    python benchmarks/run.py --quick                  # fewer repeats (a smoke run)

Rows (see docs/performance.md for what each means):

* closed-loop trial on the Feng 2017 rig, samples per second (at least 10 MS/s);
* every learning-law update at N = 1e6 samples (within 1 s each);
* ``ilcrun experiment lee2008-scilc-bsn``, the whole process (within 1 s);
* the piezo-stepper walking run (``configs/aarnoudse2019-walking-10s.yaml``) in simulated
  seconds per wall second, in process (at least 100x) and as a whole ``ilcrun experiment``
  process (at least 50x);
* the highest hardware-timed single-point rate the nidaqmx driver's loop keeps up with,
  against the card double in real time (``benchmarks/bench_single_point.py``; at least
  Lee 2008's 1 kS/s);
* the first run after install, numba's cache empty (``NUMBA_CACHE_DIR`` an empty folder),
  a whole ``ilcrun experiment lee2008-scilc-bsn`` process (within 10 s).

In-process figures are the fastest of a few runs, whole processes the median. BLAS runs
one thread in this process (threadpoolctl), so its figures do not depend on how many cores the BLAS
library would take. Nothing is pinned to a core; other load on the machine slows every
row, so the load average is printed with the table.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "benchmarks")]

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

N_UPDATE = 10 ** 6


def best_time(fn, repeat):
    """Lowest wall time of one call of ``fn`` over ``repeat`` calls (seconds)."""
    out = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def env_with_tree(**extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), **extra)
    return {k: v for k, v in env.items() if v is not None}


def process_time(args, env, cwd):
    """Wall time of a whole ``python -m ilcrun ARGS`` process (exit 0 or 1: a run that finished)."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "ilcrun", *args], capture_output=True, text=True, env=env, cwd=cwd)
    dt = time.perf_counter() - t0
    if r.returncode not in (0, 1):
        raise RuntimeError(f"ilcrun {' '.join(args)} failed: {r.stderr.strip()[-300:]}")
    return dt


# -- (a) closed-loop trial -----------------------------------------------------------------------
def closed_loop_rate(repeat):
    """Samples per second of one closed-loop trial of 1e6 samples on the Feng 2017 rig under its
    feedback law (eq. 29)."""
    from ilcrun.drivers import kernel as K
    from ilcrun.drivers.profile import load_profile

    prof, _ = load_profile(ROOT / "drivers" / "feng2017-p561-pci6289.yaml")
    chain = K.Chain.from_profile(prof)
    cb, ca = prof["feedback"]["b"], prof["feedback"]["a"]
    n = 10 ** 6
    t = np.arange(n) / prof["fs_hz"]
    u_ff = 0.25 * (chain.cmd_hi - chain.cmd_lo) * np.sin(2 * np.pi * 10.0 * t)
    r = chain.sensor_offset + 0.15 * (chain.adc_hi - chain.adc_lo) * np.sin(2 * np.pi * 10.0 * t)
    noise = chain.noise_rms * np.random.default_rng(0).standard_normal(n)
    K.closed_loop(chain, u_ff[:16], r[:16], noise[:16], cb, ca)   # load the kernel from the cache
    return n / best_time(lambda: K.closed_loop(chain, u_ff, r, noise, cb, ca), repeat)


# -- (b) law updates -----------------------------------------------------------------------------
def _fill(node, fs, overrides):
    """A valid config for a schema node: defaults, overrides, and plain values for required keys."""
    from ilcrun.config.schema import REQUIRED, Field, Section, Tagged

    if isinstance(node, Tagged):
        return None
    out = {}
    for k, sub in node.fields.items():
        if k in overrides:
            out[k] = overrides[k]
        elif isinstance(sub, Tagged):
            v = sub.default if sub.default is not REQUIRED else None
            if v is None:
                tag, sec = next(iter(sub.variants.items()))
                v = {sub.tag: tag, **_fill(sec, fs, {})}
            out[k] = v
        elif isinstance(sub, Section):
            out[k] = _fill(sub, fs, {})
        elif isinstance(sub, Field) and sub.default is REQUIRED:
            out[k] = _required_value(k, sub, fs)
    return out


def _required_value(key, f, fs):
    if f.choices:
        return f.choices[0]
    if f.type == "int":
        return int(max(f.min or 1, 1))
    if f.type in ("float", "float_or_str"):
        if key.endswith("_hz"):
            return 0.1 * fs
        if "gain" in key:
            return -5.0
        lo = f.min if f.min is not None else 0.0
        return 0.5 * (lo + f.max) if f.max is not None else lo + 0.5
    if f.type == "bool":
        return False
    if f.type == "floats":
        return [0.5] * (f.length or 1)
    return "x"


def law_variants(fs):
    """(label, controller config) for every registered law (built-in or plugged in) and, where it has one, every filter kind."""
    from ilcrun.config.schema import Tagged
    from ilcrun.controllers import available_laws, law_class

    out = []
    for name in available_laws():
        sec = law_class(name).CONFIG
        flt = sec.fields.get("filter")
        if isinstance(flt, Tagged):
            for kind, fsec in flt.variants.items():
                out.append((f"{name} + {kind}", {"law": name, **_fill(sec, fs, {"filter": {flt.tag: kind,
                                                                                            **_fill(fsec, fs, {})}})}))
        else:
            out.append((name, {"law": name, **_fill(sec, fs, {})}))
    return out


def law_updates(repeat):
    """``[(label, seconds or None, note)]``: one ``law.update`` at N = 1e6 samples per law."""
    from ilcrun.config.experiment import controller_schema
    from ilcrun.config.schema import Context
    from ilcrun.controllers import Record, Task, make_law
    from ilcrun.drivers.profile import builtin_profiles, load_profile
    from ilcrun.runner import make_problem

    profiles = [load_profile(p)[0] for p in builtin_profiles().values()]
    profiles = [p for p in profiles if p["driver"] == "sim"]
    schema = controller_schema()
    rows = []
    for label, cfg in law_variants(profiles[0]["fs_hz"]):
        if cfg["law"] == "excitation":
            continue            # not a learning law: the identification input, no update
        if cfg["law"].startswith("alpha_"):
            rows.append((label, _alpha_update(cfg["law"], repeat), "piezo-stepper walking, 1 Hz"))
            continue
        law, note = None, ""
        for prof in profiles:   # the first rig the law accepts (model-based laws need a model)
            info = make_problem(prof).info
            fs = info.fs_hz
            t = np.arange(N_UPDATE) / fs
            r_um = 10.0 + 10.0 * np.sin(2 * np.pi * 10.0 * t)
            task = Task(iteration=0, t_s=t, r=info.um_to_sensor(r_um), r_um=r_um, fs_hz=fs)
            try:
                law = make_law(schema.validate(cfg, ("controller",), Context(source="<bench>")),
                               make_problem(prof, [task]))
                note = f"rig {prof['name']}"
                break
            except Exception as exc:
                note = f"not built: {type(exc).__name__}: {exc}"[:100]
        if law is None:
            rows.append((label, None, note))
            continue
        r = task.r
        state = law.start(task)
        u_ff = np.asarray(state["u_ff"], float)
        y = r + 0.01 * np.sin(2 * np.pi * 30.0 * t) + 1e-3 * np.random.default_rng(1).standard_normal(N_UPDATE)
        rec = Record(u=u_ff + 0.1, u_ff=u_ff, y=y, e=r - y)
        law.update(state, task, rec, task)      # warm-up (kernels from the cache, caches)
        rows.append((label, best_time(lambda: law.update(state, task, rec, task), repeat), note))
    return rows


def _alpha_update(law_name, repeat):
    """A commutation-angle law needs a real task (an angle per sample): one walking trial of the
    piezo-stepper of N samples (its ready config's first drive frequency, 1 Hz), as the runner
    runs it, then the time of ``law.update`` on it."""
    from ilcrun import load_config
    from ilcrun.controllers import Record
    from ilcrun.drivers import make_driver
    from ilcrun.drivers.limits import limited
    from ilcrun.drivers.profile import load_profile
    from ilcrun.runner import prepare

    base = ROOT / "configs" / ("aarnoudse2019-walking-basis.yaml" if law_name == "alpha_basis"
                               else "aarnoudse2019-walking-grid.yaml")
    cfg = load_config(base, [f"drive.duration_s={N_UPDATE / 1e4:g}"])     # the config's first drive frequency
    profile, _ = load_profile(cfg["_rig_path"])
    prep = prepare(cfg, profile)
    law, task = prep.law, prep.tasks.task(0)
    state = law.start(task)
    u_ff = np.asarray(state["u_ff"], float)
    with limited(make_driver(profile, seed=cfg["seed"])) as driver:
        trial = driver.trial(u_ff, task, feedback=prep.feedback, channels=law.channel_feedforward(state) or None)
    rec = Record(u=trial.u, u_ff=u_ff, y=trial.y, e=prep.tasks.error(task, trial.y), channels=trial.channels)
    law.update(state, task, rec, task)
    return best_time(lambda: law.update(state, task, rec, task), repeat)


# -- (c), (e) whole processes --------------------------------------------------------------------
def lee_process(runs, cold=False):
    """Median wall time of ``ilcrun experiment lee2008-scilc-bsn`` processes, with numba's cache
    warm or (``cold``) each in an empty ``NUMBA_CACHE_DIR``."""
    with tempfile.TemporaryDirectory() as d:
        args = ["experiment", "lee2008-scilc-bsn", "--out", str(Path(d) / "lee.h5"), "--force", "-q"]
        if not cold:
            process_time(args, env_with_tree(), d)             # fills the cache if it is not yet
            return statistics.median(process_time(args, env_with_tree(), d) for _ in range(runs))
        return statistics.median(process_time(args, env_with_tree(NUMBA_CACHE_DIR=str(Path(d) / f"numba{k}")), d)
                                 for k in range(runs))


# -- (d) the stepper walking run -----------------------------------------------------------------
def stepper_walking(runs):
    """(simulated s / wall s in process, the same for whole ``ilcrun experiment`` processes)."""
    from ilcrun import load_config, run_experiment
    from ilcrun.reader import open_run

    path = ROOT / "configs" / "aarnoudse2019-walking-10s.yaml"
    cfg = load_config(path)
    with tempfile.TemporaryDirectory() as d:
        run_experiment(load_config(path, ["iterations=1"]), Path(d) / "warm.h5")
        wall = min(_timed(lambda k=k: run_experiment(cfg, Path(d) / f"r{k}.h5")) for k in range(runs))
        run = open_run(Path(d) / "r0.h5")
        sim_s = sum(it.e.size for it in run.iterations) / float(run.attrs["fs_hz"])
        args = ["experiment", str(path), "--out", str(Path(d) / "p.h5"), "--force", "-q"]
        proc = statistics.median(process_time(args, env_with_tree(), d) for _ in range(runs))
    return sim_s / wall, sim_s / proc


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


# -- the table -----------------------------------------------------------------------------------
def fmt_s(x):
    return "-" if x is None else (f"{x * 1e3:.0f} ms" if x < 1 else f"{x:.2f} s")


def measure(quick: bool):
    repeat, runs = (2, 2) if quick else (5, 5)
    rows = []   # (figure, measured text, target text, met)
    rate = closed_loop_rate(repeat)
    rows.append(("closed-loop trial, Feng 2017 rig (1e6 samples)", f"{rate / 1e6:.1f} MS/s", ">= 10 MS/s",
                 rate >= 10e6))
    for label, t, note in law_updates(2 if quick else 3):
        rows.append((f"law update N = 1e6: {label} ({note})", fmt_s(t), "<= 1 s", t is not None and t <= 1.0))
    t = lee_process(runs)
    rows.append(("`ilcrun experiment lee2008-scilc-bsn`, whole process", fmt_s(t), "<= 1 s", t <= 1.0))
    in_proc, proc = stepper_walking(2 if quick else 3)
    rows.append(("stepper walking run (aarnoudse2019-walking-10s), in process", f"{in_proc:.0f}x real time",
                 ">= 100x", in_proc >= 100))
    rows.append(("stepper walking run, whole `ilcrun experiment` process", f"{proc:.0f}x real time", ">= 50x",
                 proc >= 50))
    from bench_single_point import highest_rate

    sp = highest_rate(*((0.3, 1) if quick else (1.0, 3)))
    rows.append(("nidaqmx single-point loop (SCILC K = -5, card double in real time), highest rate kept up with",
                 f"{sp / 1e3:.1f} kS/s", ">= 1 kS/s", sp >= 1000.0))
    t = lee_process(2 if quick else 3, cold=True)
    rows.append(("first run after install (empty numba cache): lee2008-scilc-bsn, whole process", fmt_s(t),
                 "<= 10 s", t <= 10.0))
    return rows


def machine():
    import numba
    import scipy

    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}, numba {numba.__version__}")


def markdown(rows, head):
    lines = [head, "", "| figure | measured | target | met |", "|---|---|---|---|"]
    lines += [f"| {f} | {m} | {t} | {'yes' if ok else 'no'} |" for f, m, t, ok in rows]
    return "\n".join(lines) + "\n"


DOCS = ROOT / "docs" / "performance.md"
BEGIN, END = "<!-- benchmark table: written by python benchmarks/run.py --docs -->", "<!-- end of benchmark table -->"


def write_into_docs(text):
    """Replace the part of docs/performance.md between the two markers by ``text``."""
    page = DOCS.read_text()
    head, found, rest = page.partition(BEGIN)
    _, found_end, tail = rest.partition(END)
    if not (found and found_end):
        raise SystemExit(f"{DOCS}: the markers of the benchmark table are missing")
    DOCS.write_text(f"{head}{BEGIN}\n{text}{END}{tail}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--markdown", metavar="FILE", help="also write the table as markdown to FILE")
    ap.add_argument("--docs", action="store_true", help="also replace the table in docs/performance.md")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    with threadpool_limits(1, user_api="blas"):
        rows = measure(args.quick)
    head = (f"Measured with `python benchmarks/run.py` on {machine()}; "
            f"load average {load0:.1f} at start, {os.getloadavg()[0]:.1f} at end.")
    text = markdown(rows, head)
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    if args.docs:
        write_into_docs(text)
    return 0 if all(ok for *_, ok in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
