"""Alpha-domain ILC on a nominal grid (Aarnoudse 2019, ch. 2; Algorithm 5.1).

The compensating input lives on the iteration-invariant nominal points
``alpha_n(k) = 2 pi k f_n / f_s``, ``k = 0 .. N-1``, ``N = f_s / f_n`` (eq. 2.5,
section 5.2.1: ``f_n = 1 Hz`` at 10 kHz gives N = 10000), and is applied with a
zero-order hold (eq. 2.6): ``u(alpha) = u_bar(k)`` for ``alpha in [alpha_n(k),
alpha_n(k+1))``.

The output of each step, measured at the iteration-varying angles
``alpha_bar_j`` (eq. 1.2), is carried to the nominal points by the rules of
section 2.2 (:func:`approximate_at_nominal`, Algorithm 2.4), one rule per point:

* ``exact``  - a sample lies on the nominal point (situations 1, 2a, and the
  measured points of 3a/3b);
* ``zoh``    - no exact sample, but the first sample above the nominal point
  lies before the next nominal point: use it; the ZOH input is the same there,
  so by eq. 2.7 this is a better estimate than interpolation (situations 2b, 3b);
* ``interp`` - no sample in ``[alpha_n(k), alpha_n(k+1))``: linear
  interpolation between the neighbouring samples (situations 3a, 3b).

The situation of a constant drive frequency is :func:`sampling_situation`. The
error at the nominal points ``e = y_d(alpha_n) - y(alpha_n)`` is averaged over
the steps of the iteration (Algorithm 5.1) and the input updated with eq. 2.13,
``u_bar <- Q u_bar + beta L e_bar`` (thesis: ``Q = I``, ``L = G^-1 = 1.67e8
V/m``, ``beta = 0.3``). ``Q`` and ``L`` may be scalars, (N, N) arrays or
callables on a vector.

Runner contract (:mod:`ilcrun.controllers.base`): the task's ``extras`` carry
``alpha`` [rad] per sample and ``c_r_m_per_rad`` (a ``drive`` config section);
the law learns from the measured position ``record.y`` (sensor units, converted
to m with the rig's sensor gain). ``state["u_ff"]`` is the combined compensating
input [V] on the next task's samples; with ``enhancement`` the two shear waveforms
of eq. 5.1 go to the driver as per-channel feedforward (``shear1``, ``shear2``),
without it the driver adds ``u_ff`` to both shears.
"""

from __future__ import annotations

import numpy as np

from ilcrun.config.schema import Field, Section
from ilcrun.controllers.base import LearningLaw, Record, Task
from ilcrun.controllers.waveform_enhancement import relative_alpha, split_compensation, step_windows
from ilcrun.errors import ConfigError

TWO_PI = 2.0 * np.pi
EXACT, ZOH, INTERP = 0, 1, 2
RULE_NAMES = {EXACT: "exact", ZOH: "zoh", INTERP: "interp"}


def nominal_grid(f_nominal_hz: float, fs_hz: float):
    """Nominal angles ``alpha_n`` of one step (eq. 2.5); ``f_s / f_n`` must be an integer."""
    ratio = fs_hz / f_nominal_hz
    if not ratio <= 50_000_000:          # as many points as an iteration's longest record (and an int)
        raise ValueError(f"fs/f_nominal must be at most 50000000 nominal points per step, got {ratio:g}")
    n = int(round(ratio))
    if n < 2 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(f"fs/f_nominal must be an integer >= 2, got {ratio}")
    return TWO_PI * np.arange(n) / n


def sampling_situation(f_j_hz: float, f_nominal_hz: float, tol: float = 1e-9) -> str:
    """Which of the five situations of section 2.2 a constant ``f_j`` gives: '1', '2a', '2b', '3a', '3b'."""
    fj, fn = abs(float(f_j_hz)), float(f_nominal_hz)
    if abs(fj - fn) <= tol * fn:
        return "1"
    ratio = fn / fj if fj < fn else fj / fn
    integer = abs(ratio - round(ratio)) <= tol * ratio
    if fj < fn:
        return "2a" if integer else "2b"
    return "3a" if integer else "3b"


