"""Properties of the discrete Wigner-Ville distributions (Lee et al. 2008, sec. 6)."""

import tracemalloc

import numpy as np
import pytest
from scipy.signal import hilbert

from ilcrun.analysis import (
    analytic_signal,
    energy_bands,
    energy_density,
    instantaneous_frequency,
    wigner_ville,
)

FS = 1000.0


def _noise(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.standard_normal(n) + 1j * rng.standard_normal(n)


def _brute_wvd(x, m_bins):
    n = x.size
    out = np.zeros((m_bins, n))
    k = np.arange(m_bins)
    for i in range(n):
        lmax = min(i, n - 1 - i, (m_bins - 1) // 2)
        m = np.arange(-lmax, lmax + 1)
        kern = x[i + m] * np.conj(x[i - m])
        out[:, i] = (np.exp(-2j * np.pi * np.outer(k, m) / m_bins) @ kern).real / m_bins
    return out


def test_analytic_signal_matches_scipy_and_keeps_complex():
    x = np.random.default_rng(1).standard_normal(100)
    assert np.allclose(analytic_signal(x), hilbert(x))
    z = _noise(10)
    assert np.array_equal(analytic_signal(z), z)


def test_wvd_matches_definition():
    x = _noise(48, seed=2)
    tfr, t_s, f_hz = wigner_ville(x, FS, analytic=False)
    assert np.allclose(tfr, _brute_wvd(x, 48), atol=1e-12)
    assert np.allclose(t_s, np.arange(48) / FS)
    # tau/2 lags: 48 bins on [0, fs/2).
    assert np.allclose(f_hz, np.arange(48) * FS / 96)
    assert f_hz[-1] < FS / 2


def test_wvd_is_real_valued():
    x = _noise(64, seed=3)
    tfr, _, _ = wigner_ville(x, FS, analytic=False)
    assert tfr.dtype == np.float64
    # Real because the lag kernel is Hermitian: the imaginary part of the
    # full (two-sided) transform vanishes, check it on the brute force.
    n, i = 64, 30
    m = np.arange(-min(i, n - 1 - i), min(i, n - 1 - i) + 1)
    kern = x[i + m] * np.conj(x[i - m])
    full = np.exp(-2j * np.pi * np.outer(np.arange(n), m) / n) @ kern
    assert np.max(np.abs(full.imag)) < 1e-10 * np.max(np.abs(full))
    assert np.allclose(full.real / n, tfr[:, i])


def test_time_marginal_is_instantaneous_power():
    x = np.random.default_rng(4).standard_normal(101)
    tfr, _, _ = wigner_ville(x, FS)  # analytic by default
    z = hilbert(x)
    assert np.allclose(tfr.sum(axis=0), np.abs(z) ** 2, rtol=1e-10, atol=1e-12)


def test_frequency_marginal_is_energy_spectrum():
    x = _noise(80, seed=5)
    tfr, _, f_hz = wigner_ville(x, FS, analytic=False)
    m = f_hz.size
    spec = np.abs(np.fft.fft(x, 2 * m)) ** 2  # DTFT at k fs / (2M)
    eds = energy_density(tfr, f_hz)
    assert np.allclose(eds, (spec[:m] + spec[m:]) / (2 * m), rtol=1e-10, atol=1e-12)


def test_frequency_marginal_of_analytic_signal_is_one_sided_spectrum():
    n = 256
    k = np.arange(n)
    x = np.cos(2 * np.pi * 0.1 * k) * np.hanning(n) + 0.5 * np.sin(2 * np.pi * 0.31 * k) * np.hanning(n)
    tfr, _, f_hz = wigner_ville(x, FS)
    z = hilbert(x)
    spec = np.abs(np.fft.fft(z, 2 * n)) ** 2
    eds = energy_density(tfr, f_hz)
    assert np.max(np.abs(eds - spec[:n] / (2 * n))) < 1e-3 * eds.max()
    assert abs(f_hz[np.argmax(eds)] - 0.1 * FS) <= f_hz[1]


def test_energy_is_conserved():
    x = np.random.default_rng(6).standard_normal(333)
    tfr, _, _ = wigner_ville(x, FS)
    assert np.isclose(tfr.sum(), np.sum(np.abs(hilbert(x)) ** 2), rtol=1e-10)
    tfr_c, _, _ = wigner_ville(x + 0j, FS, analytic=False)
    assert np.isclose(tfr_c.sum(), np.sum(x**2), rtol=1e-10)


def test_time_shift_shifts_distribution():
    n, shift = 256, 37
    k = np.arange(n)
    pulse = lambda c: np.exp(-0.5 * ((k - c) / 8.0) ** 2) * np.cos(2 * np.pi * 0.15 * (k - c))
    a, _, _ = wigner_ville(pulse(90), FS, kind="spwvd", time_window=11, freq_window=63)
    b, _, _ = wigner_ville(pulse(90 + shift), FS, kind="spwvd", time_window=11, freq_window=63)
    assert np.allclose(b[:, shift:], a[:, :-shift], atol=1e-9 * a.max())
    assert not np.allclose(b, a, atol=1e-3 * a.max())
    w1, _, _ = wigner_ville(pulse(90), FS)
    w2, _, _ = wigner_ville(pulse(90 + shift), FS)
    assert np.allclose(w2[:, shift:], w1[:, :-shift], atol=1e-9 * w1.max())


def _chirp_phase(n):
    k = np.arange(n)
    f0, f1 = 0.05, 0.4  # cycles/sample
    return 2 * np.pi * (f0 * k + (f1 - f0) * k**2 / (2 * n)), (f0 + (f1 - f0) * k / n) * FS


def test_if_of_real_linear_chirp_from_spwvd_within_one_bin():
    n = 512
    phase, true = _chirp_phase(n)
    tfr, t_s, f_hz = wigner_ville(np.cos(phase), FS, kind="spwvd", time_window=31,
                                  freq_window=127)
    est = instantaneous_frequency(tfr, f_hz)  # eq. (37), first moment
    inner = slice(64, n - 64)
    assert np.max(np.abs(est[inner] - true[inner])) <= f_hz[1]


def test_if_of_complex_linear_chirp_from_pwvd_within_one_bin():
    n = 512
    phase, true = _chirp_phase(n)
    tfr, t_s, f_hz = wigner_ville(np.exp(1j * phase), FS, kind="pwvd", freq_window=127,
                                  analytic=False)
    est = instantaneous_frequency(tfr, f_hz)
    inner = slice(64, n - 64)
    assert np.max(np.abs(est[inner] - true[inner])) <= f_hz[1]


def test_if_of_linear_chirp_from_plain_wvd_circular_moment_is_exact():
    n = 512
    phase, true = _chirp_phase(n)
    tfr, _, f_hz = wigner_ville(np.exp(1j * phase), FS, analytic=False)
    est = instantaneous_frequency(tfr, f_hz, circular=True)
    inner = slice(1, n - 1)
    assert np.max(np.abs(est[inner] - true[inner])) < 1e-6


def test_spwvd_lowers_cross_term_by_20_db():
    n = 512
    k = np.arange(n)
    fa, fb = 0.1, 0.35
    x = np.cos(2 * np.pi * fa * k) + np.cos(2 * np.pi * fb * k)
    mid = (fa + fb) / 2 * FS

    def cross_to_auto_db(tfr, f_hz):
        inner = slice(128, n - 128)
        band = np.abs(f_hz - mid) < 0.03 * FS
        auto = np.abs(f_hz - fa * FS) < 0.01 * FS
        return 20 * np.log10(np.max(np.abs(tfr[band, inner])) / np.max(np.abs(tfr[auto, inner])))

    wvd, _, f = wigner_ville(x, FS, kind="wvd")
    spw, _, f2 = wigner_ville(x, FS, kind="spwvd", time_window=41, freq_window=127)
    db_wvd, db_spw = cross_to_auto_db(wvd, f), cross_to_auto_db(spw, f2)
    assert db_wvd > -3  # the plain WVD has a strong cross term
    assert db_wvd - db_spw >= 20


def test_pwvd_and_spwvd_time_marginal_and_energy_close():
    x = np.random.default_rng(7).standard_normal(400)
    z = hilbert(x)
    p, _, _ = wigner_ville(x, FS, kind="pwvd", freq_window=63)
    assert np.allclose(p.sum(axis=0), np.abs(z) ** 2)  # h[0] = 1
    s, _, _ = wigner_ville(x, FS, kind="spwvd", time_window=21, freq_window=63)
    assert np.isclose(s.sum(), np.sum(np.abs(z) ** 2), rtol=0.05)


def test_decimated_times_are_exact_columns():
    x = np.random.default_rng(8).standard_normal(300)
    full, _, _ = wigner_ville(x, FS, kind="spwvd", time_window=21, freq_window=63, n_freq=128)
    times = np.arange(5, 300, 7)
    dec, t_s, _ = wigner_ville(x, FS, kind="spwvd", time_window=21, freq_window=63, n_freq=128,
                              times=times)
    assert np.allclose(dec, full[:, times])
    assert np.allclose(t_s, times / FS)
    # Weighted by the step, the decimated EDS estimates the full one.
    e_full = energy_density(full, np.arange(128))
    e_dec = energy_density(dec, np.arange(128), times=times)
    assert np.isclose(e_dec.sum(), e_full.sum(), rtol=0.05)


def test_long_record_runs_in_bounded_memory():
    n = 100_000
    x = np.random.default_rng(9).standard_normal(n)
    times = np.arange(0, n, 250)
    tracemalloc.start()
    tfr, _, f_hz = wigner_ville(x, FS, kind="spwvd", time_window=101, freq_window=255,
                                n_freq=256, times=times)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert tfr.shape == (256, times.size)
    assert np.all(np.isfinite(tfr))
    assert peak < 120e6  # an N x N float array would be 80 GB


def test_energy_bands_find_low_and_high_band():
    # Lee Fig. 8: energy below ~0.08 fs and above ~0.15 fs, nothing between.
    rng = np.random.default_rng(10)
    n = 1024
    k = np.arange(n)
    low = np.sin(2 * np.pi * 0.01 * k) + 0.5 * np.sin(2 * np.pi * 0.04 * k + 0.3)
    from scipy.signal import butter, sosfiltfilt

    sos = butter(6, [0.2 * 2, 0.3 * 2], btype="band", output="sos")
    high = sosfiltfilt(sos, rng.standard_normal(n))
    high *= 0.5 / high.std()
    tfr, _, f_hz = wigner_ville(low + high, FS, kind="spwvd", time_window=51, freq_window=255)
    bands = energy_bands(f_hz, energy_density(tfr, f_hz))
    assert len(bands) == 2
    (lo1, hi1, s1), (lo2, hi2, s2) = bands
    assert hi1 < 0.08 * FS
    assert lo2 > 0.15 * FS and hi2 < 0.35 * FS
    assert s1 > s2 > 0.02
    assert 0.9 < s1 + s2 <= 1.0


def test_energy_bands_merge_small_gaps_and_threshold():
    f = np.arange(200.0)
    eds = np.zeros(200)
    eds[20:40] = 1.0
    eds[42:60] = 1.0  # 2-bin gap: merged with the default rule
    eds[150:160] = 0.01  # below 2 % of the peak: not a band
    bands = energy_bands(f, eds, smooth_bins=1)
    assert len(bands) == 1
    assert bands[0][0] == 20 and bands[0][1] == 59
    assert np.isclose(bands[0][2], 38 / 38.1)
    assert len(energy_bands(f, eds, smooth_bins=1, threshold=0.005)) == 2
    assert len(energy_bands(f, eds, smooth_bins=1, merge_gap_hz=1.0)) == 2


def test_instantaneous_frequency_nan_where_no_energy():
    tfr = np.zeros((4, 3))
    tfr[2, 0] = 1.0
    est = instantaneous_frequency(tfr, np.array([0.0, 1.0, 2.0, 3.0]))
    assert est[0] == 2.0 and np.isnan(est[1]) and np.isnan(est[2])


def test_bad_arguments_raise():
    x = np.ones(16)
    with pytest.raises(ValueError):
        wigner_ville(x, FS, kind="cwd")
    with pytest.raises(ValueError):
        wigner_ville(x, FS, kind="pwvd", freq_window=8)  # even length
    with pytest.raises(ValueError):
        wigner_ville(x, FS, kind="pwvd", freq_window=33)  # longer than n_freq
    with pytest.raises(ValueError):
        wigner_ville(x, FS, times=np.array([16]))


def test_default_windows_follow_tftb_convention():
    # n_freq//4 -> odd Hamming lag window, n_freq//10 -> odd Hamming time window.
    x = np.random.default_rng(11).standard_normal(200)
    a, _, _ = wigner_ville(x, FS, kind="spwvd", n_freq=128)
    b, _, _ = wigner_ville(x, FS, kind="spwvd", n_freq=128, freq_window=33, time_window=13)
    assert np.allclose(a, b)
