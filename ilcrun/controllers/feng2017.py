"""Frequency-domain, projection and wavelet LTV-Q projection ILC of Feng, Ling, Ming & Xiao 2017.

All laws run in the two-degree-of-freedom scheme of Fig. 1: the rig's fixed
controller ``C_fb(z)`` (profile ``feedback``, eq. 29) is closed inside the trial
by the runner, and the law computes the feedforward ``uff`` between iterations.
Signals are in the units the law sees: ``r, e`` in sensor volts, ``uff`` in DAC
volts. The model ``S P`` comes from the rig profile's ``model`` section
(identified ``P(z)`` of eq. 28 and the ``C_fb`` assumed), never from the
simulated plant:

    S(z) P(z) = P / (1 + C_fb P)

* ``freq_ilc``: ``uff_{i+1} = Q(z) (uff_i + L(z) e_i)`` (eq. 4), with ``Q`` a
  zero-phase Butterworth (forward-backward, zeros added at both ends) and ``L ~ (S P)^-1``. Since ``(S P)^-1 = P^-1 + C_fb``
  exactly, ``L = F + C_fb`` with ``F`` the ZPETC of ``P`` (Tomizuka 1987): no
  ZPETC of ``S P`` itself is needed (that one would have to invert the integrator
  pole of ``C_fb``, a zero of ``S P`` at z = 1, which no ZPETC can).
* ``projection_ilc``: the eq. (4) update, then the projection of eq. (9)-(16):
  ``theta = argmin || S P uff_{i+1} - [S P psi_1 r_i ... S P psi_n r_i] theta ||``
  (eq. 14-15), solved as an N x n least-squares problem on the columns
  ``psi_j r_i`` filtered by ``S P`` (no N x N lifted matrix), and
  ``uff_{i+1} = C_ff(z, theta) r_{i+1}`` (eq. 16).
* ``wavelet_projection_ilc``: ``projection_ilc`` with the LTV Q-filter of
  section III: locations of high-frequency error from the modulus maxima of
  ``cD_2`` of a 4-level ``db1`` DWT with a Hilbert envelope (eq. 17-19, Fig. 5),
  the bandwidth profile of eq. (20), smoothed by a zero-phase Gaussian, and the
  moving-window zero-phase LTV Butterworth (``Q_LTV`` of eq. 21), eq. (24).
* ``static``: no learning, ``uff = g r`` (Fig. 10's hysteresis experiment).

The FIR of eq. (12), ``C_ff = sum_{j=1..n} theta_j z^-j``, is causal: it cannot
represent the inverse of a strictly proper plant, which needs preview. The
references are planned in advance (sec. III.D), so the basis is shifted by
``fir_lead_samples``: ``C_ff = z^lead sum_j theta_j z^-j``; ``lead = 0`` is eq. (12)
as printed. By default (``fir_lead_samples: null``) every update takes the lead
``0 <= lead <= 2 n`` whose basis leaves the least residual of eq. (9),
``J = || S P uff_{i+1} - psi_{SP r_i} theta* ||^2`` (:func:`least_residual_lead`):
eq. (9)-(15) minimised over the window position as well as over theta.
"""

from __future__ import annotations

import math

import numpy as np

from ilcrun.config.schema import Field, Section
from ilcrun.controllers.base import LearningLaw, Record, Task, fit_length
from ilcrun.errors import ConfigError



def zpoly_add(p, q):
    """Sum of two polynomials in z^-1 (index = power of z^-1; ``np.polyadd`` aligns the other way)."""
    n = max(len(p), len(q))
    return np.pad(np.asarray(p, float), (0, n - len(p))) + np.pad(np.asarray(q, float), (0, n - len(q)))


def characteristic_polynomial(plant_b, plant_a, fb_b, fb_a) -> np.ndarray:
    """``a_P a_C + b_P b_C`` in z^-1: the closed-loop poles of ``1 + C P`` are its roots (in z)."""
    return zpoly_add(np.convolve(plant_a, fb_a), np.convolve(plant_b, fb_b))


# --- model ------------------------------------------------------------------------------

