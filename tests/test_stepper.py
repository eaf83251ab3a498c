"""Simulated piezo-stepper (thesis ch. 1 and 4) and its open-loop calibration."""

import numpy as np
import pytest

from ilcrun.controllers.waveform_enhancement import tracking_error, trend_line_deviation, windows_rms
from ilcrun.commutation import alpha_trajectory
from ilcrun.drivers.stepper import (C_R_M_PER_RAD, PiezoStepper, StepperParams, contact_events, contact_relay,
                                    experiment_voltages, shear_position_kernel, standard_waveforms)

TWO_PI = 2 * np.pi


def run(mode, f, n_steps=3, seed=0, stepper=None):
    st = stepper or PiezoStepper()
    t, a, fr = alpha_trajectory(f, st.params.fs_hz, n_steps)
    y = st.simulate(experiment_voltages(a, mode), a, fr, np.random.default_rng(seed))
    return a, y


def test_standard_waveforms_fig_1_3():
    a = np.linspace(0, TWO_PI, 60001)
    w = standard_waveforms(a)
    for ch in ("clamp1", "clamp2", "shear1", "shear2"):
        assert np.isclose(w[ch].min(), -150) and np.isclose(w[ch].max(), 150)
        assert np.isclose(w[ch][0], w[ch][-1])  # periodic
    assert np.isclose(w["clamp1"][0], 0.0) and np.isclose(w["clamp2"][0], 0.0)  # both half extended
    d1, d2 = np.gradient(w["shear1"], a), np.gradient(w["shear2"], a)
    ramp = 300.0 / (5 * np.pi / 3)
    both = (np.mod(a, np.pi) < np.pi / 3 - 0.01) | (np.mod(a, np.pi) > 2 * np.pi / 3 + 0.01)
    assert np.allclose(d1[both], ramp) and np.allclose(d2[both], ramp)  # eq. 1.4, equal derivatives
    g1 = (a > np.pi / 3 + 0.01) & (a < 2 * np.pi / 3 - 0.01)
    assert np.allclose(d1[g1], ramp) and np.all(d2[g1] < -ramp)  # shear 2 resets, group 1 holds
    assert np.all(w["clamp2"][g1] == -150) and np.all(w["clamp1"][g1] == 150)
    for n in (60001, 11):  # a selection gives the same channels
        part = standard_waveforms(a[:n], channels=("shear2", "clamp1"))
        full = standard_waveforms(a[:n])
        assert list(part) == ["shear2", "clamp1"]
        assert all(np.array_equal(part[c], full[c]) for c in part)


def test_contact_events_follow_table_4_1_and_flip_for_negative_direction():
    p = StepperParams()
    ev = contact_events(p, +1)
    w = standard_waveforms(np.array([ev["sitoff1"], ev["liftoff1"], ev["sitoff2"], ev["liftoff2"]]))
    assert np.allclose([w["clamp1"][0], w["clamp1"][1], w["clamp2"][2], w["clamp2"][3]],
                       [-9.5, -20.5, -16.0, -23.5], atol=0.05)
    neg = contact_events(p, -1)
    for k in ev:  # section 4.4: the same clamp moments sit at pi - alpha for f < 0
        assert np.isclose(np.mod(np.pi - ev[k], TWO_PI), neg[k], atol=1e-3)


def test_contact_relay_has_sitoff_liftoff_hysteresis():
    v = np.array([-30, -15, -5, -15, -19, -22, -15, -30.0])
    c = contact_relay(v, on_v=-9.5, off_v=-20.5)
    assert c.tolist() == [False, False, True, True, True, False, False, False]


def test_open_loop_clamping_rms_matches_table_5_2():
    for f in (1.0, 7.0, 15.0):
        a, y = run("clamping", f)
        rms = windows_rms(tracking_error(y, a, 0.0))
        assert 1.6e-7 < rms < 2.4e-7, (f, rms)  # thesis: 2.0e-7 m


