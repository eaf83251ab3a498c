import numpy as np
import pytest
from conftest import run_trial

from ilcrun.drivers import FeedbackLaw, available_drivers, make_driver
from ilcrun.drivers.kernel import quantize
from ilcrun.drivers.profile import builtin_profiles, load_profile, profile_from_text
from ilcrun.errors import ConfigError


@pytest.fixture
def lee():
    prof, _ = load_profile("lee2008-12bit")
    return make_driver(prof)


def test_builtin_registered():
    assert "sim" in available_drivers()
    assert "lee2008-12bit" in builtin_profiles()


def test_quantize_12_bit():
    lsb = 2.0 / 4095
    v = quantize([-2.0, -1.0, 0.3, 1.0, 3.0], 12, -1.0, 1.0)
    np.testing.assert_allclose(v[[0, 1]], -1.0)
    np.testing.assert_allclose(v[[3, 4]], 1.0)
    assert abs(v[2] - 0.3) <= lsb / 2 + 1e-15
    codes = (v + 1.0) / lsb
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-9)


def test_static_gain_matches_identified_plant(lee):
    """DC gain DAC V -> sensor V equals Gp(1) = -0.0327/0.127 of Lee section 7.1.2."""
    u = np.full(300, 1.0)
    y = run_trial(lee, u, i=0).y
    assert abs(np.mean(y[-100:]) - (-0.0327 / 0.127)) < 2e-3


def test_command_limits_enforced_and_counted(lee):
    u = np.linspace(-3, 8, 400)
    tr = run_trial(lee, u, i=1)
    lo, hi = lee.profile["limits"]["command_v"]
    assert tr.u.min() >= lo - 1e-12 and tr.u.max() <= hi + 1e-12
    assert tr.clipped == np.count_nonzero((u < lo) | (u > hi))


def test_closed_loop_limits_and_feedback(lee):
    r = np.full(400, -0.5)
    tr = run_trial(lee, np.zeros(400), r, i=2, feedback=FeedbackLaw.proportional(-5.0))
    lo, hi = lee.profile["limits"]["command_v"]
    assert tr.u.min() >= lo and tr.u.max() <= hi
    # proportional loop settles with the static error 1/(1 + K G(1))
    g = -0.0327 / 0.127
    expect = -0.5 * (-5 * g) / (1 - 5 * g)
    assert abs(np.mean(tr.y[-100:]) - expect) < 5e-3
    huge = run_trial(lee, np.zeros(400), r, i=2, feedback=FeedbackLaw.proportional(-500.0))
    assert huge.u.max() <= hi and huge.clipped > 0


def test_closed_loop_with_zero_gain_equals_open_loop(lee):
    u = 2 + np.sin(np.arange(500) / 20)
    a = run_trial(lee, u, i=5)
    b = run_trial(lee, u, np.zeros(500), i=5, feedback=FeedbackLaw.proportional(0.0))
    np.testing.assert_array_equal(a.u, b.u)
    lsb = 2.0 / 4095
    assert np.max(np.abs(a.y - b.y)) <= lsb + 1e-12


def test_noise_is_seeded_and_at_the_documented_level(lee):
    u = np.zeros(20000)
    y1 = run_trial(lee, u, i=7).y
    y2 = run_trial(lee, u, i=7).y
    np.testing.assert_array_equal(y1, y2)
    assert not np.array_equal(y1, run_trial(lee, u, i=8).y)          # each iteration its own stream
    assert not np.array_equal(y1, run_trial(make_driver(lee.profile, seed=1), u, i=7).y)   # and each seed
    info = lee.info
    assert abs(np.std(y1) / info.noise_floor - 1) < 0.05
    # 0.15 % of a 32 um stroke (Lee 2008 sec. 7.2)
    assert abs(info.sensor_to_um(0) - info.sensor_to_um(info.noise_floor)) == pytest.approx(0.048, rel=0.02)


def test_hysteresis_loop_has_area():
    prof, text = load_profile("lee2008-12bit")
    text = text.replace("hysteresis: {kind: none}", "hysteresis: {kind: bouc_wen, alpha: 0.3, beta: 0.02, gamma: 0.005}")
    rig = make_driver(profile_from_text(text))
    t = np.arange(3000) / 1000
    u = 2 + 2 * np.sin(2 * np.pi * 1 * t)
    y = run_trial(rig, u, i=0).y
    up = (np.gradient(u) > 0)
    mid = np.abs(u - 2) < 0.05
    # same input on rising and falling branches gives different output
    assert abs(np.mean(y[mid & up][5:]) - np.mean(y[mid & ~up][5:])) > 0.01


def test_prandtl_ishlinskii_hysteresis_loop_and_its_profile_checks():
    prof, text = load_profile("lee2008-12bit")
    plays = "hysteresis: {kind: prandtl_ishlinskii, radii_v: [2.0, 8.0, 20.0], weights: [0.1, 0.1, 0.1]}"
    rig = make_driver(profile_from_text(text.replace("hysteresis: {kind: none}", plays)))
    t = np.arange(3000) / 1000
    u = 2 + 2 * np.sin(2 * np.pi * 1 * t)
    from ilcrun.drivers.base import FeedbackLaw

    for feedback in (None, FeedbackLaw.proportional(0.0)):     # open loop (vectorized), closed loop (kernel)
        y = run_trial(rig, u, np.zeros_like(u), feedback=feedback).y
        up, mid = np.gradient(u) > 0, np.abs(u - 2) < 0.05
        assert abs(np.mean(y[mid & up][5:]) - np.mean(y[mid & ~up][5:])) > 0.01
    bad = {"radii_v: [2.0, 8.0, 20.0], weights: [0.1, 0.1]": r"hysteresis.weights.*one weight per radius",
           "radii_v: [0.0, 8.0], weights: [0.1, 0.1]": r"hysteresis.radii_v\[0\]: 0 is out of range \(must be > 0",
           "radii_v: [2.0, 8.0], weights: [0.6, 0.5]": r"hysteresis.weights.*sum to less than 1",
           "radii_v: [], weights: []": r"hysteresis.radii_v.*at least one"}
    for body, message in bad.items():
        with pytest.raises(ConfigError, match=message):
            profile_from_text(text.replace("hysteresis: {kind: none}",
                                           f"hysteresis: {{kind: prandtl_ishlinskii, {body}}}"), "r.yaml")


def test_bad_profile_errors():
    _, text = load_profile("lee2008-12bit")
    with pytest.raises(ConfigError, match=r"plant.b.*strictly proper"):
        profile_from_text(text.replace("b: [0.0, -0.0823", "b: [0.1, -0.0823"), "r.yaml")
    with pytest.raises(ConfigError, match=r"did you mean 'bits'"):
        profile_from_text(text.replace("  bits: 12\n  range_v: [-5.0", "  bitz: 12\n  range_v: [-5.0"), "r.yaml")


def test_built_in_driver_names_are_not_taken_over_by_entry_points(monkeypatch):
    import ilcrun.drivers as D
    from ilcrun.drivers.sim import SimulatedRig

    import ilcrun.plugins as P

    fake = {"sim": "nowhere:Nothing", "mydaq": "ilcrun.drivers.sim:SimulatedRig"}
    monkeypatch.setattr(P, "entry_points", lambda group: fake if group == "ilcrun.drivers" else {})
    assert D.driver_class("sim") is SimulatedRig
    assert D.available_drivers()["sim"] == "ilcrun.drivers.sim:SimulatedRig"
    assert D.driver_class("mydaq") is SimulatedRig            # a package's own name is found
