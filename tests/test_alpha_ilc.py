"""Alpha-domain ILC: schedules, nominal-grid sampling rules, basis-function law, enhancement.

The closed-loop outcomes through the runner are in tests/test_stepper_runner.py.
"""

import numpy as np
import pytest

from ilcrun.bases import RBFBasis
from ilcrun.controllers.alpha_basis import (H0_M_PER_V, AlphaBasisILC, RankDeficientBasisError, fit_error,
                                            norm_optimal_filters)
from ilcrun.controllers.alpha_grid import (EXACT, INTERP, ZOH, AlphaGridILC, approximate_at_nominal,
                                           nominal_grid, sampling_situation)
from ilcrun.controllers.waveform_enhancement import (relative_alpha, split_compensation, step_windows,
                                                     tracking_error, window_error)
from ilcrun.commutation import TABLE_5_1, alpha_trajectory, negated
from ilcrun.controllers.base import Record, Task
from ilcrun.drivers.stepper import C_R_M_PER_RAD, PiezoStepper, experiment_voltages
from ilcrun.errors import IlcrunError

TWO_PI = 2 * np.pi


def make_task(profile, mode: str, fs_hz: float = 10_000.0, n_steps: int = 2, iteration: int = 0):
    """A runner Task of a drive-frequency schedule (alpha in extras; positions in m)."""
    t, a, f = alpha_trajectory(profile, fs_hz, n_steps)
    c_r = C_R_M_PER_RAD if mode == "walking" else 0.0
    return Task(iteration=iteration, t_s=t, r=c_r * a, r_um=1e6 * c_r * a, fs_hz=fs_hz,
                extras={"alpha": a, "drive_hz": f, "experiment": mode, "c_r_m_per_rad": c_r, "steps": n_steps})


def record(y):
    y = np.asarray(y, float)
    return Record(u=np.zeros_like(y), u_ff=np.zeros_like(y), y=y, e=-y)


# --- schedules (eq. 1.1-1.2, Assumptions 2.1-2.3) ---------------------------------------------

def test_alpha_trajectory_spans_whole_steps_eq_1_2():
    t, a, f = alpha_trajectory(7.0, 10_000.0, 3)
    assert a[0] == 0.0 and np.all(np.diff(a) > 0)
    assert a[-1] < 3 * TWO_PI <= a[-1] + TWO_PI * 7.0 / 10_000.0
    assert np.allclose(np.diff(t), 1e-4) and np.all(f == 7.0)
    assert len(step_windows(a)) == 3
    t, a, f = alpha_trajectory(-4.0, 10_000.0, 2)
    assert np.all(np.diff(a) < 0) and len(step_windows(a)) == 2
    assert np.all((relative_alpha(a) > 0) & (relative_alpha(a) <= TWO_PI))


def test_piecewise_profile_table_5_1_is_non_equidistant():
    prof = TABLE_5_1[1]
    t, a, f = alpha_trajectory(prof, 10_000.0, 10)
    assert set(np.unique(f)) <= {1.0, 3.0, 7.0, 6.0}
    assert f[np.searchsorted(t, 2.6)] == 3.0
    d = np.diff(a)
    assert d.max() / d.min() == pytest.approx(7.0)
    assert negated(prof)[1] == (-1.0, -3.0, -7.0, -6.0)
    with pytest.raises(ValueError):
        alpha_trajectory(((0.0, 1.0), (2.0, -2.0)), 1000.0, 3)  # sign change: Assumption 2.3


# --- nominal grid: the five sampling situations of section 2.2 ---------------------------------

FS, FN = 100.0, 10.0   # N = 10 nominal points per step


def g(a):
    return np.sin(a) + 0.3 * a


def one_step(f_j):
    _, a, _ = alpha_trajectory(f_j, FS, 1)
    return a, g(a)


@pytest.mark.parametrize("f_j, situation", [(10.0, "1"), (5.0, "2a"), (4.0, "2b"), (20.0, "3a"), (25.0, "3b")])
def test_sampling_situation_classification(f_j, situation):
    assert sampling_situation(f_j, FN) == situation
    assert sampling_situation(-f_j, FN) == situation


@pytest.mark.parametrize("f_j", [10.0, 5.0])
def test_situations_1_and_2a_every_nominal_point_is_measured(f_j):
    an = nominal_grid(FN, FS)
    y_nom, rule = approximate_at_nominal(*one_step(f_j), an)
    assert np.all(rule == EXACT)
    assert np.allclose(y_nom, g(an))


