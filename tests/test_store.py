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
