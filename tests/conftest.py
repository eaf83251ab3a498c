from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

try:
    from hypothesis import settings
except ImportError:
    pass
else:
    # Property tests draw the same examples on every run, so the suite passes or fails
    # the same way each time. `pytest --hypothesis-profile=explore` draws new ones.
    settings.register_profile("repeatable", derandomize=True, database=None)
    settings.register_profile("explore", derandomize=False)
    settings.load_profile("repeatable")


@pytest.fixture
def cli(capsys):
    """Run the CLI in-process; return (exit_code, stdout, stderr)."""
    from ilcrun.cli import main

    def run(*args):
        try:
            main(list(map(str, args)))
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture(scope="session")
def lee_runs(tmp_path_factory):
    """The SCILC and CITE-ILC reference runs of Lee 2008, run once per test session."""
    from ilcrun import load_config, run_experiment

    d = tmp_path_factory.mktemp("lee")
    out = {}
    for name in ("lee2008-scilc-bsn", "lee2008-cite-bsn"):
        cfg = load_config(CONFIGS / f"{name}.yaml")
        res = run_experiment(cfg, d / f"{name}.h5")
        out[name] = res.path
    return out


def make_task(r, i: int = 0, fs_hz: float = 1000.0, extras=None):
    """A Task of the reference ``r`` (sensor units) for iteration ``i``, for driving a driver directly."""
    import numpy as np

    from ilcrun.drivers import Task

    r = np.asarray(r, dtype=float)
    return Task(iteration=i, t_s=np.arange(r.size) / fs_hz, r=r, r_um=r, fs_hz=fs_hz, extras=extras or {})


def run_trial(driver, u, r=None, i: int = 0, feedback=None, channels=None):
    """One trial of ``driver`` behind the limit check, as the runner runs it."""
    import numpy as np

    from ilcrun.drivers.limits import limited

    u = np.asarray(u, dtype=float)
    task = make_task(np.zeros_like(u) if r is None else r, i, driver.info.fs_hz)
    return limited(driver).trial(u, task, feedback=feedback, channels=channels)