def test_situation_2b_uses_first_higher_sample():
    an = nominal_grid(FN, FS)
    a, y = one_step(4.0)  # samples every 0.08 pi, nominal every 0.2 pi
    y_nom, rule = approximate_at_nominal(a, y, an)
    assert np.all(rule[0::2] == EXACT) and np.all(rule[1::2] == ZOH)
    k = 1
    first_higher = a[a > an[k]][0]
    assert np.isclose(first_higher, 0.24 * np.pi) and np.isclose(y_nom[k], g(first_higher))


def test_situation_3a_interpolates_between_samples():
    an = nominal_grid(FN, FS)
    a, y = one_step(20.0)  # samples every 0.4 pi
    y_nom, rule = approximate_at_nominal(a, y, an)
    assert np.all(rule[0::2] == EXACT) and np.all(rule[1::2] == INTERP)
    assert np.isclose(y_nom[3], 0.5 * (g(0.4 * np.pi) + g(0.8 * np.pi)))


def test_situation_3b_mixes_the_rules():
    an = nominal_grid(FN, FS)
    a, y = one_step(25.0)  # samples at 0, pi/2, pi, 3pi/2
    y_nom, rule = approximate_at_nominal(a, y, an)
    expect = [EXACT, INTERP, ZOH, INTERP, INTERP, EXACT, INTERP, ZOH, INTERP, INTERP]
    assert rule.tolist() == expect
    assert np.isclose(y_nom[2], g(np.pi / 2))                      # first higher, before next nominal point
    assert np.isclose(y_nom[1], np.interp(0.2 * np.pi, [0, np.pi / 2], [g(0), g(np.pi / 2)]))


def test_zero_order_hold_eq_2_6():
    law = AlphaGridILC(f_nominal_hz=FN, fs_hz=FS)
    u_bar = np.arange(10.0)
    u = law.u_of_alpha(u_bar)
    an = nominal_grid(FN, FS)
    assert np.array_equal(u(an), u_bar)
    assert np.array_equal(u(an + 0.99 * (an[1] - an[0])), u_bar)
    assert u(np.array([TWO_PI]))[0] == 9.0


def test_grid_update_eq_2_13_on_a_pure_gain_plant():
    """y = G (u_s + u) + d on the nominal grid itself: e_{j+1} = (1 - beta L G) e_j."""
    law = AlphaGridILC(f_nominal_hz=FN, fs_hz=FS, beta=0.3, L=1.67e8, c_r=0.0, remove_step_offset=False)
    task = make_task(FN, "clamping", FS, 2)
    a = task.extras["alpha"]
    d = 1e-7 * np.sin(relative_alpha(a))
    state = law.start(task)
    errs = []
    for _ in range(5):
        y = H0_M_PER_V * state["u_ff"] + d
        y = y - y[0]
        errs.append(np.sqrt(np.mean(law.nominal_error(y, a)[0] ** 2)))
        state = law.update(state, task, record(y), task)
    ratios = np.array(errs[1:]) / np.array(errs[:-1])
    assert np.allclose(ratios, 1 - 0.3 * 1.67e8 * H0_M_PER_V, atol=1e-3)
    assert state["frac_exact"] == 1.0


# --- basis-function ILC (ch. 3) -----------------------------------------------------------------

def test_fit_error_theorem_3_5_matches_normal_equations():
    b = RBFBasis("inverse_quadratic", 12, 1.0)
    a = np.sort(np.random.default_rng(0).uniform(0, TWO_PI, 300))
    e = np.cos(2 * a) * 1e-7
    theta, rank, _ = fit_error(b, a, e)
    P = b(a).T  # psi_bar (M x N)
    assert rank == 12
    assert np.allclose(theta, np.linalg.solve(P @ P.T, P @ e), rtol=1e-6, atol=1e-12)


def test_rank_check_raises_clear_value_error():
    b = RBFBasis("inverse_quadratic", 30, 1.0)
    a = np.linspace(0, TWO_PI, 20, endpoint=False)
    with pytest.raises(RankDeficientBasisError, match="30 basis functions but only 20 samples"):
        fit_error(b, a, np.zeros_like(a))
    clustered = np.linspace(0, 0.05, 60)
    with pytest.raises(ValueError, match="rank"):
        fit_error(RBFBasis("gaussian", 30, 20.0), clustered, np.zeros_like(clustered))
    assert issubclass(RankDeficientBasisError, IlcrunError)