def test_open_loop_walking_rms_and_trend_deviation_match_table_5_2():
    a, y = run("walking", 1.0)
    rms = windows_rms(tracking_error(y, a, C_R_M_PER_RAD))
    trend = windows_rms(trend_line_deviation(y, a))
    assert 2.9e-7 < rms < 4.2e-7, rms        # thesis: 3.5e-7 m
    assert 5.5e-8 < trend < 1.0e-7, trend    # thesis: 7.4e-8 .. 7.7e-8 m


def test_step_size_falls_slightly_with_drive_frequency():
    slopes = []
    for f in (1.0, 5.0, 10.0, 20.0):
        a, y = run("walking", f)
        slopes.append((y[-1] - y[0]) / (a[-1] - a[0]))
    assert slopes[0] > slopes[1] > slopes[2] > slopes[3] > 0
    drop = 1 - slopes[2] / slopes[0]
    assert 0.02 < drop < 0.12, drop  # Fig. 4.13b: a few percent


def test_clamping_disturbance_repeats_in_alpha_not_in_time():
    a1, y1 = run("clamping", 1.0, seed=1)
    a5, y5 = run("clamping", 5.0, seed=2)
    grid = np.linspace(0.1, TWO_PI - 0.1, 200)
    (r1, e1), = tracking_error(y1, a1, 0.0)[:1]
    (r5, e5), = tracking_error(y5, a5, 0.0)[:1]
    d = np.interp(grid, r1, e1) - np.interp(grid, r5, e5)
    assert np.sqrt(np.mean(d**2)) < 0.05 * np.sqrt(np.mean(e1**2))


def test_directionality_flip_and_shift_section_4_4():
    ap, yp = run("clamping", 1.0)
    an, yn = run("clamping", -1.0)
    grid = np.linspace(0.05, TWO_PI - 0.05, 400)
    (rp, ep), = tracking_error(yp, ap, 0.0)[:1]
    (rn, en), = tracking_error(yn, an, 0.0)[:1]
    vp = np.gradient(np.interp(grid, rp, -ep), grid)
    vn = lambda g: np.interp(np.mod(g, TWO_PI), np.sort(rn), (-en)[np.argsort(rn)])
    v_neg_flipped = np.gradient(vn(np.pi - grid), grid) * -1  # dd/dalpha at pi - alpha
    assert np.corrcoef(vp, v_neg_flipped)[0, 1] > 0.95
    v_neg_same = np.gradient(vn(grid), grid)
    assert np.corrcoef(vp, v_neg_same)[0, 1] < 0.5  # a compensation for one sign misfits the other


def test_negative_walking_disturbance_smaller_than_positive():
    ap, yp = run("walking", 1.0)
    an, yn = run("walking", -1.0)
    assert windows_rms(trend_line_deviation(yn, an)) < windows_rms(trend_line_deviation(yp, ap))
    assert yn[-1] < -5e-6 < 5e-6 < yp[-1]  # three steps of ~2 um, backwards for f < 0


def test_encoder_quantisation_and_determinism():
    st = PiezoStepper(StepperParams(encoder_resolution_nm=5.0))
    a, y = run("walking", 3.0, stepper=st, seed=7)
    _, y2 = run("walking", 3.0, stepper=st, seed=7)
    assert np.array_equal(y, y2)
    assert np.allclose(np.round(y / 5e-9) * 5e-9, y, atol=1e-15)
    assert np.isclose(st.params.fs_hz, 10_000.0)


def test_hysteresis_bends_the_mover_velocity_in_walking():
    ideal = PiezoStepper(StepperParams(hyst_radii_v=(), hyst_weights=(), hyst_w0=1.0, noise_nm=0.0,
                                       encoder_resolution_nm=0.0, slip_pos=(0.0, 0.0),
                                       tilt_sitoff_m=(0.0, 0.0), tilt_liftoff_m=(0.0, 0.0)))
    hyst = PiezoStepper(StepperParams(noise_nm=0.0, encoder_resolution_nm=0.0, slip_pos=(0.0, 0.0),
                                      tilt_sitoff_m=(0.0, 0.0), tilt_liftoff_m=(0.0, 0.0)))
    a, y0 = run("walking", 1.0, stepper=ideal)
    _, y1 = run("walking", 1.0, stepper=hyst)
    assert windows_rms(trend_line_deviation(y0, a)) < 1e-10  # constant rate without hysteresis
    assert windows_rms(trend_line_deviation(y1, a)) > 2e-9


