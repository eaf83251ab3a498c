"""Norm-optimal ILC for long trials in O(N n^2), with actuator constraints (Amann, Owens & Rogers 1996).

Each iteration chooses the feedforward ``u_{k+1}`` that minimises

    J(u_{k+1}) = ||e_{k+1}||_Q^2 + ||u_{k+1} - u_k||_R^2 + ||u_{k+1}||_S^2            (1)

with the model's prediction of the next error

    e_{k+1} = e_k - G (u_{k+1} - u_k),                                                 (2)

``G`` the lifted (zero initial state) convolution matrix of the learning model ``S P``
(:func:`process_model`) and ``Q, R, S`` diagonal (scalar or per-sample weights). The
minimiser solves the normal equations ``(G^T Q G + R + S) u_{k+1} = G^T Q (e_k + G u_k) +
R u_k`` (the lifted norm-optimal update of Amann, Owens & Rogers 1996 with the input weight ``S``
added), but no lifted
matrix is formed: (1)-(2) is a finite-horizon linear-quadratic tracking problem on the model's
state space ``x(t+1) = A x(t) + B u(t)``, ``y(t) = C x(t) + D u(t)``, ``x(0) = 0``, solved
by the two-point boundary value problem of the paper in its Riccati form (a matrix gain
``K(t)`` from a backward Riccati recursion, a costate ``xi(t)`` from a backward recursion
driven by the error, and the input from a forward sweep ``u(t) = -K(t) x(t) + k(t)``).
The equation numbers (1), (2), (R1)-(R4) are this module's. The paper's derivation has ``D = 0``; here the stage cost

    l(t) = sum_o w_o(t) (y_o(t) - C_o x(t) - D_o u(t))^2

(one "output" per term of (1)) has cross terms ``x^T N u``, and the recursions are the
standard ones of LQ control with cross weights (e.g. Bertsekas, *Dynamic Programming and
Optimal Control*, vol. 1, sec. 4.1), with ``V_t(x) = x^T P_t x - 2 p_t^T x + c_t``:

    H_t  = R_t + B^T P_{t+1} B,                 g_t = A^T P_{t+1} B + N_t,   K_t = g_t / H_t      (R1)
    P_t  = Q_t + A^T P_{t+1} A - g_t g_t^T / H_t,                            P_N = 0              (R2)
    k_t  = (l_{u,t} + B^T p_{t+1}) / H_t,       p_t = l_{x,t} + A^T p_{t+1} - g_t k_t,  p_N = 0  (R3)
    u_t  = -K_t x_t + k_t,                      x_{t+1} = A x_t + B u_t,     x_0 = 0              (R4)

(R1-R2) is the paper's Riccati equation for the gain ``K``, (R3) its costate ``xi``, (R4) the
input as state feedback plus feed-forward. O(N n^2) time, O(N n)
memory (``K_t, g_t``: N x n each). The recursions are plain loops compiled by
``numba.njit(cache=True)``: at N = 1e6 a Python loop over samples would take tens of seconds.
One step of iterative refinement follows (the same sweeps on the residual): for models with
poles and zeros near z = 1 the rounding of (R2) alone leaves ~1e-6 relative error.

Constraints (``lo <= u_{k+1} <= hi``, ``|u_{k+1}(t) - u_{k+1}(t-1)| <= slew``, from rest
``u(-1) = 0``) are handled by ADMM (Boyd et al. 2011, sec. 5; in the form of OSQP, Stellato et
al. 2020): the splitting ``z = M u``, ``M u = [u; Delta u]``, the u-step is the
O(N) solve above with the extra quadratic term ``rho/2 ||M u - z + w||^2`` (the slew row
through one extra state holding ``u(t-1)``), the z-step a clip. The gains of (R1-R2) do not
change between ADMM iterations, so each iteration costs two O(N n^2) sweeps. Every 10 ADMM
iterations the active set is read off (OSQP's "solution polishing", Stellato et al. 2020), the
problem with those constraints as equalities is solved exactly by the same recursions, with the
input fixed (``u_t = F x_t + c``) at the active samples, and the set is refined as in a
primal-dual active-set method (violated bounds added, bounds whose multiplier has the wrong sign
dropped) until the KKT conditions hold; the multipliers come from one backward O(N) recursion.

A basis ``u = Psi theta`` (Aarnoudse 2019 ch. 3, eq. 3.4 and 3.10) restricts (1) to the span
of ``M`` functions: ``theta`` solves the ``M x M`` normal equations of eq. 3.23, formed with
the same model operator ``G`` applied to the ``M`` basis columns (O(N n M)).
"""

from __future__ import annotations

import math
import time
import warnings

import numba
import numpy as np

from ilcrun.config.schema import Field, Section
from ilcrun.controllers.base import LearningLaw, Record, Task, fit_length
from ilcrun.controllers.feng2017 import SPModel
from ilcrun.errors import ConfigError

_EPS = np.finfo(float).eps


# --- the model ------------------------------------------------------------------------------

def _tf_pair(tf, what: str):
    if isinstance(tf, dict):
        return np.asarray(tf["b"], float), np.asarray(tf["a"], float)
    if hasattr(tf, "b") and hasattr(tf, "a"):          # a FeedbackLaw
        return np.asarray(tf.b, float), np.asarray(tf.a, float)
    b, a = tf
    return np.asarray(b, float), np.asarray(a, float)


def realise(b, a, fs_hz: float):
    """A discrete state-space realisation of ``b(z^-1) / a(z^-1)`` (``scipy.signal.tf2ss`` of the
    coefficients padded to one length, then ``scipy.linalg.matrix_balance`` on ``A``)."""
    from scipy.linalg import matrix_balance
    from scipy.signal import BadCoefficients, StateSpace, tf2ss

    b = np.trim_zeros(np.asarray(b, float), "b")
    a = np.trim_zeros(np.asarray(a, float), "b")
    if a.size == 0 or a[0] == 0:
        raise ValueError("the model's denominator must start with a non-zero a[0]")
    L = max(a.size, b.size, 2)
    b = np.pad(b, (0, L - b.size)) / a[0]
    a = np.pad(a, (0, L - a.size)) / a[0]
    with warnings.catch_warnings():     # a strictly proper model has b[0] = 0: not a badly conditioned one
        warnings.simplefilter("ignore", BadCoefficients)
        A, B, C, D = tf2ss(b, a)
    _, (scale, perm) = matrix_balance(A, permute=False, separate=True)
    A = A * (1.0 / scale)[:, None] * scale[None, :]           # T^-1 A T, T = diag(scale)
    B = B / scale[:, None]
    C = C * scale[None, :]
    return StateSpace(A, B, C, D, dt=1.0 / float(fs_hz))


