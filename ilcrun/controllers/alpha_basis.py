"""Alpha-domain ILC with basis functions (Aarnoudse 2019, ch. 3; Algorithm 5.2).

Per iteration ``j``:

1. the error record ``e = y_d - y`` (eq. 3.3) is split into whole steps and
   re-zeroed at the start of each step (Assumption 2.1; see
   :mod:`ilcrun.controllers.waveform_enhancement`);
2. each step's error, sampled at iteration-varying, possibly non-equidistant
   angles (eq. 1.2), is fitted on the basis (Theorem 3.5, eq. 3.41,
   ``theta_e = (psi psi^T)^-1 psi e``), after checking that the sampled basis
   matrix has full column rank (section 3.5.4 suggests checking it every fit);
   a rank-deficient matrix raises :class:`RankDeficientBasisError`;
3. the step fits are averaged (Algorithm 5.2, remark in 5.1.2); steps sampled at
   the same angles (to :data:`SAME_ANGLE_RAD`) share one sampled basis matrix and its
   factors (:func:`same_angle_groups`);
4. the parameters follow the norm-optimal update of Theorem 3.3 (eq. 3.11):
   ``theta_u <- Q_psi theta_u + L_psi theta_e`` with ``Q_psi, L_psi`` from the
   weights ``W_e, W_u, W_du`` (scalars or functions of alpha);
5. the next input ``u = psi^T theta_u`` (eq. 3.4) is sampled on the next task's
   angles and split into the two shear waveforms (eq. 5.1).

``gamma = sigma_max(Q_psi - L_psi h0)`` (eq. 3.33) is reported in the state,
with ``rho``, the spectral radius. Theorem 3.4 claims ``gamma < 1`` whenever
``W_e`` or ``W_u`` is positive everywhere and the basis is linearly independent;
that holds for scalar weights, while for weight functions only ``rho < 1`` is
guaranteed (see :func:`convergence_spectral_radius`).

Contract: the runner's (:mod:`ilcrun.controllers.base`), ``start(task) ->
state`` and ``update(state, task, record, next_task) -> state``; ``task.extras``
has ``alpha`` [rad] per sample and ``c_r_m_per_rad`` (a ``drive`` config
section), and the law forms ``e = c_r alpha - y`` from the measured position
``record.y`` (converted to m). ``state`` holds numpy arrays and floats only;
``state["u_ff"]`` is the combined compensating input [V] per sample of the next
task, ``state["s_comp1"]``/``["s_comp2"]`` the shear waveforms (per-channel
feedforward ``shear1``, ``shear2`` with ``enhancement``).

Before the first trial (:meth:`AlphaBasisILC.preflight`) every step of every
planned task is checked to have at least as many samples as basis functions,
and the step with the fewest samples to give a full-rank basis matrix; the rank
check then runs on every step of every iteration.
"""

from __future__ import annotations

import numpy as np

from ilcrun.bases import RBF_KINDS, RBFBasis, gram_matrix, make_basis
from ilcrun.config.schema import Field, Section
from ilcrun.controllers.base import LearningLaw, Record, Task
from ilcrun.controllers.waveform_enhancement import (SAME_ANGLE_RAD, relative_alpha,  # noqa: F401
                                                     same_angle_groups, split_compensation, step_windows,
                                                     window_error)
from ilcrun.errors import ConfigError, IlcrunError

#: Nominal shear gain h0 = G = 1 / 1.67e8 m/V (section 5.1).
H0_M_PER_V = 1.0 / 1.67e8


class RankDeficientBasisError(IlcrunError, ValueError):
    """The sampled basis matrix of a step does not have full column rank (Theorem 3.5)."""


