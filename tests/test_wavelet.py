"""DWT sub-bands, modulus maxima and high-frequency locations (Feng et al. 2017)."""

import numpy as np
import pytest

from ilcrun.analysis import (
    dwt_details,
    high_frequency_locations,
    modulus_maxima,
    modulus_maximum_curve,
    subband_ranges,
)
from ilcrun.filters.wavelet import coefficient_to_sample

FS = 2500.0
CENTRES = np.array([150, 333, 517, 702, 880])


def _error(seed, n=1024, sigma=3.0, f_burst=450.0):
    """Smooth low-frequency error, five short bursts in cD_2's band, small noise."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    e = np.sin(2 * np.pi * 5 * k / FS) + 0.3 * np.sin(2 * np.pi * 12 * k / FS)
    for c in CENTRES:
        e += 0.3 * np.exp(-0.5 * ((k - c) / sigma) ** 2) * np.sin(
            2 * np.pi * f_burst * (k - c) / FS + rng.uniform(0, 2 * np.pi))
    return e + 0.005 * rng.standard_normal(n)


def test_subband_ranges_follow_eq_17_18():
    r = subband_ranges(FS, 4)
    assert set(r) == {"cA4", "cD1", "cD2", "cD3", "cD4"}
    assert r["cA4"] == (0.0, FS / 32)  # eq. (17): [0, 2^-(p+1) fs]
    for q in range(1, 5):
        assert r[f"cD{q}"] == (FS / 2 ** (q + 1), FS / 2**q)  # eq. (18)
    # Feng Fig. 5: cD_2 at 2.5 kHz spans 312.5-625 Hz.
    assert r["cD2"] == (312.5, 625.0)
    # The bands tile [0, fs/2] without gaps.
    edges = sorted(r.values())
    assert edges[0][0] == 0 and edges[-1][1] == FS / 2
    assert all(a[1] == b[0] for a, b in zip(edges, edges[1:]))


def test_dwt_details_shapes_and_reconstruction():
    import pywt

    x = _error(0)
    details, ca, ranges = dwt_details(x, FS, wavelet="db4", level=4)
    assert list(details) == ["cD1", "cD2", "cD3", "cD4"]
    assert ranges == subband_ranges(FS, 4)
    for q in range(1, 5):
        assert abs(details[f"cD{q}"].size - x.size / 2**q) < 8
    rec = pywt.waverec([ca] + [details[f"cD{q}"] for q in range(4, 0, -1)], "db4")
    assert np.allclose(rec[: x.size], x)
    with pytest.raises(ValueError):
        dwt_details(x, FS, level=20)


def test_modulus_maxima_follow_eq_19():
    c = np.array([0.0, 2.0, 1.0, -3.0, -3.0, 0.5, 0.5, 0.5, 4.0, 1.0, 1.0])
    # index 1: 2 > 0, 2 > 1; 3 and 4: |-3| plateau, each >= both and > one;
    # 5-7: flat 0.5 plateau between 3 and 4, not >= the neighbours at 5 and 7;
    # 6: equal to both neighbours, not strictly greater than either: excluded;
    # 8: 4 > 0.5 and 4 > 1; 10 (endpoint) is never a maximum.
    assert modulus_maxima(c).tolist() == [1, 3, 4, 8]
    assert modulus_maxima(np.ones(10)).size == 0
    assert modulus_maxima(np.array([1.0, 2.0])).size == 0


def test_coefficient_mapping_accounts_for_downsampling_and_delay():
    # An impulse at n0: the energy centroid of |cD_q|^2 maps back to about n0.
    for wavelet in ("db1", "db4"):
        for q in (1, 2, 3):
            errs = []
            for n0 in range(200, 232):
                x = np.zeros(512)
                x[n0] = 1.0
                details, _, _ = dwt_details(x, FS, wavelet=wavelet, level=4)
                c2 = details[f"cD{q}"] ** 2
                pos = coefficient_to_sample(np.arange(c2.size), q, wavelet)
                errs.append(np.sum(pos * c2) / c2.sum() - n0)
            assert abs(np.mean(errs)) < 0.5 * 2**q
            assert np.max(np.abs(errs)) <= 2**q
    # Haar: cD_q[k] differences samples 2^q k .. 2^q (k+1) - 1.
    assert np.allclose(coefficient_to_sample([0, 1], 2, "db1"), [1.5, 5.5])


@pytest.mark.parametrize("wavelet", ["db1", "db4"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_high_frequency_locations_find_bursts(wavelet, seed):
    e = _error(seed)
    loc = high_frequency_locations(e, FS, level=2, count=5, wavelet=wavelet)
    assert loc.dtype.kind == "i"
    assert np.all(np.diff(loc) > 0)  # sorted in time
    assert loc.size == 5
    assert np.max(np.abs(loc - CENTRES)) <= 3


def test_band_selects_the_detail_level():
    e = _error(5)
    by_band = high_frequency_locations(e, FS, band=(350.0, 600.0))
    by_level = high_frequency_locations(e, FS, level=2)
    assert np.array_equal(by_band, by_level)
    _, _, q = modulus_maximum_curve(e, FS, band=(160.0, 300.0))
    assert q == 3


def test_modulus_maximum_curve_peaks_at_bursts_and_envelope_smooths():
    e = _error(6)
    n_s, raw, q = modulus_maximum_curve(e, FS, level=2, envelope=False)
    _, env, _ = modulus_maximum_curve(e, FS, level=2, envelope=True)
    assert q == 2 and raw.shape == env.shape == n_s.shape
    assert abs(raw.size - e.size / 4) < 2
    # Peaks of the curve sit on the bursts; away from them it is small.
    far = np.all(np.abs(n_s[:, None] - CENTRES[None, :]) > 30, axis=1)
    for c in CENTRES:
        near = np.abs(n_s - c) <= 8
        assert raw[near].max() > 5 * np.median(raw[far])
        assert env[near].max() > 2 * np.median(env[far])
    # mean + |hilbert(c - mean)| bounds the curve from above.
    assert np.all(env >= raw - 1e-12)
    # The Hilbert envelope is smoother (less total variation) than the raw curve.
    assert np.sum(np.abs(np.diff(env))) < np.sum(np.abs(np.diff(raw)))


def test_count_limits_and_sorts():
    e = _error(7)
    three = high_frequency_locations(e, FS, count=3)
    assert three.size == 3 and np.all(np.diff(three) > 0)
    five = high_frequency_locations(e, FS, count=5)
    assert set(three) <= set(five)
    with pytest.raises(ValueError):
        high_frequency_locations(e, FS, count=0)


@pytest.mark.parametrize("wavelet", ["db1", "db4"])
def test_prominence_rejects_ripple_peaks(wavelet):
    e = _error(8)
    # Asked for more peaks than there are bursts: only the five bursts stand out.
    loc = high_frequency_locations(e, FS, count=8, wavelet=wavelet)
    assert loc.size == 5
    assert np.max(np.abs(loc - CENTRES)) <= 3
    # Without the prominence rule, ripples on the flanks count as peaks.
    assert high_frequency_locations(e, FS, count=8, wavelet=wavelet, min_prominence=0).size == 8


@pytest.mark.parametrize("centre", [97, 251, 426])
def test_a_single_modulus_maximum_keeps_its_place(centre):
    # One short burst in cD_2's band gives |cD_2| one local maximum: the curve must peak
    # there, not be flat (a flat curve put the location at the first coefficient).
    k = np.arange(500)
    e = np.exp(-0.5 * ((k - centre) / 6.0) ** 2) * np.sin(2 * np.pi * 350.0 * k / FS)
    c = np.abs(dwt_details(e, FS, level=4)[0]["cD2"])
    assert modulus_maxima(c).size == 1
    _, curve, _ = modulus_maximum_curve(e, FS, level=2)
    assert np.ptp(curve) > 0
    assert abs(int(high_frequency_locations(e, FS, count=1)[0]) - centre) <= 8   # a coefficient is 4 samples


def _bursts(amplitudes, n=1024, seed=0):
    """Bursts in cD_2's band (450 Hz) at CENTRES with the given amplitudes, small noise."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    e = 0.005 * rng.standard_normal(n)
    for c, a in zip(CENTRES, amplitudes):
        e += a * np.exp(-0.5 * ((k - c) / 3.0) ** 2) * np.sin(2 * np.pi * 450.0 * (k - c) / FS)
    return e


