"""Every reader of a run refuses a damaged run the same way: one line, exit 2, the run unchanged.

The readers: ``analyze`` (and its subcommands), ``inspect``, ``experiment --resume`` and
:func:`ilcrun.open_run` (which sweeps and the design commands use). The damage: an index whose
config or rig text is not plain YAML (a Python tag is refused, never constructed), an
iteration file of another run in the folder, a missing iteration folder or a file in its place.
"""

import shutil

import h5py
import numpy as np
import pytest

from ilcrun import load_config, open_run, run_experiment
from ilcrun.errors import RunFileError
from ilcrun.runfile import iteration_dir, iteration_path

from conftest import CONFIGS

CONFIG = CONFIGS / "lee2008-scilc-bsn.yaml"

READERS = (("analyze", "{p}", "--no-figure"), ("analyze", "{p}", "wvd", "-i", "1", "--no-figure"),
           ("inspect", "{p}"), ("inspect", "{p}", "--config"), ("experiment", "--resume", "{p}"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("damaged")
    a = run_experiment(load_config(CONFIG, ["iterations=4"]), d / "a.h5").path
    b = run_experiment(load_config(CONFIG, ["iterations=4", "seed=7"]), d / "b.h5").path
    return a, b


def _copy(src, dst, status=None):
    shutil.copy(src, dst)
    shutil.copytree(iteration_dir(src), iteration_dir(dst))
    if status:
        with h5py.File(dst, "a") as f:
            f.attrs["status"] = status
    return dst


def _snapshot(p):
    d = iteration_dir(p)
    files = sorted(d.iterdir()) if d.is_dir() else []
    return p.read_bytes(), [(f.name, f.read_bytes()) for f in files if f.name != "lock"]


def _refused(cli, p, needle, readers=READERS, api=True):
    before = _snapshot(p)
    for args in readers:
        code, out, err = cli(*(a.format(p=p) for a in args))
        assert code == 2, (args, code, out, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (args, err)
        assert needle in err, (args, err)
    assert _snapshot(p) == before, "a reader changed the damaged run"
    if not api:
        return
    with pytest.raises(RunFileError, match=needle):
        run = open_run(p)
        run.iterations[len(run.iterations) - 1]


@pytest.mark.parametrize("key", ["config", "rig"])
@pytest.mark.parametrize("text", [
    '!!python/object/apply:os.system ["touch {marker}"]',
    'x: !!python/object/apply:os.system ["touch {marker}"]',
    "x: !!python/name:os.system\n",
    'x: !!python/object/new:subprocess.Popen [["touch", "{marker}"]]',
    "[1, 2, 3]",
    "just text",
    "a: [1, 2\n",
    "{a: 1",
])
def test_a_stored_text_that_is_not_plain_yaml_is_refused_never_run(tmp_path, runs, cli, key, text):
    marker = tmp_path / "EXECUTED"
    p = _copy(runs[0], tmp_path / "t.h5", status="interrupted")
    with h5py.File(p, "a") as f:
        del f[key]
        f[key] = text.replace("{marker}", str(marker))
    what = "config" if key == "config" else "rig profile"
    _refused(cli, p, f"the {what} stored in the run")
    assert not marker.exists()


def test_an_iteration_file_of_another_run_is_refused(tmp_path, runs, cli):
    a, b = runs
    p = _copy(a, tmp_path / "listed.h5", status="interrupted")           # a listed iteration swapped
    shutil.copy(iteration_path(b, 1), iteration_path(p, 1))
    _refused(cli, p, "belongs to another run",
             [("analyze", "{p}", "wvd", "-i", "1", "--no-figure"), ("experiment", "--resume", "{p}")], api=False)
    with pytest.raises(RunFileError, match="00001.h5: it belongs to another run"):
        open_run(p).iterations[1]
    assert open_run(p).iterations[2].e.size == 500                      # the others still read

    p = _copy(a, tmp_path / "unlisted.h5")                               # beyond the index of a killed run
    with h5py.File(p, "a") as f:
        f.attrs["status"] = "running"
        n = len(f["summary/iteration"])
        for k in list(f["summary"]):
            data = f["summary"][k][: n - 2]
            del f["summary"][k]
            f["summary"][k] = data
    shutil.copy(iteration_path(b, 3), iteration_path(p, 3))
    _refused(cli, p, "belongs to another run", READERS)

    for i, src in ((2, iteration_path(a, 1)), (2, b)):                  # another iteration, another kind of file
        p = _copy(a, tmp_path / f"other{i}{src.name}", status="interrupted")
        shutil.copy(src, iteration_path(p, i))
        code, out, err = cli("experiment", "--resume", p)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "00002.h5" in err, err


def test_a_missing_iteration_folder_or_a_file_in_its_place_is_refused(tmp_path, runs, cli):
    for status in ("interrupted", None):
        p = _copy(runs[0], tmp_path / f"gone{status}.h5", status=status)
        shutil.rmtree(iteration_dir(p))
        _refused(cli, p, f"its iteration folder {iteration_dir(p).name} is missing")
        iteration_dir(p).write_text("not a folder")
        _refused(cli, p, "is a file, not a folder")
        assert iteration_dir(p).read_text() == "not a folder"


def test_resume_keeps_the_run_id_and_checks_it(tmp_path, runs):
    from ilcrun import resume_experiment

    p = _copy(runs[0], tmp_path / "r.h5", status="running")
    for i in (3, 4):
        iteration_path(p, i).unlink()
    with h5py.File(p) as f:
        run_id = f.attrs["run_id"]
    assert len(run_id) == 32 and run_id != h5py.File(runs[1]).attrs["run_id"]
    res = resume_experiment(p)
    assert res.iterations == 5
    for i in range(5):
        with h5py.File(iteration_path(p, i)) as f:
            assert f.attrs["run_id"] == run_id
    with h5py.File(p) as f:
        assert f.attrs["run_id"] == run_id


def test_a_run_recorded_without_run_id_still_reads(tmp_path, runs):
    p = _copy(runs[0], tmp_path / "old.h5")
    for q in [p] + [iteration_path(p, i) for i in range(5)]:
        with h5py.File(q, "a") as f:
            del f.attrs["run_id"]
    run = open_run(p)
    assert run.run_id is None and run.iterations[4].e.size == 500
    assert "run_id" not in run.iterations[4].metrics


DAMAGED_VALUES = ("x", np.array([1, 2]), np.nan)


@pytest.mark.parametrize("where,key", [
    ("index", "status"), ("index", "format"), ("index", "seed"), ("index", "noise_floor_um"),
    ("index", "stop_reason"), ("index", "run_id"), ("iteration", "iteration"), ("iteration", "run_id"),
    ("iteration", "outcome"), ("iteration", "rms_pct"), ("iteration", "clipped"), ("iteration", "format_version"),
])
def test_an_attribute_of_the_wrong_kind_gives_one_line_never_a_traceback(tmp_path, runs, cli, where, key):
    """Values of the wrong kind where the readers rely on a kind: exit 2 where it matters, at
    most one line on stderr, never a traceback (the readers compare and format these values)."""
    for j, value in enumerate(DAMAGED_VALUES):
        p = _copy(runs[0], tmp_path / f"k{j}.h5", status="interrupted")
        for q in ([p] if where == "index" else [iteration_path(p, 2), iteration_path(p, 4)]):
            with h5py.File(q, "a") as f:
                f.attrs[key] = value
        for args in (("inspect", p, "--state"), ("analyze", p, "--no-figure"),
                     ("analyze", p, "wvd", "-i", "2", "--no-figure"), ("experiment", "--resume", p)):
            code, out, err = cli(*args)
            assert code in (0, 1, 2) and "Traceback" not in err and len(err.strip().splitlines()) <= 1, \
                (key, value, args, code, err)
            if where == "index" and key in ("status", "format", "seed", "run_id") and not (key == "run_id" and j == 0):
                assert code == 2, (key, value, args, out, err)


def test_a_summary_or_signal_of_the_wrong_kind_gives_one_line(tmp_path, runs, cli):
    for j, (name, value) in enumerate([("summary/rms_pct", np.array([b"x"] * 5)), ("summary/iteration", np.zeros(5)),
                                        ("00004.h5:e", np.array([b"x"])), ("00004.h5:state/u_ff", np.zeros((2, 2)))]):
        p = _copy(runs[0], tmp_path / f"d{j}.h5", status="interrupted")
        target, _, key = name.rpartition(":")
        with h5py.File(iteration_path(p, 4) if target else p, "a") as f:
            key = key or name
            del f[key]
            f[key] = value
        for args in (("inspect", p, "--state"), ("analyze", p, "wvd", "-i", "4", "--no-figure"),
                     ("experiment", "--resume", p)):
            code, out, err = cli(*args)
            assert code in (0, 1, 2) and "Traceback" not in err and len(err.strip().splitlines()) <= 1, \
                (name, args, code, err)


def test_any_value_in_any_attribute_opens_or_is_refused_as_damage(tmp_path_factory, runs):
    """Drawn values of every kind in the attributes of the index and of an iteration file: the
    run opens and reads (the reports of inspect and analyze too), or RunFileError - never another
    exception."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from ilcrun.analysis.report import analyze
    from ilcrun.analysis.summary import inspect_run

    index_keys = sorted(h5py.File(runs[0]).attrs)
    iteration_keys = sorted(h5py.File(iteration_path(runs[0], 2)).attrs)
    values = st.one_of(st.text(max_size=8), st.integers(-2**63, 2**63 - 1), st.floats(), st.booleans(),
                       st.binary(max_size=8).map(np.bytes_),
                       st.lists(st.floats(allow_nan=False), min_size=0, max_size=3).map(np.array))
    d = tmp_path_factory.mktemp("drawn")

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(where=st.sampled_from(["index", "iteration"]), key_i=st.integers(0, 10**6), value=values)
    def check(where, key_i, value):
        keys = index_keys if where == "index" else iteration_keys
        key = keys[key_i % len(keys)]
        p = d / "drawn.h5"
        if p.exists():
            p.unlink()
            shutil.rmtree(iteration_dir(p))
        _copy(runs[0], p, status="interrupted")
        with h5py.File(p if where == "index" else iteration_path(p, 2), "a") as f:
            try:
                f.attrs[key] = value
            except (TypeError, ValueError):     # h5py cannot store it: nothing to read
                return
        try:
            run = open_run(p)
            for i in range(len(run.iterations)):
                run.iterations[i]
            inspect_run(run, config=True, state=True)
            inspect_run(run, as_json=True)
            analyze(run, no_figure=True)
        except RunFileError as exc:
            assert "\n" not in str(exc)

    check()


@pytest.mark.parametrize("how", ["missing", "cut", "not hdf5"])
def test_analyze_refuses_a_run_with_a_damaged_listed_iteration_file(tmp_path, runs, cli, how):
    """The convergence table reads the index, but a listed iteration file that is gone, cut
    short or not HDF5 is refused (exit 2, one line naming it), not tabulated over."""
    p = _copy(runs[0], tmp_path / "d.h5")
    f = iteration_path(p, 1)
    if how == "missing":
        f.unlink()
    elif how == "cut":
        data = f.read_bytes()
        f.write_bytes(data[:len(data) // 2])
    else:
        f.write_bytes(b"not an HDF5 file")
    code, out, err = cli("analyze", p, "--no-figure")
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "iteration 1" in lines[0] and "damaged" in lines[0], err
