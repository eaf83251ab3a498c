"""Running a sweep: one run per point, locally (processes) or on a Dask cluster; the summary table.

Each run file is written by exactly one process (the one that runs the point); the
summary (``summary.csv``, ``summary.json``) only by the process that calls
:func:`run_sweep`, replaced atomically after every finished point.
"""

from __future__ import annotations

import csv
import errno
import io
import json
import math
import os
import signal
import time
from collections import deque
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from ilcrun.errors import EXIT_ENVIRONMENT, EnvironmentProblem, IlcrunError

FINAL = ("completed", "converged", "diverged")
CSV_COLUMNS = ("status", "final_rms_um", "final_rms_pct", "final_max_um", "final_max_pct", "converged_at",
               "iterations", "wall_s", "run", "hash", "error")
_SERIES = ("rms_pct_series", "max_pct_series")
DIED = "the worker process died while running this point"


# -- in the worker -------------------------------------------------------------------------------

def _worker_init():
    # Ctrl-C belongs to the sweep: an idle worker ignores it; a running point handles it
    # itself (run_experiment finishes the iteration and records 'aborted').
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # One BLAS thread, as 'ilcrun experiment' runs: threaded BLAS adds partial sums in an order
    # that depends on its thread count, and a point must give the numbers of the same run alone.
    import numpy  # noqa: F401  (loads numpy's BLAS, so that the limit reaches it)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")


