"""Run files are NeXus files: NeXus readers find the default plot (the convergence curve of the
index, the error against time of an iteration file), and every number carries its units."""

import os
import shutil

import h5py
import nexusformat.nexus as nx
import numpy as np
import pytest

from ilcrun import load_config, open_run, run_experiment
from ilcrun import runfile as rf

from conftest import CONFIGS


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A Lee 2008 run (sensor volts) and a piezo-stepper run (encoder counts, extra channels,
    a law with a state of many kinds), a few iterations each."""
    d = tmp_path_factory.mktemp("nexus")
    lee = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=3"])
    stepper = load_config(CONFIGS / "aarnoudse2019-walking-basis.yaml", ["iterations=1"])
    return {"lee": run_experiment(lee, d / "lee.h5").path, "stepper": run_experiment(stepper, d / "stepper.h5").path}


def _datasets(path) -> dict:
    """{path in the file: h5py dataset attributes as a dict} of every dataset, every path of a
    hard-linked one included, read with plain h5py."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name):
            link = f.get(name, getlink=True)
            if isinstance(link, h5py.HardLink) and isinstance(f[name], h5py.Dataset):
                ds = f[name]
                out[name] = {"attrs": {k: (v.decode() if isinstance(v, bytes) else v) for k, v in ds.attrs.items()},
                             "kind": ds.dtype.kind}
        f.visit_links(visit)
    return out


def test_the_index_plots_the_convergence_curve_by_default(runs):
    for name, path in runs.items():
        run = open_run(path)
        root = nx.nxload(path)
        data = root.plottable_data
        assert data.nxclass == "NXdata" and data.nxname == rf.CONVERGENCE
        assert data.nxgroup.nxclass == "NXentry" and root.attrs["default"] == data.nxgroup.nxname
        assert data.nxsignal.nxname == "rms_um" and data.nxsignal.attrs["units"] == "um"
        assert np.array_equal(data.nxsignal.nxdata, run.summary["rms_um"])
        (axis,) = data.nxaxes
        assert axis.nxname == "iteration" and np.array_equal(axis.nxdata, np.arange(len(run.iterations)))
        assert axis.attrs["units"] == rf.DIMENSIONLESS and axis.attrs["long_name"] == "iteration"
        assert [s.nxname for s in data.nxauxiliary_signals] == ["max_um"], name
        assert "@units = 'um'" in data.tree      # the fields are the entry's, not links out of it


def test_an_iteration_file_plots_its_error_against_time_by_default(runs):
    sensor = {"lee": "V", "stepper": "counts"}
    for name, path in runs.items():
        run = open_run(path)
        for i in (0, len(run.iterations) - 1):
            it = run.iterations[i]
            data = nx.nxload(rf.iteration_path(path, i)).plottable_data
            assert data.nxclass == "NXdata" and data.nxgroup.nxclass == "NXentry"
            assert data.nxsignal.nxname == "e" and np.array_equal(data.nxsignal.nxdata, it.e)
            assert data.nxsignal.attrs["units"] == sensor[name]
            (axis,) = data.nxaxes
            assert axis.nxname == "t" and axis.attrs["units"] == "s" and np.array_equal(axis.nxdata, it.t)
            aux = {s.nxname: s for s in data.nxauxiliary_signals}
            assert list(aux) == ["y", "r", "u"]
            assert aux["y"].attrs["units"] == aux["r"].attrs["units"] == sensor[name]
            assert aux["u"].attrs["units"] == "V"
            assert f"@units = '{sensor[name]}'" in data.tree and "@units = 's'" in data.tree
            assert np.array_equal(aux["y"].nxdata, it.y) and np.array_equal(aux["u"].nxdata, it.u)


def test_every_number_has_units_and_the_kinds_of_volts_are_told_apart(runs):
    """Walked with plain h5py: every numeric dataset of the index and of an iteration file has a
    text ``units``; DAC commands and sensor readings say which they are; the built-in law and
    driver declare the units of all their state entries, metrics and channels."""
    for name, path in runs.items():
        files = [path, rf.iteration_path(path, 0), rf.iteration_path(path, len(open_run(path).iterations) - 1)]
        for p in files:
            found = _datasets(p)
            numeric = {k: v for k, v in found.items() if v["kind"] in "iuf"}
            assert numeric and set(found) - set(numeric) <= {
                "config", "rig", "entry/title", "entry/start_time", "entry/end_time", "entry/config/type",
                "entry/config/description", "entry/config/data", "entry/instrument/name",
                "entry/instrument/profile/type", "entry/instrument/profile/description",
                "entry/instrument/profile/data"}, p
            for k, v in numeric.items():
                assert isinstance(v["attrs"].get("units"), str), (p, k)
                assert "not declared" not in v["attrs"].get("long_name", ""), (p, k)
            if p != path:
                units = "counts" if name == "stepper" else "V"
                for k in ("u", "u_ff"):
                    assert numeric[k]["attrs"]["units"] == "V" and "DAC V" in numeric[k]["attrs"]["long_name"]
                for k in ("r", "y", "e"):
                    assert numeric[k]["attrs"]["units"] == units
                    assert f"sensor {units}" in numeric[k]["attrs"]["long_name"]
                assert numeric["state/u_ff"]["attrs"]["units"] == "V"
            else:
                assert numeric["summary/rms_v"]["attrs"]["units"] == ("counts" if name == "stepper" else "V")
                assert numeric["summary/rms_pct"]["attrs"]["units"] == "%"
    stepper = _datasets(rf.iteration_path(runs["stepper"], 1))
    assert stepper["channels/alpha"]["attrs"]["units"] == "rad"
    assert stepper["channels/drive_hz"]["attrs"]["units"] == "Hz"
    assert stepper["state/theta_e"]["attrs"]["units"] == "m"
    index = _datasets(runs["stepper"])
    assert index["summary/fit_residual_rms_m"]["attrs"]["units"] == "m"
    assert index["summary/trend_rms_counts"]["attrs"]["units"] == "counts"