def process_model(model: dict | None, feedback=None, fs_hz: float = 1.0):
    """The learning model ``S P = P / (1 + C_fb P)`` (DAC V -> sensor V) as a discrete
    ``scipy.signal.StateSpace`` (``dt = 1 / fs_hz``).

    ``model``: a rig profile's ``model`` section (``plant: {b, a}``, in z^-1) or a plant
    ``{b, a}`` directly (a law config's ``model``); ``feedback``: the fixed controller
    ``C_fb`` closed around the plant, ``{b, a}``, ``(b, a)`` or a
    :class:`~ilcrun.problem.FeedbackLaw` (None: open loop, ``S = 1``). ``S P`` is formed as in
    :class:`ilcrun.controllers.feng2017.SPModel` (``b_P a_C / (a_P a_C + b_P b_C)``).
    """
    if not model:
        raise ConfigError("norm-optimal ILC needs a model: the rig profile's 'model' section or the law's "
                          "'model: {b: [...], a: [...]}'")
    plant = model.get("plant", model)
    pb, pa = _tf_pair(plant, "plant")
    fb = None if feedback is None else _tf_pair(feedback, "feedback")
    if fb is not None and not np.any(fb[0]):
        fb = None
    sp = SPModel(pb, pa, fb)
    return realise(sp.spb, sp.spa, fs_hz)


def _matrices(sys):
    A = np.ascontiguousarray(np.atleast_2d(sys.A), float)
    B = np.ascontiguousarray(np.asarray(sys.B, float).reshape(-1))
    C = np.ascontiguousarray(np.asarray(sys.C, float).reshape(-1))
    D = float(np.asarray(sys.D, float).reshape(-1)[0])
    if A.size == 0:                                   # a static gain: one dummy state, C = 0
        A, B, C = np.zeros((1, 1)), np.zeros(1), np.zeros(1)
    return A, B, C, D


def _is_companion(A) -> bool:
    rest = np.array(A[1:], float)
    if rest.size:
        idx = np.arange(rest.shape[0])
        rest[idx, idx] = 0.0
    return not np.any(rest)


def companion(sys):
    """``sys`` in the (balanced) companion form of :func:`realise`: a dense first row of ``A`` and a
    sub-diagonal (as is when it already has that shape; otherwise realised anew from its transfer
    function, ``scipy.signal.ss2tf``). The lifted matrix ``G`` does not depend on the realisation."""
    from scipy.signal import ss2tf

    if _is_companion(np.atleast_2d(sys.A)):
        return sys
    A, B, C, D = _matrices(sys)
    num, den = ss2tf(A, B[:, None], C[None, :], np.array([[D]]))
    return realise(num[0], den, 1.0 / (sys.dt if sys.dt not in (None, True) else 1.0))


@numba.njit(cache=True)
def _simulate_kernel(A, B, C, D, u):
    """``y = G u``: x(t+1) = A x(t) + B u(t), y(t) = C x(t) + D u(t), x(0) = 0."""
    n = A.shape[0]
    N = u.size
    x = np.zeros(n)
    xn = np.zeros(n)
    y = np.empty(N)
    for t in range(N):
        acc = D * u[t]
        for i in range(n):
            acc += C[i] * x[i]
        y[t] = acc
        for i in range(n):
            s = B[i] * u[t]
            for j in range(n):
                s += A[i, j] * x[j]
            xn[i] = s
        for i in range(n):
            x[i] = xn[i]
    return y


@numba.njit(cache=True)
def _adjoint_kernel(A, B, C, D, y):
    """``G^T y``: the adjoint recursion backward in time, lambda(N) = 0."""
    n = A.shape[0]
    N = y.size
    lam = np.zeros(n)
    ln = np.zeros(n)
    out = np.empty(N)
    for t in range(N - 1, -1, -1):
        acc = D * y[t]
        for i in range(n):
            acc += B[i] * lam[i]
        out[t] = acc
        for j in range(n):
            s = C[j] * y[t]
            for i in range(n):
                s += A[i, j] * lam[i]
            ln[j] = s
        for j in range(n):
            lam[j] = ln[j]
    return out


def lifted_apply(sys, u) -> np.ndarray:
    """``G u``: the model's response from rest (the lifted matrix applied, O(N n^2))."""
    A, B, C, D = _matrices(sys)
    return _simulate_kernel(A, B, C, D, np.ascontiguousarray(u, float))


def lifted_adjoint(sys, y) -> np.ndarray:
    """``G^T y`` (O(N n^2), no lifted matrix)."""
    A, B, C, D = _matrices(sys)
    return _adjoint_kernel(A, B, C, D, np.ascontiguousarray(y, float))


# --- the LQ kernels ---------------------------------------------------------------------------

