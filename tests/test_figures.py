"""Every figure of analyze, design, identify and sweep: axis labels, units and limits, read from the figure.

The figure functions return their :class:`matplotlib.figure.Figure`; these tests read its
axes (labels, limits, scales, tick labels, colour bars, legends) rather than pixels.
"""

import numpy as np
import pytest

from ilcrun.analysis import (dwt_details, energy_density, high_frequency_locations, instantaneous_frequency,
                             modulus_maximum_curve, wigner_ville)

FS = 1000.0
GAIN_V_PER_UM = -0.025          # Lee's rig: 1 um of position is -0.025 V at the sensor


def _error(n=512, seed=0):
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    return 0.01 * (np.sin(2 * np.pi * 0.02 * k) + 0.2 * np.sin(2 * np.pi * 0.25 * k)
                   + 0.02 * rng.standard_normal(n))


def _renderer(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _legend_artists_have_data(ax):
    """Every legend entry of ``ax`` stands for an artist that draws something."""
    handles, labels = ax.get_legend_handles_labels()
    for h, label in zip(handles, labels):
        if hasattr(h, "get_xdata"):
            assert np.size(h.get_xdata()) > 0, label
        elif hasattr(h, "get_offsets"):
            assert len(h.get_offsets()) > 0, label
    return labels


def _legend_outside(fig, ax):
    """The legend of ``ax`` lies outside its axes box (it hides no data)."""
    r = _renderer(fig)
    leg = ax.get_legend()
    assert leg is not None
    lb, ab = leg.get_window_extent(r), ax.get_window_extent(r)
    assert lb.x0 >= ab.x1 - 1 or lb.y1 <= ab.y0 + 1 or lb.x1 <= ab.x0 + 1 or lb.y0 >= ab.y1 - 1


def _no_data_under_legend(fig, ax):
    r = _renderer(fig)
    lb = ax.get_legend().get_window_extent(r)
    for line in ax.get_lines():
        xy = line.get_xydata()
        if len(xy) < 3:          # axhline / axvline: drawn across the axes, can't be avoided
            continue
        pts = ax.transData.transform(xy)
        inside = (pts[:, 0] > lb.x0) & (pts[:, 0] < lb.x1) & (pts[:, 1] > lb.y0) & (pts[:, 1] < lb.y1)
        assert not inside.any(), line.get_label()


# -- WVD (Lee 2008 Fig. 8) ----------------------------------------------------------------------

def _wvd_args(n_freq=256):
    e = _error()
    times = np.arange(0, e.size, 2)
    tfr, t_s, f_hz = wigner_ville(e, FS, kind="spwvd", time_window=31, freq_window=127, n_freq=n_freq, times=times)
    return e, tfr, t_s, f_hz, instantaneous_frequency(tfr, f_hz), energy_density(tfr, f_hz, times=times)


def test_wvd_axes_in_um_seconds_and_hz_with_a_colour_bar_in_um2_per_hz(tmp_path):
    from ilcrun.analysis.plots import plot_wvd

    e, tfr, t_s, f_hz, if_hz, eds = _wvd_args()
    scale = 1 / GAIN_V_PER_UM
    fig = plot_wvd(e, FS, tfr, t_s, f_hz, if_hz, eds, unit="um", scale=scale)
    a, b, c, d, cbar = fig.axes
    assert (a.get_xlabel(), a.get_ylabel()) == ("time [s]", "error [um]")
    assert (b.get_xlabel(), b.get_ylabel()) == ("time [s]", "frequency [Hz]")
    assert (c.get_xlabel(), c.get_ylabel()) == ("frequency [Hz]", "energy spectral density [um²·s/Hz]")
    assert (d.get_xlabel(), d.get_ylabel()) == ("time [s]", "frequency [Hz]")
    assert cbar.get_ylabel() == "energy density [um²/Hz]"
    assert d.get_ylim() == pytest.approx((0, FS / 2)) and c.get_xlim() == pytest.approx((0, FS / 2))
    assert a.get_xlim() == pytest.approx((0, (e.size - 1) / FS))
    # the error is drawn in um: the V record over the gain
    np.testing.assert_allclose(a.get_lines()[0].get_ydata(), e / GAIN_V_PER_UM)
    # the map is a density: its sum over frequency times the bin width is |z[n]|^2 in um^2
    df = f_hz[1] - f_hz[0]
    img = np.asarray(d.images[0].get_array())
    np.testing.assert_allclose(img.sum(axis=0) * df, tfr.sum(axis=0) * scale ** 2)
    assert not list(tmp_path.iterdir())          # no path: nothing written
    out = tmp_path / "w.png"
    assert plot_wvd(e, FS, tfr, t_s, f_hz, if_hz, eds, out).axes[0].get_ylabel() == "error [V]"
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_wvd_db_scale_spans_the_range_below_the_peak():
    from ilcrun.analysis.plots import plot_wvd

    e, tfr, t_s, f_hz, if_hz, eds = _wvd_args()
    fig = plot_wvd(e, FS, tfr, t_s, f_hz, if_hz, eds, unit="um", scale=40.0, db=True, db_range=50.0)
    c, d, cbar = fig.axes[2], fig.axes[3], fig.axes[4]
    assert cbar.get_ylabel() == "energy density [dB re 1 um²/Hz]"
    assert c.get_ylabel() == "energy spectral density [dB re 1 um²·s/Hz]"
    lo, hi = d.images[0].get_clim()
    df = f_hz[1] - f_hz[0]
    assert hi == pytest.approx(10 * np.log10(tfr.max() * 40.0 ** 2 / df)) and hi - lo == pytest.approx(50.0)
    assert np.nanmin(d.images[0].get_array()) >= lo - 1e-9      # negative cross terms sit at the floor


# -- DWT (Feng 2017 Figs. 4, 5, 15) -------------------------------------------------------------

def test_dwt_panels_in_um_against_seconds_with_their_hz_bands():
    from ilcrun.analysis.plots import plot_dwt
    from ilcrun.filters.wavelet import coefficient_to_sample

    e = _error()
    details, _, ranges = dwt_details(e, FS, level=3)
    fig = plot_dwt(details, ranges, unit="um", scale=1 / GAIN_V_PER_UM)
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == ["cD1 [um]\n250-500 Hz", "cD2 [um]\n125-250 Hz",
                                                "cD3 [um]\n62.5-125 Hz"]
    assert axes[-1].get_xlabel() == "time [s]"
    assert axes[0].get_xlim() == pytest.approx((0, e.size / FS))
    line = axes[2].get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), coefficient_to_sample(np.arange(details["cD3"].size), 3) / FS)
    np.testing.assert_allclose(line.get_ydata(), details["cD3"] / GAIN_V_PER_UM)