def test_law_refuses_too_few_samples_per_step():
    law = AlphaBasisILC()
    task = make_task(500.0, "walking", n_steps=3)   # 20 samples per step < 30 functions
    with pytest.raises(RankDeficientBasisError, match="30 basis functions but step 0 of iteration 0 .* 20 samples"):
        law.preflight([make_task(5.0, "walking"), task])
    state = law.start(task)
    with pytest.raises(RankDeficientBasisError, match="samples"):
        law.update(state, task, record(C_R_M_PER_RAD * task.extras["alpha"]), task)


def test_norm_optimal_scalar_weights_reduce_to_eq_3_12():
    b = RBFBasis("inverse_quadratic", 10, 1.0)
    h0, We, Wu, Wdu = H0_M_PER_V, 1.0, 1e-18, 4.68e-17
    Q, L = norm_optimal_filters(b, h0, We, Wu, Wdu)
    den = h0**2 * We + Wu + Wdu
    assert np.allclose(Q, (h0**2 * We + Wdu) / den * np.eye(10), atol=1e-8)
    assert np.allclose(L, We * h0 / den * np.eye(10), rtol=1e-6, atol=1e-3 * We * h0 / den)
    Qf, Lf = norm_optimal_filters(b, h0, lambda a: np.ones_like(a), Wu, lambda a: Wdu * np.ones_like(a))
    assert np.allclose(Qf, Q) and np.allclose(Lf, L)


def test_monotonic_convergence_factor_eq_3_33():
    law = AlphaBasisILC(W_e=1.0, W_u=0.0, W_du=3.6e-17)
    assert law.gamma == pytest.approx(3.6e-17 / (H0_M_PER_V**2 + 3.6e-17), rel=1e-4)
    assert AlphaBasisILC(W_du=0.0).gamma < 1e-3  # 0 up to the Gram conditioning
    assert law.rho == pytest.approx(law.gamma, rel=1e-3)
    # weight functions: eigenvalues of (A + B)^-1 B stay in [0, 1), its largest singular value need not
    law2 = AlphaBasisILC(W_e=lambda a: 1.0 + 0.9 * np.sin(a), W_u=0.0, W_du=1e-17)
    assert 0.0 < law2.rho < 1.0
    assert law2.gamma > 1.0  # eq. 3.33 fails here although the iteration converges (Theorem 3.4 needs scalars)


def test_state_contract_is_arrays_and_floats():
    law = AlphaBasisILC()
    task = make_task(5.0, "clamping", n_steps=2)
    state = law.start(task)
    nxt = make_task(7.0, "clamping", n_steps=2)
    state = law.update(state, task, record(-1e-8 * np.sin(task.extras["alpha"])), nxt)
    for k, v in state.items():
        assert isinstance(v, (float, np.ndarray)), k
    assert state["u_ff"].shape == nxt.extras["alpha"].shape == state["s_comp1"].shape
    assert state["rank_min"] == 30.0
    assert law.extra_metrics(state)["rank_ok"] == 1.0
    assert set(law.channel_feedforward(state)) == {"shear1", "shear2"}
    assert AlphaBasisILC(enhancement=False).channel_feedforward(state) == {}


# --- waveform enhancement (section 5.1.1) --------------------------------------------------------

def test_split_compensation_eq_5_1():
    u = lambda a: 20.0 * np.sin(1.3 * a) + 3.0 * a          # u(2 pi) != u(0)
    a = np.linspace(0, TWO_PI, 20001)
    s1, s2 = split_compensation(u, a)
    assert np.isclose(s1[0], s1[-1]) and np.isclose(s2[0], s2[-1])
    du, d1, d2 = (np.gradient(x, a) for x in (u(a), s1, s2))
    take_over = (np.mod(a, np.pi) < np.pi / 3 - 0.01) | (np.mod(a, np.pi) > 2 * np.pi / 3 + 0.01)
    assert np.allclose(d1[take_over], du[take_over]) and np.allclose(d2[take_over], du[take_over])
    g1 = (a > np.pi / 3 + 0.01) & (a < 2 * np.pi / 3 - 0.01)
    assert np.allclose(d1[g1], du[g1]) and not np.allclose(d2[g1], du[g1])


def test_wrap_alpha_equals_mod_and_keeps_angles_already_within_a_step():
    from ilcrun.controllers.waveform_enhancement import wrap_alpha

    inside = np.linspace(0.0, TWO_PI, 1001)[:-1]
    assert wrap_alpha(inside) is inside and np.array_equal(wrap_alpha(inside), np.mod(inside, TWO_PI))
    for a in (np.linspace(0.0, TWO_PI, 1001), np.linspace(-7.0, 20.0, 999), np.array([TWO_PI]), np.array([])):
        assert np.array_equal(wrap_alpha(a), np.mod(a, TWO_PI))


