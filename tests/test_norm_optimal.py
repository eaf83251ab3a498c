"""Norm-optimal ILC: the O(N n^2) update against the dense lifted solution, constraints, basis,
monotonic convergence on a model-exact rig, memory at N = 1e5, the entry point and resume."""

from __future__ import annotations

import os
import subprocess
import sys

import h5py
import numpy as np
import pytest
from scipy.linalg import toeplitz
from scipy.optimize import lsq_linear

from conftest import ROOT
from ilcrun.controllers.norm_optimal import (NormOptimal, constrained_step, lifted_adjoint, lifted_apply,
                                             norm_optimal_step, process_model, realise)

LEE_PLANT = {"b": [0.0, -0.0823, -0.0068, 0.0564], "a": [1.0, -0.873]}


def random_model(rng, n, direct=False):
    """A random stable model of order n: poles inside |z| < 0.95, a random numerator."""
    poles = []
    while len(poles) < n:
        if n - len(poles) >= 2 and rng.random() < 0.6:
            p = rng.uniform(0.2, 0.95) * np.exp(1j * rng.uniform(0.1, 3.0))
            poles += [p, np.conj(p)]
        else:
            poles.append(rng.uniform(-0.9, 0.95))
    a = np.real(np.poly(poles))
    b = rng.normal(size=n + 1)
    b[0] = rng.normal() if direct else 0.0
    return realise(b, a, 1000.0), b, a


def dense_G(b, a, N):
    """The lifted matrix from the impulse response of b/a (scipy.signal.lfilter, independent of the
    state space)."""
    from scipy.signal import lfilter

    imp = np.zeros(N)
    imp[0] = 1.0
    return toeplitz(lfilter(b, a, imp), np.zeros(N))


def dense_problem(G, e, u, q, r, s):
    """(1)-(2) as one stacked least-squares problem: rows sqrt(Q) G, sqrt(R), sqrt(S)."""
    N = e.size
    qw, rw, sw = (np.broadcast_to(np.asarray(w, float), (N,)) for w in (q, r, s))
    A = np.vstack([np.sqrt(qw)[:, None] * G, np.diag(np.sqrt(rw)), np.diag(np.sqrt(sw))])
    y = np.concatenate([np.sqrt(qw) * (e + G @ u), np.sqrt(rw) * u, np.zeros(N)])
    return A, y


def rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("n", range(1, 7))
def test_the_update_equals_the_dense_lifted_solution(n):
    rng = np.random.default_rng(100 + n)
    for direct in (False, True):
        sys, b, a = random_model(rng, n, direct)
        N = int(rng.integers(300, 2001))
        G = dense_G(b, a, N)
        e, u = rng.normal(size=N), rng.normal(size=N)
        q = rng.uniform(0.5, 2.0, N)                      # per-sample error weight
        r, s = float(rng.uniform(0.01, 0.2)), float(rng.uniform(0, 0.05))
        H = G.T @ (q[:, None] * G) + (r + s) * np.eye(N)
        dense = np.linalg.solve(H, G.T @ (q * (e + G @ u)) + r * u)
        assert rel(norm_optimal_step(sys, e, u, q=q, r=r, s=s), dense) < 1e-9, (n, direct, N)


