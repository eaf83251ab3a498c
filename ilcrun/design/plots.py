"""Design figures. Each function returns the :class:`matplotlib.figure.Figure` it drew and writes
it to ``path`` when one is given (format from the extension, PNG without one); matplotlib is
imported inside, figures are drawn on the Agg canvas without pyplot (as in
:mod:`ilcrun.analysis.plots`).

* :func:`plot_convergence_rate` - ``rho(a, f)`` for the plotted a values with the unity
  line and ``f_b(a)`` marked (Lee 2008 Figs. 5-6).
* :func:`plot_convergence_bandwidth` - ``f_b(a)`` vs a for each B (Fig. 7).
* :func:`plot_bsn_response` - ``|H(a, f)|`` in dB with the cutoff threshold, and the phase
  (Figs. 9-10).
* :func:`plot_cutoff` - ``f_c(a)`` vs a for each B, with the signal/disturbance band
  edges if given (Fig. 11).
* :func:`plot_qfilter_condition` - ``|Q(1 - L S P)|`` vs frequency (Feng 2017 eq. 5).
* :func:`plot_ltv_condition` - the bandwidth profile ``Omega(k)`` (eq. 20) and the power
  iteration of ``sigma_max(Q_LTV (I - L S P))`` (eq. 27).
* :func:`plot_norm_optimal_margins` - norm-optimal ILC's long-trial factor per frequency and
  its margins against a multiplicative model error (:mod:`ilcrun.design.norm_optimal`).

Each takes a result of :func:`~ilcrun.design.bsn_design` or
:func:`~ilcrun.design.qfilter_condition` / :func:`~ilcrun.design.ltv_condition`. The BSN
figures are in the paper's digital frequency (cycles/sample); given the model's sample rate
``fs_hz`` they carry the same frequencies in Hz on a second axis.
"""

from __future__ import annotations

import numpy as np

from ilcrun.analysis.plots import _figure, _legend, _save

CPS = "digital frequency f [cycles/sample]"


def _hz_axis(ax, fs_hz, where="top"):
    """A second frequency axis in Hz (``f_hz = f_cps * fs_hz``) on ``where`` of ``ax``; None without fs."""
    if not fs_hz:
        return None
    fs = float(fs_hz)
    if where in ("top", "bottom"):
        sec = ax.secondary_xaxis(where, functions=(lambda f: f * fs, lambda h: h / fs))
        sec.set_xlabel(f"frequency [Hz] at fs = {fs:g} Hz")
    else:
        sec = ax.secondary_yaxis(where, functions=(lambda f: f * fs, lambda h: h / fs))
        sec.set_ylabel("[Hz]")
    return sec


def plot_convergence_rate(design, half_width: int, path=None, f_max_cps: float = 0.5, fs_hz=None):
    """``rho(a, f)`` (eq. 32) for ``design.a_plot``, one panel each; dashed unity line, f_b marked."""
    from ilcrun.design.bsn import convergence_bandwidth

    i = design.index(half_width)
    a_vals = design.a_plot
    fig = _figure((9, 7))
    axes = fig.subplots(2, 2, sharex=True, squeeze=False)
    f = design.f_plot_cps
    keep = f <= f_max_cps
    for n, (ax, a, rho) in enumerate(zip(axes.flat, a_vals, design.rho_plot[i])):
        fb = convergence_bandwidth(design.plant, design.learning_gain, design.feedback_gain, half_width, float(a),
                                   design.law)
        ax.plot(f[keep], rho[keep], lw=1.5, label=r"$\rho(a, f)$")
        ax.axhline(1.0, ls="--", color="k", lw=1, label="unity")
        hz = f" = {fb * float(fs_hz):.4g} Hz" if fs_hz else ""
        ax.axvline(fb, color="C3", lw=1, ls=":", label=f"$f_b$ = {fb:.3f} cycles/sample{hz}")
        ax.set_title(f"a = {a:g}")
        ax.set_ylabel(r"convergence rate $\rho$ [-]")
        ax.set_xlim(0.0, float(f[keep].max()))
        ax.grid(alpha=0.3)
        _legend(ax)
        if n < 2:
            _hz_axis(ax, fs_hz)
    for ax in axes[-1]:
        ax.set_xlabel(CPS)
    fig.suptitle(f"Convergence rate, {design.law.upper()}, B = {half_width}, "
                 f"L = {design.learning_gain:g}, K = {design.feedback_gain:g} (Lee 2008 eq. 32)")
    return _save(fig, path)


def plot_convergence_bandwidth(design, path=None, fs_hz=None):
    """``f_b(a)`` vs a for every designed B (eq. 34, Lee Fig. 7)."""
    fig = _figure((7.5, 4.5))
    ax = fig.subplots()
    for b, fb in zip(design.half_widths, design.f_b):
        ax.plot(design.a_grid, fb, lw=1.5, label=f"B = {b}")
    ax.set_xlabel("normalised time fraction a [-]")
    ax.set_ylabel("convergence bandwidth $f_b$ [cycles/sample]")
    ax.set_title(f"Convergence bandwidth $f_b(a)$, {design.law.upper()} (Lee 2008 eq. 34)")
    ax.set_ylim(0, 0.52)
    ax.set_xlim(0.0, 1.0)
    ax.grid(alpha=0.3)
    _hz_axis(ax, fs_hz, "right")
    _legend(ax)
    return _save(fig, path)


