"""Q-filter conditions, Feng et al. 2017 eq. (5) (LTI Q) and eq. (27) (LTV Q)."""

import json
import tracemalloc

import numpy as np
import pytest

from ilcrun.design import (FENG2017_FEEDBACK, FENG2017_FS_HZ, FENG2017_PLANT, ltv_condition, qfilter_condition,
                           zero_phase_butter_response)
from ilcrun.design._tf import process_sensitivity, tf_response
from ilcrun.filters import zpetc

FS = FENG2017_FS_HZ


def _lifted(op, n):
    eye = np.eye(n)
    return np.column_stack([op(eye[:, k]) for k in range(n)])


def test_feng_models_are_what_the_paper_prints():
    # eq. (28): 5 poles inside the unit circle, eq. (29): integrator at z = 1
    assert np.all(np.abs(np.roots(FENG2017_PLANT[1])) < 1)
    assert np.sum(FENG2017_FEEDBACK[1]) == pytest.approx(0.0, abs=1e-12)
    # the closed loop is stable, so S P is a stable system
    assert np.all(np.abs(np.roots(process_sensitivity(FENG2017_PLANT, FENG2017_FEEDBACK)[1])) < 1)


def test_zero_phase_butter_response_is_squared_magnitude():
    f = np.array([0.0, 120.0, 600.0])
    q = zero_phase_butter_response(f, 120.0, FS, 4)
    assert q[0] == pytest.approx(1.0)
    assert q[1] == pytest.approx(0.5, rel=1e-6)  # -3 dB one way, -6 dB forward-backward
    assert q[2] < 1e-4


def test_feng_q_cutoffs():
    # C_1 (120 Hz) converges; raising the cutoff far enough breaks eq. (5)
    ok = qfilter_condition(FENG2017_PLANT, FENG2017_FEEDBACK, 4, 120.0, FS)
    assert ok.holds and ok.norm_inf == pytest.approx(0.577, abs=0.005)
    assert ok.fail_bands_hz == []
    bad = qfilter_condition(FENG2017_PLANT, FENG2017_FEEDBACK, 4, 300.0, FS)
    assert not bad.holds and bad.norm_inf > 1
    lo, hi = bad.fail_bands_hz[0]
    assert lo < bad.f_peak_hz < hi
    assert np.all(bad.value[(bad.f_hz >= lo) & (bad.f_hz <= hi)] >= 1)
    d = json.loads(json.dumps(bad.to_dict()))
    assert d["holds"] is False and len(d["f_hz"]) == 8192


def test_zpetc_learning_makes_lsp_one_at_low_frequency():
    r = qfilter_condition(FENG2017_PLANT, FENG2017_FEEDBACK, 4, 120.0, FS)
    low = r.f_hz < 5
    np.testing.assert_allclose(r.lsp[low], 1.0, atol=0.02)
    assert r.value[0] == pytest.approx(0.0, abs=1e-9)


def test_learning_as_tf_and_callable_agree():
    # L = z^-0 * 2 (a static gain) given two ways
    a = qfilter_condition(FENG2017_PLANT, None, 4, 100.0, FS, learning=([2.0], [1.0]), n_freq=512)
    b = qfilter_condition(FENG2017_PLANT, None, 4, 100.0, FS, learning=lambda f: 2.0 + 0 * f, n_freq=512)
    np.testing.assert_allclose(a.value, b.value)
    f = a.f_hz / FS
    want = zero_phase_butter_response(a.f_hz, 100.0, FS, 4) * np.abs(1 - 2 * tf_response(FENG2017_PLANT, f))
    np.testing.assert_allclose(a.value, want, rtol=1e-10)


