"""A reader tells a live writer from a gone one by the run's lock, with no window in between.

Each test holds a writer (:class:`ilcrun.store.RunWriter`, in this process) at one stage of
its life and reads the run there, instead of sleeping and hoping to hit the moment: when the
run folder is being made, before the first index, while the last index is read, after a kill,
and while a resume takes the lock. flock locks belong to open files, so a writer and a
reader in one process see each other as two processes do.
"""

import os

import h5py
import numpy as np
import pytest

from ilcrun import open_run
from ilcrun import reader as reader_mod
from ilcrun.errors import RunFileError
from ilcrun.runfile import iteration_dir, lock_path, writer_alive
from ilcrun.store import RunWriter

META = {"name": "race", "seed": 1}
CONFIG = "name: race\nseed: 1\n"
RIG = "driver: sim\n"


def _iteration(w, i):
    n = 8
    arrays = {k: np.full(n, float(i)) for k in ("t", "r", "r_um", "u", "u_ff", "y", "e")}
    metrics = {"rms_v": 1.0 / (i + 1), "max_v": 1.0, "rms_um": 1.0, "max_um": 1.0, "rms_pct": 1.0,
               "max_pct": 1.0, "clipped": 0, "saturated": 0, "reference_id": 0}
    w.write_iteration(i, arrays, metrics, {"u_ff": np.zeros(n)})


def _open_error(path) -> str:
    with pytest.raises(RunFileError) as exc:
        open_run(path)
    return str(exc.value)


def test_no_reader_sees_the_start_of_a_live_run_as_stopped(tmp_path, monkeypatch):
    """While the writer makes its folder, takes its lock and writes its first index, a reader
    says the run is missing or being started, never "stopped before it started"."""
    out = tmp_path / "start.h5"
    seen = {}
    real_lock, real_index = RunWriter._lock, RunWriter.write_index

    def lock(self, *args, **kw):
        seen["before lock"] = _open_error(out)
        real_lock(self, *args, **kw)
        seen["after lock"] = _open_error(out)

    def write_index(self, status, **kw):
        if "first index" not in seen:
            assert iteration_dir(out).is_dir() and writer_alive(out)
            seen["first index"] = _open_error(out)
        real_index(self, status, **kw)

    monkeypatch.setattr(RunWriter, "_lock", lock)
    monkeypatch.setattr(RunWriter, "write_index", write_index)
    w = RunWriter.create(out, META, CONFIG, RIG)
    assert set(seen) == {"before lock", "after lock", "first index"}
    for stage, msg in seen.items():
        assert "stopped before it started" not in msg, (stage, msg)
    assert "being started by a live process" in seen["first index"]
    assert open_run(out).status == "running"
    w.close()
    assert open_run(out).status == "interrupted"
    assert not list(tmp_path.glob(".*.tmp")), "the temporary run folder is renamed into place"


def test_a_start_whose_writer_is_gone_is_reported_as_stopped(tmp_path):
    out = tmp_path / "gone.h5"
    w = RunWriter.create(out, META, CONFIG, RIG)
    out.unlink()                          # as if the first index had never been written
    assert "being started" in _open_error(out)
    w.close()                             # the writer dies
    assert "stopped before it started" in _open_error(out)
    w2 = RunWriter.create(out, META, CONFIG, RIG)   # the leftover folder is taken over
    assert open_run(out).status == "running"
    w2.close()


def test_a_run_that_ends_after_it_was_opened_is_not_interrupted(tmp_path):
    out = tmp_path / "end.h5"
    w = RunWriter.create(out, META, CONFIG, RIG)
    for i in range(3):
        _iteration(w, i)
        w.write_index("running")
    run = open_run(out)                   # the last "running" index
    w.write_index("completed", stop_reason="iterations done", ended=True)
    w.close()
    assert run.status == "running" and len(run.iterations) == 3
    assert run.iterations[2].e[0] == 2.0
    assert open_run(out).status == "completed"


def test_a_run_that_ends_while_its_index_is_read_is_not_interrupted(tmp_path, monkeypatch):
    """The reader has the "running" index open when the writer writes the final one and exits."""
    out = tmp_path / "end.h5"
    w = RunWriter.create(out, META, CONFIG, RIG)
    _iteration(w, 0)
    w.write_index("running", ended=False)
    real = reader_mod.open_read

    def open_read(p):
        f = real(p)
        if p == out and w._lock_fh is not None:
            w.write_index("completed", ended=True)      # renamed over the file the reader has open
            w.close()
        return f

    monkeypatch.setattr(reader_mod, "open_read", open_read)
    run = open_run(out)
    assert run.attrs["status"] == "running" and run.status == "running"
    monkeypatch.undo()
    assert open_run(out).status == "completed"


