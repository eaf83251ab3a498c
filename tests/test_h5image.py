"""Iteration files written from a layout's byte image hold exactly what h5py would write."""

import h5py
import numpy as np
import pytest

from ilcrun import _h5image
from ilcrun._h5image import ImageWriter, Plan


def _plan(rng, n=300, k=0):
    p = Plan()
    p.dataset("e", rng.standard_normal(n), dtype=float)
    p.dataset("y", rng.standard_normal(n), dtype=float)
    p.groups.append("state")
    p.dataset("state/u_ff", rng.standard_normal(n + 1))
    p.dataset("state/theta", rng.standard_normal(7))
    p.dataset("state/gain", np.float64(rng.standard_normal()))
    p.dataset("state/count", np.int64(rng.integers(-5, 5)))
    p.dataset("state/mask", rng.random(11) > 0.5)
    p.dataset("state/empty", np.zeros(0))
    p.groups.append("channels")
    p.dataset("channels/codes", rng.integers(-2**15, 2**15, 50).astype(np.int16))
    p.attr("e", "units", "V")
    p.attr("y", "units", "V")
    p.attr("", "iteration", k)
    p.attr("", "rms_v", float(rng.random()))
    p.attr("", "nan_metric", float("nan"))
    p.attr("", "clipped", int(rng.integers(0, 100)))
    p.attr("", "small", np.float32(rng.random()))
    p.attr("", "outcome", "running")
    p.attr("", "outcome_reason", "")
    return p


def _contents(path):
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                a = obj[()]
                out[name] = (a.dtype.str, np.shape(a), np.asarray(a).tobytes())
            for k, v in obj.attrs.items():
                out[f"{name}@{k}"] = (type(v).__name__, np.asarray(v).tobytes() if not isinstance(v, str) else v)
        visit("/", f)
        f.visititems(visit)
    return out


def test_image_files_equal_h5py_files(tmp_path):
    rng = np.random.default_rng(3)
    w = ImageWriter()
    built = []
    real_build = _h5image.build_image

    def counting_build(path, plan):
        built.append(path)
        return real_build(path, plan)

    _h5image.build_image = counting_build
    try:
        for k in range(6):
            plan = _plan(rng, k=k)
            w.write(tmp_path / f"img{k}.h5", plan)
            ImageWriter._write_h5py(tmp_path / f"ref{k}.h5", plan)
            assert _contents(tmp_path / f"img{k}.h5") == _contents(tmp_path / f"ref{k}.h5")
    finally:
        _h5image.build_image = real_build
    assert len(built) == 1                     # the second file of the layout made the image
    assert len(w._images) == 1 and not w._refused


@pytest.mark.parametrize("n, image_at", [(300, 1), (40_000, 2)])   # small: 2nd file; large (> 256 kB): 3rd
def test_when_a_layout_gets_its_image(tmp_path, monkeypatch, n, image_at):
    """A small layout is imaged at its second file; a large one at its third, so that a large
    layout written twice (the stepper's two iterations per drive frequency) never pays for one."""
    rng = np.random.default_rng(7)
    w = ImageWriter()
    built = []
    real_build = _h5image.build_image
    monkeypatch.setattr(_h5image, "build_image", lambda path, plan: built.append(path.name) or real_build(path, plan))
    for k in range(5):
        p = _plan(rng, n=n, k=k)
        w.write(tmp_path / f"f{k}.h5", p)
        ImageWriter._write_h5py(tmp_path / f"ref{k}.h5", p)
        assert _contents(tmp_path / f"f{k}.h5") == _contents(tmp_path / f"ref{k}.h5")
    assert built == [f"f{image_at}.h5"] and len(w._images) == 1 and not w._refused
    w2 = ImageWriter()
    for k in range(2):
        w2.write(tmp_path / f"g{k}.h5", _plan(rng, n=n, k=k))
    assert bool(w2._images) == (image_at == 1)


def test_new_layouts_go_through_h5py_and_text_is_part_of_the_layout(tmp_path):
    rng = np.random.default_rng(4)
    w = ImageWriter()
    for k, n in enumerate([100, 200, 300, 400]):             # a new trial length every time
        w.write(tmp_path / f"a{k}.h5", _plan(rng, n=n))
    assert not w._images
    plans = [_plan(rng, n=100, k=k) for k in range(3)]
    plans[2].attrs[-2] = ("", "outcome", "converged")         # the last iteration of a run
    for k, p in enumerate(plans):
        w.write(tmp_path / f"b{k}.h5", p)
        with h5py.File(tmp_path / f"b{k}.h5") as f:
            assert f.attrs["outcome"] == p.attrs[-2][2]
            assert np.array_equal(f["state/u_ff"][:], p.datasets[2][1])