def test_the_model_operators_are_the_lifted_matrix_and_its_transpose():
    rng = np.random.default_rng(7)
    sys, b, a = random_model(rng, 4, direct=True)
    G = dense_G(b, a, 500)
    x = rng.normal(size=500)
    assert rel(lifted_apply(sys, x), G @ x) < 1e-12
    assert rel(lifted_adjoint(sys, x), G.T @ x) < 1e-12


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_the_constrained_update_equals_the_dense_constrained_solution(n):
    """Command bounds and slew bounds each against BVLS (exact active-set least squares) on the
    dense problem; slew bounds as bounds on the increments u = L d."""
    rng = np.random.default_rng(200 + n)
    sys, b, a = random_model(rng, n, direct=n % 2 == 1)
    N = 200
    G = dense_G(b, a, N)
    e = 3 * np.sin(np.arange(N) / 20) + 0.1 * rng.normal(size=N)
    u = 0.1 * rng.normal(size=N)
    q, r, s = 1.0, 0.01, 0.001
    free = norm_optimal_step(sys, e, u, q=q, r=r, s=s)
    A, y = dense_problem(G, e, u, q, r, s)

    lo, hi = np.quantile(free, [0.2, 0.8])
    ref = lsq_linear(A, y, bounds=(lo, hi), method="bvls", tol=1e-15).x
    got, info = constrained_step(sys, e, u, q=q, r=r, s=s, command_v=(lo, hi))
    assert info["status"] == "solved" and info["at_command_bound"] > 0
    assert rel(got, ref) < 1e-9

    step = float(np.quantile(np.abs(np.diff(free, prepend=0.0)), 0.7))
    L = np.tril(np.ones((N, N)))
    ref = L @ lsq_linear(A @ L, y, bounds=(-step, step), method="bvls", tol=1e-15).x
    got, info = constrained_step(sys, e, u, q=q, r=r, s=s, slew_v_per_sample=step)
    assert info["status"] == "solved" and info["at_slew_bound"] > 0
    assert rel(got, ref) < 1e-9


def test_both_bounds_at_once_satisfy_the_dense_kkt_conditions():
    """With command and slew bounds together no box solver applies: the dense KKT system of the
    active set the update reports is solved for its multipliers, which must have the right signs,
    and its solution must be the update's."""
    rng = np.random.default_rng(31)
    sys, b, a = random_model(rng, 3)
    N = 300
    G = dense_G(b, a, N)
    e, u = 2 * np.sin(np.arange(N) / 15), np.zeros(N)
    q, r, s = 1.0, 0.02, 0.0
    free = norm_optimal_step(sys, e, u, q=q, r=r, s=s)
    lo, hi = np.quantile(free, [0.15, 0.85])
    step = float(np.quantile(np.abs(np.diff(free, prepend=0.0)), 0.8))
    got, info = constrained_step(sys, e, u, q=q, r=r, s=s, command_v=(lo, hi), slew_v_per_sample=step)
    assert info["status"] == "solved" and info["at_command_bound"] > 0 and info["at_slew_bound"] > 0
    D = np.eye(N) - np.eye(N, k=-1)
    rows, vals, signs = [], [], []
    tol = 1e-10
    for t in range(N):
        if abs(got[t] - hi) < tol or abs(got[t] - lo) < tol:
            rows.append(np.eye(N)[t]), vals.append(got[t]), signs.append(1.0 if got[t] > (lo + hi) / 2 else -1.0)
        else:
            d = (D @ got)[t]
            if abs(abs(d) - step) < tol:
                rows.append(D[t]), vals.append(d), signs.append(np.sign(d))
    C = np.array(rows)
    H = G.T @ G * q + (r + s) * np.eye(N)
    rhs = G.T @ (q * (e + G @ u)) + r * u
    K = np.block([[H, C.T], [C, np.zeros((len(rows), len(rows)))]])
    sol = np.linalg.solve(K, np.concatenate([rhs, vals]))
    x, lam = sol[:N], sol[N:]
    assert rel(got, x) < 1e-9
    # H x - rhs + C^T lam = 0: an upper bound pushes down (lam >= 0), a lower one up (lam <= 0)
    assert np.all(lam * np.array(signs) >= -1e-9 * np.max(np.abs(lam)))
    assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9) and np.all(np.abs(D @ x) <= step + 1e-9)


def test_a_warm_start_takes_no_more_iterations():
    sys = process_model(LEE_PLANT, None, 1000.0)
    N = 2000
    t = np.arange(N) / 1000.0
    e, u = 0.8 * np.sin(2 * np.pi * 10 * t), np.zeros(N)
    free = norm_optimal_step(sys, e, u, r=1e-3)
    lo, hi = np.quantile(free, [0.1, 0.9])
    step = float(np.quantile(np.abs(np.diff(free, prepend=0.0)), 0.8))
    cold, info = constrained_step(sys, e, u, r=1e-3, command_v=(lo, hi), slew_v_per_sample=step)
    again, info2 = constrained_step(sys, e, u, r=1e-3, command_v=(lo, hi), slew_v_per_sample=step,
                                    warm=info["warm"])
    assert info["status"] == info2["status"] == "solved"
    assert info2["iterations"] <= info["iterations"] and rel(again, cold) < 1e-9


