"""The NI-DAQmx driver through NI's real nidaqmx package, on a double of the card (tests/nidaqmx_double.py).

Only nidaqmx's lowest layer (its interpreter) is replaced; Task, channels, timing, stream
readers and writers, constants and exceptions are the installed package's.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import yaml

import nidaqmx
import nidaqmx.utils
from nidaqmx._base_interpreter import BaseInterpreter

from conftest import CONFIGS, ROOT
from nidaqmx_double import CardDouble, NotModelled, modelled_methods
from ilcrun import open_run
from ilcrun.drivers import FeedbackLaw, Task, make_driver
from ilcrun.drivers.daqmx import NiDaqmx
from ilcrun.drivers.limits import limited
from ilcrun.drivers.profile import load_profile
from ilcrun.drivers.sim import SimulatedRig
from ilcrun.errors import DriverFault

DRIVERS = ROOT / "drivers"


def sim_profile(noise: float = 0.0) -> dict:
    prof, _ = load_profile("lee2008-12bit")
    prof["sensor"]["noise_v_rms"] = noise
    return prof


@pytest.fixture
def card(monkeypatch):
    """A card double behind nidaqmx, on Lee 2008's simulated physics without sensor noise."""
    c = CardDouble(sim_profile())
    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", lambda grpc_options=None, interpreter=None: c)
    return c


def write_rig(tmp_path, mode: str, name="lee-ni", **changes) -> str:
    """The Lee single-point NI profile, noise-free like the double's physics, in ``mode``."""
    text = (DRIVERS / "lee2008-12bit-daqmx-sp.yaml").read_text()
    raw = yaml.safe_load(text)
    raw.update(name=name, mode=mode, **changes)
    raw["sensor"]["noise_v_rms"] = 0.0
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return str(path)


def write_sim_rig(tmp_path) -> str:
    raw = yaml.safe_load((DRIVERS / "lee2008-12bit.yaml").read_text())
    raw["sensor"]["noise_v_rms"] = 0.0
    path = tmp_path / "lee-sim.yaml"
    path.write_text(yaml.safe_dump(raw))
    return str(path)


def write_config(tmp_path, rig: str, name: str, *, feedback_gain=-5.0, iterations=6) -> str:
    raw = yaml.safe_load((CONFIGS / "lee2008-scilc-bsn.yaml").read_text())
    raw.update(name=name, rig=rig, iterations=iterations)
    raw["trajectory"]["cycles"] = 2
    raw["controller"]["feedback_gain"] = feedback_gain
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return str(path)


# -- the double stays within nidaqmx's own interface ----------------------------------------------

def test_the_double_models_only_methods_nidaqmx_declares():
    for name in modelled_methods():
        assert name in BaseInterpreter.__abstractmethods__, name
        declared = inspect.signature(getattr(BaseInterpreter, name))
        assert list(inspect.signature(getattr(CardDouble, name)).parameters)[:len(declared.parameters)] == \
            list(declared.parameters), name


def test_a_call_the_double_does_not_model_fails(card):
    with nidaqmx.Task() as t, pytest.raises(NotModelled):
        t.ai_channels.add_ai_thrmcpl_chan("Dev1/ai0")