def test_layouts_that_cannot_be_imaged_are_written_by_h5py(tmp_path):
    rng = np.random.default_rng(5)
    w = ImageWriter()
    for k in range(3):
        p = _plan(rng, k=k)
        p.attr("", "pair", [1.0, 2.0])                       # not a plain number: no image
        w.write(tmp_path / f"c{k}.h5", p)
        with h5py.File(tmp_path / f"c{k}.h5") as f:
            assert list(f.attrs["pair"]) == [1.0, 2.0] and f.attrs["iteration"] == k
    assert not w._images


@pytest.mark.parametrize("n", [300, 40_000])   # checked against the first file; read back (> 256 kB)
def test_an_image_that_does_not_read_back_is_retired(tmp_path, monkeypatch, n):
    rng = np.random.default_rng(6)
    w = ImageWriter()
    checks = []
    real_matches = _h5image.matches
    monkeypatch.setattr(_h5image, "matches", lambda path, plan: checks.append(path) or real_matches(path, plan))
    real_build = _h5image.build_image

    def shifted_build(path, plan):
        img = real_build(path, plan)
        data = open(path, "rb").read()                            # the scratch file of the image
        return _h5image.Image(data, img.regions, [(o + 1, n, k) for o, n, k in img.slots])  # numbers one byte off

    monkeypatch.setattr(_h5image, "build_image", shifted_build)
    plans = [_plan(rng, n=n, k=k) for k in range(4)]
    for k, p in enumerate(plans):
        w.write(tmp_path / f"d{k}.h5", p)
        ImageWriter._write_h5py(tmp_path / f"ref{k}.h5", p)
        assert _contents(tmp_path / f"d{k}.h5") == _contents(tmp_path / f"ref{k}.h5")
    assert w._refused and not w._images
    assert len(checks) == (n > 1000)


def test_the_first_file_of_a_small_layout_checks_its_image(tmp_path, monkeypatch):
    rng = np.random.default_rng(12)
    w = ImageWriter()
    monkeypatch.setattr(_h5image, "matches", lambda path, plan: pytest.fail("read back"))
    plans = [_plan(rng, k=k) for k in range(4)]
    for k, p in enumerate(plans):
        w.write(tmp_path / f"s{k}.h5", p)
        ImageWriter._write_h5py(tmp_path / f"ref{k}.h5", p)
        for _, a in p.datasets:   # the caller reuses its buffers: the kept reference is a copy
            a[...] = 0
    img = next(iter(w._images.values()))
    assert img.checked and not w._refused
    for k in range(1, 4):
        assert _contents(tmp_path / f"s{k}.h5") == _contents(tmp_path / f"ref{k}.h5")
    assert (tmp_path / "s3.h5").read_bytes() == (tmp_path / "ref3.h5").read_bytes()


