"""ilcrun.filters.dsp gives scipy.signal's numbers (without importing it at run time)."""

import numpy as np
import pytest
from scipy import signal

from ilcrun.filters import dsp


@pytest.fixture
def rng():
    return np.random.default_rng(2017)


@pytest.mark.parametrize("b, a", [([0.1, 0.2, 0.3], [1.0, -0.5, 0.2]),            # same lengths
                                  ([0.5, 0.1], [2.0, -0.3, 0.1, 0.05]),             # a[0] != 1, a longer
                                  ([1.0, 2.0, 3.0, 4.0, 5.0], [1.5, 0.2]),          # b longer
                                  ([0.3, 0.1], [1.0]),                              # FIR
                                  ([0.7], [1.0, -0.9])])                            # one tap
def test_lfilter_is_scipys_bit_for_bit(rng, b, a):
    x = rng.standard_normal(3000)
    assert np.array_equal(dsp.lfilter(b, a, x), signal.lfilter(b, a, x))


@pytest.mark.parametrize("b, a", [([0.1, 0.2, 0.3], [1.0, -0.5, 0.2]), ([0.5, 0.1], [2.0, -0.3, 0.1, 0.05]),
                                  ([0.3, 0.1], [1.0]), ([0.7], [1.0])])
def test_lfilter_initial_delays_are_scipys_and_filter_block_by_block(rng, b, a):
    x = rng.standard_normal(3000)
    n = max(len(a), len(b)) - 1
    zi = rng.standard_normal(n)
    y, zf = dsp.lfilter(b, a, x, zi=zi)
    y_s, zf_s = signal.lfilter(b, a, x, zi=zi) if n else (signal.lfilter(b, a, x), np.zeros(0))
    np.testing.assert_allclose(y, y_s, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(zf, zf_s, rtol=1e-13, atol=1e-13)
    z = np.zeros(n)
    parts = []
    for k0 in range(0, 3000, 700):
        yk, z = dsp.lfilter(b, a, x[k0:k0 + 700], zi=z)
        parts.append(yk)
    assert np.array_equal(np.concatenate(parts), dsp.lfilter(b, a, x))
    with pytest.raises(ValueError, match="delays"):
        dsp.lfilter(b, a, x, zi=np.zeros(n + 1))


def test_lfilter_along_an_axis(rng):
    x = rng.standard_normal((400, 3))
    b, a = [0.2, 0.1], [1.0, -0.7, 0.1]
    assert np.array_equal(dsp.lfilter(b, a, x, axis=0), signal.lfilter(b, a, x, axis=0))
    assert np.array_equal(dsp.lfilter(b, a, x.T), signal.lfilter(b, a, x.T))


@pytest.mark.parametrize("order", range(1, 11))
def test_butter_sos_is_scipys_bit_for_bit(order):
    for fc in np.linspace(0.5, 1249.5, 60):
        assert np.array_equal(dsp.butter_sos(order, fc, 2500.0), signal.butter(order, fc, fs=2500.0, output="sos"))


def test_butter_sos_rejects_bad_cutoffs():
    for fc in (0.0, 1250.0, -3.0):
        with pytest.raises(ValueError, match="cutoff_hz"):
            dsp.butter_sos(4, fc, 2500.0)


def test_sosfilt_and_its_initial_state_are_scipys(rng):
    sos = signal.butter(5, 180.0, fs=2500.0, output="sos")
    x = rng.standard_normal(5000)
    assert np.array_equal(dsp.sosfilt(sos, x), signal.sosfilt(sos, x))
    zi = rng.standard_normal((sos.shape[0], 2))
    y1, z1 = dsp.sosfilt(sos, x, zi=zi)
    y2, z2 = signal.sosfilt(sos, x, zi=zi)
    assert np.array_equal(y1, y2) and np.array_equal(z1, z2)
    assert np.array_equal(dsp.sosfilt_zi(sos), signal.sosfilt_zi(sos))


@pytest.mark.parametrize("padlen", [None, 0, 10, 40])
def test_sosfiltfilt_is_scipys(rng, padlen):
    sos = signal.butter(4, 120.0, fs=2500.0, output="sos")
    x = rng.standard_normal(800).cumsum()
    assert np.array_equal(dsp.sosfiltfilt(sos, x, padlen=padlen), signal.sosfiltfilt(sos, x, padlen=padlen))
    with pytest.raises(ValueError, match="padlen"):
        dsp.sosfiltfilt(sos, x[:15])           # not longer than the default padlen, 15


@pytest.mark.parametrize("n", [1, 2, 125, 126])
def test_hilbert_is_scipys_to_rounding(rng, n):
    x = rng.standard_normal(n)
    np.testing.assert_allclose(dsp.hilbert(x), signal.hilbert(x), rtol=0, atol=1e-13)


def test_find_peaks_is_scipys(rng):
    """Random walks rounded to 0.1, so that flat peaks and equal heights occur."""
    for _ in range(40):
        x = np.round(rng.standard_normal(300).cumsum(), 1)
        for distance in (None, 1, 3, 7.5, 40):
            for prominence in (None, 0.0, 0.5, 2.0):
                got, props = dsp.find_peaks(x, distance=distance, prominence=prominence)
                want, wprops = signal.find_peaks(x, distance=distance, prominence=prominence)
                assert np.array_equal(got, want)
                if prominence is not None:
                    assert np.array_equal(props["prominences"], wprops["prominences"])
    assert dsp.find_peaks(np.array([0.0, 1.0, 1.0, 1.0, 0.0]))[0].tolist() == [2]     # a plateau by its middle


@pytest.mark.parametrize("mode", ["nearest", "reflect", "mirror"])
def test_gaussian_filter1d_is_scipy_ndimages_bit_for_bit(rng, mode):
    from scipy.ndimage import gaussian_filter1d

    for n in (60, 1000):
        for sigma in (0.3, 1.0, 2.5, 7.3):
            x = rng.standard_normal(n)
            assert np.array_equal(dsp.gaussian_filter1d(x, sigma, mode=mode), gaussian_filter1d(x, sigma, mode=mode))
    with pytest.raises(ValueError, match="mode"):
        dsp.gaussian_filter1d(np.ones(9), 1.0, mode="wrap")