def test_bad_inputs_raise():
    st = PiezoStepper()
    a = np.linspace(0, 1, 10)
    with pytest.raises(ValueError):
        st.simulate({"clamp1": a}, a, 1.0, np.random.default_rng(0))
    with pytest.raises(ValueError):
        StepperParams(tilt_sitoff_m=(1e-7, 0.0))
    with pytest.raises(ValueError):
        experiment_voltages(a, "running")


def _position_from_pieces(params, v, direction, gain, d):
    """The mover position of section 1.1 step by step with numpy and a Python play loop."""
    p = params
    s = {c: np.clip(v[c], *p.shear_limit_v) for c in ("shear1", "shear2")}
    c1 = contact_relay(np.clip(v["clamp1"], *p.clamp_limit_v), p.sitoff_v[0], p.liftoff_v[0])
    c2 = contact_relay(np.clip(v["clamp2"], *p.clamp_limit_v), p.sitoff_v[1], p.liftoff_v[1])
    dh = []
    for c in ("shear1", "shear2"):
        r = np.asarray(p.hyst_radii_v, float)
        h, state = p.hyst_w0 * s[c] if r.size else s[c].copy(), s[c][0] - direction * r
        plays = np.empty((r.size, s[c].size))
        for n, x in enumerate(s[c]):
            state = np.minimum(np.maximum(state, x - r), x + r)
            plays[:, n] = state
        for w, play in zip(p.hyst_weights, plays):
            h += w * play
        dh.append(np.diff(h, prepend=s[c][0]))
    n_on = c1.astype(float) + c2.astype(float)
    w1 = np.divide(c1, n_on, out=np.zeros_like(n_on), where=n_on > 0)
    w2 = np.divide(c2, n_on, out=np.zeros_like(n_on), where=n_on > 0)
    return np.cumsum(gain * (w1 * dh[0] + w2 * dh[1])) + d - d[0]


@pytest.mark.parametrize("direction", [1, -1])
def test_compiled_trial_equals_its_python_definition_and_the_separate_pieces(monkeypatch, direction):
    import ilcrun.drivers.stepper as S

    n = 6000
    alpha = direction * np.arange(n) * (TWO_PI * 9.0 / 1e4)
    rng = np.random.default_rng(8)
    for params in (StepperParams(), StepperParams(hyst_radii_v=(), hyst_weights=())):
        st = PiezoStepper(params)
        v = experiment_voltages(alpha, "walking", (40.0 * rng.normal(size=n), 120.0 * np.sin(alpha)), params)
        v["clamp1"] = v["clamp1"] * 1.8 + rng.normal(0.0, 4.0, n)      # past the amplifier limits, noisy relays
        assert np.abs(v["shear2"]).max() > 250.0 and np.abs(v["clamp1"]).max() > 250.0
        gain, d = st.angle_terms(alpha, np.full(n, direction * 9.0))
        got = st._position(v, direction, gain, d)
        assert shear_position_kernel.signatures          # really compiled
        assert np.array_equal(got, _position_from_pieces(params, v, direction, gain, d))
        with monkeypatch.context() as m:                # the kernel's Python definition gives the same bits
            m.setattr(S, "shear_position_kernel", shear_position_kernel.py_func)
            assert np.array_equal(st._position(v, direction, gain, d), got)


