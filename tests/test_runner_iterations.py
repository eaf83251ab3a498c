"""The runner's behaviour from one iteration to the next, pinned directly.

* the noise of iteration i is the stream of ``SeedSequence([seed, i])``, drawn as the simulated
  rigs draw it, and no two iterations share one (also across a resume);
* the watchdog stops at exactly the iteration its rules name, grace period included;
* a reader never finds an iteration file under its final name before it is complete;
* the projection laws' truncated-SVD least squares (``lstsq_rcond``) does what its docstring says.
"""

import copy

import numpy as np
import pytest

from ilcrun import load_config, open_run, resume_experiment, run_experiment
from ilcrun.runner import Watchdog

from conftest import CONFIGS

LEE = CONFIGS / "lee2008-scilc-bsn.yaml"


def expected_noise(seed: int, i: int, n: int, scale: float) -> np.ndarray:
    """Iteration i's sensor noise as the simulated rig draws it: ``scale`` x standard normals of (seed, i)."""
    return scale * np.random.default_rng(np.random.SeedSequence([seed, i])).standard_normal(n)


# -- the noise of iteration i -----------------------------------------------------------------------

@pytest.fixture
def captured_noise(monkeypatch):
    """The noise array of every trial the simulated rig runs, in order."""
    from ilcrun.drivers import sim

    seen = []

    def spy(real):
        def run(chain, *args):
            seen.append((chain.noise_rms, np.array(args[1] if real is sim.open_loop else args[2])))
            return real(chain, *args)
        return run

    monkeypatch.setattr(sim, "open_loop", spy(sim.open_loop))
    monkeypatch.setattr(sim, "closed_loop", spy(sim.closed_loop))
    return seen


def _check_streams(seen, seed, first):
    for k, (scale, noise) in enumerate(seen):
        assert scale > 0
        want = expected_noise(seed, first + k, noise.size, scale)
        assert noise.tobytes() == want.tobytes(), f"iteration {first + k}"


def test_each_iteration_draws_the_seed_i_stream(tmp_path, captured_noise):
    cfg = load_config(LEE, ["iterations=5", "seed=31"])
    res = run_experiment(cfg, tmp_path / "n.h5")
    assert res.iterations == 6 and len(captured_noise) == 6
    _check_streams(captured_noise, 31, 0)
    noises = [n for _, n in captured_noise]
    for a in range(len(noises)):
        for b in range(a + 1, len(noises)):
            assert not np.array_equal(noises[a], noises[b]), (a, b)
    # what the run stored is that trial: the rig's output of iteration i under the (seed, i) noise
    from ilcrun.drivers import make_driver
    from ilcrun.drivers.profile import load_profile
    from ilcrun.runner import prepare

    profile, _ = load_profile(cfg["_rig_path"])
    prep = prepare(cfg, profile)
    run = open_run(res.path)
    rig = make_driver(profile, seed=31)
    for i in (0, 3):
        it = run.iterations[i]
        y = rig.trial(it.u_ff, prep.tasks.task(i), feedback=prep.feedback).y
        assert y.tobytes() == it.y.tobytes()


def test_a_resumed_run_draws_the_streams_of_its_iterations(tmp_path, captured_noise):
    """Stopped after iteration 2 (Ctrl-C), resumed: iterations 3.. draw (seed, 3), (seed, 4), ..."""
    from ilcrun.runner import Iteration

    def ctrl_c(ev):
        if isinstance(ev, Iteration) and ev.i == 2:
            raise KeyboardInterrupt

    cfg = load_config(LEE, ["iterations=5", "seed=5"])
    res = run_experiment(cfg, tmp_path / "r.h5", subscribers=[ctrl_c])
    assert res.status == "aborted" and len(captured_noise) == 3
    del captured_noise[:]
    res = resume_experiment(tmp_path / "r.h5")
    assert res.status == "completed" and len(captured_noise) == 3
    _check_streams(captured_noise, 5, 3)