def test_the_rig_is_an_instrument_and_the_texts_are_notes(runs):
    path = runs["lee"]
    run = open_run(path)
    entry = nx.nxload(path)["entry"]
    assert entry.nxclass == "NXentry" and str(entry["title"]) == run.name
    assert entry["instrument"].nxclass == "NXinstrument"
    assert str(entry["instrument/name"]) == run.attrs["rig_name"]
    for note, text in (("instrument/profile", run.rig_text), ("config", run.config_text)):
        assert entry[note].nxclass == "NXnote" and str(entry[f"{note}/type"]) == rf.YAML_TYPE
        assert entry[f"{note}/data"].nxvalue.rstrip() == text.rstrip()     # nexusformat strips the text
    with h5py.File(path, "r") as f:     # hard links within the file: the same objects
        assert f["entry/convergence/rms_um"] == f["summary/rms_um"]
        assert f["entry/instrument/profile/data"] == f["rig"]


def test_the_attributes_a_reader_knows_are_unchanged(runs):
    """The NeXus attributes are neither metrics of an iteration nor attributes the writer keeps."""
    run = open_run(runs["lee"])
    assert not set(rf.NEXUS_ATTRS) & set(run.metrics(1))
    assert not set(rf.NEXUS_ATTRS) & set(run.iterations[1].metrics)


def _layout(path, skip=("run_id", "started_utc", "updated_utc", "ended_utc", "start_time", "end_time")) -> dict:
    """{object path: {attribute: value}} of every group and dataset of a file, the values that
    differ between two recordings of one run left out."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name):
            obj = f.get(name)
            if obj is None:     # an external link (the index's iterations/)
                return
            attrs = {k: str(v) for k, v in obj.attrs.items() if k not in skip}
            if isinstance(obj, h5py.Dataset) and name.rsplit("/", 1)[-1] not in skip:
                attrs["_shape"] = obj.shape
            out[name] = attrs
        f.visit_links(visit)
        out["/"] = {k: str(v) for k, v in f.attrs.items() if k not in skip}
    return out


def test_a_resumed_run_writes_the_same_layout_and_attributes(tmp_path):
    from ilcrun.experiment import resume_experiment

    cfg = load_config(CONFIGS / "aarnoudse2019-walking-basis.yaml", ["iterations=2"])
    full = run_experiment(cfg, tmp_path / "full.h5").path
    part = run_experiment(cfg, tmp_path / "part.h5").path
    os.remove(tmp_path / "part.h5.d" / "00002.h5")
    with h5py.File(part, "a") as f:
        f.attrs["status"] = "aborted"
    resume_experiment(part)
    assert _layout(part) == _layout(full)
    for i in range(3):
        assert _layout(rf.iteration_path(part, i)) == _layout(rf.iteration_path(full, i)), i


def test_an_iteration_file_copied_alone_still_plots(tmp_path, runs):
    alone = tmp_path / "it.h5"
    shutil.copy(rf.iteration_path(runs["lee"], 2), alone)
    data = nx.nxload(alone).plottable_data
    assert data.nxsignal.nxname == "e" and data.nxsignal.shape == (500,)


@pytest.mark.parametrize("config", ["feng2017-c4", "aarnoudse2019-walking-grid"])
def test_the_built_in_laws_declare_the_units_of_their_state(tmp_path, config):
    """The wavelet projection ILC (FIR coefficients, located samples, a bandwidth profile) and the
    grid law of the stepper (nominal-angle records, fractions): no state entry or metric without
    a declared unit."""
    path = run_experiment(load_config(CONFIGS / f"{config}.yaml", ["iterations=1"]), tmp_path / "r.h5").path
    for p in (path, rf.iteration_path(path, 1)):
        found = {k: v for k, v in _datasets(p).items() if v["kind"] in "iuf"}
        assert any(k.startswith("state/") for k in found) or p == path
        for k, v in found.items():
            assert isinstance(v["attrs"].get("units"), str), (p, k)
            assert "not declared" not in v["attrs"].get("long_name", ""), (p, k)


def test_nexusformat_finds_no_error_in_either_file(runs, capsys):
    """nexusformat's base-class check (its warnings: the ilcrun attributes and datasets at the
    root, which NeXus does not define)."""
    for path in runs.values():
        for p in (path, rf.iteration_path(path, 1)):
            warnings, errors = nx.nxload(p).check(level="error")
            assert errors == 0, (p, capsys.readouterr().out[-2000:])


def test_the_signal_units_are_the_format_constants():
    assert {k: u for k, (u, _) in rf.signal_units().items()} == rf.UNITS
    assert set(rf.summary_units()) == set(rf.SUMMARY_KEYS)