class SPModel:
    """The learning model from a rig profile's ``model``: ``P(z)`` and the ``C_fb(z)`` closed around it.

    ``feedback`` None means no in-trial controller (``S = 1``). All transfer
    functions in z^-1, DAC V -> sensor V.
    """

    def __init__(self, plant_b, plant_a, feedback=None):
        self.pb = np.asarray(plant_b, float)
        self.pa = np.asarray(plant_a, float)
        self.cb = self.ca = None
        if feedback is not None:
            self.cb = np.asarray(feedback[0], float)
            self.ca = np.asarray(feedback[1], float)
        if self.cb is None:
            self.spb, self.spa = self.pb, self.pa
        else:   # S P = P / (1 + C P) = b_P a_C / (a_P a_C + b_P b_C)
            self.spb = np.convolve(self.pb, self.ca)
            self.spa = zpoly_add(np.convolve(self.pa, self.ca), np.convolve(self.pb, self.cb))
        self._f = None

    @classmethod
    def from_problem(cls, problem, use_feedback: bool) -> "SPModel":
        """The model of the run's rig (``problem.model``, the profile's ``model`` section)."""
        model = problem.model
        if not model:
            raise ConfigError(f"rig '{problem.rig_name}' has no 'model' section (identified P(z) and C_fb); "
                              "model-based laws need it", where=problem.locate(()))
        fb = model.get("feedback") if use_feedback else None
        if use_feedback and fb is None and problem.feedback is not None:
            raise ConfigError(f"rig '{problem.rig_name}' closes a feedback but its model has no 'feedback'",
                              where=problem.locate(("model",)))
        return cls(model["plant"]["b"], model["plant"]["a"], None if fb is None else (fb["b"], fb["a"]))

    def check_stable(self, problem):
        """Refuse a model whose ``S P`` has a pole on or outside the unit circle: the projection
        laws filter the reference through it (eq. 15)."""
        a = np.trim_zeros(self.spa, "b")
        poles = np.roots(a) if a.size > 1 and a[0] != 0 else np.array([np.inf])
        r = float(np.max(np.abs(poles))) if poles.size else 0.0
        if not r < 1.0:
            raise ConfigError(f"model: the modelled {'closed loop S P = P / (1 + C_fb P)' if self.cb is not None else 'P'} "
                              f"has a pole at |z| = {r:.4g}: projection ILC filters the reference through it and "
                              f"needs it stable", where=problem.locate(("model", "plant")))

    def sp(self, x):
        """``S P x`` from rest (causal)."""
        from scipy.signal import lfilter

        return lfilter(self.spb, self.spa, np.asarray(x, float), axis=0)

    def dc_gain(self) -> float:
        return float(np.sum(self.pb) / np.sum(self.pa))

    def learning_filter(self, margin: float):
        """``L = F + C_fb ~ (S P)^-1`` with ``F`` the ZPETC of ``P`` (module notes)."""
        from ilcrun.filters.zpetc import zpetc

        f = zpetc(self.pb, self.pa, margin=margin)
        cb, ca = self.cb, self.ca

        def apply(e):
            from scipy.signal import lfilter

            out = f.apply(e)
            if cb is not None:
                out = out + lfilter(cb, ca, e)
            return out

        return apply


# --- pieces of the laws -----------------------------------------------------------------

def fir_basis(r, n: int, lead: int = 0) -> np.ndarray:
    """The N x n matrix ``[psi_1 r, ..., psi_n r]`` of eq. (14), shifted by ``lead``.

    Column j (1-based) is ``r(k - j + lead)``; values before the start hold ``r(0)``
    (rest), after the end hold ``r(N-1)`` - the same extension the schedule uses.
    """
    r = np.asarray(r, float)
    N = r.size
    # r extended by max(n - lead, 0) samples of r(0) before and max(lead - 1, 0) of
    # r(N-1) after: row k of psi is a reversed window of n samples of it (no gathers).
    before, after = max(n - lead, 0), max(lead - 1, 0)
    if N == 0:
        return np.zeros((0, n))
    ext = np.concatenate([np.full(before, r[0]), r, np.full(after, r[-1])])
    first = before - n + lead                           # ext index of r(k - n + lead) at k = 0
    win = np.lib.stride_tricks.sliding_window_view(ext[first:first + N + n - 1], n)
    return np.ascontiguousarray(win[:, ::-1])