def test_modulus_maxima_in_seconds_and_um_with_legend_outside():
    from ilcrun.analysis.plots import plot_modulus_maxima

    e = _error()
    curve = modulus_maximum_curve(e, FS)
    loc = high_frequency_locations(e, FS, count=3)
    fig = plot_modulus_maxima(curve, loc, fs=FS, unit="um", scale=1 / GAIN_V_PER_UM, reference=loc + 2)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time [s]" and ax.get_ylabel() == "|cD2| at modulus maxima [um]"
    assert ax.get_ylim()[0] == 0 and ax.get_ylim()[1] > 0      # a magnitude, positive though the gain is not
    marks = ax.get_lines()[1]
    np.testing.assert_allclose(marks.get_xdata(), loc / FS)
    assert _legend_artists_have_data(ax) == ["modulus-maximum curve of cD2", "high-frequency locations",
                                             "band-envelope peaks (no DWT)"]
    _legend_outside(fig, ax)


def test_locations_over_iterations_in_seconds_and_the_runs_unit():
    from ilcrun.analysis.run_plots import plot_locations

    e = [_error(seed=s) for s in range(3)]
    curves = [modulus_maximum_curve(x, FS) for x in e]
    locs = np.array([high_frequency_locations(x, FS, count=2) for x in e])
    loc = {"name": "r", "iterations": np.array([1, 2, 3]), "locations": locs, "locations_s": locs / FS,
           "fs_hz": FS, "level": 2, "curve_n": curves[0][0], "curves": [c[1] for c in curves],
           "error_unit": "um", "error_scale": 1 / GAIN_V_PER_UM}
    fig = plot_locations(loc)
    a, b = fig.axes[:2]
    assert (a.get_xlabel(), a.get_ylabel()) == ("iteration", "location [s]")
    assert (b.get_xlabel(), b.get_ylabel()) == ("time [s]", "|cD2| envelope [um]")
    assert min(b.get_lines()[0].get_ydata()) > 0
    for ax in (a, b):
        _legend_artists_have_data(ax)
        _legend_outside(fig, ax)


