"""Design of norm-optimal ILC: the predicted convergence rate and the robustness margins.

The law (``ilcrun.controllers.norm_optimal``; Amann, Owens & Rogers 1996) takes, at each
iteration, the input that minimises

    J(u_{k+1}) = ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2 + ||u_{k+1}||_S^2,
    e_{k+1} = e_k - G (u_{k+1} - u_k),

with ``G`` the lifted (N x N, lower-triangular Toeplitz) learning model ``S P`` of the rig
(:func:`~ilcrun.controllers.norm_optimal.process_model`). Here the weights are scalars
``q, r > 0, s >= 0``; the stationarity condition is

    (q G^T G + r + s) u_{k+1} = q G^T (e_k + G u_k) + r u_k

(Amann, Owens & Rogers 1996, eq. 13 with the input weight S added, as
:mod:`ilcrun.controllers.norm_optimal` solves it).

The predicted rate (lifted, on the model)
-----------------------------------------
On an exact model the error obeys ``e_k = y_d - G u_k``, so the update is affine in ``e_k``;
its linear part, which sets how fast ``e_k`` approaches its limit ``e_inf``, is

    L = r (q G G^T + r + s)^-1 = r/(r + s) * E0,   E0 e = e - G u(e),

where ``u(e)`` is one update from ``u_k = 0`` (``norm_optimal_step(sys, e, 0)``). Both follow
from the stationarity condition: ``u(e) = q (q G^T G + r + s)^-1 G^T e`` gives
``E0 = (r + s) (q G G^T + r + s)^-1``, and ``u_{k+1} - u_inf = (q G^T G + r + s)^-1 r
(u_k - u_inf)`` with ``e_k - e_inf = -G (u_k - u_inf)``: with the SVD ``G = U Sigma V^T``
(rows the input reaches, full row rank) both give ``e_{k+1} - e_inf = U diag(r / (r + s +
q sigma_i^2)) U^T (e_k - e_inf) = L (e_k - e_inf)``.
``L`` is symmetric, with eigenvalues ``r / (r + s + q sigma_i^2)`` (``sigma_i`` the singular
values of ``G``), so

    ||e_{k+1} - e_inf||_Q <= ||L|| ||e_k - e_inf||_Q,   ||L|| = r / (r + s + q sigma_min(G)^2)

(for a scalar Q, the Q-norm is sqrt(q) times the 2-norm and the ratio is the same). With
``s = 0``, ``e_inf = 0`` on the learnable samples and ``L`` is the error map itself
(Amann, Owens & Rogers 1996, monotone convergence ``||e_{k+1}|| <= ||e_k||``). With
``s > 0`` the iteration converges to a nonzero ``e_inf`` (the S term trades error for
input size): ``||L||`` is then the rate at which the *difference to that limit* shrinks,
at most ``r/(r + s)`` whatever the model; the report says so.

A strictly proper model (``d`` leading zero Markov parameters) cannot change the first
``d`` error samples: ``L`` leaves them alone (eigenvalue 1). The rate is reported on the
other ``N - d`` samples, where learning acts.

``||L||`` is found without forming ``G`` or ``L``: :func:`lifted_rate` hands the operator
``e -> L e`` (one O(N n^2) Riccati solve of the law and one causal filtering by ``G``) to
``scipy.sparse.linalg.eigsh``, the implicitly restarted Lanczos method (a Krylov-space
acceleration of the power iteration). Measured on Lee's Gp, N = 2500, q = 1, r = 1e-3
(``||L|| = 0.90580``): plain power iteration is 1.1e-4 low after 2000 operator
applications (the spectrum of ``L`` is dense just below its top), Lanczos 4e-11 low after
600 (tol 1e-6, 40 Lanczos vectors). A Ritz value never exceeds the largest eigenvalue, so
the estimate approaches ``||L||`` from below.

The long-trial (frequency-domain) view, and the robustness margins
-----------------------------------------------------------------
For a long trial, ``G`` acts per frequency as ``G(e^{jw})`` and the update is, with
``g = q |G(e^{jw})|^2`` and ``m = g + r + s``,

    u_{k+1}(w) = u_k(w) + (q G*(w) e_k(w) - s u_k(w)) / m.

Multiplicative model error (derived here for the scalar-weight law; the structure is
that of Owens, Hatonen & Daley 2009, "Robust monotone gradient-based discrete-time
iterative learning control", Int. J. Robust Nonlinear Control 19(6), 634-661, and
D. H. Owens 2016, "Iterative Learning Control: an Optimization Paradigm", Springer,
on norm-optimal ILC under a multiplicative uncertainty ``G_true = U G``). Let the true
learning model be ``G_true = G (1 + Delta)``. Then ``e_k = y_d - G_true u_k`` and
``u_k(w) - u_inf(w)`` and ``e_k(w) - e_inf(w)`` are multiplied each iteration by

    lambda(w) = 1 - (g (1 + Delta) + s) / m = r/m - (g/m) Delta(w).

The per-frequency error modulus decreases, and so (Parseval) the error norm decreases
monotonically, iff ``|lambda(w)| < 1`` at every frequency:

    |Delta(w) - r/g| < 1 + (r + s)/g             (a disk in the Delta plane)

* **Radius** (an error of any phase): the largest disk about 0 inside it has radius
  ``1 + s/g``: ``|Delta(w)| < 1 + s / (q |G(w)|^2)`` keeps the update monotone. With
  ``s = 0`` this is 1 at every frequency, for every ``q, r``: norm-optimal ILC tolerates a
  model error of any phase as long as it is smaller than the model itself.
* **Phase margin** (``|1 + Delta| = 1``, a phase error phi): ``|lambda|^2 = (1 - b)^2 +
  a^2 - 2 a (1 - b) cos(phi) < 1`` with ``a = g/m``, ``b = s/m``:
  ``cos(phi) > ((1 - b)^2 + a^2 - 1) / (2 a (1 - b))``; for ``s = 0``, ``cos(phi) > a/2``.
  At least 60 degrees, 90 where ``q |G|^2 << r`` (there learning is slow).
* **Gain margin** (real Delta): ``-1 - s/g < Delta < 1 + (2 r + s)/g``: the true gain may be
  up to ``2 + (2 r + s) / (q |G|^2)`` times the model's (at least 6 dB) and must keep its
  sign (``s = 0``).

The nominal factor ``r / m`` is how much of the error at ``w`` is left after one iteration
(``|lambda|`` at ``Delta = 0``), and ``s / (g + s)`` is the share of the error at ``w``
that remains in the limit for ``s > 0`` (``e_inf(w) = s / (q |G|^2 + s) y_d(w)``).
These long-trial numbers ignore the trial's ends; the lifted ``||L||`` does not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["design_norm_optimal", "NormOptimalDesign", "LiftedRate", "model_error_factor", "learning_model_tf", "relative_degree", "lifted_rate",
           "frequency_margins", "norm_optimal_design"]


def learning_model_tf(sys):
    """``(b, a)`` in z^-1 of a SISO discrete ``scipy.signal.StateSpace`` (``scipy.signal.ss2tf``)."""
    from scipy import signal

    num, den = signal.ss2tf(sys.A, sys.B, sys.C, sys.D)
    return np.asarray(num, dtype=float).ravel(), np.asarray(den, dtype=float).ravel()


def relative_degree(sys) -> int:
    """Number ``d`` of leading zero Markov parameters of ``sys`` (``D, CB, CAB, ...``)."""
    A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (sys.A, sys.B, sys.C, sys.D))
    h = [float(D[0, 0])]
    x = B
    for _ in range(A.shape[0]):
        h.append(float((C @ x)[0, 0]))
        x = A @ x
    h = np.abs(np.array(h))
    nz = np.flatnonzero(h > 1e-12 * max(h.max(), 1e-300))
    return int(nz[0]) if nz.size else len(h)


@dataclass
class LiftedRate:
    """Result of :func:`lifted_rate`: ``rate = ||L||`` on samples ``delay .. N-1``."""

    rate: float
    e0_norm: float
    converged: bool
    applications: int
    n_samples: int
    delay: int

    def to_dict(self) -> dict:
        return {"rate": float(self.rate), "e0_norm": float(self.e0_norm), "converged": bool(self.converged),
                "applications": int(self.applications), "n_samples": int(self.n_samples), "delay": int(self.delay)}


def lifted_rate(sys, n_samples: int, q: float, r: float, s: float = 0.0, *, tol: float = 1e-6,
                max_iter: int = 2000, seed: int = 0) -> LiftedRate:
    """``||L||`` of the model-exact error update, by Lanczos on the O(N) operator (module docstring).

    ``L e = r/(r + s) (e - G norm_optimal_step(sys, e, 0))`` on the samples ``d .. N-1``
    (``d`` = :func:`relative_degree`); each application is one Riccati solve of the law
    and one ``lifted_apply`` (``G u`` from rest): no N x N array. ``e0_norm`` is ``||E0||`` (the rate of ``s = 0``
    with ``r + s`` in place of ``r``), ``rate = r/(r + s) e0_norm``. ``converged`` is
    False when ARPACK stopped at ``max_iter`` restarts; the rate is then its best Ritz value
    (a lower bound).

    Parameters
    ----------
    sys : scipy.signal.StateSpace (discrete)
        The learning model, as :func:`~ilcrun.controllers.norm_optimal.process_model` gives it.
    n_samples : int
        Trial length N.
    q, r, s : float
        Scalar weights of the cost, ``q, r > 0``, ``s >= 0``.
    tol, max_iter, seed
        ARPACK's relative tolerance and restart cap; seed of the start vector.
    """
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigsh

    from ilcrun.controllers.norm_optimal import lifted_apply, norm_optimal_step

    n = int(n_samples)
    d = relative_degree(sys)
    m = n - d
    if m < 3:
        raise ValueError(f"the trial of {n} samples leaves fewer than 3 samples after the model's delay of {d}")
    count = [0]
    zeros = np.zeros(n)

    def e0(x):
        count[0] += 1
        e = np.zeros(n)
        e[d:] = np.ravel(x)
        du = norm_optimal_step(sys, e, zeros, q=q, r=r, s=s)
        return (e - lifted_apply(sys, du))[d:]

    op = LinearOperator((m, m), matvec=e0, dtype=float)
    v0 = np.random.default_rng(seed).standard_normal(m)
    try:
        val = float(eigsh(op, k=1, which="LA", v0=v0, tol=tol, ncv=min(m, 40), maxiter=max_iter,
                          return_eigenvectors=False)[0])
        converged = True
    except ArpackNoConvergence as exc:
        val = float(np.max(exc.eigenvalues)) if len(exc.eigenvalues) else float("nan")
        converged = False
    return LiftedRate(rate=r / (r + s) * val, e0_norm=val, converged=converged, applications=count[0],
                      n_samples=n, delay=d)


def frequency_margins(g_resp, q: float, r: float, s: float = 0.0) -> dict:
    """Long-trial factor and robustness margins per frequency (module docstring), from ``G(e^{jw})``.

    Returns arrays over the frequencies of ``g_resp``: ``factor`` = r/(q|G|^2 + r + s),
    ``radius`` = 1 + s/(q|G|^2) (largest |Delta| of any phase), ``phase_margin_deg``,
    ``gain_margin`` (the largest true/model gain ratio, ``2 + (2r + s)/(q|G|^2)``) and
    ``limit_fraction`` = s/(q|G|^2 + s). Where ``G = 0`` the radius and gain margin are inf.
    """
    g = q * np.abs(np.asarray(g_resp)) ** 2
    m = g + r + s
    a, b = g / m, s / m
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(g > 0, 1.0 + s / g, np.inf)
        gain = np.where(g > 0, 2.0 + (2.0 * r + s) / g, np.inf)
        cos_min = np.where(g > 0, ((1 - b) ** 2 + a ** 2 - 1) / (2 * a * (1 - b)), -1.0)
        limit = np.where(g + s > 0, s / (g + s), 0.0)
    phase = np.degrees(np.arccos(np.clip(cos_min, -1.0, 1.0)))
    return {"factor": r / m, "radius": radius, "phase_margin_deg": phase, "gain_margin": gain,
            "limit_fraction": limit}


def model_error_factor(g_model, g_true, q: float, r: float, s: float = 0.0):
    """``|lambda(w)|`` of the long-trial update designed on ``g_model`` running on ``g_true``.

    ``Delta = g_true / g_model - 1`` and ``lambda = r/m - (g/m) Delta`` (module docstring):
    below 1 at every frequency, the update on the true system converges monotonically.
    Returns ``(abs_lambda, delta)``.
    """
    gm = np.asarray(g_model, dtype=complex)
    g = q * np.abs(gm) ** 2
    m = g + r + s
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(gm != 0, np.asarray(g_true, dtype=complex) / gm - 1.0, 0.0)
    return np.abs(r / m - g / m * delta), delta


def _band_min(f_hz, values, band):
    keep = (f_hz >= band[0]) & (f_hz <= band[1])
    k = np.flatnonzero(keep)[int(np.argmin(values[keep]))]
    return float(values[k]), float(f_hz[k])


def _band_max(f_hz, values, band):
    keep = (f_hz >= band[0]) & (f_hz <= band[1])
    k = np.flatnonzero(keep)[int(np.argmax(values[keep]))]
    return float(values[k]), float(f_hz[k])


def _num(x):
    """A float for JSON: None for inf / nan."""
    x = float(x)
    return x if np.isfinite(x) else None


@dataclass
class NormOptimalDesign:
    """One weight set of :func:`norm_optimal_design`: the lifted rate and the long-trial margins.

    ``lifted`` is the :class:`LiftedRate`; the arrays are over ``f_hz``
    (:func:`frequency_margins`); the ``*_min`` / ``factor_max`` pairs are (value, f_hz)
    over ``band_hz``.
    """

    q: float
    r: float
    s: float
    lifted: LiftedRate
    f_hz: np.ndarray
    g_mag: np.ndarray
    margins: dict
    band_hz: tuple
    factor_max: tuple = field(default=(np.nan, np.nan))
    radius_min: tuple = field(default=(np.nan, np.nan))
    phase_margin_min_deg: tuple = field(default=(np.nan, np.nan))
    gain_margin_min: tuple = field(default=(np.nan, np.nan))

    def to_dict(self, curves: bool = True) -> dict:
        out = {"q": self.q, "r": self.r, "s": self.s, **self.lifted.to_dict(),
               "linear_part_only": bool(self.s > 0),
               "factor_max": {"value": _num(self.factor_max[0]), "f_hz": self.factor_max[1]},
               "radius_min": {"value": _num(self.radius_min[0]), "f_hz": self.radius_min[1]},
               "phase_margin_min_deg": {"value": _num(self.phase_margin_min_deg[0]),
                                        "f_hz": self.phase_margin_min_deg[1]},
               "gain_margin_min": {"value": _num(self.gain_margin_min[0]), "f_hz": self.gain_margin_min[1]}}
        if curves:
            out["curves"] = {k: [_num(x) for x in v] for k, v in self.margins.items()}
        return out


def norm_optimal_design(sys, fs_hz: float, n_samples: int, q: float, r: float, s: float = 0.0, *,
                        band_hz=None, n_freq: int = 2048, tol: float = 1e-6, max_iter: int = 2000,
                        seed: int = 0) -> NormOptimalDesign:
    """Predicted rate (:func:`lifted_rate`) and margins (:func:`frequency_margins`) of one weight set.

    Parameters
    ----------
    sys : scipy.signal.StateSpace (discrete)
        The learning model ``S P``.
    fs_hz : float
        Sample rate.
    n_samples : int
        Trial length N of the lifted rate.
    q, r, s : float
        Scalar weights.
    band_hz : (lo, hi), optional
        Band of the minima / maximum (default 0 ... fs/2).
    n_freq : int
        Frequencies on [0, fs/2] (log-spaced above fs/N, plus 0).
    """
    if not (q > 0 and r > 0 and s >= 0):
        raise ValueError(f"the weights need q > 0, r > 0, s >= 0, got q = {q:g}, r = {r:g}, s = {s:g}")
    fs = float(fs_hz)
    band = (0.0, fs / 2) if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
    f_lo = fs / max(int(n_samples), 2)
    if 0 < band[0] < f_lo:
        f_lo = band[0]
    f_hz = np.unique(np.r_[0.0, np.geomspace(f_lo, fs / 2, int(n_freq) - 1), [x for x in band if x > 0]])
    from ilcrun.design._tf import tf_response

    resp = tf_response(learning_model_tf(sys), f_hz / fs)
    mg = frequency_margins(resp, q, r, s)
    lifted = lifted_rate(sys, n_samples, q, r, s, tol=tol, max_iter=max_iter, seed=seed)
    return NormOptimalDesign(
        q=float(q), r=float(r), s=float(s), lifted=lifted, f_hz=f_hz, g_mag=np.abs(resp), margins=mg, band_hz=band,
        factor_max=_band_max(f_hz, mg["factor"], band), radius_min=_band_min(f_hz, mg["radius"], band),
        phase_margin_min_deg=_band_min(f_hz, mg["phase_margin_deg"], band),
        gain_margin_min=_band_min(f_hz, mg["gain_margin"], band))


def design_norm_optimal(rig=None, model=None, *, q: float = 1.0, r=(1e-3,), s: float = 0.0, samples=None,
                        band_hz=None, tol: float = 1e-6, max_iter: int = 2000, against_chain: bool = False,
                        out_dir="design", no_plots: bool = False):
    """``ilcrun design norm-optimal``: the predicted rate and the margins of norm-optimal ILC, per weight set.

    For each ``r`` (with the one ``q`` and ``s``): ``||L||`` of the model-exact error update
    by Lanczos on the O(N) update of the law (:func:`lifted_rate`), and the long-trial factor
    and robustness margins against a multiplicative model error (:func:`frequency_margins`),
    with their extremes over ``band_hz``. The learning model is the one the law uses:
    ``S P`` of the rig's (or model file's) plant and fixed feedback
    (:func:`~ilcrun.controllers.norm_optimal.process_model`).

    Parameters
    ----------
    rig, model
        The plant and its feedback C_fb (:func:`ilcrun.design.report.design_model`).
    q, s : float
        Weights of the error and of the input (scalars, ``q > 0``, ``s >= 0``).
    r : float or sequence of float
        Weight(s) of the input change (``> 0``), one design each.
    samples : int, optional
        Trial length N of the lifted rate (default: one second, ``fs_hz`` samples).
    band_hz : (lo, hi), optional
        Band of the minima and maxima (default 0 ... fs/2).
    tol, max_iter
        ARPACK's tolerance and restart cap of :func:`lifted_rate`.
    against_chain : bool
        With ``rig``: also run each design, in the long-trial view, on the rig's simulated
        chain (its nominal small-signal model, :func:`ilcrun.design.nominal_model`, under
        the same C_fb) instead of the model: ``Delta = chain / model - 1`` and the factor
        ``|lambda(w)|`` of :func:`model_error_factor`, its maximum over all frequencies
        (``chain`` in each design's JSON). Hysteresis, limits and noise are left out.
    out_dir : path
        Folder of ``norm-optimal.json`` and ``norm-optimal-margins.png``.
    no_plots : bool
        Write only the JSON.

    Returns
    -------
    DesignReport
    """
    from ilcrun.controllers.norm_optimal import process_model
    from ilcrun.design.report import DesignReport, _model_dict, _out_dir, _write_json, design_model
    from ilcrun.errors import ConfigError

    m = design_model(rig, model)
    if m.fs_hz is None:
        raise ConfigError("the model has no sample rate (fs_hz)")
    fs = float(m.fs_hz)
    rs = [float(x) for x in np.atleast_1d(r)]
    if not rs:
        raise ConfigError("give at least one --r")
    if not q > 0 or any(not x > 0 for x in rs) or not s >= 0:
        raise ConfigError(f"the weights need --q > 0, --r > 0 and --s >= 0, got q = {q:g}, "
                          f"r = {' '.join(f'{x:g}' for x in rs)}, s = {s:g}")
    n = int(round(fs)) if samples is None else int(samples)
    if band_hz is not None:
        lo, hi = float(band_hz[0]), float(band_hz[1])
        if not 0 <= lo < hi <= fs / 2:
            raise ConfigError(f"--band-hz needs 0 <= LO < HI <= {fs / 2:g} Hz (Nyquist), got {lo:g} {hi:g}")
        band_hz = (lo, hi)
    fb = m.feedback
    sys = process_model({"b": list(m.b), "a": list(m.a)}, None if fb is None else (fb[0], fb[1]), fs)
    d = relative_degree(sys)
    if n - d < 3:
        raise ConfigError(f"--samples {n} leaves fewer than 3 samples after the model's delay of {d}")
    designs = [norm_optimal_design(sys, fs, n, q, x, s, band_hz=band_hz, tol=tol, max_iter=max_iter) for x in rs]
    chain = None
    if against_chain:
        from ilcrun.design._tf import tf_response
        from ilcrun.design.model import nominal_model
        from ilcrun.drivers.profile import load_profile

        if not rig:
            raise ConfigError("--against-chain needs --rig PROFILE (a simulated rig's chain to compare the model with)")
        cb, ca = nominal_model(load_profile(rig)[0])
        ctrl = process_model({"b": list(cb), "a": list(ca)}, None if fb is None else (fb[0], fb[1]), fs)
        f_hz = designs[0].f_hz
        g_true = tf_response(learning_model_tf(ctrl), f_hz / fs)
        g_model = tf_response(learning_model_tf(sys), f_hz / fs)
        chain = []
        for x in designs:
            lam, delta = model_error_factor(g_model, g_true, q, x.r, s)
            k = int(np.argmax(lam))
            chain.append({"factor_max": float(lam[k]), "f_hz": float(f_hz[k]), "delta_abs": float(abs(delta[k])),
                          "monotone": bool(lam[k] < 1), "curves": {"factor": lam.tolist(),
                                                                    "delta_abs": np.abs(delta).tolist()}})
    out = _out_dir(out_dir)
    plots = []
    if not no_plots:
        from ilcrun.design.plots import plot_norm_optimal_margins

        plot_norm_optimal_margins(designs, fs, n, out / "norm-optimal-margins.png",
                                  chain=None if chain is None else [c["curves"]["factor"] for c in chain])
        plots.append(str(out / "norm-optimal-margins.png"))
    spb, spa = learning_model_tf(sys)
    json_path = out / "norm-optimal.json"
    first = designs[0]
    data = {"model": _model_dict(m),
            "feedback": None if fb is None else {"b": [float(x) for x in fb[0]], "a": [float(x) for x in fb[1]]},
            "learning_model": {"b": [float(x) for x in spb], "a": [float(x) for x in spa],
                               "order": int(np.atleast_2d(sys.A).shape[0]), "delay": d},
            "fs_hz": fs, "n_samples": n, "band_hz": list(first.band_hz),
            "f_hz": first.f_hz.tolist(), "g_mag": first.g_mag.tolist(),
            "designs": [x.to_dict() for x in designs], "files": {"json": str(json_path), "plots": plots}}
    for k, c in enumerate(chain or []):
        data["designs"][k]["chain"] = c
    _write_json(json_path, data)
    band = first.band_hz
    lines = [f"model    {m.source}, fs = {fs:g} Hz; C_fb: {'none' if fb is None else 'order ' + str(len(fb[1]) - 1)}; "
             f"learning model S P of order {data['learning_model']['order']}, delay {d} sample{'s' * (d != 1)}",
             f"trial    N = {n} samples ({n / fs:g} s); margins over {band[0]:g} ... {band[1]:g} Hz",
             f"{'q':>8} {'r':>9} {'s':>9} {'||L||':>9} {'max r/m':>8} {'|Delta| <':>10} "
             f"{'phase margin':>22}  {'gain margin':>26}"]

    def at(pair, fmt, unit=""):
        v, f = pair
        return ("unbounded" if not np.isfinite(v) else format(v, fmt) + unit) + f" at {f:.4g} Hz"

    for x in designs:
        gm = x.gain_margin_min[0]
        gm_txt = (f"{gm:.3f}x ({20 * np.log10(gm):.2f} dB) at {x.gain_margin_min[1]:.4g} Hz"
                  if np.isfinite(gm) else "unbounded")
        lines.append(f"{x.q:>8g} {x.r:>9g} {x.s:>9g} {x.lifted.rate:>9.6f} {x.factor_max[0]:>8.4f} "
                     f"{x.radius_min[0]:>10.3f} {at(x.phase_margin_min_deg, '.1f', ' deg'):>22}  {gm_txt:>26}"
                     + ("" if x.lifted.converged else "  (Lanczos not converged: ||L|| is a lower bound)"))
    for x, c in zip(designs, chain or []):
        lines.append(f"chain    r = {x.r:g} on the rig's simulated chain: |lambda| up to {c['factor_max']:.4g} at "
                     f"{c['f_hz']:.4g} Hz (|Delta| = {c['delta_abs']:.3g} there): "
                     + ("monotone" if c["monotone"] else "DIVERGES there"))
    lines.append(f"||L||    lifted rate of the model-exact error, ||e_(k+1) - e_inf|| <= ||L|| ||e_k - e_inf|| on "
                 f"samples {d}..{n - 1} (Lanczos on the O(N) update, {designs[-1].lifted.applications} applications "
                 f"for the last)")
    if s > 0:
        lines.append(f"s > 0    the error converges to a nonzero limit (share s/(q|G|^2 + s) of the reference at "
                     f"each frequency): ||L|| is the rate of the linear part, at most r/(r + s)")
    lines.append("margins  long trial, multiplicative error G_true = G (1 + Delta): max r/m = slowest frequency's "
                 "factor; |Delta| < radius (any phase), phase margin (|1 + Delta| = 1), gain margin (largest "
                 "true/model gain)")
    lines.append(f"wrote    {json_path}" + (f" and {len(plots)} plot in {out}" if plots else ""))
    return DesignReport(data, "\n".join(lines), [str(json_path), *plots])
