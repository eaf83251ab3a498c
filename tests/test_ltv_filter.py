"""LTV zero-phase Butterworth (Feng 2017 section III.B)."""

import tracemalloc

import numpy as np
import pytest

from ilcrun.filters import ltv_zero_phase_butter, ltv_zero_phase_butter_adjoint, zero_phase_butter
from ilcrun.filters.ltv import _fb, _prepare, _sos, default_window

FS = 2500.0


def _profile(n):
    k = np.arange(n)
    return np.where((k % 250) < 20, 250.0, 100.0)  # eq. (20): W = 20, omega_h = 250, omega_l = 100


def moving_window(x, prof, fs, window=None, order=4, resolution_hz=1.0):
    """Feng's scheme literally: per sample, filtfilt of the zero-padded window around it, its centre."""
    _, window, levels, inverse = _prepare(x.size, prof, fs, order, window, resolution_hz)
    half = window // 2
    sos = [_sos(c, fs, order) for c in levels]
    xp = np.concatenate([np.zeros(half), x, np.zeros(half)])
    return np.array([_fb(sos[inverse[k]], xp[k:k + window])[half] for k in range(x.size)])


def test_constant_profile_equals_zero_phase_butter_inside():
    x = np.random.default_rng(0).standard_normal(4000)
    w = default_window(100.0, FS)
    y = ltv_zero_phase_butter(x, 100.0, FS)
    ref = zero_phase_butter(x, 100.0, FS)
    h = w // 2
    np.testing.assert_allclose(y[h:-h], ref[h:-h], atol=1e-9)
    assert np.max(np.abs(y[:5] - ref[:5])) > 1e-6  # the ends differ (zero padding vs odd extension)


def test_grouped_equals_moving_window():
    n = 1200
    x = np.random.default_rng(1).standard_normal(n)
    prof = _profile(n)
    fast = ltv_zero_phase_butter(x, prof, FS)
    slow = moving_window(x, prof, FS)
    np.testing.assert_allclose(fast, slow, atol=1e-8)
    # and it is time-varying: differs from either LTI filter where the cutoff is high
    lo = ltv_zero_phase_butter(x, 100.0, FS)
    assert np.max(np.abs(fast - lo)[prof == 250]) > 0.1
    np.testing.assert_allclose(fast[prof == 100][300:400], lo[prof == 100][300:400], atol=0.05)


def test_short_window_is_an_approximation():
    n = 800
    x = np.random.default_rng(2).standard_normal(n)
    prof = _profile(n)
    exact = ltv_zero_phase_butter(x, prof, FS)
    short = moving_window(x, prof, FS, window=21)
    assert np.max(np.abs(short - exact)) > 1e-3


def test_quantisation_groups_cutoffs():
    n = 600
    x = np.random.default_rng(3).standard_normal(n)
    prof = 150.0 + 0.2 * np.sin(np.arange(n) / 30)  # rounds to 150 Hz everywhere
    np.testing.assert_allclose(ltv_zero_phase_butter(x, prof, FS), ltv_zero_phase_butter(x, 150.0, FS))
    assert not np.allclose(ltv_zero_phase_butter(x, prof, FS, resolution_hz=0.01),
                           ltv_zero_phase_butter(x, 150.0, FS), atol=1e-6)


def test_adjoint():
    n = 700
    rng = np.random.default_rng(4)
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    prof = _profile(n)
    lhs = ltv_zero_phase_butter(a, prof, FS) @ b
    rhs = a @ ltv_zero_phase_butter_adjoint(b, prof, FS)
    assert lhs == pytest.approx(rhs, rel=1e-10)


def test_large_record_no_dense_matrix():
    n = 100_000
    x = np.random.default_rng(5).standard_normal(n)
    prof = _profile(n)
    tracemalloc.start()
    y = ltv_zero_phase_butter(x, prof, FS)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert y.shape == (n,)
    assert peak < 50e6  # an N x N float64 matrix would be 80 GB; we stay at a few N-vectors
    with pytest.raises(ValueError):
        ltv_zero_phase_butter(x[:10], 2000.0, FS)
