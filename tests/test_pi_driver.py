"""The ``pi`` driver through the installed pipython, with only its GCS-library gateway replaced
by a double backed by the simulated rig's physics (tests/pi_double.py)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pipython")

from pi_double import SimController, install  # noqa: E402

from ilcrun.drivers.profile import load_profile  # noqa: E402

SIM_RIG = "feng2017-p561-pci6289"

#: a PI controller whose output stage and sensor read-out have the simulated rig's converters:
#: output in the chain's DAC volts (16 bits over 10 V), measurement in sensor volts (0.1 V/um)
PI_RIG = """\
name: pi-test
driver: pi
fs_hz: 2500.0
controller: E-727
connection: {{interface: usb, serial: "0123456789"}}
servo_cycle_s: 0.00005
servo: {servo}
timeout_s: {timeout}
sensor: {{units: V, gain_v_per_um: 0.1, offset_v: 0.0, noise_v_rms: {noise}}}
stroke_um: [-50.0, 50.0]
limits: {{command_v: [-5.0, 5.0], quantum_v: {lsb}}}
model:
  plant:
    b: [0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417]
    a: [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]
  feedback: null
"""

EXPERIMENT = """\
name: {name}
seed: 2017
rig: {rig}
trajectory: {{kind: triangle, frequency_hz: 20.0, stroke_um: 2.0, offset_um: 0.0, cycles: 4}}
iterations: {iterations}
controller:
  law: projection_ilc
  rig_feedback: false
  fir_order: 10
  lstsq_rcond: 0.001
  q_cutoff_hz: 120.0
