"""Rig limits at the driver boundary, for every driver (a toy third-party one included)."""

import numpy as np
import pytest

import ilcrun.drivers as drivers_mod
from ilcrun import load_config, open_run, run_experiment
from ilcrun.drivers import Driver, FeedbackLaw, Trial, open_driver
from ilcrun.drivers.profile import load_profile, profile_from_text
from ilcrun.errors import DriverFault

from conftest import CONFIGS


class ToyDaq(Driver):
    """A third-party driver written against the plain interface: it defines ``trial``."""

    name = "toy"

    def __init__(self, profile):
        self.profile = profile
        self.fs_hz = float(profile["fs_hz"])
        self.sent = []

    def trial(self, u_ff, *, reference=None, feedback=None, rng=None):
        u = np.array(u_ff, dtype=float)
        self.sent.append(u.copy())
        return Trial(u=u, y=-0.25 * u)          # a static plant, sensor volts


class RogueDaq(Driver):
    """Closes its own loop and ignores the limits."""

    name = "rogue"

    def __init__(self, profile):
        self.profile = profile
        self.fs_hz = float(profile["fs_hz"])

    def _trial(self, u_ff, *, reference=None, feedback=None, rng=None):
        return Trial(u=u_ff + 100.0, y=np.zeros_like(u_ff))


def _profile(driver="toy", slew=None):
    _, text = load_profile("lee2008-12bit")
    text = text.replace("driver: sim", f"driver: {driver}")
    if slew is not None:
        text = text.replace("slew_v_per_s: null", f"slew_v_per_s: {slew}")
    return profile_from_text(text, "toy.yaml")


@pytest.fixture
def toy_registered(monkeypatch):
    monkeypatch.setitem(drivers_mod._BUILTIN, "toy", "test_limits:ToyDaq")
    monkeypatch.setitem(drivers_mod._BUILTIN, "rogue", "test_limits:RogueDaq")


def test_third_party_trial_gets_clipped_input(toy_registered):
    d = open_driver(_profile())
    assert type(d).__name__ == "ToyDaq"
    lo, hi = d.profile["limits"]["command_v"]
    u = np.linspace(-3, 8, 400)
    tr = d.trial(u)
    sent = d.sent[-1]
    assert sent.min() >= lo and sent.max() <= hi
    assert tr.clipped == np.count_nonzero((u < lo) | (u > hi)) > 0


def test_slew_limit_and_non_finite_samples(toy_registered):
    d = open_driver(_profile(slew=100.0))           # 0.1 V per sample at 1 kS/s
    lo, hi, step = d.command_limits
    assert step == pytest.approx(0.1)
    u = np.concatenate([np.zeros(10), np.full(40, 4.0), [np.nan, np.inf], np.zeros(30)])
    tr = d.trial(u)
    sent = d.sent[-1]
    assert np.all(np.isfinite(sent))
    assert np.max(np.abs(np.diff(sent, prepend=0.0))) <= step + 1e-12
    assert sent.min() >= lo and sent.max() <= hi
    assert tr.clipped == np.count_nonzero(sent != u)


def test_driver_reporting_out_of_range_command_is_stopped(toy_registered):
    d = open_driver(_profile("rogue"))
    with pytest.raises(DriverFault, match="outside the rig's limits"):
        d.trial(np.zeros(50))


def test_simulator_slew_limit_in_closed_loop():
    prof = _profile("sim", slew=50.0)
    d = open_driver(prof)
    lo, hi, step = d.command_limits
    r = np.full(300, -0.5)
    tr = d.trial(np.zeros(300), reference=r, feedback=FeedbackLaw.proportional(-50.0), rng=np.random.default_rng(0))
    assert np.max(np.abs(np.diff(tr.u, prepend=0.0))) <= step + d.command_quantum_v + 1e-12
    assert tr.clipped > 0


def test_runner_with_toy_driver_and_abort_on_clip(tmp_path, toy_registered):
    rig = tmp_path / "toy.yaml"
    _, text = load_profile("lee2008-12bit")
    rig.write_text(text.replace("driver: sim", "driver: toy"))
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml",
                      [f"rig={rig}", "iterations=20", "trajectory.stroke_um=60", "watchdog.saturation_share=null",
                       "watchdog.abort_on_clip=true", "watchdog.rise_over_best=null",
                       "watchdog.rise_over_initial=null"])
    res = run_experiment(cfg, tmp_path / "toy.h5")
    run = open_run(res.path)
    assert run.status == "diverged" and "abort_on_clip" in run.attrs["stop_reason"]
    lo, hi = run.rig["limits"]["command_v"]
    assert run.summary["clipped"][-1] > 0
    for it in run.iterations:
        assert it.u.min() >= lo and it.u.max() <= hi


def test_abort_on_clip_off_counts_and_goes_on(tmp_path):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml",
                      ["iterations=3", "trajectory.stroke_um=60", "watchdog.saturation_share=null"])
    run = open_run(run_experiment(cfg, tmp_path / "clip.h5").path)
    assert len(run.iterations) == 4 and run.summary["clipped"].max() > 0