def least_residual_lead(model: SPModel, y, r_i, n: int, leads, rcond: float | None = None) -> int:
    """The lead whose FIR basis leaves the least eq. (9) residual ``min_theta ||y - psi_{SP r_i} theta||^2``.

    ``y = S P uff_{i+1}``. The bases of all leads (:func:`fir_basis`) share
    ``W = n + max(leads) - min(leads)`` distinct columns, shifts of one another, and the
    residual of each lead's ``n`` columns comes from their Gram matrix. Column ``c`` filtered
    by ``S P`` from rest is the one filtering ``s`` of the most delayed column, shifted, less
    the response to the ``c`` samples the shift moved before the start:
    ``s(k + c) - sum_{j=1..c} h(k + j) x(c - j)``, ``h`` the impulse response of ``S P``. That
    correction is one product of a ``K x W`` and a ``W x W`` matrix, over the ``K`` samples
    until ``h`` has decayed below 1e-16 (all ``N`` if it never does); past them the Gram
    matrix of the shifts of ``s`` is ``W`` lagged products of ``s`` with end corrections.
    ``O(K W^2 + N W + m n^3)`` time for ``m`` leads, no ``N x n`` matrix per lead.
    ``rcond`` as in :func:`project`: the residual of the truncated-SVD solution. Ties go to
    the smaller lead.
    """
    from scipy.signal import lfilter

    leads = sorted({int(x) for x in leads})
    lo, hi = leads[0], leads[-1]
    r = np.asarray(r_i, float)
    y = np.asarray(y, float)
    N = r.size
    if N == 0:
        return lo
    W = n + hi - lo
    # the columns of fir_basis(r, W, hi): r(k - j + hi), j = 1..W; lead L takes j = hi - L + 1 .. hi - L + n
    pre, post = max(W - hi, 0), max(hi - 1, 0)
    ext = np.concatenate([np.full(pre, r[0]), r, np.full(post, r[-1])])
    x = ext[pre - W + hi:]                  # x(c + k): column c (j = W - c) at sample k
    s = lfilter(model.spb, model.spa, x[:N + W - 1])
    radius = float(np.max(np.abs(np.roots(model.spa)))) if model.spa.size > 1 else 0.0
    order = max(model.spa.size, model.spb.size) - 1
    settle = N if radius >= 1 else min(N, 2 * int(np.ceil(np.log(1e-16) / np.log(max(radius, 1e-3)))) + 4 * order)
    impulse = np.zeros(settle + W)
    impulse[0] = 1.0
    h = lfilter(model.spb, model.spa, impulse)
    E = np.zeros((W, W))                    # E[j, c] = x(c - j) for 1 <= j <= c
    for j in range(1, W):
        E[j, j:] = x[:W - j]
    window = np.lib.stride_tricks.sliding_window_view
    G = np.zeros((W, W))
    b = np.zeros(W)
    for k0 in range(0, settle, 1 << 15):    # the columns while h lasts, in blocks of samples x W
        k1 = min(k0 + (1 << 15), settle)
        top = window(s[k0:k1 + W - 1], W) - window(h[k0:k1 + W], W)[:k1 - k0] @ E
        G += top.T @ top
        b += top.T @ y[k0:k1]
    if settle < N:                          # h has decayed: column c is s(k + c) itself, and
        m0 = settle                         # sum_{k=m0}^{N-1} s(k+p) s(k+p+d) = C_d less / plus p end terms
        C = [float(s[m0:N] @ s[m0 + d:N + d]) for d in range(W)]
        for p in range(W):
            for d in range(W - p):
                v = C[d] - float(s[m0:m0 + p] @ s[m0 + d:m0 + d + p]) + float(s[N:N + p] @ s[N + d:N + d + p])
                G[p, p + d] += v
                if d:
                    G[p + d, p] += v
        b += [float(s[m0 + c:N + c] @ y[m0:N]) for c in range(W)]
    start = [W - (hi - L + n) for L in leads]          # column c of j = hi - L + n
    g = np.stack([G[i:i + n, i:i + n] for i in start])
    bw = np.stack([b[i:i + n] for i in start])
    J = float(y @ y) - _explained(g, bw, rcond)
    return leads[int(np.argmin(J))]


