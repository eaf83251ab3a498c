"""The ``drive`` config section: drive frequencies of a commutated actuator (Aarnoudse 2019).

Instead of a position ``trajectory``, commutated actuators (the piezo-stepper)
are run by a drive frequency ``f_alpha`` that the rig integrates to the
commutation angle ``alpha`` (eq. 1.1-1.2, :mod:`ilcrun.commutation`). Every
iteration starts at ``alpha = 0`` and spans whole steps (Assumptions 2.1-2.3).

``mode``:

* ``constant``  - one ``frequency_hz`` in every iteration;
* ``between``   - constant within an iteration, changing between iterations:
  ``frequencies_hz`` or a named ``sequence`` (``fig_5_2``, ``fig_5_9``,
  ``fig_5_10``, ``fig_5_12``, ``fig_5_6``), each held for
  ``iterations_per_frequency`` iterations, cycling;
* ``within``    - piecewise constant within an iteration: ``profiles`` (a list of
  ``{t_change_s, frequencies_hz}``) or ``sequence: table_5_1``, each profile held
  for ``iterations_per_profile`` iterations, the last one kept.

Negative frequencies walk backwards; ``negate: true`` flips a whole schedule. The
length of an iteration is ``steps`` whole steps, or the whole steps that fit in
``duration_s`` (at least ``min_steps``).

:class:`ilcrun.tasks.DriveTasks` turns the section into one task per iteration.
``experiment`` is ``walking`` (Definition 1.1, ``y_d = c_r alpha``) or
``clamping`` (Definition 1.2, ``y_d = 0``). The recorded error is the thesis'
error per step: ``e = y_d - y`` with both re-zeroed at the start of each step
(Assumption 2.1, :func:`ilcrun.controllers.waveform_enhancement.tracking_error`),
so ``e`` is not ``r - y`` over the whole record; ``r`` is the ideal progression
``c_r alpha`` (0 for clamping). "% of stroke" refers to the ideal step
``2 pi c_r``.
"""

from __future__ import annotations

from ilcrun.config.schema import Field, ListOf, Section, Tagged
from ilcrun import commutation as S


#: The fastest drive frequency a config may name, in Hz (a step must span at least two samples of
#: the rig's clock as well: at most half its sample rate).
MAX_DRIVE_HZ = 5e6
#: The most whole steps of one iteration (each takes at least two samples of an iteration's
#: 50 million).
MAX_STEPS = 25_000_000
#: The most drive frequencies, or profile entries, a config may list.
MAX_LIST = 10_000
_HZ = dict(min=-MAX_DRIVE_HZ, max=MAX_DRIVE_HZ)

BETWEEN_SEQUENCES = {"fig_5_2": S.FIG_5_2_HZ, "fig_5_9": S.FIG_5_9_HZ, "fig_5_10": S.FIG_5_10_HZ,
                     "fig_5_12": S.FIG_5_12_HZ, "fig_5_6": S.FIG_5_6_HZ}
WITHIN_SEQUENCES = {"table_5_1": S.TABLE_5_1}


def _common(**extra):
    fields = {
        "experiment": Field("str", doc="walking (Definition 1.1, y_d = c_r alpha) or clamping "
                            "(Definition 1.2, y_d = 0)", choices=("walking", "clamping")),
        "steps": Field("int", None, "whole steps per iteration (default: those that fit in duration_s)",
                       nullable=True, min=1, max=MAX_STEPS),
        "duration_s": Field("float", 1.0, "iteration length in s when 'steps' is not given (rounded down to "
                            "whole steps)", min=0, exclusive_min=True, max=1e6),
        "min_steps": Field("int", 2, "fewest steps per iteration when the length comes from duration_s", min=1,
                           max=MAX_STEPS),
        "c_r_um_per_rad": Field("float", 0.3, "slope of the ideal walking progression y_d = c_r alpha in um/rad "
                                "(section 5.1: 3e-7 m/rad); also sets the step 2 pi c_r that % refers to",
                                min=0, exclusive_min=True, max=1e6),
        "negate": Field("bool", False, "flip the sign of every drive frequency (walk backwards)"),
    }
    fields.update(extra)
    return Section(fields)


