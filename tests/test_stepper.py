"""Simulated piezo-stepper (thesis ch. 1 and 4) and its open-loop calibration."""

import numpy as np
import pytest

from ilcrun.controllers.waveform_enhancement import tracking_error, trend_line_deviation, windows_rms
from ilcrun.commutation import alpha_trajectory
from ilcrun.drivers.stepper import (C_R_M_PER_RAD, PiezoStepper, StepperParams, contact_events, contact_relay,
                                    experiment_voltages, play_operator, standard_waveforms)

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
    for n in (60001, 11):  # compiled and numpy path: a selection gives the same channels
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


def test_play_operator_scan_equals_recursion():
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(0, 5, 3001))
    r = np.array([0.0, 3.0, 20.0])
    p0 = np.array([x[0], x[0] + 1.0, x[0] - 15.0])
    got = play_operator(x, r, p0)
    ref = np.empty_like(got)
    state = p0.copy()
    for n, xn in enumerate(x):
        state = np.clip(state, xn - r, xn + r)
        ref[:, n] = state
    assert np.allclose(got, ref)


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


def test_compiled_play_and_relay_equal_the_numpy_forms(kernel_path):
    from ilcrun.drivers.stepper import (contact_relay_jit, contact_relay_numpy, play_operator_jit,
                                        play_operator_scan)

    rng = np.random.default_rng(7)
    x = np.cumsum(rng.normal(0.0, 5.0, 4001))
    r = np.array([8.0, 25.0, 60.0])
    p0 = x[0] - r
    assert kernel_path == "jit" or play_operator_jit.aot_function(x, r, p0, np.empty((3, x.size))) is not None
    assert np.array_equal(play_operator_jit.impl(x, r, p0, np.empty((3, x.size))), play_operator_scan(x, r, p0))
    v = 100.0 * np.sin(np.arange(4001) / 50.0) + rng.normal(0.0, 3.0, 4001)
    for on, off in ((-9.5, -20.5), (-20.5, -9.5)):
        assert kernel_path == "jit" or contact_relay_jit.aot_function(v, on, off, np.empty(v.size, dtype=bool))
        got = contact_relay_jit.impl(v, on, off, np.empty(v.size, dtype=bool))
        assert np.array_equal(got, contact_relay_numpy(v, on, off))


def test_compiled_waveforms_equal_numpy_interp_of_the_wrapped_angle(kernel_path):
    from ilcrun.drivers.stepper import CHANNELS, periodic_interp_jit, periodic_interp_kernel, waveform_tables

    third = np.pi / 3.0
    special = np.array([0.0, -0.0, TWO_PI, -TWO_PI, 1e-300, -1e-20, np.nextafter(TWO_PI, 0.0), third, 2 * third,
                        np.pi, 4 * third, 5 * third, 1e6, -1e6, 7 * np.pi, np.inf, -np.inf, np.nan])
    rng = np.random.default_rng(3)
    a = np.concatenate([special, rng.uniform(-50.0, 50.0, 3000), np.arange(3000) * (TWO_PI * 7.0 / 1e4),
                        -np.arange(3000) * (TWO_PI * 3.0 / 1e4), np.array([0, 1, 2, 4, 5, 6]) * third + 6 * np.pi])
    xp, fp = waveform_tables(StepperParams(clamp_v=(-140.0, 160.0), shear_v=(-120.0, 150.0)))
    n_knots = np.array([x.size for x in xp])
    XP, FP = np.zeros((4, 6)), np.zeros((4, 6))
    for t, (x, f) in enumerate(zip(xp, fp)):
        XP[t, :x.size], FP[t, :f.size] = x, f
    with np.errstate(invalid="ignore"):
        ref = [np.interp(np.mod(a, TWO_PI), x, f) for x, f in zip(xp, fp)]
        py = periodic_interp_kernel(a, TWO_PI, XP, FP, n_knots, np.empty((4, a.size)))
    assert kernel_path == "jit" or periodic_interp_jit.aot_function(a, TWO_PI, XP, FP, n_knots, np.empty((4, a.size)))
    got = periodic_interp_jit.impl(a, TWO_PI, XP, FP, n_knots, np.empty((4, a.size)))
    for t in range(len(CHANNELS)):
        assert np.array_equal(py[t], ref[t], equal_nan=True) and np.array_equal(got[t], ref[t], equal_nan=True)