def approximate_at_nominal(alpha_meas, y_meas, alpha_nom, end: float = TWO_PI):
    """Estimate a step's signal at the nominal points (section 2.2, Algorithm 2.4).

    ``alpha_meas`` (any order, within one step), ``y_meas`` the samples,
    ``alpha_nom`` increasing nominal points with ``end`` the upper edge of the last
    cell. Returns ``(y_nom, rule)`` with ``rule`` per point in
    ``{EXACT, ZOH, INTERP}``.
    """
    a = np.asarray(alpha_meas, dtype=float)
    y = np.asarray(y_meas, dtype=float)
    order = np.argsort(a, kind="stable")
    a, y = a[order], y[order]
    an = np.asarray(alpha_nom, dtype=float)
    nxt = np.append(an[1:], end)
    tol = 1e-7 * float(np.min(np.diff(np.append(an, end))))
    idx = np.searchsorted(a, an - tol, side="left")          # first sample >= nominal point
    has = idx < a.size
    idc = np.minimum(idx, a.size - 1)
    exact = has & (np.abs(a[idc] - an) <= tol)
    zoh = has & ~exact & (a[idc] < nxt - tol)
    rule = np.where(exact, EXACT, np.where(zoh, ZOH, INTERP))
    interp = np.interp(an, a, y)                              # holds the end values outside
    y_nom = np.where(exact | zoh, y[idc], interp)
    return y_nom, rule


