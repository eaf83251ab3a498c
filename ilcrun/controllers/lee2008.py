"""P-type, CITE-ILC and SCILC learning laws of Lee, Wang & Chien 2008 (section 3).

All three learn from the filtered, one-step-advanced error of the previous
iteration, ``e~_{i-1}(n+1) = h(a, n) * e_{i-1}(n+1)`` (eq. 20), with the filter
taken from :mod:`ilcrun.filters` (BSN, zero-phase Butterworth or none).

* P-type:    u_i(n) = u_{i-1}(n) + L e~_{i-1}(n+1)                        (open loop)
* CITE-ILC:  u_i(n) = u_{i-1}(n) + L e~_{i-1}(n+1) + K e_i(n)             eq. (3)
* SCILC:     u_i(n) = u_{i-1}(n) + L e~_{i-1}(n+1) + K [e_i(n) - e_{i-1}(n)]   eq. (4)

The current-error term ``K e_i(n)`` is a proportional feedback law closed by the
driver inside the trial; everything else is the feedforward computed between
iterations. ``u_{i-1}`` is the command actually applied in iteration i-1. Gains
are in DAC volts per sensor volt (Lee: L = K = -5 = 1/g with g = -1/5, sec. 7.1.1).
"""

from __future__ import annotations


from ilcrun.config.schema import Field, Section, Tagged
from ilcrun.controllers.base import LearningLaw, Record, Task, advance, fit_length
from ilcrun.problem import FeedbackLaw
from ilcrun.errors import ConfigError
from ilcrun.filters import make_error_filter
from ilcrun.trajectories import MAX_SAMPLES

FILTER_SCHEMA = Tagged("kind", {
    "none": Section({}),
    "bsn": Section({"half_width": Field("int", 4, "half support width B in samples (Lee eq. 10); the support "
                                        "2B + 1 must fit in the record", min=1, max=MAX_SAMPLES // 2)}),
    "butterworth": Section({
        "cutoff_hz": Field("float", doc="cutoff in Hz (zero-phase, filtfilt), below half the sample rate",
                           min=0, exclusive_min=True, max=5e6),
        "order": Field("int", 4, "one-way filter order", min=1, max=12),
    }),
}, doc="filter for the learnable error", default={"kind": "none"})

_GAINS = {
    "learning_gain": Field("float", doc="learning gain L (DAC V per sensor V)", min=-1e6, max=1e6),
    "filter": FILTER_SCHEMA,
}


class _Lee2008Law(LearningLaw):
    state_compensated = False
    uses_feedback = True

    def __init__(self, learning_gain: float, feedback_gain: float = 0.0, error_filter=None):
        self.learning_gain = float(learning_gain)
        self.feedback_gain = float(feedback_gain)
        self.error_filter = error_filter
        self.feedback = FeedbackLaw.proportional(self.feedback_gain) if self.uses_feedback else None

    @classmethod
    def from_config(cls, cfg: dict, problem) -> "_Lee2008Law":
        flt = make_error_filter(cfg["filter"], problem.fs_hz)
        return cls(cfg["learning_gain"], cfg.get("feedback_gain", 0.0), flt)

    def preflight(self, tasks) -> None:
        """Refuse a Butterworth cutoff at or above half the sample rate, and a BSN whose support
        2B + 1 is longer than a record: the filter would cost O(N B) per iteration for an output
        that no longer depends on B."""
        f = self.error_filter
        if f is not None and f.kind == "butterworth" and not f.cutoff_hz < f.fs_hz / 2:
            raise ConfigError(f"controller.filter.cutoff_hz: {f.cutoff_hz:g} Hz is not below half the sample rate "
                              f"({f.fs_hz / 2:g} Hz)", key=("controller", "filter", "cutoff_hz"))
        if f is None or f.kind != "bsn":
            return
        for task in tasks:
            if 2 * f.half_width + 1 > task.n:
                raise ConfigError(f"controller.filter.half_width: {f.half_width} samples: the BSN support "
                                  f"2B + 1 = {2 * f.half_width + 1} is longer than the {task.n}-sample record of "
                                  f"iteration {task.iteration}", key=("controller", "filter", "half_width"))

    def update(self, state: dict, task: Task, record: Record, next_task: Task) -> dict:
        e_learn = advance(record.e, 1)                       # e_{i-1}(n+1)
        if self.error_filter is not None:
            e_learn = self.error_filter(e_learn)             # eq. (20)
        u_ff = record.u + self.learning_gain * e_learn
        if self.state_compensated:
            u_ff = u_ff - self.feedback_gain * record.e      # the -K e_{i-1}(n) of eq. (4)
        return {"u_ff": fit_length(u_ff, next_task.n)}


class PType(_Lee2008Law):
    """P-type ILC: u_i(n) = u_{i-1}(n) + L e~_{i-1}(n+1); no feedback in the trial."""

    name = "p"
    uses_feedback = False
    CONFIG = Section(dict(_GAINS))


class CiteIlc(_Lee2008Law):
    """CITE-ILC, Lee et al. 2008 eq. (1), implemented as eq. (3)."""

    name = "cite"
    CONFIG = Section({**_GAINS, "feedback_gain": Field("float", doc="proportional gain K (DAC V per sensor V)",
                                                 min=-1e6, max=1e6)})


class Scilc(_Lee2008Law):
    """State-compensated ILC, Lee et al. 2008 eq. (2), implemented as eq. (4)."""

    name = "scilc"
    state_compensated = True
    CONFIG = Section({**_GAINS, "feedback_gain": Field("float", doc="proportional gain K (DAC V per sensor V)",
                                                 min=-1e6, max=1e6)})