def test_ltv_condition_matches_dense_svd_small():
    n = 240
    k = np.arange(n)
    prof = np.where((k % 120) < 20, 250.0, 100.0)
    res = ltv_condition(FENG2017_PLANT, FENG2017_FEEDBACK, prof, FS, n_iter=500, tol=1e-10, trim=20)
    # dense reference built from the same operators
    from ilcrun.design.qfilter import _Learning
    from ilcrun.filters import ltv_zero_phase_butter
    lrn = _Learning(FENG2017_PLANT, FENG2017_FEEDBACK, "zpetc", 0.05)
    e = np.eye(n) - _lifted(lrn.apply_lsp, n)
    q = _lifted(lambda x: ltv_zero_phase_butter(x, prof, FS), n)
    m = (q @ e)[20:-20, 20:-20]
    assert res.sigma_max == pytest.approx(np.linalg.svd(m, compute_uv=False)[0], rel=1e-4)
    # adjoint used by the iteration is the transpose
    assert np.allclose(_lifted(lrn.apply_lsp_adjoint, n), _lifted(lrn.apply_lsp, n).T, rtol=1e-9, atol=1e-6)


def test_ltv_constant_profile_approaches_lti_norm():
    n = 3000
    lti = qfilter_condition(FENG2017_PLANT, FENG2017_FEEDBACK, 4, 120.0, FS).norm_inf
    res = ltv_condition(FENG2017_PLANT, FENG2017_FEEDBACK, np.full(n, 120.0), FS, trim=100)
    assert res.converged and res.holds
    assert 0.9 * lti < res.sigma_max <= lti + 1e-3
    hist = np.array(res.history)
    assert np.all(np.diff(hist) >= -1e-12)  # power-iteration estimates only increase


def test_ltv_whole_record_boundary_effect():
    # eq. (27) over the whole record: the first samples dominate (see ltv_condition notes)
    res = ltv_condition(FENG2017_PLANT, FENG2017_FEEDBACK, np.full(1000, 120.0), FS)
    assert not res.holds and res.sigma_max > 100


def test_ltv_condition_large_record_no_dense_matrix():
    n = 100_000
    k = np.arange(n)
    prof = np.where((k % 125) < 20, 250.0, 100.0)
    tracemalloc.start()
    res = ltv_condition(FENG2017_PLANT, FENG2017_FEEDBACK, prof, FS, n_iter=3, trim=100)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert res.iterations == 3 and res.n_samples == n and res.n_cutoffs == 2
    assert 0 < res.sigma_max < 1
    assert peak < 100e6  # N x N would be 80 GB


def test_ltv_rejects_frequency_only_learning():
    with pytest.raises(ValueError, match="time domain"):
        ltv_condition(FENG2017_PLANT, None, np.full(100, 100.0), FS, learning=lambda f: 1 + 0 * f, n_iter=2)


def test_zpetc_of_sp_with_integrator_does_not_exist():
    # why learning="zpetc" inverts P and adds C_fb instead (module docstring)
    with pytest.raises(ValueError, match="z = 1"):
        zpetc(*process_sensitivity(FENG2017_PLANT, FENG2017_FEEDBACK))


def test_bad_q_inputs():
    with pytest.raises(ValueError):
        qfilter_condition(FENG2017_PLANT, None, 4, 2000.0, FS)
    with pytest.raises(ValueError):
        qfilter_condition(FENG2017_PLANT, None, 4, 100.0, FS, learning="pinv")


def test_plots_write_pngs(tmp_path):
    from ilcrun.design import LEE2008_PLANT, bsn_design
    from ilcrun.design import plots

    d = bsn_design(LEE2008_PLANT, -5, -5, [3, 4], a_grid=np.linspace(0, 1, 11), n_plot=201)
    c = qfilter_condition(FENG2017_PLANT, FENG2017_FEEDBACK, 4, 300.0, FS, n_freq=512)
    paths = [tmp_path / f"{name}.png" for name in ("rho", "fb", "h", "fc", "q")]
    plots.plot_convergence_rate(d, 4, paths[0])
    plots.plot_convergence_bandwidth(d, paths[1])
    plots.plot_bsn_response(d, 4, paths[2])
    plots.plot_cutoff(d, paths[3], 0.08, 0.15)
    plots.plot_qfilter_condition(c, paths[4])
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_design_import_does_not_import_matplotlib():
    import subprocess
    import sys

    code = "import sys, ilcrun.design, ilcrun.design.plots; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