class AlphaGridILC(LearningLaw):
    """Nominal-grid alpha-domain ILC (ch. 2) with per-step averaging (Algorithm 5.1).

    ``c_r`` [m/rad] is the walking reference slope used when the task does not give
    ``c_r_m_per_rad``; the law re-zeroes the per-step position of ``record.y``,
    approximates it at the nominal points and forms ``e = y_d - y`` there.
    ``remove_step_offset``: subtract each step's mean nominal error, for the reason
    given in :class:`ilcrun.controllers.alpha_basis.AlphaBasisILC`. ``to_m``
    converts ``record.y`` to metres (default: it is in metres).
    """

    name = "alpha_grid"
    units = {**LearningLaw.units,
             "u_bar": ("V", "input at the nominal angles u_bar (command V)"),
             "e_bar": ("m", "error at the nominal angles e_bar (m)"),
             "s_comp1": ("V", "shear 1 compensation (command V)"), "s_comp2": ("V", "shear 2 compensation (command V)"),
             "iteration": ("", "iterations learned"),
             "frac_exact": ("", "fraction of nominal points sampled exactly"),
             "frac_zoh": ("", "fraction of nominal points held (zero-order hold)"),
             "frac_interp": ("", "fraction of nominal points interpolated")}
    CONFIG = Section({
        "f_nominal_hz": Field("float", 1.0, "nominal drive frequency f_n in Hz: N = fs / f_n nominal points per "
                              "step (eq. 2.5; fs / f_n must be an integer from 2 to 50000000)", min=0,
                              exclusive_min=True, max=5e6),
        "beta": Field("float", 0.3, "learning-gain factor beta of eq. 2.13 (0 < beta < 2: |1 - beta| < 1 with "
                      "an exact model, Q = 1)", min=0, exclusive_min=True, max=2, exclusive_max=True),
        "Q": Field("float", 1.0, "robustness filter Q of eq. 2.13 (a scalar, 0 ... 1; thesis: 1)", min=0, max=1),
        "L_v_per_m": Field("float", 1.67e8, "learning filter L = G^-1 in V/m (section 5.1)", min=-1e15, max=1e15),
        "enhancement": Field("bool", True, "split the compensation into two shear waveforms (eq. 5.1, section "
                             "5.1.1); off: add it to both shears unchanged"),
        "remove_step_offset": Field("bool", True, "subtract each step's mean error before learning"),
    }, doc="nominal-grid alpha-domain ILC (Aarnoudse 2019 ch. 2, Algorithm 5.1)")

    def __init__(self, f_nominal_hz: float = 1.0, fs_hz: float = 10_000.0, beta: float = 0.3,
                 Q=1.0, L=1.67e8, c_r: float = 0.0, remove_step_offset: bool = True, enhancement: bool = True,
                 to_m=None):
        self.remove_step_offset = bool(remove_step_offset)
        self.enhancement = bool(enhancement)
        self.alpha_n = nominal_grid(f_nominal_hz, fs_hz)
        self.f_nominal_hz = float(f_nominal_hz)
        self.beta, self.Q, self.L, self.c_r = float(beta), Q, L, float(c_r)
        self.to_m = to_m or (lambda y: np.asarray(y, dtype=float))

    @classmethod
    def from_config(cls, cfg: dict, problem) -> "AlphaGridILC":
        try:
            return cls(cfg["f_nominal_hz"], problem.fs_hz, cfg["beta"], cfg["Q"], cfg["L_v_per_m"],
                       remove_step_offset=cfg["remove_step_offset"], enhancement=cfg["enhancement"],
                       to_m=lambda y: 1e-6 * problem.sensor_to_um(y))
        except ValueError as exc:
            raise ConfigError(f"controller.f_nominal_hz: {exc}") from None

    @staticmethod
    def _apply(M, x):
        if callable(M):
            return np.asarray(M(x), dtype=float)
        M = np.asarray(M, dtype=float)
        return M * x if M.ndim == 0 else M @ x

    def u_of_alpha(self, u_bar):
        """Zero-order-hold input of eq. 2.6 as a callable on ``[0, 2 pi]``."""
        n = self.alpha_n.size

        def u(a):
            k = np.floor(np.asarray(a, float) / TWO_PI * n).astype(np.int64)
            return u_bar[np.clip(k, 0, n - 1)]
        return u

    def _command(self, u_bar, task: Task):
        a_rel = relative_alpha(np.asarray(task.extras["alpha"], float))
        u = self.u_of_alpha(u_bar)
        s1, s2 = split_compensation(u, a_rel)
        return u(a_rel), s1, s2

    def start(self, task: Task):
        u_bar = np.zeros(self.alpha_n.size)
        u_ff, s1, s2 = self._command(u_bar, task)
        return {"u_bar": u_bar, "e_bar": np.zeros_like(u_bar), "u_ff": u_ff, "s_comp1": s1, "s_comp2": s2,
                "iteration": 0.0, "frac_exact": float("nan"), "frac_zoh": float("nan"),
                "frac_interp": float("nan")}

    def nominal_error(self, y, alpha, c_r: float | None = None, windows=None):
        """Per-step errors at the nominal points, averaged over steps, and rule counts.

        ``windows``: the :func:`step_windows` of ``alpha`` when known (a task's ``extras``).
        """
        c_r = self.c_r if c_r is None else float(c_r)
        y = np.asarray(y, dtype=float)
        a = np.asarray(alpha, dtype=float)
        errs, counts = [], np.zeros(3)
        for sl, rel, start_rel in (step_windows(a) if windows is None else windows):
            s = sl.start
            if s == 0:
                y0 = y[0]
            else:
                k_alpha = a[s] - rel[0] + start_rel
                w = (k_alpha - a[s - 1]) / (a[s] - a[s - 1])
                y0 = (1 - w) * y[s - 1] + w * y[s]
            y_win = y[sl] - y0                                      # Assumption 2.1
            y_nom, rule = approximate_at_nominal(rel, y_win, self.alpha_n)
            y_d = c_r * (self.alpha_n - start_rel)                  # y_d = c_r (alpha - alpha_start)
            e_nom = y_d - y_nom
            errs.append(e_nom - e_nom.mean() if self.remove_step_offset else e_nom)
            counts += np.bincount(rule, minlength=3)
        if not errs:
            raise ValueError("the trial contains no complete step (Assumption 2.2)")
        return np.mean(errs, axis=0), counts / counts.sum()

    def update(self, state, task: Task, record: Record, next_task: Task):
        alpha = np.asarray(task.extras["alpha"], dtype=float)
        y = self.to_m(record.y)
        e_bar, frac = self.nominal_error(y, alpha, task.extras.get("c_r_m_per_rad", self.c_r),
                                         task.extras.get("windows"))
        u_bar = self._apply(self.Q, state["u_bar"]) + self.beta * self._apply(self.L, e_bar)   # eq. 2.13
        u_ff, s1, s2 = self._command(u_bar, next_task)
        return {"u_bar": u_bar, "e_bar": e_bar, "u_ff": u_ff, "s_comp1": s1, "s_comp2": s2,
                "iteration": float(state["iteration"] + 1),
                "frac_exact": float(frac[0]), "frac_zoh": float(frac[1]), "frac_interp": float(frac[2])}

    def channel_feedforward(self, state):
        return {"shear1": state["s_comp1"], "shear2": state["s_comp2"]} if self.enhancement else {}

    def extra_metrics(self, state):
        return {k: float(state[k]) for k in ("frac_exact", "frac_zoh", "frac_interp")}
