import numpy as np
import pytest

from ilcrun.filters import bsn_filter, bsn_frequency_response, bsn_network, zero_phase_butter


@pytest.mark.parametrize("b", [1, 2, 3, 4, 6])
def test_network_and_filter_forms_agree(b):
    x = np.random.default_rng(b).standard_normal(517)
    np.testing.assert_allclose(bsn_filter(x, b), bsn_network(x, b), rtol=0, atol=1e-12)


def test_unity_dc_gain_in_the_interior():
    y = bsn_filter(np.ones(100), 4)
    np.testing.assert_allclose(y[8:-8], 1.0, atol=1e-12)


@pytest.mark.parametrize("b", [3, 4, 5])
@pytest.mark.parametrize("f", [0.02, 0.08, 0.2])
def test_time_domain_filter_has_the_eq19_response(b, f):
    """At a sample n with fraction a, filtering e^{j2 pi f n} gives H(a, f) e^{j2 pi f n} (eq. 18 vs 19)."""
    n = np.arange(400)
    xc, xs = np.cos(2 * np.pi * f * n), np.sin(2 * np.pi * f * n)
    yc, ys = bsn_filter(xc, b), bsn_filter(xs, b)
    for k in range(100, 100 + b):
        a = k / b - k // b
        h = bsn_frequency_response(b, a, f)
        expect = h * np.exp(2j * np.pi * f * k)
        assert abs((yc[k] + 1j * ys[k]) - expect) < 1e-9


def test_frequency_response_dc_and_broadcast():
    a = np.linspace(0, 1, 5)[:, None]
    f = np.linspace(0, 0.5, 11)[None, :]
    h = bsn_frequency_response(4, a, f)
    assert h.shape == (5, 11)
    np.testing.assert_allclose(h[:, 0], 1.0)
    # non-zero phase in general, zero phase at a = 0
    assert np.allclose(h[0].imag, 0) and not np.allclose(h[1].imag, 0)


def test_bad_half_width():
    with pytest.raises(ValueError, match="half_width"):
        bsn_filter(np.ones(10), 0)


def test_zero_phase_butter_passes_low_and_stops_high():
    fs = 1000.0
    t = np.arange(2000) / fs
    lo, hi = np.sin(2 * np.pi * 5 * t), np.sin(2 * np.pi * 300 * t)
    y = zero_phase_butter(lo + hi, 50.0, fs, 4)
    core = slice(200, -200)
    assert np.max(np.abs(y[core] - lo[core])) < 1e-3
    # zero phase: the peak of the low tone is not shifted
    assert np.argmax(y[250:450]) == np.argmax(lo[250:450])
    with pytest.raises(ValueError):
        zero_phase_butter(lo, 600.0, fs)


@pytest.mark.parametrize("f_hz", [10.0, 30.0, 50.0, 70.0, 100.0])
def test_zero_phase_butter_gain_is_the_squared_butterworth_magnitude(f_hz):
    """Forward-backward: ``|H(f)|^2 = 1 / (1 + (tan(pi f / fs) / tan(pi f_c / fs))^(2 N))`` (digital
    Butterworth by the bilinear transform), 1/2 at the cutoff."""
    fs, fc, order = 1000.0, 50.0, 4
    t = np.arange(20000) / fs
    y = zero_phase_butter(np.sin(2 * np.pi * f_hz * t), fc, fs, order)
    amplitude = np.sqrt(2 * np.mean(y[2000:-2000] ** 2))          # whole periods
    h2 = 1 / (1 + (np.tan(np.pi * f_hz / fs) / np.tan(np.pi * fc / fs)) ** (2 * order))
    assert amplitude == pytest.approx(h2, rel=1e-9)


@pytest.mark.parametrize("n", [2, 5, 15, 16, 200])
def test_zero_phase_butter_keeps_a_constant_to_the_ends_of_any_record(n):
    """Odd extension and each pass started in the steady state of its first sample: a constant
    record comes out unchanged, also records shorter than the usual extension (15 samples)."""
    y = zero_phase_butter(np.full(n, 3.0), 50.0, 1000.0)
    np.testing.assert_allclose(y, 3.0, rtol=0, atol=1e-12)
