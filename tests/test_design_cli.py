"""The design and identification commands: numbers through the CLI, field docs, bad input."""

import json

import numpy as np
import pytest
import yaml

from conftest import ROOT

LEE = ["--rig", "lee2008-12bit", "--learning-gain", "-5", "--feedback-gain", "-5"]


@pytest.fixture(scope="module")
def bsn_json(tmp_path_factory):
    from ilcrun.cli import main

    out = tmp_path_factory.mktemp("bsn")
    with pytest.raises(SystemExit) as exc:
        main(["design", "bsn", *LEE, "--half-width", "3", "4", "5", "6", "--band", "0.08", "0.15",
              "--out", str(out), "--no-plots"])
    assert exc.value.code == 0
    return json.loads((out / "bsn.json").read_text())


def one_line_error(code, err):
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and err.startswith(("ilcrun: error:", "Error:")), err


# ---------------------------------------------------------------- design bsn


def test_bsn_json_fig7_fig11_values(tmp_path, cli):
    code, out, err = cli("design", "bsn", *LEE, "--half-width", "3", "4", "5", "6", "--json", "--out", tmp_path,
                         "--no-plots")
    assert code == 0, err
    d = json.loads(out)
    assert d["half_widths"] == [3, 4, 5, 6]
    # Fig. 7: min over a of f_b, at a = 0.5, = 1/(2B)
    assert d["f_b_min_cps"] == pytest.approx([0.1667, 0.125, 0.1, 0.0833], abs=1e-4)
    # Fig. 11: min/max over a of f_c at -8 dB
    assert d["f_c_min_cps"] == pytest.approx([0.1060, 0.0789, 0.0629, 0.0523], abs=1e-4)
    assert d["f_c_max_cps"] == pytest.approx([0.1764, 0.1295, 0.1026, 0.0850], abs=1e-4)
    assert d["condition_35"] == [True] * 4
    # section 7.1.2, B = 4: f_b at a = 0, 0.25, 0.5, 0.75 (paper 0.249, 0.196, 0.124, 0.249)
    a = np.array(d["a_grid"])
    fb4 = np.array(d["f_b_cps"][1])
    idx = [int(np.argmin(abs(a - x))) for x in (0, 0.25, 0.5, 0.75)]
    assert fb4[idx] == pytest.approx([0.25, 0.1964, 0.125, 0.25], abs=1e-4)
    # section 7.1.4, B = 4: f_c at the same a (computed; see ilcrun/design/bsn.py)
    fc4 = np.array(d["f_c_cps"][1])
    assert fc4[idx] == pytest.approx([0.1295, 0.0913, 0.0789, 0.0913], abs=1e-4)
    # rho and H curves: |H(a, 0)| = 0 dB, rho(a, 0) = 1/|1 + K Gp(1)|
    gp0 = (-0.0823 - 0.0068 + 0.0564) / (1 - 0.873)
    h = np.array(d["h_plot_db"])
    rho = np.array(d["rho_plot"])
    assert h.shape == rho.shape == (4, len(d["a_plot"]), len(d["f_plot_cps"]))
    assert np.allclose(h[:, :, 0], 0.0, atol=1e-9)
    assert np.allclose(rho[:, :, 0], 1 / abs(1 - 5 * gp0))
    assert d["model"]["b"] == pytest.approx([0.0, -0.0823, -0.0068, 0.0564])
    assert d["selection"] is None
    assert (tmp_path / "bsn.json").is_file()


def test_bsn_band_selection_picks_4(tmp_path, cli):
    code, out, err = cli("design", "bsn", *LEE, "--half-width", "3", "4", "5", "6", "--band", "0.08", "0.15",
                         "--out", tmp_path, "--no-plots")
    assert code == 0, err
    assert "B = 3: rejected" in out and "chosen B = 4" in out
    d = json.loads((tmp_path / "bsn.json").read_text())
    assert d["selection"]["half_width"] == 4 and d["selection"]["band_cps"] == [0.08, 0.15]
    assert d["selection"]["reasons"][-1].startswith("chosen B = 4")


