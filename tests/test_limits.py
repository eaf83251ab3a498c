"""Rig limits at the driver boundary, for every driver (a toy third-party one included)."""

import numpy as np
import pytest

import ilcrun.drivers as drivers_mod
from ilcrun import load_config, open_run, run_experiment
from ilcrun.drivers import Driver, FeedbackLaw, Trial, make_driver
from ilcrun.drivers.profile import load_profile, profile_from_text
from ilcrun.errors import DriverFault

from conftest import CONFIGS, run_trial


class ToyDaq(Driver):
    """A third-party driver: a static plant, open loop; it defines ``trial`` only."""

    name = "toy"

    def __init__(self, profile):
        super().__init__(profile)
        self.sent = []

    def trial(self, command, task, *, feedback=None, channels=None):
        u = np.array(command, dtype=float)
        self.sent.append(u.copy())
        return Trial(u=u, y=-0.25 * u)          # a static plant, sensor volts


class RogueDaq(Driver):
    """Claims to close a loop and ignores the limits."""

    name = "rogue"
    can_feedback = True

    def trial(self, command, task, *, feedback=None, channels=None):
        return Trial(u=command + 100.0, y=np.zeros_like(command))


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
    d = make_driver(_profile())
    assert type(d).__name__ == "ToyDaq"
    lo, hi = d.info.command_range_v
    u = np.linspace(-3, 8, 400)
    tr = run_trial(d, u)
    sent = d.sent[-1]
    assert sent.min() >= lo and sent.max() <= hi
    assert tr.clipped == np.count_nonzero((u < lo) | (u > hi)) > 0


def test_slew_limit_and_non_finite_samples(toy_registered):
    d = make_driver(_profile(slew=100.0))           # 0.1 V per sample at 1 kS/s
    lo, hi = d.info.command_range_v
    step = d.info.slew_step_v
    assert step == pytest.approx(0.1)
    u = np.concatenate([np.zeros(10), np.full(40, 4.0), [np.nan, np.inf], np.zeros(30)])
    tr = run_trial(d, u)
    sent = d.sent[-1]
    assert np.all(np.isfinite(sent))
    assert np.max(np.abs(np.diff(sent, prepend=0.0))) <= step + 1e-12
    assert sent.min() >= lo and sent.max() <= hi
    assert tr.clipped == np.count_nonzero(sent != u)


def test_driver_reporting_out_of_range_command_is_stopped(toy_registered):
    d = make_driver(_profile("rogue"))
    with pytest.raises(DriverFault, match="outside the rig's limits"):
        run_trial(d, np.zeros(50))


def test_simulator_slew_limit_in_closed_loop():
    prof = _profile("sim", slew=50.0)
    d = make_driver(prof)
    step = d.info.slew_step_v
    r = np.full(300, -0.5)
    tr = run_trial(d, np.zeros(300), r, feedback=FeedbackLaw.proportional(-50.0))
    assert np.max(np.abs(np.diff(tr.u, prepend=0.0))) <= step + d.info.command_quantum_v + 1e-12
    assert tr.clipped > 0


def test_runner_with_toy_driver_and_abort_on_clip(tmp_path, toy_registered):
    rig = tmp_path / "toy.yaml"
    _, text = load_profile("lee2008-12bit")
    rig.write_text(text.replace("driver: sim", "driver: toy"))
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml",       # K = 0: no feedback in the trial
                      [f"rig={rig}", "iterations=20", "controller.feedback_gain=0", "trajectory.stroke_um=60", "watchdog.saturation_share=null",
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
                      ["iterations=3", "trajectory.offset_um=-8", "trajectory.stroke_um=48",   # the whole stroke
                       "watchdog.saturation_share=null"])
    run = open_run(run_experiment(cfg, tmp_path / "clip.h5").path)
    assert len(run.iterations) == 4 and run.summary["clipped"].max() > 0


def test_feedback_on_a_driver_that_cannot_close_it_is_refused_before_the_run(tmp_path, toy_registered, cli):
    """SCILC with K != 0 on an open-loop driver: exit 2, one line naming controller.feedback_gain, no run file."""
    rig = tmp_path / "toy.yaml"
    _, text = load_profile("lee2008-12bit")
    rig.write_text(text.replace("driver: sim", "driver: toy"))
    out = tmp_path / "refused.h5"
    for args in (["validate", "lee2008-scilc-bsn", "--set", f"rig={rig}"],
                 ["experiment", "lee2008-scilc-bsn", "--set", f"rig={rig}", "-o", str(out)]):
        code, stdout, stderr = cli(*args)
        assert code == 2, (args, stdout, stderr)
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and "controller.feedback_gain" in lines[0] and "cannot" in lines[0]
        assert "lee2008-scilc-bsn.yaml:" in lines[0]               # file:line of the key
    assert not out.exists()
    # the rig's own fixed feedback (Feng 2017's C_fb) on such a driver: refused at the profile's 'feedback' key
    _, text = load_profile("feng2017-p561-pci6289")
    rig.write_text(text.replace("driver: sim", "driver: toy"))
    code, _, stderr = cli("validate", "feng2017-c1", "--set", f"rig={rig}")
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert "toy.yaml:" in stderr and "feedback" in stderr and "cannot" in stderr
    code, _, _ = cli("validate", "feng2017-c1", "--set", f"rig={rig}", "--set", "controller.rig_feedback=false")
    assert code == 0