convergence: {{noise_floor_factor: null, rms_pct_below: null}}
"""


def sim_profile():
    return load_profile(SIM_RIG)[0]


def write_rig(tmp_path, *, servo=False, timeout=2.0):
    from ilcrun.drivers import driver_info

    info = driver_info(sim_profile())
    path = tmp_path / "pi-test.yaml"
    path.write_text(PI_RIG.format(servo=str(servo).lower(), timeout=timeout, noise=info.noise_floor,
                                  lsb=info.command_quantum_v))
    return path


def write_experiment(tmp_path, rig, name="pi-c3", iterations=5):
    path = tmp_path / f"{name}.yaml"
    path.write_text(EXPERIMENT.format(name=name, rig=rig, iterations=iterations))
    return path


@pytest.fixture
def controller(monkeypatch):
    return install(monkeypatch, SimController(sim_profile(), seed=2017))


def test_a_trial_goes_through_the_wave_generator_and_the_data_recorder(controller, tmp_path):
    from ilcrun.drivers import Task, make_driver
    from ilcrun.drivers.limits import limited
    from ilcrun.drivers.profile import load_profile as load

    prof, _ = load(str(write_rig(tmp_path)))
    n = 500
    u = 0.2 * np.sin(2 * np.pi * 10 * np.arange(n) / 2500.0)
    task = Task(0, np.arange(n) / 2500.0, np.zeros(n), np.zeros(n), 2500.0)
    with limited(make_driver(prof)) as rig:
        tr = rig.trial(u, task)
    assert tr.u.shape == tr.y.shape == (n,)
    assert np.max(np.abs(tr.u - u)) <= prof["limits"]["quantum_v"]     # the controller's output, quantized
    cmds = [c.split()[0] for c in controller.log]
    for c in ("SVO", "WTR", "RTR", "DRC", "WAV", "WSL", "WGC", "WGO", "DRL?", "DRR?"):
        assert c in cmds, c
    assert controller.wtr[1] == (8, 0) and controller.rtr == 8        # 20 kHz servo / 2.5 kHz
    assert controller.svo is False and controller.output == 0.0       # safe output after the trial
    assert "WAV 1 & PNT 101 100" in " ".join(controller.log)          # written in bunches


def test_an_experiment_through_the_pi_driver_matches_the_simulated_driver(controller, tmp_path, cli):
    import h5py

    from ilcrun import load_config, run_experiment

    rig = write_rig(tmp_path)
    pi_cfg = write_experiment(tmp_path, rig.name, "pi-c3")
    code, out, err = cli("experiment", str(pi_cfg), "--out", str(tmp_path / "pi.h5"), "-q", "--json")
    assert code == 0, err
    sim = run_experiment(load_config(str(write_experiment(tmp_path, SIM_RIG, "sim-c3"))), tmp_path / "sim.h5")
    import json

    pi_rms = json.loads(out)["rms_pct"]
    assert len(pi_rms) == len(sim.rms_pct) == 6
    # the same chain and noise: equal within the converters' resolution (16-bit ADC: 3 nm of 2 um)
    lsb_pct = 100 * (20 / 65535) / 0.1 / 2.0
    assert np.max(np.abs(np.array(pi_rms) - sim.rms_pct)) < lsb_pct
    assert pi_rms[-1] < 0.5 * pi_rms[0]                                # it learns
    code, out, err = cli("analyze", str(tmp_path / "pi.h5"))
    assert code == 0, err and "RMS" in out
    with h5py.File(tmp_path / "pi.h5") as f:
        assert f.attrs["status"] in ("completed", "converged")


def test_a_servo_on_trial_tracks_the_target_wave(controller, tmp_path):
    from ilcrun.drivers import Task, make_driver
    from ilcrun.drivers.limits import limited
    from ilcrun.drivers.profile import load_profile as load

    prof, _ = load(str(write_rig(tmp_path, servo=True)))
    n = 2500
    target = 1.0 * np.sin(2 * np.pi * 2 * np.arange(n) / 2500.0)    # um
    task = Task(0, np.arange(n) / 2500.0, np.zeros(n), np.zeros(n), 2500.0)
    with limited(make_driver(prof)) as rig:
        tr = rig.trial(target, task)
    assert controller.svo is True
    assert np.allclose(tr.u, target)                                   # option 1: the commanded position
    x = tr.y / 0.1
    assert np.sqrt(np.mean((x[n // 2:] - target[n // 2:]) ** 2)) < 0.2  # the servo follows the target


def test_the_driver_uses_only_what_pipython_has(controller, tmp_path, monkeypatch):
    """A GCS method pipython lacks fails the trial (the device is the real GCSDevice)."""
    import pipython

    from ilcrun.drivers import Task, make_driver

    prof, _ = load_profile(str(write_rig(tmp_path)))
    drv = make_driver(prof)
    with drv:
        assert isinstance(drv.dev, pipython.GCSDevice)
        with pytest.raises(AttributeError):
            drv.dev.NoSuchGCSCommand
        n = 10
        drv.trial(np.zeros(n), Task(0, np.arange(n) / 2500.0, np.zeros(n), np.zeros(n), 2500.0))
    assert controller.log and controller.unknown == []      # every command sent is one the firmware knows


# -- faults: each ends with a documented exit code and one line, keeps every committed
# iteration, and --resume finishes the run ----------------------------------------------------

def _run_fault(cli, tmp_path, iterations=4):
    rig = write_rig(tmp_path, timeout=0.3)
    cfg = write_experiment(tmp_path, rig.name, "pi-fault", iterations)
    out = tmp_path / "fault.h5"
    return out, cli("experiment", str(cfg), "--out", str(out), "-q")


def _resumes(cli, out, done_before, iterations=4):
    from ilcrun import open_run

    before = open_run(out)
    kept = {i: np.array(before.iterations[i].y) for i in done_before}
    code, stdout, err = cli("experiment", "--resume", str(out), "-q")
    assert code == 0, err
    after = open_run(out)
    assert after.status in ("completed", "converged")
    assert len(after.iterations) == iterations + 1
    for i, y in kept.items():                     # nothing committed was lost or changed
        assert np.array_equal(np.array(after.iterations[i].y), y)


@pytest.mark.parametrize("fault, attr, words", [
    ("timeout", "hang_at", "trial timed out after"),
    ("too few samples", "short_at", "GCS error -1088"),
    ("GCS error mid-run", "error_at", "GCS error 505"),
])
def test_a_fault_mid_run_fails_the_iteration_and_resume_repeats_it(controller, tmp_path, cli, fault, attr, words):
    from ilcrun import open_run

    setattr(controller, attr, 2)
    out, (code, stdout, err) = _run_fault(cli, tmp_path)
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1, err
    assert lines[0].startswith("ilcrun: error: ") and words in lines[0] and "PI controller at USB" in lines[0]
    assert "Traceback" not in err
    import logging

    assert logging.getLogger("PIlogger").getEffectiveLevel() >= logging.CRITICAL   # no second line from pipython
    run = open_run(out)
    assert run.status == "failed" and [it.index for it in run.iterations] == [0, 1]
    assert controller.running is False and controller.output == 0.0    # made safe
    setattr(controller, attr, None)
    _resumes(cli, out, [0, 1])


def test_a_missing_controller_is_one_line_exit_3_and_resume_runs_once_it_is_there(controller, tmp_path, cli,
                                                                                   monkeypatch):
    from pi_double import CONTROLLERS

    monkeypatch.delitem(CONTROLLERS, ("usb", "0123456789"))
    out, (code, stdout, err) = _run_fault(cli, tmp_path)
    assert code == 3, err
    assert err.strip().splitlines() == [err.strip()] and "no PI controller at USB 0123456789: GCS error" in err
    monkeypatch.setitem(CONTROLLERS, ("usb", "0123456789"), controller)
    _resumes(cli, out, [])


@pytest.mark.parametrize("presses, status_after", [(1, "aborted"), (2, "aborted")])
def test_ctrl_c_mid_trial(controller, tmp_path, cli, presses, status_after):
    from ilcrun import open_run

    controller.interrupt_at, controller.interrupts = 2, presses
    out, (code, stdout, err) = _run_fault(cli, tmp_path)
    assert code == 1, err
    run = open_run(out)
    assert run.status == status_after
    # one press: the trial in flight finishes and is kept; two: it is dropped
    assert [it.index for it in run.iterations] == ([0, 1, 2] if presses == 1 else [0, 1])
    assert controller.running is False and controller.output == 0.0
    controller.interrupt_at = None
    _resumes(cli, out, [it.index for it in run.iterations])


def test_the_e727_example_rig_runs_projection_ilc_against_the_double(monkeypatch, tmp_path, cli):
    from conftest import ROOT
    from pi_double import e727_rig

    install(monkeypatch, SimController(e727_rig(sim_profile()), seed=2017))
    cfg = ROOT / "tests" / "pi-e727-projection.yaml"
    code, out, err = cli("validate", str(cfg))
    assert code == 0 and "valid (projection_ilc on feng2017-p561-e727" in out, err
    code, out, err = cli("experiment", str(cfg), "--out", str(tmp_path / "e727.h5"), "-q", "--json")
    assert code == 0, err
    import json

    rms = json.loads(out)["rms_pct"]
    assert len(rms) == 11 and rms[-1] < 0.2 * rms[0]
    code, out, err = cli("analyze", str(tmp_path / "e727.h5"))
    assert code == 0, err


def test_probe_lists_the_controllers_on_usb(controller):
    from ilcrun.drivers.pi_gcs import PIController

    assert PIController.probe() == ["pi: PI E-727 SN 0123456789"]


def test_probe_says_in_one_line_what_is_missing(monkeypatch):
    import builtins

    from ilcrun.drivers.pi_gcs import PIController

    lines = PIController.probe()            # the real GCS library is not installed here
    assert len(lines) == 1 and lines[0].startswith("pi: ")
    assert "GCS library is missing" in lines[0] or "no PI controller" in lines[0]
    real = builtins.__import__

    def no_pipython(name, *a, **k):
        if name == "pipython" or name.startswith("pipython."):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pipython)
    assert PIController.probe() == ['pi: pipython is not installed (pip install "ilcrun[pi]")']


def test_checking_a_pi_config_imports_no_pipython():
    import subprocess
    import sys

    from conftest import ROOT

    code = ("import sys; from ilcrun import load_config; from ilcrun.runner import check_experiment; "
            "check_experiment(load_config('tests/pi-e727-projection.yaml')); "
            "assert 'pipython' not in sys.modules, 'pipython imported'")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin"},
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_the_hardware_howto_runs_against_the_double(monkeypatch, tmp_path, cli):
    """docs/howto/hardware.md, PI section: its files are saved, its `$ ilcrun` commands run (the
    probe aside: tested above) and end with exit 0, printing the lines shown (decimals within 10 %)."""
    import re

    from conftest import ROOT
    from pi_double import e727_rig
    from test_howto import _same

    install(monkeypatch, SimController(e727_rig(sim_profile()), seed=2017))
    text = (ROOT / "docs" / "howto" / "hardware.md").read_text()
    section = text[text.index("## PI digital controllers"):]
    section = section[:section.find("\n## ", 1) if "\n## " in section[1:] else None]
    monkeypatch.chdir(tmp_path)
    ran = 0
    for lang, name, body in re.findall(r"^```(\w+)(?: (\S+))?\n(.*?)^```$", section, flags=re.S | re.M):
        if name:
            (tmp_path / name).write_text(body)
            continue
        if not body.startswith("$ ilcrun"):
            continue
        command, *shown = body.rstrip("\n").split("\n")
        code, out, err = cli(*command.split()[2:])
        assert code == 0, (command, err)
        for line in shown:
            assert any(_same(line, got) for got in out.splitlines()), (command, line, out)
        ran += 1
    assert ran == 4


@pytest.mark.parametrize("connection, key", [
    ('{interface: tcpip, host: 192.168.0.20}', ("tcpip", "192.168.0.20", 50000)),
    ('{interface: rs232, port: /dev/ttyUSB0, baud: 115200}', ("rs232", "/dev/ttyUSB0")),
])
def test_tcpip_and_rs232_connections_come_from_the_profile(monkeypatch, tmp_path, connection, key):
    from ilcrun.drivers import make_driver

    ctrl = install(monkeypatch, SimController(sim_profile()), key=key)
    path = write_rig(tmp_path)
    path.write_text(path.read_text().replace('{interface: usb, serial: "0123456789"}', connection))
    prof, _ = load_profile(str(path))
    drv = make_driver(prof)
    with drv:
        assert drv.dev.connected and "1" in drv.dev.axes
    assert drv.dev is None and ctrl.output == 0.0 and not ctrl.running


def test_a_profile_whose_rate_does_not_divide_the_servo_rate_is_refused(tmp_path):
    from ilcrun.errors import ConfigError

    path = write_rig(tmp_path)
    path.write_text(path.read_text().replace("fs_hz: 2500.0", "fs_hz: 3000.0"))
    with pytest.raises(ConfigError, match="fs_hz: must divide the servo rate 20000 Hz"):
        load_profile(str(path))


def test_with_the_servo_on_projection_ilc_learns_the_target(controller, tmp_path, cli):
    """The controller's servo is Feng's C_fb (eq. 29) on the simulated axis; the law learns the
    target wave through the modelled closed servo loop T = C P / (1 + C P) (eq. 28, 29)."""
    import json

    m = sim_profile()["model"]
    bp, ap = np.array(m["plant"]["b"]), np.array(m["plant"]["a"])
    bc, ac = np.array(m["feedback"]["b"]), np.array(m["feedback"]["a"])
    bt, at = np.convolve(bc, bp), np.convolve(ac, ap)
    at[:bt.size] += bt
    rig = tmp_path / "pi-servo.yaml"
    rig.write_text(PI_RIG.format(servo="true", timeout=2.0, noise=0.0022, lsb=0.0)
                   .replace("units: V, gain_v_per_um: 0.1", "units: um, gain_v_per_um: 1.0").replace("[-5.0, 5.0]", "[-50.0, 50.0]")
                   .replace("b: [0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417]", f"b: {bt.tolist()}")
                   .replace("a: [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]", f"a: {at.tolist()}"))
    cfg = write_experiment(tmp_path, rig.name, "pi-servo-run", 6)
    code, out, err = cli("experiment", str(cfg), "--out", str(tmp_path / "servo.h5"), "-q", "--json")
    assert code == 0, err
    rms = json.loads(out)["rms_pct"]
    assert controller.svo is True and rms[-1] < rms[0] / 3


def test_a_gcs_command_the_controller_does_not_know_fails_the_trial_with_its_error_number(controller, tmp_path,
                                                                                         monkeypatch):
    from ilcrun.drivers import Task, make_driver
    from ilcrun.errors import DriverFault

    prof, _ = load_profile(str(write_rig(tmp_path)))
    monkeypatch.setattr(SimController, "_WSL", None)        # a firmware without WSL
    n = 10
    with make_driver(prof) as drv, pytest.raises(DriverFault, match=r"GCS error 2 \("):
        drv.trial(np.zeros(n), Task(0, np.arange(n) / 2500.0, np.zeros(n), np.zeros(n), 2500.0))
    assert controller.unknown == ["WSL 1 1"] and not controller.running
