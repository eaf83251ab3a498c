"""Lee et al. 2008 design numbers (sections 7.1.2, 7.1.4; Figs. 7 and 11), L = K = -5 on Lee's G_p.

Where a printed value disagrees with what eq. (19), (32) and (34) give, the test
asserts our value and says why; see "Agreement with the paper" in ilcrun/design/bsn.py.
"""

import json

import numpy as np
import pytest

from ilcrun.design import (LEE2008_PLANT, bsn_cutoff, bsn_design, convergence_bandwidth,
                           convergence_rate, select_half_width)
from ilcrun.filters.bsn import bsn_frequency_response

TOL = 0.005
GAINS = dict(learning_gain=-5.0, feedback_gain=-5.0)


@pytest.fixture(scope="module")
def design():
    return bsn_design(LEE2008_PLANT, -5.0, -5.0, [3, 4, 5, 6])


def test_rate_formula_scilc_and_cite():
    # eq. (32) and its CITE counterpart, evaluated by hand at one point
    f, a, b = 0.07, 0.3, 4
    z = np.exp(2j * np.pi * f)
    gp = (-0.0823 / z - 0.0068 / z**2 + 0.0564 / z**3) / (1 - 0.873 / z)
    h = bsn_frequency_response(b, a, f)
    want_scilc = abs(1 - (-5 * z * h + 5) * gp) / abs(1 - 5 * gp)
    want_cite = abs(1 - (-5 * z * h) * gp) / abs(1 - 5 * gp)
    assert convergence_rate(LEE2008_PLANT, f, half_width=b, a_frac=a, **GAINS) == pytest.approx(want_scilc)
    assert convergence_rate(LEE2008_PLANT, f, half_width=b, a_frac=a, law="cite", **GAINS) == pytest.approx(want_cite)
    assert want_scilc != pytest.approx(want_cite)


def test_rate_broadcasts_over_a_and_f():
    f = np.linspace(0, 0.5, 7)
    a = np.array([0.0, 0.5])
    rho = convergence_rate(LEE2008_PLANT, f[None, :], half_width=4, a_frac=a[:, None], **GAINS)
    assert rho.shape == (2, 7)
    # H(a, 0) = 1, so rho(a, 0) = 1/|1 + K G_p(1)| for SCILC, independent of a
    gp0 = (-0.0823 - 0.0068 + 0.0564) / (1 - 0.873)
    assert rho[:, 0] == pytest.approx(1 / abs(1 - 5 * gp0))


def test_fb_section_712_b4():
    fb = convergence_bandwidth(LEE2008_PLANT, half_width=4, a_frac=[0, 0.25, 0.5, 0.75], **GAINS)
    # paper: 0.249, 0.196, 0.124, 0.249. a = 0, 0.75: a touch of rho = 1 at the double zero
    # of H at f = 1/B = 0.25; a = 0.5: the zero of cos(pi f B) at 1/(2B) = 0.125.
    assert fb[0] == pytest.approx(0.25, abs=1e-6)
    assert fb[0] == pytest.approx(0.249, abs=TOL)
    assert fb[1] == pytest.approx(0.196, abs=TOL)
    assert fb[2] == pytest.approx(0.125, abs=1e-6)
    assert fb[2] == pytest.approx(0.124, abs=TOL)
    assert fb[3] == pytest.approx(0.249, abs=TOL)


def test_fb_is_where_rho_reaches_one_first():
    for a in (0.1, 0.25, 0.5, 0.9):
        fb = convergence_bandwidth(LEE2008_PLANT, half_width=4, a_frac=a, **GAINS)
        f = np.linspace(1e-4, fb, 4000)[:-1]
        rho = convergence_rate(LEE2008_PLANT, f, half_width=4, a_frac=a, **GAINS)
        assert np.all(rho < 1)
        assert convergence_rate(LEE2008_PLANT, fb, half_width=4, a_frac=a, **GAINS) == pytest.approx(1, abs=1e-7)


def test_fb_min_fig7(design):
    # printed 0.17, 0.12, 0.10, 0.08; min at a = 0.5 equals 1/(2B) exactly
    np.testing.assert_allclose(design.f_b_min, [0.17, 0.12, 0.10, 0.08], atol=TOL)
    np.testing.assert_allclose(design.f_b_min, [1 / 6, 1 / 8, 1 / 10, 1 / 12], atol=1e-6)
    assert np.all(design.a_grid[np.argmin(design.f_b, axis=1)] == 0.5)


