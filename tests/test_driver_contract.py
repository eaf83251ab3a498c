"""The driver contract (ilcrun.drivers.base), checked for every driver the package ships.

Each case is a ready config; its rig's driver is built the way the runner builds it
(:func:`ilcrun.drivers.make_driver`), its first task from the config
(:func:`ilcrun.runner.prepare`). A third-party driver passes the same checks: the
driver of docs/howto/new-driver.md does (tests/test_howto.py).
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from conftest import CONFIGS, ROOT
from ilcrun import load_config
from ilcrun.drivers import DriverInfo, DriverProtocol, FeedbackLaw, Trial, driver_class, make_driver
from ilcrun.drivers.limits import limited
from ilcrun.drivers.profile import load_profile
from ilcrun.errors import DriverFault
from ilcrun.runner import check_experiment, prepare

CASES = {
    "sim-lee2008": "lee2008-scilc-bsn.yaml",           # closes the law's feedback in the trial
    "sim-feng2017": "feng2017-c1.yaml",                # closes the rig's fixed feedback
    "stepper": "aarnoudse2019-walking-grid.yaml",       # open loop, four channels
    # NI-DAQmx through the real nidaqmx package on the card double (tests/nidaqmx_double.py)
    "nidaqmx-single-point": ("single_point", -5.0),     # closes SCILC's K = -5 on the host
    "nidaqmx-buffered": ("buffered", 0.0),              # open loop, one finite trial
    "pi-double": ROOT / "tests" / "pi-e727-projection.yaml",   # a PI controller (tests/pi_double.py)
}


@pytest.fixture(autouse=True)
def _pi_controller(request, monkeypatch):
    """The pi case talks to the PI controller double (noise-free: its trials repeat exactly)."""
    if "case" in request.fixturenames and request.node.callspec.params.get("case") == "pi-double":
        pytest.importorskip("pipython")
        from pi_double import SimController, e727_rig, install

        install(monkeypatch, SimController(e727_rig(load_profile("feng2017-p561-pci6289")[0]), noise=False))


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request, tmp_path_factory):
    spec = CASES[request.param]
    if isinstance(spec, tuple):
        from test_nidaqmx_driver import write_config, write_rig

        d = tmp_path_factory.mktemp(request.param)
        cfg = load_config(write_config(d, write_rig(d, spec[0]), request.param, feedback_gain=spec[1]))
    else:
        cfg = load_config(CONFIGS / spec)
    profile, _ = load_profile(cfg["_rig_path"])
    prep = prepare(cfg, profile)
    return cfg, profile, prep


@pytest.fixture(autouse=True)
def card_double(monkeypatch):
    """The NI-DAQmx cases talk to a card double over Lee 2008's noise-free chain."""
    import nidaqmx.utils
    from nidaqmx_double import CardDouble
    from test_nidaqmx_driver import sim_profile

    card = CardDouble(sim_profile())
    monkeypatch.setattr(nidaqmx.utils, "_select_interpreter", lambda grpc_options=None, interpreter=None: card)
    return card


def check_driver(profile: dict, task, *, seed: int = 7, feedback=None, channels=None):
    """The contract checks of one driver on one task (also used for third-party drivers)."""
    cls = driver_class(profile["driver"])
    info = cls.describe(profile)
    assert isinstance(info, DriverInfo) and info.fs_hz > 0
    # a driver is never handed a random generator: a simulating one its seed, others nothing
    assert "rng" not in inspect.signature(cls.trial).parameters
    driver = make_driver(profile, seed=seed)
    assert isinstance(driver, DriverProtocol)
    assert driver.info == info                       # what it declares does not need the rig open
    u = np.zeros(task.n)
    with limited(driver) as rig:
        a = rig.trial(u, task, feedback=feedback, channels=channels)
        b = rig.trial(u, task, feedback=feedback, channels=channels)
    assert isinstance(a, Trial) and a.u.shape == a.y.shape == (task.n,)
    assert 0 <= a.clipped <= task.n and a.saturated >= 0
    # the same iteration of the same run measures the same: noise comes from (seed, i) only
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)
    with limited(make_driver(profile, seed=seed)) as rig:
        again = rig.trial(u, task, feedback=feedback, channels=channels)
    assert np.array_equal(again.y, a.y)
    if not info.can_feedback:
        with limited(make_driver(profile, seed=seed)) as rig, pytest.raises(DriverFault, match="cannot close"):
            rig.trial(u, task, feedback=FeedbackLaw.proportional(1.0))
    return a


def test_every_driver_keeps_the_contract(case):
    cfg, profile, prep = case
    task = prep.tasks.task(0)
    check_driver(profile, task, seed=cfg["seed"], feedback=prep.feedback,
                 channels=prep.law.channel_feedforward(prep.law.start(task)) or None)


