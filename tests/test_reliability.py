"""Crash safety, resume, Ctrl-C, live runs, damaged files and a full disk."""

from __future__ import annotations

import errno
import os
import random
import shutil
import signal
import stat
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np
import pytest

from ilcrun import load_config, open_run, resume_experiment, run_experiment
from ilcrun.errors import RunFileError
from ilcrun.reader import complete_iterations
from ilcrun.runfile import iteration_dir
from ilcrun.store import RunWriter

from conftest import CONFIGS, ROOT

CONFIG = CONFIGS / "lee2008-scilc-bsn.yaml"
# A run that goes on until the test stops it. Lee's SCILC error creeps up over ~1300
# iterations until the rise-over-best watchdog stops it (about 2 s here), so a slow host
# could see "diverged" before the test's signal: that rule is off for these runs.
ENDLESS = ("iterations=100000", "watchdog.rise_over_best=null")
ARRAYS = ("t", "r", "r_um", "u", "u_ff", "y", "e")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _start(out, *sets, env=None, options=()):
    args = [sys.executable, "-m", "ilcrun", "experiment", str(CONFIG), "--out", str(out), "-q", *options]
    for s in sets:
        args += ["--set", s]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**_env(), **(env or {})}, cwd=ROOT)


def _files(out) -> int:
    d = iteration_dir(out)
    try:
        return sum(1 for n in os.listdir(d) if n.endswith(".h5") and not n.startswith("."))
    except FileNotFoundError:
        return 0


def _wait_files(proc, out, k, timeout=60.0):
    t0 = time.monotonic()
    while _files(out) < k:
        if proc.poll() is not None or time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.002)
    return True


def _iteration_bytes(path, i):
    with h5py.File(iteration_dir(path) / f"{i:05d}.h5", "r") as f:
        out = {k: f[k][:].tobytes() for k in ARRAYS}
        out.update({f"state/{k}": f["state"][k][()].tobytes() for k in f["state"]})
        out.update({f"attr/{k}": np.asarray(v).tobytes() for k, v in f.attrs.items()})
    return out


def _index(path):
    with h5py.File(path, "r") as f:
        attrs = {k: np.asarray(v).tobytes() for k, v in f.attrs.items() if not k.endswith("_utc")}
        data = {k: f[k][()] for k in ("config", "rig")}
        summary = {k: f["summary"][k][:].tobytes() for k in f["summary"]}
        links = list(f["iterations"])
    return attrs, data, summary, links


