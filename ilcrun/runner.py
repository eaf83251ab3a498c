"""The runner: the only loop.

    schedule -> law -> driver -> store -> metrics -> watchdog -> law

It owns the stop rules (convergence, iteration count), the watchdog (divergence
and safety aborts), progress reporting, Ctrl-C handling and resume.
"""

from __future__ import annotations

import math
import signal as _signal
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ilcrun import trajectories
from ilcrun._arrays import freeze, shared
from ilcrun.config.experiment import config_location
from ilcrun.config.schema import _path_str
from ilcrun.controllers import Record, Task, make_law
from ilcrun.drivers import open_driver
from ilcrun.drivers.profile import load_profile, profile_from_text
from ilcrun.errors import ConfigError, EnvironmentProblem, IlcrunError, RunFileError
from ilcrun.runfile import FORMAT_ATTRS
from ilcrun.store import DiskFull, RunWriter


def rng_for(seed: int, iteration: int) -> np.random.Generator:
    """The random stream of iteration i: derived from (seed, i) only, so a resumed run equals an uninterrupted one."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(iteration)]))


class Schedule:
    """Which reference each iteration tracks: the base trajectory changed by ``schedule`` entries."""

    def __init__(self, cfg: dict, rig):
        self.cfg = cfg
        self.rig = rig
        self.fs = rig.fs_hz
        self._cache: dict = {}
        self._times: list = []

    def reference_id(self, i: int) -> int:
        rid = 0
        for k, item in enumerate(self.cfg["schedule"]):
            if item["iteration"] <= i:
                rid = k + 1
        return rid

    @property
    def stroke_um(self) -> float:
        return float(self.cfg["trajectory"]["stroke_um"])

    def error(self, task: Task, y: np.ndarray) -> np.ndarray:
        """The tracking error e = r - y, in sensor units."""
        return task.r - y

    def distinct_tasks(self, n_total: int) -> list:
        """One task per distinct reference used in iterations 0 .. n_total-1 (for checks before a run)."""
        firsts = [0] + [item["iteration"] for item in self.cfg["schedule"] if item["iteration"] < n_total]
        return [self.task(i) for i in firsts]

    def task(self, i: int) -> Task:
        rid = self.reference_id(i)
        if rid not in self._cache:
            base = self.cfg["trajectory"]
            delay_s, scale = 0.0, 1.0
            if rid:
                item = self.cfg["schedule"][rid - 1]
                base = item["trajectory"] or base
                delay_s, scale = item["delay_s"], item["scale"]
            problem = trajectories.length_problem(base, self.fs)
            if problem is not None:
                key = ("schedule", rid - 1, "trajectory") if rid and self.cfg["schedule"][rid - 1]["trajectory"] \
                    else ("trajectory",)
                raise ConfigError(f"{_path_str(key)}: {problem}", key=key)
            n = trajectories.n_samples(base, self.fs)
            if int(round(delay_s * self.fs)) >= n:
                key = ("schedule", rid - 1, "delay_s")
                raise ConfigError(f"{_path_str(key)}: {delay_s:g} s delays the reference past the end of its "
                                  f"{n}-sample record ({n / self.fs:g} s)", key=key)
            t = trajectories.sample_times(base, self.fs)
            r_um = trajectories.reference_um(base, t)
            r_um = base["offset_um"] + scale * (r_um - base["offset_um"])
            r_um = trajectories.delayed(r_um, int(round(delay_s * self.fs)))
            # read-only: every iteration of this reference shares them (a run stores them once),
            # and references of one length share their sample times
            r = self.rig.um_to_sensor(r_um)
            t = shared(np.array(t, dtype=float), self._times)
            self._cache[rid] = (t,) + tuple(freeze(np.array(x, dtype=float)) for x in (r_um, r))
        t, r_um, r = self._cache[rid]
        return Task(iteration=i, t_s=t, r=r, r_um=r_um, fs_hz=self.fs, reference_id=rid)


def make_schedule(cfg: dict, rig):
    """The schedule of a resolved config: its ``trajectory`` (with ``schedule``) or its ``drive`` section."""
    if cfg.get("drive") is not None:
        from ilcrun.drive import DriveSchedule

        return DriveSchedule(cfg, rig)
    return Schedule(cfg, rig)


def iteration_metrics(e_v: np.ndarray, rig, stroke_um: float) -> dict:
    """RMS and MAX of an error record in sensor units (``_v``), um and % of stroke."""
    e_v = np.asarray(e_v, float)
    rms_v = max_v = 0.0
    if e_v.size:
        w = np.square(e_v)                  # e_v ** 2, then |e_v| in the same array
        rms_v = float(np.sqrt(np.mean(w)))
        max_v = float(np.max(np.abs(e_v, out=w) if np.ndim(w) else np.abs(e_v)))
    g = abs(rig.sensor_gain_per_um)
    return {"rms_v": rms_v, "max_v": max_v, "rms_um": rms_v / g, "max_um": max_v / g,
            "rms_pct": 100 * rms_v / g / stroke_um, "max_pct": 100 * max_v / g / stroke_um}


@dataclass
class Watchdog:
    """Stops a diverging run (see the ``watchdog`` config section)."""

    rise_over_best: float | None = 3.0
    rise_over_initial: float | None = 2.0
    saturation_share: float | None = 0.2
    grace_iterations: int = 2
    abort_on_clip: bool = False

    def check(self, i: int, rms_history: list, record: Record, n_limited: int, n_clipped: int = 0) -> str | None:
        """A reason to stop after iteration i (rms_history includes it), or None."""
        if not (np.all(np.isfinite(record.e)) and np.all(np.isfinite(record.u))
                and np.all(np.isfinite(record.u_ff))):
            return "non-finite values in the error or the command"
        n = max(record.e.size, 1)
        if self.abort_on_clip and n_clipped > 0:
            return f"the command was clipped to the rig's limits on {n_clipped} samples (watchdog.abort_on_clip)"
        if self.saturation_share is not None and n_limited / n > self.saturation_share:
            return (f"the command was clipped or saturated on {100 * n_limited / n:.1f} % of samples "
                    f"(limit {100 * self.saturation_share:.1f} %)")
        if i <= self.grace_iterations:
            return None
        rms = rms_history[-1]
        best = min(rms_history[:-1])
        if self.rise_over_best is not None and rms > self.rise_over_best * best:
            return f"RMS error rose to {rms / best:.2f}x the lowest so far (limit {self.rise_over_best:g}x)"
        if self.rise_over_initial is not None and rms > self.rise_over_initial * rms_history[0]:
            return f"RMS error rose to {rms / rms_history[0]:.2f}x the initial (limit {self.rise_over_initial:g}x)"
        return None


def reference_segment_start(ref_ids: list) -> int:
    """Index of the first iteration tracking the current reference.

    The watchdog judges each scheduled reference on its own: a reference change
    (Feng 2017 Fig. 11) raises the error by design, which is not divergence.
    """
    k = len(ref_ids) - 1
    while k > 0 and ref_ids[k - 1] == ref_ids[-1]:
        k -= 1
    return max(k, 0)


def converged(cfg: dict, rms_v: list, rms_pct: list, noise_floor_v: float | None) -> bool:
    c = cfg["convergence"]
    k = c["patience"]
    if len(rms_v) < k:
        return False
    ok = False
    if c["noise_floor_factor"] is not None and noise_floor_v:
        ok = all(v <= c["noise_floor_factor"] * noise_floor_v for v in rms_v[-k:])
    if not ok and c["rms_pct_below"] is not None:
        ok = all(v <= c["rms_pct_below"] for v in rms_pct[-k:])
    return ok


@dataclass
class RunResult:
    """What :func:`run_experiment` returns."""

    path: Path
    status: str
    stop_reason: str
    iterations: int
    rms_pct: list = field(default_factory=list)
    rms_um: list = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return 0 if self.status in ("completed", "converged") else 1


class _Interrupts:
    """First Ctrl-C: finish the current iteration and stop ('aborted'). Second: stop at once."""

    def __init__(self):
        self.requested = False
        self._old = None
        self._protected = 0
        self._pending = False

    def __enter__(self):
        try:
            self._old = _signal.signal(_signal.SIGINT, self._handler)
        except ValueError:  # not the main thread
            self._old = None
        return self

    def _handler(self, signum, frame):
        if self.requested:
            if self._protected:      # a file is being committed: stop right after it
                self._pending = True
                return
            raise KeyboardInterrupt
        self.requested = True

    @contextmanager
    def protect(self):
        """A section a second Ctrl-C must not cut (committing a file); it stops right after it."""
        self._protected += 1
        try:
            yield
        finally:
            self._protected -= 1
        if self._pending and not self._protected:
            self._pending = False
            raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self._old is not None:
            _signal.signal(_signal.SIGINT, self._old)
        return False


#: libyaml's emitter where PyYAML has it: the same text as yaml.safe_dump (tested), five times faster
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _config_text(cfg: dict) -> str:
    """The resolved config as stored in the run file (and hashed to name a sweep's point)."""
    public = {k: v for k, v in cfg.items() if not k.startswith("_")}
    return yaml.dump(public, Dumper=_DUMPER, sort_keys=False)


def run_experiment(cfg: dict, out, *, force: bool = False, progress=None, sync: str = "auto") -> RunResult:
    """Run a resolved experiment config and record every iteration in the run file ``out``.

    Parameters
    ----------
    cfg : dict
        A resolved config (:func:`ilcrun.config.load_config`).
    out : path
        The run file to write (``NAME.h5`` plus ``NAME.h5.d/``).
    force : bool
        Overwrite an existing run at ``out``.
    progress : callable, optional
        Called as ``progress(i, n_total, metrics)`` after every iteration.
    sync : {"auto", "iteration", "end", "none"}
        When the committed files are flushed to disk (:data:`ilcrun.store.SYNC_MODES`).
        Every commit is atomic in any mode, so a killed process loses at most the iteration
        in flight; the mode decides what a power loss can take. "auto": "iteration" on
        hardware (nothing committed is lost), "none" on simulated rigs (their runs repeat
        exactly from the config; flushing is left to the OS).
    """
    profile, rig_text = load_profile(cfg["_rig_path"])
    rig = open_driver(profile)
    law, schedule = _prepare(cfg, rig)
    meta = _meta(cfg, rig, schedule)
    writer = RunWriter.create(out, meta, _config_text(cfg), rig_text, force=force, sync=sync_mode(sync, rig))
    return _loop(cfg, rig, writer, law, schedule, start=0, state=None, progress=progress)


def sync_mode(sync: str, rig) -> str:
    """The sync mode of a run on ``rig``: ``auto`` becomes "none" on simulated rigs, "iteration" elsewhere."""
    from ilcrun.store import SYNC_MODES

    if sync == "auto":
        return "none" if getattr(rig, "simulated", False) else "iteration"
    if sync not in SYNC_MODES:
        raise IlcrunError(f"sync must be auto or one of {', '.join(SYNC_MODES)}, not '{sync}'")
    return sync


def check_experiment(cfg: dict) -> None:
    """Every check run_experiment makes before the first trial (rig, law, schedule), without running."""
    profile, _ = load_profile(cfg["_rig_path"])
    _prepare(cfg, open_driver(profile))


def _prepare(cfg: dict, rig):
    """The law and the schedule of a run, checked against each other before any trial.

    An error of the schedule (a record of no or too many samples) or of the law (its design,
    or the preflight against the schedule's tasks) is located in the config: at the key it
    names, else at the ``controller`` section.
    """
    try:
        schedule = make_schedule(cfg, rig)
        tasks = schedule.distinct_tasks(cfg["iterations"] + 1)
        law = make_law(cfg["controller"], rig)
        law.preflight(tasks)
    except IlcrunError as exc:
        if exc.where is None:
            exc.where = config_location(cfg, exc.key or ("controller",))
        raise
    return law, schedule


def resume_experiment(path, *, progress=None, sync: str = "auto") -> RunResult:
    """Continue a run from its last complete iteration, from what is on disk only.

    The config and the rig profile come from the index, the learning law's state
    and the run's outcome from the last complete iteration file (found from the
    files, so an iteration committed just before a kill is kept even when the
    index does not list it yet); the noise of iteration i comes from (seed, i).
    The run then continues exactly as an uninterrupted run would have.
    """

    from ilcrun.config import resolve
    from ilcrun.reader import complete_iterations, open_run

    path = Path(path)
    run = open_run(path)
    if run.status not in ("interrupted", "aborted", "failed"):
        raise IlcrunError(f"{path} has status '{run.status}'; only interrupted, aborted or failed runs resume")
    try:
        raw = yaml.safe_load(run.config_text)
    except yaml.YAMLError:
        raise RunFileError(f"{path}: the config stored in the run cannot be parsed") from None
    cfg = resolve(raw, {}, f"{path}:config", rig_text=run.rig_text)
    profile = profile_from_text(run.rig_text, f"{path}:rig")
    rig = open_driver(profile)
    law, schedule = _prepare(cfg, rig)
    # the iteration files committed so far (the index may lag them by one), within what open_run lists
    done = complete_iterations(path)[:len(run.iterations)]
    rows = [run.metrics(i) for i in done]
    state, outcome = None, ("running", "")
    if done:
        state = run.state(done[-1])
        outcome = (str(rows[-1].get("outcome", "running")), str(rows[-1].get("outcome_reason", "")))
    if done and outcome[0] == "failed" and "u_ff" not in state:
        # the law's update failed after this trial (the trial is on record): resume runs the
        # iteration again from the state before it (its trial repeats: the noise comes from (seed, i))
        done, rows, outcome = done[:-1], rows[:-1], ("running", "")
        state = run.state(done[-1]) if done else None
    rows = [{k: v for k, v in r.items() if k not in ("outcome", "outcome_reason")} for r in rows]
    meta = {k: v for k, v in run.attrs.items() if not k.startswith("versions.")
            and k not in (*FORMAT_ATTRS, "status", "iterations_completed")}
    meta["versions"] = {k[len("versions."):]: v for k, v in run.attrs.items() if k.startswith("versions.")}
    writer = RunWriter.reopen(path, meta, run.config_text, run.rig_text, rows)
    writer.sync = sync_mode(sync, rig)
    if outcome[0] != "running":
        # the run had reached its end (killed before the final index was written)
        try:
            writer.write_index(outcome[0], stop_reason=outcome[1], ended=True)
        finally:
            writer.close()
        g = abs(rig.sensor_gain_per_um)
        return RunResult(path, outcome[0], outcome[1], len(rows), rms_pct=[r["rms_pct"] for r in rows],
                         rms_um=[r["rms_v"] / g for r in rows])
    if not done:
        state = None          # killed during iteration 0: start again
    elif "u_ff" not in state:
        writer.close()
        raise RunFileError(f"{path}: iteration {done[-1]} holds no learning-law state to resume from")
    try:
        writer.write_index("running")     # list an iteration committed just before the kill at once
    except BaseException:
        writer.close()
        raise
    return _loop(cfg, rig, writer, law, schedule, start=len(done), state=state, progress=progress)


def _meta(cfg: dict, rig, schedule) -> dict:
    stroke = schedule.stroke_um
    nf_v = rig.noise_floor_v
    g = abs(rig.sensor_gain_per_um)
    return {
        "name": cfg["name"], "seed": cfg["seed"], "iterations_planned": cfg["iterations"] + 1,
        "fs_hz": rig.fs_hz, "stroke_um": stroke, "sensor_gain_v_per_um": rig.sensor_gain_per_um,
        "sensor_units": rig.sensor_units,
        "law": cfg["controller"]["law"], "rig_name": rig.profile["name"],
        "noise_floor_v": nf_v if nf_v is not None else math.nan,
        "noise_floor_um": nf_v / g if nf_v is not None else math.nan,
        "noise_floor_pct": 100 * nf_v / g / stroke if nf_v is not None else math.nan,
    }


def trial_feedback(law, rig):
    """The feedback closed inside the trial: the law's own, else the rig's fixed one (unless the law declines it)."""
    if law.feedback is not None:
        return law.feedback
    return rig.fixed_feedback if getattr(law, "rig_feedback", True) else None


def _loop(cfg, rig, writer: RunWriter, law, schedule, *, start: int, state, progress) -> RunResult:
    feedback = trial_feedback(law, rig)
    wd = Watchdog(**cfg["watchdog"])
    stroke = schedule.stroke_um
    n_total = cfg["iterations"] + 1
    rms_v = [r["rms_v"] for r in writer.rows]
    rms_pct = [r["rms_pct"] for r in writer.rows]
    ref_ids = [int(r.get("reference_id", 0)) for r in writer.rows]
    status, reason = "completed", ""
    task = schedule.task(start)
    if state is None:
        state = law.start(task)
    intr = _Interrupts()
    try:
        with intr:
            i = start
            while i < n_total:
                u_ff = np.asarray(state["u_ff"], float)
                trial = rig.run_task(task, u_ff, feedback=feedback, rng=rng_for(cfg["seed"], i),
                                     channels_ff=law.channel_feedforward(state))
                e = schedule.error(task, trial.y)
                rec = Record(u=trial.u, u_ff=u_ff, y=trial.y, e=e, channels=trial.channels)
                m = iteration_metrics(e, rig, stroke)
                m.update(clipped=trial.clipped, saturated=trial.saturated, reference_id=task.reference_id)
                m.update(rig.extra_metrics(task, trial, e))
                rms_v.append(m["rms_v"])
                rms_pct.append(m["rms_pct"])
                ref_ids.append(task.reference_id)
                seg = reference_segment_start(ref_ids)
                reason = wd.check(i - seg, rms_v[seg:], rec, max(trial.clipped, trial.saturated),
                                  trial.clipped) or ""
                is_conv = converged(cfg, rms_v, rms_pct, rig.noise_floor_v)
                # the run's own outcome after iteration i (Ctrl-C aside), stored with the iteration
                if reason:
                    status = "diverged"
                elif i + 1 >= n_total or (is_conv and cfg["convergence"]["stop"]):
                    status = "converged" if is_conv else "completed"
                else:
                    status = "running"
                arrays = {"t": task.t_s, "r": task.r, "r_um": task.r_um, "u": trial.u, "u_ff": u_ff,
                          "y": trial.y, "e": e}
                next_state, next_task = None, None
                if not reason:
                    next_task = schedule.task(i + 1)
                    try:
                        next_state = law.update(state, task, rec, next_task)
                    except Exception as exc:
                        # the trial is recorded before the error goes up: nothing measured is lost
                        with intr.protect():
                            writer.write_iteration(i, arrays, m, {}, trial.channels, outcome=("failed", _failure(exc)))
                        raise
                    m.update(law.extra_metrics(next_state))
                with intr.protect():
                    writer.write_iteration(i, arrays, m, next_state if next_state is not None else {}, trial.channels,
                                           outcome=(status, reason))
                    if status == "running" and intr.requested:
                        status, reason = "aborted", "stopped by Ctrl-C after the iteration in progress"
                    writer.write_index(status, stop_reason=reason, ended=status != "running")
                if progress is not None:
                    progress(i, n_total, m)
                if status != "running":
                    break
                state, task = next_state, next_task
                i += 1
            else:
                status = "completed"
                writer.write_index(status, stop_reason=reason, ended=True)
    except KeyboardInterrupt:
        status, reason = "aborted", "stopped at once by a second Ctrl-C"
        _try_index(writer, status, reason)
    except DiskFull as exc:
        _try_index(writer, "failed", "disk full")
        raise EnvironmentProblem(
            f"{exc}; the run stopped with {len(writer.rows)} complete iterations, which stay readable "
            f"(free some space, then: ilcrun experiment --resume {writer.path})") from None
    except Exception as exc:
        _try_index(writer, "failed", _failure(exc))
        raise
    finally:
        writer.close()
    return RunResult(writer.path, status, reason, len(writer.rows), rms_pct=rms_pct,
                     rms_um=[v / abs(rig.sensor_gain_per_um) for v in rms_v])


def _failure(exc: Exception) -> str:
    """The stop reason a run that failed with ``exc`` records."""
    return f"error while running: {exc}" if isinstance(exc, IlcrunError) else f"{type(exc).__name__}: {exc}"


def _try_index(writer: RunWriter, status: str, reason: str):
    """Record a final status if the disk lets us; the last good index stays otherwise."""
    try:
        writer.write_index(status, stop_reason=reason, ended=True)
    except (IlcrunError, OSError):
        pass
