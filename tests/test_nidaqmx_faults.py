"""Faults of an NI-DAQmx trial, injected in the card double below nidaqmx: each stops the run
with the documented exit code and a one-line message with the DAQmx status code, keeps every
committed iteration, leaves the output at the safe value, and ``--resume`` repeats the iteration."""

from __future__ import annotations

import numpy as np
import pytest

from ilcrun import open_run
from test_nidaqmx_driver import card, write_config, write_rig  # noqa: F401  (the fixture)

FAULTS = {   # kind -> (mode, what the message names, exit code)
    "timeout": ("buffered", "DAQmx error -200284", 1),
    "short": ("buffered", "DAQmx error -200284: the trial returned 150 of 200 samples", 1),
    "underflow": ("buffered", "DAQmx error -200621", 1),
    "late": ("single_point", "DAQmx error 209802", 1),
    "late_error": ("single_point", "DAQmx error -209800", 1),
    "error_mid_run": ("single_point", "DAQmx error -200284", 1),
}


def _run(cli, card, tmp_path, mode, faults, name="run"):
    cfg = write_config(tmp_path, write_rig(tmp_path, mode), name, feedback_gain=-5.0 if mode == "single_point"
                       else 0.0)
    card.faults = faults
    return cfg, cli("experiment", cfg, "--out", tmp_path / f"{name}.h5", "--quiet")


@pytest.mark.parametrize("kind", sorted(FAULTS))
def test_a_fault_fails_the_iteration_and_resume_repeats_it(card, cli, tmp_path, kind):
    mode, text, exit_code = FAULTS[kind]
    fault = {"kind": "timeout" if kind == "error_mid_run" else kind, "trial": 3, "sample": 150}
    cfg, (code, out, err) = _run(cli, card, tmp_path, mode, [fault])
    assert code == exit_code, err
    assert text in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    run = open_run(tmp_path / "run.h5")
    assert run.status == "failed" and len(run.iterations) == 3      # iterations 0-2 kept, 3 not recorded
    assert card.ao_value == 0.0 and not card.tasks                   # safe output, every task released
    card.faults = []
    code, out, err = cli("experiment", "--resume", tmp_path / "run.h5", "--quiet")
    assert code == 0, err
    resumed = open_run(tmp_path / "run.h5")
    _, (code, _, err) = _run(cli, card, tmp_path, mode, [], name="straight")
    straight = open_run(tmp_path / "straight.h5")
    assert resumed.status == straight.status == "completed" and len(resumed.iterations) == 7
    for i in range(7):
        assert np.array_equal(resumed.iterations[i].y, straight.iterations[i].y)
        assert np.array_equal(resumed.iterations[i].u, straight.iterations[i].u)


def test_a_missing_device_stops_before_the_first_iteration(card, cli, tmp_path):
    cfg, (code, out, err) = _run(cli, card, tmp_path, "buffered", [{"kind": "missing"}])
    assert code == 1 and "DAQmx error -200220" in err and "Dev1" in err
    assert len(err.strip().splitlines()) == 1 and card.trials == 0


@pytest.mark.parametrize("mode", ["single_point", "buffered"])
def test_ctrl_c_mid_trial_sets_the_safe_output_and_resume_continues(card, cli, tmp_path, mode):
    cfg, (code, out, err) = _run(cli, card, tmp_path, mode, [{"kind": "interrupt", "trial": 2, "sample": 100}])
    assert code == 1, err
    run = open_run(tmp_path / "run.h5")
    assert run.status == "aborted" and len(run.iterations) == 2
    assert card.ao_value == 0.0 and not card.tasks
    card.faults = []
    code, out, err = cli("experiment", "--resume", tmp_path / "run.h5", "--quiet")
    assert code == 0, err
    assert len(open_run(tmp_path / "run.h5").iterations) == 7


def test_a_first_ctrl_c_mid_trial_finishes_the_trial_and_stops_after_it(card, cli, tmp_path):
    cfg, (code, out, err) = _run(cli, card, tmp_path, "single_point", [{"kind": "sigint", "trial": 2, "sample": 100}])
    assert code == 1, err
    run = open_run(tmp_path / "run.h5")
    assert run.status == "aborted" and len(run.iterations) == 3       # the trial in progress is kept
    assert card.ao_value == 0.0 and not card.tasks
    card.faults = []
    code, out, err = cli("experiment", "--resume", tmp_path / "run.h5", "--quiet")
    assert code == 0 and len(open_run(tmp_path / "run.h5").iterations) == 7


def test_a_device_unplugged_mid_run_fails_the_iteration_and_resume_works_after_it_is_back(card, cli, tmp_path):
    cfg, (code, out, err) = _run(cli, card, tmp_path, "buffered", [{"kind": "missing", "trial": 3}])
    assert code == 1 and "DAQmx error -200220" in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    run = open_run(tmp_path / "run.h5")
    # unplugged once trial 2 has measured: its safe output cannot be written, so iteration 2
    # fails too (a trial counts only with the output made safe after it)
    assert run.status == "failed" and len(run.iterations) == 2 and not card.tasks
    card.faults = []
    code, out, err = cli("experiment", "--resume", tmp_path / "run.h5", "--quiet")
    assert code == 0 and len(open_run(tmp_path / "run.h5").iterations) == 7