# -- convergence (Lee 2008 Fig. 12) -------------------------------------------------------------

def _conv(rms_pct, stroke_um=32.0, floor=0.15):
    rms = np.asarray(rms_pct, dtype=float)
    return {"name": "run", "iteration": np.arange(rms.size), "rms_pct": rms, "noise_floor_pct": floor,
            "stroke_um": stroke_um, "reference_changes": [], "frequency_changes": []}


@pytest.mark.parametrize("rms,log,scale", [
    (27 * 0.5 ** np.arange(12) + 0.15, None, "log"),       # spans two decades: log by default
    (np.linspace(1.0, 0.5, 12), None, "linear"),           # less than a decade: linear
    (27 * 0.5 ** np.arange(12) + 0.15, False, "linear"),   # --linear
    (np.linspace(1.0, 0.5, 12), True, "log"),              # --log
])
def test_convergence_axis_is_log_when_the_rms_spans_a_decade(rms, log, scale):
    from ilcrun.analysis.run_plots import plot_convergence

    fig = plot_convergence(_conv(rms), log=log)
    ax = fig.axes[0]
    assert ax.get_yscale() == scale
    assert ax.get_xlabel() == "iteration" and ax.get_ylabel() == "RMS error [% of stroke]"
    assert ax.get_xlim() == pytest.approx((-0.5, rms.size - 0.5))
    # the same RMS in um on the right: 1 % of a 32 um stroke is 0.32 um
    right = [c for c in ax.child_axes if c.get_ylabel()]
    assert right and right[0].get_ylabel() == "RMS error [um]"
    assert _legend_artists_have_data(ax) == ["RMS error", "noise floor 0.15 %"]
    _no_data_under_legend(fig, ax)


def test_convergence_without_noise_floor_or_stroke_has_no_such_entries():
    from ilcrun.analysis.run_plots import plot_convergence

    fig = plot_convergence(_conv([5.0, 1.0, 0.2], stroke_um=None, floor=None))
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["RMS error"]
    assert not [c for c in ax.child_axes if c.get_ylabel()]


# -- sweeps and runs compared -------------------------------------------------------------------

def _row(k, params, final, status="converged", failed=False):
    return {"index": k, "name": f"p{k}", "params": params, "status": status, "check": None,
            "check_failed": failed, "noise_floor_pct": 0.15, "final_rms_pct": final, "final_max_pct": 3 * final,
            "rms_pct_series": list(np.geomspace(20, final, 6))}


def _sweep(params, finals, keys, statuses=None):
    statuses = statuses or ["converged"] * len(finals)
    return {"name": "s", "parameters": keys, "checks": [],
            "rows": [_row(k, p, f, s) for k, (p, f, s) in enumerate(zip(params, finals, statuses))]}


def test_sweep_of_a_zip_shows_both_parameters_on_the_x_axis():
    from ilcrun.analysis.run_plots import plot_sweep

    gains = [-3.0, -5.0, -7.0]
    keys = ["controller.learning_gain", "controller.feedback_gain"]
    conv = _sweep([{keys[0]: g, keys[1]: g} for g in gains], [0.2, 0.18, 0.3], keys,
                  ["converged", "converged", "diverged"])
    fig = plot_sweep(conv)
    a, b = fig.axes[:2]
    assert b.get_xlabel() == "learning_gain = feedback_gain [V/V]"
    assert (a.get_xlabel(), a.get_ylabel()) == ("iteration", "RMS error [% of stroke]")
    assert b.get_ylabel() == "final error [% of stroke]"
    rms = next(line for line in b.get_lines() if line.get_label() == "final RMS")
    np.testing.assert_allclose(sorted(rms.get_xdata()), sorted(gains))
    assert b.get_xlim()[0] < -7 and b.get_xlim()[1] > -3
    labels = _legend_artists_have_data(b)
    assert "diverged" in labels and "converged" not in labels and "fails a check" not in labels
    assert _legend_artists_have_data(a)[0] == "#0 learning_gain=-3, feedback_gain=-3"
    for ax in (a, b):
        _legend_outside(fig, ax)


