"""Convergence-bandwidth design of a BSN-filtered ILC, Lee, Wang & Chien 2008, sections 5 and 7.1.

Frequencies are digital, ``f_cps`` in cycles/sample (0 ... 0.5), as in Lee section 7.1.
A plant is a discrete transfer function ``(b, a)`` in z^-1 (``scipy.signal.freqz``
convention); Lee's identified piezo model of section 7.1.2 is :data:`LEE2008_PLANT`.

The design chain
----------------
1. Convergence rate (eq. 27-29): a law ``u_i = u_{i-1} + G_ff e_{i-1} + G_fb e_i``
   (eq. 23-24) on the plant ``G_p`` gives ``E_i/E_{i-1} = (1 - G_ff G_p)/(1 + G_fb G_p)``,
   so ``rho(a, f) = |1 - G_ff G_p| / |1 + G_fb G_p|`` (eq. 28, 32).
2. Convergence bandwidth ``f_b(a)`` (eq. 33-34): the first frequency above 0 where
   ``rho(a, f)`` reaches 1; Nyquist (0.5) when it never does.
3. BSN cutoff ``f_c(a)``: the lowest frequency where ``|H(a, f)|`` of eq. (19) falls
   to the threshold, -8 dB in the paper (section 7.1.4).
4. Choice of the half support width ``B`` (section 7.1.4, eq. 35): see
   :func:`select_half_width`.

Agreement with the paper
------------------------
Computed with ``L = K = -5`` on :data:`LEE2008_PLANT` (``bsn_design(LEE2008_PLANT, -5, -5,
[3, 4, 5, 6])``); the tests in ``tests/test_design_bsn.py`` pin every number below.

* ``f_b`` for B = 4 at a = 0, 0.25, 0.5, 0.75: paper 0.249, 0.196, 0.124, 0.249;
  computed 0.2500, 0.1964, 0.1250, 0.2500. At a = 0 and 0.75 the bandwidth is not
  a crossing but a *touch*: ``H_zp`` of eq. (16) equals ``(1/B)(sin(pi f B)/sin(pi f))^2``,
  with double zeros at ``f = k/B``, and where ``H = 0`` eq. (32) gives
  ``rho = |1 + K G_p| / |1 + K G_p| = 1`` exactly. So ``f_b(0) = 1/B = 0.25``; the
  printed 0.249 is the grid point just below it. At a = 0.5 the shift factor of
  eq. (19) is ``cos(pi f B)``, zero at ``f = 1/(2B)``, where rho crosses 1:
  ``f_b(0.5) = 1/(2B) = 0.125`` exactly, printed 0.124 (again one grid step low).
* ``min_a f_b(a)`` (Fig. 7), always at a = 0.5 and equal to ``1/(2B)``: computed
  0.1667, 0.1250, 0.1000, 0.0833 for B = 3..6; printed 0.17, 0.12, 0.10, 0.08.
  0.125 printed as 0.12 disagrees with section 7.1.2's own 0.124/0.125 only by rounding.
* ``f_c`` for B = 4 at a = 0, 0.25, 0.5, 0.75 (section 7.1.4): printed 0.11, 0.078,
  0.069, 0.078; computed 0.1295, 0.0913, 0.0789, 0.0913 with the stated -8 dB
  threshold. These printed values disagree with the paper's own Fig. 11 summary for
  B = 4 (min 0.08 at a = 0.5, max 0.13 at a = 0), which our numbers reproduce; they
  are all about 13-15 % low, consistent with reading the curves of Fig. 9 at a
  different level (at -6 dB we get 0.114, 0.0789, 0.0696, 0.0789; see
  ``test_section_714_values_match_minus_6_db``),
  not with the -8 dB the text states. We keep -8 dB.
* ``min/max_a f_c(a)`` (Fig. 11): computed 0.1060/0.1764, 0.0789/0.1295,
  0.0629/0.1026, 0.0523/0.0850 for B = 3..6; printed 0.10/0.18, 0.08/0.13, 0.06/0.10,
  0.05/0.09. All agree to +-0.005 except B = 3's minimum (0.106 vs 0.10, the printed
  value is truncated, not rounded) and B = 6's maximum (0.0850 vs 0.09, at the limit).
* ``f_c(a) < f_b(a)`` (eq. 35) holds for every a and every B = 3..6, as the paper says.
* The selection criterion of section 7.1.4 is printed as "the cutoff frequency f_b(a)
  should be above 0.08 and below 0.15"; f_b is a typo for f_c (the preceding
  sentence of 7.1.3 states it for f_c). Applied literally to f_c with our numbers, no
  B qualifies (B = 4 has ``min f_c = 0.0789 < 0.08``). :func:`select_half_width`
  documents the rule we use instead; it picks B = 4 as the paper does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ilcrun.design._tf import as_tf, tf_response
from ilcrun.filters.bsn import bsn_frequency_response

#: Lee et al. 2008 section 7.1.2, identified piezo model
#: ``G_p(z) = (-0.0823 z^-1 - 0.0068 z^-2 + 0.0564 z^-3) / (1 - 0.873 z^-1)``.
LEE2008_PLANT = (np.array([0.0, -0.0823, -0.0068, 0.0564]), np.array([1.0, -0.873]))

LAWS = ("scilc", "cite")
_TOUCH_TOL = 1e-9  # |rho - 1| below this at a local maximum counts as reaching 1


def _check_law(law: str) -> str:
    law = str(law).lower()
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, got {law!r}")
    return law


def convergence_rate(plant, f_cps, learning_gain: float, feedback_gain: float, half_width: int,
                     a_frac, law: str = "scilc"):
    """Convergence rate ``rho(a, f)`` of a BSN-filtered ILC, Lee 2008 eq. (28), (30), (32).

    Parameters
    ----------
    plant : (b, a)
        Plant ``G_p`` as coefficient arrays in z^-1 (scipy.signal.freqz convention).
    f_cps : array_like
        Digital frequency in cycles/sample.
    learning_gain, feedback_gain : float
        ``L`` and ``K`` of eq. (1)-(4) (the paper uses -5 for both).
    half_width : int
        BSN half support width ``B`` in samples.
    a_frac : float or array_like
        Normalised time fraction ``a`` in [0, 1] (eq. 12). ``a_frac`` and ``f_cps``
        broadcast: pass ``a[:, None]`` and ``f[None, :]`` for a grid.
    law : {"scilc", "cite"}
        ``"scilc"``, eq. (4): ``u_i(n) = u_{i-1}(n) + L e~_{i-1}(n+1) + K[e_i(n) - e_{i-1}(n)]``.
        Its z-form (22) matched to eq. (24) gives (eq. 30)
        ``G_ff = L e^{j2 pi f} H(a, f) - K``, ``G_fb = K``.

        ``"cite"``, eq. (3): ``u_i(n) = u_{i-1}(n) + L e~_{i-1}(n+1) + K e_i(n)``.
        Derived the same way: with ``e~_{i-1}(n+1) -> z H(a, z) E_{i-1}(z)`` (eq. 20-21),
        eq. (3) becomes ``U_i = U_{i-1} + L z H(a, z) E_{i-1} + K E_i``; matching eq. (24)
        gives ``G_ff = L e^{j2 pi f} H(a, f)``, ``G_fb = K`` (no ``-K``: CITE has no
        ``-K e_{i-1}`` term).

    Returns
    -------
    rho : ndarray
        ``rho(a, f) = |1 - G_ff(a, f) G_p(f)| / |1 + G_fb G_p(f)|`` (eq. 28, 32);
        the error component at ``f`` shrinks per iteration where ``rho < 1`` (eq. 29, 31).
    """
    law = _check_law(law)
    f = np.asarray(f_cps, dtype=float)
    gp = tf_response(as_tf(plant), f)
    lead_h = np.exp(2j * np.pi * f) * bsn_frequency_response(half_width, a_frac, f)
    g_ff = learning_gain * lead_h - (feedback_gain if law == "scilc" else 0.0)  # eq. (30)
    return np.abs(1.0 - g_ff * gp) / np.abs(1.0 + feedback_gain * gp)


def _first_reach(fun, f_grid, values):
    """Smallest ``f`` in (0, 0.5] with ``fun(f) >= 0``, given ``values = fun(f_grid)``.

    ``f_grid`` starts at 0. The value at ``f = 0`` itself is ignored (a root there is
    the trivial one), except to bracket a crossing in the first grid cell. Crossings
    are refined with brentq; touches (a local maximum of ``fun`` that reaches 0
    without a sign change, e.g. where the BSN response has a double zero) are
    found by maximising ``fun`` over the two cells around each grid local maximum
    that comes within ``0.05`` of zero. Returns 0.5 when ``fun < 0`` throughout.
    """
    from scipy import optimize

    v = values
    above = np.flatnonzero(v[1:] >= 0.0) + 1
    k_cross = above[0] if above.size else None
    if k_cross == 1 and v[0] >= 0.0:
        # rho >= 1 already at and just above f = 0: no band of convergence.
        return 0.0
    # Candidate touches before the first grid point at or above zero.
    stop = k_cross if k_cross is not None else len(v) - 1
    interior = np.arange(1, stop)
    peaks = interior[(v[interior] >= v[interior - 1]) & (v[interior] >= v[interior + 1]) & (v[interior] > -0.05)]
    for k in peaks:
        lo, hi = f_grid[k - 1], f_grid[k + 1]
        res = optimize.minimize_scalar(lambda x: -fun(x), bounds=(lo, hi), method="bounded",
                                       options={"xatol": 1e-12})
        fmax, vmax = res.x, -res.fun
        if vmax > _TOUCH_TOL:  # two close crossings inside the cells: take the first
            return optimize.brentq(fun, lo, fmax, xtol=1e-12)
        if vmax >= -_TOUCH_TOL:
            return float(fmax)
    if k_cross is None:
        if v[-1] >= -_TOUCH_TOL:
            return float(f_grid[-1])
        return 0.5
    lo, hi = f_grid[k_cross - 1], f_grid[k_cross]
    if fun(hi) == 0.0:
        return float(hi)
    return optimize.brentq(fun, lo, hi, xtol=1e-12)


def _f_grid(n_grid: int):
    n_grid = int(n_grid)
    if n_grid < 16:
        raise ValueError("n_grid must be at least 16")
    return np.linspace(0.0, 0.5, n_grid)


def convergence_bandwidth(plant, learning_gain: float, feedback_gain: float, half_width: int, a_frac,
                          law: str = "scilc", n_grid: int = 2001, progress=None):
    """Convergence bandwidth ``f_b(a)`` in cycles/sample, Lee 2008 eq. (33)-(34).

    ``f_b(a)`` is the minimal positive root of ``rho(a, f) = 1`` (eq. 34) with ``rho``
    from :func:`convergence_rate`, and the Nyquist frequency 0.5 when there is none.
    Made precise:

    ``f_b(a) = inf { f in (0, 0.5] : rho(a, f) >= 1 }``

    * The value at ``f = 0`` does not count: ``rho(a, 0)`` may be exactly 1 (e.g. a
      plant with zero DC gain) or below 1 (for SCILC ``rho(a, 0) = 1/|1 + K G_p(1)|``
      since ``H(a, 0) = 1``); either way the root of interest is the upper edge of the
      band of convergence that starts at 0.
    * If ``rho >= 1`` immediately above 0, that band is empty and ``f_b = 0``.
    * A root may be a touch rather than a crossing: at the double zeros of ``H`` at
      ``f = k/B`` (eq. 16), ``rho = 1`` exactly while ``rho < 1`` on both sides. Such
      a touch is a root of eq. (34) and counts (it is the paper's ``f_b(0) = 0.249``
      for B = 4).

    Numerically: ``rho - 1`` on a uniform grid of ``n_grid`` points over [0, 0.5],
    brentq on the first sign change, and a bounded maximisation around grid local
    maxima close to 1 to catch touches (accepted when ``|rho - 1| <= 1e-9``).

    Returns a float for scalar ``a_frac``, else an array of the same shape. ``progress``, if
    given, is called as ``progress(done, n_a)`` after the root search of each ``a``.
    """
    law = _check_law(law)
    plant = as_tf(plant)
    a_arr = np.atleast_1d(np.asarray(a_frac, dtype=float))
    f = _f_grid(n_grid)
    rho = convergence_rate(plant, f[None, :], learning_gain, feedback_gain, half_width,
                           a_arr.reshape(-1)[:, None], law)
    out = np.empty(a_arr.size)
    for i, a in enumerate(a_arr.reshape(-1)):
        def fun(x, a=a):
            return float(convergence_rate(plant, x, learning_gain, feedback_gain, half_width, a, law)) - 1.0
        out[i] = _first_reach(fun, f, rho[i] - 1.0)
        if progress is not None:
            progress(i + 1, a_arr.size)
    out = out.reshape(a_arr.shape)
    return float(out[0]) if np.ndim(a_frac) == 0 else out


def bsn_cutoff(half_width: int, a_frac, threshold_db: float = -8.0, n_grid: int = 2001, progress=None):
    """BSN cutoff frequency ``f_c(a)`` in cycles/sample (Lee 2008 section 7.1.4).

    ``f_c(a) = min { f in (0, 0.5] : 20 log10 |H(a, f)| <= threshold_db }`` with
    ``H`` of eq. (19) (``|H(a, 0)| = 1``, i.e. 0 dB). The paper uses -8 dB, after
    Chen, Moore & Bahl 2004. Grid of ``n_grid`` points plus brentq on
    ``|H| - 10^(threshold_db/20)``; 0.5 if ``|H|`` never falls that low.
    Returns a float for scalar ``a_frac``, else an array. ``progress``, if given, is called
    as ``progress(done, n_a)`` after each ``a``.
    """
    from scipy import optimize

    if threshold_db >= 0:
        raise ValueError("threshold_db must be negative (an attenuation)")
    level = 10.0 ** (threshold_db / 20.0)
    a_arr = np.atleast_1d(np.asarray(a_frac, dtype=float))
    f = _f_grid(n_grid)
    mag = np.abs(bsn_frequency_response(half_width, a_arr.reshape(-1)[:, None], f[None, :]))
    out = np.empty(a_arr.size)
    for i, a in enumerate(a_arr.reshape(-1)):
        below = np.flatnonzero(mag[i, 1:] <= level) + 1
        if not below.size:
            out[i] = 0.5
        else:
            k = below[0]

            def fun(x, a=a):
                return float(np.abs(bsn_frequency_response(half_width, a, x))) - level
            out[i] = f[k] if fun(f[k]) == 0.0 else optimize.brentq(fun, f[k - 1], f[k], xtol=1e-12)
        if progress is not None:
            progress(i + 1, a_arr.size)
    out = out.reshape(a_arr.shape)
    return float(out[0]) if np.ndim(a_frac) == 0 else out


@dataclass
class BsnDesign:
    """Result of :func:`bsn_design`. Arrays are indexed ``[i_B, ...]`` in ``half_widths`` order.

    Attributes
    ----------
    f_b, f_c : ndarray, shape (n_B, n_a)
        ``f_b(a)`` (eq. 34) and ``f_c(a)`` on ``a_grid``, cycles/sample.
    f_b_min, f_b_max, f_c_min, f_c_max : ndarray, shape (n_B,)
        Extremes over ``a_grid``.
    condition_35 : ndarray of bool, shape (n_B,)
        ``f_c(a) < f_b(a)`` for every ``a`` on the grid (eq. 35).
    f_plot_cps : ndarray, shape (n_f,)
        Frequency grid for plots; ``a_plot`` the a values plotted (Figs. 5-6, 9-10).
    rho_plot : ndarray, shape (n_B, n_a_plot, n_f)
        ``rho(a, f)`` (eq. 32); ``h_plot`` the complex ``H(a, f)`` (eq. 19).
    """

    plant: tuple
    learning_gain: float
    feedback_gain: float
    law: str
    threshold_db: float
    half_widths: list
    a_grid: np.ndarray
    f_b: np.ndarray
    f_c: np.ndarray
    f_b_min: np.ndarray
    f_b_max: np.ndarray
    f_c_min: np.ndarray
    f_c_max: np.ndarray
    condition_35: np.ndarray
    f_plot_cps: np.ndarray
    a_plot: np.ndarray
    rho_plot: np.ndarray
    h_plot: np.ndarray = field(repr=False)

    def index(self, half_width: int) -> int:
        """Row of ``half_width`` in the per-B arrays."""
        try:
            return self.half_widths.index(int(half_width))
        except ValueError:
            raise KeyError(f"half width {half_width} was not designed; have {self.half_widths}") from None

    def to_dict(self) -> dict:
        """JSON-serialisable dict (lists of floats; ``H`` as magnitude in dB and phase in degrees)."""
        with np.errstate(divide="ignore"):
            mag_db = 20.0 * np.log10(np.abs(self.h_plot))
        mag_db = np.where(np.isfinite(mag_db), mag_db, -400.0)
        return {
            "plant": {"b": [float(x) for x in self.plant[0]], "a": [float(x) for x in self.plant[1]]},
            "learning_gain": float(self.learning_gain),
            "feedback_gain": float(self.feedback_gain),
            "law": self.law,
            "threshold_db": float(self.threshold_db),
            "half_widths": [int(b) for b in self.half_widths],
            "a_grid": self.a_grid.tolist(),
            "f_b_cps": self.f_b.tolist(),
            "f_c_cps": self.f_c.tolist(),
            "f_b_min_cps": self.f_b_min.tolist(),
            "f_b_max_cps": self.f_b_max.tolist(),
            "f_c_min_cps": self.f_c_min.tolist(),
            "f_c_max_cps": self.f_c_max.tolist(),
            "condition_35": [bool(x) for x in self.condition_35],
            "f_plot_cps": self.f_plot_cps.tolist(),
            "a_plot": self.a_plot.tolist(),
            "rho_plot": self.rho_plot.tolist(),
            "h_plot_db": mag_db.tolist(),
            "h_plot_phase_deg": np.degrees(np.angle(self.h_plot)).tolist(),
        }


def bsn_design(plant, learning_gain: float, feedback_gain: float, half_widths, a_grid=None,
               threshold_db: float = -8.0, law: str = "scilc", n_grid: int = 2001,
               a_plot=(0.0, 0.25, 0.5, 0.75), n_plot: int = 501, progress=None) -> BsnDesign:
    """Tabulate ``f_b(a)`` (eq. 34) and ``f_c(a)`` (section 7.1.4) for candidate half widths.

    Parameters
    ----------
    plant : (b, a)
        Plant in z^-1, e.g. :data:`LEE2008_PLANT`.
    learning_gain, feedback_gain : float
        ``L`` and ``K``.
    half_widths : iterable of int
        Candidate BSN half support widths ``B`` (samples).
    a_grid : array_like, optional
        Values of ``a`` (default ``np.linspace(0, 1, 101)``).
    threshold_db : float
        Cutoff level for ``f_c`` (-8 dB in the paper).
    law : {"scilc", "cite"}
        See :func:`convergence_rate`.
    n_grid : int
        Frequency grid for the root searches (then refined).
    a_plot, n_plot
        ``a`` values and number of frequencies of the ``rho``/``H`` curves kept for plots.
    progress : callable, optional
        Called as ``progress(done, total)`` after each root search: one ``f_b`` and one ``f_c``
        per half width and value of ``a`` (``total = 2 * len(half_widths) * len(a_grid)``).
    """
    law = _check_law(law)
    plant = as_tf(plant)
    half_widths = [int(b) for b in half_widths]
    if not half_widths:
        raise ValueError("half_widths must name at least one half width")
    a_grid = np.linspace(0.0, 1.0, 101) if a_grid is None else np.asarray(a_grid, dtype=float)
    a_plot = np.asarray(a_plot, dtype=float)
    f_plot = np.linspace(0.0, 0.5, int(n_plot))
    total = 2 * len(half_widths) * a_grid.size

    def part(k):     # the progress of the k-th search over a_grid
        return None if progress is None else (lambda done, n: progress(k * a_grid.size + done, total))

    f_b = np.array([convergence_bandwidth(plant, learning_gain, feedback_gain, b, a_grid, law, n_grid,
                                          progress=part(k)) for k, b in enumerate(half_widths)])
    f_c = np.array([bsn_cutoff(b, a_grid, threshold_db, n_grid, progress=part(len(half_widths) + k))
                    for k, b in enumerate(half_widths)])
    rho_plot = np.array([convergence_rate(plant, f_plot[None, :], learning_gain, feedback_gain, b,
                                          a_plot[:, None], law) for b in half_widths])
    h_plot = np.array([bsn_frequency_response(b, a_plot[:, None], f_plot[None, :]) for b in half_widths])
    return BsnDesign(
        plant=plant, learning_gain=float(learning_gain), feedback_gain=float(feedback_gain), law=law,
        threshold_db=float(threshold_db), half_widths=half_widths, a_grid=a_grid,
        f_b=f_b, f_c=f_c, f_b_min=f_b.min(axis=1), f_b_max=f_b.max(axis=1),
        f_c_min=f_c.min(axis=1), f_c_max=f_c.max(axis=1), condition_35=np.all(f_c < f_b, axis=1),
        f_plot_cps=f_plot, a_plot=a_plot, rho_plot=rho_plot, h_plot=h_plot,
    )


def select_half_width(design: BsnDesign, band_low: float, band_high: float):
    """Choose the BSN half width ``B`` (Lee 2008 section 7.1.4, eq. 35).

    ``band_low`` is the top of the signal band and ``band_high`` the bottom of the
    disturbance band, in cycles/sample (the paper's WVD analysis, section 7.1.3,
    gives 0.08 and 0.15).

    The paper's criterion, "f_c(a) above 0.08 and below 0.15, and below f_b(a), for any
    a", cannot be applied literally: ``f_c(a)`` spans a range for each B (0.079-0.129
    for B = 4), and the paper's own pick B = 4 has ``min_a f_c = 0.0789 < 0.08``, so
    the literal rule selects nothing. Its intent is: learn the signal band, reject
    the disturbance band, converge. The rule used here:

    1. Hard constraints, for every ``a`` on the grid:
       ``f_c(a) < f_b(a)`` (eq. 35, convergence) and ``f_c(a) <= band_high``
       (everything from the disturbance band up is attenuated by at least the
       cutoff threshold).
    2. Among the B meeting them, take the one that passes most of the signal band,
       i.e. the largest ``min_a f_c(a)`` (ties: the smaller B). Since ``f_c`` falls
       as B grows, this is the smallest admissible B.
    3. Report whether the chosen B passes the whole signal band
       (``min_a f_c(a) >= band_low``) and, if not, by how much it falls short and the
       worst attenuation ``min_a |H(a, band_low)|`` in dB.

    With the paper's numbers (bands 0.08 / 0.15): B = 3 is rejected (``max f_c =
    0.176 > 0.15``), B = 4, 5, 6 are admissible, and B = 4 is chosen (``min f_c = 0.079``,
    0.001 short of 0.08, ``|H(0.5, 0.08)| = -8.27 dB``). That is the paper's choice.

    Returns
    -------
    half_width : int or None
        The chosen B, or None when no candidate meets the hard constraints.
    reasons : list of str
        One line per candidate B (accepted/rejected, with the numbers), then a
        verdict line.
    """
    if not 0 < band_low < band_high <= 0.5:
        raise ValueError("need 0 < band_low < band_high <= 0.5 (cycles/sample)")
    lines = []
    admissible = []
    for i, b in enumerate(design.half_widths):
        fcmin, fcmax = design.f_c_min[i], design.f_c_max[i]
        margin_35 = np.min(design.f_b[i] - design.f_c[i])
        why = []
        if not design.condition_35[i]:
            k = int(np.argmin(design.f_b[i] - design.f_c[i]))
            why.append(f"violates eq. (35): f_c = {design.f_c[i, k]:.4f} >= f_b = {design.f_b[i, k]:.4f} "
                       f"at a = {design.a_grid[k]:.2f}")
        if fcmax > band_high:
            k = int(np.argmax(design.f_c[i]))
            why.append(f"max f_c = {fcmax:.4f} at a = {design.a_grid[k]:.2f} is above the disturbance band "
                       f"edge {band_high:g}")
        if why:
            lines.append(f"B = {b}: rejected, " + "; ".join(why))
        else:
            admissible.append(i)
            lines.append(f"B = {b}: admissible, f_c in [{fcmin:.4f}, {fcmax:.4f}] <= {band_high:g} and "
                         f"min (f_b - f_c) = {margin_35:.4f} > 0 (eq. 35)")
    if not admissible:
        lines.append("no half width meets eq. (35) and the disturbance-band edge; none chosen")
        return None, lines
    best = max(admissible, key=lambda i: (design.f_c_min[i], -design.half_widths[i]))
    b_best = design.half_widths[best]
    for i in admissible:
        if i != best:
            lines[i] += (f"; not chosen: min f_c = {design.f_c_min[i]:.4f} passes less of the signal band "
                         f"than B = {b_best} (min f_c = {design.f_c_min[best]:.4f})")
    fcmin = design.f_c_min[best]
    if fcmin >= band_low:
        lines.append(f"chosen B = {b_best}: the whole signal band up to {band_low:g} is passed for every a "
                     f"(min f_c = {fcmin:.4f})")
    else:
        worst_db = 20 * np.log10(np.min(np.abs(bsn_frequency_response(b_best, design.a_grid, band_low))))
        lines.append(f"chosen B = {b_best}: passes the most signal band of the admissible widths; min f_c = "
                     f"{fcmin:.4f} is {band_low - fcmin:.4f} below the signal-band edge {band_low:g} "
                     f"(worst |H(a, {band_low:g})| = {worst_db:.2f} dB)")
    return b_best, lines
