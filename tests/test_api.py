"""The functions behind the commands, called from Python as a notebook would."""

import json

import numpy as np
import pytest

from ilcrun.errors import ConfigError, EnvironmentProblem, IlcrunError


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    from ilcrun import load_config, run_experiment

    cfg = load_config("lee2008-scilc-bsn", ["iterations=3"])
    return run_experiment(cfg, tmp_path_factory.mktemp("api") / "small.h5").path


def test_every_exported_name_resolves():
    import ilcrun
    import ilcrun.analysis
    import ilcrun.config
    import ilcrun.sweep

    for mod in (ilcrun, ilcrun.analysis, ilcrun.config, ilcrun.sweep):
        for name in mod.__all__:
            assert getattr(mod, name) is not None, (mod.__name__, name)
    with pytest.raises(AttributeError, match="no attribute 'nosuch'"):
        ilcrun.nosuch


# -- iteration selection, zoom window -------------------------------------------------------------

@pytest.mark.parametrize("spec, n, want", [
    ("2:5", 10, [2, 3, 4, 5]), ("0:9:3", 10, [0, 3, 6, 9]), ("7:", 10, [7, 8, 9]), (":2", 10, [0, 1, 2]),
    ("1,4, 6", 10, [1, 4, 6]), (" 3 ", 10, [3]),
])
def test_parse_iterations(spec, n, want):
    from ilcrun.analysis import parse_iterations

    assert parse_iterations(spec, n) == want