def plot_bsn_response(design, half_width: int, path=None, fs_hz=None):
    """``|H(a, f)|`` in dB with the cutoff threshold and ``arg H(a, f)`` (eq. 19, Lee Figs. 9-10)."""
    i = design.index(half_width)
    f = design.f_plot_cps
    fig = _figure((8.5, 7))
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    with np.errstate(divide="ignore"):
        for j, (a, h) in enumerate(zip(design.a_plot, design.h_plot[i])):
            ls = "-" if j % 2 == 0 else "--"  # |H(a)| = |H(1 - a)|: dashes keep overlapping curves visible
            ax_m.plot(f, 20 * np.log10(np.abs(h)), lw=1.3, ls=ls, label=f"a = {a:g}")
            ax_p.plot(f, np.degrees(np.unwrap(np.angle(h))), lw=1.3, ls=ls, label=f"a = {a:g}")
    ax_m.axhline(design.threshold_db, ls="--", color="k", lw=1, label=f"{design.threshold_db:g} dB cutoff")
    ax_m.set_ylim(-60, 5)
    ax_m.set_ylabel("|H(a, f)| [dB]")
    ax_m.set_title(f"BSN filter response, B = {half_width} (Lee 2008 eq. 19)")
    ax_p.set_ylabel("phase of H(a, f) [deg]")
    ax_p.set_xlabel(CPS)
    ax_p.set_xlim(0.0, float(f.max()))
    _hz_axis(ax_m, fs_hz)
    for ax in (ax_m, ax_p):
        ax.grid(alpha=0.3)
        _legend(ax, outside=True)
    return _save(fig, path)


def plot_cutoff(design, path=None, band_low: float | None = None, band_high: float | None = None, fs_hz=None):
    """``f_c(a)`` vs a for every designed B (Lee Fig. 11), with the band edges if given."""
    fig = _figure((8, 4.5))
    ax = fig.subplots()
    for b, fc in zip(design.half_widths, design.f_c):
        ax.plot(design.a_grid, fc, lw=1.5, label=f"B = {b}")
    if band_low is not None:
        ax.axhline(band_low, ls="--", color="k", lw=1, label=f"signal band edge {band_low:g}")
    if band_high is not None:
        ax.axhline(band_high, ls=":", color="k", lw=1, label=f"disturbance band edge {band_high:g}")
    ax.set_xlabel("normalised time fraction a [-]")
    ax.set_ylabel("cutoff frequency $f_c$ [cycles/sample]")
    ax.set_title(f"BSN cutoff $f_c(a)$ at {design.threshold_db:g} dB (Lee 2008 section 7.1.4)")
    ax.set_xlim(0.0, 1.0)
    ax.grid(alpha=0.3)
    _hz_axis(ax, fs_hz, "right")
    _legend(ax, outside=True)
    return _save(fig, path)


def plot_qfilter_condition(cond, path=None):
    """``|Q(1 - L S P)|`` and ``|Q|`` vs frequency in Hz, with the unity bound (Feng 2017 eq. 5)."""
    fig = _figure((9, 4.5))
    ax = fig.subplots()
    f = cond.f_hz
    ax.semilogy(f[1:], cond.value[1:], lw=1.5, label="|Q (1 - L S P)|")
    ax.semilogy(f[1:], cond.q_mag[1:], lw=1, alpha=0.7, label="|Q|")
    ax.axhline(1.0, ls="--", color="k", lw=1, label="unity")
    ax.plot([cond.f_peak_hz], [cond.norm_inf], "o", color="C3",
            label=f"sup = {cond.norm_inf:.3f} at {cond.f_peak_hz:.0f} Hz")
    for j, (lo, hi) in enumerate(cond.fail_bands_hz):
        ax.axvspan(lo, hi, color="C3", alpha=0.15, label="condition fails" if j == 0 else None)
    ax.set_ylim(max(1e-6, np.min(cond.value[1:]) * 0.5), max(2.0, cond.norm_inf * 2))
    ax.set_xlim(0.0, float(cond.fs_hz) / 2)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("magnitude [-]")
    verdict = "holds" if cond.holds else "fails"
    ax.set_title(f"Q-filter condition, order {cond.q_order} Butterworth at {cond.q_cutoff_hz:g} Hz, "
                 f"fs = {cond.fs_hz:g} Hz: {verdict}")
    ax.grid(alpha=0.3, which="both")
    _legend(ax, outside=True)
    return _save(fig, path)


