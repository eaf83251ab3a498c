"""Aarnoudse 2019 end to end through the runner: the stepper driver, drive schedules, alpha-domain laws.

Each ready config runs once per session; the assertions read the run files.
"""

import dataclasses

import numpy as np
import pytest
import yaml

from ilcrun import load_config, open_run, run_experiment
from ilcrun.drivers import available_drivers, make_driver
from ilcrun.drivers.profile import load_profile
from ilcrun.drivers.stepper import StepperParams
from ilcrun.drivers.stepper_rig import params_from_profile
from ilcrun.errors import ConfigError

from conftest import CONFIGS, ROOT


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("aarnoudse")
    out = {}
    for name in ("clamping-basis", "walking-basis", "walking-grid", "walking-within", "walking-high"):
        cfg = load_config(CONFIGS / f"aarnoudse2019-{name}.yaml")
        out[name] = open_run(run_experiment(cfg, d / f"{name}.h5").path)
    return out


def ratio(run, key):
    s = run.summary[key]
    return s[0] / s[-1]


def test_clamping_basis_ilc_reduces_rms_20x_in_15_iterations(runs):
    r = runs["clamping-basis"]
    s = r.summary
    assert r.status in ("completed", "converged") and len(s["iteration"]) == 16
    assert 0.16 < s["rms_um"][0] < 0.24          # Table 5.2 open loop: 2.0e-7 m
    assert ratio(r, "rms_um") >= 20.0, s["rms_um"]
    assert np.all(s["rank_ok"] == 1.0)


def test_walking_basis_ilc_1_to_9_hz(runs):
    r = runs["walking-basis"]
    s = r.summary
    assert len(s["iteration"]) == 16
    assert ratio(r, "rms_um") >= 4.0, s["rms_um"]
    assert ratio(r, "trend_rms_um") >= 6.0, s["trend_rms_um"]
    assert np.all(s["rank_min"] == 30.0)
    assert sorted(set(np.round(r.iterations[k].channels["drive_hz"][0]) for k in range(12))) == [1, 3, 4, 5, 7, 9]


def test_nominal_grid_within_2x_of_basis_functions(runs):
    b, g = runs["walking-basis"].summary, runs["walking-grid"].summary
    assert len(g["iteration"]) == 16
    assert g["rms_um"][-1] <= 2.0 * b["rms_um"][-1]
    assert g["trend_rms_um"][-1] <= 2.0 * b["trend_rms_um"][-1]
    assert ratio(runs["walking-grid"], "trend_rms_um") >= 6.0


def test_drive_frequency_changing_within_iteration_converges(runs):
    r = runs["walking-within"]
    s = r.summary
    assert len(s["iteration"]) == 10
    assert np.all(s["rank_ok"] == 1.0) and np.all(s["rank_min"] == 30.0)   # every iteration
    assert ratio(r, "rms_um") >= 8.0, s["rms_um"]
    assert ratio(r, "trend_rms_um") >= 8.0
    f = r.iterations[3].channels["drive_hz"]
    assert set(np.unique(f)) == {1.0, 3.0, 7.0, 6.0}                        # Table 5.1, second row


def test_walking_at_20_to_50_hz_converges(runs):
    r = runs["walking-high"]
    s = r.summary
    assert ratio(r, "rms_um") >= 10.0, s["rms_um"]
    it = r.iterations[3]
    assert it.channels["drive_hz"][0] == 50.0
    a = it.channels["alpha"]
    per_step = np.bincount(np.floor(a / (2 * np.pi)).astype(int))
    assert per_step.size == 25 and 199 <= per_step.min() and per_step.max() <= 201   # ~200 samples per step


def test_run_file_holds_channels_units_and_extra_metrics(runs, cli):
    r = runs["walking-basis"]
    it = r.iterations[2]
    assert set(it.channels) == {"clamp1", "shear1", "clamp2", "shear2", "alpha", "drive_hz"}
    assert it.channels["shear1"].shape == it.y.shape
    assert it.metrics["trend_rms_um"] == pytest.approx(r.summary["trend_rms_um"][2])
    assert r.attrs["sensor_units"] == "counts" and r.attrs["stroke_um"] == pytest.approx(0.6 * np.pi)
    import h5py
    with h5py.File(r.path) as f:
        assert f["iterations/00002/e"].attrs["units"] == "counts"
    code, out, _ = cli("inspect", r.path)
    assert code == 0
    assert "trend_rms_um" in out and "rank_min" in out and "shear1" in out and "alpha" in out


