"""The run writer against the two ways a run's files can go: another process forcing its way
in (``--force`` on a live run, or the folder removed under the writer), and a full disk at
each of the writer's write points (on a small tmpfs mounted by the test)."""

from __future__ import annotations

import errno
import math
import os
import shutil
import subprocess
import sys
import threading
import time

import h5py
import numpy as np
import pytest

from ilcrun import load_config, open_run, run_experiment
from ilcrun.errors import EXIT_BAD_INPUT, EXIT_ENVIRONMENT, EnvironmentProblem
from ilcrun.runfile import iteration_dir, iteration_path, lock_path
from ilcrun.runner import Iteration
from ilcrun.store import DiskFull, RunRemoved

from conftest import CONFIGS, ROOT

CONFIG = CONFIGS / "lee2008-scilc-bsn.yaml"
N = 12                                     # iterations of the short runs here (N + 1 files)


def _cfg(n=N):
    return load_config(CONFIG, [f"iterations={n}"])


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _iteration(path, i):
    with h5py.File(iteration_path(path, i), "r") as f:
        out = {k: f[k][()].tobytes() for k in f if isinstance(f[k], h5py.Dataset)}
        out.update({f"state/{k}": f["state"][k][()].tobytes() for k in f.get("state", {})})
        out.update({f"attr/{k}": np.asarray(v).tobytes() for k, v in f.attrs.items() if k != "run_id"})
    return out


def assert_same_run(a, b):
    """Bit-identical iteration files and the same index (times aside)."""
    ra, rb = open_run(a), open_run(b)
    assert (ra.status, len(ra.iterations)) == (rb.status, len(rb.iterations))
    for i in range(len(ra.iterations)):
        assert _iteration(a, i) == _iteration(b, i), f"iteration {i}"
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        for k in set(fa.attrs) | set(fb.attrs):
            if not k.endswith("_utc") and k != "run_id":     # the run's identity and times
                assert np.asarray(fa.attrs[k]).tobytes() == np.asarray(fb.attrs[k]).tobytes(), k
        for k in fa["summary"]:
            assert fa["summary"][k][:].tobytes() == fb["summary"][k][:].tobytes(), k
        assert list(fa["iterations"]) == list(fb["iterations"])


def _no_temporaries(out):
    names = os.listdir(out.parent) + (os.listdir(iteration_dir(out)) if iteration_dir(out).is_dir() else [])
    return not [n for n in names if n.endswith(".tmp")]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run every other one here is compared with."""
    return run_experiment(_cfg(), tmp_path_factory.mktemp("ref") / "ref.h5").path


def _at_iteration(k, action):
    """A subscriber that calls ``action()`` once, after iteration k is recorded."""
    def sub(ev):
        if isinstance(ev, Iteration) and ev.i == k:
            action()
    return sub


# -- --force and a live writer --------------------------------------------------------------------------

def test_force_refuses_a_live_run_10_of_10(tmp_path, cli):
    """The writer is held open (after iteration k, from the first to the last, twice over)
    while ``--force`` tries to overwrite the run: each time it is refused with exit 2 naming
    the writer's process, and the live run then completes, equal to an uninterrupted one."""
    n = 4
    reference = run_experiment(_cfg(n), tmp_path / "ref.h5").path
    for j in range(10):
        out = tmp_path / f"live{j}.h5"
        held, release = threading.Event(), threading.Event()

        def hold():
            held.set()
            release.wait(30)

        result = {}
        t = threading.Thread(target=lambda: result.update(
            r=run_experiment(_cfg(n), out, subscribers=[_at_iteration(j % (n + 1), hold)])))
        t.start()
        try:
            assert held.wait(30)
            code, _, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=2", "-q", "--force")
        finally:
            release.set()
            t.join(30)
        assert code == EXIT_BAD_INPUT, err
        assert len(err.strip().splitlines()) == 1 and f"process {os.getpid()}" in err, err
        assert result["r"].status == open_run(reference).status
        assert_same_run(out, reference)


