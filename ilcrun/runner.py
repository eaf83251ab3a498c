"""The runner: the only loop.

    tasks -> law -> limited(driver) -> metrics -> watchdog -> events -> law

It owns the stop rules (convergence, iteration count), the watchdog (divergence
and safety aborts), Ctrl-C handling and resume. Before the first trial it builds
the run's tasks and the law's :class:`~ilcrun.controllers.base.Problem` from the
config and the driver's declared info, and refuses what the driver cannot do (a
feedback law on a driver that cannot close one). It opens the driver in a
``with`` block (so it is always closed) and runs every trial through the limit
check (:func:`ilcrun.drivers.limits.limited`).

The loop reports what happens as events - :class:`Started`, one :class:`Iteration`
per iteration, :class:`Stopped` - to its subscribers: the run-file writer, the
progress display, a sweep's summary, the caller's own. It knows no file: writing the
run file is a subscriber's work, and :func:`ilcrun.experiment.run_experiment` joins
the loop and the writer.
"""

from __future__ import annotations

import math
import signal as _signal
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ilcrun.config.experiment import config_location
from ilcrun.config.schema import _path_str
from ilcrun.controllers import Record, make_law
from ilcrun.drivers import Trial, driver_info, make_driver
from ilcrun.drivers.limits import limited
from ilcrun.drivers.profile import load_profile, profile_location
from ilcrun.errors import ConfigError, IlcrunError
from ilcrun.problem import DriverInfo, FeedbackLaw, Problem, Task
from ilcrun.tasks import make_tasks


def iteration_metrics(e_v: np.ndarray, info, stroke_um: float) -> dict:
    """RMS and MAX of an error record in sensor units (``_v``), um and % of stroke."""
    e_v = np.asarray(e_v, float)
    rms_v = max_v = 0.0
    if e_v.size:
        w = np.square(e_v)                  # e_v ** 2, then |e_v| in the same array
        rms_v = float(np.sqrt(np.mean(w)))
        max_v = float(np.max(np.abs(e_v, out=w) if np.ndim(w) else np.abs(e_v)))
    g = abs(info.sensor_gain_per_um)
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
    """What :func:`run_experiment` returns (and :class:`Stopped` carries).

    ``rows``: the metrics of every iteration on record (``{"iteration": i, "rms_pct": ...}``,
    including those before a resume); ``meta``: the run's attributes (name, seed, rig, law,
    noise floor, ...).
    """

    path: Path
    status: str
    stop_reason: str
    iterations: int
    rms_pct: list = field(default_factory=list)
    rms_um: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        return 0 if self.status in ("completed", "converged") else 1


# -- events ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Started:
    """The loop starts: at iteration ``start`` (0, or where a resumed run continues) of ``n_total``.

    ``rows``: the metrics of the iterations already on record (a resumed run's)."""

    path: Path
    meta: dict
    n_total: int
    start: int
    rows: tuple = ()


@dataclass(frozen=True)
class Iteration:
    """Iteration ``i`` ran and was learned from.

    ``arrays``: the records of the iteration file (``t, r, r_um, u, u_ff, y, e``);
    ``metrics``: its numbers (RMS, MAX, clipped, ..., the law's and the task's extras);
    ``state``: the law's state for the next iteration ({} when the run stops here or the
    law failed); ``outcome``: (status, reason) of the run after it, stored with the
    iteration; ``status``/``reason``: the run's status after it (the outcome, or
    ``aborted`` after a Ctrl-C).
    """

    i: int
    n_total: int
    task: Task
    trial: Trial
    arrays: dict
    metrics: dict
    state: dict
    outcome: tuple
    status: str
    reason: str


@dataclass(frozen=True)
class Stopped:
    """The loop ended; ``result`` is what :func:`run_experiment` returns (``error``: the exception
    that ended it, re-raised after the event, or None)."""

    result: RunResult
    error: BaseException | None = None


def show_progress(progress):
    """A subscriber calling ``progress(i, n_total, metrics)`` after every iteration."""
    def on(ev):
        if isinstance(ev, Iteration):
            progress(ev.i, ev.n_total, ev.metrics)
    return on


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


def config_text(cfg: dict) -> str:
    """The resolved config as stored in the run file (and hashed to name a sweep's point)."""
    public = {k: v for k, v in cfg.items() if not k.startswith("_")}
    return yaml.safe_dump(public, sort_keys=False)


