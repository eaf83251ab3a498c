"""ilcrun analyze and the run-analysis API on real run files."""

import json
import os

import h5py
import numpy as np
import pytest

from conftest import CONFIGS

from ilcrun import dwt_locations, dwt_report, open_run, rms_convergence, wvd_report
from ilcrun.errors import IlcrunError


def _not_blank(path):
    import matplotlib.image

    img = matplotlib.image.imread(str(path))
    assert img.ndim == 3 and img.std() > 0
    colours = np.unique(img.reshape(-1, img.shape[-1]), axis=0)
    assert len(colours) > 1


def _snapshot(run_path):
    files = [run_path, *sorted((run_path.parent / (run_path.name + ".d")).glob("*.h5"))]
    return {str(p): (p.read_bytes(), os.stat(p).st_mtime_ns) for p in files}


@pytest.fixture(scope="module")
def schedule_run(tmp_path_factory):
    """A SCILC run whose schedule scales the reference at 3 and changes the drive frequency at 5."""
    from ilcrun import load_config, run_experiment

    d = tmp_path_factory.mktemp("sched")
    text = (CONFIGS / "lee2008-scilc-bsn.yaml").read_text().replace("iterations: 50", "iterations: 6")
    text += """
watchdog: {rise_over_best: 100.0}
schedule:
  - {iteration: 3, delay_s: 0.0, scale: 0.5}
  - iteration: 5
    trajectory: {kind: sine, frequency_hz: 20.0, stroke_um: 32.0, cycles: 10}
"""
    cfg_path = d / "sched.yaml"
    cfg_path.write_text(text)
    return run_experiment(load_config(cfg_path), d / "sched.h5").path