@numba.njit(cache=True)
def _riccati_kernel(A, B, Co, Do, W, mode, Ffix):
    """(R1)-(R2) backward. ``W``: N x p weights of the outputs ``Co x + Do u``; ``mode[t]`` 0: u(t)
    free, m > 0: u(t) fixed to ``Ffix[m-1] x + c(t)``. Returns K (N x n; ``u = -K x + k``), g (N x n:
    the costate coupling of (R3)) and H (N).

    ``A`` is in companion form (:func:`companion`): a dense first row and a sub-diagonal, so each
    product with it costs O(n^2) and a step O(n^2). (R2) is evaluated in Joseph form,
    ``P_t = A_c^T P A_c + sum_o w_o L_o^T L_o`` with ``A_c = A - B K_t``, ``L_o = C_o - D_o K_t``: a
    sum of positive semi-definite terms, equal to (R2) at the optimal ``K_t`` and better
    conditioned than its difference ``- g g^T / H`` when the model has zeros near the unit circle
    (``S P`` of a loop with an integrator has one at z = 1)."""
    n = A.shape[0]
    N = W.shape[0]
    p = Co.shape[0]
    K = np.empty((N, n))
    G = np.empty((N, n))
    H = np.empty(N)
    r = A[0].copy()
    d = np.zeros(n)                                  # d[i] = A[i, i-1]
    for i in range(1, n):
        d[i] = A[i, i - 1]
    withc = np.zeros(p, np.bool_)
    for o in range(p):
        for i in range(n):
            if Co[o, i] != 0.0:
                withc[o] = True
    P = np.zeros((n, n))
    X = np.zeros((n, n))
    PB = np.zeros(n)
    F = np.zeros(n)
    BX = np.zeros(n)
    Nx = np.zeros(n)
    L = np.zeros(n)
    for t in range(N - 1, -1, -1):
        Rv = 0.0
        Rin = 0.0
        for i in range(n):
            Nx[i] = 0.0
        for o in range(p):
            w = W[t, o]
            Rv += w * Do[o] * Do[o]
            if withc[o]:
                wd = w * Do[o]
                for i in range(n):
                    Nx[i] += wd * Co[o, i]
            else:
                Rin += w * Do[o] * Do[o]
        for i in range(n):
            PB[i] = 0.0
        for j in range(n):                           # P B (P symmetric: rows)
            bj = B[j]
            if bj != 0.0:
                for i in range(n):
                    PB[i] += bj * P[j, i]
        bpb = 0.0
        for i in range(n):
            bpb += B[i] * PB[i]
        m = mode[t]
        if m == 0:
            h = Rv + bpb
            for i in range(n):                       # g = A^T P B + N
                s = Nx[i] + r[i] * PB[0]
                if i + 1 < n:
                    s += d[i + 1] * PB[i + 1]
                G[t, i] = s
                F[i] = -s / h
                K[t, i] = s / h
            H[t] = h
        else:
            for i in range(n):                       # g = N + F Rv + (A + B F^T)^T P B
                F[i] = Ffix[m - 1, i]
            for i in range(n):
                s = Nx[i] + F[i] * Rv + F[i] * bpb + r[i] * PB[0]
                if i + 1 < n:
                    s += d[i + 1] * PB[i + 1]
                G[t, i] = s
                K[t, i] = -F[i]
            H[t] = Rv
        # X = P A_c = P A + (P B) F^T;  (P A)[i, j] = P[i, 0] r[j] + P[i, j+1] d[j+1]
        for i in range(n):
            p0 = P[i, 0]
            pb = PB[i]
            for j in range(n - 1):
                X[i, j] = p0 * r[j] + P[i, j + 1] * d[j + 1] + pb * F[j]
            X[i, n - 1] = p0 * r[n - 1] + pb * F[n - 1]
        for j in range(n):
            BX[j] = 0.0
        for i in range(n):                           # B^T X
            bi = B[i]
            if bi != 0.0:
                for j in range(n):
                    BX[j] += bi * X[i, j]
        # P_t = A_c^T X + sum_o w_o L_o^T L_o;  (A^T X)[i, j] = r[i] X[0, j] + d[i+1] X[i+1, j]
        for i in range(n):
            ri = r[i]
            fi = F[i]
            di = d[i + 1] if i + 1 < n else 0.0
            rf = Rin * fi
            for j in range(n):
                P[i, j] = ri * X[0, j] + fi * BX[j] + rf * F[j]
            if di != 0.0:
                for j in range(n):
                    P[i, j] += di * X[i + 1, j]
        for o in range(p):
            if withc[o] and W[t, o] != 0.0:
                w = W[t, o]
                for i in range(n):
                    L[i] = Co[o, i] + Do[o] * F[i]
                for i in range(n):
                    wl = w * L[i]
                    for j in range(n):
                        P[i, j] += wl * L[j]
        for i in range(n):                           # symmetric to rounding: keep it exactly so
            for j in range(i + 1, n):
                v = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = v
                P[j, i] = v
    return K, G, H


@numba.njit(cache=True)
def _sweep_kernel(A, B, Co, Do, W, Y, K, G, H, mode, Ffix, c):
    """(R3) backward for the feed-forward ``k_t``, then (R4) forward: the optimal input."""
    n = A.shape[0]
    N = W.shape[0]
    p = Co.shape[0]
    kff = np.empty(N)
    pv = np.zeros(n)
    pn = np.zeros(n)
    for t in range(N - 1, -1, -1):
        lu = 0.0
        for o in range(p):
            lu += W[t, o] * Y[t, o] * Do[o]
        m = mode[t]
        if m == 0:
            s = lu
            for i in range(n):
                s += B[i] * pv[i]
            k = s / H[t]
            kff[t] = k
            for j in range(n):
                s = 0.0
                for o in range(p):
                    s += W[t, o] * Y[t, o] * Co[o, j]
                for i in range(n):
                    s += A[i, j] * pv[i]
                pn[j] = s - G[t, j] * k
        else:
            F = Ffix[m - 1]
            k = c[t]
            kff[t] = k
            # p_t = l_x + F^T l_u + (A + B F)^T p - g c
            bp = 0.0
            for i in range(n):
                bp += B[i] * pv[i]
            for j in range(n):
                s = F[j] * (lu + bp)
                for o in range(p):
                    s += W[t, o] * Y[t, o] * Co[o, j]
                for i in range(n):
                    s += A[i, j] * pv[i]
                pn[j] = s - G[t, j] * k
        for j in range(n):
            pv[j] = pn[j]
    u = np.empty(N)
    x = np.zeros(n)
    xn = np.zeros(n)
    for t in range(N):
        v = kff[t]
        for i in range(n):
            v -= K[t, i] * x[i]
        u[t] = v
        for i in range(n):
            s = B[i] * v
            for j in range(n):
                s += A[i, j] * x[j]
            xn[i] = s
        for i in range(n):
            x[i] = xn[i]
    return u


@numba.njit(cache=True)
def _outputs_kernel(A, B, Co, Do, u):
    """The outputs ``Co x(t) + Do u(t)`` (N x p) of the input ``u`` from rest."""
    n = A.shape[0]
    N = u.size
    p = Co.shape[0]
    out = np.empty((N, p))
    x = np.zeros(n)
    xn = np.zeros(n)
    for t in range(N):
        for o in range(p):
            acc = Do[o] * u[t]
            for i in range(n):
                acc += Co[o, i] * x[i]
            out[t, o] = acc
        for i in range(n):
            s = B[i] * u[t]
            for j in range(n):
                s += A[i, j] * x[j]
            xn[i] = s
        for i in range(n):
            x[i] = xn[i]
    return out


@numba.njit(cache=True)
def _sequential_clip_kernel(u, lo, hi, step, u0):
    """The command within [lo, hi] and within ``step`` of the previous sample (from ``u0``),
    sample by sample: what the rig's limiter would apply."""
    out = np.empty(u.size)
    prev = u0
    for t in range(u.size):
        v = min(max(u[t], lo), hi)
        v = min(max(v, prev - step), prev + step)
        out[t] = v
        prev = v
    return out


