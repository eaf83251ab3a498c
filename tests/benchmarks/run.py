"""ilcrun benchmarks: print a markdown report; ``--update-readme`` writes it into README.md.

    python tests/benchmarks/run.py                  # print the tables
    python tests/benchmarks/run.py --update-readme  # and replace README's <!-- bench:start/end --> block
    python tests/benchmarks/run.py --quick          # smaller records, fewer repeats (a smoke run)

Trials and updates run pinned to one core (``--core``, default 0). Whole-process
figures start fresh interpreters: "warm" with the numba cache in place, "cold" with
an empty ``NUMBA_CACHE_DIR`` (so they include compiling the kernel). Benchmarks
measure; the test suite asserts correctness and has no timed assertions.

Entries that depend on parts of ilcrun that may not exist yet (the Feng 2017 rig
profile, the piezo-stepper driver, the WVD/DWT analysis functions) use the real
thing when it is there and are marked pending or replaced by an equivalent otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from ilcrun._blas import one_blas_thread  # noqa: E402

one_blas_thread()  # as the ilcrun command does (before numpy loads its BLAS)
from ilcrun._memory import keep_freed_memory  # noqa: E402

keep_freed_memory()  # as the ilcrun command does for experiments and sweeps

import numpy as np  # noqa: E402

START, END = "<!-- bench:start -->", "<!-- bench:end -->"
# Feng 2017 eq. 28 (plant, 2.5 kHz) and eq. 29 (feedback law), in z^-1.
FENG_B = [0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417]
FENG_A = [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]
FENG_CB = [0.05239, -0.03764, -0.03892, 0.05112]
FENG_CA = [1.0, -2.355, 2.226, -0.871]


def best_time(fn, repeat=5, number=1):
    """Lowest wall time of ``number`` calls, over ``repeat`` rounds (seconds per call)."""
    out = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        out = min(out, (time.perf_counter() - t) / number)
    return out


def fmt_rate(x):
    return f"{x / 1e6:.3g} M" if x >= 1e6 else (f"{x / 1e3:.3g} k" if x >= 1e3 else f"{x:.3g} ")


def fmt_s(x):
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x * 1e3:.3g} ms" if x < 1 else f"{x:.3g} s"


def table(head, rows):
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


# -- rigs ----------------------------------------------------------------------------------------
@dataclasses.dataclass
class RigCase:
    name: str
    chain: object
    fs: float
    cb: list
    ca: list
    note: str


def rig_cases():
    from ilcrun.drivers.kernel import Chain
    from ilcrun.drivers.profile import builtin_profiles, load_profile

    cases = []
    profiles = dict(builtin_profiles())
    for name, path in profiles.items():
        prof, _ = load_profile(path)
        if prof["driver"] != "sim":
            continue
        chain = Chain.from_profile(prof)
        if name.startswith("feng2017"):
            cb, ca, note = FENG_CB, FENG_CA, "profile; C_fb eq. 29"
        elif name.startswith("lee2008"):
            cb, ca, note = [-5.0], [1.0], "profile; P feedback K = -5"
        else:
            cb, ca, note = [0.0], [1.0], "profile; P feedback K = 0"
        cases.append(RigCase(name, chain, float(prof["fs_hz"]), cb, ca, note))
    if not any(c.name.startswith("feng2017") for c in cases):
        chain = Chain(b=np.array(FENG_B), a=np.array(FENG_A), dac_bits=16, dac_lo=-10.0, dac_hi=10.0,
                      adc_bits=16, adc_lo=-10.0, adc_hi=10.0, amp_gain=1.0, amp_lo=-10.0, amp_hi=10.0,
                      sensor_gain=1.0, sensor_offset=0.0, noise_rms=1e-3, cmd_lo=-10.0, cmd_hi=10.0,
                      slew_step=np.inf, hyst=np.zeros(4))
        cases.append(RigCase("feng2017 chain", chain, 2500.0, FENG_CB, FENG_CA,
                             "eq. 28 P(z), eq. 29 C_fb, 16-bit (profile pending)"))
    lee = next((c for c in cases if c.name == "lee2008-12bit"), None)
    if lee is not None:
        hyst = dataclasses.replace(lee.chain, hyst=np.array([1.0, 0.3, 0.02, 0.005]))
        cases.append(RigCase("lee2008-12bit + Bouc-Wen", hyst, lee.fs, lee.cb, lee.ca,
                             "profile + Bouc-Wen (alpha 0.3, beta 0.02, gamma 0.005)"))
    return cases


def bench_trials(n, py_n, repeat):
    old = os.environ.get("ILCRUN_JIT")
    os.environ["ILCRUN_JIT"] = "always"  # rates of the compiled kernels (the Python loop is timed apart)
    try:
        return _bench_trials(n, py_n, repeat)
    finally:
        if old is None:
            os.environ.pop("ILCRUN_JIT", None)
        else:
            os.environ["ILCRUN_JIT"] = old


def _bench_trials(n, py_n, repeat):
    from scipy import signal

    from ilcrun.drivers import kernel as K

    rows = []
    for case in rig_cases():
        c = case.chain
        t = np.arange(n) / case.fs
        span = 0.25 * (c.cmd_hi - c.cmd_lo)
        u_ff = 0.5 * (c.cmd_hi + c.cmd_lo) + span * np.sin(2 * np.pi * 10.0 * t)
        r = c.sensor_offset + 0.3 * (c.adc_hi - c.adc_lo) * np.sin(2 * np.pi * 10.0 * t) * 0.5
        noise = c.noise_rms * np.random.default_rng(0).standard_normal(n)
        K.closed_loop(c, u_ff[:16], r[:16], noise[:16], case.cb, case.ca)  # compile / load from cache
        K.open_loop(c, u_ff[:16], noise[:16])
        t_cl = best_time(lambda: K.closed_loop(c, u_ff, r, noise, case.cb, case.ca), repeat)
        t_ol = best_time(lambda: K.open_loop(c, u_ff, noise), repeat)
        v = c.amp_gain * u_ff
        t_lf = best_time(lambda: signal.lfilter(c.b, c.a, v), repeat)
        # the same kernel as plain Python, on a shorter record
        cb = np.asarray(case.cb, float)
        ca = np.asarray(case.ca, float)
        m = max(cb.size, ca.size)
        cb, ca = np.pad(cb, (0, m - cb.size)), np.pad(ca, (0, m - ca.size))
        y, u = np.empty(py_n), np.empty(py_n)
        p = K.kernel_params(c)
        t_py = best_time(lambda: K.closed_loop_kernel(u_ff[:py_n], r[:py_n], noise[:py_n], c.b, c.a, cb, ca, p,
                                                      c.hyst, y, u), 1) / py_n * n
        order = f"{c.b.size - 1}/{m - 1}"
        rows.append({"rig": case.name, "note": case.note, "fs": case.fs, "orders": order, "n": n,
                     "cl": n / t_cl, "ol": n / t_ol, "lf": n / t_lf, "py": n / t_py,
                     "t_cl": t_cl, "t_lf": t_lf, "t_py": t_py})
    return rows


# -- learning-law updates ------------------------------------------------------------------------
def _fill(node, fs, overrides):
    """A valid config for a schema node: defaults, overrides, and plain values for required keys."""
    from ilcrun.config.schema import REQUIRED, Field, Section, Tagged

    if isinstance(node, Tagged):
        return None
    if isinstance(node, Section):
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
    return None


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
        hi = f.max if f.max is not None else lo + 1.0
        return 0.5 * (lo + hi) if f.max is not None else lo + 0.5
    if f.type == "bool":
        return False
    if f.type == "floats":
        return [0.5] * (f.length or 1)
    return "x"


def law_variants(fs):
    """(label, controller config) for every registered law and, if it has one, every filter kind."""
    from ilcrun.config.schema import Tagged
    from ilcrun.controllers import LAWS, law_class

    out = []
    for name in LAWS:
        try:
            sec = law_class(name).CONFIG
        except Exception as exc:  # a law that does not import is reported, not fatal
            out.append((name, None, f"import failed: {exc}"))
            continue
        flt = sec.fields.get("filter")
        if isinstance(flt, Tagged):
            for kind, fsec in flt.variants.items():
                fcfg = {flt.tag: kind, **_fill(fsec, fs, {})}
                cfg = {"law": name, **_fill(sec, fs, {"filter": fcfg})}
                out.append((f"{name} + {kind}", cfg, None))
        else:
            out.append((name, {"law": name, **_fill(sec, fs, {})}, None))
    return out


def _rig_for_laws():
    from ilcrun.drivers import open_driver
    from ilcrun.drivers.profile import builtin_profiles, load_profile

    rigs = []
    for name, path in builtin_profiles().items():
        prof, _ = load_profile(path)
        try:
            rigs.append(open_driver(prof))
        except Exception:
            pass
    return rigs


def bench_updates(sizes, repeat):
    from ilcrun.config.experiment import controller_schema
    from ilcrun.config.schema import Context
    from ilcrun.controllers import Record, Task, make_law

    rigs = _rig_for_laws()
    schema = controller_schema()
    rows = []
    for label, cfg, problem in law_variants(rigs[0].fs_hz if rigs else 1000.0):
        row = {"law": label, "times": {}, "note": problem or ""}
        if cfg is None:
            rows.append(row)
            continue
        if cfg["law"] == "excitation":
            row["note"] = "not a learning law: the identification excitation (no update)"
            rows.append(row)
            continue
        if cfg["law"].startswith("alpha_"):
            rows.append(_bench_alpha_update(cfg["law"], sizes, repeat))
            continue
        law = None
        for rig in rigs:  # the first rig the law accepts (model-based laws may need a given plant)
            try:
                resolved = schema.validate(cfg, ("controller",), Context(source="<bench>"))
                law = make_law(resolved, rig)
                break
            except Exception as exc:
                row["note"] = f"not built: {type(exc).__name__}: {exc}"[:120]
        if law is None:
            rows.append(row)
            continue
        row["note"] = f"rig {rig.profile['name']}"
        for n in sizes:
            fs = rig.fs_hz
            t = np.arange(n) / fs
            r_um = 10.0 + 10.0 * np.sin(2 * np.pi * 10.0 * t)
            r = rig.um_to_sensor(r_um)
            task = Task(iteration=0, t_s=t, r=r, r_um=r_um, fs_hz=fs)
            rng = np.random.default_rng(1)
            try:
                state = law.start(task)
                u_ff = np.asarray(state["u_ff"], float)
                y = r + 0.01 * np.sin(2 * np.pi * 30.0 * t) + 1e-3 * rng.standard_normal(n)
                rec = Record(u=u_ff + 0.1, u_ff=u_ff, y=y, e=r - y)
                law.update(state, task, rec, task)  # warm-up (compiles, caches)
                row["times"][n] = best_time(lambda: law.update(state, task, rec, task), repeat if n < 10 ** 6 else 3)
            except Exception as exc:
                row["note"] = f"failed at N = {n}: {type(exc).__name__}: {exc}"[:120]
                break
        rows.append(row)
    return rows


def _bench_alpha_update(law_name, sizes, repeat):
    """Commutation-angle laws need a real task (alpha per sample): one walking trial of the
    piezo-stepper of N samples, then the time of ``law.update`` on it."""
    from ilcrun import load_config
    from ilcrun.controllers import Record, make_law
    from ilcrun.drive import DriveSchedule
    from ilcrun.drivers import open_driver
    from ilcrun.drivers.profile import load_profile

    row = {"law": law_name, "times": {}, "note": "piezo-stepper, walking at 5 Hz"}
    base = ROOT / "configs" / ("aarnoudse2019-walking-basis.yaml" if law_name == "alpha_basis"
                               else "aarnoudse2019-walking-grid.yaml")
    for n in sizes:
        try:
            cfg = load_config(base, [f"drive.duration_s={n / 1e4}", "drive.mode=constant",
                                     "drive.frequency_hz=5.0"])
        except Exception:
            cfg = None
        if cfg is None:
            try:
                raw = __import__("yaml").safe_load(base.read_text())
                raw["drive"] = {"mode": "constant", "experiment": "walking", "frequency_hz": 5.0,
                                "duration_s": n / 1e4}
                from ilcrun.config import resolve

                cfg = resolve(raw, {}, str(base))
            except Exception as exc:
                row["note"] = f"failed at N = {n}: {type(exc).__name__}: {exc}"[:120]
                break
        rig = open_driver(load_profile(cfg["_rig_path"])[0])
        sched = DriveSchedule(cfg, rig)
        law = make_law(cfg["controller"], rig)
        task = sched.task(0)
        state = law.start(task)
        u_ff = np.asarray(state["u_ff"], float)
        trial = rig.run_task(task, u_ff, rng=np.random.default_rng(1), channels_ff=law.channel_feedforward(state))
        e = sched.error(task, trial.y)
        rec = Record(u=trial.u, u_ff=u_ff, y=trial.y, e=e, channels=trial.channels)
        law.update(state, task, rec, task)
        row["times"][n] = best_time(lambda: law.update(state, task, rec, task), repeat if n < 10 ** 6 else 3)
    return row


# -- recording share -----------------------------------------------------------------------------
def bench_recording(cases, runs):
    """Time in RunWriter.write_iteration + write_index against the wall time of the experiment:
    in process (warm, after two runs; the fastest of ``runs``) and of a whole ``ilcrun
    experiment`` process (median of ``runs``)."""
    from recording_probe import no_iteration_files, time_recording

    from ilcrun import load_config, run_experiment, store

    rows = []
    for label, cfg_name, sets, sync in cases:
        acc = {"rec": 0.0, "fsync": 0.0, "n_fsync": 0}
        real_fsync = os.fsync

        def fsync(fd):
            t0 = time.perf_counter()
            try:
                return real_fsync(fd)
            finally:
                acc["fsync"] += time.perf_counter() - t0
                acc["n_fsync"] += 1

        store.os.fsync = fsync
        restore = time_recording(acc)
        cfg_path = ROOT / "configs" / f"{cfg_name}.yaml"
        try:
            with tempfile.TemporaryDirectory(dir=ROOT) as d:
                cfg = load_config(cfg_path, sets)
                for k in range(2):  # warm-up: imports, numba and the kernel cache (after the Python budget)
                    run_experiment(cfg, Path(d) / f"warm{k}.h5", sync=sync)
                best = None
                for k in range(runs):   # the fastest of the runs (others were slowed by the machine)
                    acc.update(rec=0.0, fsync=0.0, n_fsync=0)
                    t0 = time.perf_counter()
                    res = run_experiment(cfg, Path(d) / "r.h5", sync=sync, force=True)
                    wall = time.perf_counter() - t0
                    if best is None or wall < best[0]:
                        best = (wall, dict(acc))
                wall, acc = best
                size = (Path(d) / "r.h5").stat().st_size + sum(
                    p.stat().st_size for p in (Path(d) / "r.h5.d").iterdir() if p.is_file())
                # The same runs with the iteration files not written (the index still is): what
                # recording costs the wall time, whatever thread writes the files.
                real_write = store._atomic_write
                no_iteration_files()
                try:
                    bare = float("inf")
                    for k in range(runs):
                        t0 = time.perf_counter()
                        run_experiment(cfg, Path(d) / "bare.h5", sync=sync, force=True)
                        bare = min(bare, time.perf_counter() - t0)
                finally:
                    store._atomic_write = real_write
        finally:
            store.os.fsync = real_fsync
            restore()
        (p_wall, p_rec), p_bare = _probe_processes(cfg_path, sets, sync, runs)
        # The same as a user runs it: not pinned, so the commit thread has a core of its own.
        (a_wall, _), a_bare = _probe_processes(cfg_path, sets, sync, runs, all_cores=True)
        rows.append({"case": label, "sync": sync, "iterations": res.iterations, "wall": wall, "rec": acc["rec"],
                     "share": acc["rec"] / wall, "bare": bare, "cost": max(0.0, 1 - bare / wall), "fsync": acc["fsync"], "n_fsync": acc["n_fsync"], "mb": size / 1e6,
                     "p_wall": p_wall, "p_rec": p_rec, "p_share": p_rec / p_wall, "p_bare": p_bare,
                     "p_cost": max(0.0, 1 - p_bare / p_wall),
                     "a_wall": a_wall, "a_bare": a_bare, "a_cost": max(0.0, 1 - a_bare / a_wall)})
    return rows


def _probe_processes(cfg_path, sets, sync, runs, all_cores=False):
    """Medians of ``runs`` whole ``recording_probe.py`` processes with and without iteration files,
    alternating: ``((wall, recording), wall without files)``. ``all_cores``: the processes may use
    every core (else they inherit this process's affinity, one core)."""
    procs, bare_procs = [], []
    every = range(os.cpu_count() or 1)
    unpin = (lambda: os.sched_setaffinity(0, every)) if all_cores and hasattr(os, "sched_setaffinity") else None
    with tempfile.TemporaryDirectory(dir=ROOT) as d:
        args = [sys.executable, str(ROOT / "tests" / "benchmarks" / "recording_probe.py"), str(cfg_path),
                str(Path(d) / "p.h5"), "--sync", sync] + [x for kv in sets for x in ("--set", kv)]
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        for _ in range(runs):     # alternating, so that drifts of the machine hit both
            for without_files in (False, True):
                t0 = time.perf_counter()
                r = subprocess.run(args + (["--no-iteration-files"] if without_files else []),
                                   capture_output=True, text=True, env=env, cwd=ROOT, preexec_fn=unpin)
                dt = time.perf_counter() - t0
                if r.returncode not in (0, 1):
                    raise RuntimeError(f"recording probe failed: {r.stderr.strip()[-300:]}")
                if without_files:
                    bare_procs.append(dt)
                else:
                    procs.append((dt, json.loads(r.stdout.strip().splitlines()[-1])["rec"]))
    procs.sort()
    return procs[len(procs) // 2], sorted(bare_procs)[len(bare_procs) // 2]


# -- whole processes -----------------------------------------------------------------------------
def _proc_time(args, env=None, cwd=None):
    t0 = time.perf_counter()
    r = subprocess.run(args, capture_output=True, text=True, env=env, cwd=cwd)
    dt = time.perf_counter() - t0
    if r.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(map(str, args))} failed: {r.stderr.strip()[-300:]}")
    return dt


def bench_processes(runs):
    """Whole-process wall times, not pinned: what a user sees from the shell."""
    pinned = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if pinned is not None:
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    try:
        return _bench_processes(runs)
    finally:
        if pinned is not None:
            os.sched_setaffinity(0, pinned)


def _bench_processes(runs):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    # bytecode as an installed package has it (pip compiles at install), also where
    # PYTHONDONTWRITEBYTECODE keeps the interpreter from caching it
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "ilcrun")], check=True)
    exe = [sys.executable, "-m", "ilcrun"]
    out = []
    for label, args in (("ilcrun --help", ["--help"]), ("ilcrun --version", ["--version"])):
        ts = [_proc_time(exe + args, env) for _ in range(max(runs, 5))]
        out.append((label, statistics.median(ts), min(ts), len(ts), ""))
    env.pop("ILCRUN_JIT", None)
    env.pop("ILCRUN_AOT", None)
    from ilcrun._jit import aot_module

    lee = str(ROOT / "configs" / "lee2008-scilc-bsn.yaml")
    cases = [("ilcrun experiment configs/lee2008-scilc-bsn.yaml", [], "51 iterations x 500 samples, recording included"),
             ("... --set trajectory.cycles=1000 --set iterations=5", ["--set", "trajectory.cycles=1000",
                                                                     "--set", "iterations=5"],
              "6 iterations x 1e5 samples")]
    jit = dict(env, ILCRUN_AOT="never")
    with tempfile.TemporaryDirectory(dir=ROOT) as d:
        for label, extra, note in cases:
            cmd = exe + ["experiment", lee, "--out", f"{d}/r.h5", "--force", "--quiet", *extra]
            if aot_module() is not None:
                _proc_time(cmd, env)
                ts = [_proc_time(cmd, env) for _ in range(runs)]
                out.append((f"{label} (kernels compiled at install)", statistics.median(ts), min(ts), len(ts),
                            note + "; no numba import"))
            _proc_time(cmd, jit)  # fills the numba cache
            ts = [_proc_time(cmd, jit) for _ in range(runs)]
            out.append((f"{label} (`ILCRUN_AOT=never`, warm JIT cache)", statistics.median(ts), min(ts), len(ts),
                        note + ("; small enough that the kernel runs as Python (no numba)" if not extra
                                else "; numba loads the cached kernel")))
            cold = []
            for k in range(max(1, runs // 2)):
                cold.append(_proc_time(cmd, dict(jit, NUMBA_CACHE_DIR=f"{d}/numba-cold-{len(out)}-{k}")))
            out.append((f"{label} (`ILCRUN_AOT=never`, cold JIT cache)", statistics.median(cold), min(cold),
                        len(cold), "empty numba cache: includes compiling the kernel" if extra
                        else "empty numba cache"))
    return out


# -- optional entries ----------------------------------------------------------------------------
def bench_stepper():
    """The piezo-stepper walking experiment (10 s per iteration at 10 kHz), recording included."""
    if not (ROOT / "ilcrun" / "drivers" / "stepper.py").exists():
        return None, "pending: ilcrun/drivers/stepper.py is not on this branch yet"
    cfgs = [p for p in [ROOT / "configs" / "aarnoudse2019-walking-10s.yaml"] if p.exists()]
    if not cfgs:
        return None, "pending: no stepper config in configs/"
    from ilcrun import load_config, run_experiment, store
    from ilcrun.controllers.alpha_basis import AlphaBasisILC
    from ilcrun.drivers.stepper_rig import StepperRig

    cfg = load_config(cfgs[0])
    # where the time goes: trials, law updates, the loop's recording calls, the rest
    parts = {"trial": 0.0, "update": 0.0, "recording": 0.0}
    timed = [(StepperRig, "run_task", "trial"), (AlphaBasisILC, "update", "update"),
             (store.RunWriter, "write_iteration", "recording"), (store.RunWriter, "write_index", "recording")]
    saved = [(cls, name, getattr(cls, name)) for cls, name, _ in timed]

    def timer(fn, part):
        def call(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                parts[part] += time.perf_counter() - t0
        return call

    with tempfile.TemporaryDirectory(dir=ROOT) as d:
        short = load_config(cfgs[0], ["iterations=1"])
        run_experiment(short, Path(d) / "warm.h5")
        wall, split = float("inf"), None
        try:
            for cls, name, part in timed:
                setattr(cls, name, timer(getattr(cls, name), part))
            for k in range(3):      # fastest of 3, as the other in-process rows
                parts.update(trial=0.0, update=0.0, recording=0.0)
                t0 = time.perf_counter()
                res = run_experiment(cfg, Path(d) / f"r{k}.h5")
                dt = time.perf_counter() - t0
                if dt < wall:
                    wall, split = dt, dict(parts)
        finally:
            for cls, name, fn in saved:
                setattr(cls, name, fn)
        # and as a user runs it, not pinned (the commit thread on another core); with the CPU time of
        # the commit thread (of it, HDF5's object creation, which holds the interpreter lock), and
        # the same runs without iteration files: what is left to the simulation and the law
        from recording_probe import no_iteration_files

        from ilcrun import _h5image

        pinned = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
        wall_all, bare_all, commit = float("inf"), float("inf"), None
        cpu = {"commit": 0.0, "objects": 0.0}
        real_write, real_fill = store._atomic_write, _h5image.Plan.fill

        def thread_cpu(fn, part):
            def call(*a, **k):
                t0 = time.thread_time()
                try:
                    return fn(*a, **k)
                finally:
                    if threading.current_thread() is not threading.main_thread():
                        cpu[part] += time.thread_time() - t0
            return call

        try:
            if pinned is not None:
                os.sched_setaffinity(0, range(os.cpu_count() or 1))
            store._atomic_write = thread_cpu(real_write, "commit")
            _h5image.Plan.fill = thread_cpu(real_fill, "objects")
            for k in range(3):
                cpu.update(commit=0.0, objects=0.0)
                t0 = time.perf_counter()
                run_experiment(cfg, Path(d) / f"r{k}.h5", force=True)
                dt = time.perf_counter() - t0
                if dt < wall_all:
                    wall_all, commit = dt, dict(cpu)
            store._atomic_write, _h5image.Plan.fill = real_write, real_fill
            no_iteration_files()
            for k in range(3):
                t0 = time.perf_counter()
                run_experiment(cfg, Path(d) / "bare.h5", force=True)
                bare_all = min(bare_all, time.perf_counter() - t0)
        finally:
            store._atomic_write, _h5image.Plan.fill = real_write, real_fill
            if pinned is not None:
                os.sched_setaffinity(0, pinned)
        with __import__("h5py").File(Path(d) / "r0.h5") as f:
            fs = float(f.attrs["fs_hz"])
            n = sum(f[f"iterations/{k}/e"].shape[0] for k in f["iterations"])
    split["other"] = wall - sum(split.values())
    return {"config": cfgs[0].stem, "iterations": res.iterations, "wall": wall, "sim_s": n / fs,
            "ratio": n / fs / wall, "wall_all": wall_all, "ratio_all": n / fs / wall_all,
            "bare_all": bare_all, "ratio_bare": n / fs / bare_all, "commit_cpu": commit["commit"],
            "objects_cpu": commit["objects"], "files": res.iterations,
            "ns_per_sample": {k: 1e9 * v / n for k, v in split.items()}, "fs": fs}, ""


def bench_kernels(n):
    """Each loop kernel on ``n`` samples: numba's JIT (compiled for this CPU) against the module
    compiled at install (generic code for the CPU family); best of 9 calls each."""
    from ilcrun import bases as B
    from ilcrun.drivers import kernel as K
    from ilcrun.drivers import stepper as S
    from ilcrun.drivers.profile import load_profile

    rng = np.random.default_rng(0)
    a = np.cumsum(np.full(n, S.TWO_PI * 5 / 1e4))
    xp, fp = S.waveform_tables(S.StepperParams())
    n_knots = np.array([x.size for x in xp])
    XP, FP = np.zeros((4, 6)), np.zeros((4, 6))
    for t, (x, f) in enumerate(zip(xp, fp)):
        XP[t, :x.size], FP[t, :f.size] = x, f
    c = np.array(list(S.contact_events().values()))
    x = np.cumsum(rng.normal(0, 5, n))
    r = np.array([8.0, 25.0, 60.0])
    chain = K.Chain.from_profile(load_profile(ROOT / "drivers" / "feng2017-p561-pci6289.yaml")[0])
    m = max(len(FENG_CB), len(FENG_CA))
    cb, ca = np.pad(np.array(FENG_CB), (0, m - len(FENG_CB))), np.pad(np.array(FENG_CA), (0, m - len(FENG_CA)))
    u = np.sin(np.arange(n) / 50.0)
    cent = np.linspace(0.0, 2 * np.pi, 30)
    cases = [
        ("closed_loop_kernel (Feng rig)", K.closed_loop_jit,
         (u, 0.5 * u, 1e-4 * rng.standard_normal(n), chain.b, chain.a, cb, ca, K.kernel_params(chain), chain.hyst,
          np.empty(n), np.empty(n))),
        ("periodic_interp_kernel", S.periodic_interp_jit, (a, S.TWO_PI, XP, FP, n_knots, np.empty((4, n)))),
        ("play_operator_kernel", S.play_operator_jit, (x, r, x[0] - r, np.empty((3, n)))),
        ("contact_relay_kernel", S.contact_relay_jit, (100 * u, -9.5, -20.5, np.empty(n, dtype=bool))),
        ("angle_offsets_kernel", S.angle_offsets_jit, (a, c, np.pi, S.TWO_PI, np.empty((c.size, n)))),
        ("mover_position_kernel", S.mover_position_jit,
         (rng.random(n) < 0.7, rng.random(n) < 0.6, *(rng.normal(size=n) for _ in range(4)), np.empty(n))),
        ("shear_position_kernel (stepper trial: limits, relays, hysteresis, mover)", S.shear_position_jit,
         (50 * x, 40 * u, 150 * u, -150 * u, np.array([-250.0, 250.0, -250.0, 250.0]),
          np.array([-9.5, -20.5, -16.0, -23.5]), r, np.array([0.14, 0.10, 0.06]), 0.7,
          np.zeros((2, 3)), np.full(n, 6e-9), np.zeros(n), np.empty(n))),
        ("rbf_matrix_kernel (30 functions)", B.rbf_matrix_jit, (a % (2 * np.pi), cent, 1.0, 3, np.empty((n, 30)))),
        ("rbf_combination_kernel (30 functions)", B.rbf_combination_jit,
         (a % (2 * np.pi), cent, 1.0, 3, rng.normal(size=30), np.empty(n))),
    ]
    rows = []
    for name, lazy, args in cases:
        aot = lazy.aot_function(*args)
        jit = best_time(lambda: lazy.jit(*args), 9)
        rows.append((name, jit, best_time(lambda: aot(*args), 9) if aot is not None else None))
    return rows


def bench_analysis(n):
    try:
        mod = importlib.import_module("ilcrun.analysis")
    except Exception as exc:
        return [], f"ilcrun.analysis does not import: {exc}"
    x = np.sin(2 * np.pi * 0.01 * np.arange(n)) + 0.1 * np.random.default_rng(0).standard_normal(n)
    rows = []
    for name in ("wigner_ville", "dwt_details"):
        fn = getattr(mod, name, None)
        if fn is None:
            rows.append((name, None, "pending: not in ilcrun.analysis yet"))
            continue
        for args in ((x, 1000.0), (x,)):
            try:
                fn(*args)
                rows.append((name, best_time(lambda: fn(*args), 3), f"N = {n}"))
                break
            except TypeError:
                continue
            except Exception as exc:
                rows.append((name, None, f"failed: {type(exc).__name__}: {exc}"[:100]))
                break
        else:
            rows.append((name, None, "could not call with (x, fs) or (x)"))
    return rows, ""


# -- report --------------------------------------------------------------------------------------
def speed_probe() -> float:
    """Seconds a fixed pure-Python loop (2 million additions) takes, fastest of 3: how fast the
    machine runs at the moment. A shared virtual machine can swing by half within minutes, so
    the report gives it at the start and at the end."""
    def loop():
        s = 0
        for i in range(2_000_000):
            s += i
        return s

    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        loop()
        best = min(best, time.perf_counter() - t0)
    return best


def report(args):
    import numba
    import scipy

    probe_start = speed_probe()
    # the stepper experiment is measured at the start and again at the end: the faster counts,
    # so that a slow spell of the machine during one of them does not decide the row
    stepper_first = bench_stepper()
    parts = []
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    parts.append(f"Measured with `python tests/benchmarks/run.py{' --quick' if args.quick else ''}` on {cpu}, "
                 f"{os.cpu_count()} cores (trials and updates pinned to one), load average "
                 f"{os.getloadavg()[0]:.1f} at start, Python {platform.python_version()}, numpy {np.__version__}, "
                 f"scipy {scipy.__version__}, numba {numba.__version__}. Best of several runs unless noted. "
                 "Speed probe (a 2-million-iteration Python loop, fastest of 3): {probe}.")

    n = args.n
    trials = bench_trials(n, args.py_n, args.repeat)
    parts.append(f"**Trials** ({n:.0e} samples per trial; samples per second; closed loop = the compiled kernel, "
                 "per-sample feedback through both converters; open loop = the vectorized chain; yardstick = "
                 "`scipy.signal.lfilter` on the same plant, open loop, no quantization; Python = the same kernel "
                 "uncompiled)")
    parts.append(table(
        ["rig", "plant/ctrl states", "fs", "closed loop", "x real time", "open loop", "lfilter",
         "closed / lfilter time", "Python loop", "compiled / Python", "setup"],
        [[r["rig"], r["orders"], f"{r['fs']:g} Hz", fmt_rate(r["cl"]) + "S/s", f"{r['cl'] / r['fs']:,.0f}",
          fmt_rate(r["ol"]) + "S/s", fmt_rate(r["lf"]) + "S/s", f"{r['t_cl'] / r['t_lf']:.2f}x",
          fmt_rate(r["py"]) + "S/s", f"{r['t_py'] / r['t_cl']:,.0f}x", r["note"]] for r in trials]))

    sizes = [10 ** 4, 10 ** 5] + ([10 ** 6] if not args.quick else [])
    ups = bench_updates(sizes, args.repeat)
    parts.append("**Learning-law update** between iterations (every law in `ilcrun.controllers.LAWS`, every "
                 "filter kind; synthetic record; time of one `law.update`)")
    parts.append(table(["law", *[f"N = {s:.0e}" for s in sizes], "note"],
                       [[u["law"], *[fmt_s(u["times"].get(s)) for s in sizes], u["note"]] for u in ups]))

    rec_cases = [("lee2008-scilc-bsn (51 x 500 samples)", "lee2008-scilc-bsn", [], "auto"),
                 ("lee2008-scilc-bsn (51 x 500 samples)", "lee2008-scilc-bsn", [], "iteration"),
                 ("lee2008-scilc-bsn, cycles = 1000 (51 x 1e5 samples)", "lee2008-scilc-bsn",
                  ["trajectory.cycles=1000"], "auto"),
                 ("feng2017-c4 (31 x 500 samples, wavelet projection ILC)", "feng2017-c4", [], "auto"),
                 ("aarnoudse2019-walking-10s (6 x 1e5 samples, 16 arrays)", "aarnoudse2019-walking-10s", [], "auto")]
    if args.quick:
        rec_cases = rec_cases[:2]
    recs = bench_recording(rec_cases, 1 if args.quick else 5)
    parts.append("**Recording**: time in `RunWriter.write_iteration` + `write_index`, against the wall time of "
                 "`run_experiment` in process (warm, after two runs; fastest of 5) and of a whole `ilcrun experiment` "
                 "process (median of 5). sync `auto` is `none` on these simulated rigs (commits atomic, flushing left to "
                 "the OS); `iteration` fsyncs every committed file. With `none`, iteration files of 1 MB of arrays or "
                 "more are written by a thread while the next iteration runs, so *recording* is the time the loop "
                 "spends on them; *without files* is the same run with no iteration file written (fastest of 5), and "
                 "*cost* = 1 - without files / wall, what recording costs the wall time whichever thread writes "
                 "(whole process: medians of 5 processes each way, alternating). These run pinned to one core like "
                 "the rest, so the commit thread shares the core with the loop; *all cores* is the whole process "
                 "as a user runs it, not pinned (medians of 5 each way, alternating).")
    parts.append(table(["experiment", "sync", "in process: wall", "recording", "share", "without files", "cost",
                        "of which fsync", "whole process: wall", "recording", "share", "without files", "cost",
                        "all cores: wall", "without files", "cost", "run size"],
                       [[r["case"], r["sync"], fmt_s(r["wall"]), fmt_s(r["rec"]), f"{100 * r['share']:.0f} %",
                         fmt_s(r["bare"]), f"{100 * r['cost']:.0f} %",
                         f"{fmt_s(r['fsync'])} ({r['n_fsync']} calls)", fmt_s(r["p_wall"]), fmt_s(r["p_rec"]),
                         f"{100 * r['p_share']:.0f} %", fmt_s(r["p_bare"]), f"{100 * r['p_cost']:.0f} %",
                         fmt_s(r["a_wall"]), fmt_s(r["a_bare"]), f"{100 * r['a_cost']:.0f} %",
                         f"{r['mb']:.1f} MB"] for r in recs]))

    procs = bench_processes(args.runs)
    parts.append("**Whole process** (fresh interpreter, not pinned; median and best of the runs; cold = empty "
                 "`NUMBA_CACHE_DIR`)")
    parts.append(table(["command", "median", "best", "runs", "note"],
                       [[c, fmt_s(m), fmt_s(b), k, note] for c, m, b, k, note in procs]))

    kern = bench_kernels(10 ** 4 if args.quick else 10 ** 5)
    n_k = 10 ** 4 if args.quick else 10 ** 5
    parts.append(f"**Kernels** ({n_k:.0e} samples; best of 9 calls): numba's JIT, compiled for this CPU, against "
                 "the module compiled at install (`ilcrun._aot`, generic code for the CPU family)")
    parts.append(table(["kernel", "JIT", "compiled at install", "install / JIT"],
                       [[k, fmt_s(j), fmt_s(a) if a is not None else "not built",
                         f"{a / j:.2f}" if a is not None else "-"] for k, j, a in kern]))

    extra = []
    st, why = bench_stepper()
    first, _ = stepper_first
    if st is not None and first is not None:
        if first["wall_all"] < st["wall_all"]:
            st.update({k: first[k] for k in ("wall_all", "ratio_all", "commit_cpu", "objects_cpu")})
        if first["bare_all"] < st["bare_all"]:
            st.update({k: first[k] for k in ("bare_all", "ratio_bare")})
        if first["wall"] < st["wall"]:
            st.update({k: first[k] for k in ("wall", "ratio", "ns_per_sample")})
    if st is None:
        extra.append(["piezo-stepper walking experiment (10 s/iteration at 10 kHz), recording included", "-", why])
    else:
        extra.append([f"piezo-stepper walking experiment `{st['config']}`, recording included",
                      f"{st['ratio']:,.0f}x real time",
                      f"{st['iterations']} iterations, {st['sim_s']:.0f} s simulated in {fmt_s(st['wall'])} (fastest of "
                      "3 at the start of the report and 3 at its end); "
                      f"not pinned: {fmt_s(st['wall_all'])}, {st['ratio_all']:,.0f}x, the commit thread spending "
                      f"{fmt_s(st['commit_cpu'])} of CPU on the {st['files']} iteration files (HDF5's object creation, "
                      f"which holds the interpreter lock: {fmt_s(st['objects_cpu'])}); without iteration files, not "
                      f"pinned: {fmt_s(st['bare_all'])}, {st['ratio_bare']:,.0f}x; per sample, pinned (1000x real "
                      f"time leaves {1e6 / st['fs']:.0f} ns): "
                      + ", ".join(f"{k} {v:.0f} ns" for k, v in st["ns_per_sample"].items())])
    an, why = bench_analysis(2 ** 12 if args.quick else 2 ** 14)
    if why:
        extra.append(["WVD / DWT", "-", why])
    for name, t, note in an:
        extra.append([f"`ilcrun.analysis.{name}`", fmt_s(t), note])
    parts.append("**Other**")
    parts.append(table(["entry", "result", "note"], extra))
    parts[0] = parts[0].replace("{probe}", f"{1e3 * probe_start:.0f} ms at the start, {1e3 * speed_probe():.0f} ms "
                                           "at the end")
    return "\n\n".join(parts) + "\n"


def update_readme(text, readme=ROOT / "README.md"):
    s = readme.read_text(encoding="utf-8")
    if START not in s or END not in s:
        raise SystemExit(f"{readme} has no {START} ... {END} block")
    head, rest = s.split(START, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(head + START + "\n" + text + END + tail, encoding="utf-8")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--update-readme", action="store_true", help="write the report into README.md")
    ap.add_argument("--quick", action="store_true", help="smaller records and fewer repeats")
    ap.add_argument("--core", type=int, default=0, help="CPU core to pin to (-1: do not pin)")
    args = ap.parse_args(argv)
    args.n = 10 ** 5 if args.quick else 10 ** 6
    args.py_n = 2000 if args.quick else 20000
    args.repeat = 2 if args.quick else 5
    args.runs = 2 if args.quick else 5
    if args.core >= 0 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.core})  # child processes inherit it
    text = report(args)
    print(text)
    if args.update_readme:
        update_readme(text)
        print(f"README.md updated between {START} and {END}", file=sys.stderr)


if __name__ == "__main__":
    main()
