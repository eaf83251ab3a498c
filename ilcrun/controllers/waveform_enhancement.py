"""Waveform enhancement and the per-step error of a piezo-stepper (Aarnoudse 2019, 5.1).

* :func:`split_compensation` - section 5.1.1, eq. 5.1: a learned compensating
  input ``u(alpha)`` on ``[0, 2 pi]`` (the input *seen by the mover*) is divided
  into two shear waveforms ``s_comp,1`` and ``s_comp,2`` that

  - follow ``u`` exactly wherever their group can hold the mover, so the
    derivatives are equal during take-over (``alpha`` outside the reset
    intervals);
  - use the reset interval of their group (group 2: ``[pi/3, 2pi/3]``, group 1:
    ``[4pi/3, 5pi/3]``, eq. 1.4) to remove the net change ``u(2 pi) - u(0)``,
    so that ``s_comp,i(0) = s_comp,i(2 pi)`` and repeated steps do not jump.

  Explicitly ``s_comp,i(a) = u(a) - (u(2 pi) - u(0)) lambda_i(a)`` with
  ``lambda_i`` a linear ramp from 0 to 1 over group ``i``'s reset interval.

* :func:`same_angle_groups`, :func:`same_angle_samples` - the steps of a record that
  are sampled at the same angles (a constant drive frequency repeats them every few
  steps), so that what depends on the angle alone is computed once per group;

* :func:`step_windows`, :func:`window_error` (in place: :func:`rezero_windows`),
  :func:`trend_line_deviation` (and its RMS, :func:`trend_line_rms`) -
  Algorithms 5.1/5.2 "separate data into windows of one step": the samples of
  each whole step ``k`` with the angle relative to the step, ``alpha_rel in
  [0, 2 pi]``. The error of a window is re-zeroed at the start of the step
  (Assumption 2.1, ``y_j(0) = 0``): with ``e = y_d - y`` and ``y_d = c_r alpha``
  (walking, Definition 1.1) or ``y_d = 0`` (clamping, Definition 1.2),
  ``e_win(alpha) = e(alpha) - e(alpha_start)``, i.e. ``c_r (alpha - alpha_start)
  - (y(alpha) - y(alpha_start))``. The deviation from a linear trend line
  (section 5.2.1, 5.3.1) subtracts, per window, the least-squares line through
  the position.
"""

from __future__ import annotations

import numpy as np

from ilcrun.commutation import SAME_ANGLE_RAD, same_angle_groups, same_angle_samples, step_windows  # noqa: F401

TWO_PI = 2.0 * np.pi
#: Reset interval of each shear group: the other group alone holds the mover (eq. 1.4, 5.1).
RESET_INTERVAL = {1: (4.0 * np.pi / 3.0, 5.0 * np.pi / 3.0), 2: (np.pi / 3.0, 2.0 * np.pi / 3.0)}


def wrap_alpha(alpha):
    """``alpha mod 2 pi`` in ``[0, 2 pi)``.

    Angles already in ``[0, 2 pi)`` are their own remainder, so such an array is
    returned as it is (not a copy), the usual case for the angles within a step.
    """
    a = np.asarray(alpha, dtype=float)
    if a.size and a.min() >= 0.0 and a.max() < TWO_PI:
        return a
    return np.mod(a, TWO_PI)


def reset_ramp(alpha_rel, group: int):
    """``lambda_group(alpha)``: 0 before, 1 after the group's reset interval, linear inside.

    ``clip((alpha - a0) / (a1 - a0), 0, 1)``, formed in one new array.
    """
    a0, a1 = RESET_INTERVAL[group]
    a = np.asarray(alpha_rel, float)
    lam = np.subtract(a, a0, out=np.empty_like(a))
    lam /= a1 - a0
    np.clip(lam, 0.0, 1.0, out=lam)
    return lam if lam.ndim else lam[()]


def split_compensation(u, alpha, u_at_alpha=None):
    """Split a compensating input into the two shear waveforms (eq. 5.1).

    ``u`` is a vectorised callable on ``[0, 2 pi]`` (the learned ``u_j``); the
    waveforms are evaluated at ``alpha`` (any angles; wrapped per step).
    ``u_at_alpha``, when given, is ``u(alpha)`` already evaluated by the caller;
    it is used only where wrapping leaves ``alpha`` unchanged everywhere.
    Returns ``(s_comp1, s_comp2)`` in volts, same shape as ``alpha``.
    """
    alpha = np.asarray(alpha, dtype=float)
    a = wrap_alpha(alpha)
    jump = float(np.asarray(u(np.array([TWO_PI])))[0] - np.asarray(u(np.array([0.0])))[0])
    if u_at_alpha is not None and (a is alpha or np.array_equal(a, alpha)):
        ua = np.asarray(u_at_alpha, dtype=float)
    else:
        ua = np.asarray(u(a), dtype=float)
    if not a.ndim or ua.shape != a.shape:
        return ua - jump * reset_ramp(a, 1), ua - jump * reset_ramp(a, 2)
    out = []
    for group in (1, 2):        # ua - jump * lambda_group, in the ramp's array
        lam = reset_ramp(a, group)
        lam *= jump
        out.append(np.subtract(ua, lam, out=lam))
    return tuple(out)


