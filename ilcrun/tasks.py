"""The tasks of a run: what each iteration must do, built from the config and the driver's info.

* :class:`ReferenceTasks` - a position ``trajectory`` (and its ``schedule`` of changes);
* :class:`DriveTasks` - the drive frequencies of a ``drive`` section (commutated actuators,
  Aarnoudse 2019; the section is described in :mod:`ilcrun.config.drive`).

Both give ``task(i)``, ``distinct_tasks(n)`` (one per distinct reference, for the checks
before a run), ``error(task, y)``, ``metrics(task, y)`` and ``stroke_um`` (what "% of
stroke" refers to).
"""

from __future__ import annotations

import numpy as np

from ilcrun import trajectories
from ilcrun.config.drive import drive_profiles
from ilcrun.config.schema import _path_str
from ilcrun.commutation import step_windows
from ilcrun.controllers.waveform_enhancement import tracking_error, trend_line_rms
from ilcrun import commutation
from ilcrun.problem import DriverInfo, Task
from ilcrun.errors import ConfigError
from ilcrun.trajectories import MAX_SAMPLES

TWO_PI = 2.0 * np.pi


class ReferenceTasks:
    """The tasks of a ``trajectory`` config: the base trajectory, changed from the iterations the
    ``schedule`` entries name (delayed, scaled or replaced; Feng 2017 Fig. 11)."""

    def __init__(self, cfg: dict, info: DriverInfo):
        self.cfg = cfg
        self.info = info
        self.fs = info.fs_hz
        self._cache: dict = {}

    def reference_id(self, i: int) -> int:
        rid = 0
        for k, item in enumerate(self.cfg["schedule"]):
            if item["iteration"] <= i:
                rid = k + 1
        return rid

    @property
    def stroke_um(self) -> float:
        return float(self.cfg["trajectory"]["stroke_um"])

    def error(self, task: Task, y: np.ndarray) -> np.ndarray:
        """The tracking error e = r - y, in sensor units."""
        return task.r - y

    def metrics(self, task: Task, y) -> dict:
        """Task-specific metrics beyond RMS and MAX: none."""
        return {}

    def distinct_tasks(self, n_total: int) -> list:
        """One task per distinct reference used in iterations 0 .. n_total-1 (for checks before a run)."""
        firsts = [0] + [item["iteration"] for item in self.cfg["schedule"] if item["iteration"] < n_total]
        return [self.task(i) for i in firsts]

    def task(self, i: int) -> Task:
        rid = self.reference_id(i)
        if rid not in self._cache:
            base = self.cfg["trajectory"]
            delay_s, scale = 0.0, 1.0
            if rid:
                item = self.cfg["schedule"][rid - 1]
                base = item["trajectory"] or base
                delay_s, scale = item["delay_s"], item["scale"]
            problem = trajectories.length_problem(base, self.fs)
            if problem is not None:
                key = ("schedule", rid - 1, "trajectory") if rid and self.cfg["schedule"][rid - 1]["trajectory"] \
                    else ("trajectory",)
                raise ConfigError(f"{_path_str(key)}: {problem}", key=key)
            n = trajectories.n_samples(base, self.fs)
            if delay_s * self.fs >= n or int(round(delay_s * self.fs)) >= n:   # a float first: no int of inf
                key = ("schedule", rid - 1, "delay_s")
                raise ConfigError(f"{_path_str(key)}: {delay_s:g} s delays the reference past the end of its "
                                  f"{n}-sample record ({n / self.fs:g} s)", key=key)
            t = trajectories.sample_times(base, self.fs)
            r_um = trajectories.reference_um(base, t)
            r_um = base["offset_um"] + scale * (r_um - base["offset_um"])
            r_um = trajectories.delayed(r_um, int(round(delay_s * self.fs)))
            self._check_range(r_um, rid)
            self._cache[rid] = tuple(np.asarray(x, dtype=float) for x in (t, r_um, self.info.um_to_sensor(r_um)))
        t, r_um, r = self._cache[rid]
        return Task(iteration=i, t_s=t, r=r, r_um=r_um, fs_hz=self.fs, reference_id=rid)


    def _check_range(self, r_um, rid: int) -> None:
        """Refuse a reference the rig cannot follow and measure: beyond ``info.position_range_um``."""
        lo, hi = self.info.position_range_um
        r_lo, r_hi = float(np.min(r_um)), float(np.max(r_um))
        tol = 1e-9 * max(1.0, hi - lo) if np.isfinite(hi - lo) else 0.0
        if r_lo >= lo - tol and r_hi <= hi + tol:
            return
        base = self.cfg["schedule"][rid - 1]["trajectory"] if rid else None
        if rid:
            key = ("schedule", rid - 1) + (("trajectory", "stroke_um") if base else ("scale",))
        else:
            off = self.cfg["trajectory"]["offset_um"]
            key = ("trajectory", "stroke_um" if lo <= off <= hi else "offset_um")
        raise ConfigError(f"{_path_str(key)}: the reference spans {r_lo:g} to {r_hi:g} um, beyond what the rig "
                          f"can reach and measure ({lo:g} to {hi:g} um: its stroke_um, within its sensor's "
                          f"range)", key=key)


def make_tasks(cfg: dict, info: DriverInfo):
    """The tasks of a resolved config: from its ``trajectory`` (with ``schedule``) or its ``drive`` section."""
    if cfg.get("drive") is not None:
        return DriveTasks(cfg, info)
    return ReferenceTasks(cfg, info)