def test_fc_fig11(design):
    # printed min/max: 0.10/0.18, 0.08/0.13, 0.06/0.10, 0.05/0.09
    np.testing.assert_allclose(design.f_c_max[:3], [0.18, 0.13, 0.10], atol=TOL)
    np.testing.assert_allclose(design.f_c_min[1:], [0.08, 0.06, 0.05], atol=TOL)
    # B = 3 min: we compute 0.1060 (printed 0.10 is truncated); B = 6 max 0.0850 (printed 0.09)
    assert design.f_c_min[0] == pytest.approx(0.1060, abs=5e-4)
    assert design.f_c_max[3] == pytest.approx(0.0850, abs=5e-4)
    # min at a = 0.5, max at a = 0 or 1 (section 7.1.4)
    assert np.all(design.a_grid[np.argmin(design.f_c, axis=1)] == 0.5)
    np.testing.assert_allclose(design.f_c[:, 0], design.f_c_max)
    np.testing.assert_allclose(design.f_c[:, -1], design.f_c_max)


def test_fc_section_714_b4():
    fc = bsn_cutoff(4, [0, 0.25, 0.5, 0.75], -8.0)
    # printed 0.11, 0.078, 0.069, 0.078. With the stated -8 dB we get 0.1295, 0.0913,
    # 0.0789, 0.0913, which agree with the paper's Fig. 11 summary (0.13 max, 0.08 min),
    # not with these four printed values.
    np.testing.assert_allclose(fc, [0.1295, 0.0913, 0.0789, 0.0913], atol=5e-4)
    assert fc[0] == pytest.approx(0.13, abs=TOL)
    assert fc[2] == pytest.approx(0.08, abs=TOL)
    assert 20 * np.log10(abs(bsn_frequency_response(4, 0.5, fc[2]))) == pytest.approx(-8.0, abs=1e-6)


def test_section_714_values_match_minus_6_db():
    # The printed 0.11, 0.078, 0.069, 0.078 are what a -6 dB level gives.
    np.testing.assert_allclose(bsn_cutoff(4, [0, 0.25, 0.5, 0.75], -6.0), [0.11, 0.078, 0.069, 0.078], atol=TOL)


def test_condition_35_holds_for_all_b(design):
    assert design.condition_35.all()


def test_select_half_width_picks_4(design):
    b, lines = select_half_width(design, 0.08, 0.15)
    assert b == 4
    assert len(lines) == 5
    assert lines[0].startswith("B = 3: rejected") and "0.1763" in lines[0]
    assert "admissible" in lines[1] and "not chosen" not in lines[1]
    assert "not chosen" in lines[2] and "not chosen" in lines[3]
    assert "chosen B = 4" in lines[-1]


def test_select_half_width_other_bands(design):
    # a wider disturbance gap admits B = 3, which then passes more signal
    b, lines = select_half_width(design, 0.08, 0.2)
    assert b == 3 and "whole signal band" in lines[-1]
    # a disturbance band starting below every max f_c leaves nothing
    b, lines = select_half_width(design, 0.04, 0.07)
    assert b is None and "none chosen" in lines[-1]


def test_cite_rates_differ_and_design_serialises(design):
    cite = bsn_design(LEE2008_PLANT, -5.0, -5.0, [4], law="cite", n_plot=11)
    assert not np.allclose(cite.f_b[0], design.f_b[design.index(4)])
    d = json.loads(json.dumps(design.to_dict()))
    assert d["half_widths"] == [3, 4, 5, 6]
    assert len(d["f_b_cps"]) == 4 and len(d["f_b_cps"][0]) == 101
    assert np.shape(d["rho_plot"]) == (4, 4, 501)


def test_fb_zero_when_no_band_of_convergence():
    # K = 0, L = +5 on a negative-gain plant: rho(0) = 1 - 5 G_p(1) > 1
    assert convergence_bandwidth(LEE2008_PLANT, 5.0, 0.0, 4, 0.5) == 0.0


def test_fb_nyquist_when_no_root():
    # G_p = z^-1, B = 1, a = 0 (H = 1), K = 0: rho = |1 - L| = 0.9 at every f
    plant = ([0.0, 1.0], [1.0])
    assert convergence_bandwidth(plant, 0.1, 0.0, 1, 0.0) == 0.5


def test_bad_inputs():
    with pytest.raises(ValueError):
        convergence_rate(LEE2008_PLANT, 0.1, -5, -5, 4, 0.5, law="pid")
    with pytest.raises(ValueError):
        bsn_cutoff(4, 0.5, threshold_db=3.0)
    with pytest.raises(ValueError):
        convergence_rate(([1.0], [0.0]), 0.1, -5, -5, 4, 0.5)