_PROFILE = Section({
    "t_change_s": Field("floats", doc="instants (s, first 0, increasing) from which each frequency applies",
                        min=0, max=1e6, min_length=1, max_length=MAX_LIST),
    "frequencies_hz": Field("floats", doc="drive frequency in Hz from each instant on (nonzero, one sign; "
                            "at most half the rig's sample rate)", min_length=1, max_length=MAX_LIST, **_HZ),
}, doc="a piecewise-constant drive frequency within one iteration (Table 5.1)")

DRIVE_SCHEMA = Tagged("mode", {
    "constant": _common(frequency_hz=Field("float", doc="drive frequency in Hz (negative: backwards; at most half "
                                           "the rig's sample rate)", **_HZ)),
    "between": _common(
        frequencies_hz=Field("floats", None, "drive frequency per iteration in Hz, cycling (each at most half the "
                             "rig's sample rate)", nullable=True, max_length=MAX_LIST, **_HZ),
        sequence=Field("str", None, "a named sequence instead: " + ", ".join(BETWEEN_SEQUENCES), nullable=True,
                       choices=tuple(BETWEEN_SEQUENCES)),
        iterations_per_frequency=Field("int", 2, "consecutive iterations at each frequency", min=1, max=100_001)),
    "within": _common(
        profiles=ListOf(_PROFILE, doc="drive-frequency profiles, one per group of iterations", default=None,
                        max_length=MAX_LIST),
        sequence=Field("str", None, "a named set of profiles instead: " + ", ".join(WITHIN_SEQUENCES),
                       nullable=True, choices=tuple(WITHIN_SEQUENCES)),
        iterations_per_profile=Field("int", 2, "consecutive iterations with each profile (the last is kept)",
                                     min=1, max=100_001)),
}, doc="drive-frequency schedule of a commutated actuator (instead of 'trajectory')")


def drive_profiles(d: dict, ctx=None, path=("drive",)) -> list:
    """The drive profile of each reference id of a validated ``drive`` section, checked.

    Items are numbers (constant frequency) or ``(t_change_s, frequencies_hz)``.
    """
    if ctx is None:
        from ilcrun.config.schema import Context

        ctx = Context()
    mode = d["mode"]
    if mode == "constant":
        profiles = [d["frequency_hz"]]
        if d["frequency_hz"] == 0:
            raise ctx.error(path + ("frequency_hz",), "a drive frequency of 0 Hz never completes a step")
    elif mode == "between":
        if (d["frequencies_hz"] is None) == (d["sequence"] is None):
            raise ctx.error(path, "give exactly one of 'frequencies_hz' and 'sequence'")
        profiles = list(d["frequencies_hz"] if d["sequence"] is None else BETWEEN_SEQUENCES[d["sequence"]])
        if not profiles:
            raise ctx.error(path + ("frequencies_hz",), "needs at least one frequency")
        for k, f in enumerate(profiles):
            if f == 0:
                raise ctx.error(path + ("frequencies_hz", k), "a drive frequency of 0 Hz never completes a step")
    else:
        if (d["profiles"] is None) == (d["sequence"] is None):
            raise ctx.error(path, "give exactly one of 'profiles' and 'sequence'")
        if d["sequence"] is not None:
            profiles = [(tuple(t), tuple(f)) for t, f in WITHIN_SEQUENCES[d["sequence"]]]
        else:
            profiles = [(tuple(p["t_change_s"]), tuple(p["frequencies_hz"])) for p in d["profiles"]]
        if not profiles:
            raise ctx.error(path + ("profiles",), "needs at least one profile")
        for k, prof in enumerate(profiles):
            try:
                S.profile_function(prof)
            except ValueError as exc:
                raise ctx.error(path + ("profiles", k), str(exc)) from None
    if d["negate"]:
        profiles = [S.negated(p) for p in profiles]
    return profiles
