"""Feng 2017 learning laws on small plants whose behaviour is known in closed form."""

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from ilcrun.controllers import BUILTIN_LAWS, Record, Task, law_class
from ilcrun.controllers.feng2017 import (FrequencyIlc, ProjectionIlc, SPModel, StaticFeedforward,
                                         WaveletProjectionIlc, bandwidth_profile, characteristic_polynomial,
                                         fir_basis, gaussian_smooth, least_residual_lead)
from ilcrun.errors import ConfigError

FS = 2500.0
# P(z) = 0.5 z^-1 / (1 - 0.3 z^-1): minimum phase, so ZPETC(P) is its exact inverse,
# P^-1 = 2 z - 0.6, two taps of a FIR with preview.
PB, PA = [0.0, 0.5], [1.0, -0.3]
CB, CA = [0.4], [1.0]            # proportional C_fb: S = 1 / (1 + 0.4 P)


def task(r, i=0, rid=0):
    r = np.asarray(r, float)
    return Task(iteration=i, t_s=np.arange(r.size) / FS, r=r, r_um=r, fs_hz=FS, reference_id=rid)


def triangle(n=500, period=125, delay=0, scale=1.0):
    k = np.arange(n) - delay
    frac = (k % period) / period
    x = scale * 0.2 * (1 - np.abs(1 - 2 * frac))
    x[k < 0] = 0.0
    return x


def trial(model_true: SPModel, r, u_ff):
    """e = S r - S P u_ff (eq. 6), from rest, no noise; returns a Record."""
    if model_true.cb is None:
        e = r - model_true.sp(u_ff)
    else:
        s_b = np.convolve(model_true.pa, model_true.ca)
        e = signal.lfilter(s_b, model_true.spa, r) - model_true.sp(u_ff)
    return Record(u=u_ff, u_ff=u_ff, y=r - e, e=e)


@pytest.mark.parametrize("fb", [None, (CB, CA)])
def test_exact_inverse_converges_in_one_iteration(fb):
    """Q = 1 and L = (S P)^-1 exactly: e_1 = 0 (eq. 6-8 with r_1 = r_0)."""
    m = SPModel(PB, PA, fb)
    law = FrequencyIlc(m, FS, rig_feedback=fb is not None, q_cutoff_hz=None)
    r = triangle()
    t0 = task(r)
    s = law.start(t0)
    rec0 = trial(m, r, s["u_ff"])
    assert np.max(np.abs(rec0.e)) > 0.01
    s1 = law.update(s, t0, rec0, task(r, 1))
    e1 = trial(m, r, s1["u_ff"]).e
    # the last sample's command needs r beyond the record (ZPETC preview) and acts after it
    assert np.max(np.abs(e1)) < 1e-12


def test_frequency_ilc_reference_change_gives_eq8():
    """Eq. (8): with L = (S P)^-1, Q = 1, a new reference leaves e_{i+1} = S (r_{i+1} - r_i)."""
    m = SPModel(PB, PA, (CB, CA))
    law = FrequencyIlc(m, FS, q_cutoff_hz=None)
    r1, r2 = triangle(), triangle(delay=25)
    s1 = law.update(law.start(task(r1)), task(r1), trial(m, r1, np.zeros(500)), task(r1, 1))
    s2 = law.update(s1, task(r1, 1), trial(m, r1, s1["u_ff"]), task(r2, 2, 1))
    e2 = trial(m, r2, s2["u_ff"]).e
    s_b = np.convolve(m.pa, m.ca)
    np.testing.assert_allclose(e2, signal.lfilter(s_b, m.spa, r2 - r1), atol=1e-12)