def test_window_error_is_zero_at_each_step_start():
    _, a, _ = alpha_trajectory(3.0, 10_000.0, 4)
    e = 1e-7 * a + 1e-8 * np.sin(3 * a)
    wins = window_error(e, a)
    assert len(wins) == 4
    for rel, ew in wins:
        assert abs(ew[0]) < 2.5e-10  # first sample lies within one sample spacing of the start
        assert np.allclose(ew, 1e-7 * rel + 1e-8 * np.sin(3 * rel) - 0.0, atol=1e-10)



# --- section 3.5.1: the fit does not depend on the number of samples ------------------------------

def test_fit_from_1000_and_50_samples_agree_section_3_5_1():
    st = PiezoStepper()
    _, alpha, drive_hz = alpha_trajectory(1.0, 10_000.0, 1)
    y = st.simulate(experiment_voltages(alpha, "clamping"), alpha, drive_hz, np.random.default_rng(5))
    (a, e), = tracking_error(y, alpha, 0.0)
    b = RBFBasis("inverse_quadratic", 30, 1.0)
    i1000 = np.linspace(0, a.size - 1, 1000).astype(int)
    i50 = np.linspace(0, a.size - 1, 50).astype(int)
    th1, _, _ = fit_error(b, a[i1000], e[i1000])
    th2, _, _ = fit_error(b, a[i50], e[i50])
    diff = b(a[i1000]) @ (th1 - th2)
    assert np.sqrt(np.mean(diff**2)) < 0.01 * np.sqrt(np.mean(e**2))


def test_corrected_semi_normal_fit_matches_the_svd_to_rounding_on_30_rbfs():
    from ilcrun.controllers.alpha_basis import csne_fit, step_factors

    b = RBFBasis("inverse_quadratic", 30, 1.0)
    rng = np.random.default_rng(4)
    for n in (1428, 3333, 10000):
        a = np.sort(rng.uniform(0, TWO_PI, n))
        e = 1e-7 * (np.sign(np.sin(a)) + 0.2 * np.cos(9 * a)) + rng.normal(0, 1e-9, n)
        P = b(a)
        u, s, vt = np.linalg.svd(P, full_matrices=False)
        ref = vt.T @ ((u.T @ e) / s)
        G_inv = step_factors(P)
        th, r = csne_fit(P, e, G_inv)
        assert np.max(np.abs(th - ref)) <= 1e-9 * np.max(np.abs(ref))
        assert np.array_equal(r, e - P @ th)
        theta, rank, rr = fit_error(b, a, e)
        assert rank == 30 and np.array_equal(theta, th) and rr == pytest.approx(np.sqrt(np.mean(r**2)), rel=1e-12)


def test_step_factors_refuse_an_ill_conditioned_matrix():
    from ilcrun.controllers.alpha_basis import step_factors

    b = RBFBasis("inverse_quadratic", 30, 1.0)
    _, alpha, _ = alpha_trajectory(9.0, 10_000.0, 2)
    rel = step_windows(alpha)[0][1]
    P = b(rel)
    sv = np.linalg.svd(P, compute_uv=False)
    cond = sv[0] / sv[-1]
    assert step_factors(P, max_condition=2 * cond) is not None
    assert step_factors(P, max_condition=0.5 * cond) is None
    assert step_factors(np.zeros((100, 30))) is None        # Cholesky fails


def test_same_angle_groups_collect_the_steps_sampled_at_the_same_angles():
    from ilcrun.controllers.alpha_basis import SAME_ANGLE_RAD, same_angle_groups

    _, a, _ = alpha_trajectory(7.0, 10_000.0, 70)       # 1428.57 samples per step: 7 patterns
    rels = [rel for _, rel, _ in step_windows(a)]
    groups = same_angle_groups(rels)
    assert sorted(k for g in groups for k in g) == list(range(70))
    assert 7 <= len(groups) <= 12
    for g in groups:
        for k in g[1:]:
            assert rels[k].size == rels[g[0]].size
            assert np.max(np.abs(rels[k] - rels[g[0]])) <= SAME_ANGLE_RAD
    # a step whose angles differ by more than the tolerance is a group of its own
    moved = list(rels)
    moved[14] = rels[14] + 10 * SAME_ANGLE_RAD
    assert [14] in same_angle_groups(moved) and len(same_angle_groups(moved)) == len(groups) + 1
    # a frequency that changes all the time samples every step differently; one that changes
    # in pieces (Table 5.1) groups the steps within a piece
    _, a, _ = alpha_trajectory(lambda t: 3.0 + t, 10_000.0, 10)
    rels = [rel for _, rel, _ in step_windows(a)]
    assert len(same_angle_groups(rels)) == len(rels)
    _, a, _ = alpha_trajectory(TABLE_5_1[1], 10_000.0, 10)
    rels = [rel for _, rel, _ in step_windows(a)]
    assert 1 < len(same_angle_groups(rels)) < len(rels)