def test_bsn_plots_written(tmp_path, cli):
    code, out, err = cli("design", "bsn", *LEE, "--half-width", "4", "--out", tmp_path, "--a-points", "11")
    assert code == 0, err
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == ["bsn-H-B4.png", "bsn-fb.png", "bsn-fc.png", "bsn-rho-B4.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in tmp_path.glob("*.png"))


def test_bsn_json_fields_documented(bsn_json, cli):
    from ilcrun.cli.design import BSN_FIELDS

    documented = {k.strip() for key in BSN_FIELDS for k in key.split(",")}
    assert set(bsn_json) == documented
    page = (ROOT / "docs" / "reference" / "design.md").read_text()
    _, helptext, _ = cli("design", "bsn", "--help")
    for field in documented:
        assert f"`{field}`" in page, field
        assert field in helptext, field


def _two_band_error(n, fs, seed=1):
    from scipy import signal

    t = np.arange(n) / fs
    hf = np.random.default_rng(seed).standard_normal(n)
    hf = signal.filtfilt(*signal.butter(4, [170, 250], btype="band", fs=fs), hf)
    return np.sin(2 * np.pi * 20 * t) + 0.5 * np.sin(2 * np.pi * 45 * t) + 0.6 * hf / hf.std()


def test_bsn_from_run_chooses_b(tmp_path, cli):
    import h5py

    run = tmp_path / "r.h5"
    code, _, err = cli("experiment", ROOT / "configs" / "lee2008-scilc-bsn.yaml", "--out", run,
                       "--set", "iterations=0", "-q")
    assert code == 0, err
    with h5py.File(tmp_path / "r.h5.d" / "00000.h5", "r+") as f:  # a Lee Fig. 8-like error: two bands
        f["e"][...] = _two_band_error(f["e"].shape[0], 1000.0)
    code, out, err = cli("design", "bsn", *LEE, "--half-width", "3", "4", "5", "6", "--from-run", run,
                         "--iteration", "0", "--out", tmp_path, "--no-plots", "--json")
    assert code == 0, err
    sel = json.loads(out)["selection"]
    lo, hi = sel["band_cps"]
    assert len(sel["wvd_bands"]) == 2 and 0.04 < lo < 0.08 and 0.14 < hi < 0.2
    assert sel["reasons"][0].startswith("WVD energy band 1") and sel["half_width"] in (4, 5, 6)
    assert sel["reasons"][-1].startswith(f"chosen B = {sel['half_width']}")


def test_bsn_from_run_through_the_cli(tmp_path, cli):
    code, _, err = cli("experiment", ROOT / "configs" / "lee2008-scilc-bsn.yaml", "--out", tmp_path / "r.h5",
                       "--set", "iterations=2", "-q")
    assert code == 0, err
    # the simulated rig's initial error is all reference-driven: one band, so no choice without --band
    code, out, err = cli("design", "bsn", *LEE, "--half-width", "4", "--from-run", tmp_path / "r.h5",
                         "--iteration", "0", "--out", tmp_path, "--no-plots")
    one_line_error(code, err)
    assert "single band" in err
    code, out, err = cli("design", "bsn", *LEE, "--half-width", "4", "--from-run", tmp_path / "r.h5",
                         "--iteration", "9", "--out", tmp_path, "--no-plots")
    one_line_error(code, err)
    assert "not in the run" in err


# ---------------------------------------------------------------- models


def test_plant_model_lee_is_gp_exactly():
    from ilcrun.design import plant_model
    from ilcrun.drivers.profile import load_profile

    b, a = plant_model(load_profile("lee2008-12bit")[0])
    np.testing.assert_allclose(b, [0.0, -0.0823, -0.0068, 0.0564], rtol=1e-12)
    np.testing.assert_allclose(a, [1.0, -0.873], rtol=1e-12)


def test_profile_model_section_wins(tmp_path):
    from ilcrun.design import plant_model
    from ilcrun.drivers.profile import load_profile

    raw = yaml.safe_load((ROOT / "drivers" / "lee2008-12bit.yaml").read_text())
    raw["name"] = "lee-with-model"
    raw["model"] = {"plant": {"b": [0.0, 0.5], "a": [1.0, -0.5]}}
    p = tmp_path / "rig.yaml"
    p.write_text(yaml.safe_dump(raw))
    b, a = plant_model(load_profile(str(p))[0])
    assert list(b) == [0.0, 0.5] and list(a) == [1.0, -0.5]


def _write(path, data):
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("content, word", [
    ("b: [0, 1\n", "YAML"),
    ({"fs_hz": 1000.0, "a": [1.0]}, "'b'"),
    ({"fs_hz": 1000.0, "b": [0, "x"], "a": [1.0]}, "numbers"),
    ({"fs_hz": 1000.0, "b": [0, 1], "a": [0.0, 1.0]}, "a[0]"),
    ({"b": [0, 1], "a": [1.0]}, "fs_hz"),
    ({"fs_hz": -1, "b": [0, 1], "a": [1.0]}, "fs_hz"),
    ("[1, 2, 3]\n", "mapping"),
])
def test_malformed_model_yaml(tmp_path, cli, content, word):
    p = _write(tmp_path / "m.yaml", content)
    code, _, err = cli("design", "bsn", "--model", p, "-L", "-5", "-K", "-5", "--half-width", "4",
                       "--out", tmp_path, "--no-plots")
    one_line_error(code, err)
    assert word in err and str(p) in err


# ---------------------------------------------------------------- q-filter


@pytest.fixture
def feng_model(tmp_path):
    from ilcrun.design import FENG2017_FEEDBACK, FENG2017_FS_HZ, FENG2017_PLANT

    return _write(tmp_path / "feng.yaml", {
        "name": "feng-eq28", "fs_hz": FENG2017_FS_HZ,
        "b": [float(x) for x in FENG2017_PLANT[0]], "a": [float(x) for x in FENG2017_PLANT[1]],
        "feedback": {"b": [float(x) for x in FENG2017_FEEDBACK[0]], "a": [float(x) for x in FENG2017_FEEDBACK[1]]},
    })


def test_qfilter_lti_and_ltv(tmp_path, cli, feng_model):
    code, out, err = cli("design", "q-filter", "--model", feng_model, "--order", "4", "--cutoff-hz", "120", "300",
                         "--ltv", "120", "120", "0", "--locations", "100", "--samples", "3000", "--trim", "100",
                         "--json", "--out", tmp_path)
    assert code == 0, err
    d = json.loads(out)
    ok, bad = d["lti"]
    assert ok["q_cutoff_hz"] == 120 and ok["holds"] and ok["norm_inf"] == pytest.approx(0.577, abs=0.005)
    assert bad["q_cutoff_hz"] == 300 and not bad["holds"] and bad["fail_bands_hz"]
    assert d["feedback"] is not None
    # a constant 120 Hz profile (omega_l = omega_h) approaches the LTI norm away from the ends
    assert d["ltv"]["holds"] and 0.9 * ok["norm_inf"] < d["ltv"]["sigma_max"] <= ok["norm_inf"] + 1e-3
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["qfilter-120hz.png", "qfilter-300hz.png",
                                                           "qfilter-ltv.png"]
    from ilcrun.cli.design import QF_FIELDS

    documented = {k.strip() for key in QF_FIELDS for k in key.split(",")}
    assert set(d) == documented


def test_qfilter_ltv_profile_eq20_and_file(tmp_path, cli, feng_model):
    from ilcrun.design.bandwidth import bandwidth_profile, gaussian_sigma_samples

    prof = bandwidth_profile(1000, [300, 700], 120.0, 400.0, 20, 2500.0)
    assert prof[0] == pytest.approx(120.0) and prof[300] == pytest.approx(400.0, rel=0.05)
    assert np.all(np.diff(prof[:300]) >= -1e-9)  # smooth rise into the high-bandwidth window
    # the Gaussian's -3 dB point is at 150 Hz
    s = gaussian_sigma_samples(150.0, 2500.0) / 2500.0
    assert np.exp(-2 * np.pi ** 2 * s ** 2 * 150.0 ** 2) == pytest.approx(2 ** -0.5)
    np.save(tmp_path / "p.npy", prof)
    code, out, err = cli("design", "q-filter", "--model", feng_model, "--profile-from", tmp_path / "p.npy",
                         "--no-feedback", "--json", "--out", tmp_path, "--trim", "50", "--max-iter", "15")
    assert code == 0, err
    d = json.loads(out)
    assert d["feedback"] is None and d["lti"] == [] and d["ltv"]["profile"]["samples"] == 1000
    assert d["ltv"]["iterations"] <= 15 and d["ltv"]["sigma_max"] > 0
    code2, out2, err2 = cli("design", "q-filter", "--model", feng_model, "--ltv", "120", "400", "20",
                            "--locations", "300,700", "--samples", "1000", "--no-feedback", "--json", "--out",
                            tmp_path, "--trim", "50", "--max-iter", "15")
    assert code2 == 0, err2
    assert json.loads(out2)["ltv"]["sigma_max"] == pytest.approx(d["ltv"]["sigma_max"], rel=1e-9)


def test_qfilter_bad_input(tmp_path, cli, feng_model):
    base = ["design", "q-filter", "--model", feng_model, "--out", tmp_path, "--no-plots"]
    for extra, word in ((["--cutoff-hz", "2000"], "Nyquist"), ([], "--cutoff-hz"),
                        (["--ltv", "120", "400", "20", "--samples", "100"], "--locations"),
                        (["--ltv", "120", "400", "20", "--locations", "5,x", "--samples", "100"], "--locations"),
                        (["--profile-from", tmp_path / "none.npy"], "not found")):
        code, _, err = cli(*base, *extra)
        one_line_error(code, err)
        assert word in err


# ---------------------------------------------------------------- identify


def _gp_dev_db(model_tf, nominal, fs, f_max):
    from ilcrun.design.identify import max_deviation_db

    return max_deviation_db(model_tf, nominal, fs, f_max)


def test_identify_lee_recovers_gp(tmp_path, cli):
    from ilcrun.design import LEE2008_PLANT, load_model
    from ilcrun.design._tf import tf_response

    model = tmp_path / "lee.yaml"
    code, out, err = cli("identify", "--rig", "lee2008-12bit", "--order", "3,1", "--out", tmp_path / "id.h5",
                         "--model-out", model, "--json")
    assert code == 0, err
    d = json.loads(out)
    m = load_model(model)
    assert m.fs_hz == 1000.0 and m.fit["method"] == "arx" and m.fit["nrmse_pct"] < 3.0
    f = np.linspace(0.0, 250.0, 2001) / 1000.0
    dev = np.abs(20 * np.log10(np.abs(tf_response(m.tf, f)) / np.abs(tf_response(LEE2008_PLANT, f))))
    assert dev.max() < 1.0  # measured: 0.035 dB (ARX), 0.003 dB (--refine)
    assert d["max_deviation_db"]["db"] < 1.0 and d["clipped"] == 0 and d["saturated"] == 0
    assert (tmp_path / "lee.png").is_file()
    # the run is a standard run file with one iteration
    code, out, _ = cli("inspect", tmp_path / "id.h5", "--json")
    assert code == 0 and len(json.loads(out)["summary"]["rms_pct"]) == 1
    # the model drives the design commands: same Fig. 7 numbers as the rig's nominal model
    code, out, err = cli("design", "bsn", "--model", model, "-L", "-5", "-K", "-5", "--half-width", "4",
                         "--json", "--out", tmp_path, "--no-plots")
    assert code == 0, err
    assert json.loads(out)["f_b_min_cps"][0] == pytest.approx(0.125, abs=2e-3)


def test_identify_refine_and_multisine():
    from ilcrun.design import LEE2008_PLANT, identify

    r = identify("lee2008-12bit", "3,1", refine=True, duration_s=5.0)
    assert r.method == "arx+oe" and r.nrmse_pct <= r.nrmse_arx_pct + 1e-9
    assert _gp_dev_db(r.model.tf, LEE2008_PLANT, 1000.0, 250.0) < 0.1
    r = identify("lee2008-12bit", (3, 1), excitation="multisine", duration_s=5.0)
    assert _gp_dev_db(r.model.tf, LEE2008_PLANT, 1000.0, 250.0) < 1.0


def test_fit_arx_exact_on_noise_free_data():
    from scipy import signal

    from ilcrun.design import fit_arx

    u = np.random.default_rng(0).standard_normal(500)
    b, a = [0.0, 0.3, -0.1], [1.0, -1.2, 0.5]
    y = signal.lfilter(b, a, u) + 0.7
    bb, aa, c = fit_arx(u, y, 2, 2)
    np.testing.assert_allclose(bb, b, atol=1e-10)
    np.testing.assert_allclose(aa, a, atol=1e-10)
    assert c == pytest.approx(0.7 * sum(a))


def test_identify_resonant_plant_needs_refine(tmp_path):
    # Feng eq. (28) in a plain simulated chain (stand-in until the Feng rig profile lands):
    # ARX is biased by the output noise on this 5th-order resonant plant; output error is not.
    from ilcrun.design import FENG2017_PLANT, identify
    from ilcrun.design.identify import max_deviation_db

    rig = tmp_path / "feng-eq28.yaml"
    rig.write_text(yaml.safe_dump({
        "name": "feng-eq28", "driver": "sim", "fs_hz": 2500.0,
        "dac": {"bits": 16, "range_v": [-10.0, 10.0]}, "amplifier": {"gain": 1.0, "limits_v": [-10.0, 10.0]},
        "plant": {"b": [float(x) for x in FENG2017_PLANT[0]], "a": [float(x) for x in FENG2017_PLANT[1]]},
        "sensor": {"gain_v_per_um": 1.0, "noise_v_rms": 0.0005}, "adc": {"bits": 18, "range_v": [-10.0, 10.0]},
        "stroke_um": [0.0, 10.0]}))
    arx = identify(str(rig), "5,5", band_hz=(0.5, 500.0), amplitude_v=0.2, offset_v=0.0)
    oe = identify(str(rig), "5,5", band_hz=(0.5, 500.0), amplitude_v=0.2, offset_v=0.0, refine=True)
    assert any("--refine" in w for w in arx.warnings)
    # measured: ARX 15.7 dB, ARX + OE 0.03 dB (1 ... 500 Hz)
    assert max_deviation_db(oe.model.tf, FENG2017_PLANT, 2500.0, 500.0, f_min_hz=1.0) < 2.0
    assert oe.nrmse_pct < arx.nrmse_pct


FENG_RIG = ROOT / "drivers" / "feng2017-p561-pci6289.yaml"


@pytest.mark.skipif(not FENG_RIG.exists(), reason="Feng 2017 rig profile not on this branch yet")
def test_identify_feng_recovers_small_signal_response():
    from ilcrun.design import identify
    from ilcrun.design.identify import max_deviation_db

    # Order 5,5, the order of eq. (28), over the band and at the 200 mV of its sweep (sec. IV.B):
    # Fig. 9 shows eq. (28) fitting there, and the simulated axis' extra mode lies above it
    # (924 Hz). A Schroeder multisine, not the log chirp: the chirp spends little time near
    # 500 Hz, where |P| is -36 dB, and misses by 1.7 dB there; the multisine's flat spectrum
    # gives 0.34 dB (1-500 Hz).
    r = identify(str(FENG_RIG), "5,5", excitation="multisine", band_hz=(0.5, 500.0), amplitude_v=0.2,
                 refine=True)
    assert r.nominal is not None and r.saturated == 0
    assert max_deviation_db(r.model.tf, r.nominal, r.fs_hz, 500.0, f_min_hz=1.0) < 2.0


def test_identify_bad_input(tmp_path, cli):
    base = ["identify", "--out", tmp_path / "x.h5", "--model-out", tmp_path / "m.yaml"]
    cases = [
        (["--rig", "nosuch", "--order", "3,1"], "unknown rig"),
        (["--rig", "lee2008-12bit", "--order", "3"], "nb,na"),
        (["--rig", "lee2008-12bit", "--order", "a,b"], "nb,na"),
        (["--rig", "lee2008-12bit", "--order", "0,1"], "nb"),
        (["--rig", "lee2008-12bit", "--order", "3,1", "--band", "1", "600"], "Nyquist"),
        (["--rig", "lee2008-12bit", "--order", "3,1", "--band", "50", "10"], "F_LO < F_HI"),
        (["--rig", "lee2008-12bit", "--order", "3,1", "--amplitude-v", "4"], "command limits"),
        (["--rig", "lee2008-12bit", "--order", "3,1", "--amplitude-v", "-1"], "positive"),
        (["--rig", "lee2008-12bit", "--order", "3,1", "--duration-s", "0.1"], "settle"),
        (["--rig", "piezo-stepper", "--order", "3,1"], "has no single command channel"),
    ]
    for extra, word in cases:
        code, _, err = cli(*base, *extra)
        one_line_error(code, err)
        assert word in err, (extra, err)
    assert not (tmp_path / "x.h5").exists()


def test_design_bad_input(tmp_path, cli):
    base = ["design", "bsn", "--out", tmp_path, "--no-plots"]
    cases = [
        (["--rig", "nosuch", "-L", "-5", "-K", "-5", "--half-width", "4"], "unknown rig"),
        (["-L", "-5", "-K", "-5", "--half-width", "4"], "exactly one"),
        ([*LEE, "--model", tmp_path / "m.yaml", "--half-width", "4"], "exactly one"),
        ([*LEE, "--half-width", "4", "--band", "0.1", "0.6"], "Nyquist"),
        ([*LEE, "--half-width", "4", "--band", "0.2", "0.1"], "LOW < HIGH"),
        ([*LEE, "--half-width", "4", "--threshold-db", "3"], "negative"),
        ([*LEE, "--half-width", "0"], "half-width"),
        ([*LEE], "half-width"),
        ([*LEE, "--half-width", "4", "--from-run", tmp_path / "none.h5"], ""),
    ]
    for extra, word in cases:
        code, _, err = cli(*base, *extra)
        one_line_error(code, err)
        assert word in err, (extra, err)


def test_design_needs_a_small_signal_chain_or_a_model(tmp_path, cli):
    """A rig without an amplifier -> plant -> sensor chain (the piezo-stepper) has no nominal
    model to design against: one line asking for --model."""
    for args in (["bsn", "--rig", "piezo-stepper", "-L", "-5", "-K", "-5", "--half-width", "4"],
                 ["q-filter", "--rig", "piezo-stepper", "--cutoff-hz", "100"]):
        code, _, err = cli("design", *args, "--out", tmp_path)
        one_line_error(code, err)
        assert "rig 'piezo-stepper' (driver stepper) has no amplifier -> plant -> sensor chain" in err
        assert "--model MODEL.yaml" in err