def run_point(task: dict) -> dict:
    """Run one point (in whatever process executes it) and return its summary row (from the
    run's events: the run file is not re-read)."""
    from ilcrun.experiment import run_experiment
    from ilcrun.runner import Stopped

    t0 = time.perf_counter()
    row: dict = {}
    hook = task.get("hook")
    stopped = []

    def on_stop(ev):
        if isinstance(ev, Stopped):
            stopped.append(ev.result)

    def partial() -> dict:
        return row_from_result(stopped[-1], task["config"]) if stopped else {}

    try:
        if hook is not None:
            hook(task["params"])
        run_experiment(task["config"], task["path"], force=True, subscribers=[on_stop])
        row = partial()
    except IlcrunError as exc:
        # the point's exit code too: a full disk (3) is the sweep's environment, not its points'
        row = partial() | {"status": "failed", "error": str(exc), "exit_code": exc.exit_code}
    except Exception as exc:  # a driver or law bug: recorded, the sweep goes on
        row = partial() | {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    row["wall_s"] = round(time.perf_counter() - t0, 3)
    row["pid"] = os.getpid()
    return row


def converged_at(cfg: dict, rms_v, rms_pct, noise_floor_v) -> int | None:
    """First iteration from which the convergence rule (with its patience) holds up to the last one."""
    from ilcrun.runner import converged

    holds = [converged(cfg, list(rms_v[:j + 1]), list(rms_pct[:j + 1]), noise_floor_v) for j in range(len(rms_v))]
    if not holds or not holds[-1]:
        return None
    j = len(holds) - 1
    while j > 0 and holds[j - 1]:
        j -= 1
    return j


def _utc(s):
    try:
        return datetime.strptime(s, "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=timezone.utc)
    except (TypeError, ValueError):
        return None


def row_from_run(path, cfg: dict | None = None) -> dict:
    """The summary row of a run file: status, final RMS / MAX, iterations to converge."""
    from ilcrun.reader import open_run

    run = open_run(path)
    s = run.summary
    cfg = cfg or run.config
    row = _row(run.status, run.attrs.get("stop_reason", ""), s, run.attrs, cfg)
    t0, t1 = _utc(run.attrs.get("started_utc")), _utc(run.attrs.get("ended_utc"))
    if t0 and t1:
        row["wall_s"] = round((t1 - t0).total_seconds(), 3)
    return row


def row_from_result(result, cfg: dict) -> dict:
    """The summary row of a run from its :class:`~ilcrun.runner.RunResult`."""
    import numpy as np

    keys = ("iteration", "rms_v", "rms_um", "rms_pct", "max_um", "max_pct")
    s = {k: np.array([float(r[k]) for r in result.rows]) for k in keys}
    return _row(result.status, result.stop_reason, s, result.meta, cfg)


def _row(status: str, stop_reason: str, s: dict, attrs: dict, cfg: dict) -> dict:
    n = len(s.get("iteration", []))
    nf_pct = attrs.get("noise_floor_pct")
    nf_pct = None if nf_pct is None or nf_pct != nf_pct else float(nf_pct)
    row = {"status": status, "iterations": n, "noise_floor_pct": nf_pct,
           "error": stop_reason if status not in FINAL else ""}
    if n:
        f = {k: float(s[k][-1]) for k in ("rms_um", "rms_pct", "max_um", "max_pct")}
        row.update({"final_" + k: v for k, v in f.items()})
        row["initial_rms_pct"] = float(s["rms_pct"][0])
        row["best_rms_pct"] = float(s["rms_pct"].min())
        row["final_over_floor"] = f["rms_pct"] / nf_pct if nf_pct else None
        nf_v = attrs.get("noise_floor_v")
        nf_v = None if nf_v is None or nf_v != nf_v else float(nf_v)
        row["converged_at"] = converged_at(cfg, [float(x) for x in s["rms_v"]], [float(x) for x in s["rms_pct"]],
                                           nf_v)
        row["rms_pct_series"] = [float(x) for x in s["rms_pct"]]
        row["max_pct_series"] = [float(x) for x in s["max_pct"]]
    return row


# -- in the sweep process ------------------------------------------------------------------------

@dataclass
class SweepResult:
    """What :func:`run_sweep` returns."""

    out_dir: Path
    rows: list
    failures: list = field(default_factory=list)   # (row, [failed assertion texts and why])
    interrupted: bool = False
    checked: bool = False

    @property
    def summary_csv(self) -> Path:
        return self.out_dir / "summary.csv"

    @property
    def summary_json(self) -> Path:
        return self.out_dir / "summary.json"

    @property
    def exit_code(self) -> int:
        """3 when a point met the environment (a full disk: the sweep cannot go on as it is),
        else 1 when a point did not finish, the sweep was interrupted or a check failed, else 0."""
        if any(r.get("exit_code") == EXIT_ENVIRONMENT for r in self.rows):
            return EXIT_ENVIRONMENT
        bad = any(r["status"] not in FINAL for r in self.rows)
        return 1 if (bad or self.interrupted or self.failures) else 0


def _atomic_text(path: Path, text: str, durable: bool = True):
    """Replace ``path`` by ``text`` in one rename; ``durable`` also flushes it to the disk first."""
    tmp = path.with_name("." + path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)         # no partial file left behind
        except OSError:
            pass
        full = "disk full: " if exc.errno in (errno.ENOSPC, errno.EDQUOT) else ""
        raise EnvironmentProblem(f"{full}cannot write {path}: {exc.strerror or exc}") from None


def _num(v, nd=6):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return round(v, nd) if isinstance(v, float) else v


class Summary:
    """The summary table of a sweep, rewritten whole (CSV and JSON) after every point.

    Every write replaces the files atomically. ``durable`` (sweeps that drive hardware)
    also flushes them to the disk; a sweep of simulated rigs does not wait for the disk:
    after a power cut, running the sweep again rebuilds its summary from the run files.
    """

    def __init__(self, sweep, points, out_dir: Path, checked: bool, durable: bool = True):
        self.sweep = sweep
        self.out_dir = out_dir
        self.checked = checked
        self.durable = durable
        self.param_keys = list(points[0].params) if points else []
        self.rows = [{"index": p.index, "name": p.name, "params": dict(p.params), "hash": p.hash,
                      "status": "not run", "run": f"runs/{p.filename}", "error": "", "reused": False,
                      "attempts": 0} for p in points]

    def update(self, index: int, row: dict):
        keep = {k: self.rows[index][k] for k in ("index", "name", "params", "hash", "run")}
        base = {"status": "not run", "error": "", "reused": False, "attempts": self.rows[index].get("attempts", 0)}
        self.rows[index] = keep | base | row | keep

    def public(self, row: dict) -> dict:
        return {k: v for k, v in row.items() if k not in _SERIES and k != "pid" and not k.startswith("_")}

    def write(self):
        counts: dict = {}
        for r in self.rows:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        doc = {"sweep": self.sweep.name, "spec": str(self.sweep.source),
               "updated_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
               "points": len(self.rows), "counts": counts, "parameters": self.param_keys,
               "checks": [c.text for c in self.sweep.checks] if self.checked else [],
               "rows": [self.public(r) for r in self.rows]}
        _atomic_text(self.out_dir / "summary.json", json.dumps(doc, indent=2, default=str) + "\n", self.durable)
        buf = io.StringIO()
        cols = ["index", "name", *self.param_keys, *CSV_COLUMNS] + (["check"] if self.checked else [])
        w = csv.writer(buf)
        w.writerow(cols)
        for r in self.rows:
            vals = []
            for c in cols:
                if c in self.param_keys:
                    v = r["params"].get(c)
                elif c == "check":
                    v = r.get("check", "")
                else:
                    v = r.get(c)
                vals.append(_num(v) if not isinstance(v, (list, dict)) else json.dumps(v))
            w.writerow(vals)
        _atomic_text(self.out_dir / "summary.csv", buf.getvalue(), self.durable)


class _StopRequests:
    """First Ctrl-C: start no new point, let running ones stop after their iteration. Second: stop now."""

    def __init__(self, immediate: bool = False):
        self.count = 0
        self.immediate = immediate
        self._old = None

    def __enter__(self):
        try:
            self._old = signal.signal(signal.SIGINT, self._handler)
        except ValueError:  # not the main thread
            self._old = None
        return self

    def _handler(self, signum, frame):
        self.count += 1
        if self.count > 1 or self.immediate:
            raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def _driver_of(point) -> str:
    from ilcrun.config.yamlsrc import load_text
    from ilcrun.errors import ConfigError

    try:
        return str((load_text(point.rig_text, "<rig>") or {}).get("driver", "sim"))
    except ConfigError:
        return "sim"


def _simulated(driver: str) -> bool:
    """Whether the driver of that name simulates its rig (``simulated``); unknown: no."""
    from ilcrun.drivers import driver_class

    try:
        return bool(getattr(driver_class(driver), "simulated", False))
    except Exception:
        return False


def _task(point, out_dir: Path, hook) -> dict:
    cfg = dict(point.config)
    rp = Path(cfg["_rig_path"])
    if rp.suffix and rp.exists():
        cfg["_rig_path"] = str(rp.resolve())
    return {"config": cfg, "path": str(out_dir / "runs" / point.filename), "params": point.params,
            "name": point.name, "hook": hook}


def _reusable(point, path: Path) -> dict | None:
    """The row of a finished run of exactly this point (same hash, final status), or None."""
    from ilcrun.reader import open_run
    from ilcrun.sweep.spec import config_hash

    if not path.exists():
        return None
    try:
        run = open_run(path)
        if run.status not in FINAL or config_hash(run.config_text, run.rig_text) != point.hash:
            return None
        return row_from_run(path, point.config) | {"reused": True}
    except IlcrunError:
        return None


def run_sweep(sweep, out_dir, *, jobs: int | None = None, executor=None, check: bool = False,
              dask_address: str | None = None, progress=None, point_hook=None, mp_context: str | None = None,
              points=None) -> SweepResult:
    """Run every point of ``sweep`` (skipping finished ones) and write the summary in ``out_dir``.

    Parameters
    ----------
    sweep : Sweep
        From :func:`ilcrun.sweep.load_sweep`.
    out_dir : path
        Folder of the sweep: ``runs/NAME-HASH.h5`` per point, ``summary.csv``, ``summary.json``.
    jobs : int
        Points at the same time on this machine (default: the spec's ``jobs``).
    executor : "local", "dask" or a ``dask.distributed.Client``
        Default: the spec's ``executor``.
    check : bool
        Evaluate the spec's ``check`` assertions; failing points are in ``result.failures``.
    dask_address : str
        Scheduler address for the dask executor (default: the spec's ``dask_address``).
    progress : callable, optional
        ``progress(done, total, row)`` once before the first point runs (``row`` None, ``done``
        the points already complete from an earlier run), then after every finished point.
    point_hook : callable, optional
        Called as ``hook(params)`` in the process that runs a point, before it runs (for tests
        of crash handling; it must be picklable).
    mp_context : str, optional
        Start method of local worker processes: "fork", "forkserver" or "spawn". Default:
        ``ILCRUN_SWEEP_START_METHOD``, else forkserver where the system has it (a process that
        runs threads, as BLAS's, cannot safely fork itself), else spawn.
    """
    from ilcrun.sweep.spec import expand

    out_dir = Path(out_dir).resolve()
    points = expand(sweep) if points is None else points
    executor = executor or sweep.executor
    jobs = int(jobs or sweep.jobs)
    if jobs < 1:
        raise IlcrunError(f"--jobs must be at least 1, got {jobs}")
    parallel = executor != "local" or jobs > 1
    drivers: dict = {}   # rig text -> driver name (points mostly share one rig)
    for p in points:
        if p.rig_text not in drivers:
            drivers[p.rig_text] = _driver_of(p)
    hw = sorted(name for name in set(drivers.values()) if not _simulated(name))
    if parallel and hw and not sweep.parallel_hardware:
        how = "--jobs > 1" if executor == "local" else "a Dask executor"
        raise IlcrunError(f"the sweep drives real hardware (driver {', '.join(hw)}): {how} would run several "
                          "points on one device at once; use --jobs 1, or set 'parallel_hardware: true' in the "
                          "spec if every job has a device of its own", where=sweep.source)
    try:
        (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise EnvironmentProblem(f"cannot create {out_dir}: {exc.strerror or exc}") from None
    summary = Summary(sweep, points, out_dir, check, durable=bool(hw))
    todo = []
    for p in points:
        row = _reusable(p, out_dir / "runs" / p.filename)
        if row is not None:
            summary.update(p.index, row)
        else:
            todo.append(p)
    summary.write()
    state = {"done": len(points) - len(todo), "total": len(points)}

    def finish(point, row):
        summary.update(point.index, row)
        if check:
            _apply_checks(sweep, summary.rows[point.index])
        summary.write()
        state["done"] += 1
        if progress is not None:
            progress(state["done"], state["total"], summary.rows[point.index])

    if check:
        for r in summary.rows:
            if r["status"] != "not run":
                _apply_checks(sweep, r)
    if progress is not None:
        progress(state["done"], state["total"], None)
    interrupted = False
    with _StopRequests(immediate=executor != "local") as stop:
        try:
            if executor == "local":
                if jobs == 1:
                    _run_inline(todo, out_dir, point_hook, finish, stop)
                else:
                    _run_pool(todo, out_dir, point_hook, finish, stop, jobs, mp_context, summary)
            else:
                _run_dask(todo, out_dir, point_hook, finish, stop, executor, dask_address or sweep.dask_address,
                          summary)
        except KeyboardInterrupt:
            interrupted = True
        interrupted = interrupted or stop.count > 0
    for r in summary.rows:
        if r["status"] == "running":
            r["status"] = "interrupted"
            r["error"] = r.get("error") or "the sweep was stopped while this point ran"
    if check:
        for r in summary.rows:
            _apply_checks(sweep, r)
    summary.write()
    failures = [(r, r["_check_failed"]) for r in summary.rows if r.get("_check_failed")] if check else []
    for r in summary.rows:
        r.pop("_check_failed", None)
    return SweepResult(out_dir, summary.rows, failures, interrupted, check)


def _apply_checks(sweep, row):
    failed = []
    for c in sweep.checks:
        ok, why = c.evaluate(row)
        if not ok:
            failed.append(f"{c.text}" + (f" ({why})" if why and why != "false" else ""))
    row["_check_failed"] = failed
    row["check"] = "pass" if not failed else "FAIL: " + "; ".join(failed)


def _mark_running(summary, point):
    summary.rows[point.index]["status"] = "running"
    summary.rows[point.index]["attempts"] = summary.rows[point.index].get("attempts", 0) + 1


def _run_inline(todo, out_dir, hook, finish, stop):
    for p in todo:
        if stop.count:
            break
        row = run_point(_task(p, out_dir, hook))
        finish(p, row | {"attempts": 1})
        if row.get("status") == "aborted" and "Ctrl-C" in str(row.get("error", "")):
            stop.count = max(stop.count, 1)


def _pool(jobs, method):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    method = method or os.environ.get("ILCRUN_SWEEP_START_METHOD") or (
        "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn")
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context(method),
                               initializer=_worker_init)


def _kill_pool(pool):
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.terminate()
        except Exception:
            pass
    pool.shutdown(wait=False, cancel_futures=True)


def _run_pool(todo, out_dir, hook, finish, stop, jobs, method, summary):
    """Up to ``jobs`` points at once in a process pool. When a worker process dies, the pool breaks:
    the points that were in flight are retried once each, alone in a fresh one-process pool,
    so the point that kills its process is found and recorded as failed; the others complete."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    queue = deque(todo)
    pool = _pool(jobs, method)
    running: dict = {}

    def fill() -> bool:
        """Submit queued points until ``jobs`` are in flight. False when the pool is broken: a
        worker died since the last wait, the point never started and is back in the queue."""
        while queue and len(running) < jobs and not stop.count:
            p = queue.popleft()
            _mark_running(summary, p)
            try:
                running[pool.submit(run_point, _task(p, out_dir, hook))] = p
            except BrokenProcessPool:
                queue.appendleft(p)
                summary.rows[p.index]["attempts"] -= 1
                return False
        return True

    def collect(p, fut, broken):
        """Record a finished point's row; a point whose worker died goes to ``broken``."""
        try:
            finish(p, fut.result())
        except BrokenProcessPool:
            broken.append(p)
        except Exception as exc:
            finish(p, {"status": "failed", "error": f"{type(exc).__name__}: {exc}"})

    try:
        while queue or running:
            if not fill() and not running:
                # nothing in flight reports the breakage: start a fresh pool
                pool.shutdown(wait=True)
                pool = _pool(jobs, method)
                continue
            if not running:
                break
            done, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
            broken = []
            for fut in done:
                collect(running.pop(fut), fut, broken)
            if broken:
                # Every point still in flight shares the broken pool: collect them all.
                for fut in list(running):
                    collect(running.pop(fut), fut, broken)
                pool.shutdown(wait=True)
                for p in sorted(broken, key=lambda q: q.index):
                    if stop.count:
                        queue.appendleft(p)
                        summary.rows[p.index]["status"] = "not run"
                        continue
                    _mark_running(summary, p)
                    solo = _pool(1, method)
                    try:
                        finish(p, solo.submit(run_point, _task(p, out_dir, hook)).result())
                    except BrokenProcessPool:
                        finish(p, {"status": "failed", "error": f"{DIED}, twice (retried once in a process "
                                                                 "of its own)"})
                    finally:
                        solo.shutdown(wait=True)
                pool = _pool(jobs, method)
    except KeyboardInterrupt:
        _kill_pool(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask_client(executor, address):
    try:
        from dask.distributed import Client
    except ImportError:
        raise EnvironmentProblem("the dask executor needs Dask: python -m pip install \"ilcrun[dask]\"") from None
    if not isinstance(executor, str):
        return executor, False
    if not address:
        raise IlcrunError("the dask executor needs a scheduler address (--dask ADDRESS or dask_address in the spec)")
    try:
        return Client(address, timeout="10s"), True
    except (OSError, TimeoutError) as exc:
        raise EnvironmentProblem(f"cannot reach the Dask scheduler at {address}: {exc}") from None


def _run_dask(todo, out_dir, hook, finish, stop, executor, address, summary):
    """Every point as one Dask task. A task whose worker dies comes back as KilledWorker (after the
    scheduler's own ``distributed.scheduler.allowed-failures`` retries); it is resubmitted once more
    (retries run one at a time, so two retried points never share a dying worker), then recorded
    as failed. Errors inside a point are recorded by the point itself."""
    client, own = _dask_client(executor, address)
    from dask.distributed import as_completed
    from distributed import KilledWorker

    futures: dict = {}
    retry = deque()
    retrying = set()
    attempt: dict = {}

    def submit(p):
        attempt[p.index] = attempt.get(p.index, 0) + 1
        _mark_running(summary, p)
        fut = client.submit(run_point, _task(p, out_dir, hook), key=f"ilcrun-{p.name}-{p.hash[:10]}-{attempt[p.index]}",
                            pure=False, retries=1)
        futures[fut] = p
        return fut

    try:
        ac = as_completed([submit(p) for p in todo])
        for fut in ac:
            p = futures.pop(fut)
            retrying.discard(p.index)
            try:
                finish(p, fut.result())
            except KilledWorker as exc:
                if attempt[p.index] < 2:
                    retry.append(p)
                else:
                    finish(p, {"status": "failed", "error": f"{DIED}, twice ({type(exc).__name__}: {exc})"})
            except Exception as exc:  # scheduler lost, cancelled, ...
                finish(p, {"status": "failed", "error": f"{type(exc).__name__}: {exc}"})
            if stop.count:
                client.cancel(list(futures))
                for q in futures.values():
                    summary.rows[q.index]["status"] = "interrupted"
                    summary.rows[q.index]["error"] = "the sweep was stopped before this point finished"
                futures.clear()
                break
            if retry and not retrying:
                q = retry.popleft()
                retrying.add(q.index)
                ac.add(submit(q))
        for q in retry:  # left over when stopped
            summary.rows[q.index]["status"] = "interrupted"
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
    finally:
        if own:
            client.close()