def fit_error(basis, alpha, e, where: str | None = None):
    """Least-squares basis fit of one step's sampled error (Theorem 3.5, eq. 3.41).

    Returns ``(theta_e, rank, residual_rms)``. Raises
    :class:`RankDeficientBasisError` if ``psi_bar^T`` (``n_samples x M``) has rank
    below ``M`` - e.g. more basis functions than samples in the step - since then
    the fit is not unique and is meaningless between the samples.
    """
    a = np.asarray(alpha, dtype=float).reshape(-1)
    e = np.asarray(e, dtype=float).reshape(-1)
    P = basis(a)
    n, m = P.shape
    if n < m:
        raise RankDeficientBasisError(
            f"{m} basis functions but only {n} samples in a step: the fit of Theorem 3.5 is not "
            f"unique; lower the drive frequency (samples per step = fs / f) or use fewer functions",
            where=where)
    G_inv = step_factors(P)
    if G_inv is not None:
        theta, resid = csne_fit(P, e, G_inv)
        return theta, m, float(np.sqrt(np.mean(resid**2)))
    u_, s, vt = np.linalg.svd(P, full_matrices=False)
    tol = s[0] * max(n, m) * np.finfo(float).eps if s.size else 0.0
    rank = int(np.sum(s > tol))
    if rank < m:
        raise RankDeficientBasisError(
            f"sampled basis matrix ({n} samples x {m} functions) has rank {rank} < {m}: the samples "
            f"of this step do not separate the basis functions (e.g. centres without nearby samples "
            f"or too large a shape factor); the least-squares fit is not unique",
            where=where)
    theta = vt.T @ ((u_.T @ e) / s)
    resid = e - P @ theta
    return theta, rank, float(np.sqrt(np.mean(resid**2)))


def step_factors(P, max_condition: float = 2e6):
    """``G_inv = (P^T P)^-1`` of a sampled basis matrix ``P`` for :func:`csne_fit`, or None when ``P`` is too ill-conditioned.

    ``R = chol(P^T P)`` and ``G_inv = R^-1 R^-T`` (``R^-1`` by LAPACK's triangular inverse). The singular values of ``R`` (those of ``P``) decide: below
    ``sigma_max / max_condition``, or a failed Cholesky, and the caller takes the SVD of ``P``
    and its exact rank test instead (where the squared condition number of the normal
    equations makes them unreliable; the 30 inverse quadratic RBFs of a step have ``cond ~
    8e5``).
    """
    from scipy.linalg.lapack import dtrtri

    try:
        R = np.linalg.cholesky(P.T @ P).T
    except np.linalg.LinAlgError:
        return None
    sv = np.linalg.svd(R, compute_uv=False)
    if not np.all(np.isfinite(sv)) or sv[-1] <= sv[0] / max_condition:
        return None
    Ri, info = dtrtri(R, lower=0)
    if info != 0:
        return None
    return Ri @ Ri.T


def csne_fit(P, e, G_inv, refinements: int = 2):
    """Corrected semi-normal equations of one step with a given ``G_inv = (P^T P)^-1`` (eq. 3.41).

    ``theta = G_inv P^T e``, then ``refinements`` steps ``theta += G_inv P^T (e - P
    theta)`` (Bjorck's corrected semi-normal equations) with the factors of :func:`step_factors`.
    Each step shrinks the error of the plain normal equations by about ``eps cond(P)^2`` (< 1e-3
    below its ``max_condition``), so two steps reach the rounding floor ``eps cond(P)`` of a QR
    or SVD solution (tests compare with the SVD). Returns ``(theta, residual)``.
    """
    theta = G_inv @ (P.T @ e)
    r = e - P @ theta
    for _ in range(int(refinements)):
        theta = theta + G_inv @ (P.T @ r)
        r = e - P @ theta
    return theta, r


def _weight_value(w, a):
    return np.full(np.shape(a), float(w)) if np.isscalar(w) else np.asarray(w(a), dtype=float)


