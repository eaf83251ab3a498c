"""Run an experiment into a run file: the runner's loop with the run-file writer subscribed.

:mod:`ilcrun.runner` owns the loop and knows no file; :mod:`ilcrun.store` writes run
files and knows no loop. This module joins them: :func:`run_experiment` creates the run
file and subscribes its writer (:class:`RecordRun`) to the loop's events,
:func:`resume_experiment` reads back what a stopped run left on disk and continues it.
"""

from __future__ import annotations

import copy
from pathlib import Path

from ilcrun.drivers.profile import load_profile, profile_from_text
from ilcrun.errors import EnvironmentProblem, IlcrunError, RunFileError
from ilcrun.runfile import FORMAT_ATTRS, NEXUS_ATTRS
from ilcrun.runner import (Iteration, RunResult, Stopped, config_text, prepare, run_loop, run_meta,
                           show_progress)
from ilcrun.store import SYNC_MODES, DiskFull, RunWriter


class RecordRun:
    """The subscriber that writes the run file: each iteration and the index (:class:`RunWriter`).

    It closes the writer on :class:`~ilcrun.runner.Stopped`, after the final index."""

    def __init__(self, writer: RunWriter):
        self.writer = writer
        self.ended = False

    def __call__(self, ev):
        if isinstance(ev, Iteration):
            self.writer.write_iteration(ev.i, ev.arrays, ev.metrics, ev.state, ev.trial.channels, outcome=ev.outcome)
            self.ended = ev.status != "running"
            self.writer.write_index(ev.status, stop_reason=ev.reason, ended=self.ended)
        elif isinstance(ev, Stopped):
            try:
                if not self.ended:
                    status, reason = ev.result.status, ev.result.stop_reason
                    if isinstance(ev.error, DiskFull):
                        reason = "disk full"
                    try:
                        self.writer.write_index(status, stop_reason=reason, ended=True)
                    except (IlcrunError, OSError):
                        if ev.error is None and status not in ("aborted", "failed"):
                            raise      # else the last good index stays
            finally:
                self.writer.close()


def sync_mode(sync: str, info) -> str:
    """The sync mode of a run on a driver with ``info``: ``auto`` becomes "none" on simulated rigs,
    "iteration" elsewhere."""
    if sync == "auto":
        return "none" if info.simulated else "iteration"
    if sync not in SYNC_MODES:
        raise IlcrunError(f"sync must be auto or one of {', '.join(SYNC_MODES)}, not '{sync}'")
    return sync


def _subscribers(writer, progress, extra) -> list:
    subs = [RecordRun(writer)]
    if progress is not None:
        subs.append(show_progress(progress))
    return subs + list(extra)


def _units(prep, profile) -> dict:
    """The units the writer gives the law's state entries and extra metrics (the law's ``units``)
    and the driver's extra channels (the driver class's ``channel_units``)."""
    from ilcrun.drivers import driver_class

    return {"law_units": getattr(prep.law, "units", None),
            "channel_units": getattr(driver_class(profile["driver"]), "channel_units", None)}


def _disk_full(exc: DiskFull, writer: RunWriter) -> EnvironmentProblem:
    """A full disk met by ``writer``: one line that says what survived and how to go on."""
    return EnvironmentProblem(
        f"{exc}; the run stopped with {len(writer.rows)} complete iterations, which stay readable "
        f"(free some space, then: ilcrun experiment --resume {writer.path})")


def _recorded(cfg, profile, prep, writer, meta, progress, subscribers, **where) -> RunResult:
    """The loop with the writer subscribed; a full disk ends as one :class:`EnvironmentProblem`."""
    try:
        return run_loop(cfg, profile, prep, writer.path, meta, _subscribers(writer, progress, subscribers), **where)
    except DiskFull as exc:
        raise _disk_full(exc, writer) from None


def run_experiment(cfg: dict, out, *, force: bool = False, progress=None, sync: str = "auto",
                   subscribers=()) -> RunResult:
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
        in flight; the mode decides what a power loss can take.
        "auto": "iteration" on hardware (nothing committed is lost), "none" on simulated rigs
        (their runs repeat exactly from the config; flushing is left to the OS).
    subscribers : iterable of callables
        Each is called with every event of the loop (:class:`~ilcrun.runner.Started`,
        :class:`~ilcrun.runner.Iteration`, :class:`~ilcrun.runner.Stopped`), after the run-file
        writer and the progress display.

    Everything the run needs is checked before the run file is created
    (:func:`ilcrun.runner.prepare`): a config the driver cannot run leaves no file behind.
    """
    profile, rig_text = load_profile(cfg["_rig_path"])
    prep = prepare(cfg, profile)
    meta = run_meta(cfg, prep)
    writer = RunWriter.create(out, meta, config_text(cfg), rig_text, force=force, sync=sync_mode(sync, prep.info),
                              **_units(prep, profile))
    return _recorded(cfg, profile, prep, writer, meta, progress, subscribers, start=0, state=None, rows=[])


def resume_experiment(path, *, progress=None, sync: str = "auto", subscribers=()) -> RunResult:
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
    cfg = resolve(copy.deepcopy(run.config), {}, f"{path}:config", rig_text=run.rig_text)
    profile = profile_from_text(run.rig_text, f"{path}:rig")
    prep = prepare(cfg, profile)
    # the iteration files committed so far (the index may lag them by one), within what open_run lists
    done = complete_iterations(path, run.run_id)[:len(run.iterations)]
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
            and k not in (*FORMAT_ATTRS, *NEXUS_ATTRS, "status", "iterations_completed")}
    meta["versions"] = {k[len("versions."):]: v for k, v in run.attrs.items() if k.startswith("versions.")}
    writer = RunWriter.reopen(path, meta, run.config_text, run.rig_text, rows, **_units(prep, profile))
    writer.sync = sync_mode(sync, prep.info)
    if outcome[0] != "running":
        # the run had reached its end (killed before the final index was written)
        try:
            writer.write_index(outcome[0], stop_reason=outcome[1], ended=True)
        except DiskFull as exc:
            raise _disk_full(exc, writer) from None
        finally:
            writer.close()
        g = abs(prep.info.sensor_gain_per_um)
        return RunResult(path, outcome[0], outcome[1], len(rows), rms_pct=[r["rms_pct"] for r in rows],
                         rms_um=[r["rms_v"] / g for r in rows], rows=rows, meta=meta)
    if not done:
        state = None          # killed during iteration 0: start again
    elif "u_ff" not in state:
        writer.close()
        raise RunFileError(f"{path}: iteration {done[-1]} holds no learning-law state to resume from")
    try:
        writer.write_index("running")     # list an iteration committed just before the kill at once
    except BaseException as exc:
        writer.close()
        if isinstance(exc, DiskFull):
            raise _disk_full(exc, writer) from None
        raise
    return _recorded(cfg, profile, prep, writer, meta, progress, subscribers,
                     start=len(done), state=state, rows=list(writer.rows))
