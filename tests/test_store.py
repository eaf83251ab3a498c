import os

import h5py
import numpy as np
import pytest

from ilcrun import load_config, open_run, run_experiment
from ilcrun.errors import IlcrunError, RunFileError

from conftest import CONFIGS


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=3"])
    return run_experiment(cfg, tmp_path_factory.mktemp("s") / "small.h5").path


def test_plain_h5py_layout(small_run):
    with h5py.File(small_run) as f:
        assert f.attrs["format"] == "ilcrun-run" and f.attrs["format_version"] == 1
        assert f.attrs["status"] in ("completed", "converged")
        assert "lee2008-12bit" in f["rig"][()].decode()
        assert "scilc" in f["config"][()].decode()
        assert list(f["iterations"]) == ["00000", "00001", "00002", "00003"]
        it = f["iterations/00002"]
        for k, unit in [("t", "s"), ("r", "V"), ("u", "V"), ("u_ff", "V"), ("y", "V"), ("e", "V")]:
            assert it[k].shape == (500,) and it[k].attrs["units"] == unit
        np.testing.assert_allclose(it["e"][:], it["r"][:] - it["y"][:])
        assert f["summary/rms_um"].shape == (4,)
        for k in ("started_utc", "ended_utc", "versions.numpy", "versions.h5py", "seed"):
            assert k in f.attrs


def test_open_run_api(small_run):
    run = open_run(small_run)
    assert run.status in ("completed", "converged")
    assert run.config["controller"]["law"] == "scilc"
    it = run.iterations[-1]
    assert it.index == 3 and it.metrics["rms_v"] == pytest.approx(np.sqrt(np.mean(it.e ** 2)))
    assert run.summary["rms_pct"][3] == pytest.approx(it.metrics["rms_pct"])
    with pytest.raises(IndexError):
        run.iterations[4]


def test_existing_run_not_overwritten(small_run):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=1"])
    before = open_run(small_run).summary["rms_v"].tolist()
    with pytest.raises(IlcrunError, match="already exists"):
        run_experiment(cfg, small_run)
    assert open_run(small_run).summary["rms_v"].tolist() == before


def test_foreign_and_corrupt_files(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    with pytest.raises(RunFileError, match="not an ilcrun run"):
        open_run(foreign)
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x89HDF\r\n\x1a\n" + os.urandom(300))
    with pytest.raises(RunFileError, match="not a readable run file"):
        open_run(junk)
    with pytest.raises(RunFileError, match="no run file"):
        open_run(tmp_path / "missing.h5")


def test_unknown_format_version(tmp_path, small_run):
    import shutil

    p = tmp_path / "v99.h5"
    shutil.copy(small_run, p)
    with h5py.File(p, "a") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(RunFileError, match="format_version 99"):
        open_run(p)


def test_interrupted_status_when_writer_is_gone(tmp_path, small_run):
    import shutil

    p = tmp_path / "cut.h5"
    shutil.copy(small_run, p)
    shutil.copytree(str(small_run) + ".d", str(p) + ".d")
    with h5py.File(p, "a") as f:
        f.attrs["status"] = "running"
    assert open_run(p).status == "interrupted"


def test_unwritable_output(tmp_path, cli):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    code, out, err = cli("experiment", CONFIGS / "lee2008-scilc-bsn.yaml", "--out", blocker / "x.h5")
    assert code == 3 and "cannot create the run" in err and len(err.strip().splitlines()) == 1


def test_fast_attributes_match_h5py(tmp_path):
    import h5py

    from ilcrun.store import _set_attr

    values = {"f": 0.25, "nan": float("nan"), "i": 3, "np_f": np.float64(1.5), "f32": np.float32(2.5),
              "np_i": np.int64(-4), "u8": np.uint8(7), "b": True, "s": "running", "empty": "", "uni": "µm",
              "arr": np.arange(3.0)}
    with h5py.File(tmp_path / "a.h5", "w", track_order=True) as a, \
            h5py.File(tmp_path / "b.h5", "w", track_order=True) as b:
        for k, v in values.items():
            a.attrs[k] = v
            _set_attr(b, k, v)
        _set_attr(b, "i", 9)            # an existing name is replaced, as attrs[k] = v does
        a.attrs["i"] = 9
    with h5py.File(tmp_path / "a.h5", "r") as a, h5py.File(tmp_path / "b.h5", "r") as b:
        assert list(a.attrs) == list(b.attrs)
        for k in a.attrs:
            ia, ib = a.attrs.get_id(k), b.attrs.get_id(k)
            assert ia.get_type().equal(ib.get_type()), k
            assert ia.shape == ib.shape, k
            va, vb = a.attrs[k], b.attrs[k]
            assert type(va) is type(vb), k
            np.testing.assert_array_equal(va, vb)


# -- arrays stored once per run -------------------------------------------------------------------

def _link(path, name):
    with h5py.File(path) as f:
        link = f.get(name, getlink=True)
    return (link.filename, link.path) if isinstance(link, h5py.ExternalLink) else None


def test_read_only_arrays_that_repeat_are_stored_once_per_run(tmp_path):
    """t, r and r_um (read-only, shared by the iterations of one reference) are stored by the
    first iteration of each reference and linked from the others; u, y and e always have their
    own. Read through the index, through plain h5py and through open_run, nothing differs."""
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml",
                      ["trajectory.cycles=100", "iterations=4", "schedule=[{iteration: 2, scale: 0.5}]"])
    res = run_experiment(cfg, tmp_path / "r.h5")
    d = tmp_path / "r.h5.d"
    assert [_link(d / "00001.h5", k) for k in ("t", "r", "r_um")] == [("00000.h5", "/t"), ("00000.h5", "/r"),
                                                                       ("00000.h5", "/r_um")]
    assert _link(d / "00002.h5", "r") is None and _link(d / "00002.h5", "r_um") is None   # a new reference
    assert _link(d / "00002.h5", "t") == ("00000.h5", "/t")              # of the same length: the same t
    assert _link(d / "00003.h5", "r") == ("00002.h5", "/r") and _link(d / "00004.h5", "t") == ("00000.h5", "/t")
    for i in range(5):
        assert all(_link(d / f"{i:05d}.h5", k) is None for k in ("u", "u_ff", "y", "e"))
    run = open_run(res.path)
    its = list(run.iterations)
    assert its[0].t.size == 10_000 and all(np.array_equal(it.t, its[0].t) for it in its)
    assert np.array_equal(its[1].r, its[0].r) and np.array_equal(its[4].r, its[2].r)
    assert np.allclose(its[2].r_um, 0.5 * its[0].r_um)
    for i, it in enumerate(its):
        assert np.array_equal(it.e, it.r - it.y)
    with h5py.File(res.path) as f:
        for i in range(5):
            g = f[f"iterations/{i:05d}"]
            assert g["t"].attrs["units"] == "s" and g["r_um"].attrs["units"] == "um"
            assert np.array_equal(g["r"][:], its[i].r)
    with h5py.File(d / "00004.h5") as f:                      # an iteration file opened on its own
        assert np.array_equal(f["r"][:], its[2].r)
    sizes = [(d / f"{i:05d}.h5").stat().st_size for i in range(5)]
    assert sizes[1] < sizes[2] - 2 * 70_000 and sizes[3] < sizes[2] - 2 * 70_000   # r, r_um: 80 kB each