def weights(w, N: int) -> np.ndarray:
    """A weight as N per-sample values (a scalar broadcast, an array checked)."""
    a = np.asarray(w, float)
    if a.ndim == 0:
        return np.full(N, float(a))
    if a.shape != (N,):
        raise ValueError(f"a per-sample weight needs {N} values, got shape {a.shape}")
    return a


class _LQ:
    """The model (2) and the cost (1) as the LQ problem of (R1)-(R4): outputs ``[e; u; u; (Delta u)]``.

    ``slew``: the state carries ``u(t-1)`` (one extra state), for the slew row of ADMM and the
    polishing of slew-active samples.
    """

    def __init__(self, sys, N: int, slew: bool):
        A, B, C, D = _matrices(companion(sys))
        n = A.shape[0]
        self.n, self.slew = n, slew
        if slew:
            A = np.block([[A, np.zeros((n, 1))], [np.zeros((1, n + 1))]])
            B = np.concatenate([B, [1.0]])
            C = np.concatenate([C, [0.0]])
        na = A.shape[0]
        rows = [C, np.zeros(na), np.zeros(na)]               # e-output, R-term, S-term
        d = [D, 1.0, 1.0]
        if slew:
            rows += [np.zeros(na), -np.eye(na)[-1]]           # command-ADMM row, slew row u(t) - u(t-1)
            d += [1.0, 1.0]
        else:
            rows += [np.zeros(na)]
            d += [1.0]
        self.A, self.B = np.ascontiguousarray(A), np.ascontiguousarray(B)
        self.Co, self.Do = np.ascontiguousarray(np.array(rows)), np.array(d)
        self.N = N
        self.Ffix = np.zeros((2, na))
        self.Ffix[1, -1] = 1.0 if slew else 0.0               # mode 2: u(t) = u(t-1) + c(t)

    def gains(self, W, mode=None):
        mode = np.zeros(self.N, np.int8) if mode is None else mode
        return _riccati_kernel(self.A, self.B, self.Co, self.Do, np.ascontiguousarray(W), mode, self.Ffix), mode

    def solve(self, W, Y, gains, c=None, refine: int = 1):
        """The minimiser, then ``refine`` steps of iterative refinement (Wilkinson): the problem
        solved again, with the same gains, for the correction of the residual targets
        ``Y - outputs(u)``. The gains carry the rounding of (R2), which for a model with poles and
        zeros near z = 1 (the Feng 2017 axis) leaves ~1e-6 relative error in one solve; each
        refinement step multiplies it by about that much again (one more O(N n^2) sweep)."""
        (K, G, H), mode = gains
        c = np.zeros(self.N) if c is None else c
        W = np.ascontiguousarray(W)
        u = _sweep_kernel(self.A, self.B, self.Co, self.Do, W, np.ascontiguousarray(Y), K, G, H, mode, self.Ffix, c)
        zero = np.zeros(self.N)
        for _ in range(int(refine)):
            res = np.ascontiguousarray(Y - _outputs_kernel(self.A, self.B, self.Co, self.Do, u))
            u = u + _sweep_kernel(self.A, self.B, self.Co, self.Do, W, res, K, G, H, mode, self.Ffix, zero)
        return u


def _targets(sys, e, u, q, r, s, N):
    """Weights W and targets Y of the outputs e, R-term, S-term: the problem (1)-(2) in u_{k+1}."""
    e_hat = np.asarray(e, float) + lifted_apply(sys, u)          # e_k + G u_k: (2) is e_hat - G u_{k+1}
    return (np.stack([weights(q, N), weights(r, N), weights(s, N)], axis=1),
            np.stack([e_hat, np.asarray(u, float), np.zeros(N)], axis=1))


def norm_optimal_step(sys, e, u, *, q=1.0, r=1.0, s=0.0) -> np.ndarray:
    """``u_{k+1}`` minimising (1) under the prediction (2): (R1)-(R4), O(N n^2) time, O(N n) memory.

    ``sys``: the learning model (:func:`process_model`, ``D`` may be nonzero); ``e, u``: the last
    error and feedforward (N samples); ``q, r, s``: the weights of ``e_{k+1}``, ``u_{k+1} - u_k``
    and ``u_{k+1}``, scalars or N per-sample values (``r + s > 0`` where ``q = 0``).
    """
    e = np.asarray(e, float)
    u = np.asarray(u, float)
    N = e.size
    if N == 0:
        return np.zeros(0)
    lq = _LQ(sys, N, slew=False)
    W3, Y3 = _targets(sys, e, u, q, r, s, N)
    W = np.concatenate([W3, np.zeros((N, 1))], axis=1)
    Y = np.concatenate([Y3, np.zeros((N, 1))], axis=1)
    return lq.solve(W, Y, lq.gains(W))


def _cost(sys, e, u, u_next, q, r, s):
    """J of (1) for ``u_next``."""
    N = e.size
    e_next = e - lifted_apply(sys, u_next - u)
    return float(np.sum(weights(q, N) * e_next ** 2) + np.sum(weights(r, N) * (u_next - u) ** 2)
                 + np.sum(weights(s, N) * u_next ** 2))


def _peak_gain(sys) -> float:
    """max |G(e^jw)| of the model on a grid of 4097 frequencies (for the ADMM step size)."""
    from scipy.signal import ss2tf

    A, B, C, D = _matrices(sys)
    num, den = ss2tf(A, B[:, None], C[None, :], np.array([[D]]))
    z = np.exp(1j * np.linspace(0, np.pi, 4097))
    return float(np.max(np.abs(np.polyval(num[0], z) / np.polyval(den, z))))


@numba.njit(cache=True)
def _kkt_kernel(g, mode, cside, sside):
    """The sign violations of the multipliers of a polished active set, per sample: stationarity ``g + lambda + D^T mu = 0``, ``(D^T mu)_t = mu_t - mu_{t+1}``,
    solved backward from ``mu_N = 0``, so ``lambda_t + mu_t = mu_{t+1} - g_t``. ``cside``/``sside``:
    where the solution is at a command / slew bound (+1 upper, -1 lower, 0 not); a multiplier may be
    non-zero only there and must push away from its bound. Where both bounds are tight the sum goes
    to the one of the fixed mode when its sign allows, else to the other."""
    N = g.size
    mu = 0.0
    viol = np.zeros(N)
    for t in range(N - 1, -1, -1):
        rho = mu - g[t]
        m = mode[t]
        first, second = (cside[t], sside[t]) if m == 1 else (sside[t], cside[t])
        if m == 0:
            viol[t] = abs(rho)
            mu = 0.0
        elif rho * first >= 0 or second == 0:
            viol[t] = max(-rho * first, 0.0)
            mu = rho if m == 2 else 0.0
        elif rho * second >= 0:                  # the other tight bound takes it
            viol[t] = 0.0
            mu = rho if m == 1 else 0.0
        else:
            viol[t] = -rho * first
            mu = rho if m == 2 else 0.0
    return viol


