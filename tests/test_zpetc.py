"""ZPETC (Tomizuka 1987): zero phase and unity DC gain with the plant, time-domain inversion."""

import numpy as np
import pytest
from scipy import signal

from ilcrun.design import FENG2017_PLANT, LEE2008_PLANT
from ilcrun.filters import zpetc

# minimum phase: a delay, a stable pole, zeros at 0.5 and -0.3
MP = (np.array([0.0, 1.0, -0.2, -0.15]), np.array([1.0, -0.9]))
# non-minimum phase: zero at z = -1.5 (and one at 0.4)
NMP = (np.array([0.0, 0.0, 1.0, 1.1, -0.6]), np.array([1.0, -1.2, 0.5]))


def _smooth(n=3000, seed=1):
    rng = np.random.default_rng(seed)
    return signal.sosfiltfilt(signal.butter(4, 0.01, output="sos"), rng.standard_normal(n)) * 30


@pytest.mark.parametrize("plant", [MP, NMP, LEE2008_PLANT, FENG2017_PLANT], ids=["mp", "nmp", "lee", "feng"])
def test_zero_phase_unity_dc(plant):
    z = zpetc(*plant)
    f = np.linspace(0, 0.5, 801)
    fp = z.frequency_response(f) * signal.freqz(*plant, worN=2 * np.pi * f)[1]
    np.testing.assert_allclose(fp.imag, 0, atol=1e-8 * np.max(np.abs(fp)))
    assert np.all(fp.real >= -1e-9)
    assert fp[0].real == pytest.approx(1.0, abs=1e-9)
    low = f < 0.01
    np.testing.assert_allclose(fp.real[low], 1.0, atol=0.05)


def test_grouping_of_zeros():
    assert zpetc(*MP).zeros_unacc.size == 0
    z = zpetc(*NMP)
    np.testing.assert_allclose(np.sort(np.abs(z.zeros_unacc)), [1.5])
    assert z.delay == 2 and z.preview == 3
    # Feng's P(z), eq. 28: zeros at |z| = 1.84 and 0.98 (too close to the circle) are unacceptable
    np.testing.assert_allclose(np.sort(np.abs(zpetc(*FENG2017_PLANT).zeros_unacc)), [0.9796, 0.9796, 1.8425, 1.8425],
                               atol=1e-4)


def test_minimum_phase_exact_inverse_in_time():
    u = np.random.default_rng(0).standard_normal(500)
    y = signal.lfilter(*MP, u)
    z = zpetc(*MP)
    np.testing.assert_allclose(z.apply(y)[: -z.preview], u[: -z.preview], atol=1e-9)


def test_nonminimum_phase_recovers_smooth_input():
    u = _smooth()
    y = signal.lfilter(*NMP, u)
    z = zpetc(*NMP)
    uh = z.apply(y)
    inner = slice(50, -50)
    err = np.max(np.abs(uh[inner] - u[inner]))
    assert err < 0.02 * np.max(np.abs(u))
    # a plain causal inverse of the same plant blows up (pole at z = -1.5)
    naive = signal.lfilter(NMP[1], NMP[0][2:], y[2:])
    assert np.max(np.abs(naive)) > 1e6


def test_apply_matches_frequency_response_and_adjoint():
    z = zpetc(*NMP)
    n = 4096
    k = 50
    x = np.cos(2 * np.pi * k / n * np.arange(n))
    y = z.apply(np.tile(x, 3))[n:2 * n]  # steady state, periodic
    want = np.real(z.frequency_response(k / n) * np.exp(2j * np.pi * k / n * np.arange(n)))
    np.testing.assert_allclose(y, want, atol=1e-8)
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal(300), rng.standard_normal(300)
    lhs, rhs = a @ z.apply_adjoint(b), z.apply(a) @ b
    assert lhs == pytest.approx(rhs, rel=1e-10)


def test_zero_at_one_rejected():
    with pytest.raises(ValueError, match="z = 1"):
        zpetc([1.0, -1.0], [1.0, -0.5])
    with pytest.raises(ValueError):
        zpetc([0.0, 0.0], [1.0])