@pytest.mark.parametrize("n", [1, 4096, 200_000])
def test_short_writes_are_completed(tmp_path, monkeypatch, n):
    import os

    real = os.writev

    def one_piece_at_a_time(fd, vecs):
        v = memoryview(vecs[0]).cast("B")
        return real(fd, [v[: max(1, len(v) // 3)]])

    monkeypatch.setattr(os, "writev", one_piece_at_a_time)
    rng = np.random.default_rng(7)
    w = ImageWriter()
    for k in range(3):
        p = _plan(rng, n=n, k=k)
        w.write(tmp_path / f"s{k}.h5", p)
        ImageWriter._write_h5py(tmp_path / f"r{k}.h5", p)
        assert _contents(tmp_path / f"s{k}.h5") == _contents(tmp_path / f"r{k}.h5")


def _compact_plan(rng, n, drive_hz=5.0, k=0):
    u = rng.standard_normal(n)
    p = Plan()
    p.dataset("u", u, dtype=float)
    p.dataset("u_ff", u.copy(), dtype=float)          # equal, same attributes: one dataset, two names
    p.dataset("y", u.copy(), dtype=float)             # equal but other units: stored on its own
    p.dataset("drive_hz", np.full(n, drive_hz))       # constant: a fill value, no storage
    p.dataset("zeros", np.zeros(n))
    p.dataset("signed", np.r_[np.zeros(n - 1), -0.0])  # -0.0 is not 0.0
    for name, unit in (("u", "V"), ("u_ff", "V"), ("y", "counts")):
        p.attr(name, "units", unit)
    p.attr("", "iteration", k)
    return p


def _check_compact(path, p, n):
    with h5py.File(path) as f:
        assert f["u"].id == f["u_ff"].id and f["y"].id != f["u"].id
        assert f["y"].attrs["units"] == "counts" and f["u_ff"].attrs["units"] == "V"
        for name, a in p.datasets:
            assert f[name][()].tobytes() == a.tobytes()
        assert f["drive_hz"].id.get_storage_size() == 0 and f["zeros"].id.get_storage_size() == 0
        assert f["signed"].id.get_storage_size() == 8 * n
    assert path.stat().st_size < 4 * 8 * n


def test_repeated_and_constant_large_arrays_are_stored_once(tmp_path):
    rng = np.random.default_rng(9)
    n = 20_000                                        # 160 kB per array
    w = ImageWriter()
    for k, hz in enumerate([5.0, 5.0, 7.5, -2.0, 7.5]):   # the fill value is a number of the image
        p = _compact_plan(rng, n, hz, k)
        w.write(tmp_path / f"c{k}.h5", p)
        ImageWriter._write_h5py(tmp_path / f"r{k}.h5", p)
        _check_compact(tmp_path / f"c{k}.h5", p, n)
        assert _contents(tmp_path / f"c{k}.h5") == _contents(tmp_path / f"r{k}.h5")
        assert (tmp_path / f"c{k}.h5").stat().st_size == (tmp_path / f"r{k}.h5").stat().st_size
    assert len(w._images) == 1 and not w._refused and next(iter(w._images.values())).checked


def test_which_arrays_repeat_is_part_of_the_layout(tmp_path):
    rng = np.random.default_rng(10)
    n = 20_000
    w = ImageWriter()
    plans = [_compact_plan(rng, n, k=k) for k in range(6)]
    plans[4].datasets[3] = ("drive_hz", np.linspace(1.0, 2.0, n))   # no longer constant: stored
    plans[5].datasets[1] = ("u_ff", plans[5].datasets[1][1] + 1.0)  # no longer a repeat of u
    for k, p in enumerate(plans):
        w.write(tmp_path / f"p{k}.h5", p)
        ImageWriter._write_h5py(tmp_path / f"r{k}.h5", p)
        assert _contents(tmp_path / f"p{k}.h5") == _contents(tmp_path / f"r{k}.h5")
    with h5py.File(tmp_path / "p4.h5") as f:
        assert f["drive_hz"].id.get_storage_size() == 8 * n
    with h5py.File(tmp_path / "p5.h5") as f:
        assert f["u"].id != f["u_ff"].id
    assert not w._refused


def test_large_iteration_files_are_written_from_their_image(tmp_path):
    rng = np.random.default_rng(11)
    w = ImageWriter()
    for k in range(4):
        p = _plan(rng, n=300_000, k=k)                 # 7.2 MB of arrays
        w.write(tmp_path / f"b{k}.h5", p)
        ImageWriter._write_h5py(tmp_path / f"r{k}.h5", p)
        assert _contents(tmp_path / f"b{k}.h5") == _contents(tmp_path / f"r{k}.h5")
    img = next(iter(w._images.values()))
    assert img.checked and sum(len(g) for g in img.gaps) < 20_000   # the arrays' bytes are not kept


def test_new_datasets_are_the_bytes_h5py_writes(tmp_path):
    from ilcrun.store import _new_dataset

    items = [("f", np.arange(5.0)), ("scalar", np.float64(2.5)), ("count", np.int64(3)),
             ("mask", np.array([True, False])), ("empty", np.zeros(0)), ("text", "h\u00e9llo " * 300),
             ("codes", np.arange(4, dtype=np.int16)), ("g/x", np.arange(3.0)), ("strided", np.ones((3, 4))[:, :2]),
             ("f32", np.float32([1.5, 2.5]))]
    for how in ("h5py", "new"):
        with h5py.File(tmp_path / f"{how}.h5", "w", libver="earliest", track_order=True) as f:
            f.create_group("g")
            for name, a in items:
                if how == "h5py":
                    f.create_dataset(name, data=a, track_times=False)
                else:
                    _new_dataset(f, name, a)
    assert (tmp_path / "h5py.h5").read_bytes() == (tmp_path / "new.h5").read_bytes()


def test_large_arrays_of_an_h5py_file_are_written_after_hdf5_closes_it(tmp_path):
    """The first file of a layout goes through h5py, its large arrays by os.pwrite into storage
    HDF5 allocated for them (no fill value written): the file reads back exactly."""
    from h5py import h5d

    from ilcrun.store import DEFER_MIN_BYTES

    rng = np.random.default_rng(3)
    n = DEFER_MIN_BYTES // 8 + 1
    p = Plan()
    p.dataset("y", rng.standard_normal(n))
    p.dataset("small", rng.standard_normal(10))
    p.groups.append("state")
    p.dataset("state/u_ff", rng.standard_normal(n + 5))
    p.dataset("state/codes", rng.integers(-9, 9, n).astype(np.int64))
    p.attr("y", "units", "V")
    p.attr("", "iteration", 4)
    ImageWriter().write(tmp_path / "f.h5", p)
    with h5py.File(tmp_path / "f.h5") as f:
        for path, a in p.datasets:
            assert np.array_equal(f[path][()], a) and f[path].dtype == a.dtype
        fill = {path: f[path].id.get_create_plist().get_fill_time() for path, _ in p.datasets}
        assert f["y"].attrs["units"] == "V" and f.attrs["iteration"] == 4
    assert fill["y"] == fill["state/u_ff"] == fill["state/codes"] == h5d.FILL_TIME_NEVER
    assert fill["small"] != h5d.FILL_TIME_NEVER