def test_the_stepper_rig_draws_the_seed_i_stream(monkeypatch):
    """The stepper simulation gets a generator in the state of SeedSequence([seed, i])'s, fresh per trial."""
    from ilcrun.drivers import make_driver
    from ilcrun.drivers.profile import load_profile
    from ilcrun.drivers.stepper import PiezoStepper
    from ilcrun.runner import prepare

    states = []
    real = PiezoStepper.simulate

    def spy(self, voltages, alpha, drive_hz, rng, *args, **kw):
        states.append(copy.deepcopy(rng.bit_generator.state))
        return real(self, voltages, alpha, drive_hz, rng, *args, **kw)

    monkeypatch.setattr(PiezoStepper, "simulate", spy)
    cfg = load_config(CONFIGS / "aarnoudse2019-clamping-basis.yaml", ["iterations=3", "seed=12"])
    profile, _ = load_profile(cfg["_rig_path"])
    prep = prepare(cfg, profile)
    rig = make_driver(profile, seed=12)
    for i in (2, 0, 2):
        rig.trial(np.zeros(prep.tasks.task(i).n), prep.tasks.task(i))
    for i, st in zip((2, 0, 2), states):
        assert st == np.random.default_rng(np.random.SeedSequence([12, i])).bit_generator.state
    assert states[0] != states[1]


# -- the watchdog ---------------------------------------------------------------------------------------

class _Rec:
    def __init__(self, n=100, value=0.0):
        self.e = np.full(n, value)
        self.u = np.zeros(n)
        self.u_ff = np.zeros(n)


def _first_stop(wd, rms, n_limited=0, n_clipped=0, rec=None):
    """The first iteration at which the watchdog stops a run whose RMS goes ``rms`` (None: never)."""
    for i in range(len(rms)):
        if wd.check(i, list(rms[:i + 1]), rec or _Rec(), n_limited, n_clipped):
            return i
    return None


@pytest.mark.parametrize("grace", [0, 1, 2, 5])
def test_rise_over_best_stops_at_the_first_rise_after_the_grace_period(grace):
    wd = Watchdog(rise_over_best=3.0, rise_over_initial=None, saturation_share=None, grace_iterations=grace)
    # falls to 0.1 at iteration 1, then every iteration is 10x the best
    rms = [1.0, 0.1] + [1.0] * 10
    assert _first_stop(wd, rms) == max(grace + 1, 2)
    # exactly 3x the best does not stop; a hair above does, at that iteration (binary-exact values)
    rms = [1.0, 0.125] + [0.375] * (grace + 3) + [0.375 * (1 + 1e-12)]
    assert 3.0 * 0.125 == 0.375
    assert _first_stop(wd, rms) == len(rms) - 1


@pytest.mark.parametrize("grace", [0, 1, 2, 5])
def test_rise_over_initial_stops_at_the_first_rise_after_the_grace_period(grace):
    wd = Watchdog(rise_over_best=None, rise_over_initial=2.0, saturation_share=None, grace_iterations=grace)
    rms = [1.0] + [2.5] * 10
    assert _first_stop(wd, rms) == grace + 1
    rms = [1.0] + [2.0] * (grace + 3) + [2.0 * (1 + 1e-12)]
    assert _first_stop(wd, rms) == len(rms) - 1
    # the initial iteration is the reference, not the best so far
    rms = [1.0, 0.01, 0.01, 0.01] + [1.9] * (grace + 3)
    assert _first_stop(wd, rms) is None


def test_rise_over_best_compares_with_the_best_before_the_iteration():
    wd = Watchdog(rise_over_best=3.0, rise_over_initial=None, saturation_share=None, grace_iterations=0)
    assert _first_stop(wd, [1.0, 2.9, 2.9, 3.1]) == 3          # best 1.0 until then
    assert _first_stop(wd, [1.0, 0.5, 0.4, 1.3]) == 3          # best 0.4: 1.3 > 1.2
    assert _first_stop(wd, [1.0, 0.5, 0.4, 1.1]) is None


@pytest.mark.parametrize("grace", [0, 3])
def test_saturation_share_stops_at_once_above_the_share(grace):
    """No grace for saturation: the iteration whose limited share first exceeds the limit stops."""
    wd = Watchdog(rise_over_best=None, rise_over_initial=None, saturation_share=0.2, grace_iterations=grace)
    assert wd.check(0, [1.0], _Rec(100), 20) is None             # exactly 20 %: goes on
    assert wd.check(0, [1.0], _Rec(100), 21)                     # above: stops, in the initial iteration
    assert Watchdog(saturation_share=None, grace_iterations=grace).check(0, [1.0], _Rec(100), 100) is None