def test_envelope_peaks_are_the_bursts_highest_first():
    from ilcrun.analysis.hf_peaks import envelope_peaks

    e = _bursts([0.3, 1.0, 0.5, 0.9, 0.2])
    assert np.max(np.abs(envelope_peaks(e, FS) - CENTRES)) <= 2
    two = envelope_peaks(e, FS, count=2)
    assert np.max(np.abs(two - CENTRES[[1, 3]])) <= 2          # the two highest, in time order
    # every peak at least 0.45 of the highest: the bursts of 0.5, 0.9 and 1.0
    some = envelope_peaks(e, FS, count=None, rel_height=0.45)
    assert np.max(np.abs(some - CENTRES[[1, 2, 3]])) <= 2
    assert envelope_peaks(e, FS, count=1, rel_height=0.45).size == 1
    assert envelope_peaks(e, FS, count=None, rel_height=0.1).size >= 5


def test_envelope_peaks_ignore_bursts_outside_the_band():
    from ilcrun.analysis.hf_peaks import envelope_peaks

    k = np.arange(1024)
    e = _bursts([1.0] * 5) + 3.0 * np.exp(-0.5 * ((k - 600) / 20.0) ** 2) * np.sin(2 * np.pi * 40 * k / FS)
    assert np.max(np.abs(envelope_peaks(e, FS) - CENTRES)) <= 2


def test_match_offsets_to_the_nearest_reference():
    from ilcrun.analysis.hf_peaks import match_offsets

    np.testing.assert_array_equal(match_offsets([10, 52, 200], [50, 12, 190]), [-2, 2, 10])
    assert match_offsets([3], []).tolist() == [np.iinfo(int).max]