def _value_at_start(x, alpha, sl, start_rel, k_alpha):
    """Linear interpolation of ``x`` at the absolute angle where the window starts."""
    s = sl.start
    if s == 0:  # first step of the record: its first sample is the start (alpha(0) = 0)
        return float(x[0])
    a0, a1 = alpha[s - 1], alpha[s]
    w = (k_alpha - a0) / (a1 - a0)
    return float((1.0 - w) * x[s - 1] + w * x[s])


def window_error(e, alpha, windows=None):
    """Per-step error windows re-zeroed at the start of each step (Assumption 2.1).

    ``e`` is ``y_d - y`` with a global reference (``c_r alpha`` or 0). Returns a
    list of ``(alpha_rel, e_win)`` per complete step. ``windows``: the
    :func:`step_windows` of ``alpha`` when the caller has them (a task's
    ``extras["windows"]``), else they are found here.
    """
    e = np.asarray(e, dtype=float)
    a = np.asarray(alpha, dtype=float)
    out = []
    for sl, rel, start_rel in (step_windows(a) if windows is None else windows):
        k_alpha = a[sl][0] - rel[0] + start_rel
        out.append((rel, e[sl] - _value_at_start(e, a, sl, start_rel, k_alpha)))
    return out


def rezero_windows(e, alpha, windows=None):
    """:func:`window_error` in place: each step's samples of ``e`` (a writable array the caller
    owns) less the value at the step's start, taken from ``e`` before any of them changed.

    Returns the list of :func:`window_error`, with views of ``e`` as ``e_win`` (the same numbers);
    samples outside the whole steps are left as they were.
    """
    a = np.asarray(alpha, dtype=float)
    wins = step_windows(a) if windows is None else windows
    starts = [_value_at_start(e, a, sl, start_rel, a[sl][0] - rel[0] + start_rel) for sl, rel, start_rel in wins]
    out = []
    for (sl, rel, _), v0 in zip(wins, starts):
        e[sl] -= v0
        out.append((rel, e[sl]))
    return out


def tracking_error(y, alpha, c_r: float = 0.0, windows=None):
    """Windows of ``e = c_r alpha - y`` re-zeroed per step; ``c_r = 0`` for clamping.

    ``windows``: as in :func:`window_error`.
    """
    a = np.asarray(alpha, dtype=float)
    return window_error(c_r * a - np.asarray(y, dtype=float), a, windows)


def trend_line_deviation(y, alpha, windows=None):
    """Per-step deviation of the position from its own least-squares line in alpha (sections 5.2.1, 5.3.1).

    The straight line fitted to each step in closed form on the centred data:
    slope ``b = sum (a - a_mean)(y - y_mean) / sum (a - a_mean)^2``, deviation
    ``(y - y_mean) - b (a - a_mean)`` (``b = 0`` for a step without spread in
    ``a``), for all steps at once. ``windows``: as in :func:`window_error`.
    """
    y = np.asarray(y, dtype=float)
    wins = step_windows(alpha) if windows is None else windows
    if not wins:
        return []
    n = np.array([rel.size for _, rel, _ in wins])
    starts = np.concatenate(([0], np.cumsum(n)[:-1]))
    a = np.concatenate([rel for _, rel, _ in wins])
    v = np.concatenate([y[sl] for sl, _, _ in wins])
    a_c = a - np.repeat(np.add.reduceat(a, starts) / n, n)
    v_c = v - np.repeat(np.add.reduceat(v, starts) / n, n)
    s_aa = np.add.reduceat(a_c * a_c, starts)
    slope = np.divide(np.add.reduceat(a_c * v_c, starts), s_aa, out=np.zeros(n.size), where=s_aa > 0)
    dev = v_c - np.repeat(slope, n) * a_c
    return [(rel, d) for (_, rel, _), d in zip(wins, np.split(dev, starts[1:]))]


def trend_line_rms(y, alpha, windows=None) -> float:
    """RMS over all steps of :func:`trend_line_deviation`. ``windows``: as in :func:`window_error`."""
    dev = trend_line_deviation(y, alpha, windows)
    if not dev:
        raise ValueError("no complete step in the record")
    return windows_rms(dev)


def windows_rms(windows) -> float:
    """RMS over all samples of a list of ``(alpha_rel, value)`` windows."""
    if not windows:
        raise ValueError("no complete step in the record")
    v = np.concatenate([w for _, w in windows])
    return float(np.sqrt(np.mean(v**2)))


def relative_alpha(alpha):
    """Angle within its step, as :func:`step_windows` assigns it, for every sample.

    ``[0, 2 pi)`` for increasing, ``(0, 2 pi]`` for decreasing angle (a single
    sample counts as increasing).
    """
    a = np.asarray(alpha, dtype=float)
    forward = a.size < 2 or a[1] > a[0]
    k = np.divide(a, TWO_PI, out=np.empty_like(a))      # a - 2 pi k, formed in one new array
    if forward:
        np.floor(k, out=k)
    else:
        np.ceil(k, out=k)
        k -= 1.0
    k *= TWO_PI
    np.subtract(a, k, out=k)
    return k if k.ndim else k[()]