def _gradient(sys, e_hat, u, u_next, q, r, s, N):
    """Half the gradient of (1) at ``u_next``: ``-G^T Q (e_hat - G u_next) + R (u_next - u) + S u_next``."""
    res = e_hat - lifted_apply(sys, u_next)
    return -lifted_adjoint(sys, weights(q, N) * res) + weights(r, N) * (u_next - u) + weights(s, N) * u_next


def constrained_step(sys, e, u, *, q=1.0, r=1.0, s=0.0, command_v=(-math.inf, math.inf), slew_v_per_sample=None,
                     warm=None, max_iter=500, rho=None, check_every=10, refine_rounds=40, kkt_tol=1e-8):
    """``u_{k+1}`` minimising (1)-(2) subject to ``command_v[0] <= u_{k+1} <= command_v[1]`` and
    ``|u_{k+1}(t) - u_{k+1}(t-1)| <= slew_v_per_sample`` (``u(-1) = 0``, the rig at rest):
    ADMM with the O(N) solve as its u-step; every ``check_every`` iterations the active set ADMM
    has found is polished (solved exactly as equalities by the same recursions) and accepted
    when the polished input is feasible and its multipliers have the right signs: then it is
    the exact minimiser (the KKT conditions hold), to rounding.

    ``warm``: the previous call's ``info["warm"]`` (ADMM's z, w and rho), used when the record
    has the same length. Returns ``(u_next, info)``: info has ``status`` ("unconstrained": the
    free minimiser is feasible; "solved": polished and KKT-checked; "max_iter": ADMM's last
    iterate, projected on the constraints), ``iterations``, ``time_s``, ``at_command_bound``
    and ``at_slew_bound`` (samples of the result at a bound), ``kkt_violation`` (the worst sign
    or stationarity violation of the accepted solution, relative) and ``warm``.
    """
    t0 = time.perf_counter()
    e = np.asarray(e, float)
    u = np.asarray(u, float)
    N = e.size
    lo, hi = (float(command_v[0]), float(command_v[1])) if command_v is not None else (-math.inf, math.inf)
    step = math.inf if slew_v_per_sample is None else float(slew_v_per_sample)
    if not lo <= hi or not step > 0:
        raise ValueError(f"constraints: need lo <= hi and a positive slew step, got [{lo}, {hi}], {step}")
    use_slew = math.isfinite(step)
    info = {"status": "unconstrained", "iterations": 0, "kkt_violation": 0.0, "warm": None}

    def finish(u_next, status):
        u_next = _sequential_clip_kernel(u_next, lo, hi, step, 0.0)
        info["status"] = status
        info["at_command_bound"] = int(np.count_nonzero((u_next == lo) | (u_next == hi)))
        du = np.diff(u_next, prepend=0.0)
        tol = 1e-12 * step if use_slew else 0.0
        info["at_slew_bound"] = int(np.count_nonzero(np.abs(du) >= step - tol)) if use_slew else 0
        info["time_s"] = time.perf_counter() - t0
        return u_next, info

    def feasible(x, tol=0.0):
        return bool(np.all((x >= lo - tol) & (x <= hi + tol))
                    and (not use_slew or np.all(np.abs(np.diff(x, prepend=0.0)) <= step + tol)))

    u_free = norm_optimal_step(sys, e, u, q=q, r=r, s=s)
    if N == 0 or feasible(u_free):
        return finish(u_free, "unconstrained")

    lq = _LQ(sys, N, slew=use_slew)
    W3, Y3 = _targets(sys, e, u, q, r, s, N)
    e_hat = Y3[:, 0]
    if rho is None:
        wq, wr = weights(q, N), weights(r, N) + weights(s, N)
        top = float(np.max(wq)) * _peak_gain(sys) ** 2 + float(np.max(wr))
        low = max(float(np.min(wr)), 1e-6 * top)
        rho = math.sqrt(top * low)
    m = 2 if use_slew else 1
    if warm is not None and np.shape(warm.get("z", ())) == (m, N):
        z, w = np.array(warm["z"], float), np.array(warm["w"], float)
        rho = float(warm.get("rho", rho))
    else:
        z = np.stack([np.clip(u_free, lo, hi)] + ([np.clip(np.diff(u_free, prepend=0.0), -step, step)]
                                                  if use_slew else []))
        w = np.zeros((m, N))
    W = np.concatenate([W3, np.full((N, m), rho / 2)], axis=1)
    Y = np.concatenate([Y3, np.zeros((N, m))], axis=1)
    gains = lq.gains(W)
    W0 = np.concatenate([W3, np.zeros((N, m))], axis=1)
    Y0 = np.concatenate([Y3, np.zeros((N, m))], axis=1)
    scale_g = None

    def polished():
        """The active set of ADMM's iterate, refined a few rounds as a primal-dual active-set method
        (violated constraints added, those with wrong-sign multipliers dropped), each round an
        exact solve; (x, worst relative KKT violation) or (None, inf)."""
        nonlocal scale_g
        mode, side, c = _active_set(z, w, rho, lo, hi, step, use_slew)
        if scale_g is None:
            g0 = _gradient(sys, e_hat, u, np.zeros(N), q, r, s, N)
            scale_g = max(float(np.max(np.abs(g0))), 1e-300)
        tol_x = 1e-12 * max(1.0, abs(lo) if math.isfinite(lo) else 0.0, abs(hi) if math.isfinite(hi) else 0.0)
        for _ in range(refine_rounds):
            if not np.any(mode):
                return None, math.inf
            x = lq.solve(W0, Y0, lq.gains(W0, mode), c)
            cside = np.where(np.abs(x - hi) <= tol_x, 1.0, np.where(np.abs(x - lo) <= tol_x, -1.0, 0.0))
            cside[mode == 1] = side[mode == 1]
            if use_slew:
                du = np.diff(x, prepend=0.0)
                sside = np.where(np.abs(du - step) <= tol_x, 1.0, np.where(np.abs(du + step) <= tol_x, -1.0, 0.0))
                sside[mode == 2] = side[mode == 2]
            else:
                sside = np.zeros(N)
            viol = _kkt_kernel(_gradient(sys, e_hat, u, x, q, r, s, N), mode, cside, sside) / scale_g
            wrong = (mode != 0) & (viol > kkt_tol)
            # both at once, as the primal-dual active-set method does: violated bounds in, bounds
            # whose multipliers have the wrong sign out
            added = _add_violated(x, mode, side, c, lo, hi, step, use_slew, tol_x)
            if not added and not np.any(wrong):
                worst = float(np.max(viol))
                return (x, worst) if worst <= kkt_tol else (None, worst)
            mode[wrong] = 0
        return None, math.inf

    alpha = 1.6                                     # over-relaxation (Boyd et al. 2011, sec. 3.4.3)
    x = u_free
    rescaled = 0
    it = 0
    for it in range(1, int(max_iter) + 1):
        Y[:, 3] = z[0] - w[0]
        if use_slew:
            Y[:, 4] = z[1] - w[1]
        x = lq.solve(W, Y, gains)
        mx = np.stack([x] + ([np.diff(x, prepend=0.0)] if use_slew else []))
        mx_rel = alpha * mx + (1 - alpha) * z
        z_old = z
        z = mx_rel + w
        np.clip(z[0], lo, hi, out=z[0])
        if use_slew:
            np.clip(z[1], -step, step, out=z[1])
        w = w + mx_rel - z
        if it % check_every == 0:
            x_pol, viol = polished()
            if x_pol is not None and viol <= kkt_tol:
                info.update(iterations=it, kkt_violation=viol, rho=rho, warm={"z": z, "w": w, "rho": rho})
                return finish(x_pol, "solved")
        # residual balancing, a few times early on (each costs one Riccati pass)
        if rescaled < 6 and it % 50 == 0:
            r_p = float(np.max(np.abs(mx - z)))
            r_d = rho * float(np.max(np.abs(z - z_old)))
            if r_p > 0 and r_d > 0:
                ratio = math.sqrt(r_p / (r_d / rho))
                if ratio > 5 or ratio < 0.2:
                    rho_new = rho * min(max(ratio, 1e-3), 1e3)
                    w = w * (rho / rho_new)
                    rho = rho_new
                    W[:, 3:] = rho / 2
                    gains = lq.gains(W)
                    rescaled += 1
    info.update(iterations=it, kkt_violation=math.nan, rho=rho, warm={"z": z, "w": w, "rho": rho})
    return finish(z[0] if not use_slew else x, "max_iter")


