"""Q-filter convergence conditions for frequency-domain and projection ILC, Feng et al. 2017.

The learning law (Feng eq. 4) is ``uff_{i+1} = Q (uff_i + L e_i)`` on a plant ``P`` in a
feedback loop with ``C_fb`` (``S = 1/(1 + C_fb P)``, eq. 5), and the feedforward converges if

* LTI Q (eq. 5):  ``|| Q(z) (1 - L(z) S(z) P(z)) ||_inf < 1``  (:func:`qfilter_condition`);
* LTV Q (eq. 27): ``sigma_max( Q_LTV (I - L S P) ) < 1`` in the lifted domain, with
  ``Q_LTV`` the moving-window zero-phase Butterworth of section III.B and eq. (21) driven
  by a bandwidth profile ``Omega(k)`` (eq. 20) (:func:`ltv_condition`). The projection
  step of eq. (26) has unit norm, so it does not enter the condition.

Q is the zero-phase (forward-backward) Butterworth low-pass: its frequency response is
``|H_butter(e^{j w})|^2``, real and non-negative.

Transfer functions are ``(b, a)`` pairs in z^-1 (scipy.signal convention). Feng's
nanopositioner model eq. (28) and feedback controller eq. (29), written there in
positive powers of z, are :data:`FENG2017_PLANT` and :data:`FENG2017_FEEDBACK` here
(sample rate :data:`FENG2017_FS_HZ` = 2.5 kHz).

The learning filter ``learning="zpetc"``
---------------------------------------
Feng uses a ZPETC for ``L ~ (S P)^{-1}``. A ZPETC of ``S P`` itself does not exist
with Feng's controller: ``C_fb`` of eq. (29) has a pole at z = 1 (its denominator
sums to 0), so ``S P = P / (1 + C_fb P)`` has a zero at z = 1 and Tomizuka's gain
``1 / B_u(1)^2`` is infinite. We use the exact identity

    (S P)^{-1} = (1 + C_fb P) / P = P^{-1} + C_fb

and approximate only ``P^{-1}`` by the ZPETC: ``L = ZPETC(P) + C_fb``. Then
``L S P = (F P + C_fb P) / (1 + C_fb P)`` with ``F P`` zero-phase and 1 at DC, so
``L S P -> 1`` at low frequency; the integrator is cancelled analytically
(``C_fb S P = b_c b_p / (a_p a_c + b_p b_c)``). Without feedback, ``L = ZPETC(P)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilcrun.design._tf import as_tf, process_sensitivity, tf_response
from ilcrun.filters.ltv import ltv_zero_phase_butter, ltv_zero_phase_butter_adjoint
from ilcrun.filters.zpetc import Zpetc, zpetc

#: Feng et al. 2017 eq. (28), nanopositioner x axis, ZOH at 2.5 kHz, in z^-1:
#: ``(0.0128 z^-1 - 0.055 z^-2 + 0.113 z^-3 - 0.108 z^-4 + 0.0417 z^-5) /
#: (1 - 4.11 z^-1 + 7.09 z^-2 - 6.382 z^-3 + 2.983 z^-4 - 0.5796 z^-5)``.
FENG2017_PLANT = (np.array([0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417]),
                  np.array([1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]))
#: Feng et al. 2017 eq. (29), notch + integral feedback controller, in z^-1.
FENG2017_FEEDBACK = (np.array([0.05239, -0.03764, -0.03892, 0.05112]),
                     np.array([1.0, -2.355, 2.226, -0.871]))
#: Feng et al. 2017 section IV.A.
FENG2017_FS_HZ = 2500.0


class _Learning:
    """A learning filter L with ``lsp(f)`` = L S P response and time-domain ``L S P`` and its transpose."""

    def __init__(self, plant, feedback, learning, margin):
        self.plant = as_tf(plant, "plant")
        self.feedback = None if feedback is None else as_tf(feedback, "feedback")
        self.sp = process_sensitivity(self.plant, self.feedback)
        self.kind = "custom"
        self.zpetc: Zpetc | None = None
        self.tf = None
        self.freq_fun = None
        self.op = None
        if isinstance(learning, str):
            if learning != "zpetc":
                raise ValueError(f"learning must be 'zpetc', a (b, a) pair or a callable, got {learning!r}")
            self.kind = "zpetc"
            self.zpetc = zpetc(*self.plant, margin=margin)
            if self.feedback is not None:
                bp, _ = self.plant
                bc, _ = self.feedback
                self.c_sp = (np.convolve(bc, bp), self.sp[1])  # C_fb S P, integrator cancelled
        elif isinstance(learning, Zpetc):
            self.kind = "zpetc-object"
            self.zpetc = learning
        elif callable(learning):
            self.kind = "callable"
            self.freq_fun = learning
        elif hasattr(learning, "apply") and hasattr(learning, "apply_adjoint"):
            self.kind = "operator"
            self.op = learning
        else:
            self.kind = "tf"
            self.tf = as_tf(learning, "learning")

    def lsp(self, f_cps):
        """Frequency response of ``L S P``."""
        sp = tf_response(self.sp, f_cps)
        if self.kind == "zpetc":
            out = self.zpetc.frequency_response(f_cps) * sp
            if self.feedback is not None:
                out = out + tf_response(self.c_sp, f_cps)
            return out
        if self.kind == "zpetc-object":
            return self.zpetc.frequency_response(f_cps) * sp
        if self.kind == "callable":
            return np.asarray(self.freq_fun(np.asarray(f_cps, dtype=float)), dtype=complex) * sp
        if self.kind == "tf":
            return tf_response(self.tf, f_cps) * sp
        if hasattr(self.op, "frequency_response"):
            return self.op.frequency_response(f_cps) * sp
        raise ValueError("this learning operator has no frequency_response")

    def apply_lsp(self, x):
        """``L S P x`` on a finite record (zero initial state)."""
        from scipy import signal

        spx = signal.lfilter(*self.sp, x)
        if self.kind in ("zpetc", "zpetc-object"):
            out = self.zpetc.apply(spx)
            if self.kind == "zpetc" and self.feedback is not None:
                out = out + signal.lfilter(*self.c_sp, x)
            return out
        if self.kind == "tf":
            return signal.lfilter(*self.tf, spx)
        if self.kind == "operator":
            return self.op.apply(spx)
        raise ValueError("a frequency-response callable cannot be applied in the time domain; pass 'zpetc', "
                         "(b, a) or an object with apply/apply_adjoint")

    def apply_lsp_adjoint(self, x):
        """``(L S P)^T x``: causal Toeplitz parts transpose as flip-filter-flip."""
        from scipy import signal

        def sp_t(v):
            return signal.lfilter(*self.sp, v[::-1])[::-1]
        if self.kind in ("zpetc", "zpetc-object"):
            out = sp_t(self.zpetc.apply_adjoint(x))
            if self.kind == "zpetc" and self.feedback is not None:
                out = out + signal.lfilter(*self.c_sp, x[::-1])[::-1]
            return out
        if self.kind == "tf":
            return sp_t(signal.lfilter(*self.tf, x[::-1])[::-1])
        if self.kind == "operator":
            return sp_t(self.op.apply_adjoint(x))
        raise ValueError("a frequency-response callable cannot be applied in the time domain")


def _check_q(q_order, q_cutoff_hz, fs_hz):
    if not 0 < q_cutoff_hz < fs_hz / 2:
        raise ValueError(f"q_cutoff_hz must lie in (0, {fs_hz / 2:g}) Hz, got {q_cutoff_hz!r}")
    if int(q_order) != q_order or q_order < 1:
        raise ValueError("q_order must be a positive integer")


def zero_phase_butter_response(f_hz, cutoff_hz: float, fs_hz: float, order: int = 4):
    """``|H_butter(e^{j 2 pi f/fs})|^2``: the frequency response of forward-backward Butterworth filtering."""
    from scipy import signal

    sos = signal.butter(int(order), cutoff_hz, btype="low", fs=fs_hz, output="sos")
    _, h = signal.sosfreqz(sos, worN=np.atleast_1d(np.asarray(f_hz, dtype=float)), fs=fs_hz)
    return np.abs(h) ** 2


def _bands(f, bad):
    """Contiguous runs of ``bad`` as (f_start, f_stop) pairs."""
    out = []
    idx = np.flatnonzero(bad)
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 1)
        starts = np.r_[idx[0], idx[breaks + 1]]
        stops = np.r_[idx[breaks], idx[-1]]
        out = [(float(f[s]), float(f[e])) for s, e in zip(starts, stops)]
    return out


@dataclass
class QFilterCondition:
    """Result of :func:`qfilter_condition` (Feng eq. 5).

    ``value[k] = |Q(f_k) (1 - L S P(f_k))|`` on ``f_hz``; ``norm_inf`` its maximum at
    ``f_peak_hz``; ``holds`` is ``norm_inf < 1``; ``fail_bands_hz`` the frequency
    intervals (grid points) where ``value >= 1``.
    """

    f_hz: np.ndarray
    q_mag: np.ndarray
    lsp: np.ndarray
    value: np.ndarray
    norm_inf: float
    f_peak_hz: float
    holds: bool
    fail_bands_hz: list
    q_order: int
    q_cutoff_hz: float
    fs_hz: float
    learning: str

    def to_dict(self) -> dict:
        return {
            "q_order": int(self.q_order), "q_cutoff_hz": float(self.q_cutoff_hz), "fs_hz": float(self.fs_hz),
            "learning": self.learning, "norm_inf": float(self.norm_inf), "f_peak_hz": float(self.f_peak_hz),
            "holds": bool(self.holds), "fail_bands_hz": [list(b) for b in self.fail_bands_hz],
            "f_hz": self.f_hz.tolist(), "q_mag": self.q_mag.tolist(), "value": self.value.tolist(),
            "lsp_mag": np.abs(self.lsp).tolist(), "lsp_phase_deg": np.degrees(np.angle(self.lsp)).tolist(),
        }


def qfilter_condition(plant, feedback, q_order: int, q_cutoff_hz: float, fs_hz: float, learning="zpetc",
                      n_freq: int = 8192, zpetc_margin: float = 0.05) -> QFilterCondition:
    """Frequency-domain ILC convergence condition ``||Q (1 - L S P)||_inf < 1``, Feng 2017 eq. (4)-(5).

    Parameters
    ----------
    plant : (b, a)
        ``P(z)`` in z^-1.
    feedback : (b, a) or None
        ``C_fb(z)`` in z^-1; None for no feedback (``S = 1``).
    q_order, q_cutoff_hz : int, float
        One-way Butterworth order and -3 dB cutoff (Hz) of the zero-phase Q
        (``|Q| = |H_butter|^2``, phase 0).
    fs_hz : float
        Sample rate in Hz.
    learning : "zpetc", (b, a), callable or Zpetc
        ``"zpetc"``: ``L = ZPETC(P) + C_fb`` (see the module docstring);
        ``(b, a)``: a causal L in z^-1; a callable ``f_cps -> L(e^{j 2 pi f})`` (complex),
        e.g. for a non-causal lead; or a :class:`~ilcrun.filters.Zpetc` used as L.
    n_freq : int
        Number of frequencies on [0, fs/2] (the sup is taken over this grid).
    zpetc_margin : float
        Zeros of P with ``|z| >= 1 - margin`` are treated as unacceptable by the ZPETC.
    """
    _check_q(q_order, q_cutoff_hz, fs_hz)
    lrn = _Learning(plant, feedback, learning, zpetc_margin)
    f_hz = np.linspace(0.0, fs_hz / 2, int(n_freq))
    q = zero_phase_butter_response(f_hz, q_cutoff_hz, fs_hz, q_order)
    lsp = lrn.lsp(f_hz / fs_hz)
    value = np.abs(q * (1.0 - lsp))
    k = int(np.argmax(value))
    return QFilterCondition(
        f_hz=f_hz, q_mag=q, lsp=lsp, value=value, norm_inf=float(value[k]), f_peak_hz=float(f_hz[k]),
        holds=bool(value[k] < 1.0), fail_bands_hz=_bands(f_hz, value >= 1.0), q_order=int(q_order),
        q_cutoff_hz=float(q_cutoff_hz), fs_hz=float(fs_hz), learning=lrn.kind,
    )


@dataclass
class LtvCondition:
    """Result of :func:`ltv_condition` (Feng eq. 27).

    ``sigma_max`` is the power-iteration estimate of ``sigma_max(Q_LTV (I - L S P))``;
    each iterate ``||M v||`` with ``||v|| = 1`` is a lower bound on the true value and
    increases monotonically. ``holds`` is ``sigma_max < 1``; ``converged`` says whether
    the relative change fell below ``tol`` within ``n_iter`` iterations.
    """

    sigma_max: float
    holds: bool
    converged: bool
    iterations: int
    n_samples: int
    n_cutoffs: int
    window: int
    trim: int
    history: list

    def to_dict(self) -> dict:
        return {"sigma_max": float(self.sigma_max), "holds": bool(self.holds), "converged": bool(self.converged),
                "iterations": int(self.iterations), "n_samples": int(self.n_samples),
                "n_cutoffs": int(self.n_cutoffs), "window": int(self.window), "trim": int(self.trim),
                "history": [float(h) for h in self.history]}


def ltv_condition(plant, feedback, cutoff_hz_profile, fs_hz: float, q_order: int = 4, learning="zpetc",
                  n_iter: int = 200, tol: float = 1e-6, window: int | None = None,
                  resolution_hz: float | None = 1.0, seed: int = 0, zpetc_margin: float = 0.05,
                  trim: int = 0, progress=None) -> LtvCondition:
    """LTV Q-filter convergence condition ``sigma_max(Q_LTV (I - L S P)) < 1``, Feng 2017 eq. (27).

    ``M = Q_LTV (I - L S P)`` acts on length-N records, N = ``len(cutoff_hz_profile)``;
    ``Q_LTV`` is :func:`~ilcrun.filters.ltv_zero_phase_butter` with the profile
    ``Omega(k)`` (eq. 20-21), ``S P`` the causal lifted system from rest (eq. 2),
    ``L`` as in :func:`qfilter_condition` (here a time-domain L: "zpetc", (b, a), a
    Zpetc, or an object with ``apply``/``apply_adjoint``).

    ``sigma_max`` is found by power iteration on ``M^T M`` using only the operators
    ``x -> M x`` and ``x -> M^T x`` (causal parts transpose as flip-filter-flip, the
    grouped Q_LTV through :func:`~ilcrun.filters.ltv_zero_phase_butter_adjoint`); no
    N x N matrix is formed, cost O(N * (number of cutoffs + filter orders)) per step.

    Parameters
    ----------
    cutoff_hz_profile : array_like, shape (N,)
        ``Omega(k)`` in Hz (e.g. eq. 20, optionally smoothed).
    n_iter, tol : int, float
        Iteration cap and relative-change tolerance.
    seed : int
        Seed of the random start vector (deterministic).
    trim : int
        Samples at each end of the record left out of the condition: the operator is
        ``R M R^T`` with ``R`` keeping samples ``trim .. N-1-trim`` (inputs there are zero,
        outputs there are ignored). 0 (default) is Feng's eq. (27) over the whole record.
    progress : callable, optional
        Called as ``progress(it, n_iter, sigma)`` after each power-iteration step ``it`` with
        its estimate ``sigma`` (a lower bound of ``sigma_max``); the run may stop before ``n_iter``.

    Notes
    -----
    On a finite record the boundary rows matter. With a ZPETC learning filter,
    ``|1 - L S P|`` is huge at high frequency (about 5.4e3 at Nyquist for Feng's P,
    eq. 28), and the zero-padded Q of section III.B sees only half of its kernel at
    the first samples, so it cannot cancel that gain there: for Feng's P, C_fb and a
    constant 120 Hz Q, ``sigma_max`` over the whole record is about 178 (singular
    vectors on the first ~5 samples) although ``||Q (1 - L S P)||_inf = 0.58``; with
    ``trim`` of a few dozen samples the lifted value drops below the frequency-domain
    norm. The whole-record value is the honest eq. (27) answer; ``trim`` tells the
    boundary problem apart from a bandwidth-profile problem.
    """
    prof = np.asarray(cutoff_hz_profile, dtype=float)
    if prof.ndim != 1 or prof.size < 2:
        raise ValueError("cutoff_hz_profile must be a 1-D array of at least 2 samples (Hz)")
    _check_q(q_order, float(np.min(prof)), fs_hz)
    lrn = _Learning(plant, feedback, learning, zpetc_margin)
    n = prof.size
    qr = resolution_hz if resolution_hz is not None else 0
    levels = np.unique(np.round(prof / qr) * qr if qr else prof)
    if window is None:
        from ilcrun.filters.ltv import default_window
        window = default_window(float(levels.min()), fs_hz, q_order)
    kw = dict(fs_hz=fs_hz, order=q_order, window=window, resolution_hz=resolution_hz)

    trim = int(trim)
    if trim < 0 or 2 * trim >= n:
        raise ValueError("trim must be >= 0 and leave samples in the record")
    keep = np.zeros(n, dtype=bool)
    keep[trim:n - trim] = True

    def m(x):
        x = np.where(keep, x, 0.0)
        return np.where(keep, ltv_zero_phase_butter(x - lrn.apply_lsp(x), prof, **kw), 0.0)

    def mt(x):
        x = np.where(keep, x, 0.0)
        w = ltv_zero_phase_butter_adjoint(x, prof, **kw)
        return np.where(keep, w - lrn.apply_lsp_adjoint(w), 0.0)

    v = np.where(keep, np.random.default_rng(seed).standard_normal(n), 0.0)
    v /= np.linalg.norm(v)
    history = []
    sigma = 0.0
    converged = False
    it = 0
    for it in range(1, int(n_iter) + 1):
        mv = m(v)
        s = float(np.linalg.norm(mv))
        history.append(s)
        if progress is not None:
            progress(it, int(n_iter), s)
        u = mt(mv)
        nu = np.linalg.norm(u)
        if nu == 0:
            sigma, converged = 0.0, True
            break
        v = u / nu
        if it > 1 and abs(s - sigma) <= tol * max(s, 1e-300):
            sigma, converged = s, True
            break
        sigma = s
    return LtvCondition(sigma_max=sigma, holds=bool(sigma < 1.0), converged=converged, iterations=it,
                        n_samples=n, n_cutoffs=int(levels.size), window=int(window) | 1, trim=trim, history=history)