def test_more_basis_functions_than_samples_is_refused_before_the_run(cli, tmp_path):
    out = tmp_path / "refused.h5"
    code, stdout, err = cli("experiment", CONFIGS / "aarnoudse2019-walking-high.yaml", "--out", out,
                            "--set", "drive.frequencies_hz=[30, 500]")
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "30 basis functions" in err and "only 20 samples" in err and "500 Hz" in err
    assert not out.exists()
    # located at the key (else its section) in the config, as a validation error would be
    lines = (CONFIGS / "aarnoudse2019-walking-high.yaml").read_text().splitlines()
    at = next(i for i, t in enumerate(lines, 1) if t.strip().startswith("n_functions:"))
    assert f"aarnoudse2019-walking-high.yaml:{at}: controller.n_functions = 30" in err
    code, _, err = cli("experiment", CONFIGS / "aarnoudse2019-walking-high.yaml", "--out", out,
                       "--set", "controller.n_functions=400")
    assert code == 2 and err.startswith("ilcrun: error: --set controller.n_functions=400: controller (400 ")
    assert "Gram matrix" in err and len(err.strip().splitlines()) == 1 and not out.exists()
    code, _, err = cli("experiment", CONFIGS / "aarnoudse2019-walking-high.yaml", "--out", out,
                       "--set", "controller.basis=fourier", "--set", "controller.n_functions=31",
                       "--set", "drive.frequencies_hz=[400]")
    assert code == 2 and "31 basis functions" in err and "only 25 samples" in err and not out.exists()


def test_stepper_profile_is_validated_by_its_driver(tmp_path):
    assert "stepper" in available_drivers()
    prof, _ = load_profile("piezo-stepper")
    got, nominal = params_from_profile(prof), StepperParams()
    for f in dataclasses.fields(nominal):
        assert np.allclose(getattr(got, f.name), getattr(nominal, f.name), rtol=1e-12, atol=0), f.name
    info = make_driver(prof).info
    assert info.sensor_gain_per_um == pytest.approx(1000.0) and info.noise_floor == pytest.approx(np.hypot(1, 12 ** -0.5))
    assert not info.can_feedback and info.simulated and info.sensor_units == "counts"
    raw = yaml.safe_load((ROOT / "drivers" / "piezo-stepper.yaml").read_text())
    raw["actuator"]["step_nm"] = 2100.0
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="unknown key 'step_nm'.*step_um"):
        load_profile(str(p))
    raw["actuator"].pop("step_nm")
    raw["limits_v"]["shear"] = [100.0, -100.0]
    p.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="limits_v.shear.*high must exceed low"):
        load_profile(str(p))
    raw["limits_v"]["shear"] = [-100.0, 100.0]
    raw["actuator"]["sitoff_v"] = [200.0, raw["actuator"]["sitoff_v"][1]]     # beyond the clamp waveform
    p.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=r"actuator.sitoff_v: clamp 1 never holds the mover: its standard waveform "
                                          r"\(-150 to 150 V\) does not reach sitoff 200 V"):
        load_profile(str(p))
    raw["driver"] = "nosuch"
    p.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="unknown driver 'nosuch'"):
        load_profile(str(p))


def test_a_sample_rate_too_low_for_whole_steps_is_refused_before_the_run(tmp_path, cli):
    raw = yaml.safe_load((ROOT / "drivers" / "piezo-stepper.yaml").read_text())
    raw["fs_hz"] = 0.5
    (tmp_path / "slow.yaml").write_text(yaml.safe_dump(raw))
    cfg = yaml.safe_load((CONFIGS / "aarnoudse2019-walking-basis.yaml").read_text())
    cfg["rig"] = str(tmp_path / "slow.yaml")
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    code, _, err = cli("experiment", tmp_path / "c.yaml", "--out", tmp_path / "r.h5")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "drive.frequencies_hz: a drive frequency of 1 Hz is above half the sample rate (0.25 Hz)" in err
    assert "c.yaml:" in err
    assert not (tmp_path / "r.h5").exists()


def test_voltage_limits_clip_and_count_at_the_driver(tmp_path):
    raw = yaml.safe_load((ROOT / "drivers" / "piezo-stepper.yaml").read_text())
    raw["limits_v"]["shear"] = [-100.0, 100.0]
    (tmp_path / "rig.yaml").write_text(yaml.safe_dump(raw))
    cfg = load_config(CONFIGS / "aarnoudse2019-walking-basis.yaml",
                      [f"rig={tmp_path / 'rig.yaml'}", "iterations=0", "drive.duration_s=0.5",
                       "watchdog.saturation_share=null"])
    r = open_run(run_experiment(cfg, tmp_path / "clip.h5").path)
    ch = r.iterations[0].channels
    assert r.summary["clipped"][0] > 0
    assert ch["shear1"].max() <= 100.0 and ch["shear2"].min() >= -100.0
    assert r.summary["clipped"][0] == np.sum((np.abs(ch["shear1"]) >= 100.0) | (np.abs(ch["shear2"]) >= 100.0))