def test_projection_tracks_a_new_reference_at_once():
    """P^-1 in the FIR span: after one update the next, different reference is tracked exactly (eq. 16)."""
    m = SPModel(PB, PA, (CB, CA))
    law = ProjectionIlc(m, FS, q_cutoff_hz=None, fir_order=10, fir_lead_samples=5)
    r1, r2 = triangle(), triangle(delay=25, scale=0.75)
    s0 = law.start(task(r1))
    assert np.all(s0["u_ff"] == 0) and np.all(s0["theta"] == 0)
    s1 = law.update(s0, task(r1), trial(m, r1, s0["u_ff"]), task(r2, 1, 1))
    theta = np.zeros(10)
    theta[3], theta[4] = 2.0, -0.6                          # z^(5-4) = z, z^(5-5) = 1
    np.testing.assert_allclose(s1["theta"], theta, atol=1e-9)
    assert np.max(np.abs(trial(m, r2, s1["u_ff"]).e)) < 1e-9
    # frequency-domain ILC under the same change is left with eq. (8)
    f = FrequencyIlc(m, FS, q_cutoff_hz=None)
    sf = f.update(f.start(task(r1)), task(r1), trial(m, r1, np.zeros(500)), task(r2, 1, 1))
    assert np.sqrt(np.mean(trial(m, r2, sf["u_ff"]).e ** 2)) > 0.01


def test_projection_is_a_least_squares_projection():
    """theta solves the N x n normal equations of eq. (15) (residual orthogonal to the columns)."""
    m = SPModel([0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417], [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796])
    rng = np.random.default_rng(3)
    r = triangle()
    target = rng.standard_normal(500) * 0.01 + r
    law = ProjectionIlc(m, FS, rig_feedback=False, q_cutoff_hz=None, fir_lead_samples=5)
    theta, u, lead = law.project(target, task(r), task(r))
    assert lead == 5
    A = m.sp(fir_basis(r, 10, 5))
    res = m.sp(target) - A @ theta
    assert np.max(np.abs(A.T @ res)) < 1e-8 * np.max(np.abs(A.T @ m.sp(target)))
    np.testing.assert_allclose(u, fir_basis(r, 10, 5) @ theta)


def _brute_lead(m, y, r, n, leads, rcond=None):
    """argmin over leads of the eq. (9) residual, each basis filtered and solved on its own."""
    J = []
    for L in leads:
        A = m.sp(fir_basis(r, n, L))
        theta, *_ = np.linalg.lstsq(A, y, rcond=rcond)
        J.append(np.sum((y - A @ theta) ** 2))
    return list(leads)[int(np.argmin(J))], np.array(J)


@pytest.mark.parametrize("rcond", [None, 1e-3])
def test_least_residual_lead_is_the_argmin_of_eq9_over_leads(rcond):
    m = SPModel(PB, PA, (CB, CA))
    rng = np.random.default_rng(11)
    r = triangle()
    picks = []
    for k in range(12):
        y = m.sp(r * rng.uniform(0.5, 2) + 0.02 * rng.standard_normal(r.size) + np.roll(r, rng.integers(-30, 30)))
        want, J = _brute_lead(m, y, r, 10, range(21), rcond)
        got = least_residual_lead(m, y, r, 10, range(21), rcond)
        # the same lead, or one whose residual is the minimum to 1e-6 (a tie at the Gram matrix's precision)
        assert got == want or J[got] <= J.min() * (1 + 1e-6)
        picks.append(got)
    assert len(set(picks)) > 1                       # the choice depends on the record


@pytest.mark.parametrize("plant", [([0.0, 0.5, 0.2], [1.0, -0.6, 0.1]),    # settles in ~100 samples
                                   ([0.0, 0.01], [1.0, -0.99995])])         # not within the record
def test_least_residual_lead_past_the_settling_of_s_p(plant):
    """Records longer than a block: lagged products once S P has settled, blocks while it has not."""
    m = SPModel(*plant)
    rng = np.random.default_rng(5)
    N = 70_000
    r = np.cumsum(rng.standard_normal(N)) * 1e-3
    r[0] = 0.3                                       # a start that is not at rest
    for true_lead in (0, 3, 8):
        theta = rng.standard_normal(4)
        y = m.sp(fir_basis(r, 4, true_lead) @ theta) + 1e-6 * rng.standard_normal(N)
        want, J = _brute_lead(m, y, r, 4, range(0, 9))
        assert least_residual_lead(m, y, r, 4, range(0, 9)) == want == true_lead