def _explained(g, bw, rcond):
    """``b^T g^+ b`` for a stack of Gram matrices ``g`` (m x n x n) and ``b`` (m x n): the part of
    ``||y||^2`` that least squares on those columns explains; with ``rcond``, of the
    truncated-SVD solution (singular values ``sqrt(eig g)``)."""
    if rcond is None:
        try:
            c = np.linalg.cholesky(g)
        except np.linalg.LinAlgError:       # one of them singular: the eigen-decomposition below
            pass
        else:
            return np.sum(np.linalg.solve(c, bw[..., None])[..., 0] ** 2, axis=1)
    w, V = np.linalg.eigh(g)
    keep = w > w[:, -1:] * (rcond ** 2 if rcond else 1e-13 * g.shape[1])
    proj = np.einsum("mij,mi->mj", V, bw)
    return np.sum(np.where(keep, proj ** 2 / np.where(keep, w, 1.0), 0.0), axis=1)


def project(model: SPModel, u_target, r_i, r_next, n: int, lead: int | None, rcond: float | None = None):
    """eq. (15)-(16): theta from ``S P u_target ~ psi_{SP r_i} theta``; return (theta, C_ff(theta) r_next, lead).

    ``lead``: samples of preview of the basis (:func:`fir_basis`); None takes the lead
    ``0 .. 2 n`` of least eq. (9) residual (:func:`least_residual_lead`).
    ``rcond``: singular values of ``psi_{SP r_i}`` below ``rcond`` x the largest are
    dropped (truncated-SVD least squares); None keeps all (eq. 15 exactly).
    """
    y = model.sp(u_target)                                   # S P uff_{i+1}
    if lead is None:
        lead = least_residual_lead(model, y, r_i, n, range(0, 2 * n + 1), rcond)
    A = model.sp(fir_basis(r_i, n, lead))                    # columns S P psi_j r_i
    theta, *_ = np.linalg.lstsq(A, y, rcond=rcond)           # eq. (15), N x n
    return theta, fir_basis(r_next, n, lead) @ theta, lead   # eq. (16)


def bandwidth_profile(n: int, locations, omega_l_hz: float, omega_h_hz: float, width: int) -> np.ndarray:
    """eq. (20): ``omega_h`` on ``t_h - W/2 <= k <= t_h + W/2`` for each location, ``omega_l`` elsewhere."""
    om = np.full(n, float(omega_l_hz))
    k = np.arange(n)
    for t in np.asarray(locations, float):
        om[(k >= t - width / 2) & (k <= t + width / 2)] = omega_h_hz
    return om


def gaussian_smooth(x, cutoff_hz: float, fs_hz: float) -> np.ndarray:
    """Zero-phase Gaussian low-pass with -3 dB at ``cutoff_hz``: sigma = sqrt(ln 2) / (2 pi f_c)."""
    from scipy.ndimage import gaussian_filter1d

    sigma = np.sqrt(np.log(2.0)) / (2 * np.pi * cutoff_hz) * fs_hz
    return gaussian_filter1d(np.asarray(x, float), sigma, mode="nearest")


# --- laws -------------------------------------------------------------------------------

_COMMON = {
    "rig_feedback": Field("bool", True, "run under the rig's fixed C_fb (profile 'feedback'); false: open loop "
                          "and S = 1 in the model"),
}
_LEARN = {
    **_COMMON,
    "q_cutoff_hz": Field("float", 120.0, "cutoff of the zero-phase Butterworth Q-filter in Hz (one-way -3 dB); "
                         "null: Q = 1", nullable=True, min=0, exclusive_min=True, max=5e6),
    "q_order": Field("int", 4, "one-way order of the Butterworth Q-filter", min=1, max=12),
    "zpetc_margin": Field("float", 0.0, "ZPETC: zeros of P with |z| >= 1 - margin are not cancelled", min=0, max=0.5),
}
_PROJ = {
    **_LEARN,
    "fir_order": Field("int", 10, "order n of the FIR C_ff(z, theta) (eq. 12)", min=1, max=200),
    "fir_lead_samples": Field("int", None, "preview of the FIR basis: C_ff = z^lead sum theta_j z^-j (0: eq. 12 "
                              "as printed); null: at each update the lead 0..2n of least eq. (9) residual",
                              nullable=True, min=0, max=200),
    "lstsq_rcond": Field("float", None, "eq. (15) as truncated-SVD least squares: drop singular values of the "
                         "regression below this x the largest; null: keep all", nullable=True, min=0, max=1),
}