class DriveTasks:
    """Turns a ``drive`` section into one :class:`~ilcrun.controllers.base.Task` per iteration.

    ``task.extras``: ``alpha`` [rad] and ``drive_hz`` [Hz] per sample, ``experiment``,
    ``c_r_m_per_rad`` (0 for clamping), ``steps``, ``windows``: the split of
    ``alpha`` into whole steps (:func:`~ilcrun.controllers.waveform_enhancement.step_windows`,
    Assumption 2.2), made once per drive profile for the error, the metrics and the law.
    """

    def __init__(self, cfg: dict, info: DriverInfo):
        self.d = cfg["drive"]
        self.profiles = drive_profiles(self.d)
        self.info = info
        self.fs = info.fs_hz
        self.per = self.d.get("iterations_per_frequency") or self.d.get("iterations_per_profile") or 1
        self._cache: dict = {}

    @property
    def walking(self) -> bool:
        return self.d["experiment"] == "walking"

    @property
    def stroke_um(self) -> float:
        """The ideal step 2 pi c_r in um: what "% of stroke" refers to for a drive schedule."""
        return TWO_PI * self.d["c_r_um_per_rad"]

    def reference_id(self, i: int) -> int:
        n = len(self.profiles)
        k = i // self.per
        if self.d["mode"] == "within":
            return min(k, n - 1)
        return k % n

    def profile(self, i: int):
        return self.profiles[self.reference_id(i)]

    def n_steps(self, profile) -> int:
        if self.d["steps"] is not None:
            return self.d["steps"]
        return commutation.steps_for_duration(profile, self.d["duration_s"], self.d["min_steps"])

    def task(self, i: int) -> Task:
        rid = self.reference_id(i)
        if rid not in self._cache:
            prof = self.profiles[rid]
            n_steps = self.n_steps(prof)
            key = ("drive", "duration_s" if self.d["steps"] is None else "steps")
            # at least n_steps fs / max |f| samples: refused before they are computed
            fastest = None if callable(prof) else float(np.max(np.abs(np.atleast_1d(
                prof if np.isscalar(prof) else prof[1]))))
            if fastest and fastest > self.fs / 2:
                fkey = ("drive", "frequency_hz" if self.d["mode"] == "constant" else
                        "profiles" if self.d["mode"] == "within" else "frequencies_hz")
                raise ConfigError(f"{'.'.join(fkey)}: a drive frequency of {fastest:g} Hz is above half the "
                                  f"sample rate ({self.fs / 2:g} Hz): a step would span fewer than two samples",
                                  key=fkey)
            try:
                if fastest and n_steps * self.fs / fastest > MAX_SAMPLES:
                    raise ValueError(f"{n_steps} steps need more than {MAX_SAMPLES} samples")
                t, alpha, f = commutation.alpha_trajectory(prof, self.fs, n_steps, max_samples=MAX_SAMPLES)
            except ValueError as exc:        # the profile's steps take more samples than an iteration may
                raise ConfigError(f"{'.'.join(key)}: {exc} at fs = {self.fs:g} Hz (iteration {i}); an iteration "
                                  f"takes at most {MAX_SAMPLES} samples", key=key) from None
            c_r_um = self.d["c_r_um_per_rad"] if self.walking else 0.0
            r_um = c_r_um * alpha
            windows = step_windows(alpha)
            if sum(rel.size for _, rel, _ in windows) != alpha.size:
                fastest_hz = float(np.max(np.abs(f)))
                raise ConfigError(f"drive: the {alpha.size} samples of iteration {i} do not split into whole steps "
                                  f"(Assumption 2.2): a step at {fastest_hz:g} Hz takes {self.fs / fastest_hz:.3g} "
                                  f"samples at fs = {self.fs:g} Hz", key=("drive",))
            r = self.info.um_to_sensor(r_um)
            extras = {"alpha": alpha, "drive_hz": f, "experiment": self.d["experiment"],
                      "c_r_m_per_rad": 1e-6 * c_r_um, "steps": n_steps, "windows": windows}
            self._cache[rid] = (np.asarray(t, dtype=float), r_um, r, extras)
        t, r_um, r, extras = self._cache[rid]
        return Task(iteration=i, t_s=t, r=r, r_um=r_um, fs_hz=self.fs, reference_id=rid, extras=dict(extras))

    def distinct_tasks(self, n_total: int) -> list:
        """One task per distinct profile used in iterations 0 .. n_total-1 (for checks before a run)."""
        seen, out = set(), []
        for i in range(n_total):
            rid = self.reference_id(i)
            if rid in seen:
                if len(seen) == len(self.profiles):
                    break
                continue
            seen.add(rid)
            out.append(self.task(i))
        return out

    def error(self, task: Task, y) -> np.ndarray:
        """The per-step error of Definitions 1.1/1.2 with Assumption 2.1, in sensor units."""
        alpha = task.extras["alpha"]
        windows = task.extras.get("windows")
        if windows is None:
            windows = step_windows(alpha)
        c_r = 1e6 * task.extras["c_r_m_per_rad"] * self.info.sensor_gain_per_um
        e = np.concatenate([np.zeros(0)] + [w for _, w in tracking_error(y, alpha, float(c_r), windows)])
        if e.size != np.size(alpha) or np.isnan(e).any():
            raise ValueError("the iteration does not consist of whole steps (Assumption 2.2)")
        return e

    def metrics(self, task: Task, y) -> dict:
        """RMS deviation of the position from a per-step least-squares trend line (section 5.1.1)."""
        dev = trend_line_rms(y, task.extras["alpha"], task.extras.get("windows"))   # in sensor units
        return {"trend_rms_um": float(self.info.sensor_to_um(dev)), "trend_rms_counts": dev}