def test_projection_finds_the_lead_of_an_exact_fit():
    """fir_lead_samples null: a target in the span of one lead's basis is projected on that basis exactly."""
    m = SPModel(PB, PA, (CB, CA))
    law = ProjectionIlc(m, FS, q_cutoff_hz=None, fir_order=10)
    assert law.fir_lead is None
    r = triangle()
    rng = np.random.default_rng(2)
    for lead in (0, 7, 13, 20):
        theta = rng.standard_normal(10)
        target = fir_basis(r, 10, lead) @ theta
        got_theta, u, got_lead = law.project(target, task(r), task(r))
        assert got_lead == lead
        np.testing.assert_allclose(u, target, atol=1e-8 * np.max(np.abs(target)))
    s = law.update(law.start(task(r)), task(r), trial(m, r, np.zeros(500)), task(r, 1))
    assert 0 <= int(s["fir_lead"]) <= 20


def test_fir_basis_columns_are_shifts():
    r = np.arange(6.0)
    B = fir_basis(r, 3, lead=1)          # r(k), r(k-1), r(k-2)
    np.testing.assert_array_equal(B[:, 0], r)
    np.testing.assert_array_equal(B[:, 1], [0, 0, 1, 2, 3, 4])
    np.testing.assert_array_equal(B[:, 2], [0, 0, 0, 1, 2, 3])
    np.testing.assert_array_equal(fir_basis(r, 1, lead=3)[:, 0], [2, 3, 4, 5, 5, 5])


def test_fir_basis_is_the_clipped_shift_definition_for_any_size_and_lead():
    rng = np.random.default_rng(3)
    for N, n, lead in [(1, 1, 0), (1, 4, 9), (7, 10, 5), (50, 10, 0), (50, 3, 60), (13, 5, -2), (200, 11, 5)]:
        r = rng.standard_normal(N)
        k = np.arange(N)
        want = np.stack([r[np.clip(k - j + lead, 0, N - 1)] for j in range(1, n + 1)], axis=1)
        got = fir_basis(r, n, lead)
        assert got.flags.c_contiguous and got.shape == (N, n)
        np.testing.assert_array_equal(got, want)
    assert fir_basis(np.zeros(0), 4).shape == (0, 4)


def test_ltv_levels_equal_numpy_unique():
    from ilcrun.filters.ltv import _levels

    rng = np.random.default_rng(4)
    for prof in [np.full(9, 120.0), np.repeat(rng.integers(100, 250, 40).astype(float), rng.integers(1, 30, 40)),
                 rng.integers(100, 103, 500).astype(float)]:
        levels, inverse = _levels(prof)
        want_levels, want_inverse = np.unique(prof, return_inverse=True)
        np.testing.assert_array_equal(levels, want_levels)
        np.testing.assert_array_equal(inverse, want_inverse)


def test_bandwidth_profile_eq20_and_smoothing():
    om = bandwidth_profile(200, [50, 120], 100.0, 250.0, 20)
    assert np.all(om[40:61] == 250) and np.all(om[110:131] == 250)
    assert om[39] == 100 and om[61] == 100 and om[0] == 100 and om[199] == 100
    # the Gaussian is -3 dB at its cutoff: a 150 Hz sinusoid keeps 1/sqrt(2) of its amplitude
    k = np.arange(4000)
    x = np.cos(2 * np.pi * 150 * k / FS)
    y = gaussian_smooth(x, 150.0, FS)
    assert abs(np.max(np.abs(y[500:-500])) - 2 ** -0.5) < 0.01
    np.testing.assert_allclose(gaussian_smooth(np.full(50, 3.0), 150.0, FS), 3.0)


def test_wavelet_law_with_flat_profile_is_projection_ilc():
    """omega_l = omega_h: the LTV Q-filter is the LTI one, so C4 reduces to C3."""
    m = SPModel([0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417], [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796],
                ([0.05239, -0.03764, -0.03892, 0.05112], [1.0, -2.355, 2.226, -0.871]))
    r = triangle()
    rec = trial(m, r, np.zeros(500))
    rec.e = rec.e + np.random.default_rng(1).standard_normal(500) * 1e-4
    w = WaveletProjectionIlc(m, FS, omega_l_hz=120.0, omega_h_hz=120.0)
    p = ProjectionIlc(m, FS, q_cutoff_hz=120.0)
    sw = w.update(w.start(task(r)), task(r), rec, task(r, 1))
    sp = p.update(p.start(task(r)), task(r), rec, task(r, 1))
    np.testing.assert_allclose(sw["u_ff"], sp["u_ff"], atol=1e-12)
    assert 1 <= sw["hf_locations"].size <= 5 and np.all(sw["bandwidth_hz"] == pytest.approx(120.0))


