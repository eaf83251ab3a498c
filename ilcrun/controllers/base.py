"""The learning-law contract: a problem in, explicit state, two functions.

A law never runs the loop, touches files or knows which driver it talks to. It is
built from its config section and the run's :class:`Problem` -
``law = LawClass.from_config(cfg, problem)`` - and the runner then does::

    state = law.start(task0)                       # state["u_ff"]: feedforward of iteration 0
    for i ...:
        trial = limited(driver).trial(state["u_ff"], task, feedback=feedback,
                                      channels=law.channel_feedforward(state))
        state = law.update(state, task, record, next_task)

``state`` is a flat dict of numpy arrays and floats, written with every
iteration so that a run resumes from disk exactly. ``law.feedback`` is the
real-time feedback law the driver closes inside the trial (or None). A law
without feedback of its own runs under the rig's fixed controller
(``problem.feedback``, the profile's ``feedback``) unless it sets
``rig_feedback = False``. A run whose feedback the driver cannot close
(``problem.info.can_feedback`` False) is refused before it starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ilcrun.problem import FeedbackLaw, Problem, Task  # noqa: F401  (the law's vocabulary)


@dataclass
class Record:
    """One iteration as measured: applied command u, its feedforward part u_ff, y and e = r - y (V)."""

    u: np.ndarray
    u_ff: np.ndarray
    y: np.ndarray
    e: np.ndarray
    channels: dict = field(default_factory=dict)


class LearningLaw:
    """Base class: subclasses set ``name`` and ``CONFIG`` (their config schema) and implement
    ``from_config(cfg, problem)``, :meth:`start` and :meth:`update`."""

    name = "law"
    feedback: FeedbackLaw | None = None
    rig_feedback: bool = True     # accept the rig's fixed controller when ``feedback`` is None
    #: units of the state's entries and of the extra metrics: name -> units, or (units, long_name)
    #: where the units alone are ambiguous ("" for a count, an index or a ratio). The run file
    #: gives each its ``units`` (:func:`ilcrun.runfile.declared_units`: a name ending in a unit,
    #: such as ``_hz`` or ``_um``, needs no entry).
    units: dict = {"u_ff": ("V", "feedforward of the next iteration (DAC V)")}

    def start(self, task: Task) -> dict:
        return {"u_ff": np.zeros(task.n)}

    def update(self, state: dict, task: Task, record: Record, next_task: Task) -> dict:
        raise NotImplementedError

    def preflight(self, tasks) -> None:
        """Refuse, before the first trial, tasks this law cannot learn from (raise an IlcrunError).

        ``tasks``: one task per distinct reference the run will use.
        """

    def channel_feedforward(self, state: dict) -> dict:
        """Per-channel feedforward for multi-channel drivers (channel name -> samples); {} for none."""
        return {}

    def extra_metrics(self, state: dict) -> dict:
        """Law-specific numbers (floats) of the iteration just learned from, recorded with its metrics."""
        return {}


def advance(x: np.ndarray, k: int = 1) -> np.ndarray:
    """x(n + k): the record shifted k samples earlier, its last value held."""
    x = np.asarray(x, float)
    if k <= 0 or x.size == 0:
        return x.copy()
    k = min(k, x.size)
    return np.concatenate([x[k:], np.full(k, x[-1])])


def fit_length(x: np.ndarray, n: int) -> np.ndarray:
    """x cut or extended (last value held) to n samples, for a next iteration of another length."""
    x = np.asarray(x, float)
    if x.size == n:
        return x
    if x.size > n:
        return x[:n].copy()
    return np.concatenate([x, np.full(n - x.size, x[-1] if x.size else 0.0)])