def _active_set(z, w, rho, lo, hi, step, use_slew):
    """The constraints ADMM's iterate holds active (OSQP's rule, Stellato et al. 2020:
    lower if ``z - l < -y``, upper if ``u - z < y``, ``y = rho w``), as the recursions' modes: 1
    u(t) fixed at a command bound, 2 u(t) - u(t-1) fixed at the slew step; ``side`` -1 lower, +1
    upper; ``c`` the value."""
    N = z.shape[1]
    y = rho * w
    mode = np.zeros(N, np.int8)
    side = np.zeros(N)
    c = np.zeros(N)
    lower = z[0] - lo < -y[0]
    upper = (hi - z[0] < y[0]) & ~lower
    mode[lower | upper] = 1
    side[lower], side[upper] = -1.0, 1.0
    c[lower], c[upper] = lo, hi
    if use_slew:
        s_lo = (z[1] + step < -y[1]) & (mode == 0)
        s_hi = (step - z[1] < y[1]) & (mode == 0) & ~s_lo
        mode[s_lo | s_hi] = 2
        side[s_lo], side[s_hi] = -1.0, 1.0
        c[s_lo], c[s_hi] = -step, step
    return mode, side, c


def _add_violated(x, mode, side, c, lo, hi, step, use_slew, tol):
    """Add the constraints ``x`` violates to the active set (in place); how many were added."""
    free = mode == 0
    below, above = free & (x < lo - tol), free & (x > hi + tol)
    mode[below | above] = 1
    side[below], side[above] = -1.0, 1.0
    c[below], c[above] = lo, hi
    n = int(np.count_nonzero(below | above))
    if use_slew:
        du = np.diff(x, prepend=0.0)
        free = mode == 0
        s_lo, s_hi = free & (du < -step - tol), free & (du > step + tol)
        mode[s_lo | s_hi] = 2
        side[s_lo], side[s_hi] = -1.0, 1.0
        c[s_lo], c[s_hi] = -step, step
        n += int(np.count_nonzero(s_lo | s_hi))
    return n


# --- the law ------------------------------------------------------------------------------------

#: solver status in the law's state and metrics (state holds numbers only)
STATUS_CODES = {"unconstrained": 0.0, "solved": 1.0, "max_iter": 2.0, "basis": 3.0}


def weight_profile(spec, t_s, key: str = "q") -> np.ndarray | float:
    """A weight of the law config as per-sample values on the instants ``t_s``.

    ``spec``: a number (the same weight at every sample), or a list of ``[t_s, value]`` pairs,
    the first at t = 0, times increasing: the weight is ``value`` from its ``t_s`` until the
    next pair's (piecewise constant).
    """
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return float(spec)
    where = ("controller", key)
    if isinstance(spec, list) and not all(isinstance(p, list) and len(p) == 2 for p in spec):
        spec = None
    msg = (f"controller.{key}: expected a number or a list of [t_s, value] pairs (the first at t_s = 0, "
           f"times increasing, values >= 0)")
    if not isinstance(spec, list) or not spec:
        raise ConfigError(msg, key=where)
    try:
        pts = np.array([[float(a), float(b)] for a, b in spec])
    except (TypeError, ValueError):
        raise ConfigError(msg, key=where) from None
    if (pts[0, 0] != 0 or np.any(np.diff(pts[:, 0]) <= 0) or np.any(pts[:, 1] < 0)
            or not np.all(np.isfinite(pts))):
        raise ConfigError(msg, key=where)
    idx = np.searchsorted(pts[:, 0], np.asarray(t_s, float) - np.asarray(t_s, float)[:1], side="right") - 1
    return pts[np.clip(idx, 0, None), 1]


def _check_weight(spec, key):
    weight_profile(spec, np.zeros(1), key)
    if isinstance(spec, (int, float)) and not isinstance(spec, bool) and not (math.isfinite(spec) and spec >= 0):
        raise ConfigError(f"controller.{key}: a weight must be a finite number >= 0, got {spec}", key=("controller", key))