def test_negative_constant_drive_and_schedule_errors(tmp_path):
    raw = yaml.safe_load((CONFIGS / "aarnoudse2019-walking-basis.yaml").read_text())
    raw["drive"] = {"mode": "constant", "experiment": "walking", "frequency_hz": -5.0, "duration_s": 0.6}
    raw["iterations"] = 1
    (tmp_path / "neg.yaml").write_text(yaml.safe_dump(raw))
    cfg = load_config(tmp_path / "neg.yaml")
    r = open_run(run_experiment(cfg, tmp_path / "neg.h5").path)
    a = r.iterations[0].channels["alpha"]
    assert np.all(np.diff(a) < 0) and r.iterations[0].r_um[-1] < 0      # y_d = c_r alpha walks backwards
    assert r.summary["rms_um"][1] < r.summary["rms_um"][0]
    with pytest.raises(ConfigError, match="exactly one of 'trajectory'"):
        load_config(CONFIGS / "aarnoudse2019-walking-basis.yaml",
                    ["trajectory.kind=sine", "trajectory.frequency_hz=1", "trajectory.stroke_um=1"])
    with pytest.raises(ConfigError, match="exactly one of 'frequencies_hz' and 'sequence'"):
        load_config(CONFIGS / "aarnoudse2019-walking-basis.yaml", ["drive.frequencies_hz=[1, 2]"])
    with pytest.raises(ConfigError, match="one sign"):
        load_config(CONFIGS / "aarnoudse2019-walking-within.yaml",
                    ["drive.sequence=null", "drive.profiles=[{t_change_s: [0, 1], frequencies_hz: [2, -2]}]"])


def test_stepper_run_resumes_exactly(tmp_path):
    import os

    import h5py

    from ilcrun.experiment import resume_experiment

    cfg = load_config(CONFIGS / "aarnoudse2019-walking-basis.yaml", ["iterations=3", "drive.duration_s=0.5"])
    full = open_run(run_experiment(cfg, tmp_path / "full.h5").path).summary
    part = run_experiment(cfg, tmp_path / "part.h5").path
    os.remove(tmp_path / "part.h5.d" / "00003.h5")
    os.remove(tmp_path / "part.h5.d" / "00002.h5")
    with h5py.File(part, "a") as f:
        f.attrs["status"] = "aborted"
    resume_experiment(part)
    res = open_run(part).summary
    assert np.array_equal(full["rms_um"], res["rms_um"]) and np.array_equal(full["trend_rms_um"], res["trend_rms_um"])


def test_validate_refuses_too_many_basis_functions_too(cli):
    code, _, err = cli("validate", CONFIGS / "aarnoudse2019-walking-high.yaml", "--set", "drive.frequencies_hz=[500]")
    assert code == 2 and "only 20 samples" in err and len(err.strip().splitlines()) == 1
    code, out, _ = cli("validate", CONFIGS / "aarnoudse2019-walking-high.yaml")
    assert code == 0 and "valid" in out


def test_drive_schedule_splits_each_profile_into_steps_once():
    from ilcrun.controllers.waveform_enhancement import step_windows, trend_line_deviation, window_error
    from ilcrun.drivers import driver_info
    from ilcrun.tasks import DriveTasks

    cfg = load_config(CONFIGS / "aarnoudse2019-walking-within.yaml")
    sched = DriveTasks(cfg, driver_info(load_profile("piezo-stepper")[0]))
    t0, t1 = sched.task(0), sched.task(1)
    assert t0.extras["windows"] is t1.extras["windows"]
    alpha = t0.extras["alpha"]
    ref = step_windows(alpha)
    got = t0.extras["windows"]
    assert len(got) == len(ref)
    for (sl, rel, s0), (sl_r, rel_r, s0_r) in zip(got, ref):
        assert sl == sl_r and s0 == s0_r and np.array_equal(rel, rel_r)
    y = np.random.default_rng(1).normal(size=alpha.size).cumsum()
    for fn in (window_error, trend_line_deviation):
        for (a1, v1), (a2, v2) in zip(fn(y, alpha, got), fn(y, alpha)):
            assert np.array_equal(a1, a2) and np.array_equal(v1, v2)
    bare = dataclasses.replace(t0, extras={k: v for k, v in t0.extras.items() if k != "windows"})
    assert np.array_equal(sched.error(t0, y), sched.error(bare, y))