@pytest.mark.parametrize("grace", [0, 3])
def test_abort_on_clip_and_non_finite_stop_at_once(grace):
    wd = Watchdog(rise_over_best=None, rise_over_initial=None, saturation_share=None, grace_iterations=grace,
                  abort_on_clip=True)
    assert wd.check(0, [1.0], _Rec(100), 0, 0) is None
    assert "abort_on_clip" in wd.check(0, [1.0], _Rec(100), 1, 1)
    assert Watchdog(grace_iterations=grace).check(0, [1.0], _Rec(100), 1, 1) is None   # off by default
    for name in ("e", "u", "u_ff"):
        rec = _Rec(100)
        getattr(rec, name)[7] = np.nan if name != "u" else np.inf
        assert "non-finite" in Watchdog(grace_iterations=grace).check(0, [1.0], rec, 0)


def _scripted_rms(monkeypatch, rms):
    """The runner sees RMS ``rms[i]`` (sensor V) in iteration i, whatever the rig measured."""
    from ilcrun import runner

    real = runner.iteration_metrics
    calls = []

    def metrics(e_v, info, stroke_um):
        m = real(e_v, info, stroke_um)
        v = rms[len(calls)]
        calls.append(v)
        scale = v / m["rms_v"]
        return {**m, **{k: m[k] * scale for k in ("rms_v", "rms_um", "rms_pct")}}

    monkeypatch.setattr(runner, "iteration_metrics", metrics)
    return calls


@pytest.mark.parametrize("rule, grace", [("rise_over_best", 2), ("rise_over_best", 0),
                                         ("rise_over_initial", 2), ("rise_over_initial", 4)])
def test_the_runner_stops_at_the_iteration_the_watchdog_names(tmp_path, monkeypatch, rule, grace):
    """RMS 10x the initial and the best from iteration 2 on: the run's last iteration is the first
    after the grace period, it is stored with outcome 'diverged' and no later one is run."""
    other = "rise_over_initial" if rule == "rise_over_best" else "rise_over_best"
    _scripted_rms(monkeypatch, [1.0, 1.0] + [10.0] * 20)
    cfg = load_config(LEE, ["iterations=12", f"watchdog.grace_iterations={grace}", f"watchdog.{other}=null",
                            "watchdog.saturation_share=null"])
    res = run_experiment(cfg, tmp_path / "w.h5")
    stop = max(grace + 1, 2)
    assert res.status == "diverged" and res.iterations == stop + 1, res.stop_reason
    run = open_run(res.path)
    assert run.status == "diverged" and len(run.iterations) == stop + 1
    assert not (tmp_path / "w.h5.d" / f"{stop + 1:05d}.h5").exists()
    assert run.metrics(stop)["outcome"] == "diverged"
    assert run.metrics(stop - 1)["outcome"] == "running"


def _scripted_limits(monkeypatch, clipped: dict, saturated: dict):
    """The rig reports ``clipped[i]`` / ``saturated[i]`` samples in iteration i (0 elsewhere)."""
    from ilcrun import runner

    real = runner.make_driver

    class Scripted:
        def __init__(self, driver):
            self.driver, self.info = driver, driver.info

        def __enter__(self):
            self.driver.__enter__()
            return self

        def __exit__(self, *exc):
            return self.driver.__exit__(*exc)

        def trial(self, command, task, **kw):
            tr = self.driver.trial(command, task, **kw)
            tr.clipped, tr.saturated = clipped.get(task.iteration, 0), saturated.get(task.iteration, 0)
            return tr

    monkeypatch.setattr(runner, "make_driver", lambda *a, **kw: Scripted(real(*a, **kw)))