def check_experiment(cfg: dict) -> None:
    """Every check run_experiment makes before the first trial (rig, law, tasks, the driver's
    feedback capability), without running and without opening the driver."""
    profile, _ = load_profile(cfg["_rig_path"])
    prepare(cfg, profile)


@dataclass
class Prepared:
    """What a run needs before its first trial: the driver's info, the tasks, the problem, the
    law and the feedback the driver closes in each trial."""

    info: DriverInfo
    tasks: object
    problem: Problem
    law: object
    feedback: FeedbackLaw | None


def make_problem(profile: dict, tasks=(), info: DriverInfo | None = None) -> Problem:
    """The problem of a run on a validated rig profile: the driver's declared info (the driver
    is not constructed), the profile's ``model`` and ``feedback`` sections, its name and key
    locations."""
    fb = profile.get("feedback")
    return Problem(tuple(tasks), info or driver_info(profile), model=profile.get("model"),
                   feedback=None if not fb else FeedbackLaw(tuple(map(float, fb["b"])), tuple(map(float, fb["a"]))),
                   rig_name=profile["name"], locate=lambda key: profile_location(profile, key))


def trial_feedback(law, problem: Problem) -> FeedbackLaw | None:
    """The feedback closed inside the trial: the law's own, else the rig's fixed one (unless the law declines it)."""
    if law.feedback is not None:
        return law.feedback
    return problem.feedback if getattr(law, "rig_feedback", True) else None


def prepare(cfg: dict, profile: dict) -> Prepared:
    """The tasks, the problem and the law of a run, checked against each other and against the
    driver's declared info before any trial (the driver is not opened).

    An error of the tasks (a record of no or too many samples), of the law (its design, or
    the preflight against the tasks) or of its feedback is located in the config: at the key it
    names, else at the ``controller`` section.
    """
    info = driver_info(profile)
    try:
        tasks = make_tasks(cfg, info)
        problem = make_problem(profile, tasks.distinct_tasks(cfg["iterations"] + 1), info)
        law = make_law(cfg["controller"], problem)
        law.preflight(problem.tasks)
        feedback = _check_feedback(cfg, profile, law, trial_feedback(law, problem), info)
    except IlcrunError as exc:
        if exc.where is None:
            exc.where = config_location(cfg, exc.key or ("controller",))
        raise
    return Prepared(info, tasks, problem, law, feedback)


def _check_feedback(cfg, profile, law, feedback, info):
    """Refuse a feedback law the driver cannot close inside the trial; a zero one is left out."""
    if feedback is None or info.can_feedback:
        return feedback
    if feedback.is_zero:
        return None
    if law.feedback is not None:
        key = ("controller", "feedback_gain") if "feedback_gain" in cfg["controller"] else ("controller", "law")
        raise ConfigError(f"{_path_str(key)}: law '{cfg['controller']['law']}' closes a feedback law inside the "
                          f"trial, but driver '{profile['driver']}' cannot (it runs open loop){_no_feedback_hint(profile)}",
                          key=key)
    raise ConfigError(f"feedback: rig '{profile['name']}' has a fixed feedback controller, but driver "
                      f"'{profile['driver']}' cannot close one inside the trial{_no_feedback_hint(profile)}",
                      where=profile_location(profile, ("feedback",)))


def _no_feedback_hint(profile) -> str:
    """What a profile whose driver could close feedback in another mode says about it (the driver's
    ``feedback_hint(profile)``), or nothing."""
    from ilcrun.drivers import driver_class

    hint = getattr(driver_class(profile["driver"]), "feedback_hint", None)
    text = hint(profile) if hint is not None else ""
    return f": {text}" if text else ""


def run_meta(cfg: dict, prep: "Prepared") -> dict:
    """The run's attributes (name, seed, rig, law, sample rate, stroke, noise floor)."""
    info = prep.info
    stroke = prep.tasks.stroke_um
    nf_v = info.noise_floor
    g = abs(info.sensor_gain_per_um)
    return {
        "name": cfg["name"], "seed": cfg["seed"], "iterations_planned": cfg["iterations"] + 1,
        "fs_hz": info.fs_hz, "stroke_um": stroke, "sensor_gain_v_per_um": info.sensor_gain_per_um,
        "sensor_units": info.sensor_units,
        "law": cfg["controller"]["law"], "rig_name": prep.problem.rig_name,
        "noise_floor_v": nf_v if nf_v is not None else math.nan,
        "noise_floor_um": nf_v / g if nf_v is not None else math.nan,
        "noise_floor_pct": 100 * nf_v / g / stroke if nf_v is not None else math.nan,
    }