class _FengLaw(LearningLaw):
    def __init__(self, model: SPModel | None, fs_hz: float, rig_feedback: bool = True, q_cutoff_hz=None,
                 q_order: int = 4, zpetc_margin: float = 0.0):
        self.model = model
        self.fs_hz = float(fs_hz)
        self.rig_feedback = bool(rig_feedback)
        self.q_cutoff_hz = q_cutoff_hz
        self.q_order = int(q_order)
        self.L = model.learning_filter(zpetc_margin) if model is not None else None

    @classmethod
    def _model(cls, cfg, problem):
        return SPModel.from_problem(problem, cfg["rig_feedback"])

    @staticmethod
    def _check_cutoffs(cfg, problem, keys):
        """Refuse configured Q cutoffs the filter cannot design at the rig's sample rate."""
        from ilcrun.filters.ltv import cutoff_problem

        for key in keys:
            v = cfg.get(key)
            why = None if v is None else cutoff_problem(v, problem.fs_hz)
            if why is not None:
                raise ConfigError(f"controller.{key}: {v:g} Hz {why}", key=("controller", key))

    def q(self, x):
        """The LTI Q-filter: forward-backward Butterworth with zeros added before and after the record.

        The same filter as the LTV one of sec. III.B with a constant profile. Not the odd
        extension of :func:`ilcrun.filters.zero_phase_butter`: on this rig (peak |S| ~ 10 at
        29 Hz) the non-zero start it gives the feedforward excites the lightly damped loop, and
        the lifted iteration Q (I - L S P) has spectral radius 2.5 for a 120 Hz Q (0.32 with
        zeros added), although eq. (5) holds.
        """
        if self.q_cutoff_hz is None:
            return np.asarray(x, float)
        from ilcrun.filters.ltv import ltv_zero_phase_butter as ltv
        return ltv(x, float(self.q_cutoff_hz), self.fs_hz, order=self.q_order)

    def learn(self, state, record: Record, q=None):
        """``Q (uff_i + L e_i)`` of eq. (4)."""
        return (q or self.q)(np.asarray(record.u_ff, float) + self.L(record.e))


class FrequencyIlc(_FengLaw):
    """Frequency-domain ILC, eq. (4): uff_{i+1} = Q (uff_i + L e_i), L = ZPETC(P) + C_fb ~ (S P)^-1."""

    name = "freq_ilc"
    CONFIG = Section(dict(_LEARN))

    @classmethod
    def from_config(cls, cfg, problem):
        cls._check_cutoffs(cfg, problem, ("q_cutoff_hz",))
        return cls(cls._model(cfg, problem), problem.fs_hz, cfg["rig_feedback"], cfg["q_cutoff_hz"], cfg["q_order"],
                   cfg["zpetc_margin"])

    def update(self, state, task: Task, record: Record, next_task: Task) -> dict:
        return {"u_ff": fit_length(self.learn(state, record), next_task.n)}


class ProjectionIlc(_FengLaw):
    """Projection ILC, eq. (9)-(16): the eq. (4) update projected on an n-th order FIR of the reference."""

    name = "projection_ilc"
    units = {**LearningLaw.units,
             "theta": ("", "FIR coefficients theta, eq. (15) (DAC V per sensor unit)"),
             "fir_lead": ("", "preview of the FIR (samples)")}
    CONFIG = Section(dict(_PROJ))

    def __init__(self, model, fs_hz, rig_feedback=True, q_cutoff_hz=None, q_order=4, zpetc_margin=0.0,
                 fir_order: int = 10, fir_lead_samples: int | None = None, lstsq_rcond: float | None = None):
        super().__init__(model, fs_hz, rig_feedback, q_cutoff_hz, q_order, zpetc_margin)
        self.fir_order = int(fir_order)
        self.fir_lead = None if fir_lead_samples is None else int(fir_lead_samples)
        self.rcond = lstsq_rcond

    @classmethod
    def _args(cls, cfg, problem):
        return (cls._model(cfg, problem), problem.fs_hz, cfg["rig_feedback"], cfg["q_cutoff_hz"], cfg["q_order"],
                cfg["zpetc_margin"], cfg["fir_order"], cfg["fir_lead_samples"], cfg["lstsq_rcond"])

    @classmethod
    def from_config(cls, cfg, problem):
        cls._check_cutoffs(cfg, problem, ("q_cutoff_hz",))
        law = cls(*cls._args(cfg, problem))
        law.model.check_stable(problem)
        return law

    def preflight(self, tasks):
        """Refuse an FIR (with its preview) as long as a record: eq. (15) would have more unknowns
        than samples."""
        lead = 2 * self.fir_order if self.fir_lead is None else self.fir_lead
        for task in tasks:
            if self.fir_order + lead >= task.n:
                raise ConfigError(f"controller.fir_order: an FIR of order {self.fir_order} with a preview of up to "
                                  f"{lead} samples needs records longer than the {task.n} samples of iteration "
                                  f"{task.iteration}", key=("controller", "fir_order"))

    def start(self, task: Task) -> dict:          # theta_0 = 0: feedback alone in the first iteration
        return {"u_ff": np.zeros(task.n), "theta": np.zeros(self.fir_order), "fir_lead": np.int64(0)}

    def project(self, u_target, task: Task, next_task: Task):
        return project(self.model, u_target, task.r, next_task.r, self.fir_order, self.fir_lead, self.rcond)

    def update(self, state, task: Task, record: Record, next_task: Task) -> dict:
        theta, u_next, lead = self.project(self.learn(state, record), task, next_task)
        return {"u_ff": u_next, "theta": theta, "fir_lead": np.int64(lead)}