class _Weight(Field):
    """A weight: a number >= 0 or a list of ``[t_s, value]`` pairs (:func:`weight_profile`)."""

    def __init__(self, default, doc):
        super().__init__("any", default, doc)

    def validate(self, v, path, ctx):
        try:
            _check_weight(v, path[-1])
        except ConfigError as exc:
            raise ctx.error(path, str(exc).split(": ", 1)[-1]) from None
        return float(v) if isinstance(v, (int, float)) else [[float(a), float(b)] for a, b in v]

    def json_schema(self):
        return {"anyOf": [{"type": "number", "minimum": 0},
                          {"type": "array", "items": {"type": "array", "items": {"type": "number"},
                                                      "minItems": 2, "maxItems": 2}}],
                "default": self.default, "description": self.doc}


_WEIGHT_DOC = ("a number, or [[t_s, value], ...]: piecewise constant, value from t_s (the first at 0) to the "
               "next pair's t_s")


class NormOptimal(LearningLaw):
    """Norm-optimal ILC (Amann, Owens & Rogers 1996): each update minimises (1) under (2), in O(N n^2).

    The model is ``S P`` of the rig (profile ``model``: plant and the fixed ``C_fb`` closed
    around it) or of ``model`` in the config (a plant ``{b, a}``, DAC V -> sensor V in z^-1;
    the rig's declared ``feedback`` closed around it). The constraints bound the feedforward the
    law sends: on a rig without in-trial feedback that is the command itself, so the driver's
    limiter never clips it; under a feedback law they bound ``u_ff`` only.
    """

    name = "norm_optimal"
    CONFIG = Section({
        "rig_feedback": Field("bool", True, "run under the rig's fixed C_fb (profile 'feedback'); false: open loop "
                              "and S = 1 in the model"),
        "q": _Weight(1.0, "weight Q of the predicted error e_{k+1} (per sensor V^2): " + _WEIGHT_DOC),
        "r": _Weight(0.01, "weight R of the input change u_{k+1} - u_k (per DAC V^2): " + _WEIGHT_DOC),
        "s": _Weight(0.0, "weight S of the input u_{k+1} (per DAC V^2): " + _WEIGHT_DOC),
        "model": Section({
            "b": Field("floats", None, "numerator of the plant P(z) in z^-1 (DAC V -> sensor V); null: the rig "
                       "profile's model.plant", nullable=True, min_length=1, max_length=64, min=-1e12, max=1e12),
            "a": Field("floats", None, "denominator of P(z) in z^-1, a[0] != 0 (with b)", nullable=True,
                       min_length=1, max_length=64, min=-1e12, max=1e12),
        }, doc="the plant the law learns with (the rig's C_fb is closed around it)"),
        "constraints": Section({
            "enabled": Field("bool", True, "false: the unconstrained update (1) whatever the limits"),
            "command_v": Field("floats", None, "[lo, hi] of the feedforward in V; null: the rig's "
                               "limits.command_v", nullable=True, length=2, min=-1e4, max=1e4),
            "slew_v_per_s": Field("float", None, "largest rate of change of the feedforward in V/s; null: the "
                                  "rig's limits.slew_v_per_s", nullable=True, min=0, exclusive_min=True, max=1e12),
        }, doc="bounds the constrained update keeps (ADMM with the O(N) solve, polished to the exact minimiser)"),
        "basis": Section({
            "kind": Field("str", None, "restrict u = Psi theta to this basis of ilcrun.bases, on the trial mapped to "
                          "[0, 2 pi] (Aarnoudse 2019 ch. 3); null: every sample free", nullable=True,
                          choices=("gaussian", "multiquadric", "inverse_multiquadric", "inverse_quadratic",
                                   "fourier", "polynomial")),
            "n_functions": Field("int", 30, "number of basis functions (fourier: odd)", min=1, max=1000),
            "eta": Field("float", 1.0, "shape factor of radial bases in 1/rad", min=0, exclusive_min=True, max=1e6),
        }, doc="the basis-restricted update"),
        "max_admm_iterations": Field("int", 500, "ADMM iterations of a constrained update before it gives up "
                                     "(status max_iter: the last iterate, projected on the bounds)",
                                     min=10, max=100000),
    }, doc="norm-optimal ILC, O(N n^2), with actuator constraints (Amann, Owens & Rogers 1996)")

    def __init__(self, sys, fs_hz: float, q=1.0, r=0.01, s=0.0, rig_feedback: bool = True,
                 command_v=None, slew_step_v=None, basis=None, max_admm_iterations: int = 500):
        self.sys = sys
        self.fs_hz = float(fs_hz)
        self.q, self.r, self.s = q, r, s
        self.rig_feedback = bool(rig_feedback)
        self.command_v = None if command_v is None else (float(command_v[0]), float(command_v[1]))
        self.slew_step_v = None if slew_step_v is None or not math.isfinite(slew_step_v) else float(slew_step_v)
        if self.command_v == (-math.inf, math.inf):
            self.command_v = None
        self.basis = basis
        self.max_admm_iterations = int(max_admm_iterations)

    @property
    def constrained(self) -> bool:
        return self.command_v is not None or self.slew_step_v is not None

    @classmethod
    def from_config(cls, cfg, problem):
        for k in ("q", "r", "s"):
            _check_weight(cfg[k], k)
        use_fb = cfg["rig_feedback"] and problem.feedback is not None and not problem.feedback.is_zero
        pm = problem.model or {}
        mb, ma = cfg["model"]["b"], cfg["model"]["a"]
        if (mb is None) != (ma is None):
            raise ConfigError("controller.model: give both b and a of the plant (or neither: the rig's model)",
                              key=("controller", "model"))
        plant = {"b": mb, "a": ma} if mb is not None else pm.get("plant")
        if plant is None:
            raise ConfigError(f"controller.model: rig '{problem.rig_name}' has no 'model' section: give the plant "
                              f"as model: {{b: [...], a: [...]}} (z^-1, DAC V -> sensor V)", key=("controller", "model"))
        fb = (pm.get("feedback") or problem.feedback) if use_fb else None
        try:
            sys = process_model({"plant": plant}, fb, problem.fs_hz)
        except ValueError as exc:
            raise ConfigError(f"controller.model: {exc}", key=("controller", "model")) from None
        con = cfg["constraints"]
        command_v = slew = None
        if con["enabled"]:
            command_v = tuple(con["command_v"]) if con["command_v"] is not None else tuple(problem.info.command_range_v)
            if not command_v[0] <= command_v[1]:
                raise ConfigError(f"controller.constraints.command_v: [{command_v[0]:g}, {command_v[1]:g}] is not "
                                  f"an interval (lo <= hi)", key=("controller", "constraints", "command_v"))
            slew = (con["slew_v_per_s"] / problem.fs_hz if con["slew_v_per_s"] is not None
                    else problem.info.slew_step_v)
            if command_v == (-math.inf, math.inf):
                command_v = None
        basis = None
        if cfg["basis"]["kind"] is not None:
            from ilcrun.bases import make_basis

            b = cfg["basis"]
            try:
                basis = make_basis(b["kind"], b["n_functions"], b["eta"])
            except ValueError as exc:
                raise ConfigError(f"controller.basis: {exc}", key=("controller", "basis")) from None
        law = cls(sys, problem.fs_hz, cfg["q"], cfg["r"], cfg["s"], cfg["rig_feedback"], command_v, slew, basis,
                  cfg["max_admm_iterations"])
        if basis is not None and law.constrained:
            raise ConfigError("controller.basis: the basis-restricted update has no constraints; set "
                              "controller.constraints.enabled: false (the rig has limits "
                              f"{problem.info.command_range_v} V)", key=("controller", "basis"))
        return law

    def preflight(self, tasks):
        """Refuse a basis of more functions than a record has samples."""
        if self.basis is None:
            return
        for task in tasks:
            if self.basis.n_basis > task.n:
                raise ConfigError(f"controller.basis.n_functions: {self.basis.n_basis} functions for the {task.n}-"
                                  f"sample record of iteration {task.iteration}", key=("controller", "basis"))

    def _weights(self, task: Task):
        return tuple(weight_profile(w, task.t_s, k) for w, k in ((self.q, "q"), (self.r, "r"), (self.s, "s")))

    def _psi(self, task: Task) -> np.ndarray:
        """The basis on the record: ``psi(2 pi n / N)`` (the trial mapped to [0, 2 pi])."""
        return self.basis(2 * np.pi * np.arange(task.n) / task.n)

    def start(self, task: Task) -> dict:
        st = {"u_ff": np.zeros(task.n), "admm_z": np.zeros((0, 0)), "admm_w": np.zeros((0, 0)),
              "admm_rho": math.nan, "solver_status": math.nan, "solver_iterations": 0.0, "solver_time_s": 0.0,
              "at_command_bound": 0.0, "at_slew_bound": 0.0, "kkt_violation": 0.0, "predicted_cost": math.nan}
        if self.basis is not None:
            st["theta"] = np.zeros(self.basis.n_basis)
        return st

    def update(self, state, task: Task, record: Record, next_task: Task) -> dict:
        e = np.asarray(record.e, float)
        u = np.asarray(record.u_ff, float)
        q, r, s = self._weights(task)
        t0 = time.perf_counter()
        out = {}
        if self.basis is not None:
            theta, u_next = self._basis_step(e, u, q, r, s, task)
            info = {"status": "basis", "iterations": 0, "at_command_bound": 0, "at_slew_bound": 0,
                    "kkt_violation": 0.0, "warm": None}
            out["theta"] = theta
        elif self.constrained:
            warm = None
            if np.isfinite(state.get("admm_rho", math.nan)):
                warm = {"z": np.asarray(state["admm_z"]), "w": np.asarray(state["admm_w"]),
                        "rho": float(state["admm_rho"])}
            u_next, info = constrained_step(self.sys, e, u, q=q, r=r, s=s,
                                            command_v=self.command_v or (-math.inf, math.inf),
                                            slew_v_per_sample=self.slew_step_v, warm=warm,
                                            max_iter=self.max_admm_iterations)
        else:
            u_next = norm_optimal_step(self.sys, e, u, q=q, r=r, s=s)
            info = {"status": "unconstrained", "iterations": 0, "at_command_bound": 0, "at_slew_bound": 0,
                    "kkt_violation": 0.0, "warm": None}
        dt = time.perf_counter() - t0
        warm = info.get("warm")
        out.update({
            "u_ff": fit_length(u_next, next_task.n),
            "admm_z": np.asarray(warm["z"]) if warm else np.zeros((0, 0)),
            "admm_w": np.asarray(warm["w"]) if warm else np.zeros((0, 0)),
            "admm_rho": float(warm["rho"]) if warm else math.nan,
            "solver_status": STATUS_CODES[info["status"]],
            "solver_iterations": float(info["iterations"]),
            "solver_time_s": float(dt),
            "at_command_bound": float(info["at_command_bound"]),
            "at_slew_bound": float(info["at_slew_bound"]),
            "kkt_violation": float(info["kkt_violation"]),
            "predicted_cost": _cost(self.sys, e, u, u_next, q, r, s),
        })
        return out

    def _basis_step(self, e, u, q, r, s, task):
        """theta of Aarnoudse 2019 eq. 3.23 in lifted form: ``(GPsi)^T Q GPsi + Psi^T (R + S) Psi``
        against ``(GPsi)^T Q (e_k + G u_k) + Psi^T R u_k``, the columns ``G psi_j`` by the model's
        O(N n^2) response (:func:`lifted_apply`)."""
        N = e.size
        psi = self._psi(task)
        gpsi = np.column_stack([lifted_apply(self.sys, psi[:, j]) for j in range(psi.shape[1])])
        qw, rw, sw = weights(q, N), weights(r, N), weights(s, N)
        e_hat = e + lifted_apply(self.sys, u)
        A = gpsi.T @ (qw[:, None] * gpsi) + psi.T @ ((rw + sw)[:, None] * psi)
        b = gpsi.T @ (qw * e_hat) + psi.T @ (rw * u)
        theta = np.linalg.lstsq(A, b, rcond=None)[0] if np.linalg.matrix_rank(A) < A.shape[0] else \
            np.linalg.solve(A, b)
        return theta, psi @ theta

    def extra_metrics(self, state):
        """Per iteration: the solver's status code (:data:`STATUS_CODES`), ADMM iterations, wall time
        (the one host-dependent number a run records), samples at the command and slew bounds, the
        KKT violation of the accepted solution and the model-predicted cost J of (1)."""
        return {k: float(state[k]) for k in ("solver_status", "solver_iterations", "solver_time_s",
                                             "at_command_bound", "at_slew_bound", "kkt_violation",
                                             "predicted_cost")}