@pytest.mark.parametrize("rule", ["saturation_share", "abort_on_clip"])
def test_the_runner_stops_at_the_first_limited_iteration_grace_or_not(tmp_path, monkeypatch, rule):
    """The limit rules have no grace period: the first iteration beyond them is the run's last."""
    n = 500                                    # samples of the Lee config's record
    if rule == "saturation_share":             # 20 % of the samples is the limit: 100 goes on, 101 stops
        _scripted_limits(monkeypatch, {}, {1: n // 5, 2: n // 5 + 1})
        sets = ["watchdog.saturation_share=0.2"]
    else:
        _scripted_limits(monkeypatch, {2: 1}, {})
        sets = ["watchdog.abort_on_clip=true", "watchdog.saturation_share=null"]
    cfg = load_config(LEE, ["iterations=6", "watchdog.grace_iterations=5", *sets])
    res = run_experiment(cfg, tmp_path / "l.h5")
    assert open_run(res.path).iterations[0].e.size == n
    assert res.status == "diverged" and res.iterations == 3, res.stop_reason
    assert ("abort_on_clip" if rule == "abort_on_clip" else "clipped or saturated") in res.stop_reason


def test_the_watchdog_judges_each_reference_from_its_first_iteration(tmp_path, monkeypatch):
    """A reference change at iteration 3 starts a new grace period and a new best/initial RMS."""
    _scripted_rms(monkeypatch, [1.0, 1.0, 1.0] + [10.0] * 4 + [31.0] * 5)
    cfg = load_config(LEE, ["iterations=11", "watchdog.grace_iterations=2", "watchdog.saturation_share=null",
                            "watchdog.rise_over_initial=null"])
    cfg["schedule"] = [{"iteration": 3, "delay_s": 0.0, "scale": 0.5, "trajectory": None}]
    res = run_experiment(cfg, tmp_path / "s.h5")
    # 10 at iteration 3 is the new reference's initial RMS, not a rise; 31 > 3 x 10 at iteration 7 is
    assert res.status == "diverged" and res.iterations == 8, res.stop_reason


# -- commits are atomic -------------------------------------------------------------------------------

def test_no_iteration_file_is_visible_before_it_is_complete(tmp_path, monkeypatch):
    """Intercept the writer: while a file is written (HDF5 opened for writing, on disk under a
    temporary name or in memory) its final name does not exist and readers do not list it; at the
    rename the file is closed and complete."""
    import os

    import h5py

    from ilcrun import runfile as rf
    from ilcrun.reader import complete_iterations

    path = tmp_path / "a.h5"
    real_file, real_replace = h5py.File, os.replace
    writes, renames = [], []

    def final_name(p):
        name = os.path.basename(p)
        assert name.startswith(".") and name.endswith(".tmp"), f"written under its final name: {p}"
        return os.path.join(os.path.dirname(p), name[1:-4])

    def file(name, mode="r", *args, **kw):
        if mode in ("w", "w-", "x", "a", "r+"):
            in_memory = kw.get("driver") == "core" and kw.get("backing_store") is False
            # a file built in memory touches no disk (its image goes to the temporary name later)
            final = os.fspath(name) if in_memory else final_name(os.fspath(name))
            assert not os.path.exists(final) or final == os.fspath(path), f"{final} exists while being written"
            done = complete_iterations(path) if path.exists() else []
            if final != os.fspath(path):
                i = int(os.path.basename(final)[:5])
                assert i not in done and len(done) == i
                if path.exists():
                    assert len(open_run(path).iterations) == i
            writes.append(final)
        return real_file(name, mode, *args, **kw)

    def replace(src, dst):
        src, dst = os.fspath(src), os.fspath(dst)
        if os.path.basename(src).endswith(".tmp"):
            assert final_name(src) == dst
            with real_file(src, "r", locking=False) as f:      # closed by the writer, and whole
                assert f.attrs["format"] == rf.FORMAT
                if dst != os.fspath(path):
                    assert set(rf.SIGNALS) <= set(f) and rf.STATE in f and rf.OUTCOME_ATTR in f.attrs
                    assert f["e"].shape == f["t"].shape and f["e"].size > 0
                else:
                    assert rf.CONFIG in f and rf.SUMMARY in f
            renames.append(dst)
        return real_replace(src, dst)

    monkeypatch.setattr(h5py, "File", file)
    monkeypatch.setattr(os, "replace", replace)
    cfg = load_config(LEE, ["iterations=3"])
    res = run_experiment(cfg, path)
    monkeypatch.undo()
    assert res.status == "completed"
    iteration_files = [os.fspath(rf.iteration_path(path, i)) for i in range(4)]
    assert [w for w in writes if w != os.fspath(path)] == iteration_files
    assert [r for r in renames if r != os.fspath(path)] == iteration_files
    assert os.fspath(path) in renames
    assert not list(rf.iteration_dir(path).glob(rf.TEMP_GLOB))


# -- lstsq_rcond of the projection laws -------------------------------------------------------------

def _ill_conditioned_case():
    """A model, a smooth reference (its FIR basis columns are nearly collinear) and a target."""
    from ilcrun.controllers.feng2017 import SPModel, fir_basis

    m = SPModel([0.0, 0.5], [1.0, -0.3], ([0.4], [1.0]))
    k = np.arange(400)
    r = 0.2 * np.sin(2 * np.pi * k / 200) + 0.05 * np.sin(2 * np.pi * k / 57)
    u_target = 1.7 * r + 0.01 * np.random.default_rng(3).standard_normal(r.size)
    n, lead = 10, 3
    A = m.sp(fir_basis(r, n, lead))
    return m, r, u_target, n, lead, A


def test_lstsq_rcond_drops_the_small_singular_values_of_the_regression():
    """``rcond``: singular values of psi_{SP r_i} below rcond x the largest are dropped (truncated SVD);
    None keeps all: eq. (15) exactly."""
    from ilcrun.controllers.feng2017 import fir_basis, project

    m, r, u_target, n, lead, A = _ill_conditioned_case()
    y = m.sp(u_target)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    ratio = s / s[0]
    assert ratio[-1] < 1e-3                      # ill-conditioned: the regularization matters
    full, u_full, _ = project(m, u_target, r, r, n, lead, None)
    np.testing.assert_allclose(A.T @ (y - A @ full), 0, atol=1e-9 * np.abs(A.T @ y).max())   # normal equations
    for keep in (2, 4, 6):
        rcond = float(np.sqrt(ratio[keep - 1] * ratio[keep]))    # between the kept and the dropped ones
        theta, u_next, got_lead = project(m, u_target, r, r, n, lead, rcond)
        want = Vt[:keep].T @ ((U[:, :keep].T @ y) / s[:keep])
        np.testing.assert_allclose(theta, want, rtol=1e-6, atol=1e-9 * np.abs(want).max())
        assert np.abs(Vt[keep:] @ theta).max() < 1e-8 * np.abs(theta).max()   # nothing along dropped directions
        assert np.linalg.norm(theta) < np.linalg.norm(full)                    # it shrinks theta
        assert np.sum((y - A @ theta) ** 2) >= np.sum((y - A @ full) ** 2)     # at a residual cost
        np.testing.assert_allclose(u_next, fir_basis(r, n, lead) @ theta)       # eq. (16) with that theta
        assert got_lead == lead


def _truncated_svd_theta(A, y, rcond):
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > rcond * s[0]
    return Vt[keep].T @ ((U[:, keep].T @ y) / s[keep]), int(keep.sum())


@pytest.mark.parametrize("name", ["feng2017-c3", "feng2017-c4"])
def test_the_configured_lstsq_rcond_is_the_one_the_update_solves_with(name, monkeypatch):
    """A projection law's update with ``controller.lstsq_rcond`` gives the truncated-SVD theta of
    its eq. (15) regression; with null the exact least-squares one."""
    from ilcrun.controllers import Record
    from ilcrun.controllers import feng2017
    from ilcrun.controllers.feng2017 import fir_basis
    from ilcrun.drivers.profile import load_profile
    from ilcrun.runner import prepare

    calls = []
    real = feng2017.project

    def spy(model, u_target, r_i, r_next, n, lead, rcond=None):
        out = real(model, u_target, r_i, r_next, n, lead, rcond)
        calls.append((model, u_target, r_i, n, out))
        return out

    monkeypatch.setattr(feng2017, "project", spy)
    norms = {}
    for rcond in (1e-3, 0.05, None):
        cfg = load_config(CONFIGS / f"{name}.yaml", ["iterations=2", f"controller.lstsq_rcond={rcond or 'null'}"])
        profile, _ = load_profile(cfg["_rig_path"])
        prep = prepare(cfg, profile)
        law, task = prep.law, prep.tasks.task(0)
        e = 0.3 * task.r + 1e-3 * np.random.default_rng(2).standard_normal(task.n)
        st = law.start(task)
        new = law.update(st, task, Record(u=st["u_ff"], u_ff=st["u_ff"], y=task.r - e, e=e), prep.tasks.task(1))
        model, u_target, r_i, n, (theta, _, lead) = calls.pop()
        A, y = model.sp(fir_basis(r_i, n, lead)), model.sp(u_target)
        if rcond is None:
            want, _ = np.linalg.lstsq(A, y, rcond=None)[:2]
        else:
            want, kept = _truncated_svd_theta(A, y, rcond)
            assert 0 < kept < n                   # the cut drops some of the n directions here
        np.testing.assert_allclose(new["theta"], want, rtol=1e-6, atol=1e-9 * np.abs(want).max())
        norms[rcond] = np.linalg.norm(new["theta"])
    assert norms[0.05] < norms[1e-3] < norms[None]