def test_process_model_closes_the_rig_feedback_around_the_plant():
    """S P = P / (1 + C P): the state space's response equals the closed loop simulated sample by
    sample with scipy.signal.lfilter."""
    from scipy.signal import lfilter

    import yaml
    prof = yaml.safe_load((ROOT / "drivers" / "feng2017-p561-pci6289.yaml").read_text())
    sys = process_model(prof["model"], prof["model"]["feedback"], 2500.0)
    assert sys.dt == pytest.approx(1 / 2500.0)
    rng = np.random.default_rng(3)
    uff = rng.normal(size=300)
    pb, pa = prof["model"]["plant"]["b"], prof["model"]["plant"]["a"]
    cb, ca = prof["model"]["feedback"]["b"], prof["model"]["feedback"]["a"]
    y = np.zeros(300)
    for k in range(300):                 # y = P (uff + C (0 - y)), P strictly proper
        yk = lfilter(pb, pa, uff[:k + 1] + lfilter(cb, ca, -y[:k + 1]))[k]
        y[k] = yk
    assert rel(lifted_apply(sys, uff), y) < 1e-9


def _model_exact_loop(law, sp_b, sp_a, r, iterations):
    """A noise-free rig that is the model (S P by lfilter): the lifted error norms of each iteration."""
    from scipy.signal import lfilter

    from ilcrun.controllers.base import Record
    from ilcrun.problem import Task

    N = r.size
    task = Task(0, np.arange(N) / law.fs_hz, r, r, law.fs_hz)
    state = law.start(task)
    norms = []
    for i in range(iterations):
        y = lfilter(sp_b, sp_a, state["u_ff"])
        e = r - y
        norms.append(float(np.linalg.norm(e)))
        state = law.update(state, task, Record(u=state["u_ff"], u_ff=state["u_ff"], y=y, e=e), task)
    return np.array(norms)


@pytest.mark.parametrize("constrained", [False, True])
def test_on_a_model_exact_rig_the_error_norm_decreases_every_iteration(constrained):
    from ilcrun.controllers.feng2017 import SPModel

    fs = 1000.0
    sys = process_model(LEE_PLANT, None, fs)
    N = 1000
    r = 0.4 * np.sin(2 * np.pi * 5 * np.arange(N) / fs) - 0.3
    cmd = (-1.0, 1.2) if constrained else None
    law = NormOptimal(sys, fs, q=1.0, r=1e-3, s=0.0, command_v=cmd, slew_step_v=0.02 if constrained else None)
    sp = SPModel(LEE_PLANT["b"], LEE_PLANT["a"])
    norms = _model_exact_loop(law, sp.spb, sp.spa, r, 8)
    assert np.all(np.diff(norms) < 0), norms


def test_the_basis_update_is_the_dense_basis_restricted_minimiser():
    """theta minimises (1) over u = Psi theta (Aarnoudse 2019 eq. 3.23): the dense least squares on
    the columns G psi_j gives the same theta."""
    from ilcrun.bases import make_basis
    from ilcrun.problem import Task

    rng = np.random.default_rng(5)
    sys, b, a = random_model(rng, 3)
    basis = make_basis("fourier", 21)
    law = NormOptimal(sys, 1000.0, q=1.0, r=0.05, s=0.01, basis=basis)
    N = 800
    task = Task(0, np.arange(N) / 1000.0, np.zeros(N), np.zeros(N), 1000.0)
    e, u = rng.normal(size=N), 0.1 * rng.normal(size=N)
    theta, u_next = law._basis_step(e, u, 1.0, 0.05, 0.01, task)
    psi = law._psi(task)
    A, y = dense_problem(dense_G(b, a, N), e, u, 1.0, 0.05, 0.01)
    ref = np.linalg.lstsq(A @ psi, y, rcond=None)[0]
    assert rel(theta, ref) < 1e-9 and rel(u_next, psi @ ref) < 1e-9