def test_only_read_only_arrays_are_linked(tmp_path):
    """The same array object passed again is linked only when nothing can have changed it since:
    it and the arrays it views are read-only. A writable one, or a read-only view of a writable
    array, is stored again (a driver may fill the same buffer every trial)."""
    from ilcrun.store import RunWriter

    w = RunWriter.create(tmp_path / "x.h5", {"name": "x"}, "a: 1\n", "b: 2\n", sync="none")
    frozen = np.arange(20_000.0)
    frozen.flags.writeable = False
    buffer = np.arange(20_000.0)
    base = np.arange(40_000.0)
    view = base[:20_000]
    view.flags.writeable = False
    small = np.arange(100.0)
    small.flags.writeable = False
    for i in range(3):
        buffer[:] = i                                          # refilled in place, as a DAQ buffer
        w.write_iteration(i, {"t": frozen, "y": buffer, "e": view, "r": small}, {"rms_v": 1.0}, {"u_ff": frozen})
    w.write_index("completed", ended=True)
    w.close()
    d = tmp_path / "x.h5.d"
    assert _link(d / "00002.h5", "t") == ("00000.h5", "/t")
    assert _link(d / "00002.h5", "state/u_ff") == ("00000.h5", "/state/u_ff")
    assert all(_link(d / "00002.h5", k) is None for k in ("y", "e", "r"))
    with h5py.File(tmp_path / "x.h5") as f:
        assert [f[f"iterations/{i:05d}/y"][0] for i in range(3)] == [0.0, 1.0, 2.0]


def test_a_resumed_long_record_run_equals_the_uninterrupted_one(tmp_path):
    from ilcrun.experiment import resume_experiment

    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["trajectory.cycles=100", "iterations=4"])
    full = open_run(run_experiment(cfg, tmp_path / "full.h5").path)
    part = run_experiment(cfg, tmp_path / "part.h5").path
    for i in (4, 3):
        os.remove(tmp_path / "part.h5.d" / f"{i:05d}.h5")
    with h5py.File(part, "a") as f:
        f.attrs["status"] = "aborted"
    resume_experiment(part)
    res = open_run(part)
    assert np.array_equal(full.summary["rms_v"], res.summary["rms_v"])
    for a, b in zip(full.iterations, res.iterations):
        for k in ("t", "r", "r_um", "u", "u_ff", "y", "e"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), k


def test_a_run_open_in_plain_h5py_reads_through_ilcrun(lee_runs):
    """HDF5 refuses a second handle with other file locking; ilcrun takes the one the process has."""
    import h5py

    from ilcrun import open_run
    from ilcrun.store import complete_iterations

    path = lee_runs["lee2008-scilc-bsn"]
    with h5py.File(path) as f:              # the user's handle: HDF5's default locking
        peek = f["iterations/00003/e"][:]
        run = open_run(path)
        assert np.array_equal(run.iterations[3].e, peek)
        assert len(run.summary["rms_pct"]) == len(f["summary/rms_pct"])
        assert complete_iterations(path)[-1] == len(f["iterations"]) - 1
