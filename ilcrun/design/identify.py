"""Plant identification from one recorded excitation run: ARX, optional output-error refinement.

:func:`identify` runs an excitation (:mod:`ilcrun.controllers.excitation`) through a
rig as one standard run (``run_experiment`` with the ``excitation`` law and
``iterations: 0``; the runner stays the only loop), reads the applied command ``u``
and the measurement ``y`` back from the run file and fits

    A(z) y = B(z) u + c,   B(z) = b_1 z^-1 + ... + b_nb z^-nb,   A(z) = 1 + a_1 z^-1 + ... + a_na z^-na

on the deviations from the operating point (the constant ``c`` absorbs the
steady-state output at ``offset_v``). Only the part after the settle time
enters the fit.

* :func:`fit_arx`: linear least squares on the equation error (unbiased only when
  the noise enters as ``e / A``; with white sensor noise it is slightly biased).
* :func:`refine_oe`: output-error refinement, ``scipy.optimize.least_squares`` on the
  simulation error ``y - (y0 + B/A u)`` started from the ARX estimate; unbiased
  under white output noise.

The fit is reported as ``nrmse_pct = 100 ||y - y_sim|| / ||y - mean(y)||`` of the
*simulated* model output (lower is better; ``fit_pct = 100 - nrmse_pct`` is what
MATLAB's ``compare`` calls the fit), and against the empirical transfer-function
estimate ``csd(u, y) / welch(u)`` (:func:`empirical_tf`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ilcrun.design._tf import tf_response
from ilcrun.errors import ConfigError, IlcrunError


class IdentificationStopped(IlcrunError):
    """The excitation run did not complete (diverged, non-finite values): exit code 1."""

    exit_code = 1


def parse_order(text) -> tuple[int, int]:
    """``"nb,na"`` -> (nb, na), nb >= 1 numerator taps from z^-1, na >= 0 poles."""
    if isinstance(text, (tuple, list)):
        parts = list(text)
    else:
        parts = str(text).replace(" ", "").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        nb, na = (int(p) for p in parts)
    except (TypeError, ValueError):
        raise ConfigError(f"--order must be 'nb,na' (two integers, e.g. 3,1), got '{text}'") from None
    if nb < 1 or na < 0 or nb > 50 or na > 50:
        raise ConfigError(f"--order needs 1 <= nb <= 50 and 0 <= na <= 50, got {nb},{na}")
    return nb, na


def fit_arx(u, y, nb: int, na: int, constant: bool = True):
    """Least-squares ARX fit ``y(n) = -sum a_k y(n-k) + sum b_k u(n-k) + c``.

    Returns ``(b, a, c)`` with ``b = [0, b_1 .. b_nb]`` and ``a = [1, a_1 .. a_na]``
    in z^-1 (scipy.signal.lfilter convention) and the constant ``c`` (0 when
    ``constant`` is False).
    """
    u = np.asarray(u, float)
    y = np.asarray(y, float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError("u and y must be 1-D arrays of the same length")
    nb, na = int(nb), int(na)
    k = max(nb, na)
    n = u.size
    if n - k < 2 * (nb + na + 1):
        raise ValueError("too few samples for this model order")
    cols = [-y[k - j: n - j] for j in range(1, na + 1)] + [u[k - j: n - j] for j in range(1, nb + 1)]
    if constant:
        cols.append(np.ones(n - k))
    phi = np.column_stack(cols)
    theta, *_ = np.linalg.lstsq(phi, y[k:], rcond=None)
    a = np.r_[1.0, theta[:na]]
    b = np.r_[0.0, theta[na: na + nb]]
    c = float(theta[-1]) if constant else 0.0
    return b, a, c


def simulate(b, a, u, y0: float = 0.0):
    """Output ``y0 + B/A u`` from rest."""
    from scipy import signal

    return y0 + signal.lfilter(b, a, np.asarray(u, float))


def refine_oe(u, y, b, a, y0: float = 0.0, max_nfev: int = 200):
    """Output-error refinement of ``(b, a, y0)``: least squares on ``y - (y0 + B/A u)``.

    Starts from the given estimate (e.g. :func:`fit_arx`, ``y0 = c / A(1)``).
    Returns ``(b, a, y0)``; the starting point when the optimiser does not improve it.
    """
    from scipy import signal
    from scipy.optimize import least_squares

    u = np.asarray(u, float)
    y = np.asarray(y, float)
    nb, na = len(b) - 1, len(a) - 1
    x0 = np.r_[np.asarray(b, float)[1:], np.asarray(a, float)[1:], y0]
    scale = max(float(np.std(y)), 1e-12)

    def unpack(x):
        return np.r_[0.0, x[:nb]], np.r_[1.0, x[nb: nb + na]], x[-1]

    def resid(x):
        bb, aa, yy = unpack(x)
        if na and np.max(np.abs(np.roots(aa))) >= 1.0:
            return np.full(y.size, 1e3)
        r = (y - simulate(bb, aa, u, yy)) / scale
        return r if np.all(np.isfinite(r)) else np.full(y.size, 1e3)

    def shifted(x, k):
        return np.r_[np.zeros(k), x[: x.size - k]]

    def jac(x):
        # d y_sim / d b_k = u(n-k) / A,  d y_sim / d a_k = -y_sim_dev(n-k) / A,  d y_sim / d y0 = 1
        bb, aa, _ = unpack(x)
        if na and np.max(np.abs(np.roots(aa))) >= 1.0:
            return np.zeros((y.size, x.size))
        uf = signal.lfilter([1.0], aa, u)
        yf = signal.lfilter([1.0], aa, signal.lfilter(bb, aa, u))
        cols = [shifted(uf, k) for k in range(1, nb + 1)] + [-shifted(yf, k) for k in range(1, na + 1)]
        cols.append(np.ones(y.size))
        return -np.column_stack(cols) / scale

    r0 = resid(x0)
    if np.all(r0 == 1e3):  # unstable ARX start: nothing to refine from
        return np.asarray(b, float), np.asarray(a, float), float(y0)
    sol = least_squares(resid, x0, jac=jac, method="trf", x_scale="jac", max_nfev=max_nfev)
    if np.sum(sol.fun ** 2) < np.sum(r0 ** 2):
        bb, aa, yy = unpack(sol.x)
        return bb, aa, float(yy)
    return np.asarray(b, float), np.asarray(a, float), float(y0)


def nrmse_pct(y, y_hat) -> float:
    """``100 ||y - y_hat|| / ||y - mean(y)||``."""
    y = np.asarray(y, float)
    den = np.linalg.norm(y - y.mean())
    return float(100.0 * np.linalg.norm(y - np.asarray(y_hat, float)) / den) if den > 0 else float("nan")


def empirical_tf(u, y, fs_hz: float, nperseg: int | None = None):
    """Empirical transfer function ``csd(u, y) / welch(u)`` (H1 estimate) and the coherence.

    Returns ``(f_hz, h, coherence)``; Hann windows, 50 % overlap, ``nperseg`` default
    a power of two near N/8 (at most 4096).
    """
    from scipy import signal

    u = np.asarray(u, float) - np.mean(u)
    y = np.asarray(y, float) - np.mean(y)
    if nperseg is None:
        nperseg = int(min(4096, 2 ** np.floor(np.log2(max(u.size // 8, 64)))))
    f, puu = signal.welch(u, fs=fs_hz, nperseg=nperseg)
    _, puy = signal.csd(u, y, fs=fs_hz, nperseg=nperseg)
    _, coh = signal.coherence(u, y, fs=fs_hz, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = puy / puu
    return f, h, coh


def max_deviation_db(tf_a, tf_b, fs_hz: float, f_max_hz: float, f_min_hz: float = 0.0, n: int = 2001) -> float:
    """``max | 20 log10 |A| - 20 log10 |B| |`` over ``f_min_hz .. f_max_hz``."""
    f = np.linspace(f_min_hz, f_max_hz, n) / fs_hz
    return float(np.max(np.abs(20 * np.log10(np.abs(tf_response(tf_a, f)) / np.abs(tf_response(tf_b, f))))))


@dataclass
class IdentifyResult:
    """What :func:`identify` returns.

    ``model`` is the fitted :class:`~ilcrun.design.model.PlantModel` (DAC V -> sensor V);
    ``nominal`` the rig's nominal chain model for simulated rigs (else None);
    ``u, y`` the fitted segment (DAC V, sensor V) and ``y_sim`` the model's simulated
    output on it; ``f_hz, h_emp, coherence`` the empirical transfer function.
    """

    model: object
    run_path: Path | None
    fs_hz: float
    order: tuple
    method: str
    excitation: dict
    nrmse_pct: float
    nrmse_arx_pct: float
    u: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    y_sim: np.ndarray = field(repr=False)
    f_hz: np.ndarray = field(repr=False)
    h_emp: np.ndarray = field(repr=False)
    coherence: np.ndarray = field(repr=False)
    nominal: tuple | None = None
    clipped: int = 0
    saturated: int = 0
    warnings: list = field(default_factory=list)

    def deviation_db(self, f_max_hz: float, f_min_hz: float = 0.0) -> float | None:
        """Largest magnitude deviation (dB) of the fitted model from the nominal one up to ``f_max_hz``."""
        if self.nominal is None:
            return None
        return max_deviation_db(self.model.tf, self.nominal, self.fs_hz, f_max_hz, f_min_hz)

    def to_dict(self) -> dict:
        f_cmp = min(self.excitation["band_hz"][1], self.fs_hz / 2)
        out = {"model": self.model.to_dict(), "run": str(self.run_path) if self.run_path else None,
               "order": list(self.order), "method": self.method, "excitation": self.excitation,
               "nrmse_pct": self.nrmse_pct, "fit_pct": 100.0 - self.nrmse_pct,
               "nrmse_arx_pct": self.nrmse_arx_pct, "samples": int(self.u.size),
               "clipped": int(self.clipped), "saturated": int(self.saturated), "warnings": list(self.warnings)}
        if self.nominal is not None:
            out["nominal"] = {"b": [float(x) for x in self.nominal[0]], "a": [float(x) for x in self.nominal[1]]}
            out["max_deviation_db"] = {"f_max_hz": float(f_cmp), "db": self.deviation_db(f_cmp)}
        return out


def default_excitation(profile: dict, band_hz=None, amplitude_v=None, offset_v=None):
    """Band, amplitude and operating point defaults for a rig (see ``ilcrun identify --help``)."""
    fs = float(profile["fs_hz"])
    lo, hi = profile["limits"]["command_v"]
    if band_hz is None:
        band_hz = (min(1.0, 0.001 * fs), 0.45 * fs)
    if offset_v is None:
        offset_v = 0.5 * (lo + hi)
    if amplitude_v is None:
        amplitude_v = 0.1 * (hi - lo)
    return (float(band_hz[0]), float(band_hz[1])), float(amplitude_v), float(offset_v)


def _check_excitation(profile, band_hz, amplitude_v, offset_v, duration_s, settle_s):
    fs = float(profile["fs_hz"])
    f_lo, f_hi = band_hz
    if not 0 < f_lo < f_hi:
        raise ConfigError(f"--band needs 0 < F_LO < F_HI, got {f_lo:g} {f_hi:g} Hz")
    if f_hi > fs / 2:
        raise ConfigError(f"--band upper edge {f_hi:g} Hz is above the Nyquist frequency {fs / 2:g} Hz "
                          f"of rig '{profile['name']}'")
    if not amplitude_v > 0:
        raise ConfigError(f"--amplitude-v must be positive, got {amplitude_v:g}")
    lo, hi = profile["limits"]["command_v"]
    if offset_v - amplitude_v < lo or offset_v + amplitude_v > hi:
        raise ConfigError(f"excitation {offset_v:g} +- {amplitude_v:g} V leaves the command limits "
                          f"[{lo:g}, {hi:g}] V of rig '{profile['name']}'; lower --amplitude-v or move --offset-v")
    if not duration_s > settle_s:
        raise ConfigError(f"--duration-s must exceed the settle time {settle_s:g} s, got {duration_s:g}")
    if duration_s * fs > 5e6:
        raise ConfigError(f"--duration-s {duration_s:g} gives more than 5e6 samples at {fs:g} Hz")
    if duration_s * f_lo < 1.0:
        raise ConfigError(f"--duration-s {duration_s:g} s is shorter than one period of the lowest band "
                          f"frequency {f_lo:g} Hz")


def identify(rig, order, excitation: str = "chirp", band_hz=None, amplitude_v=None, offset_v=None,
             duration_s: float = 10.0, settle_s: float = 0.2, refine: bool = False, out=None, seed: int = 0,
             force: bool = True, period_s: float = 1.0, progress=None) -> IdentifyResult:
    """Identify a rig's small-signal model from one recorded excitation run.

    Parameters
    ----------
    rig : str
        Built-in rig profile name or path to a profile YAML.
    order : "nb,na" or (nb, na)
        Numerator taps (from z^-1) and poles.
    excitation : {"chirp", "multisine"}
    band_hz : (low, high), optional
        Excited band in Hz; default 1 Hz (0.001 fs if lower) to 0.45 fs.
    amplitude_v, offset_v : float, optional
        Excitation amplitude and operating point in DAC volts; default 10 % of the
        command span about its centre. Must stay inside ``limits.command_v``.
    duration_s, settle_s : float
        Record length, and the ramp-and-hold time before the excitation (not fitted).
    refine : bool
        Output-error refinement after ARX.
    out : path, optional
        Run file to write (default: a file in a temporary folder, removed afterwards).
    seed : int
        Seed of the run (sensor noise).
    progress : callable, optional
        Called as ``progress(done, total, step)`` before each step of the work (``step`` names
        it: "excitation run", "ARX fit", "output-error refinement", "frequency response") and
        as ``progress(total, total, "done")`` at the end.
    """
    import tempfile

    from ilcrun.config import resolve
    from ilcrun.design.model import PlantModel, nominal_model, profile_feedback
    from ilcrun.drivers.profile import load_profile
    from ilcrun.experiment import run_experiment
    from ilcrun.reader import open_run

    nb, na = parse_order(order)
    if excitation not in ("chirp", "multisine"):
        raise ConfigError(f"--excitation must be chirp or multisine, got '{excitation}'")
    profile, _ = load_profile(str(rig))
    if "limits" not in profile or "command_v" not in profile["limits"]:
        raise ConfigError(f"rig '{profile['name']}' (driver {profile.get('driver', 'sim')}) has no single command "
                          f"channel with command limits to excite: identify works on rigs driven through one DAC "
                          f"channel, as the sim driver's are (e.g. lee2008-12bit)")
    band_hz, amplitude_v, offset_v = default_excitation(profile, band_hz, amplitude_v, offset_v)
    _check_excitation(profile, band_hz, amplitude_v, offset_v, float(duration_s), float(settle_s))
    fs = float(profile["fs_hz"])
    travel = profile["stroke_um"]
    raw = {
        "name": f"identify-{profile['name']}",
        "description": f"{excitation} excitation for identification, order {nb},{na}",
        "seed": int(seed), "rig": str(rig),
        # The reference only scales the run's error metrics (not meaningful for an identification run):
        # one slow cycle over the rig's travel, so % of stroke reads as % of travel.
        "trajectory": {"kind": "sine", "frequency_hz": 1.0 / float(duration_s), "cycles": 1,
                       "stroke_um": float(abs(travel[1] - travel[0])) or 1.0, "offset_um": float(min(travel))},
        "iterations": 0,
        "controller": {"law": "excitation", "signal": excitation, "band_hz": list(band_hz),
                       "amplitude_v": amplitude_v, "offset_v": offset_v, "settle_s": float(settle_s),
                       "period_s": float(period_s)},
        "convergence": {"noise_floor_factor": None},
        "watchdog": {"rise_over_best": None, "rise_over_initial": None, "saturation_share": None},
    }
    cfg = resolve(raw, {}, "<identify>")
    steps = ["excitation run", "ARX fit", *(["output-error refinement"] if refine else []), "frequency response"]

    def step(name):
        if progress is not None:
            progress(steps.index(name) if name in steps else len(steps), len(steps), name)

    step("excitation run")
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="ilcrun-identify-")
        run_path = Path(tmp.name) / "identify.h5"
    else:
        run_path = Path(out)
    try:
        res = run_experiment(cfg, run_path, force=force)
        run = open_run(run_path)
        it = run.iterations[0]
        u_all, y_all = np.asarray(it.u, float), np.asarray(it.y, float)
        if res.status not in ("completed", "converged") or not (np.all(np.isfinite(u_all))
                                                                 and np.all(np.isfinite(y_all))):
            raise IdentificationStopped(f"the excitation run stopped ({res.status}: {res.stop_reason or 'non-finite values'}); "
                              f"lower --amplitude-v or the top of --band")
        clipped, saturated = int(it.metrics.get("clipped", 0)), int(it.metrics.get("saturated", 0))
    finally:
        if tmp is not None:
            tmp.cleanup()
    k0 = int(round(settle_s * fs))
    # Keep the last quarter of the hold (at rest at the operating point) so the deviation record starts at rest.
    k_fit = max(k0 - max(k0 // 4, 1), 0) if k0 else 0
    u = u_all[k_fit:] - offset_v
    y = y_all[k_fit:]
    step("ARX fit")
    b, a, c = fit_arx(u, y, nb, na)
    a_sum = float(np.sum(a))
    y0 = c / a_sum if abs(a_sum) > 1e-12 else float(np.mean(y[: max(k0 - k_fit, 1)]))
    y_arx = simulate(b, a, u, y0)
    nrmse_arx = nrmse_pct(y, y_arx) if np.all(np.isfinite(y_arx)) else float("inf")
    method = "arx"
    if refine:
        step("output-error refinement")
        b, a, y0 = refine_oe(u, y, b, a, y0)
        method = "arx+oe"
    y_sim = simulate(b, a, u, y0)
    err = nrmse_pct(y, y_sim) if np.all(np.isfinite(y_sim)) else float("inf")
    warnings = []
    if na and np.max(np.abs(np.roots(a))) >= 1.0:
        warnings.append("the fitted model is unstable (a pole on or outside the unit circle)")
    if not refine and err > 5.0:
        warnings.append(f"the ARX model simulates the record with {err:.1f} % NRMSE (equation-error bias under "
                        f"output noise); --refine usually removes it")
    if clipped:
        warnings.append(f"{clipped} command samples were clipped: the excitation left the command limits")
    if saturated:
        warnings.append(f"{saturated} samples saturated the amplifier or the ADC: lower --amplitude-v")
    step("frequency response")
    f_hz, h_emp, coh = empirical_tf(u, y, fs)
    exc = {"kind": excitation, "band_hz": list(band_hz), "amplitude_v": amplitude_v, "offset_v": offset_v,
           "duration_s": float(duration_s), "settle_s": float(settle_s), "seed": int(seed)}
    model = PlantModel(b=b, a=a, fs_hz=fs, name=f"{profile['name']}-{method.replace('+', '-')}-{nb}-{na}",
                       fit={"nrmse_pct": round(err, 4), "fit_pct": round(100 - err, 4), "method": method,
                            "order": [nb, na], "excitation": exc, "rig": profile["name"],
                            "run": None if out is None else str(run_path)},
                       source=str(run_path), feedback=profile_feedback(profile))
    nominal = nominal_model(profile) if profile["driver"] == "sim" else None
    step("done")
    return IdentifyResult(model=model, run_path=None if out is None else run_path, fs_hz=fs, order=(nb, na),
                          method=method, excitation=exc, nrmse_pct=err, nrmse_arx_pct=nrmse_arx, u=u, y=y,
                          y_sim=y_sim, f_hz=f_hz, h_emp=h_emp, coherence=coh, nominal=nominal,
                          clipped=clipped, saturated=saturated, warnings=warnings)


#: magnitudes below this (dB) do not pull the Bode plot's magnitude axis down (a notch, a zero at Nyquist)
BODE_FLOOR_DB = -120.0


def _bode_ylim(*mags_db, floor=BODE_FLOOR_DB):
    """Magnitude limits over the finite values above ``floor`` dB, with a 5 dB margin."""
    v = np.concatenate([np.ravel(m) for m in mags_db])
    v = v[np.isfinite(v) & (v > floor)]
    if not v.size:
        return floor, 0.0
    return max(float(v.min()), floor) - 5.0, float(v.max()) + 5.0


def plot_identification(result: IdentifyResult, path=None, band_hz=None):
    """Bode overlay of the empirical estimate, the fitted model and (simulated rigs) the nominal model.

    Parameters
    ----------
    result : IdentifyResult
    path : path, optional
        Where to write the figure (format from the extension); None writes nothing.
    band_hz : (low, high), optional
        The frequency span drawn; default the excited band (``result.excitation["band_hz"]``),
        capped at Nyquist. The models are evaluated and their phase unwrapped over this band
        only; the empirical points of coherence below 0.5 are drawn lighter. The magnitude axis
        spans the curves inside the band, values below -120 dB (:data:`BODE_FLOOR_DB`) left out.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` magnitude (dB), ``fig.axes[1]`` phase (deg), sharing the Hz axis.
    """
    from ilcrun.analysis.plots import _figure, _legend, _save

    fs = result.fs_hz
    lo, hi = band_hz if band_hz is not None else result.excitation["band_hz"]
    lo, hi = max(float(lo), fs * 1e-6), min(float(hi), fs / 2)
    f = np.geomspace(lo, hi, 800)
    keep = (result.f_hz >= lo) & (result.f_hz <= hi) & (result.f_hz > 0)
    fig = _figure((8.5, 7))
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    he = result.h_emp[keep]
    fe = result.f_hz[keep]
    coh = np.asarray(result.coherence)[keep] if np.size(result.coherence) == np.size(result.f_hz) else np.ones(fe.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        mag_e = 20 * np.log10(np.abs(he))
    ph_e = np.degrees(np.unwrap(np.angle(he))) if he.size else he.real
    good = coh >= 0.5
    mags, phases = [mag_e[good]], [ph_e[good]]
    for sel, alpha, label in ((good, 1.0, "empirical csd/welch"), (~good, 0.3, "empirical, coherence < 0.5")):
        if np.any(sel):
            ax_m.semilogx(fe[sel], mag_e[sel], ".", ms=3, color="0.45", alpha=alpha, label=label)
            ax_p.semilogx(fe[sel], ph_e[sel], ".", ms=3, color="0.45", alpha=alpha)
    curves = [("fitted " + result.method, result.model.tf, "C0", "-")]
    if result.nominal is not None:
        curves.append(("nominal (rig chain)", result.nominal, "C3", "--"))
    for label, tf, color, ls in curves:
        h = tf_response(tf, f / fs)
        with np.errstate(divide="ignore"):
            mag = 20 * np.log10(np.abs(h))
        mags.append(mag)
        ax_m.semilogx(f, mag, ls, color=color, lw=1.5, label=label)
        phases.append(np.degrees(np.unwrap(np.angle(h))))
        ax_p.semilogx(f, phases[-1], ls, color=color, lw=1.5, label=label)
    out_u = getattr(result.model, "output_units", "V (sensor)")
    in_u = getattr(result.model, "input_units", "V (DAC)")
    ax_m.set_ylabel(f"magnitude [dB re 1 {out_u} / {in_u}]")
    ax_m.set_ylim(*_bode_ylim(*mags))
    ph = np.concatenate(phases)
    ph = ph[np.isfinite(ph)]
    if ph.size:                                  # the curves and the coherent points, not the noise
        pad = max(10.0, 0.05 * float(ph.max() - ph.min()))
        ax_p.set_ylim(float(ph.min()) - pad, float(ph.max()) + pad)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_p.set_xlim(lo, hi)
    ax_m.set_title(f"Identification, order {result.order[0]},{result.order[1]}, {result.method}: "
                   f"NRMSE {result.nrmse_pct:.2f} %, band {lo:g}-{hi:g} Hz")
    for ax in (ax_m, ax_p):
        ax.grid(alpha=0.3, which="both")
    _legend(ax_m)
    return _save(fig, path)
