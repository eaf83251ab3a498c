"""The Feng 2017 rig profile: chain split, published C_fb stability, fixed feedback, Fig. 10."""

import numpy as np
import pytest
import yaml
from scipy import signal

from ilcrun import load_config, open_run, run_experiment
from ilcrun.controllers import make_law
from ilcrun.controllers.feng2017 import SPModel, characteristic_polynomial
from ilcrun.design.qfilter import zero_phase_butter_response
from ilcrun.runner import make_problem
from ilcrun.drivers import make_driver
from ilcrun.drivers.kernel import Chain
from ilcrun.drivers.profile import load_profile, profile_from_text
from ilcrun.errors import ConfigError
from ilcrun.filters.zpetc import zpetc
from ilcrun.runner import trial_feedback

from conftest import CONFIGS

RIG = "feng2017-p561-pci6289"
P28 = ([0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417], [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796])
C29 = ([0.05239, -0.03764, -0.03892, 0.05112], [1.0, -2.355, 2.226, -0.871])


@pytest.fixture(scope="module")
def rig():
    return make_driver(load_profile(RIG)[0])


@pytest.fixture(scope="module")
def problem():
    return make_problem(load_profile(RIG)[0])


def test_model_section_is_eq28_and_eq29(rig):
    m = rig.profile["model"]
    assert (m["plant"]["b"], m["plant"]["a"]) == P28
    assert (m["feedback"]["b"], m["feedback"]["a"]) == C29
    assert (rig.profile["feedback"]["b"], rig.profile["feedback"]["a"]) == C29


def test_chain_split_gives_eq28_from_dac_to_sensor(rig):
    """amplifier (10) x stage x sensor (0.1 V/um) = P(z) of eq. 28, DAC V -> sensor V."""
    p = rig.profile
    assert p["amplifier"]["gain"] * p["plant"]["gain"] * p["sensor"]["gain_v_per_um"] == pytest.approx(1.0)
    no_extra = dict(p, plant=dict(p["plant"], extra_modes=[]))
    ch = Chain.from_profile(no_extra)
    np.testing.assert_allclose(np.trim_zeros(ch.b, "b"), P28[0])
    np.testing.assert_allclose(ch.a[: len(P28[1])], P28[1])
    # the unmodelled mode has unit DC gain: the simulated axis keeps P(1)
    full = Chain.from_profile(p)
    assert full.b[0] == 0.0
    assert np.sum(full.b) / np.sum(full.a) == pytest.approx(np.sum(P28[0]) / np.sum(P28[1]), rel=1e-5)


def test_published_feedback_gives_a_stable_but_lightly_damped_loop(rig):
    """Closed-loop poles of 1 + C_fb P with the rounded coefficients of eq. 28-29 (profile comment)."""
    poles = np.roots(characteristic_polynomial(*P28, *C29))
    rho = np.abs(poles).max()
    assert rho == pytest.approx(0.99627, abs=2e-5) and rho < 1
    f_hz = abs(np.angle(poles[np.argmax(np.abs(poles))])) * 2500 / (2 * np.pi)
    assert 27 < f_hz < 31
    # on the simulated axis (with the unmodelled mode)
    ch = rig.chain
    rho_true = np.abs(np.roots(characteristic_polynomial(ch.b, ch.a, *C29))).max()
    assert rho_true == pytest.approx(0.99631, abs=2e-5)
    # peak of |S| about 10 (20 dB)
    m = SPModel(*P28, C29)
    w, h = signal.freqz(np.convolve(m.pa, m.ca), m.spa, worN=4096, fs=2500)
    assert 9 < np.abs(h).max() < 11


def test_unmodelled_mode_lies_above_the_identified_band(rig):
    """Sec. IV.B identifies eq. 28 from a 0.1-500 Hz sweep and Fig. 9 shows it fitting there: the
    simulated axis' extra mode is above 500 Hz and within 3 dB of eq. 28 up to it (profile comment)."""
    (b, a), = [(m["b"], m["a"]) for m in rig.profile["plant"]["extra_modes"]]
    f_n = np.abs(np.angle(np.roots(a))).max() * 2500 / (2 * np.pi)
    assert f_n > 500
    f = np.linspace(1.0, 500.0, 2000)
    ratio = np.abs(signal.freqz(rig.chain.b, rig.chain.a, worN=f, fs=2500)[1]
                   / signal.freqz(*P28, worN=f, fs=2500)[1])
    assert 20 * np.log10(ratio).max() < 3.02 and 20 * np.log10(ratio).min() > -0.1