_MEMORY = r"""
import resource, sys, tracemalloc
import numpy as np
from ilcrun.controllers.norm_optimal import constrained_step, norm_optimal_step, process_model
sys_ = process_model({"b": [0.0, -0.0823, -0.0068, 0.0564], "a": [1.0, -0.873]}, None, 1000.0)
norm_optimal_step(sys_, np.ones(50), np.zeros(50))                       # compile / load the kernels
constrained_step(sys_, np.ones(50), np.zeros(50), command_v=(0, 0.1), slew_v_per_sample=0.01)
N = 100_000
t = np.arange(N) / 1000.0
e, u = 0.8 * np.sin(2 * np.pi * 10 * t), np.zeros(N)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss     # after compiling: LLVM's own peak is not the law's
tracemalloc.start()
x = norm_optimal_step(sys_, e, u, r=1e-3)
lo, hi = np.quantile(x, [0.1, 0.9])
step = float(np.quantile(np.abs(np.diff(x, prepend=0.0)), 0.8))
y, info = constrained_step(sys_, e, u, r=1e-3, command_v=(lo, hi), slew_v_per_sample=step)
peak = tracemalloc.get_traced_memory()[1]
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(peak, (after - before) * 1024, info["status"])
"""


def test_peak_memory_at_1e5_samples_is_far_below_one_lifted_matrix():
    """N = 1e5: one N x N float64 matrix would be 80 GB. numpy's allocations during the updates
    (tracemalloc) stay below 200 MB, and so does the growth of the process's peak over the two
    updates (ru_maxrss, which also sees the compiled kernels' arrays), measured after the kernels
    are compiled or loaded: a cold numba cache compiles them in LLVM, whose own peak is not the law's."""
    out = subprocess.run([sys.executable, "-c", _MEMORY], capture_output=True, text=True, cwd=ROOT,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=600)
    assert out.returncode == 0, out.stderr
    traced, rss_growth, status = out.stdout.split()
    assert int(traced) < 200e6 and int(rss_growth) < 200e6 and status == "solved", out.stdout


def test_the_law_is_registered_as_an_entry_point():
    import tomllib

    from ilcrun.controllers import available_laws, law_class

    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]["ilcrun.laws"]
    assert eps["norm_optimal"] == "ilcrun.controllers.norm_optimal:NormOptimal"
    assert "norm_optimal" in available_laws() and law_class("norm_optimal") is NormOptimal


_CONFIG = """
name: lee-norm-optimal-test
seed: 2008
rig: lee2008-12bit
trajectory: {kind: sine, frequency_hz: 10.0, stroke_um: 32.0, offset_um: 0.0, cycles: 2}
iterations: 5
controller:
  law: norm_optimal
  r: 0.001
  q: [[0.0, 1.0], [0.1, 2.0]]
  model: {b: [0.0, -0.0823, -0.0068, 0.0564], a: [1.0, -0.873]}
  constraints: {command_v: [-0.5, 2.0], slew_v_per_s: 60.0}
"""

#: the one host-dependent number a norm_optimal run records
_HOST = "solver_time_s"


def _iteration(path, i):
    from ilcrun.runfile import iteration_path

    with h5py.File(iteration_path(path, i), "r") as f:
        out = {k: f[k][()].tobytes() for k in ("t", "r", "u", "u_ff", "y", "e")}
        out.update({f"state/{k}": f["state"][k][()].tobytes() for k in f["state"] if k != _HOST})
        out.update({f"attr/{k}": np.asarray(v).tobytes() for k, v in f.attrs.items()
                    if k not in ("run_id", _HOST)})
    return out


