import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from conftest import CONFIGS, ROOT
from ilcrun.errors import ConfigError, IlcrunError
from ilcrun.sweep import expand, load_sweep, run_sweep
from ilcrun.sweep._testing import KillWhen

SWEEPS = CONFIGS / "sweeps"

SMALL = """\
name: small
base:
  seed: 3
  rig: lee2008-12bit
  trajectory: {kind: sine, frequency_hz: 10, stroke_um: 32, cycles: 2}
  iterations: 6
  controller: {law: scilc, learning_gain: -5, feedback_gain: -5, filter: {kind: bsn, half_width: 4}}
grid:
  controller.filter.half_width: [3, 5]
seeds: [0, 1]
check:
  - status in (converged, completed)
  - final_rms_pct < 100
"""

NUMBERS = ("status", "final_rms_um", "final_rms_pct", "final_max_um", "final_max_pct", "converged_at", "iterations")


def spec(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def numbers(rows):
    return [(r["name"], *(r.get(k) for k in NUMBERS)) for r in rows]


# -- spec and expansion --------------------------------------------------------------------------

def test_grid_zip_range_seeds_expand(tmp_path):
    p = spec(tmp_path, f"""\
base: {CONFIGS / 'lee2008-scilc-bsn.yaml'}
set: {{iterations: 3}}
grid:
  controller.filter.half_width: {{start: 3, stop: 6, step: 1}}
zip:
  controller.learning_gain: [-3, -4]
  controller.feedback_gain: {{start: -3, stop: -4, num: 2}}
seeds: [0, 1, 2]
""")
    sw = load_sweep(p)
    points = expand(sw)
    assert len(points) == 4 * 2 * 3
    first = points[0]
    assert first.params == {"controller.filter.half_width": 3, "controller.learning_gain": -3,
                            "controller.feedback_gain": -3.0, "seed": 0}
    assert first.config["controller"]["filter"]["half_width"] == 3 and first.config["iterations"] == 3
    assert points[1].params["seed"] == 1 and points[3].params["controller.learning_gain"] == -4
    assert points[-1].params["controller.filter.half_width"] == 6
    assert first.name == "half_width=3_learning_gain=-3_feedback_gain=-3_seed=0"
    names = {p.filename for p in points}
    assert len(names) == len(points) and all("/" not in n and " " not in n for n in names)
    assert len({p.hash for p in points}) == len(points)


def test_same_config_same_hash_and_builtin_names():
    a = expand(load_sweep("scilc-gain-robustness"))
    b = expand(load_sweep(SWEEPS / "bsn-half-width.yaml"))
    assert [p.params["controller.learning_gain"] for p in a] == [-3, -4, -5, -6, -7]
    assert [p.params["controller.filter.half_width"] for p in b] == [3, 4, 5, 6]
    assert a[2].hash == b[1].hash  # L = K = -5, B = 4 in both: the same resolved config


@pytest.mark.parametrize("mutation, needle, line", [
    (lambda t: t.replace("controller.filter.half_width:", "controller.filter.half_widht:"),
     "did you mean 'half_width'", 9),
    (lambda t: t.replace("controller.filter.half_width:", "controler.filter.half_width:"),
     "did you mean 'controller'", 9),
    (lambda t: t.replace("seeds: [0, 1]", "seeds: [0, -1]"), "seeds[1]: -1 is out of range", 10),
    (lambda t: t.replace("grid:", "gird:"), "did you mean 'grid'", 9),
    (lambda t: t.replace("[3, 5]", "{start: 3, stop: 5}"), "exactly one of 'step' or 'num'", 9),
    (lambda t: t.replace("[3, 5]", "[3, 0]"), "sweep point 2 (controller.filter.half_width=0, seed=0)", 9),
    (lambda t: t.replace("final_rms_pct < 100", "final_rms_pc < 100"), "did you mean 'final_rms_pct'", 13),
    (lambda t: t.replace("final_rms_pct < 100", "__import__('os').system('x')"), "unknown function", 13),
    (lambda t: t.replace("final_rms_pct < 100", "status.upper == 'X'"), "not allowed", 13),
    (lambda t: t.replace("final_rms_pct < 100", "final_rms_pct <"), "syntax error", 13),
    (lambda t: t + "zip:\n  controller.learning_gain: [-3, -4]\n  controller.feedback_gain: [-3]\n",
     "zipped axes need the same length", 16),
])
def test_spec_errors_name_key_and_line(tmp_path, mutation, needle, line):
    p = spec(tmp_path, mutation(SMALL))
    with pytest.raises(ConfigError) as info:
        expand(load_sweep(p))
    msg = str(info.value)
    assert needle in msg and f"{p}:{line}" in msg and "\n" not in msg


def test_bad_spec_is_exit_2_one_line(tmp_path, cli):
    p = spec(tmp_path, SMALL.replace("final_rms_pct < 100", "max_rms_pct_after() < 1"))
    code, out, err = cli("sweep", p, "--out", tmp_path / "o")
    assert code == 2 and "check[1]" in err and f"{p}:13" in err and len(err.strip().splitlines()) == 1


def test_checks_evaluate_safely():
    from ilcrun.sweep.checks import parse_check

    row = {"status": "converged", "final_rms_pct": 0.2, "rms_pct_series": [30.0, 1.0, 0.4, 0.2],
           "max_pct_series": [50, 3, 1, 0.6], "params": {"seed": 2}}
    ok = lambda text: parse_check(text, "s.yaml:1", "check[0]").evaluate(row)[0]  # noqa: E731
    assert ok("status == converged and final_rms_pct < 0.3")
    assert ok("max_rms_pct_after(2) < 0.5") and not ok("max_rms_pct_after(1) < 0.5")
    assert ok("rms_pct_at(-1) == final_rms_pct") and ok("0.1 < final_rms_pct <= 0.2")
    assert ok("param('seed') in (1, 2)") and ok("not status == 'diverged'")
    assert not ok("converged_at < 10")  # missing: the point fails the assertion
    for bad in ("().__class__", "[x for x in ()]", "lambda: 1", "final_rms_pct ** 2 < 1", "open('f')"):
        with pytest.raises(ConfigError):
            parse_check(bad, "s.yaml:1", "check[0]")


@pytest.mark.skipif(not (CONFIGS / "feng2017-c1.yaml").exists(), reason="configs/feng2017-c1.yaml not there yet")
def test_feng_q_cutoff_spec_is_valid():
    points = expand(load_sweep(SWEEPS / "feng-q-cutoff.yaml"))
    assert [p.config["controller"]["q_cutoff_hz"] for p in points] == [120, 180, 240]


def test_every_ready_sweep_loads():
    import yaml

    for p in sorted(SWEEPS.glob("*.yaml")):
        base = yaml.safe_load(p.read_text())["base"]
        if isinstance(base, str) and not (p.parent / base).exists():
            continue  # its base config is not on this branch yet (feng-q-cutoff)
        assert expand(load_sweep(p))


# -- running --------------------------------------------------------------------------------------

def test_scilc_gain_robustness_converges_and_check_passes(tmp_path, cli):
    """Lee 2008 sec. 7.2: L = K from -3 to -7 all converge to the noise floor."""
    out = tmp_path / "gains"
    code, stdout, err = cli("sweep", SWEEPS / "scilc-gain-robustness.yaml", "--out", out, "--jobs", "2", "--check")
    assert code == 0, stdout + err
    assert "check    passed on all 5 points" in stdout
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert [r["params"]["controller.learning_gain"] for r in rows] == [-3, -4, -5, -6, -7]
    assert all(r["status"] == "converged" and r["final_over_floor"] < 2 and r["converged_at"] <= 20 for r in rows)
    assert all((out / r["run"]).exists() for r in rows)


def test_failing_check_exit_1_and_rows(tmp_path, cli):
    p = spec(tmp_path, SMALL.replace("final_rms_pct < 100", "final_rms_pct < 0.01"))
    code, stdout, _ = cli("sweep", p, "--out", tmp_path / "o", "--check", "-q")
    assert code == 1
    assert "check    FAILED on 4 of 4 points" in stdout
    assert stdout.count("final_rms_pct < 0.01") == 4 and "half_width=5_seed=1" in stdout
    csv_text = (tmp_path / "o" / "summary.csv").read_text()
    assert csv_text.splitlines()[0].endswith(",check") and csv_text.count("FAIL: final_rms_pct < 0.01") == 4


def test_rerun_skips_complete_and_reruns_broken(tmp_path):
    sw = load_sweep(spec(tmp_path, SMALL))
    out = tmp_path / "o"
    first = run_sweep(sw, out, jobs=1)
    assert first.exit_code == 0 and not any(r["reused"] for r in first.rows)
    # Point 1: its run file is gone; point 2: its run is marked failed.
    (out / first.rows[1]["run"]).unlink()
    import h5py

    with h5py.File(out / first.rows[2]["run"], "a") as f:
        f.attrs["status"] = "failed"
    second = run_sweep(sw, out, jobs=1)
    assert [r["reused"] for r in second.rows] == [True, False, False, True]
    assert numbers(second.rows) == numbers(first.rows)
    csv_lines = (out / "summary.csv").read_text().splitlines()
    assert len(csv_lines) == 5 and csv_lines[0].startswith("index,name,controller.filter.half_width,seed,status")


def test_hardware_rig_refuses_parallel_jobs(tmp_path):
    sw = load_sweep(spec(tmp_path, SMALL))
    points = expand(sw)
    for p in points:
        p.rig_text = p.rig_text.replace("driver: sim", "driver: mydaq")
    with pytest.raises(IlcrunError, match="one device at once"):
        run_sweep(sw, tmp_path / "o", jobs=2, points=points)
    sw.parallel_hardware = True
    assert run_sweep(sw, tmp_path / "o", jobs=2, points=points[:1]).rows[0]["status"] in ("converged", "completed")


def test_summary_is_flushed_to_disk_only_for_hardware_sweeps(tmp_path, monkeypatch):
    flushed = []
    real_fsync = os.fsync

    def fsync(fd):
        flushed.append(os.path.basename(os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    sw = load_sweep(spec(tmp_path, SMALL))
    points = expand(sw)[:1]
    run_sweep(sw, tmp_path / "sim", jobs=1, points=points)
    assert not [f for f in flushed if "summary" in f]
    for p in points:
        p.rig_text = p.rig_text.replace("driver: sim", "driver: mydaq")
    run_sweep(sw, tmp_path / "hw", jobs=1, points=points)
    assert {".summary.csv.tmp", ".summary.json.tmp"} <= set(flushed)
    assert (tmp_path / "sim" / "summary.json").read_text().count('"status"') == 1


def test_simulated_drivers_are_not_hardware():
    from ilcrun.sweep.execute import _simulated

    assert _simulated("sim") and _simulated("stepper")       # the piezo-stepper is simulated too
    assert not _simulated("mydaq")


def test_killed_worker_process_pool_loses_no_point(tmp_path):
    sw = load_sweep(spec(tmp_path, SMALL))
    res = run_sweep(sw, tmp_path / "o", jobs=2, point_hook=KillWhen(seed=1))
    by = {r["name"]: r for r in res.rows}
    assert len(res.rows) == 4 and res.exit_code == 1
    for name, r in by.items():
        if name.endswith("seed=1"):
            assert r["status"] == "failed" and "died" in r["error"]
        else:
            assert r["status"] in ("converged", "completed"), r
    assert len(json.loads((tmp_path / "o" / "summary.json").read_text())["rows"]) == 4


def test_ctrl_c_keeps_finished_points_and_marks_the_rest(tmp_path):
    p = spec(tmp_path, SMALL.replace("iterations: 6", "iterations: 60"))
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "ilcrun", "sweep", str(p), "--out", str(out), "--jobs", "1", "-q"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    deadline = time.monotonic() + 60
    # The second point's first iteration file exists: its learning loop (and its Ctrl-C handler) runs.
    while time.monotonic() < deadline and not list((out / "runs").glob("*seed=1*.h5.d/00000.h5")):
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1, stderr
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert len(rows) == 4
    statuses = [r["status"] for r in rows]
    assert statuses[0] in ("converged", "completed") and statuses[1] == "aborted"
    assert statuses[2:] == ["not run", "not run"] and "stopped by Ctrl-C" in stdout
    # Re-running finishes the aborted and the unrun points, and reuses the first.
    res = run_sweep(load_sweep(p), out, jobs=1)
    assert [r["reused"] for r in res.rows] == [True, False, False, False] and res.exit_code == 0


# -- Dask -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def dask_client(tmp_path_factory):
    pytest.importorskip("distributed")
    import dask
    from dask.distributed import Client, LocalCluster

    # One scheduler-side attempt per submission: a dying worker is reported at once, and
    # run_sweep's own single retry is the only one.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, memory_limit="512MiB",
                               dashboard_address=None, silence_logs=50,
                               local_directory=str(tmp_path_factory.mktemp("dask")))
        client = Client(cluster, timeout="30s")
        try:
            yield client
        finally:
            client.close()
            cluster.close(timeout=30)


def _bounded(fn, *args, timeout=180, **kw):
    with ThreadPoolExecutor(1) as ex:
        return ex.submit(fn, *args, **kw).result(timeout=timeout)


def test_dask_local_cluster_matches_local_executor(tmp_path, dask_client):
    sw = load_sweep(spec(tmp_path, SMALL))
    local = run_sweep(sw, tmp_path / "local", jobs=2)
    remote = _bounded(run_sweep, sw, tmp_path / "dask", executor=dask_client)
    assert remote.exit_code == 0
    assert numbers(remote.rows) == numbers(local.rows)
    assert {r["pid"] for r in remote.rows}.isdisjoint({os.getpid()})  # written by the workers


def test_dask_killed_worker_loses_no_point(tmp_path, dask_client):
    sw = load_sweep(spec(tmp_path, SMALL))
    hook = KillWhen(seed=1, controller__filter__half_width=5)
    res = _bounded(run_sweep, sw, tmp_path / "o", executor=dask_client, point_hook=hook, check=True)
    assert len(res.rows) == 4
    for r in res.rows:
        if r["name"] == "half_width=5_seed=1":
            assert r["status"] == "failed" and "died" in r["error"] and r["attempts"] == 2
        else:
            assert r["status"] in ("converged", "completed"), r
    assert [r["name"] for r, _ in res.failures] == ["half_width=5_seed=1"]
    assert len(json.loads((tmp_path / "o" / "summary.json").read_text())["rows"]) == 4


def test_dask_missing_is_a_clear_environment_error(tmp_path, monkeypatch, cli):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    code, _, err = cli("sweep", spec(tmp_path, SMALL), "--out", tmp_path / "o", "--dask", "tcp://127.0.0.1:1")
    assert code == 3 and 'pip install "ilcrun[dask]"' in err and len(err.strip().splitlines()) == 1


# -- analyze on a sweep folder --------------------------------------------------------------------

def test_analyze_a_sweep_folder(tmp_path, cli):
    from ilcrun.analysis.run import sweep_convergence

    text = SMALL.replace("final_rms_pct < 100", "final_rms_pct < 0.285")     # point 2 ends at 0.29 %
    out = tmp_path / "o"
    res = run_sweep(load_sweep(spec(tmp_path, text)), out, jobs=1, check=True)
    conv = sweep_convergence(out)
    assert [r["index"] for r in conv["rows"]] == [0, 1, 2, 3] and conv["name"] == "small"
    for r, want in zip(conv["rows"], res.rows):
        assert r["rms_pct_series"] == pytest.approx(want["rms_pct_series"]) and len(r["rms_pct_series"]) == 7
        assert r["final_rms_pct"] == pytest.approx(want["final_rms_pct"])
    failed = {row["index"] for row, _ in res.failures}
    assert failed == {2}
    assert {r["index"] for r in conv["rows"] if r["check_failed"]} == failed
    code, stdout, err = cli("analyze", out)
    assert code == 0, err
    fig = out / "analysis" / "sweep.png"
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"wrote    {fig}" in stdout
    assert json.loads((out / "analysis" / "sweep.json").read_text())["rows"][2]["status"] == res.rows[2]["status"]
    assert len([ln for ln in stdout.splitlines() if ln.strip()[:1].isdigit()]) == 4
    # A point whose run file is gone stays in the table, without a curve.
    gone = out / res.rows[1]["run"]
    gone.unlink()
    conv = sweep_convergence(out)
    assert conv["rows"][1]["rms_pct_series"] == [] and conv["rows"][1]["status"] == res.rows[1]["status"]
    code, _, err = cli("analyze", out, "--figure", tmp_path / "s.svg")
    assert code == 0 and (tmp_path / "s.svg").exists(), err


def test_analyze_refuses_what_a_sweep_folder_cannot_give(tmp_path, cli):
    out = tmp_path / "o"
    run_sweep(load_sweep(spec(tmp_path, SMALL)), out, jobs=1)
    for args, needle in [((out, "wvd"), "works on one run file"), ((out, "--csv"), "--csv is for one run"),
                         ((tmp_path,), "not a sweep folder")]:
        code, _, err = cli("analyze", *args)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, (args, err)
    for text in ("{", "[1, 2]", '{"rows": 5}', '{"rows": [1]}'):
        (out / "summary.json").write_text(text)
        code, _, err = cli("analyze", out)
        assert code == 2 and "summary.json cannot be read" in err and len(err.strip().splitlines()) == 1, text
    # rows of the wrong types are shown as far as they go, never a traceback
    (out / "summary.json").write_text('{"rows": [{"run": 3, "final_rms_pct": "x", "iterations": "7"}, {}]}')
    code, stdout, err = cli("analyze", out)
    assert code == 0 and "point 1" in stdout, err


# -- local worker processes ---------------------------------------------------------------------

@pytest.mark.parametrize("method", ["forkserver", None])
def test_parallel_sweep_runs_through_either_start_method(tmp_path, method):
    """`python -m ilcrun sweep --jobs 2` runs every point, through a fork server or the default."""
    p = spec(tmp_path, SMALL)
    out = tmp_path / "o"
    env = dict(os.environ)
    env.pop("ILCRUN_SWEEP_START_METHOD", None)
    if method:
        env["ILCRUN_SWEEP_START_METHOD"] = method
    r = subprocess.run([sys.executable, "-m", "ilcrun", "sweep", str(p), "--out", str(out), "--jobs", "2", "-q"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = json.loads((out / "summary.json").read_text())["rows"]
    assert len(rows) == 4 and all(r["status"] in ("converged", "completed") for r in rows)


def test_start_method_forks_only_a_single_threaded_process(monkeypatch):
    import threading

    from ilcrun.sweep import _workers

    monkeypatch.delenv("ILCRUN_SWEEP_START_METHOD", raising=False)
    assert _workers.start_method("spawn") == "spawn"
    release = threading.Event()
    t = threading.Thread(target=release.wait)
    t.start()
    try:
        assert _workers.thread_count() >= 2 and _workers.start_method() == "forkserver"
    finally:
        release.set()
        t.join()
    monkeypatch.setattr(_workers, "thread_count", lambda: 1)
    assert _workers.start_method() == ("fork" if sys.platform.startswith("linux") else "forkserver")
    monkeypatch.setenv("ILCRUN_SWEEP_START_METHOD", "spawn")
    assert _workers.start_method() == "spawn"