def test_noise_of_an_iteration_comes_from_the_seed_and_the_iteration(case):
    cfg, profile, prep = case
    if not prep.info.noise_floor:
        pytest.skip("a rig without measurement noise")
    if not prep.info.simulated:
        pytest.skip("real hardware: its noise is the rig's, not drawn from a seed")
    t0, t1 = prep.tasks.task(0), prep.tasks.task(1)
    u = np.zeros(t0.n)

    def y(seed, task):
        with limited(make_driver(profile, seed=seed)) as rig:
            return rig.trial(u, task, feedback=prep.feedback).y

    assert np.array_equal(y(1, t0), y(1, t0))
    assert not np.array_equal(y(1, t0), y(2, t0))
    if t1.n == t0.n:
        assert not np.array_equal(y(1, t0), y(1, t1))


def test_commands_beyond_the_limits_never_reach_the_driver(case):
    cfg, profile, prep = case
    info = prep.info
    lo, hi = info.command_range_v
    if not np.isfinite([lo, hi]).all():
        pytest.skip("no command range: the rig's channels carry their own limits")
    task = prep.tasks.task(0)
    seen = []
    driver = make_driver(profile, seed=cfg["seed"])
    inner = driver.trial

    def spy(command, task, **kw):
        seen.append(np.array(command))
        return inner(command, task, **kw)

    driver.trial = spy
    u = np.full(task.n, hi + 10.0)
    u[::7] = np.nan
    with limited(driver) as rig:
        tr = rig.trial(u, task, feedback=prep.feedback)
    assert seen and seen[0].min() >= lo and seen[0].max() <= hi and np.all(np.isfinite(seen[0]))
    assert tr.clipped == task.n


def test_the_runner_always_closes_the_driver(case, monkeypatch, tmp_path):
    from ilcrun import run_experiment

    cfg, profile, prep = case
    cls = driver_class(profile["driver"])
    events = []
    monkeypatch.setattr(cls, "open", lambda self: events.append("open"), raising=False)
    monkeypatch.setattr(cls, "close", lambda self: events.append("close"), raising=False)

    def broken(self, *a, **k):
        raise RuntimeError("the rig stopped answering")

    monkeypatch.setattr(cls, "trial", broken)
    with pytest.raises(RuntimeError, match="stopped answering"):
        run_experiment(dict(cfg, iterations=1), tmp_path / "run.h5")
    assert events == ["open", "close"]


def test_checking_a_config_never_builds_or_opens_the_driver(case, monkeypatch):
    cfg, profile, prep = case
    cls = driver_class(profile["driver"])

    def no(self, *a, **k):
        raise AssertionError("the driver was built")

    monkeypatch.setattr(cls, "__init__", no)
    check_experiment(cfg)


def test_a_hardware_driver_leaves_the_safe_output_after_every_trial_error_and_close(case, card_double):
    cfg, profile, prep = case
    if profile["driver"] != "nidaqmx":
        pytest.skip("a simulated rig has no output to leave")
    task = prep.tasks.task(0)
    with limited(make_driver(profile)) as rig:
        assert card_double.ao_value == profile["safe_output_v"]          # opened: safe
        rig.trial(np.full(task.n, 1.0), task, feedback=prep.feedback)
        assert card_double.ao_value == profile["safe_output_v"] and not card_double.tasks
        card_double.faults = [{"kind": "timeout", "trial": 1, "sample": 5}]
        with pytest.raises(DriverFault, match="DAQmx error -200284"):
            rig.trial(np.full(task.n, 1.0), task, feedback=prep.feedback)
        assert card_double.ao_value == profile["safe_output_v"] and not card_double.tasks
        card_double.ao_value = 3.0
    assert card_double.ao_value == profile["safe_output_v"]              # closed: safe


def test_the_declared_feedback_capability_and_the_trial_length(case):
    cfg, profile, prep = case
    task = prep.tasks.task(0)
    info = driver_class(profile["driver"]).describe(profile)
    with limited(make_driver(profile, seed=cfg["seed"])) as rig:
        tr = rig.trial(np.zeros(task.n), task, feedback=prep.feedback,
                       channels=prep.law.channel_feedforward(prep.law.start(task)) or None)
        assert tr.u.size == tr.y.size == task.n
        if info.can_feedback:
            assert rig.trial(np.zeros(task.n), task, feedback=FeedbackLaw.proportional(0.0)).y.size == task.n
        else:
            with pytest.raises(DriverFault, match="cannot close"):
                rig.trial(np.zeros(task.n), task, feedback=FeedbackLaw.proportional(1.0))