def test_compiled_angle_offsets_equal_the_numpy_wrap(kernel_path):
    from ilcrun.drivers.stepper import _wrap_pm_pi, angle_offsets_jit, angle_offsets_kernel

    rng = np.random.default_rng(4)
    a = np.concatenate([np.array([0.0, -0.0, np.pi, -np.pi, TWO_PI, 1e6, np.inf, np.nan]),
                        rng.uniform(-60.0, 60.0, 4000), np.arange(4000) * (TWO_PI * 9.0 / 1e4)])
    c = np.array(list(contact_events().values()) + [0.0, np.pi])
    with np.errstate(invalid="ignore"):
        ref = np.array([_wrap_pm_pi(a - ck) for ck in c])
        py = angle_offsets_kernel(a, c, np.pi, TWO_PI, np.empty((c.size, a.size)))
    assert kernel_path == "jit" or angle_offsets_jit.aot_function(a, c, np.pi, TWO_PI, np.empty((c.size, a.size)))
    got = angle_offsets_jit.impl(a, c, np.pi, TWO_PI, np.empty((c.size, a.size)))
    assert np.array_equal(py, ref, equal_nan=True) and np.array_equal(got, ref, equal_nan=True)


def test_compiled_mover_position_equals_the_numpy_form(kernel_path):
    from ilcrun.drivers.stepper import mover_position_jit, mover_position_kernel

    rng = np.random.default_rng(6)
    n = 5000
    c1, c2 = rng.random(n) < 0.7, rng.random(n) < 0.6
    dh1, dh2 = rng.normal(0.0, 1.0, n), rng.normal(0.0, 1.0, n)
    gain, d = 6e-9 * (1.0 + 0.1 * rng.random(n)), 1e-7 * np.sin(np.arange(n) / 30.0) + 1e-8
    n_on = c1.astype(float) + c2.astype(float)
    w1 = np.divide(c1, n_on, out=np.zeros_like(n_on), where=n_on > 0)
    w2 = np.divide(c2, n_on, out=np.zeros_like(n_on), where=n_on > 0)
    ref = np.cumsum(gain * (w1 * dh1 + w2 * dh2)) + d - d[0]
    py = mover_position_kernel(c1, c2, dh1, dh2, gain, d, np.empty(n))
    assert kernel_path == "jit" or mover_position_jit.aot_function(c1, c2, dh1, dh2, gain, d, np.empty(n))
    got = mover_position_jit.impl(c1, c2, dh1, dh2, gain, d, np.empty(n))
    assert np.array_equal(py, ref) and np.array_equal(got, ref)


@pytest.mark.parametrize("direction", [1, -1])
def test_compiled_trial_equals_the_separate_pieces(kernel_path, monkeypatch, direction):
    from ilcrun.drivers.stepper import shear_position_jit

    st = PiezoStepper()
    n = 6000
    alpha = direction * np.arange(n) * (TWO_PI * 9.0 / 1e4)
    rng = np.random.default_rng(8)
    v = experiment_voltages(alpha, "walking", (40.0 * rng.normal(size=n), 120.0 * np.sin(alpha)), st.params)
    v["clamp1"] = v["clamp1"] * 1.8 + rng.normal(0.0, 4.0, n)      # past the amplifier limits, noisy relays
    assert np.abs(v["shear2"]).max() > 250.0 and np.abs(v["clamp1"]).max() > 250.0
    f = np.full(n, direction * 9.0)
    args = (np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(4), np.zeros(4), np.zeros(3), np.zeros(3),
            0.5, np.zeros((2, 3)), np.zeros(n), np.zeros(n), np.empty(n))
    assert kernel_path == "jit" or shear_position_jit.aot_function(*args) is not None
    monkeypatch.setenv("ILCRUN_JIT", "always")
    got = st.simulate(v, alpha, f, np.random.default_rng(1))
    monkeypatch.setenv("ILCRUN_JIT", "never")
    ref = PiezoStepper().simulate(v, alpha, f, np.random.default_rng(1))
    assert np.array_equal(got, ref)
    plain = PiezoStepper(StepperParams(hyst_radii_v=(), hyst_weights=()))
    monkeypatch.setenv("ILCRUN_JIT", "always")
    got = plain.simulate(v, alpha, f, np.random.default_rng(2))
    monkeypatch.setenv("ILCRUN_JIT", "never")
    assert np.array_equal(got, PiezoStepper(plain.params).simulate(v, alpha, f, np.random.default_rng(2)))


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