def test_grouped_update_is_the_mean_of_the_step_fits():
    """Algorithm 5.2 step by step (fit_error on every step, then the mean) against the law,
    which fits steps sampled at the same angles on one basis matrix."""
    b = RBFBasis("inverse_quadratic", 30, 1.0)
    rng = np.random.default_rng(4)
    for profile, n_steps in ((7.0, 14), (1.0, 3), (-3.0, 6), (TABLE_5_1[1], 6)):
        task = make_task(profile, "walking", n_steps=n_steps)
        a = task.extras["alpha"]
        y = C_R_M_PER_RAD * a - 2e-8 * np.sin(3 * relative_alpha(a)) + rng.normal(0, 1e-9, a.size)
        law = AlphaBasisILC(b)
        state = law.update(law.start(task), task, record(y), task)
        fits, resid = [], []
        for rel, e_win in window_error(C_R_M_PER_RAD * a - y, a):
            th, _, rr = fit_error(b, rel, e_win - e_win.mean())
            fits.append(th)
            resid.append(rr)
        ref = np.mean(fits, axis=0)
        assert np.max(np.abs(state["theta_e"] - ref)) <= 1e-8 * np.max(np.abs(ref))
        assert state["fit_residual_rms"] == pytest.approx(np.sqrt(np.mean(np.square(resid))), rel=1e-6)
        u = law.u_of_alpha(state["theta_u"])(relative_alpha(a))
        assert np.max(np.abs(state["u_ff"] - u)) <= 1e-8 * np.max(np.abs(u))


def test_trend_line_deviation_is_the_least_squares_line_of_each_step():
    from ilcrun.controllers.waveform_enhancement import trend_line_deviation

    rng = np.random.default_rng(5)
    for profile, n_steps in ((1.0, 2), (7.0, 12), (TABLE_5_1[1], 9), (-3.0, 5)):
        _, a, _ = alpha_trajectory(profile, 10_000.0, n_steps)
        y = 3e-7 * a + 1e-8 * np.sin(5 * a) + rng.normal(0.0, 1e-9, a.size) + 1e-3
        got = trend_line_deviation(y, a)
        ref = []
        for sl, rel, _ in step_windows(a):
            A = np.column_stack((np.ones(rel.size), rel))
            coef, *_ = np.linalg.lstsq(A, y[sl], rcond=None)
            ref.append((rel, y[sl] - A @ coef))
        assert len(got) == len(ref)
        for (a1, d1), (a2, d2) in zip(got, ref):
            assert np.array_equal(a1, a2)
            assert np.max(np.abs(d1 - d2)) <= 1e-9 * np.sqrt(np.mean(d2**2))
    assert trend_line_deviation(np.zeros(1), np.zeros(1)) == []


def test_trend_line_rms_is_the_rms_of_the_deviation():
    from ilcrun.controllers.waveform_enhancement import trend_line_deviation, trend_line_rms, windows_rms

    rng = np.random.default_rng(6)
    for profile, n_steps in ((7.0, 12), (TABLE_5_1[1], 9), (-3.0, 5)):
        _, a, _ = alpha_trajectory(profile, 10_000.0, n_steps)
        y = np.round(3e2 * a + 5.0 * np.sin(5 * a) + rng.normal(0.0, 1.0, a.size))    # counts
        ref = windows_rms(trend_line_deviation(y, a))
        assert trend_line_rms(y, a) == pytest.approx(ref, rel=1e-12)
        wins = step_windows(a)[1:-1:2]          # steps that are not one after the other
        assert trend_line_rms(y, a, wins) == pytest.approx(windows_rms(trend_line_deviation(y, a, wins)), rel=1e-12)
    with pytest.raises(ValueError, match="no complete step"):
        trend_line_rms(np.zeros(1), np.zeros(1))