def test_both_frequency_domain_q_filters_meet_eq5_on_the_simulated_axis(rig):
    """Eq. (5), ||Q (1 - L S P)||_inf < 1, with L = ZPETC(P) + C_fb of the model and S P of the
    simulated axis: 0.036 with the 120 Hz Q of C1, 0.088 with the 240 Hz Q of C2 (profile comment)."""
    f = np.linspace(0.0, 1250.0, 8193)[1:]          # C_fb's integrator: S P = 0 at DC, where Q (1 - L S P) = 0
    c = signal.freqz(*C29, worN=f, fs=2500)[1]
    p = signal.freqz(rig.chain.b, rig.chain.a, worN=f, fs=2500)[1]
    lsp = (zpetc(*P28, margin=0.0).frequency_response(f / 2500) + c) * p / (1 + c * p)
    norms = [np.abs(zero_phase_butter_response(f, fc, 2500.0, 4) * (1 - lsp)).max() for fc in (120.0, 240.0)]
    assert norms == pytest.approx([0.036, 0.088], abs=0.002)


def test_rig_feedback_is_closed_unless_the_law_declines(problem):
    on = make_law({"law": "freq_ilc", "rig_feedback": True, "q_cutoff_hz": 120.0, "q_order": 4,
                   "zpetc_margin": 0.0}, problem)
    fb = trial_feedback(on, problem)
    assert fb is not None and fb.b == tuple(C29[0]) and fb.a == tuple(C29[1])
    off = make_law({"law": "static", "rig_feedback": False, "gain": None}, problem)
    assert trial_feedback(off, problem) is None
    assert off.gain == pytest.approx(np.sum(P28[1]) / np.sum(P28[0]))


def test_feedback_and_model_are_validated():
    text = load_profile(RIG)[1]
    bad = text.replace("feedback:\n  b: [0.05239", "feedback:\n  c: [0.05239", 1)
    with pytest.raises(ConfigError, match="feedback"):
        profile_from_text(bad)
    bad = text.replace("  plant:                          # DAC V", "  plnt:                           # DAC V")
    with pytest.raises(ConfigError, match="model"):
        profile_from_text(bad)


@pytest.fixture(scope="module")
def fig10(tmp_path_factory):
    d = tmp_path_factory.mktemp("fig10")
    return {k: open_run(run_experiment(load_config(CONFIGS / f"feng2017-fig10-{k}.yaml"), d / f"{k}.h5").path)
            for k in ("open", "closed")}


def test_fig10_reports_max_error_with_and_without_feedback(fig10):
    """Fig. 10: hysteresis calibrated to ~5.9 % open loop; the closed-loop figure is an outcome."""
    op, cl = fig10["open"].summary, fig10["closed"].summary
    assert 5.6 < op["max_pct"][0] < 6.2                       # paper 5.86 %
    assert cl["max_pct"][0] < op["max_pct"][0] / 3            # paper 0.95 %
    assert op["clipped"][0] == 0 and cl["clipped"][0] == 0


def test_projection_laws_refuse_a_model_whose_closed_loop_is_unstable(problem):
    prof = load_profile(RIG)[0]
    cfg = load_config(CONFIGS / "feng2017-c3.yaml")["controller"]
    assert make_law(cfg, problem).model is not None        # eq. 28 under eq. 29: stable
    bad = {**prof, "model": {**prof["model"], "plant": {"b": P28[0], "a": [1.0, -4.11, 0.0, -6.382, 2.983, -0.5796]}}}
    poles = np.roots(SPModel(bad["model"]["plant"]["b"], bad["model"]["plant"]["a"],
                             (C29[0], C29[1])).spa)
    assert np.max(np.abs(poles)) > 1
    for c in ("feng2017-c3", "feng2017-c4"):
        with pytest.raises(ConfigError, match=r"feng2017-p561-pci6289\.yaml:\d+: model: the modelled closed loop "
                                              r"S P = P / \(1 \+ C_fb P\) has a pole at \|z\| = "):
            make_law(load_config(CONFIGS / f"{c}.yaml")["controller"], make_problem(bad))
    make_law(load_config(CONFIGS / "feng2017-c1.yaml")["controller"], make_problem(bad))   # no S P filtering: allowed


def test_plant_sizes_that_would_stall_the_trial_are_refused():
    """A delay line or Bouc-Wen sub-steps of a size no rig has would take the trial minutes:
    the profile is refused at the key."""
    text = load_profile(RIG)[1]
    raw = yaml.safe_load(text)
    for path, value, says in ((("plant", "delay_samples"), 1001, "plant.delay_samples: 1001 is out of range"),
                              (("plant", "hysteresis", "beta"), 2e3, "plant.hysteresis.beta: 2000 is out of range"),
                              (("plant", "hysteresis", "gamma"), -2e3, "plant.hysteresis.gamma: -2000 is out of range")):
        bad = yaml.safe_load(text)
        node = bad
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        with pytest.raises(ConfigError, match=says):
            profile_from_text(yaml.safe_dump(bad, sort_keys=False))
    assert raw["plant"]["hysteresis"]["kind"] == "bouc_wen"