def test_wavelet_law_finds_bursts_and_raises_the_bandwidth_there():
    """High-frequency bursts at known samples: located, and Omega = omega_h there, omega_l far away."""
    m = SPModel(PB, PA)
    law = WaveletProjectionIlc(m, FS, rig_feedback=False, locations=3)
    k = np.arange(500)
    e = np.zeros(500)
    for c in (100, 250, 400):
        e += np.exp(-0.5 * ((k - c) / 4.0) ** 2) * np.sin(2 * np.pi * 450 * (k - c) / FS + 0.3)
    loc = law.locate(e)
    assert loc.size == 3 and np.all(np.abs(loc - [100, 250, 400]) <= 4)
    om = law.profile(500, loc)
    assert np.all(om[loc] > 240) and np.all(om[[0, 175, 325, 499]] == pytest.approx(100.0))


def test_static_law_and_registry():
    for name in ("freq_ilc", "projection_ilc", "wavelet_projection_ilc", "static"):
        assert name in BUILTIN_LAWS and law_class(name).CONFIG is not None
    law = StaticFeedforward(0.5, rig_feedback=False)
    assert law.rig_feedback is False and law.feedback is None
    np.testing.assert_allclose(law.start(task([0.0, 1.0]))["u_ff"], [0.0, 0.5])


def test_sp_model_matches_its_definition():
    """S P = P / (1 + C P): the z^-1 coefficient algebra keeps the plant's delay."""
    m = SPModel(PB, PA, (CB, CA))
    x = np.random.default_rng(0).standard_normal(200)
    y = np.zeros(200)
    u = np.zeros(200)
    for n in range(200):                                    # y = P (x - C y), from rest
        y[n] = 0.3 * y[n - 1] + 0.5 * u[n - 1] if n else 0.0
        u[n] = x[n] - 0.4 * y[n]
    np.testing.assert_allclose(m.sp(x), y, atol=1e-12)
    np.testing.assert_allclose(characteristic_polynomial(PB, PA, CB, CA), [1.0, -0.3 + 0.2])


def test_model_based_law_needs_a_model(tmp_path):
    from ilcrun.runner import make_problem
    from ilcrun.drivers.profile import load_profile

    problem = make_problem(load_profile("lee2008-12bit")[0])
    with pytest.raises(ConfigError, match="no 'model' section"):
        SPModel.from_problem(problem, True)


def test_q_cutoffs_the_filter_cannot_design_are_refused_before_the_run(cli, tmp_path):
    from ilcrun.filters.ltv import cutoff_problem

    assert cutoff_problem(1249.4, 2500.0) is None and cutoff_problem([100.0, 250.0], 2500.0) is None
    assert "below the Nyquist frequency" in cutoff_problem(1249.6, 2500.0)      # 1250 once rounded
    assert cutoff_problem(0.4, 2500.0) is not None and cutoff_problem(0.4, 2500.0, None) is None
    configs = Path(__file__).resolve().parents[1] / "configs"
    out = tmp_path / "r.h5"
    for config, key, value in (("feng2017-c1", "q_cutoff_hz", 2000), ("feng2017-c3", "q_cutoff_hz", 1250),
                               ("feng2017-c4", "omega_h_hz", 1300), ("feng2017-c4", "omega_l_hz", 5000)):
        code, _, err = cli("experiment", configs / f"{config}.yaml", "--out", out, "--set", f"controller.{key}={value}")
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert f"--set controller.{key}={value}: controller.{key}: {value} Hz must lie in (0, 1250) Hz" in err
        assert not out.exists()
    # a key written in the file is located at its line
    bad = tmp_path / "c4.yaml"
    bad.write_text((configs / "feng2017-c4.yaml").read_text().replace("omega_h_hz: 250.0", "omega_h_hz: 1250.0"))
    line = next(i for i, t in enumerate(bad.read_text().splitlines(), 1) if "omega_h_hz" in t)
    code, _, err = cli("experiment", bad, "--out", out)
    assert code == 2 and f"c4.yaml:{line}: controller.omega_h_hz: 1250 Hz" in err and not out.exists()