def test_convergence_table_json_csv_and_figure(lee_runs, cli, tmp_path):
    run = lee_runs["lee2008-scilc-bsn"]
    before = _snapshot(run)
    code, out, err = cli("analyze", run, "--json", "--out-dir", tmp_path)
    assert code == 0, err
    data = json.loads(out)
    api = rms_convergence(run)
    np.testing.assert_allclose(data["rms_pct"], api["rms_pct"])
    np.testing.assert_allclose(data["max_um"], api["max_um"])
    assert data["iteration"] == list(range(51)) and data["reference_changes"] == []
    assert data["noise_floor_pct"] == pytest.approx(0.15, rel=0.01)
    png = tmp_path / "convergence.png"
    _not_blank(png)
    assert json.loads((tmp_path / "convergence.json").read_text())["rms_v"] == data["rms_v"]

    code, out, _ = cli("analyze", run, "--csv", "--no-figure")
    rows = out.strip().splitlines()
    assert code == 0 and rows[0].startswith("iteration,reference_id,drive_frequency_hz,rms_v")
    assert len(rows) == 52 and float(rows[1].split(",")[7]) == pytest.approx(api["rms_pct"][0])

    code, out, _ = cli("analyze", run, "--log", "--figure", tmp_path / "conv.svg")
    assert code == 0 and "RMS %" in out and "noise floor" in out
    assert (tmp_path / "conv.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "conv.json").exists()
    assert _snapshot(run) == before


def test_default_figure_dir_is_beside_the_run(lee_runs, cli, tmp_path):
    import shutil

    src = lee_runs["lee2008-cite-bsn"]
    run = tmp_path / "cite.h5"
    shutil.copy(src, run)
    shutil.copytree(src.parent / (src.name + ".d"), tmp_path / "cite.h5.d")
    code, out, err = cli("analyze", run)
    assert code == 0, err
    assert "status diverged" in out
    _not_blank(tmp_path / "cite.analysis" / "convergence.png")


def test_wvd_reports_bands_and_matches_api(lee_runs, cli, tmp_path):
    run = lee_runs["lee2008-scilc-bsn"]
    before = _snapshot(run)
    code, out, err = cli("analyze", run, "wvd", "--iteration", 2, "--json", "--out-dir", tmp_path)
    assert code == 0, err
    data = json.loads(out)
    api = wvd_report(run, 2)
    assert data["kind"] == "spwvd" and data["iteration"] == 2
    assert len(data["bands"]) == len(api["bands"]) >= 1
    for b, a in zip(data["bands"], api["bands"]):
        assert b["f_lo_hz"] == pytest.approx(a["f_lo_hz"]) and b["share"] == pytest.approx(a["share"])
        assert b["f_lo_fs"] == pytest.approx(a["f_lo_hz"] / 1000.0)
    # The learnable error of an early iteration sits in a low band below 0.08 fs (Lee Fig. 8).
    low = data["bands"][0]
    assert low["f_lo_fs"] == 0.0 and low["f_hi_fs"] < 0.08 and low["periodogram_share"] > 0.9
    np.testing.assert_allclose(data["eds"], api["eds"])
    _not_blank(tmp_path / "wvd-00002.png")
    npz = np.load(tmp_path / "wvd-00002.npz")
    np.testing.assert_allclose(npz["tfr"], api["tfr"])
    beside = json.loads((tmp_path / "wvd-00002.json").read_text())
    assert beside["bands"] == data["bands"]
    # the numbers say how the figure's um come from the recorded volts (Lee's sensor gain is negative)
    assert beside["error_unit"] == "um" and api["error_scale"] < 0
    assert beside["error_scale"] == pytest.approx(api["error_scale"])
    assert _snapshot(run) == before


def test_wvd_bounded_options_and_text(lee_runs, cli, tmp_path):
    run = lee_runs["lee2008-scilc-bsn"]
    code, out, err = cli("analyze", run, "wvd", "-i", 3, "--kind", "pwvd", "--max-times", 100,
                         "--n-freq", 128, "--freq-window", 63, "--figure", tmp_path / "w.pdf")
    assert code == 0, err
    assert "100 times x 128 bins" in out and "f_lo/fs" in out
    assert (tmp_path / "w.pdf").read_bytes()[:4] == b"%PDF" and (tmp_path / "w.npz").exists()
    assert np.load(tmp_path / "w.npz")["tfr"].shape == (128, 100)
    code, out, err = cli("analyze", run, "wvd", "-i", 2, "--remove-mean", "--json", "--no-figure")
    data = json.loads(out)
    assert code == 0 and data["remove_mean"] is True
    assert [b["share"] for b in data["bands"]] == pytest.approx(
        [b["share"] for b in wvd_report(run, 2, remove_mean=True)["bands"]])
    code, _, err = cli("analyze", run, "wvd", "-i", 3, "--n-freq", 64, "--freq-window", 101, "--no-figure")
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_dwt_single_iteration(lee_runs, cli, tmp_path):
    run = lee_runs["lee2008-scilc-bsn"]
    code, out, err = cli("analyze", run, "dwt", "--iteration", 3, "--json", "--out-dir", tmp_path)
    assert code == 0, err
    data = json.loads(out)
    api = dwt_report(run, 3)
    assert data["locations"] == api["locations"].tolist() and len(data["locations"]) == 5
    assert data["ranges_hz"]["cD2"] == [125.0, 250.0] and data["level"] == 2
    _not_blank(tmp_path / "dwt-00003.png")
    _not_blank(tmp_path / "dwt-00003-maxima.png")
    beside = json.loads((tmp_path / "dwt-00003.json").read_text())
    assert beside["error_unit"] == data["error_unit"] == "um"
    assert beside["error_scale"] == pytest.approx(api["error_scale"])
    npz = np.load(tmp_path / "dwt-00003.npz")
    np.testing.assert_allclose(npz["cD2"], api["details"]["cD2"])
    # the check independent of the DWT: the envelope's peaks in cD2's band, and the offsets to them
    from ilcrun.analysis.hf_peaks import envelope_peaks, match_offsets

    e = open_run(run).iterations[3].e
    ref, half = envelope_peaks(e, 1000.0, count=5), envelope_peaks(e, 1000.0, count=None, rel_height=0.5)
    assert data["envelope_peaks"] == ref.tolist() and data["envelope_peaks_half"] == half.tolist()
    assert data["offsets"] == match_offsets(api["locations"], ref).tolist()
    assert data["offsets_half"] == match_offsets(api["locations"], half).tolist()
    code, out, _ = cli("analyze", run, "dwt", "-i", 3, "--level", 3, "--count", 3, "--wavelet", "db2",
                       "--no-figure")
    assert code == 0 and "cD3" in out and "t3=" in out and "t4=" not in out
    assert "check: peaks of the error's Hilbert envelope in 62.5-125 Hz" in out and "3 highest" in out


def test_dwt_locations_across_iterations(lee_runs, cli, tmp_path):
    run = lee_runs["lee2008-scilc-bsn"]
    code, out, err = cli("analyze", run, "dwt", "--iterations", "2:6", "--json", "--out-dir", tmp_path)
    assert code == 0, err
    data = json.loads(out)
    api = dwt_locations(run, range(2, 7))
    assert data["iterations"] == [2, 3, 4, 5, 6]
    assert data["locations"] == api["locations"].tolist()
    assert data["error_unit"] == "um" and data["error_scale"] == pytest.approx(api["error_scale"])
    for row, i in enumerate(range(2, 7)):           # each row's check is the one-iteration report's
        one = dwt_report(run, i)
        assert data["max_offset"][row] == int(np.max(np.abs(one["offsets"])))
        assert data["max_offset_half"][row] == int(np.max(np.abs(one["offsets_half"])))
    _not_blank(tmp_path / "dwt-locations-00002-00006.png")
    code, out, _ = cli("analyze", run, "dwt", "--iterations", "2:6", "--no-figure")
    assert code == 0 and len(out.strip().splitlines()) == 2 + 5
    code, _, err = cli("analyze", run, "dwt", "--iterations", "40:60")
    assert code == 2 and "not in the run" in err


def test_schedule_changes_are_listed_and_marked(schedule_run, cli, tmp_path):
    code, out, err = cli("analyze", schedule_run, "--json", "--out-dir", tmp_path)
    assert code == 0, err
    data = json.loads(out)
    assert data["reference_id"] == [0, 0, 0, 1, 1, 2, 2]
    assert data["reference_changes"] == [3, 5] and data["frequency_changes"] == [5]
    assert data["drive_frequency_hz"] == [10.0] * 5 + [20.0] * 2
    _not_blank(tmp_path / "convergence.png")
    code, out, _ = cli("analyze", schedule_run, "--no-figure")
    assert "reference changes at 3, 5" in out and "drive frequency changes at 5" in out


def test_convergence_plot_draws_change_marks(schedule_run, tmp_path):
    import matplotlib

    from ilcrun.analysis.run_plots import plot_convergence

    with matplotlib.rc_context({"svg.fonttype": "none"}):
        svg = tmp_path / "c.svg"
        plot_convergence(rms_convergence(schedule_run), svg, log=True)
    text = open(svg).read()
    assert "reference change @ 3" in text and "reference and frequency change @ 5" in text
    assert "noise floor" in text


def test_interrupted_run_reads_completed_iterations(tmp_path, cli):
    from ilcrun import load_config, run_experiment

    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=3"])
    path = run_experiment(cfg, tmp_path / "part.h5").path
    with h5py.File(path, "r+") as f:  # as a writer that died mid-run leaves it
        f.attrs["status"] = "running"
    code, out, err = cli("analyze", path, "--json", "--no-figure")
    assert code == 0, err
    assert json.loads(out)["status"] == "interrupted" and len(json.loads(out)["iteration"]) == 4
    code, out, err = cli("analyze", path, "wvd", "--no-figure")
    assert code == 0 and "iteration 3" in out


def test_bad_run_files_and_arguments(tmp_path, lee_runs, cli):
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    for args in ((junk,), (foreign,), (junk, "wvd"), (tmp_path / "missing.h5", "dwt"),
                 (lee_runs["lee2008-scilc-bsn"], "wvd", "-i", 99),
                 (lee_runs["lee2008-scilc-bsn"], "--figure", tmp_path / "x.bogus")):
        code, out, err = cli("analyze", *args)
        assert code == 2, (args, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_compare_runs_like_lee_fig12(lee_runs, schedule_run, cli, tmp_path):
    from ilcrun.analysis.run import compare_runs

    scilc, cite = lee_runs["lee2008-scilc-bsn"], lee_runs["lee2008-cite-bsn"]
    before = _snapshot(scilc)
    conv = compare_runs([scilc, cite, schedule_run])
    assert [r["name"] for r in conv["rows"]][:2] == ["lee2008-scilc-bsn", "lee2008-cite-bsn"]
    assert [r["run"] for r in conv["rows"]] == [str(p) for p in (scilc, cite, schedule_run)]
    assert [r["index"] for r in conv["rows"]] == [0, 1, 2]
    for r, path in zip(conv["rows"], (scilc, cite, schedule_run)):
        want = rms_convergence(path)
        assert r["rms_pct_series"] == pytest.approx(list(want["rms_pct"]))
        assert r["status"] == want["status"] and r["final_rms_pct"] == pytest.approx(want["rms_pct"][-1])
    assert conv["rows"][1]["status"] == "diverged"
    assert conv["reference_changes"] == [3, 5]                 # the schedule run's changes
    code, out, err = cli("analyze", scilc, cite, "--out-dir", tmp_path)
    assert code == 0, err
    assert "2 runs" in out and "diverged" in out and f"wrote    {tmp_path / 'compare.png'}" in out
    _not_blank(tmp_path / "compare.png")
    assert json.loads((tmp_path / "compare.json").read_text())["rows"][0]["name"] == "lee2008-scilc-bsn"
    assert _snapshot(scilc) == before                          # read only
    for args, needle in [((scilc, cite, "wvd"), "works on one run"), ((scilc, cite, "--csv"), "--csv is for one"),
                         ((scilc, tmp_path), "is a folder")]:
        code, _, err = cli("analyze", *args)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, (args, err)


def test_errors_at_one_iteration_like_feng_fig14(lee_runs, cli, tmp_path):
    from ilcrun import errors_at, open_run

    scilc, cite = lee_runs["lee2008-scilc-bsn"], lee_runs["lee2008-cite-bsn"]
    before = _snapshot(scilc)
    data = errors_at([scilc, cite], 3)
    assert data["iteration"] == 3 and [r["name"] for r in data["rows"]] == ["lee2008-scilc-bsn", "lee2008-cite-bsn"]
    for r, path in zip(data["rows"], (scilc, cite)):
        run = open_run(path)
        assert r["rms_um"] == pytest.approx(run.summary["rms_um"][3], rel=1e-9)     # the summary's own number
        assert r["max_um"] == pytest.approx(run.summary["max_um"][3], rel=1e-9)
        assert r["e_um"].shape == r["t_s"].shape == run.iterations[3].e.shape
    t0, t1 = data["zoom_s"]                       # default: around the largest error of any run
    big = max(data["rows"], key=lambda r: np.max(np.abs(r["e_um"])))
    assert t0 <= big["t_s"][np.argmax(np.abs(big["e_um"]))] <= t1 and t1 > t0
    assert errors_at([scilc], 3, (0.1, 0.2))["zoom_s"] == (0.1, 0.2)
    with pytest.raises(IlcrunError, match="iteration 99 is not in"):
        errors_at([scilc, cite], 99)
    with pytest.raises(IlcrunError, match="end must come after"):
        errors_at([scilc], 3, (0.2, 0.1))

    code, out, err = cli("analyze", scilc, cite, "--errors-at", 3, "--zoom", "0.1:0.3", "--out-dir", tmp_path)
    assert code == 0, err
    assert out.startswith("tracking errors at iteration 3") and "lee2008-cite-bsn" in out
    _not_blank(tmp_path / "errors-3.png")
    nums = json.loads((tmp_path / "errors-3.json").read_text())
    assert nums["zoom_s"] == [0.1, 0.3] and nums["runs"][1]["max_um"] == pytest.approx(data["rows"][1]["max_um"])
    assert np.allclose(np.load(tmp_path / "errors-3.npz")["e_um_0"], data["rows"][0]["e_um"])
    code, out, err = cli("analyze", scilc, "--errors-at", 3, "--json", "--no-figure")
    assert code == 0 and json.loads(out)["runs"][0]["rms_um"] == pytest.approx(data["rows"][0]["rms_um"])
    assert _snapshot(scilc) == before                          # read only
    for args, needle in [((scilc, "--zoom", "0:1"), "--zoom is for --errors-at"),
                         ((scilc, "--errors-at", 3, "--zoom", "abc"), "expected T0:T1"),
                         ((scilc, "--errors-at", 3, "wvd"), "exclude each other"),
                         ((scilc, "--errors-at", 3, "--csv"), "--csv is for"),
                         ((scilc, "--errors-at", 99), "iteration 99 is not in"),
                         ((scilc, tmp_path, "--errors-at", 1), "is a folder")]:
        code, _, err = cli("analyze", *args)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, (args, err)


def test_subcommand_help_needs_no_run_file(cli):
    for args in (("wvd", "--help"), ("--json", "wvd", "--help"), ("nosuch.h5", "dwt", "-h"),
                 ("--no-figure", "--out-dir", "x", "dwt", "--help")):
        code, out, err = cli("analyze", *args)
        sub = "wvd" if "wvd" in args else "dwt"
        assert code == 0 and out.startswith(f"Usage: ilcrun analyze RUN {sub}"), (args, out, err)