def test_a_killed_run_is_interrupted_and_a_resume_that_starts_while_it_is_read_is_live(tmp_path, monkeypatch):
    out = tmp_path / "kill.h5"
    w = RunWriter.create(out, META, CONFIG, RIG)
    _iteration(w, 0)
    w.write_index("running", ended=False)
    w.close()                              # killed: the lock goes, the index still says running
    assert open_run(out).status == "interrupted"
    real = reader_mod.open_read
    resumed = []

    def open_read(p):
        f = real(p)
        if p == out and not resumed:       # the resume takes the lock while the reader reads
            resumed.append(RunWriter.reopen(out, META, CONFIG, RIG, []))
        return f

    monkeypatch.setattr(reader_mod, "open_read", open_read)
    assert open_run(out).status == "running"
    monkeypatch.undo()
    resumed[0].close()
    assert open_run(out).status == "interrupted"


def test_the_lock_file_is_in_the_folder_from_its_first_moment(tmp_path, monkeypatch):
    """When the folder gets its final name, its lock is already held (the folder is renamed into place)."""
    out = tmp_path / "lock.h5"
    real = os.rename
    checked = []

    def rename(src, dst, *a, **kw):
        real(src, dst, *a, **kw)
        if str(dst) == str(iteration_dir(out)):
            checked.append(lock_path(out).exists() and writer_alive(out))

    monkeypatch.setattr(os, "rename", rename)
    w = RunWriter.create(out, META, CONFIG, RIG)
    monkeypatch.undo()
    w.close()
    assert checked == [True]
    with h5py.File(out) as f:
        assert f.attrs["status"] == "running"


def test_a_folder_left_by_a_start_killed_before_its_rename_is_removed_by_the_next_start(tmp_path):
    """A temporary run folder is removed when the process that made it is gone and its lock is
    free; one whose maker still runs (about to lock it) or whose lock is held is left."""
    import fcntl
    import subprocess
    import sys

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True).stdout.strip()
    out = tmp_path / "left.h5"
    dead = tmp_path / f".left.h5.d.{gone}-dead.tmp"
    maker_alive = tmp_path / f".left.h5.d.{os.getpid()}-mine.tmp"
    locked = tmp_path / f".left.h5.d.{gone}-held.tmp"
    other = tmp_path / f".other.h5.d.{gone}-dead.tmp"
    for d in (dead, maker_alive, locked, other):
        d.mkdir()
        (d / "lock").write_text("1\n")
    with open(locked / "lock") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        w = RunWriter.create(out, META, CONFIG, RIG)
        w.close()
    assert not dead.exists() and maker_alive.is_dir() and locked.is_dir() and other.is_dir()
    assert open_run(out).status == "interrupted"


def test_a_reader_testing_the_lock_does_not_make_a_resume_fail(tmp_path, monkeypatch):
    """The reader's shared lock is held for an instant; the resume's exclusive lock waits it out."""
    import fcntl

    out = tmp_path / "probe.h5"
    w = RunWriter.create(out, META, CONFIG, RIG)
    _iteration(w, 0)
    w.write_index("running", ended=False)
    w.close()                                               # killed
    real = fcntl.flock
    probes = []

    def flock(fh, op):
        if op & fcntl.LOCK_EX and not probes:               # a reader tests the lock at this moment
            with open(lock_path(out)) as reader_fh:
                real(reader_fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
                probes.append(op)
                try:
                    return real(fh, op)
                finally:
                    real(reader_fh, fcntl.LOCK_UN)
        return real(fh, op)

    monkeypatch.setattr(fcntl, "flock", flock)
    w2 = RunWriter.reopen(out, META, CONFIG, RIG, [])
    monkeypatch.undo()
    assert probes and writer_alive(out)
    with pytest.raises(Exception, match="being written by (another process|process [0-9]+)"):
        RunWriter.reopen(out, META, CONFIG, RIG, [])        # a live writer still refuses a second one
    w2.close()


def test_a_reader_testing_the_lock_does_not_make_force_refuse_a_stopped_run(tmp_path, monkeypatch):
    """--force on a stopped run while a reader tests its lock: the removal waits the instant out."""
    import fcntl

    out = tmp_path / "probe.h5"
    w = RunWriter.create(out, META, CONFIG, RIG)
    _iteration(w, 0)
    w.write_index("completed", ended=True)
    w.close()
    real = fcntl.flock
    probes = []

    def flock(fh, op):
        if op & fcntl.LOCK_EX and not probes:               # a reader tests the lock at this moment
            with open(lock_path(out)) as reader_fh:
                real(reader_fh, fcntl.LOCK_SH | fcntl.LOCK_NB)
                probes.append(op)
                try:
                    return real(fh, op)
                finally:
                    real(reader_fh, fcntl.LOCK_UN)
        return real(fh, op)

    monkeypatch.setattr(fcntl, "flock", flock)
    w2 = RunWriter.create(out, META, CONFIG, RIG, force=True)
    monkeypatch.undo()
    assert probes and writer_alive(out)
    w2.close()