def norm_optimal_filters(basis, h0: float, W_e=1.0, W_u=0.0, W_du=0.0, n_quad: int = 4001):
    """``(Q_psi, L_psi)`` of Theorem 3.3, eq. 3.11 (scalars or callables of alpha as weights)."""
    def wsum(*terms):
        if all(np.isscalar(t) for _, t in terms):
            return sum(c * t for c, t in terms)
        return lambda a: sum(c * _weight_value(t, a) for c, t in terms)

    A = gram_matrix(basis, wsum((h0**2, W_e), (1.0, W_u), (1.0, W_du)), n_quad)
    B = gram_matrix(basis, wsum((h0**2, W_e), (1.0, W_du)), n_quad)
    C = gram_matrix(basis, wsum((h0, W_e)), n_quad)
    if np.linalg.matrix_rank(A) < A.shape[0]:
        raise RankDeficientBasisError("the weighted Gram matrix of eq. 3.27 is singular: a weight must be "
                                      "positive on all of [0, 2 pi] and the basis linearly independent")
    return np.linalg.solve(A, B), np.linalg.solve(A, C)


def monotonic_convergence_factor(Q, L, h0: float) -> float:
    """``sigma_max(Q_psi - L_psi h0)`` of eq. 3.33 (< 1: monotonic convergence in the 2-norm)."""
    return float(np.linalg.norm(np.asarray(Q) - np.asarray(L) * h0, 2))


def convergence_spectral_radius(Q, L, h0: float) -> float:
    """Spectral radius of ``Q_psi - L_psi h0`` (< 1: convergence).

    With the filters of eq. 3.11, ``Q_psi - L_psi h0 = (A + B)^-1 B`` (eq. 3.35)
    with ``A = int (h0^2 W_e + W_u) psi psi^T > 0`` and ``B = int W_du psi psi^T >= 0``.
    Its eigenvalues lie in ``[0, 1)``, so the iteration converges and is monotone
    in the norm weighted by ``A + B``. Its largest *singular value* (eq. 3.33) is
    below 1 when the weights are scalars (then it is ``W_du / (h0^2 W_e + W_u +
    W_du)``), but for weight *functions* on a poorly conditioned basis it can
    exceed 1 (the tests show a case), so Theorem 3.4's 2-norm claim needs scalar
    weights; both numbers are reported.
    """
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(Q) - np.asarray(L) * h0))))