def test_sweep_of_a_zip_of_different_values_labels_each_tick_with_both():
    from ilcrun.analysis.run_plots import plot_sweep

    keys = ["controller.q_cutoff_hz", "controller.filter.half_width"]
    conv = _sweep([{keys[0]: f, keys[1]: b} for f, b in ((120.0, 3), (180.0, 4), (240.0, 5))], [1, 2, 3], keys)
    b = plot_sweep(conv).axes[1]
    assert b.get_xlabel() == "q_cutoff_hz [Hz] / half_width [samples]"
    assert [t.get_text() for t in b.get_xticklabels()] == ["120 / 3", "180 / 4", "240 / 5"]


def test_sweep_grid_draws_one_series_per_other_parameter_and_categorical_ticks():
    from ilcrun.analysis.run_plots import plot_sweep

    keys = ["controller.law", "seed"]
    params = [{keys[0]: law, keys[1]: s} for law in ("scilc", "cite") for s in (0, 1)]
    b = plot_sweep(_sweep(params, [0.2, 0.21, 0.3, 0.31], keys)).axes[1]
    assert b.get_xlabel() == "law"
    assert [t.get_text() for t in b.get_xticklabels()] == ["scilc", "cite"]
    assert set(_legend_artists_have_data(b)) >= {"seed=0: final RMS", "seed=1: final MAX"}


def test_sweep_without_parameters_and_runs_compared():
    from ilcrun.analysis.run_plots import plot_sweep

    b = plot_sweep(_sweep([{}, {}], [0.2, 0.3], [])).axes[1]
    assert b.get_xlabel() == "point #"
    runs = {"name": None, "parameters": [], "rows": [_row(0, {}, 0.2), _row(1, {}, 0.4)], "reference_changes": [3]}
    fig = plot_sweep(runs)
    a, b = fig.axes[:2]
    assert b.get_xlabel() == "run" and [t.get_text() for t in b.get_xticklabels()] == ["p0", "p1"]
    assert "schedule change" in _legend_artists_have_data(a)


def test_sweep_of_many_points_colours_by_the_swept_value():
    from ilcrun.analysis.run_plots import plot_sweep

    key = "controller.q_cutoff_hz"
    conv = _sweep([{key: float(f)} for f in range(100, 300, 10)], list(np.linspace(0.2, 1, 20)), [key])
    fig = plot_sweep(conv)
    assert fig.axes[1].get_xlabel() == "q_cutoff_hz [Hz]"
    assert any(ax.get_ylabel() == "q_cutoff_hz [Hz]" for ax in fig.axes[2:])     # the colour bar
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["noise floor 0.15 %"]


def test_errors_at_in_nm_and_seconds_legend_below():
    from ilcrun.analysis.run_plots import plot_errors

    t = np.arange(500) / FS
    rows = [{"name": f"r{k}", "t_s": t, "e_um": (k + 1) * 0.01 * np.sin(40 * t), "rms_um": 0.01, "max_um": 0.02}
            for k in range(2)]
    fig = plot_errors({"iteration": 3, "zoom_s": (0.1, 0.2), "rows": rows})
    a, b = fig.axes
    assert (a.get_xlabel(), a.get_ylabel()) == ("time [s]", "tracking error [nm]")
    assert b.get_xlim() == pytest.approx((0.1, 0.2)) and a.get_xlim() == pytest.approx((0, t[-1]))
    leg = fig.legends[0]
    r = _renderer(fig)
    assert leg.get_window_extent(r).y1 <= min(ax.get_window_extent(r).y0 for ax in (a, b))


def test_parameter_units_from_key_names():
    from ilcrun.analysis.run_plots import parameter_unit

    assert parameter_unit("controller.q_cutoff_hz") == "Hz"
    assert parameter_unit("trajectory.stroke_um") == "um"
    assert parameter_unit("controller.amplitude_v") == "V"
    assert parameter_unit("controller.filter.half_width") == "samples"
    assert parameter_unit("seed") is None and parameter_unit("controller.law") is None