@pytest.mark.parametrize("profile", [7.0, -3.0, ((0.0, 2.0), (1.0, 3.0))])
def test_angle_terms_of_steps_sampled_at_the_same_angles_are_shared(profile):
    """Steps sampled at the same angles (a constant frequency repeats them) share the angle-only
    terms; every sample keeps the rate factor of its own drive frequency (at a frequency change the
    last sample of a step already has the next one's)."""
    st = PiezoStepper()
    _, a, f = alpha_trajectory(profile, st.params.fs_hz, 14)
    from ilcrun.controllers.waveform_enhancement import same_angle_samples

    keep, take = same_angle_samples(a)
    assert keep.size < 0.75 * a.size
    gain, d = st.angle_terms(a, f)
    m, d_all = st._slip_and_tilt(a, np.where(f >= 0, 1, -1))
    assert np.max(np.abs(d - d_all)) <= 1e-9 * np.max(np.abs(d_all))
    ref = st.params.shear_gain_m_per_v * st.rate_factor(f) * (1.0 + m)
    assert np.max(np.abs(gain - ref)) <= 1e-9 * np.max(np.abs(ref))
    w, w_all = st.standard_waveforms(a), standard_waveforms(a, st.params)
    for c in w_all:
        assert np.max(np.abs(w[c] - w_all[c])) <= 1e-6     # volts, of +-150 V
    # a changing frequency samples every step differently: nothing to share
    _, a, f = alpha_trajectory(lambda t: 3.0 + t, st.params.fs_hz, 6)
    assert same_angle_samples(a) is None
    gain, d = PiezoStepper().angle_terms(a, f)
    assert np.array_equal(d, st._slip_and_tilt(a, np.ones(a.size, int))[1])


def test_simulate_in_counts_is_the_position_rounded_to_the_encoder():
    st = PiezoStepper()
    _, a, fr = alpha_trajectory(7.0, st.params.fs_hz, 4)
    v = experiment_voltages(a, "walking")
    y_m = st.simulate(v, a, fr, np.random.default_rng(3))
    y_c = st.simulate(v, a, fr, np.random.default_rng(3), counts=True)
    q = st.params.encoder_resolution_nm * 1e-9
    assert np.array_equal(y_c, np.round(y_m / q)) and np.array_equal(y_c * q, y_m)
    with pytest.raises(ValueError, match="resolution"):
        PiezoStepper(StepperParams(encoder_resolution_nm=0.0)).simulate(v, a, fr, np.random.default_rng(3), counts=True)


@pytest.mark.parametrize("profile", [5.0, ((0.0, 0.3, 0.6), (2.0, 6.0, 3.0)), lambda t: 2.0 + np.sin(9 * t)])
def test_rate_factor_by_runs_of_equal_frequencies_is_the_rate_factor(profile):
    st = PiezoStepper()
    _, _, fr = alpha_trajectory(profile, st.params.fs_hz, 6)
    assert np.array_equal(st._rate_factor_runs(fr), st.rate_factor(fr))
    assert np.array_equal(st._rate_factor_runs(fr[:1]), st.rate_factor(fr[:1]))


@pytest.mark.parametrize("profile", [7.0, -3.0, ((0.0, 2.0), (1.0, 3.0))])
def test_in_place_step_split_is_the_same_as_the_copying_one(profile):
    """rezero_windows (in place) gives window_error's numbers; same_angle_samples with a task's
    windows and groups gives what it finds on its own."""
    from ilcrun.controllers.waveform_enhancement import (
        rezero_windows, same_angle_groups, same_angle_samples, step_windows, window_error)

    _, a, _ = alpha_trajectory(profile, 10_000.0, 9)
    e = np.random.default_rng(4).standard_normal(a.size) + 0.3 * a
    wins = step_windows(a)
    ref = window_error(e, a, wins)
    x = e.copy()
    got = rezero_windows(x, a, wins)
    assert len(got) == len(ref)
    for (rel_g, ew_g), (rel_r, ew_r) in zip(got, ref):
        assert rel_g is rel_r and np.array_equal(ew_g, ew_r)
        assert np.shares_memory(ew_g, x)
    y = e.copy()
    rezero_windows(y, a)                                    # finding the windows itself
    assert np.array_equal(y, x)
    groups = same_angle_groups([rel for _, rel, _ in wins])
    own, given = same_angle_samples(a), same_angle_samples(a, windows=wins, groups=groups)
    assert (own is None) == (given is None)
    if own is not None:
        assert np.array_equal(own[0], given[0]) and np.array_equal(own[1], given[1])