def test_force_race_between_two_processes(tmp_path):
    """The race as a user makes it: a run going on, the same command again with ``--force``."""
    out = tmp_path / "f.h5"
    args = [sys.executable, "-m", "ilcrun", "experiment", str(CONFIG), "--out", str(out), "-q",
            "--set", "iterations=100000", "--set", "watchdog.rise_over_best=null"]
    first = subprocess.Popen(args, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=_env(), cwd=ROOT)
    try:
        t0 = time.monotonic()
        while not iteration_path(out, 2).exists():
            assert first.poll() is None and time.monotonic() - t0 < 60
            time.sleep(0.01)
        second = subprocess.run(args + ["--force"], capture_output=True, text=True, env=_env(), cwd=ROOT,
                                timeout=60)
        assert first.poll() is None                  # still running
    finally:
        first.send_signal(2)                         # Ctrl-C: the run ends 'aborted' after its iteration
        out1, err1 = first.communicate(timeout=60)
    assert second.returncode == EXIT_BAD_INPUT, second.stderr
    assert second.stderr.strip() == (f"ilcrun: error: {out} is being written by process {first.pid}: "
                                     f"--force overwrites only a run whose writer has stopped")
    assert first.returncode == 1 and "aborted" in out1, err1
    run = open_run(out)
    files = sorted(n for n in os.listdir(iteration_dir(out)) if n.endswith(".h5"))
    assert run.status == "aborted" and len(run.iterations) == len(files) >= 3
    assert run.damaged() == []                       # every iteration file there and whole


def test_force_overwrites_a_stopped_run(tmp_path, cli):
    out = tmp_path / "old.h5"
    assert cli("experiment", CONFIG, "--out", out, "--set", "iterations=3", "-q")[0] == 0
    code, _, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=1", "-q", "--force")
    assert code == 0, err
    assert len(open_run(out).iterations) == 2


@pytest.mark.parametrize("how", ["folder", "replaced", "files"])
def test_a_writer_whose_run_is_removed_says_so(tmp_path, how):
    """The run's folder removed, replaced by another run's, or its iteration files deleted under
    a live writer: the writer stops with exit 3 and one line (no 'completed'), and never writes
    into the run that replaced its own."""
    out = tmp_path / "gone.h5"

    def remove():
        if how == "files":
            for i in range(3):
                os.remove(iteration_path(out, i))
            return
        os.remove(out)
        shutil.rmtree(iteration_dir(out))
        if how == "replaced":
            iteration_dir(out).mkdir()
            lock_path(out).write_text("1\n")
            out.write_bytes(b"another run")

    with pytest.raises(RunRemoved) as exc:
        run_experiment(_cfg(), out, subscribers=[_at_iteration(3, remove)])
    assert exc.value.exit_code == EXIT_ENVIRONMENT and "\n" not in str(exc.value)
    assert ("3 iteration files" if how == "files" else "removed or replaced") in str(exc.value)
    if how == "replaced":
        assert out.read_bytes() == b"another run" and sorted(os.listdir(iteration_dir(out))) == ["lock"]
    if how == "folder":
        assert not out.exists() and not iteration_dir(out).exists()


# -- a full disk -----------------------------------------------------------------------------------------

PAGE = 4096


@pytest.fixture
def disk(tmp_path):
    """A 3 MB tmpfs, mounted for the test (root only; skipped where mounting is not allowed)."""
    d = tmp_path / "disk"
    d.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount command")
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(d)], capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {p.stderr.strip()}")
    try:
        yield d
    finally:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


class Filler:
    """A file that takes all the space of ``disk`` but ``leave`` bytes (whole pages)."""

    def __init__(self, disk):
        self.path = disk / "filler"

    def fill(self, leave=0):
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        try:
            chunk = b"\xff" * (256 * 1024)
            while True:
                try:
                    os.write(fd, chunk)
                except OSError as exc:
                    assert exc.errno == errno.ENOSPC
                    break
            os.ftruncate(fd, max(0, os.fstat(fd).st_size - math.ceil(leave / PAGE) * PAGE))
        finally:
            os.close(fd)

    def free(self):
        self.path.unlink()