# -- design (Lee 2008 Figs. 5-11, Feng 2017 eq. 5, 27) ------------------------------------------

@pytest.fixture(scope="module")
def bsn():
    from ilcrun.design import LEE2008_PLANT, bsn_design

    return bsn_design(LEE2008_PLANT, -5, -5, [3, 4], a_grid=np.linspace(0, 1, 11), n_plot=201)


def _hz_axis_label(ax):
    return [c.get_xlabel() or c.get_ylabel() for c in ax.child_axes]


def test_bsn_figures_carry_cycles_per_sample_and_hz(bsn):
    from ilcrun.design import plots

    fig = plots.plot_bsn_response(bsn, 4, fs_hz=1000.0)
    m, p = fig.axes[:2]
    assert m.get_ylabel() == "|H(a, f)| [dB]" and p.get_ylabel() == "phase of H(a, f) [deg]"
    assert p.get_xlabel() == "digital frequency f [cycles/sample]" and p.get_xlim() == pytest.approx((0, 0.5))
    assert _hz_axis_label(m) == ["frequency [Hz] at fs = 1000 Hz"]
    assert m.get_ylim() == (-60, 5)
    _legend_outside(fig, m)
    fig = plots.plot_convergence_rate(bsn, 4, fs_hz=1000.0)
    assert fig.axes[0].get_ylabel() == r"convergence rate $\rho$ [-]"
    assert "frequency [Hz] at fs = 1000 Hz" in _hz_axis_label(fig.axes[0])
    for f in (plots.plot_convergence_bandwidth(bsn, fs_hz=1000.0), plots.plot_cutoff(bsn, None, 0.08, 0.15, 1000.0)):
        ax = f.axes[0]
        assert ax.get_xlabel() == "normalised time fraction a [-]" and "[cycles/sample]" in ax.get_ylabel()
        assert _hz_axis_label(ax) == ["[Hz]"] and ax.get_xlim() == (0, 1)
        _legend_artists_have_data(ax)
    # without fs: no Hz axis, nothing invented
    assert _hz_axis_label(plots.plot_bsn_response(bsn, 4).axes[0]) == []


def test_q_filter_figures_in_hz_and_seconds():
    from ilcrun.design import FENG2017_FEEDBACK, FENG2017_PLANT, ltv_condition, qfilter_condition
    from ilcrun.design import plots

    c = qfilter_condition(FENG2017_PLANT, FENG2017_FEEDBACK, 4, 300.0, 2500.0, n_freq=512)
    ax = plots.plot_qfilter_condition(c).axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("frequency [Hz]", "magnitude [-]")
    assert ax.get_xlim() == pytest.approx((0, 1250.0))
    _legend_artists_have_data(ax)
    prof = np.full(400, 300.0)
    res = ltv_condition(FENG2017_PLANT, FENG2017_FEEDBACK, prof, 2500.0, n_iter=5)
    a, b = plots.plot_ltv_condition(prof, res, 2500.0).axes[:2]
    assert (a.get_xlabel(), a.get_ylabel()) == ("time [s]", r"Q cutoff $\Omega(k)$ [Hz]")
    assert a.get_xlim() == pytest.approx((0, 399 / 2500.0))
    assert b.get_xlabel() == "power iteration [-]"


def _identify_result(b, a, band, fs=1000.0, n=4096):
    from scipy import signal

    from ilcrun.design.identify import IdentifyResult, empirical_tf
    from ilcrun.design.model import PlantModel

    rng = np.random.default_rng(1)
    u = rng.standard_normal(n)
    y = signal.lfilter(b, a, u)
    f, h, coh = empirical_tf(u, y, fs)
    return IdentifyResult(model=PlantModel(b=np.asarray(b, float), a=np.asarray(a, float), fs_hz=fs),
                          run_path=None, fs_hz=fs, order=(len(b), len(a) - 1), method="arx",
                          excitation={"band_hz": list(band)}, nrmse_pct=0.1, nrmse_arx_pct=0.1, u=u, y=y,
                          y_sim=y, f_hz=f, h_emp=h, coherence=coh)


