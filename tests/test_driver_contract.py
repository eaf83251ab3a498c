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
def case(request):
    cfg = load_config(CONFIGS / CASES[request.param])
    profile, _ = load_profile(cfg["_rig_path"])
    prep = prepare(cfg, profile)
    return cfg, profile, prep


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
        pytest.skip("a hardware driver is given no seed: its noise is the rig's own")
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