def _stopped_by_full_disk(call):
    with pytest.raises(EnvironmentProblem) as exc:
        call()
    msg = str(exc.value)
    assert exc.value.exit_code == EXIT_ENVIRONMENT and "disk full" in msg and "\n" not in msg, msg
    return msg


@pytest.mark.parametrize("point", ["lock file", "first index"])
def test_disk_full_at_the_start_leaves_nothing(disk, cli, point):
    """No room for the lock file's process id, or for the first index: exit 3, one line, and no
    run folder, run file or temporary file is left; once there is room the same command runs."""
    filler = Filler(disk)
    filler.fill(leave=0 if point == "lock file" else PAGE)      # a page: the lock file's
    out = disk / "runs" / "r.h5"
    code, _, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=2", "-q")
    assert code == EXIT_ENVIRONMENT and "disk full" in err and len(err.strip().splitlines()) == 1, err
    assert ("lock file" in err) == (point == "lock file"), err
    assert os.listdir(out.parent) == []
    filler.free()
    code, _, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=2", "-q")
    assert code == 0, err


@pytest.mark.parametrize("sync", ["none", "iteration"])
@pytest.mark.parametrize("point", ["iteration file", "index rewrite"])
def test_disk_full_mid_run_then_resume(disk, reference, monkeypatch, point, sync):
    """The disk fills after iteration 4: the next iteration file fails, or it fits and the index
    that follows it fails (the index rewritten after every iteration). Exit 3 with what survived,
    no temporary file, every committed iteration intact; a resume with too little room fails the
    same way; after space is freed, resume gives the uninterrupted run bit for bit."""
    from ilcrun import resume_experiment

    monkeypatch.setattr("ilcrun.store.INDEX_INTERVAL_S", 0.0)
    filler = Filler(disk)
    out = disk / "r.h5"
    k = 4
    one_file = os.path.getsize(iteration_path(reference, 0))
    leave = one_file if point == "index rewrite" else 0
    msg = _stopped_by_full_disk(lambda: run_experiment(
        _cfg(), out, sync=sync, subscribers=[_at_iteration(k, lambda: filler.fill(leave))]))
    done = k + 1 + (point == "index rewrite")
    bad = iteration_path(out, done) if point == "iteration file" else out
    assert f"cannot write {bad} (" in msg, msg
    assert f"{done} complete iterations" in msg and f"--resume {out}" in msg, msg
    assert _no_temporaries(out)
    run = open_run(out)
    assert len(run.iterations) == done and run.status == "interrupted"
    for i in range(done):
        assert _iteration(out, i) == _iteration(reference, i)

    # resume with room for nothing, then for the index but not one more iteration file
    for room in (0, os.path.getsize(out) + PAGE):
        filler.free()
        filler.fill(leave=room)
        msg = _stopped_by_full_disk(lambda: resume_experiment(out, sync=sync))
        assert f"--resume {out}" in msg and _no_temporaries(out), msg
        assert len(open_run(out).iterations) == done
    filler.free()
    assert resume_experiment(out, sync=sync).status == open_run(reference).status
    assert_same_run(out, reference)
    assert _no_temporaries(out)
    assert lock_path(out).read_text() == f"{os.getpid()}\n"     # the id written over the old one