def _emit(subscribers, ev):
    for sub in subscribers:
        sub(ev)


def run_loop(cfg: dict, profile: dict, prep: Prepared, path, meta: dict, subscribers, *, start: int = 0,
             state: dict | None = None, rows: list = ()) -> RunResult:
    """The loop over iterations ``start ..``: opens the driver, runs, reports events, always closes.

    ``prep``: :func:`prepare` of ``cfg`` on ``profile``; ``path``: the run's name in the events
    and the result; ``meta``: :func:`run_meta`; ``subscribers``: callables, each called with every
    event in order. A resumed run passes the iteration it continues at (``start``), the law's
    state for it and the metrics rows already on record; ``state`` None starts the law afresh.
    An exception that ends the loop (a subscriber's too) is re-raised after :class:`Stopped`.
    """
    rows = list(rows)
    info, tasks, law, feedback = prep.info, prep.tasks, prep.law, prep.feedback
    wd = Watchdog(**cfg["watchdog"])
    stroke = tasks.stroke_um
    n_total = cfg["iterations"] + 1
    g = abs(info.sensor_gain_per_um)
    rms_v = [r["rms_v"] for r in rows]
    rms_pct = [r["rms_pct"] for r in rows]
    ref_ids = [int(r.get("reference_id", 0)) for r in rows]
    status, reason, error = "completed", "", None

    def result():
        return RunResult(Path(path), status, reason, len(rows), rms_pct=list(rms_pct),
                         rms_um=[v / g for v in rms_v], rows=list(rows), meta=meta)

    intr = _Interrupts()
    try:
        _emit(subscribers, Started(Path(path), meta, n_total, start, tuple(rows)))
        task = tasks.task(start)
        if state is None:
            state = law.start(task)
        with intr, limited(make_driver(profile, seed=cfg["seed"])) as driver:
            i = start
            while i < n_total:
                u_ff = np.asarray(state["u_ff"], float)
                trial = driver.trial(u_ff, task, feedback=feedback, channels=law.channel_feedforward(state) or None)
                e = tasks.error(task, trial.y)
                rec = Record(u=trial.u, u_ff=u_ff, y=trial.y, e=e, channels=trial.channels)
                m = iteration_metrics(e, info, stroke)
                m.update(clipped=trial.clipped, saturated=trial.saturated, reference_id=task.reference_id)
                m.update(tasks.metrics(task, trial.y))
                rms_v.append(m["rms_v"])
                rms_pct.append(m["rms_pct"])
                ref_ids.append(task.reference_id)
                seg = reference_segment_start(ref_ids)
                reason = wd.check(i - seg, rms_v[seg:], rec, max(trial.clipped, trial.saturated),
                                  trial.clipped) or ""
                is_conv = converged(cfg, rms_v, rms_pct, info.noise_floor)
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
                    next_task = tasks.task(i + 1)
                    try:
                        next_state = law.update(state, task, rec, next_task)
                    except Exception as exc:
                        # the trial is recorded before the error goes up: nothing measured is lost
                        status, reason = "failed", _failure(exc)
                        with intr.protect():
                            _emit(subscribers, Iteration(i, n_total, task, trial, arrays, m, {}, (status, reason),
                                                         status, reason))
                        rows.append({"iteration": i, **m})
                        raise
                    m.update(law.extra_metrics(next_state))
                outcome = (status, reason)
                if status == "running" and intr.requested:
                    status, reason = "aborted", "stopped by Ctrl-C after the iteration in progress"
                with intr.protect():
                    _emit(subscribers, Iteration(i, n_total, task, trial, arrays, m,
                                                 next_state if next_state is not None else {}, outcome,
                                                 status, reason))
                rows.append({"iteration": i, **m})
                if status != "running":
                    break
                state, task = next_state, next_task
                i += 1
            else:
                status = "completed"
    except KeyboardInterrupt:
        status, reason = "aborted", "stopped at once by a second Ctrl-C"
    except Exception as exc:
        if status != "failed":
            status, reason = "failed", _failure(exc)
        error = exc
    finally:
        _emit(subscribers, Stopped(result(), error))
    if error is not None:
        raise error
    return result()


def _failure(exc: Exception) -> str:
    """The stop reason a run that failed with ``exc`` records."""
    return f"error while running: {exc}" if isinstance(exc, IlcrunError) else f"{type(exc).__name__}: {exc}"