def test_bode_spans_the_band_and_a_notch_at_nyquist_does_not_drag_the_axis():
    from ilcrun.design.identify import plot_identification

    # a zero at z = -1: -inf dB at Nyquist, the band goes up to it
    res = _identify_result([0.5, 0.5], [1.0, -0.5], (1.0, 500.0))
    fig = plot_identification(res)
    m, p = fig.axes[:2]
    assert m.get_xscale() == "log" and p.get_xlim() == pytest.approx((1.0, 500.0))
    assert m.get_ylim()[0] >= -125.0
    assert m.get_ylabel() == "magnitude [dB re 1 V (sensor) / V (DAC)]"
    assert (p.get_xlabel(), p.get_ylabel()) == ("frequency [Hz]", "phase [deg]")
    assert "fitted arx" in _legend_artists_have_data(m)


def test_bode_phase_is_unwrapped_from_the_band_edge():
    from ilcrun.design.identify import plot_identification

    # a 10-sample delay: -432 deg at 120 Hz counted from DC, -72 deg wrapped
    res = _identify_result([0.0] * 10 + [1.0], [1.0], (120.0, 300.0))
    p = plot_identification(res).axes[1]
    fitted = next(line for line in p.get_lines() if line.get_label() == "fitted arx")
    assert fitted.get_xdata()[0] == pytest.approx(120.0)
    assert fitted.get_ydata()[0] == pytest.approx(-72.0, abs=0.5)
    assert np.all(np.abs(np.diff(fitted.get_ydata())) < 180)          # unwrapped inside the band
    assert p.get_xlim() == pytest.approx((120.0, 300.0))


# -- the commands draw these -------------------------------------------------------------------

def test_analyze_scale_options(lee_runs, cli, tmp_path):
    run = lee_runs["lee2008-scilc-bsn"]
    for flag in ("--linear", "--log"):
        code, _, err = cli("analyze", run, flag, "--figure", tmp_path / f"c{flag}.png")
        assert code == 0, err
        assert (tmp_path / f"c{flag}.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = cli("analyze", run, run, "--linear")
    assert code == 2 and "--linear is for one run" in err
    code, out, err = cli("analyze", run, "wvd", "--db", "--db-range", "40", "--figure", tmp_path / "w.png")
    assert code == 0 and (tmp_path / "w.png").exists(), err


def test_run_figures_are_in_um(lee_runs):
    from ilcrun.analysis.run import dwt_report, error_unit, wvd_report

    run = lee_runs["lee2008-scilc-bsn"]
    scale, unit = error_unit(run)
    assert unit == "um" and scale == pytest.approx(1 / GAIN_V_PER_UM)
    assert wvd_report(run, 3, max_times=64, n_freq=64)["error_unit"] == "um"
    assert dwt_report(run, 3)["error_scale"] == pytest.approx(scale)


def test_norm_optimal_margins_in_hz_with_their_units_and_legends_outside():
    from ilcrun.controllers.norm_optimal import process_model
    from ilcrun.design import plots
    from ilcrun.design.norm_optimal import norm_optimal_design

    fs = 1000.0
    sys = process_model({"b": [0.0, 0.2], "a": [1.0, -0.8]}, None, fs)
    designs = [norm_optimal_design(sys, fs, 200, 1.0, r, band_hz=(1.0, 200.0)) for r in (1e-3, 1e-2)]
    fig = plots.plot_norm_optimal_margins(designs, fs, 200)
    ax_f, ax_p, ax_m = fig.axes[:3]
    assert ax_m.get_xlabel() == "frequency (Hz)" and ax_f.get_xscale() == "log"
    assert [a.get_ylabel() for a in (ax_f, ax_p, ax_m)] == [
        "error left per iteration (-)", "phase margin (deg)", "largest |Delta|, true/model gain (-)"]
    assert ax_f.get_xlim() == pytest.approx((designs[0].f_hz[1], fs / 2)) and ax_f.get_ylim() == pytest.approx((0, 1.05))
    for ax in (ax_f, ax_p, ax_m):
        _legend_artists_have_data(ax)
        assert ax.get_legend().get_bbox_to_anchor().x0 >= ax.get_window_extent().x1 - 1