class WaveletProjectionIlc(ProjectionIlc):
    """Projection ILC with the wavelet-located LTV Q-filter of section III (eq. 17-21, 24)."""

    name = "wavelet_projection_ilc"
    units = {**ProjectionIlc.units,
             "hf_locations": ("", "high-frequency locations (sample index)"),
             "bandwidth_hz": ("Hz", "bandwidth profile Omega(k), eq. (20) (Hz)")}
    CONFIG = Section({
        **{k: v for k, v in _PROJ.items() if k != "q_cutoff_hz"},
        "omega_l_hz": Field("float", 100.0, "low bandwidth omega_l of the profile (eq. 20) in Hz",
                            min=0, exclusive_min=True, max=5e6),
        "omega_h_hz": Field("float", 250.0, "high bandwidth omega_h at the located regions (eq. 20) in Hz",
                            min=0, exclusive_min=True, max=5e6),
        "width_samples": Field("int", 20, "width W of each high-bandwidth window (eq. 20) in samples, at most the "
                               "record length", min=0, max=50_000_000),
        "locations": Field("int", 5, "number l of high-frequency locations per iteration, at most the record "
                           "length", min=1, max=50_000_000),
        "smoothing_hz": Field("float", 150.0, "cutoff of the zero-phase Gaussian that smooths the profile in Hz "
                              "(-3 dB; the Gaussian must be narrower than the record); null: none", nullable=True,
                              min=0, exclusive_min=True, max=5e6),
        "wavelet": Field("str", "db1", "wavelet of the DWT"),
        "dwt_levels": Field("int", 4, "levels p of the DWT", min=1, max=10),
        "detail_level": Field("int", 2, "detail coefficients cD_q whose modulus maxima locate the errors "
                              "(1 ... dwt_levels)", min=1, max=10),
    })

    def __init__(self, model, fs_hz, rig_feedback=True, q_order=4, zpetc_margin=0.0, fir_order=10,
                 fir_lead_samples=None, lstsq_rcond=None, omega_l_hz=100.0, omega_h_hz=250.0, width_samples=20,
                 locations=5, smoothing_hz=150.0, wavelet="db1", dwt_levels=4, detail_level=2):
        super().__init__(model, fs_hz, rig_feedback, None, q_order, zpetc_margin, fir_order, fir_lead_samples,
                         lstsq_rcond)
        self.omega_l, self.omega_h = float(omega_l_hz), float(omega_h_hz)
        self.width = int(width_samples)
        self.n_locations = int(locations)
        self.smoothing_hz = smoothing_hz
        self.wavelet, self.dwt_levels, self.detail_level = wavelet, int(dwt_levels), int(detail_level)

    @classmethod
    def from_config(cls, cfg, problem):
        cls._check_cutoffs(cfg, problem, ("omega_l_hz", "omega_h_hz"))
        import pywt

        if cfg["wavelet"] not in pywt.wavelist(kind="discrete"):
            raise ConfigError(f"controller.wavelet: '{cfg['wavelet']}' is not a discrete wavelet PyWavelets knows "
                              f"(e.g. db1, db4, sym4, coif1; pywt.wavelist(kind='discrete') lists them)",
                              key=("controller", "wavelet"))
        if cfg["detail_level"] > cfg["dwt_levels"]:
            raise ConfigError(f"controller.detail_level: cD{cfg['detail_level']} needs a DWT of at least that many "
                              f"levels, dwt_levels is {cfg['dwt_levels']}", key=("controller", "detail_level"))
        law = cls(cls._model(cfg, problem), problem.fs_hz, cfg["rig_feedback"], cfg["q_order"], cfg["zpetc_margin"],
                  cfg["fir_order"], cfg["fir_lead_samples"], cfg["lstsq_rcond"], cfg["omega_l_hz"], cfg["omega_h_hz"],
                  cfg["width_samples"], cfg["locations"], cfg["smoothing_hz"], cfg["wavelet"], cfg["dwt_levels"],
                  cfg["detail_level"])
        law.model.check_stable(problem)
        return law

    def preflight(self, tasks):
        """Refuse references too short for a DWT of ``dwt_levels`` levels of the wavelet, and a smoothing
        Gaussian wider than a record."""
        import pywt

        super().preflight(tasks)
        w = pywt.Wavelet(self.wavelet)
        for task in tasks:
            if self.smoothing_hz is not None:
                # sigma of gaussian_smooth, in Python floats: a tiny cutoff gives inf, not a warning
                sigma = math.sqrt(math.log(2.0)) / (2 * math.pi * float(self.smoothing_hz)) * self.fs_hz
                if sigma > task.n:     # a Gaussian wider than the record: its kernel costs O(N sigma)
                    raise ConfigError(f"controller.smoothing_hz: {self.smoothing_hz:g} Hz gives a Gaussian of "
                                      f"{sigma:.3g} samples, wider than the {task.n}-sample record of iteration "
                                      f"{task.iteration}", key=("controller", "smoothing_hz"))
            if pywt.dwt_max_level(task.n, w.dec_len) < self.dwt_levels:
                raise ConfigError(f"controller.dwt_levels: {self.dwt_levels} levels of {self.wavelet} need longer "
                                  f"iterations than the {task.n} samples of iteration {task.iteration}'s reference",
                                  key=("controller", "dwt_levels"))

    def locate(self, e) -> np.ndarray:
        """Sample indices of the high-frequency regions of e (sec. III.A-B, eq. 19, Fig. 5)."""
        from ilcrun.filters.wavelet import high_frequency_locations as find
        return np.asarray(find(e, self.fs_hz, level=self.detail_level, count=self.n_locations, envelope=True,
                               wavelet=self.wavelet, decomposition_level=self.dwt_levels), int)

    def profile(self, n: int, locations) -> np.ndarray:
        """Omega(k): eq. (20), then the zero-phase Gaussian smoothing."""
        om = bandwidth_profile(n, locations, self.omega_l, self.omega_h, self.width)
        if self.smoothing_hz is not None:
            om = gaussian_smooth(om, self.smoothing_hz, self.fs_hz)
        return om

    def update(self, state, task: Task, record: Record, next_task: Task) -> dict:
        loc = self.locate(record.e)
        om = self.profile(record.e.size, loc)
        from ilcrun.filters.ltv import ltv_zero_phase_butter as ltv
        u_target = self.learn(state, record, q=lambda x: ltv(x, om, self.fs_hz, order=self.q_order))  # eq. (24)
        theta, u_next, lead = self.project(u_target, task, next_task)
        return {"u_ff": u_next, "theta": theta, "fir_lead": np.int64(lead), "hf_locations": loc, "bandwidth_hz": om}


class StaticFeedforward(LearningLaw):
    """No learning: uff = g r, with g = 1 / P(1) of the rig model by default (Fig. 10 without feedback)."""

    name = "static"
    CONFIG = Section({
        **_COMMON,
        "gain": Field("float", None, "feedforward gain g in DAC V per sensor V; null: 1 / P(1) of the rig's model",
                      nullable=True, min=-1e6, max=1e6),
    })

    def __init__(self, gain: float, rig_feedback: bool = True):
        self.gain = float(gain)
        self.rig_feedback = bool(rig_feedback)

    @classmethod
    def from_config(cls, cfg, problem):
        g = cfg["gain"]
        if g is None:
            g = 1.0 / SPModel.from_problem(problem, False).dc_gain()
        return cls(g, cfg["rig_feedback"])

    def start(self, task: Task) -> dict:
        return {"u_ff": self.gain * task.r}

    def update(self, state, task: Task, record: Record, next_task: Task) -> dict:
        return {"u_ff": self.gain * next_task.r}