def test_disk_full_in_a_separate_process_then_resume(disk, reference):
    """The command itself on a disk that fills mid-run: exit 3 and one line (no crash inside
    HDF5, no traceback), then '--resume' after freeing space: the uninterrupted run."""
    filler = Filler(disk)
    one_file = os.path.getsize(iteration_path(reference, 0))
    filler.fill(leave=os.path.getsize(reference) + PAGE + 5 * one_file)
    out = disk / "r.h5"
    base = [sys.executable, "-m", "ilcrun", "experiment", "-q"]
    p = subprocess.run(base + [str(CONFIG), "--out", str(out), "--set", f"iterations={N}"],
                       capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=120)
    assert p.returncode == EXIT_ENVIRONMENT, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "disk full" in p.stderr, p.stderr
    assert _no_temporaries(out)
    filler.free()
    p = subprocess.run(base + ["--resume", str(out)], capture_output=True, text=True, env=_env(), cwd=ROOT,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert_same_run(out, reference)


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT])
def test_a_full_disk_or_quota_in_the_write_itself(tmp_path, reference, monkeypatch, code):
    """Without a tmpfs: the write of the sixth iteration file fails with ENOSPC or EDQUOT."""
    real, count = os.write, {"n": 0}

    def write(fd, data):
        if str(iteration_dir(tmp_path / "q.h5")) in os.readlink(f"/proc/self/fd/{fd}"):
            count["n"] += 1
            if count["n"] > 5:
                raise OSError(code, os.strerror(code))
        return real(fd, data)

    monkeypatch.setattr(os, "write", write)
    out = tmp_path / "q.h5"
    msg = _stopped_by_full_disk(lambda: run_experiment(_cfg(), out))
    monkeypatch.undo()
    assert "5 complete iterations" in msg and os.strerror(code) in msg, msg
    assert _no_temporaries(out)
    from ilcrun import resume_experiment

    resume_experiment(out)
    assert_same_run(out, reference)


def test_a_full_disk_met_by_the_flush_at_the_end(tmp_path, reference, monkeypatch):
    """Sync mode "end" flushes the run's files before the final index: a full disk reported
    there (ENOSPC from fsync) stops the run with exit 3 before the index says it ended."""
    import stat

    from ilcrun import resume_experiment

    real = os.fsync

    def fsync(fd):
        if stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    out = tmp_path / "end.h5"
    msg = _stopped_by_full_disk(lambda: run_experiment(_cfg(), out, sync="end"))
    monkeypatch.undo()
    assert f"cannot flush {iteration_path(out, 0)}" in msg and f"{N + 1} complete iterations" in msg, msg
    assert open_run(out).status == "interrupted"
    resume_experiment(out)
    assert_same_run(out, reference)


def test_sweep_summary_on_a_full_disk_leaves_no_temporary_file(disk):
    """The sweep's summary files are written whole or not at all, and say "disk full"."""
    from ilcrun.sweep.execute import _atomic_text

    Filler(disk).fill(leave=PAGE)
    with pytest.raises(EnvironmentProblem, match="^disk full: cannot write .*summary.csv"):
        _atomic_text(disk / "summary.csv", "x" * (4 * PAGE))
    assert os.listdir(disk) == ["filler"]


def test_a_sweep_whose_points_meet_a_full_disk_is_exit_3(tmp_path, cli, monkeypatch):
    """Points that fail on a full disk fail the sweep with exit 3 (the environment), each saying so."""
    import json

    real = os.write
    out = tmp_path / "sw"

    def write(fd, data):
        if str(out) in os.readlink(f"/proc/self/fd/{fd}") and ".h5" in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr(os, "write", write)
    code, _, err = cli("sweep", CONFIGS / "sweeps" / "bsn-half-width.yaml", "--jobs", "1", "--out", out, "--quiet")
    monkeypatch.undo()
    assert code == EXIT_ENVIRONMENT, err
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert rows and all(r["status"] == "failed" and "disk full" in r["error"] for r in rows)


def test_disk_full_is_exit_3_whatever_write_meets_it(cli, monkeypatch, tmp_path):
    """A full disk met outside the run writer (here: the summary printed to a full disk) is
    still one line and exit 3."""
    import click

    def echo(*a, **kw):
        if not kw.get("err"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*a, **kw)

    real = click.echo
    monkeypatch.setattr(click, "echo", echo)
    code, _, err = cli("drivers")
    monkeypatch.undo()
    assert code == EXIT_ENVIRONMENT and err.strip() == "ilcrun: error: disk full: No space left on device"


def test_disk_full_class_is_an_environment_problem():
    assert issubclass(DiskFull, EnvironmentProblem) and issubclass(RunRemoved, EnvironmentProblem)