class AlphaBasisILC(LearningLaw):
    """Basis-function alpha-domain ILC (ch. 3), Algorithm 5.2.

    Parameters: ``basis`` (default 30 inverse quadratic RBFs, eta = 1, eq. 3.48),
    ``h0`` [m/V] model gain, ``W_e`` [1/m^2-ish, relative], ``W_u``, ``W_du``
    [weights of eq. 3.10; thesis: ``W_e = 1, W_u = 0, W_du = 3.6e-17`` (clamping)
    or ``4.68e-17`` (walking)].

    ``remove_step_offset`` (default on) subtracts each step's mean error before
    the fit. A constant added to ``u`` moves neither shear relative to the mover
    within a step, so it has no effect on the per-step error; the anchored error
    (zero at the step start) nevertheless contains an offset wherever the basis
    cannot follow an edge near the start, and with ``Q_psi = I`` (``W_u = 0``)
    learning that offset makes ``theta_u`` drift without bound while the error
    stalls. Removing the mean keeps the learned part to what the input can change.
    """

    name = "alpha_basis"
    units = {**LearningLaw.units,
             "theta_u": ("V", "input basis coefficients theta_u (command V)"),
             "theta_e": ("m", "error basis coefficients theta_e (m)"),
             "s_comp1": ("V", "shear 1 compensation (command V)"), "s_comp2": ("V", "shear 2 compensation (command V)"),
             "iteration": ("", "iterations learned"),
             "gamma": ("", "monotonic convergence factor gamma, eq. (3.33)"),
             "rho": ("", "spectral radius rho"),
             "rank_min": ("", "smallest rank of the step fits"), "rank_ok": ("", "1 when every step fit is of full rank"),
             "fit_residual_rms": ("m", "RMS residual of the step fits (m)"), "n_windows": ("", "steps fitted")}
    CONFIG = Section({
        "basis": Field("str", "inverse_quadratic", "basis kind (Table 3.1, section 3.5.2)",
                       choices=RBF_KINDS + ("fourier", "polynomial")),
        "n_functions": Field("int", 30, "number of basis functions (fourier: odd, 2 order + 1); at most 1000: "
                             "the Gram matrices of eq. 3.27 take 4001 quadrature points", min=1, max=1000),
        "eta": Field("float", 1.0, "shape factor of radial bases in 1/rad", min=0, exclusive_min=True, max=1e6),
        "W_e": Field("float", 1.0, "error weight of eq. 3.10", min=0, max=1e30),
        "W_u": Field("float", 0.0, "input weight of eq. 3.10", min=0, max=1e30),
        "W_du": Field("float", 4.68e-17, "input-change weight of eq. 3.10 (thesis: 3.6e-17 clamping, "
                      "4.68e-17 walking)", min=0, max=1e30),
        "h0_m_per_v": Field("float", H0_M_PER_V, "model gain h0 = G in m/V (section 5.1: 1 / 1.67e8)",
                            min=0, exclusive_min=True, max=1),
        "enhancement": Field("bool", True, "split the compensation into two shear waveforms (eq. 5.1, section "
                             "5.1.1); off: add it to both shears unchanged"),
        "remove_step_offset": Field("bool", True, "subtract each step's mean error before the fit"),
    }, doc="basis-function alpha-domain ILC (Aarnoudse 2019 ch. 3, Algorithm 5.2)")

    def __init__(self, basis=None, h0: float = H0_M_PER_V, W_e=1.0, W_u=0.0, W_du=4.68e-17, n_quad: int = 4001,
                 remove_step_offset: bool = True, enhancement: bool = True, to_m=None):
        self.remove_step_offset = bool(remove_step_offset)
        self.enhancement = bool(enhancement)
        self.basis = basis if basis is not None else RBFBasis("inverse_quadratic", 30, 1.0)
        self.h0 = float(h0)
        self.Q, self.L = norm_optimal_filters(self.basis, self.h0, W_e, W_u, W_du, n_quad)
        self.gamma = monotonic_convergence_factor(self.Q, self.L, self.h0)
        self.rho = convergence_spectral_radius(self.Q, self.L, self.h0)
        self.to_m = to_m or (lambda y: np.asarray(y, dtype=float))

    @classmethod
    def from_config(cls, cfg: dict, problem) -> "AlphaBasisILC":
        try:
            basis = make_basis(cfg["basis"], cfg["n_functions"], cfg["eta"])
        except ValueError as exc:
            raise ConfigError(f"controller.n_functions: {exc}") from None
        try:
            return cls(basis, cfg["h0_m_per_v"], cfg["W_e"], cfg["W_u"], cfg["W_du"],
                       remove_step_offset=cfg["remove_step_offset"], enhancement=cfg["enhancement"],
                       to_m=lambda y: 1e-6 * problem.sensor_to_um(y))
        except RankDeficientBasisError as exc:
            raise RankDeficientBasisError(f"controller ({cfg['n_functions']} {cfg['basis']} functions, "
                                          f"eta {cfg['eta']:g}): {exc}", key=("controller", "n_functions")) from None

    def u_of_alpha(self, theta):
        """The continuous input ``u(alpha) = psi(alpha)^T theta`` (eq. 3.4) as a callable."""
        combine = getattr(self.basis, "combine", None)
        if combine is not None:
            return lambda a: combine(np.asarray(a, float), theta)
        return lambda a: self.basis(np.asarray(a, float)) @ theta

    def _command(self, theta, task: Task):
        alpha = np.asarray(task.extras["alpha"], dtype=float)
        rel = relative_alpha(alpha)
        u = self.u_of_alpha(theta)
        u_rel = u(rel)
        s1, s2 = split_compensation(u, rel, u_at_alpha=u_rel)
        return u_rel, s1, s2

    def preflight(self, tasks):
        """Refuse tasks whose steps have fewer samples than basis functions, or a rank-deficient fit."""
        m = self.basis.n_basis
        fewest = None
        for task in tasks:
            split = task.extras.get("windows")
            for k, (sl, rel, _) in enumerate(step_windows(task.extras["alpha"]) if split is None else split):
                n = sl.stop - sl.start
                if n < m:
                    f = float(np.max(np.abs(task.extras["drive_hz"][sl])))
                    raise RankDeficientBasisError(
                        f"controller.n_functions = {m} basis functions but step {k} of iteration {task.iteration} "
                        f"(drive frequency up to {f:g} Hz) has only {n} samples: the fit of Theorem 3.5 is not "
                        f"unique; lower the drive frequency (samples per step = fs / f) or use fewer functions",
                        key=("controller", "n_functions"))
                if fewest is None or n < fewest[0]:
                    fewest = (n, rel, task.iteration, k)
        if fewest is not None:
            n, rel, i, k = fewest
            fit_error(self.basis, rel, np.zeros_like(rel), where=f"iteration {i}, step {k}")

    def start(self, task: Task):
        theta = np.zeros(self.basis.n_basis)
        u_ff, s1, s2 = self._command(theta, task)
        return {"theta_u": theta, "theta_e": np.zeros_like(theta), "u_ff": u_ff, "s_comp1": s1, "s_comp2": s2,
                "iteration": 0.0, "gamma": self.gamma, "rho": self.rho,
                "rank_min": float("nan"), "fit_residual_rms": float("nan"), "n_windows": 0.0}

    def update(self, state, task: Task, record: Record, next_task: Task):
        alpha = np.asarray(task.extras["alpha"], dtype=float)
        e = task.extras.get("c_r_m_per_rad", 0.0) * alpha
        e -= self.to_m(record.y)
        split = task.extras.get("windows")
        windows = window_error(e, alpha, split)
        if not windows:
            raise ValueError("the trial contains no complete step; iterations must span whole steps "
                             "(Assumption 2.2)")
        it = int(task.iteration)
        groups = same_angle_groups([a_rel for a_rel, _ in windows])
        m = self.basis.n_basis
        n_steps = len(windows)
        theta_sum, ranks, resid = np.zeros(m), [m] * n_steps, np.empty(n_steps)
        for group in groups:        # steps sampled at the same angles: one basis matrix and its factors
            P = self.basis(windows[group[0]][0])
            G_inv = step_factors(P)
            for k in group:
                e_win = windows[k][1]
                if self.remove_step_offset:
                    e_win = e_win - e_win.mean()
                if G_inv is not None:
                    th, r = csne_fit(P, e_win, G_inv)
                    resid[k] = np.sqrt(np.mean(r**2))
                else:
                    th, ranks[k], resid[k] = fit_error(self.basis, windows[k][0], e_win,
                                                       where=f"iteration {it}, step {k}")
                theta_sum += th
        theta_e = theta_sum / n_steps       # the mean of the step fits (Algorithm 5.2)
        theta_u = self.Q @ state["theta_u"] + self.L @ theta_e          # eq. 3.11
        u_ff, s1, s2 = self._command(theta_u, next_task)
        return {"theta_u": theta_u, "theta_e": theta_e, "u_ff": u_ff, "s_comp1": s1, "s_comp2": s2,
                "iteration": float(it + 1), "gamma": self.gamma, "rho": self.rho, "rank_min": float(min(ranks)),
                "fit_residual_rms": float(np.sqrt(np.mean(np.square(resid)))), "n_windows": float(len(windows))}

    def channel_feedforward(self, state):
        return {"shear1": state["s_comp1"], "shear2": state["s_comp2"]} if self.enhancement else {}

    def extra_metrics(self, state):
        """Rank check of this iteration's fits (smallest rank, 1 when all are full) and the fit residual."""
        return {"rank_min": float(state["rank_min"]), "rank_ok": float(state["rank_min"] == self.basis.n_basis),
                "fit_residual_rms_m": float(state["fit_residual_rms"])}