def test_the_driver_module_imports_without_opening_nidaqmx():
    import subprocess
    import sys

    code = ("import sys; import ilcrun.drivers.daqmx, ilcrun.drivers.profile as p; "
            "p.load_profile('feng2017-p561-pci6289-hw'); print('nidaqmx' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


# -- trials against the simulator ----------------------------------------------------------------

def _task(n=400):
    t = np.arange(n) / 1000.0
    r_um = 16.0 + 16.0 * np.sin(2 * np.pi * 10.0 * t)
    return Task(0, t, -0.025 * r_um, r_um, 1000.0)


@pytest.mark.parametrize("mode", ["single_point", "buffered"])
def test_a_trial_measures_what_the_simulator_measures(card, tmp_path, mode):
    prof, _ = load_profile(write_rig(tmp_path, mode))
    task = _task()
    u = np.clip(task.r_um / 30.0, -1.0, 5.0)
    fb = FeedbackLaw.proportional(-5.0) if mode == "single_point" else None
    with limited(make_driver(prof)) as rig:
        ni = rig.trial(u, task, feedback=fb)
    with limited(SimulatedRig(sim_profile())) as rig:
        sim = rig.trial(u, task, feedback=fb)
    lsb_ai = 2.0 / (2 ** 12 - 1)
    assert np.max(np.abs(ni.y - sim.y)) <= lsb_ai
    assert np.max(np.abs(ni.u - sim.u)) <= 10.0 / (2 ** 12 - 1)
    assert card.trials == 1 and card.ao_value == 0.0 and not card.tasks   # safe output, every task cleared


def test_buffered_mode_runs_ao_on_the_ai_sample_clock(card, tmp_path, monkeypatch):
    prof, _ = load_profile(write_rig(tmp_path, "buffered"))
    seen = {}
    orig = CardDouble.cfg_samp_clk_timing

    def spy(self, task, rate, source, active_edge, sample_mode, samps_per_chan):
        seen["ao" if self.tasks[task].ao else "ai"] = (rate, source, sample_mode, samps_per_chan)
        return orig(self, task, rate, source, active_edge, sample_mode, samps_per_chan)

    monkeypatch.setattr(CardDouble, "cfg_samp_clk_timing", spy)
    with limited(make_driver(prof)) as rig:
        rig.trial(np.zeros(300), _task(300))
    finite = nidaqmx.constants.AcquisitionType.FINITE.value
    assert seen["ai"] == (1000.0, "", finite, 300)
    assert seen["ao"] == (1000.0, "/Dev1/ai/SampleClock", finite, 300)


# -- ilcrun experiment end to end ----------------------------------------------------------------

@pytest.mark.parametrize("mode,gain", [("single_point", -5.0), ("buffered", 0.0)])
def test_an_experiment_runs_end_to_end_and_matches_the_simulator(card, cli, tmp_path, mode, gain):
    ni_cfg = write_config(tmp_path, write_rig(tmp_path, mode), "ni", feedback_gain=gain)
    sim_cfg = write_config(tmp_path, write_sim_rig(tmp_path), "sim", feedback_gain=gain)
    code, out, err = cli("experiment", ni_cfg, "--out", tmp_path / "ni.h5", "--quiet")
    assert code == 0, err
    code, _, err = cli("experiment", sim_cfg, "--out", tmp_path / "sim.h5", "--quiet")
    assert code == 0, err
    ni, sim = open_run(tmp_path / "ni.h5"), open_run(tmp_path / "sim.h5")
    assert ni.status == sim.status == "completed" and len(ni.iterations) == len(sim.iterations) == 7
    for i in range(7):
        assert np.max(np.abs(ni.iterations[i].y - sim.iterations[i].y)) <= 2.0 / (2 ** 12 - 1)
    assert ni.summary["rms_um"][-1] < 0.5 * ni.summary["rms_um"][0]
    assert card.trials == 7 and card.ao_value == 0.0
    code, out, err = cli("analyze", tmp_path / "ni.h5")
    assert code == 0, err
    assert "RMS" in out or "rms" in out


def test_feedback_on_a_buffered_profile_is_refused_naming_single_point(card, cli, tmp_path):
    cfg = write_config(tmp_path, write_rig(tmp_path, "buffered"), "refused", feedback_gain=-5.0)
    code, out, err = cli("experiment", cfg, "--out", tmp_path / "refused.h5")
    assert code == 2
    assert "single_point" in err and "amplifier" in err
    assert not (tmp_path / "refused.h5").exists() and card.trials == 0


def test_the_hardware_profiles_validate_without_opening_a_device(cli, tmp_path, monkeypatch):
    def no(*a, **k):
        raise AssertionError("a device was opened")

    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", no)
    raw = yaml.safe_load((CONFIGS / "feng2017-c1.yaml").read_text())
    cfg = {"name": "feng-hw", "rig": "feng2017-p561-pci6289-hw", "iterations": 5,
           "trajectory": {"kind": "triangle", "frequency_hz": 10.0, "stroke_um": 2.0, "offset_um": 50.0,
                          "cycles": 2},
           "controller": {"law": "p", "learning_gain": 0.3}}
    path = tmp_path / "feng-hw.yaml"
    path.write_text(yaml.safe_dump(cfg))
    code, out, err = cli("validate", path)
    assert code == 0, err + out
    code, out, err = cli("validate", write_config(tmp_path, "lee2008-12bit-daqmx-sp", "lee-sp"))
    assert code == 0, err + out


# -- ilcrun drivers --probe ----------------------------------------------------------------------

def test_probe_lists_the_cards_devices(card, cli):
    code, out, err = cli("drivers", "--probe")
    assert code == 0 and err == ""
    assert "nidaqmx: Dev1 PCI-6289 (serial 1A2B3C4D)" in out.splitlines()


def test_probe_without_the_ni_runtime_says_so_in_one_line(cli, monkeypatch):
    import nidaqmx.errors

    def missing(grpc_options=None, interpreter=None):
        raise nidaqmx.errors.DaqNotFoundError("Could not find an installation of NI-DAQmx.")

    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", missing)
    code, out, err = cli("drivers", "--probe")
    assert code == 0 and "Traceback" not in out + err
    assert [ln for ln in out.splitlines() if ln.startswith("nidaqmx:")] == \
        ["nidaqmx: the NI-DAQmx runtime is not installed on this machine (no DAQ devices)"]


def test_probe_without_the_nidaqmx_package_says_so_in_one_line(cli, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "nidaqmx", None)
    code, out, err = cli("drivers", "--probe")
    assert code == 0
    assert [ln for ln in out.splitlines() if ln.startswith("nidaqmx:")] == \
        ['nidaqmx: the nidaqmx package is not installed (pip install "ilcrun[nidaqmx]")']


def test_probe_asks_every_registered_driver_and_survives_a_broken_one(cli, monkeypatch):
    from ilcrun.drivers import probe_drivers

    def broken(cls):
        raise OSError("bus error")

    monkeypatch.setattr(NiDaqmx, "probe", classmethod(broken))
    lines = probe_drivers()
    assert "nidaqmx: probe failed: OSError: bus error" in lines
    assert not any(ln.startswith("sim") or ln.startswith("stepper") for ln in lines)   # no probe: not listed


def test_opening_without_the_runtime_is_one_line(cli, tmp_path, monkeypatch):
    import nidaqmx.errors

    def missing(grpc_options=None, interpreter=None):
        raise nidaqmx.errors.DaqNotFoundError("Could not find an installation of NI-DAQmx.")

    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", missing)
    code, out, err = cli("experiment", write_config(tmp_path, write_rig(tmp_path, "single_point"), "none"),
                         "--out", tmp_path / "none.h5")
    assert code == 1 and err.strip().endswith("the NI-DAQmx runtime is not installed on this machine")
    assert len(err.strip().splitlines()) == 1


def test_a_loop_slower_than_the_sample_clock_fails_with_the_lateness_code(tmp_path, monkeypatch):
    """The double in real time at 500 kS/s: the Python loop falls behind, DAQmx warns 209800, the
    trial fails (never passed over in silence) and the output is left safe."""
    sim = sim_profile()
    sim["fs_hz"] = 5e5
    c = CardDouble(sim, realtime=True)
    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", lambda grpc_options=None, interpreter=None: c)
    prof, _ = load_profile(write_rig(tmp_path, "single_point", fs_hz=5e5))
    task = _task(2000)
    with limited(make_driver(prof)) as rig, pytest.raises(DriverFault, match="DAQmx error 209800"):
        rig.trial(np.zeros(task.n), task, feedback=FeedbackLaw.proportional(-5.0))
    assert c.ao_value == 0.0 and not c.tasks


def test_the_extra_and_the_entry_point_are_declared():
    import tomllib

    from ilcrun.plugins import load

    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert any(r.startswith("nidaqmx") for r in meta["optional-dependencies"]["nidaqmx"])
    target = meta["entry-points"]["ilcrun.drivers"]["nidaqmx"]
    assert load(target) is NiDaqmx and NiDaqmx.name == "nidaqmx"


def test_every_nidaqmx_name_the_driver_uses_exists_in_the_installed_package():
    """Static: each ``nidaqmx.a.b.c`` chain in the driver's source resolves in the installed package
    (the runtime tests cover the methods called on its Task objects)."""
    import ast
    import importlib

    import ilcrun.drivers.daqmx as mod

    tree = ast.parse(inspect.getsource(mod))
    chains = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            parts, n = [], node
            while isinstance(n, ast.Attribute):
                parts.append(n.attr)
                n = n.value
            if isinstance(n, ast.Name) and n.id == "nidaqmx":
                chains.add(tuple(reversed(parts)))
    assert len(chains) >= 10
    for chain in sorted(chains):
        obj = importlib.import_module("nidaqmx")
        for i, part in enumerate(chain):
            if not hasattr(obj, part):
                obj = importlib.import_module("nidaqmx." + ".".join(chain[:i + 1]))
            else:
                obj = getattr(obj, part)


def test_the_output_ramps_to_the_safe_value_within_the_slew_limit(card, tmp_path):
    prof, _ = load_profile(write_rig(tmp_path, "buffered", limits={"command_v": [-1.0, 5.0],
                                                                   "slew_v_per_s": 1000.0}))
    task = _task(300)
    u = np.linspace(0.0, 3.0, 300)                             # 10 mV per sample: within 1 V per ms
    with limited(make_driver(prof)) as rig:
        before = len(card.ao_history)
        rig.trial(u, task)
        ramp = card.ao_history[before:]
    assert ramp[-1] == 0.0 and len(ramp) == 3                  # 3 V at 1 V per sample: three steps
    assert np.max(np.abs(np.diff([3.0, *ramp]))) <= 1.0 + 1e-12


def test_a_nonzero_safe_output_with_a_slew_limit_is_refused(tmp_path):
    from ilcrun.errors import ConfigError

    with pytest.raises(ConfigError, match="safe_output_v.*must be 0 V with a slew limit"):
        load_profile(write_rig(tmp_path, "buffered", safe_output_v=1.0,
                               limits={"command_v": [-1.0, 5.0], "slew_v_per_s": 1000.0}))


def test_a_trial_on_a_driver_never_opened_is_one_line(tmp_path):
    prof, _ = load_profile(write_rig(tmp_path, "buffered"))
    with pytest.raises(DriverFault, match="was not opened"):
        NiDaqmx(prof).trial(np.zeros(10), _task(10))