def test_a_resumed_constrained_run_equals_the_uninterrupted_one(tmp_path):
    """Bit-identical iterations and law state (ADMM's warm start included), the solver's wall time
    aside; the constrained run never clips at the driver."""
    from ilcrun import load_config, open_run, resume_experiment, run_experiment

    (tmp_path / "c.yaml").write_text(_CONFIG)
    cfg = load_config(tmp_path / "c.yaml")
    full = run_experiment(cfg, tmp_path / "full.h5").path
    part = run_experiment(cfg, tmp_path / "part.h5").path
    for i in (5, 4, 3):
        os.remove(tmp_path / "part.h5.d" / f"{i:05d}.h5")
    with h5py.File(part, "a") as f:
        f.attrs["status"] = "aborted"
    resume_experiment(part)
    a, b = open_run(full), open_run(part)
    assert len(a.iterations) == len(b.iterations) == 6
    for i in range(6):
        assert _iteration(full, i) == _iteration(part, i), i
    for k in a.summary:
        if k != _HOST:
            assert np.asarray(a.summary[k]).tobytes() == np.asarray(b.summary[k]).tobytes(), k
    s = a.summary
    assert np.all(np.asarray(s["clipped"]) == 0) and np.all(np.asarray(s["saturated"]) == 0)
    assert np.max(s["at_command_bound"]) > 0 and np.max(s["at_slew_bound"]) > 0


def test_config_errors_are_one_line(tmp_path, cli):
    bad = _CONFIG.replace("q: [[0.0, 1.0], [0.1, 2.0]]", "q: [[0.1, 1.0]]")
    (tmp_path / "bad.yaml").write_text(bad)
    code, out, err = cli("experiment", tmp_path / "bad.yaml", "--out", tmp_path / "x.h5", "-q")
    assert code == 2 and "controller.q" in err and len(err.strip().splitlines()) == 1, err
    nomodel = _CONFIG.replace("  model: {b: [0.0, -0.0823, -0.0068, 0.0564], a: [1.0, -0.873]}\n", "")
    (tmp_path / "nomodel.yaml").write_text(nomodel)
    code, out, err = cli("experiment", tmp_path / "nomodel.yaml", "--out", tmp_path / "y.h5", "-q")
    assert code == 2 and "controller.model" in err and len(err.strip().splitlines()) == 1, err


def _feng():
    import yaml

    prof = yaml.safe_load((ROOT / "drivers" / "feng2017-p561-pci6289.yaml").read_text())
    return process_model(prof["model"], prof["model"]["feedback"], 2500.0)


def test_on_the_feng_axis_the_update_equals_the_dense_solution():
    """S P of eq. 28-29 has poles near |z| = 0.996 and a zero at z = 1 (the integrator of C_fb):
    the ill-conditioned case (dense system condition ~1e6), unconstrained and with command bounds."""
    sys = _feng()
    N = 1500
    t = np.arange(N) / 2500.0
    e, u = 0.8 * np.sin(2 * np.pi * 10 * t) - 0.2, np.zeros(N)
    imp = np.zeros(N)
    imp[0] = 1.0
    G = toeplitz(lifted_apply(sys, imp), np.zeros(N))
    r = 1e-4
    dense = np.linalg.solve(G.T @ G + r * np.eye(N), G.T @ e)
    free = norm_optimal_step(sys, e, u, q=1.0, r=r)
    assert rel(free, dense) < 1e-9
    lo, hi = np.quantile(free, [0.1, 0.9])
    got, info = constrained_step(sys, e, u, q=1.0, r=r, command_v=(lo, hi))
    assert info["status"] == "solved" and info["kkt_violation"] <= 1e-8


def test_a_basis_run_on_the_feng_rig(tmp_path):
    from ilcrun import load_config, open_run, run_experiment

    (tmp_path / "b.yaml").write_text("""
name: feng-no-basis
seed: 2017
rig: feng2017-p561-pci6289
trajectory: {kind: triangle, frequency_hz: 20.0, stroke_um: 2.0, offset_um: 0.0, cycles: 4}
iterations: 3
controller:
  law: norm_optimal
  r: 0.0001
  basis: {kind: fourier, n_functions: 41}
  constraints: {enabled: false}
""")
    res = run_experiment(load_config(tmp_path / "b.yaml"), tmp_path / "b.h5")
    run = open_run(res.path)
    assert np.all(np.asarray(run.summary["solver_status"]) == 3)
    rms = np.asarray(run.summary["rms_pct"])
    assert rms[-1] < rms[0]
    with h5py.File(f"{res.path}.d/00002.h5") as f:
        assert f["state"]["theta"].shape == (41,)