@pytest.mark.parametrize("spec, needle", [
    ("a:b", "use A:B"), ("1:2:3:4", "use A:B"), ("0:5:0", "use A:B"), ("5:2", "selects no iteration"),
    (",", "selects no iteration"), ("0:10", "iteration 10 is not in the run (it holds 0..9)"), ("-1", "iteration -1"),
])
def test_parse_iterations_refuses(spec, needle):
    from ilcrun.analysis import parse_iterations

    with pytest.raises(IlcrunError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        parse_iterations(spec, 10)


def test_parse_zoom():
    from ilcrun.analysis import parse_zoom

    assert parse_zoom(None) is None
    assert parse_zoom("0.05:0.07") == (0.05, 0.07)
    for bad in ("0.05", "a:b", "0:inf", "1:2:3"):
        with pytest.raises(IlcrunError, match="--zoom"):
            parse_zoom(bad)


# -- DWT energies ----------------------------------------------------------------------------------

@pytest.mark.parametrize("wavelet", ["db1", "db4", "sym5"])
def test_detail_energies_add_up_to_the_record_energy(wavelet):
    """With an orthogonal wavelet the coefficient energies sum to the signal's (Parseval)."""
    import pywt

    from ilcrun.analysis import detail_energies

    e = np.random.default_rng(3).normal(size=1024)
    coeffs = pywt.wavedec(e, wavelet, level=4, mode="periodization")
    details = {"cA4": coeffs[0], **{f"cD{4 - j}": c for j, c in enumerate(coeffs[1:])}}
    energy = detail_energies(details)
    assert set(energy) == set(details)
    assert sum(energy.values()) == pytest.approx(float(np.sum(e ** 2)), rel=1e-10)
    assert energy["cD1"] == pytest.approx(float(np.sum(coeffs[-1] ** 2)))


# -- JSON and the figure bundle --------------------------------------------------------------------

def test_jsonable_is_strict_json():
    from ilcrun.analysis import jsonable

    obj = {1: np.arange(3), "x": np.float32(0.5), "bad": [np.nan, np.inf, -np.inf], "t": (np.int64(2), "s")}
    out = jsonable(obj)
    assert out == {"1": [0, 1, 2], "x": 0.5, "bad": [None, None, None], "t": [2, "s"]}
    json.dumps(out, allow_nan=False)


def test_write_figure_bundle(tmp_path):
    from ilcrun.analysis import write_figure_bundle

    fig = tmp_path / "sub" / "f.svg"
    extra = tmp_path / "sub" / "f-more.svg"

    def draw(p):
        p.write_text("figure")
        extra.write_text("figure")

    files = write_figure_bundle(fig, draw, {"a": np.array([1.0, np.nan])}, {"x": [1, 2, 3]}, also=[extra])
    assert files == [fig, tmp_path / "sub" / "f-more.svg", fig.with_suffix(".json"), fig.with_suffix(".npz")]
    assert json.loads(fig.with_suffix(".json").read_text()) == {"a": [1.0, None]}
    assert np.load(fig.with_suffix(".npz"))["x"].tolist() == [1, 2, 3]
    no_arrays = write_figure_bundle(tmp_path / "g.png", lambda p: p.write_text("g"), {})
    assert [p.suffix for p in no_arrays] == [".png", ".json"]


def test_write_figure_bundle_errors(tmp_path):
    from ilcrun.analysis import write_figure_bundle

    def bad(p):
        raise ValueError("cannot draw this")

    with pytest.raises(IlcrunError, match="cannot draw this"):
        write_figure_bundle(tmp_path / "f.png", bad, {})
    (tmp_path / "file").write_text("")
    with pytest.raises(EnvironmentProblem, match="cannot write"):
        write_figure_bundle(tmp_path / "file" / "f.png", lambda p: None, {})


def test_figure_path_and_format():
    from pathlib import Path

    from ilcrun.analysis.report import check_figure_path, figure_path

    assert figure_path(None, "d", "conv") == Path("d/conv.png")
    assert figure_path("x/f", "d", "conv") == Path("x/f.png")
    assert figure_path("x/f.pdf", "d", "conv") == Path("x/f.pdf")
    check_figure_path("a.svg")
    with pytest.raises(IlcrunError, match="unsupported figure format 'docx'"):
        check_figure_path("a.docx")


# -- analyses of a run -----------------------------------------------------------------------------

def test_analyze_returns_what_the_command_prints(small_run, tmp_path, cli):
    from ilcrun import analyze, open_run

    rep = analyze(small_run, out_dir=tmp_path)
    s = open_run(small_run).summary
    assert rep.numbers["rms_pct"].tolist() == s["rms_pct"].tolist()
    assert [p.name for p in rep.files] == ["convergence.png", "convergence.json"]
    assert all(p.exists() for p in rep.files)
    code, out, _ = cli("analyze", small_run, "--no-figure")
    assert code == 0 and out.rstrip("\n") == rep.text
    assert analyze(small_run, no_figure=True).files == []


def test_analyze_dwt_one_and_many(small_run, tmp_path):
    from ilcrun import analyze_dwt

    one = analyze_dwt(small_run, 2, out_dir=tmp_path)
    e = one.numbers["detail_energy_v2"]
    assert set(e) == {"cD1", "cD2", "cD3", "cD4"} and all(v >= 0 for v in e.values())
    assert [p.name for p in one.files] == ["dwt-00002.png", "dwt-00002-maxima.png", "dwt-00002.json",
                                           "dwt-00002.npz"]
    many = analyze_dwt(small_run, iterations="1:3", no_figure=True)
    same = analyze_dwt(small_run, iterations=[1, 2, 3], no_figure=True)
    assert many.numbers["iterations"].tolist() == [1, 2, 3] and many.text == same.text
    with pytest.raises(IlcrunError, match="exclude each other"):
        analyze_dwt(small_run, 1, "1:2")
    with pytest.raises(IlcrunError, match="not a discrete PyWavelets wavelet"):
        analyze_dwt(small_run, wavelet="morl")


def test_analyze_wvd_and_errors_at(small_run):
    from ilcrun import analyze_errors_at, analyze_wvd

    w = analyze_wvd(small_run, max_times=64, n_freq=128, no_figure=True)
    assert w.numbers["iteration"] == 3 and w.text.splitlines()[1].startswith("band")
    shares = [b["share"] for b in w.numbers["bands"]]
    assert all(0 <= s <= 1 for s in shares)
    e = analyze_errors_at([small_run, small_run], 1, no_figure=True)
    assert len(e.numbers["runs"]) == 2 and e.numbers["runs"][0]["rms_um"] == e.numbers["runs"][1]["rms_um"]


def test_analyses_of_run_files_refuse_a_folder(small_run, tmp_path):
    from ilcrun import analyze, analyze_compare, analyze_errors_at

    for call in (lambda: analyze(tmp_path), lambda: analyze_compare([small_run, tmp_path]),
                 lambda: analyze_errors_at([tmp_path], 1)):
        with pytest.raises(IlcrunError, match="is a folder, not a run file"):
            call()


def test_inspect_run(small_run):
    from ilcrun import inspect_run, open_run

    rep = inspect_run(small_run, state=True, as_json=True)
    assert rep.damaged == [] and rep.damaged_message is None
    assert rep.data["summary"]["rms_pct"] == open_run(small_run).summary["rms_pct"].tolist()
    assert [s["iteration"] for s in rep.data["state"]] == [0, 1, 2, 3]
    text = inspect_run(small_run, config=True).text
    assert "status completed" in text and "config:" in text


def test_inspect_state_cells():
    from ilcrun.analysis.summary import state_json, state_text

    assert state_text(b"abc") == "abc" and state_json(np.float64(0.25)) == 0.25
    assert state_text(np.arange(3)) == "[0 1 2]" and state_json(np.arange(3)) == [0, 1, 2]
    assert state_json(np.arange(20.0)) == {"shape": [20], "min": 0.0, "max": 19.0}
    assert state_text(np.arange(20.0)) == "(20,) 0 .. 19"


# -- designs -------------------------------------------------------------------------------------

@pytest.fixture
def feng_model():
    from ilcrun.design import FENG2017_FEEDBACK, FENG2017_FS_HZ, FENG2017_PLANT, PlantModel

    return PlantModel(b=np.asarray(FENG2017_PLANT[0]), a=np.asarray(FENG2017_PLANT[1]), fs_hz=FENG2017_FS_HZ,
                      source="Feng 2017", feedback=FENG2017_FEEDBACK)


def test_design_q_filter_matches_the_conditions(feng_model, tmp_path):
    from ilcrun.design import design_q_filter, qfilter_condition

    rep = design_q_filter(model=feng_model, cutoff_hz=[100, 400], out_dir=tmp_path, no_plots=True)
    for got, f in zip(rep.data["lti"], (100, 400)):
        want = qfilter_condition(feng_model.tf, feng_model.feedback, 4, f, feng_model.fs_hz)
        assert got["norm_inf"] == pytest.approx(want.norm_inf) and got["holds"] == want.holds
    assert json.loads((tmp_path / "qfilter.json").read_text())["lti"][0]["norm_inf"] == rep.data["lti"][0]["norm_inf"]
    assert rep.files == [str(tmp_path / "qfilter.json")]
    assert rep.text.count("LTI Q") == 2
    no_fb = design_q_filter(model=feng_model, cutoff_hz=[100], no_feedback=True, out_dir=tmp_path, no_plots=True)
    assert no_fb.data["feedback"] is None and "C_fb: none" in no_fb.text


def test_design_q_filter_ltv(feng_model, tmp_path):
    from ilcrun.design import design_q_filter

    a = design_q_filter(model=feng_model, ltv=(120, 400, 20), locations="100,300", samples=500, max_iter=20,
                        out_dir=tmp_path, no_plots=True)
    b = design_q_filter(model=feng_model, ltv=(120, 400, 20), locations=[100, 300], samples=500, max_iter=20,
                        out_dir=tmp_path, no_plots=True)
    assert a.data["ltv"]["sigma_max"] == b.data["ltv"]["sigma_max"] > 0
    assert a.data["ltv"]["profile"]["locations"] == [100, 300]


@pytest.mark.parametrize("kwargs, needle", [
    ({}, "give --cutoff-hz"),
    ({"cutoff_hz": [9000]}, "Nyquist"),
    ({"ltv": (120, 400, 20)}, "--ltv needs --locations"),
    ({"ltv": (120, 400, 20), "locations": "1,x", "samples": 100}, "comma-separated"),
    ({"ltv": (120, 400, 20), "locations": "1,200", "samples": 100}, "must lie in 0 ... 99"),
    ({"cutoff_hz": [100], "samples": 100}, "go with --ltv"),
])
def test_design_q_filter_refuses(feng_model, tmp_path, kwargs, needle):
    from ilcrun.design import design_q_filter

    with pytest.raises(ConfigError, match=needle):
        design_q_filter(model=feng_model, out_dir=tmp_path, no_plots=True, **kwargs)


def test_design_model_needs_exactly_one():
    from ilcrun.design import design_model

    with pytest.raises(ConfigError, match="exactly one"):
        design_model()
    with pytest.raises(ConfigError, match="exactly one"):
        design_model("lee2008-12bit", "m.yaml")
    assert design_model("lee2008-12bit").fs_hz > 0


def test_design_bsn_selects_b4_for_lee(tmp_path):
    from ilcrun.design import design_bsn

    rep = design_bsn("lee2008-12bit", learning_gain=-5, feedback_gain=-5, half_width=[3, 4, 5, 6],
                     band=(0.08, 0.15), a_points=21, out_dir=tmp_path, no_plots=True)
    assert rep.data["selection"]["half_width"] == 4
    assert json.loads((tmp_path / "bsn.json").read_text())["half_widths"] == [3, 4, 5, 6]
    with pytest.raises(ConfigError, match="negative"):
        design_bsn("lee2008-12bit", learning_gain=-5, feedback_gain=-5, half_width=[4], threshold_db=3,
                   out_dir=tmp_path)


def test_identify_rig_saves_the_model(tmp_path):
    from ilcrun.design import identify_rig, load_model

    run = tmp_path / "id.h5"
    rep = identify_rig("lee2008-12bit", "3,1", duration_s=2.0, out=run, model_out=tmp_path / "m.yaml", no_plot=True)
    saved = load_model(tmp_path / "m.yaml")
    np.testing.assert_allclose(saved.b, rep.data["model"]["b"])
    assert rep.data["files"] == {"run": str(run), "model": str(tmp_path / "m.yaml"), "plot": None}
    assert rep.text.splitlines()[-1] == f"wrote    {tmp_path / 'm.yaml'}"
    with pytest.raises(ConfigError, match="already exists"):
        identify_rig("lee2008-12bit", "3,1", out=run, model_out=tmp_path / "m.yaml")


# -- sweep ----------------------------------------------------------------------------------------

SWEEP = """\
name: two
base:
  rig: lee2008-12bit
  trajectory: {kind: sine, frequency_hz: 10, stroke_um: 32, cycles: 2}
  iterations: 2
  controller: {law: scilc, learning_gain: -5, feedback_gain: -5, filter: {kind: bsn, half_width: 4}}
grid:
  controller.filter.half_width: [3, 5]
check:
  - final_rms_pct < 1
"""


def test_sweep_report(tmp_path):
    from ilcrun import sweep_report
    from ilcrun.sweep import SweepResult, expand, load_sweep

    (tmp_path / "two.yaml").write_text(SWEEP)
    sw = load_sweep(tmp_path / "two.yaml")
    points = expand(sw)
    rows = [{"index": p.index, "name": p.name, "params": p.params, "status": s, "final_rms_pct": v,
             "iterations": 2, "error": e} for p, s, v, e in
            zip(points, ("converged", "failed"), (0.5, None), ("", "rig said no"))]
    failed = SweepResult(tmp_path, rows, [(rows[1], ["final_rms_pct < 1: no value"])], checked=True)
    rep = sweep_report(failed, sw, points, out_dir="o")
    head = rep.lines[0].split()
    assert head[:3] == ["#", "half_width", "status"]
    assert rep.lines[1].split()[:5] == ["0", "3", "converged", "-", "0.500"]
    assert rep.lines[2].split()[:4] == ["1", "5", "failed", "-"]
    assert "summary  o/summary.csv  o/summary.json" in rep.lines
    assert "points   1 converged, 1 failed" in rep.lines
    assert rep.lines[-2:] == ["check    FAILED on 1 of 2 points:",
                              f"  #1 {points[1].name} (failed): final_rms_pct < 1: no value"]
    assert rep.errors == [f"  {points[1].name}: failed: rig said no"] and rep.exit_code == 1

    passed = SweepResult(tmp_path, rows[:1], checked=True, interrupted=True)
    rep = sweep_report(passed, sw, points, table=False)
    assert rep.lines == [f"summary  {tmp_path / 'summary.csv'}  {tmp_path / 'summary.json'}",
                         "points   1 converged  (stopped by Ctrl-C)", "check    passed on all 1 points (1 assertions)"]
    assert rep.errors == [] and rep.exit_code == 1      # interrupted
    assert sweep_report(SweepResult(tmp_path, rows[:1]), sw, points, table=False).lines[-1].startswith("points")


# -- drivers --------------------------------------------------------------------------------------

def test_catalog_lists_what_is_shipped(cli):
    from ilcrun import catalog
    from ilcrun.config import catalog_text

    cat = catalog()
    assert {"sim", "stepper"} <= set(cat["drivers"])
    assert cat["rigs"]["lee2008-12bit"]["driver"] == "sim" and cat["rigs"]["lee2008-12bit"]["fs_hz"] > 0
    assert "lee2008-scilc-bsn" in cat["experiments"]
    text = catalog_text(cat).splitlines()
    assert len(text) == 3 + len(cat["drivers"]) + len(cat["rigs"]) + len(cat["experiments"])
    assert text[0].startswith("drivers") and "rig profiles:" in text and text[-1] == f"  {list(cat['experiments'])[-1]}"
    code, out, _ = cli("drivers")
    assert code == 0 and out.rstrip("\n") == "\n".join(text)
