"""The commutation angle: the angle a drive frequency produces, and its split into whole steps.

Shared by the rig, the tasks and the learning laws of a commutated actuator
(Aarnoudse 2019).

The drive frequency ``f_alpha`` [Hz] is integrated to the
commutation angle (eq. 1.1),

    alpha(t) = 2 pi int_0^t f_alpha(tau) d tau,

and sampled at the constant rate ``f_s`` (eq. 1.2), which makes the alpha
samples iteration-varying and, when ``f_alpha`` changes, non-equidistant.
Every iteration starts at ``alpha = 0`` and spans whole steps, so that
Assumptions 2.1-2.3 hold (same initial condition, fixed alpha-length
``2 pi n_steps``, alpha strictly monotone in time).

A *profile* is one of

* a number: constant drive frequency (negative: the mover walks backwards);
* ``(t_change_s, freqs_hz)``: piecewise constant, ``freqs_hz[i]`` from
  ``t_change_s[i]`` on (Table 5.1);
* a callable ``f(t_s) -> Hz`` (vectorised).

The discrete integral is the left Riemann sum ``alpha[n+1] = alpha[n] + 2 pi
f(t_n) h``, exact for profiles that are constant between samples.

:func:`step_windows` splits an angle record into whole steps (Algorithms 5.1/5.2),
:func:`same_angle_groups` finds the steps sampled at the same angles (a constant drive
frequency repeats them every few steps), so that the fit of a basis-function law
treats them as one.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi

#: Fig. 5.2 / 5.5: standard alpha-domain ILC, walking, iteration-varying frequencies.
FIG_5_2_HZ = (1.0, 7.0, 11.0, 10.0, 6.0, 2.0, 9.0)
#: Fig. 5.9: basis-function ILC, clamping, 1-15 Hz.
FIG_5_9_HZ = (1.0, 7.0, 11.0, 10.0, 6.0, 2.0, 9.0, 15.0)
#: Fig. 5.10 / 5.11 / 5.18: basis-function ILC, walking, 1-9 Hz.
FIG_5_10_HZ = (1.0, 3.0, 7.0, 5.0, 9.0, 4.0)
#: Fig. 5.12: walking at higher drive frequencies, 20-35 Hz.
FIG_5_12_HZ = (30.0, 35.0, 25.0, 28.0, 22.0, 20.0, 27.0, 32.0)
#: Fig. 5.6: negative drive frequencies.
FIG_5_6_HZ = (-1.0, -5.0, -10.0, -2.0)

#: Table 5.1: drive frequency changes within an iteration, ``(t_change_s, freqs_hz)``
#: per pair of iterations 0-1, 2-3, 4-5, 6-7, 8-9.
TABLE_5_1 = (
    ((0.0, 2.0, 4.0, 6.0), (1.0, 2.0, 3.0, 4.0)),
    ((0.0, 2.5, 4.5, 6.5), (1.0, 3.0, 7.0, 6.0)),
    ((0.0, 2.5, 4.5, 6.5), (1.0, 6.0, 3.0, 8.0)),
    ((0.0, 2.5, 4.5, 6.5), (1.0, 2.5, 4.5, 5.5)),
    ((0.0, 2.5, 4.5, 6.5), (1.0, 3.8, 5.1, 3.6)),
)


def profile_function(profile):
    """Turn a profile (see module doc) into a vectorised ``f(t_s) -> Hz``."""
    if callable(profile):
        return lambda t: np.broadcast_to(np.asarray(profile(np.asarray(t, float)), float), np.shape(t))
    if np.isscalar(profile):
        f0 = float(profile)
        if f0 == 0.0:
            raise ValueError("a drive frequency of 0 Hz never completes a step")
        return lambda t: np.full(np.shape(t), f0)
    t_change, freqs = profile
    t_change = np.asarray(t_change, dtype=float)
    freqs = np.asarray(freqs, dtype=float)
    if t_change.shape != freqs.shape or t_change.ndim != 1 or t_change.size == 0:
        raise ValueError("piecewise profile needs equally long 1-D t_change_s and freqs_hz")
    if np.any(np.diff(t_change) <= 0) or t_change[0] != 0.0:
        raise ValueError("t_change_s must start at 0 and increase")
    if np.any(freqs == 0) or not (np.all(freqs > 0) or np.all(freqs < 0)):
        raise ValueError("drive frequencies within an iteration must be nonzero and of one sign "
                         "(Assumption 2.3: alpha monotone in time)")

    def f(t):
        idx = np.searchsorted(t_change, np.asarray(t, float), side="right") - 1
        return freqs[np.clip(idx, 0, freqs.size - 1)]

    return f


def alpha_trajectory(drive_hz_profile, fs_hz: float = 10_000.0, n_steps: int = 1, max_samples: int = 50_000_000):
    """Sample times, commutation angle and drive frequency for one iteration.

    Returns ``(t_s, alpha, drive_hz_per_sample)``, 1-D arrays of equal length.
    ``alpha[0] = 0``; the iteration ends with the last sample before
    ``|alpha| = 2 pi n_steps`` (eq. 1.2: ``N = floor(T f_s)`` samples per step),
    so it spans exactly ``n_steps`` whole steps (Assumption 2.2 per step).
    ``alpha`` is increasing for positive and decreasing for negative drive
    frequencies; the sign may not change within an iteration (Assumption 2.3).
    """
    n_steps = int(n_steps)
    if n_steps < 1:
        raise ValueError(f"an iteration spans at least one step, got n_steps={n_steps}")
    f = profile_function(drive_hz_profile)
    h = 1.0 / float(fs_hz)
    target = TWO_PI * n_steps
    # Grow the horizon until the angle covers all steps (profiles may change in time). The
    # result is the same for any horizon that covers them (the cumulative sum of a prefix is
    # the prefix of the cumulative sum).
    n = 1024
    while True:
        t = np.arange(n, dtype=float) * h
        fr = np.asarray(f(t), dtype=float)
        if np.any(fr == 0) or not (np.all(fr > 0) or np.all(fr < 0)):
            raise ValueError("drive frequency must be nonzero and keep one sign within an iteration")
        # alpha[0] = 0, alpha[k] = sum_{i < k} 2 pi f_i h (the left Riemann sum)
        alpha = np.concatenate(([0.0], np.cumsum(TWO_PI * fr[:-1] * h)))
        if abs(alpha[-1]) >= target:
            break
        if n >= max_samples:
            raise ValueError(f"{n_steps} steps need more than {max_samples} samples")
        n = min(4 * n, max_samples)
    # |alpha| never decreases (terms of one sign), so the samples before 2 pi n_steps are a prefix
    m = int(np.count_nonzero(np.abs(alpha) < target - 1e-12))
    return t[:m].copy(), alpha[:m].copy(), fr[:m].copy()


def negated(profile):
    """The same schedule with the opposite drive direction (section 4.4, Fig. 5.6)."""
    if callable(profile):
        return lambda t: -np.asarray(profile(t), float)
    if np.isscalar(profile):
        return -float(profile)
    t_change, freqs = profile
    return tuple(t_change), tuple(-np.asarray(freqs, float))


def steps_for_duration(drive_hz_profile, duration_s: float, min_steps: int = 1) -> int:
    """Whole steps completed within ``duration_s`` (at least ``min_steps``)."""
    f = profile_function(drive_hz_profile)
    t = np.linspace(0.0, duration_s, 4001)
    cycles = abs(np.trapezoid(f(t), t)) if hasattr(np, "trapezoid") else abs(np.trapz(f(t), t))
    return max(int(min_steps), int(np.floor(cycles + 1e-9)))


# -- the split of an angle record into whole steps (Algorithms 5.1/5.2) ------------------------

def step_windows(alpha):
    """Split a monotone angle record into whole steps.

    Returns a list of ``(index_slice, alpha_rel, start_rel)`` for every complete
    step: ``alpha_rel = alpha - 2 pi k`` lies in ``[0, 2 pi)`` for increasing and in
    ``(0, 2 pi]`` for decreasing angle; ``start_rel`` is where the step starts
    (0 for increasing, ``2 pi`` for decreasing angle). A trailing step whose
    samples do not reach its end (within one sample spacing) is left out.
    """
    a = np.asarray(alpha, dtype=float)
    if a.size < 2:
        return []
    d = np.diff(a)
    forward = bool(d[0] > 0)
    # every difference of the first one's sign (a NaN fails both tests: min and max keep it)
    if not (d.min() > 0 if forward else d.max() < 0):
        raise ValueError("alpha must be strictly monotone within an iteration (Assumption 2.3)")
    k = np.divide(a, TWO_PI, out=np.empty_like(a))     # the step of each sample, a whole number
    if forward:
        np.floor(k, out=k)
    else:
        np.ceil(k, out=k)
        k -= 1.0
    dmax = float(d.max() if forward else -d.min())      # the largest |d|
    edges = np.flatnonzero(k[1:] != k[:-1]) + 1
    starts = np.concatenate(([0], edges))
    stops = np.concatenate((edges, [a.size]))
    out = []
    for s, e in zip(starts, stops):
        rel = a[s:e] - TWO_PI * k[s]
        start_rel = 0.0 if forward else TWO_PI
        end_rel = TWO_PI - start_rel
        if abs(rel[-1] - end_rel) > dmax * (1.0 + 1e-9) or abs(rel[0] - start_rel) > dmax * (1.0 + 1e-9):
            continue  # incomplete step
        out.append((slice(int(s), int(e)), rel, start_rel))
    return out


#: Steps whose sample angles (relative to the step) agree to this many radians share one
#: basis matrix in the fit (:func:`same_angle_groups`). It is the rounding the angle record
#: itself carries: the cumulative angle of a 1e5-sample record (eq. 1.2) puts the samples of
#: steps that are equal in exact arithmetic up to 7e-10 rad apart.
SAME_ANGLE_RAD = 1e-9


def same_angle_groups(rels, tol: float = SAME_ANGLE_RAD) -> list[list[int]]:
    """Indices of the steps sampled at the same relative angles, group by group.

    ``rels``: each step's ``alpha_rel`` (:func:`step_windows`).
    Steps ``j, k`` fall in one group when they have as many samples and
    ``max |alpha_rel,j - alpha_rel,k| <= tol``; the first step of a group represents it.
    At a constant drive frequency ``f`` a step has ``fs / f`` samples, so the sample angles
    repeat every few steps (every step when ``fs / f`` is whole, every 7 at 7 Hz and
    10 kHz); with a changing frequency every step is a group of its own. Within a group
    the sampled basis matrices ``psi_bar^T`` agree to the rounding of the angles, so the
    fits ``theta_k = (psi psi^T)^-1 psi e_k`` of Theorem 3.5 are one linear map of the
    errors (measured: the mean of the fits agrees with the step-by-step one to 2e-9).
    """
    groups: list[list[int]] = []
    by_size: dict = {}
    for k, a in enumerate(rels):
        for g in by_size.get(a.size, ()):
            r = rels[groups[g][0]]
            if abs(r[0] - a[0]) <= tol and abs(r[-1] - a[-1]) <= tol and np.max(np.abs(r - a)) <= tol:
                groups[g].append(k)
                break
        else:
            by_size.setdefault(a.size, []).append(len(groups))
            groups.append([k])
    return groups
