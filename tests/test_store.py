import os
import shutil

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
        assert f.attrs["format"] == "ilcrun-run" and f.attrs["format_version"] == 2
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
    with h5py.File(f"{small_run}.d/00002.h5") as f:
        assert f.attrs["format"] == "ilcrun-run" and f.attrs["format_version"] == 2
        assert f.attrs["iteration"] == 2 and f.attrs["outcome"] == "running"
        assert "u_ff" in f["state"]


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


# -- every iteration file stands alone ----------------------------------------------------------------

def _datasets(path) -> dict:
    """Every dataset of an HDF5 file, read with plain h5py (no ilcrun), by path: each path of a
    dataset hard-linked in several places (the NeXus entry's), which ``visititems`` would visit once."""
    out = {}
    with h5py.File(path, "r") as f:
        links = []

        def visit(name):
            if not isinstance(f.get(name, getlink=True), h5py.HardLink):
                links.append(name)
            elif isinstance(f[name], h5py.Dataset):
                out[name] = f[name][()]
        f.visit_links(visit)
    assert not links, f"{path} has soft or external links: {links}"
    return out


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    """A run with a reference change: iterations 0-1 share one reference, 2-4 another."""
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml",
                      ["trajectory.cycles=100", "iterations=4", "schedule=[{iteration: 2, scale: 0.5}]"])
    return run_experiment(cfg, tmp_path_factory.mktemp("long") / "r.h5").path


def test_an_iteration_file_copied_alone_gives_all_its_arrays(tmp_path, long_run):
    """Copied alone into another folder, every iteration file opens with plain h5py and holds
    all its arrays (none linked to another file), equal to what open_run reads in the run."""
    run = open_run(long_run)
    for i in (0, 1, 3, 4):
        alone = tmp_path / f"copy{i}" / "it.h5"
        alone.parent.mkdir()
        shutil.copy(f"{long_run}.d/{i:05d}.h5", alone)
        data = _datasets(alone)
        it = run.iterations[i]
        for k in ("t", "r", "r_um", "u", "u_ff", "y", "e"):
            assert np.array_equal(data[k], getattr(it, k)), (i, k)
            assert data[k].size == 10_000
        assert {k[len("state/"):] for k in data if k.startswith("state/")} == set(it.state)
        for k, v in it.state.items():
            assert np.array_equal(data[f"state/{k}"], v), (i, k)
        with h5py.File(alone) as f:
            assert f.attrs["iteration"] == i and f["t"].attrs["units"] == "s" and f["r_um"].attrs["units"] == "um"
    assert np.allclose(run.iterations[2].r_um, 0.5 * run.iterations[0].r_um)


def test_part_of_a_run_folder_copied_keeps_working(tmp_path, long_run):
    """The index and the first iterations copied to another folder without the later iteration
    files: the copied iterations read in full, through open_run and through the index's links
    in plain h5py; the missing ones are reported."""
    dst = tmp_path / long_run.name
    shutil.copy(long_run, dst)
    (tmp_path / f"{long_run.name}.d").mkdir()
    for i in (0, 1, 2):
        shutil.copy(f"{long_run}.d/{i:05d}.h5", tmp_path / f"{long_run.name}.d")
    full, part = open_run(long_run), open_run(dst)
    for i in (0, 1, 2):
        a, b = full.iterations[i], part.iterations[i]
        for k in ("t", "r", "r_um", "u", "u_ff", "y", "e"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), (i, k)
    with h5py.File(dst) as f:
        assert np.array_equal(f["iterations/00002/e"][:], full.iterations[2].e)
    assert [i for i, _ in part.damaged(read=False)] == [3, 4]
    with pytest.raises(RunFileError, match="00003.h5 is missing"):
        part.iterations[3]


def test_iteration_files_are_plain_contiguous_datasets(long_run):
    """Written by h5py's ordinary API: contiguous, uncompressed float64 arrays (see the run-file
    reference for the measured size and time of compression)."""
    with h5py.File(f"{long_run}.d/00003.h5") as f:
        for k in ("t", "r", "r_um", "u", "u_ff", "y", "e"):
            assert f[k].dtype == np.float64 and f[k].chunks is None and f[k].compression is None, k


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
    from ilcrun.reader import complete_iterations

    path = lee_runs["lee2008-scilc-bsn"]
    with h5py.File(path) as f:              # the user's handle: HDF5's default locking
        peek = f["iterations/00003/e"][:]
        run = open_run(path)
        assert np.array_equal(run.iterations[3].e, peek)
        assert len(run.summary["rms_pct"]) == len(f["summary/rms_pct"])
        assert complete_iterations(path)[-1] == len(f["iterations"]) - 1