def plot_ltv_condition(profile_hz, cond, fs_hz: float, path=None):
    """Bandwidth profile ``Omega(k)`` (Feng eq. 20) and the power-iteration estimates of eq. (27)."""
    from matplotlib.ticker import MaxNLocator

    prof = np.asarray(profile_hz, dtype=float)
    fig = _figure((8.5, 6.5))
    ax_p, ax_h = fig.subplots(2, 1)
    t = np.arange(prof.size) / fs_hz
    ax_p.plot(t, prof, lw=1.5, label=r"$\Omega(k)$")
    if cond.trim:
        for j, tt in enumerate((cond.trim / fs_hz, (prof.size - cond.trim) / fs_hz)):
            ax_p.axvline(tt, ls=":", color="k", lw=1, label="trimmed ends (not checked)" if j == 0 else None)
    ax_p.set_xlabel("time [s]")
    ax_p.set_ylabel(r"Q cutoff $\Omega(k)$ [Hz]")
    ax_p.set_title("LTV Q bandwidth profile (Feng 2017 eq. 20)")
    if t.size:
        ax_p.set_xlim(0.0, float(t[-1]))
    ax_h.plot(np.arange(1, len(cond.history) + 1), cond.history, "o-", ms=3, lw=1, label=r"$\|M v\|$")
    ax_h.axhline(1.0, ls="--", color="k", lw=1, label="unity")
    ax_h.set_xlabel("power iteration [-]")
    ax_h.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax_h.set_ylabel(r"$\|M v\|$ (lower bound on $\sigma_{max}$) [-]")
    verdict = "holds" if cond.holds else "fails"
    ax_h.set_title(f"sigma_max(Q_LTV (I - L S P)) = {cond.sigma_max:.4g}: {verdict} (eq. 27)")
    ax_h.set_yscale("log")
    for ax in (ax_p, ax_h):
        ax.grid(alpha=0.3, which="both")
        _legend(ax, outside=True)
    return _save(fig, path)


def plot_norm_optimal_margins(designs, fs_hz: float, n_samples: int, path=None, chain=None):
    """Long-trial factor ``r/(q|G|^2 + r + s)``, phase margin and |Delta| / gain margins vs frequency in Hz,
    one curve per weight set of :func:`~ilcrun.design.norm_optimal.norm_optimal_design`; with ``chain``
    (one ``|lambda|`` array per design, on the rig's simulated chain) the factor there too, dotted."""
    fig = _figure((8, 9))
    ax_f, ax_p, ax_m = fig.subplots(3, 1, sharex=True)
    for k, lam in enumerate(chain or []):
        f = designs[k].f_hz
        ax_f.semilogx(f[f > 0], np.minimum(np.asarray(lam)[f > 0], 1.05), color=f"C{k}", lw=1, ls=":",
                      label=f"on the rig's chain, r = {designs[k].r:g} (max {np.max(lam):.3g})")
    for k, d in enumerate(designs):
        f = d.f_hz
        keep = f > 0
        label = f"q = {d.q:g}, r = {d.r:g}, s = {d.s:g} (||L|| = {d.lifted.rate:.4g})"
        c = f"C{k}"
        ax_f.semilogx(f[keep], d.margins["factor"][keep], color=c, lw=1.5, label=label)
        ax_p.semilogx(f[keep], d.margins["phase_margin_deg"][keep], color=c, lw=1.5, label=label)
        ax_m.loglog(f[keep], d.margins["radius"][keep], color=c, lw=1.5, label=f"|Delta| radius, r = {d.r:g}")
        ax_m.loglog(f[keep], d.margins["gain_margin"][keep], color=c, lw=1, ls="--",
                    label=f"gain margin, r = {d.r:g}")
    lo, hi = designs[0].band_hz
    for ax in (ax_f, ax_p, ax_m):
        if lo > 0 or hi < fs_hz / 2:
            ax.axvspan(max(lo, designs[0].f_hz[1]), hi, color="k", alpha=0.06)
        ax.grid(alpha=0.3, which="both")
        _legend(ax, outside=True)
    ax_f.axhline(1.0, ls="--", color="k", lw=1)
    ax_f.set_ylim(0, 1.05)
    ax_f.set_ylabel("error left per iteration (-)")
    ax_f.set_title(f"Norm-optimal ILC on the model, long trial (fs = {fs_hz:g} Hz, N = {n_samples})")
    ax_p.axhline(60.0, ls=":", color="k", lw=1)
    ax_p.set_ylim(0, 185)
    ax_p.set_ylabel("phase margin (deg)")
    ax_m.axhline(1.0, ls=":", color="k", lw=1)
    ax_m.set_ylim(0.5, 1e4)
    ax_m.set_ylabel("largest |Delta|, true/model gain (-)")
    ax_m.set_xlabel("frequency (Hz)")
    f = designs[0].f_hz
    ax_m.set_xlim(float(f[f > 0][0]), fs_hz / 2)       # shared: the lowest computed frequency to Nyquist
    return _save(fig, path)
