"""A small closed demonstration loop: alpha-domain ILC on the simulated piezo-stepper.

Not a runner: no files, no config. It wires :class:`~ilcrun.drivers.stepper.PiezoStepper`,
the schedules and a learning law (``start`` / ``update``) the way Algorithms 5.1/5.2
describe, and records per iteration the RMS of the per-step error (Definitions
1.1/1.2, re-zeroed per step) and of the deviation from a per-step trend line.
"""

from __future__ import annotations

import numpy as np

from ilcrun.controllers.waveform_enhancement import tracking_error, trend_line_deviation, windows_rms
from ilcrun.drivers.schedules import alpha_trajectory, steps_for_duration
from ilcrun.drivers.stepper import C_R_M_PER_RAD, PiezoStepper, experiment_voltages


def make_task(profile, mode: str, fs_hz: float = 10_000.0, n_steps: int | None = None,
              duration_s: float = 2.0, c_r: float = C_R_M_PER_RAD):
    """One iteration's task: ``t_s, alpha, drive_hz, reference`` (``c_r alpha`` or 0)."""
    if n_steps is None:
        n_steps = steps_for_duration(profile, duration_s, min_steps=2)
    t, a, f = alpha_trajectory(profile, fs_hz, n_steps)
    ref = (c_r * a) if mode == "walking" else np.zeros_like(a)
    return {"t_s": t, "alpha": a, "drive_hz": f, "reference": ref}


def run_alpha_ilc_demo(law, mode: str, profiles, seed: int = 0, stepper: PiezoStepper | None = None,
                       duration_s: float = 2.0, n_steps: int | None = None, c_r: float = C_R_M_PER_RAD):
    """Run ``len(profiles)`` iterations (one profile per iteration) and return a history dict.

    ``history["rms_e"][j]`` and ``history["rms_trend"][j]`` are measured in iteration
    ``j`` (0: open loop); ``history["states"]`` holds each law state.
    """
    st = stepper or PiezoStepper()
    rng = np.random.default_rng(seed)
    fs = st.params.fs_hz
    tasks = [make_task(p, mode, fs, n_steps, duration_s, c_r) for p in profiles]
    state = law.start(tasks[0])
    hist = {"rms_e": [], "rms_trend": [], "states": [], "drive_hz_mean": []}
    for j, task in enumerate(tasks):
        v = experiment_voltages(task["alpha"], mode, (state["s_comp1"], state["s_comp2"]), st.params)
        y = st.simulate(v, task["alpha"], task["drive_hz"], rng)
        cr = c_r if mode == "walking" else 0.0
        hist["rms_e"].append(windows_rms(tracking_error(y, task["alpha"], cr)))
        hist["rms_trend"].append(windows_rms(trend_line_deviation(y, task["alpha"])))
        hist["drive_hz_mean"].append(float(np.mean(task["drive_hz"])))
        hist["states"].append(state)
        if j + 1 < len(tasks):
            trial = {"y": y, "e": task["reference"] - y, "u": state["u_ff"], "alpha": task["alpha"]}
            state = law.update(state, trial, tasks[j + 1])
    hist["rms_e"] = np.array(hist["rms_e"])
    hist["rms_trend"] = np.array(hist["rms_trend"])
    return hist