def assert_same_run(a, b):
    """Two runs hold bit-identical iterations and equal indexes (times aside)."""
    ra, rb = open_run(a), open_run(b)
    assert len(ra.iterations) == len(rb.iterations)
    for i in range(len(ra.iterations)):
        assert _iteration_bytes(a, i) == _iteration_bytes(b, i), f"iteration {i}"
    ia, ib = _index(a), _index(b)
    assert ia[0] == ib[0], set(k for k in ia[0] if ia[0][k] != ib[0].get(k))
    assert ia[1:] == ib[1:]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted 31-iteration run the killed ones are compared with."""
    cfg = load_config(CONFIG, ["iterations=30"])
    return run_experiment(cfg, tmp_path_factory.mktemp("ref") / "ref.h5").path


# -- killed at random moments ------------------------------------------------------------------

def _resume_proc(out):
    return subprocess.Popen([sys.executable, "-m", "ilcrun", "experiment", "--resume", str(out), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(), cwd=ROOT)


def _kill_chain(out, moments, reference):
    """Start the run, SIGKILL it at each moment (k iteration files on disk, then a fraction of an
    iteration), check what is on disk, and go on with '--resume' in a new process."""
    checked = []
    for j, (k, frac) in enumerate(moments):
        started = out.exists()
        proc = _resume_proc(out) if started else _start(out, "iterations=30")
        _wait_files(proc, out, k)
        time.sleep(frac * 0.005)                     # somewhere inside the next iteration (a few ms)
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
        if not out.exists():                         # killed before the run had started
            assert _files(out) == 0
            checked.append(("not started", 0))
            continue
        run = open_run(out)                          # always opens
        n = len(run.iterations)
        for i in range(n):                           # every completed iteration intact
            assert _iteration_bytes(out, i) == _iteration_bytes(reference, i), (out, j, i)
        assert len(complete_iterations(out)) in (n, n + 1)   # at most one not in the index yet
        checked.append((run.status, n))
        if run.status != "interrupted":
            break
    return checked


def test_sigkill_at_20_random_moments_then_resume(tmp_path, reference, cli):
    """20 kills: 4 runs in parallel, each killed 5 times (the first run, then its resumes)."""
    rnd = random.Random(8)
    chains = [(tmp_path / f"k{c}.h5", [(k, rnd.random()) for k in sorted(rnd.sample(range(31), 5))])
              for c in range(4)]
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda c: _kill_chain(*c, reference), chains))
    final = open_run(reference).status
    for (out, _), checked in zip(chains, results):
        assert all(st in ("interrupted", "not started", final) for st, _ in checked), checked
        if checked[-1][0] == "not started":
            assert cli("experiment", CONFIG, "--out", out, "--set", "iterations=30", "-q")[0] == 0
        elif checked[-1][0] == "interrupted":
            code, stdout, err = cli("experiment", "--resume", out, "-q")
            assert code == 0, err
        assert_same_run(out, reference)
    assert sum(st == "interrupted" for c in results for st, _ in c) >= 10


def test_killed_between_iteration_file_and_index(tmp_path, reference, monkeypatch):
    """The index still lists k iterations, the files hold k + 1: readers and resume keep the extra one."""
    cfg = load_config(CONFIG, ["iterations=30"])

    class Killed(BaseException):
        pass

    for k in (0, 7, 30):
        out = tmp_path / f"between{k}.h5"
        real = RunWriter.write_index

        def write_index(self, status, *a, _k=k, **kw):
            if len(self.rows) == _k + 1:
                raise Killed
            return real(self, status, *a, **kw)

        monkeypatch.setattr(RunWriter, "write_index", write_index)
        with pytest.raises(Killed):
            run_experiment(cfg, out)
        monkeypatch.setattr(RunWriter, "write_index", real)
        run = open_run(out)
        assert run.status == "interrupted" and len(run.iterations) == k + 1   # open_run adds unlisted files
        assert run.iterations[k].index == k
        assert complete_iterations(out) == list(range(k + 1))
        res = resume_experiment(out)
        assert res.status == open_run(reference).status
        assert_same_run(out, reference)


def test_every_index_lists_committed_files_only(tmp_path, reference, monkeypatch):
    """With the index rewritten after every iteration, each index written lists only iteration
    files already in place."""
    real_index = RunWriter.write_index
    seen = []

    def write_index(self, status, *a, **kw):
        real_index(self, status, *a, **kw)
        with h5py.File(self.path) as f:
            listed = sorted(int(k) for k in f["iterations"])
        seen.append(listed)
        assert set(listed) <= set(complete_iterations(self.path)), (listed, status)

    monkeypatch.setattr("ilcrun.store.INDEX_INTERVAL_S", 0.0)
    monkeypatch.setattr(RunWriter, "write_index", write_index)
    out = tmp_path / "every.h5"
    res = run_experiment(load_config(CONFIG, ["iterations=30"]), out, sync="none")
    monkeypatch.undo()
    assert res.iterations == 31 and seen[-1] == list(range(31)) and len(seen) >= 30
    assert_same_run(out, reference)


def test_resume_after_first_ctrl_c_in_process(tmp_path, reference):
    cfg = load_config(CONFIG, ["iterations=30"])

    def progress(i, n, m):
        if i == 4:
            os.kill(os.getpid(), signal.SIGINT)

    res = run_experiment(cfg, tmp_path / "ab.h5", progress=progress)
    run = open_run(res.path)
    assert res.status == "aborted" and run.status == "aborted" and len(run.iterations) == 6
    assert "after the iteration in progress" in run.attrs["stop_reason"]
    resume_experiment(res.path)
    assert_same_run(res.path, reference)


def test_resumed_config_round_trips(tmp_path):
    from ilcrun.config import builtin_configs, resolve
    from ilcrun.runner import config_text

    import yaml

    cfgs = [load_config(p) for p in builtin_configs().values()]
    noname = tmp_path / "plain-name.yaml"
    noname.write_text(CONFIG.read_text().replace("name: lee2008-scilc-bsn\n", ""))
    cfg = load_config(noname, ["schedule=[{iteration: 2, trajectory: {kind: triangle, frequency_hz: 5, "
                               "stroke_um: 10}}]"])
    assert cfg["name"] == "plain-name"
    cfgs.append(cfg)
    _, rig_text = __import__("ilcrun").load_profile("lee2008-12bit")
    for cfg in cfgs:
        text = config_text(cfg)
        again = resolve(yaml.safe_load(text), {}, "run.h5:config", rig_text=rig_text)
        public = lambda c: {k: v for k, v in c.items() if not k.startswith("_")}  # noqa: E731
        assert public(again) == public(cfg)
        assert config_text(again) == text


def test_resume_refuses_finished_and_live_runs(tmp_path, reference, cli):
    code, _, err = cli("experiment", "--resume", reference)
    assert code == 2 and "only interrupted, aborted or failed runs resume" in err


def test_resume_writes_nothing_but_iterations_into_the_run(tmp_path, reference):
    out = tmp_path / "r.h5"
    shutil.copy(reference, out)
    shutil.copytree(iteration_dir(reference), iteration_dir(out))
    for i in (30, 29, 28):
        (iteration_dir(out) / f"{i:05d}.h5").unlink()
    with h5py.File(out, "a") as f:
        f.attrs["status"] = "running"
    resume_experiment(out)
    names = sorted(os.listdir(iteration_dir(out)))
    assert names == sorted([f"{i:05d}.h5" for i in range(31)] + ["lock"])
    assert_same_run(out, reference)


# -- Ctrl-C in a subprocess ------------------------------------------------------------------------

def test_one_ctrl_c_finishes_the_iteration(tmp_path):
    out = tmp_path / "c1.h5"
    proc = _start(out, *ENDLESS)
    assert _wait_files(proc, out, 3)
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "aborted" in stdout and "Traceback" not in err
    run = open_run(out)
    assert run.status == "aborted" and "after the iteration in progress" in run.attrs["stop_reason"]
    assert complete_iterations(out) == list(range(len(run.iterations)))
    for it in run.iterations:
        assert it.e.size == 500


def test_second_ctrl_c_stops_at_once(tmp_path, cli):
    out = tmp_path / "c2.h5"
    # a trial of 100000 samples in the kernel run as Python (NUMBA_DISABLE_JIT, about 1 s): both Ctrl-C land in it
    # (a compiled kernel would defer the signal handler to the end of the trial). Each file is
    # committed before the next trial, so iteration 0's file on disk means iteration 1 has just begun.
    proc = _start(out, "iterations=2", "trajectory.cycles=1000", env={"NUMBA_DISABLE_JIT": "1"},
                  options=("--sync", "iteration"))
    assert _wait_files(proc, out, 1)
    time.sleep(0.1)                      # into iteration 1 (not while iteration 0 is committed)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    run = open_run(out)
    assert run.status == "aborted" and "at once" in run.attrs["stop_reason"]
    n = len(run.iterations)
    assert complete_iterations(out) == list(range(n)) and n < 3
    code, stdout, err = cli("experiment", "--resume", out, "-q")
    assert code == 0, err
    assert len(open_run(out).iterations) == 3 and open_run(out).status in ("completed", "converged")


# -- a run that is still being written -------------------------------------------------------------

def test_inspect_and_open_run_on_a_live_run(tmp_path, cli):
    import json

    out = tmp_path / "live.h5"
    proc = _start(out, *ENDLESS)
    try:
        assert _wait_files(proc, out, 4)
        run = open_run(out)
        assert run.status == "running"
        n = len(run.iterations)
        assert n >= 3
        for it in run.iterations:
            assert it.e.size == 500
        code, stdout, err = cli("inspect", out, "--json")
        assert code == 0, err
        data = json.loads(stdout)
        assert data["status"] == "running" and len(data["summary"]["rms_pct"]) >= n
        code, stdout, err = cli("inspect", out)
        assert code == 0 and "status running" in stdout
        code, stdout, err = cli("analyze", out, "--no-figure", "--json")
        assert code == 0, err
    finally:
        proc.kill()
        proc.wait()
    run = open_run(out)
    assert run.status == "interrupted" and len(run.iterations) >= n


# -- damaged, foreign and unknown files --------------------------------------------------------------

@pytest.fixture(scope="module")
def small(tmp_path_factory):
    cfg = load_config(CONFIG, ["iterations=4"])
    return run_experiment(cfg, tmp_path_factory.mktemp("small") / "small.h5").path


def _copy_run(src, dst):
    shutil.copy(src, dst)
    shutil.copytree(iteration_dir(src), iteration_dir(dst))
    return dst


def test_truncated_index_never_gives_a_traceback(tmp_path, small, cli):
    size = small.stat().st_size
    rnd = random.Random(4)
    for j, cut in enumerate(sorted(rnd.sample(range(size), 40)) + [0, 8, size - 1]):
        p = _copy_run(small, tmp_path / f"t{j}.h5")
        with open(p, "r+b") as fh:
            fh.truncate(cut)
        code, out, err = cli("inspect", p)
        assert code == 2, (cut, out, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        with pytest.raises(RunFileError):
            open_run(p)
        shutil.rmtree(iteration_dir(p))


def test_truncated_or_missing_iteration_file(tmp_path, small, cli):
    rnd = random.Random(5)
    size = (iteration_dir(small) / "00002.h5").stat().st_size
    for j, cut in enumerate(rnd.sample(range(size), 25) + [0]):
        p = _copy_run(small, tmp_path / f"i{j}.h5")
        with open(iteration_dir(p) / "00002.h5", "r+b") as fh:
            fh.truncate(cut)
        run = open_run(p)
        assert len(run.iterations) == 5 and run.iterations[1].e.size == 500
        with pytest.raises(RunFileError, match="iteration 2"):
            run.iterations[2]
        if j < 3:          # the state alone, and inspect --state, skip or name the damaged file
            with pytest.raises(RunFileError, match="iteration 2"):
                run.state(2)
            code, out, err = cli("inspect", p, "--state")
            assert code == 2 and "iteration 2" in err and len(err.strip().splitlines()) == 1
            assert "     3  " in out
        code, out, err = cli("inspect", p)
        assert code == 2 and "iteration 2" in err and len(err.strip().splitlines()) == 1
        assert "Traceback" not in err
        shutil.rmtree(iteration_dir(p))
    p = _copy_run(small, tmp_path / "gone.h5")
    (iteration_dir(p) / "00003.h5").unlink()
    run = open_run(p)
    with pytest.raises(RunFileError, match="00003.h5 is missing"):
        run.iterations[3]
    with pytest.raises(RunFileError, match="00003.h5 is missing"):
        run.state(3)
    with pytest.raises(IndexError):
        run.state(len(run.iterations))
    code, out, err = cli("inspect", p, "--json")
    assert code == 2 and "iteration 3" in err and len(err.strip().splitlines()) == 1


def test_structural_check_of_iteration_files(tmp_path, small):
    """damaged(read=False) (what inspect uses) flags what a whole read flags for truncation,
    appended bytes and foreign files, and passes whole files, small and large."""
    from ilcrun.reader import _file_problem

    assert open_run(small).damaged(read=False) == [] == open_run(small).damaged()
    big = tmp_path / "big.h5"                     # a file of more than 4 MB
    with h5py.File(big, "w") as f:
        f["e"] = np.zeros(600_000)
    assert _file_problem(big) is None
    for libver in ("earliest", "latest"):         # superblock versions 0 and 3, after user blocks too
        for ub in (0, 512, 4096):
            other = tmp_path / f"{libver}{ub}.h5"
            with h5py.File(other, "w", libver=libver, userblock_size=ub) as f:
                f["e"] = np.arange(100.0)
            assert _file_problem(other) is None, (libver, ub)
            with open(other, "r+b") as fh:
                fh.truncate(other.stat().st_size - 10)
            assert "truncated" in _file_problem(other), (libver, ub)
    src = iteration_dir(small) / "00002.h5"
    size = src.stat().st_size
    rnd = random.Random(6)
    for j, cut in enumerate(sorted(set(rnd.sample(range(size), 40)) | set(range(0, 64, 7)) | {size - 1})):
        p = _copy_run(small, tmp_path / f"s{j}.h5")
        with open(iteration_dir(p) / "00002.h5", "r+b") as fh:
            fh.truncate(cut)
        quick = open_run(p).damaged(read=False)
        assert [i for i, _ in quick] == [i for i, _ in open_run(p).damaged()] == [2], cut
        assert "00002.h5" in quick[0][1]
        shutil.rmtree(iteration_dir(p))
        p.unlink()
    p = _copy_run(small, tmp_path / "longer.h5")
    with open(iteration_dir(p) / "00001.h5", "ab") as fh:
        fh.write(b"\0" * 10)
    (iteration_dir(p) / "00003.h5").write_bytes(os.urandom(4096))
    (iteration_dir(p) / "00004.h5").unlink()
    assert [i for i, _ in open_run(p).damaged(read=False)] == [1, 3, 4]


def test_foreign_unknown_version_and_garbage_exit_2(tmp_path, small, cli):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    v99 = _copy_run(small, tmp_path / "v99.h5")
    with h5py.File(v99, "a") as f:
        f.attrs["format_version"] = 99
    garbage = tmp_path / "garbage.h5"
    garbage.write_bytes(os.urandom(2048))
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    for p, needle in [(foreign, "not an ilcrun run"), (v99, "format_version 99"), (garbage, "not a readable"),
                      (empty, "not a readable")]:
        code, out, err = cli("inspect", p)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, (p, err)
        code, out, err = cli("experiment", "--resume", p)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, (p, err)


# -- the environment: a full disk, an unwritable path ------------------------------------------------

def _full_disk_after(monkeypatch, n_files):
    """os.fsync of regular files raises ENOSPC after n_files of them (as a full disk does)."""
    real = os.fsync
    count = {"n": 0}

    def fsync(fd):
        if stat.S_ISREG(os.fstat(fd).st_mode):
            count["n"] += 1
            if count["n"] > n_files:
                raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)


def test_disk_full_while_running(tmp_path, cli, monkeypatch, reference):
    out = tmp_path / "full.h5"
    # 1 file for the first index, then 1 per iteration (the interim index is not rewritten
    # within INDEX_INTERVAL_S, here never): 5 iterations fit
    monkeypatch.setattr("ilcrun.store.INDEX_INTERVAL_S", 1e9)
    _full_disk_after(monkeypatch, 1 + 5)
    code, stdout, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=30", "-q", "--sync", "iteration")
    monkeypatch.undo()
    assert code == 3, err
    assert "disk full" in err and "--resume" in err and len(err.strip().splitlines()) == 1
    run = open_run(out)
    assert len(run.iterations) == 5 and run.status == "interrupted"
    for i in range(5):
        assert _iteration_bytes(out, i) == _iteration_bytes(reference, i)
    assert not [n for n in os.listdir(iteration_dir(out)) if n.endswith(".tmp")]
    code, stdout, err = cli("experiment", "--resume", out, "-q")
    assert code == 0, err
    assert_same_run(out, reference)


def test_disk_full_while_running_unsynced(tmp_path, cli, monkeypatch, reference):
    """Without per-iteration flushes (the default on a simulated rig) a full disk shows in the
    write itself: HDF5 fails to write the fifth iteration file (h5py raises OSError without errno)."""
    out = tmp_path / "full.h5"
    real, count = h5py.Group.create_dataset, {"n": 0}

    def create_dataset(self, name, *a, **kw):
        if name == "e":
            count["n"] += 1
            if count["n"] > 4:
                raise OSError("Can't write data (file write failed: errno = 28, "
                              "error message = 'No space left on device')")
        return real(self, name, *a, **kw)

    monkeypatch.setattr(h5py.Group, "create_dataset", create_dataset)
    code, stdout, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=30", "-q")
    monkeypatch.undo()
    assert code == 3, err
    assert "disk full" in err and "--resume" in err and len(err.strip().splitlines()) == 1
    run = open_run(out)
    assert len(run.iterations) == 4 and run.status == "failed"
    for i in range(4):
        assert _iteration_bytes(out, i) == _iteration_bytes(reference, i)
    assert not [n for n in os.listdir(iteration_dir(out)) if n.endswith(".tmp")]
    code, stdout, err = cli("experiment", "--resume", out, "-q")
    assert code == 0, err
    assert_same_run(out, reference)


def test_disk_full_at_start_leaves_nothing(tmp_path, cli, monkeypatch):
    out = tmp_path / "full0.h5"
    _full_disk_after(monkeypatch, 0)
    code, stdout, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=3", "-q", "--sync", "iteration")
    monkeypatch.undo()
    assert code == 3 and "disk full" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not iteration_dir(out).exists()
    code, _, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=1", "-q")
    assert code == 0, err


def test_existing_run_needs_force(tmp_path, cli):
    out = tmp_path / "twice.h5"
    assert cli("experiment", CONFIG, "--out", out, "--set", "iterations=1", "-q")[0] == 0
    before = _index(out)
    code, _, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=2", "-q")
    assert code == 2 and "--force" in err
    assert _index(out)[2] == before[2]
    code, _, err = cli("experiment", CONFIG, "--out", out, "--set", "iterations=2", "-q", "--force")
    assert code == 0 and len(open_run(out).iterations) == 3


def test_unwritable_output_folder(tmp_path, cli):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, _, err = cli("experiment", CONFIG, "--out", ro / "x.h5", "--set", "iterations=1", "-q")
        assert code == 3 and len(err.strip().splitlines()) == 1
    finally:
        ro.chmod(0o755)


# -- analyze on damaged and live runs ----------------------------------------------------------------

def test_analyze_on_truncated_index_and_iteration_files(tmp_path, small, cli):
    rnd = random.Random(6)
    size = small.stat().st_size
    for j, cut in enumerate(rnd.sample(range(size), 12)):
        p = _copy_run(small, tmp_path / f"a{j}.h5")
        with open(p, "r+b") as fh:
            fh.truncate(cut)
        code, out, err = cli("analyze", p, "--no-figure")
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (cut, err)
        shutil.rmtree(iteration_dir(p))
    isize = (iteration_dir(small) / "00004.h5").stat().st_size
    for j, cut in enumerate(rnd.sample(range(isize), 8)):
        p = _copy_run(small, tmp_path / f"b{j}.h5")
        with open(iteration_dir(p) / "00004.h5", "r+b") as fh:
            fh.truncate(cut)
        for args in ((), ("wvd", "-i", "4"), ("dwt",)):
            code, out, err = cli("analyze", p, *args, "--no-figure")
            assert code in (0, 2) and "Traceback" not in err, (cut, args, err)
            assert len(err.strip().splitlines()) <= 1, err
        shutil.rmtree(iteration_dir(p))


def test_a_failing_update_keeps_its_trial_and_resume_runs_the_iteration_again(tmp_path, reference, monkeypatch):
    from ilcrun.controllers import law_class

    cfg = load_config(CONFIG, ["iterations=30"])
    cls = law_class(cfg["controller"]["law"])
    update = cls.update

    def failing(self, state, task, record, next_task):
        if task.iteration == 5:
            raise FloatingPointError("the update overflowed")
        return update(self, state, task, record, next_task)

    monkeypatch.setattr(cls, "update", failing)
    out = tmp_path / "failed.h5"
    with pytest.raises(FloatingPointError):
        run_experiment(cfg, out)
    run = open_run(out)
    assert run.status == "failed" and "FloatingPointError: the update overflowed" in run.attrs["stop_reason"]
    assert len(run.iterations) == 6          # iteration 5's trial is on record, without a state
    with h5py.File(iteration_dir(out) / "00005.h5") as f, h5py.File(iteration_dir(reference) / "00005.h5") as g:
        assert np.array_equal(f["y"][()], g["y"][()]) and len(f["state"]) == 0
        assert f.attrs["outcome"] == "failed"
    monkeypatch.undo()
    res = resume_experiment(out)
    assert res.status == open_run(reference).status and res.iterations == 31
    assert_same_run(out, reference)
