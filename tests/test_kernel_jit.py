"""The compiled loop kernels equal their pure-Python definitions bit for bit."""

import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from ilcrun.drivers import kernel as K
from ilcrun.drivers.profile import load_profile

# Feng 2017 eq. 28 (plant) and eq. 29 (feedback), in z^-1, 16-bit converters.
FENG_B = [0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417]
FENG_A = [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]
FENG_CB = [0.05239, -0.03764, -0.03892, 0.05112]
FENG_CA = [1.0, -2.355, 2.226, -0.871]


def _lee_chain():
    prof, _ = load_profile(ROOT / "drivers" / "lee2008-12bit.yaml")
    return K.Chain.from_profile(prof)


PLAYS = K.hysteresis_vector({"kind": "prandtl_ishlinskii", "radii_v": [0.1, 0.4, 1.2], "weights": [0.1, 0.15, 0.2]})


def _feng_chain(hyst=False, slew=np.inf):
    vec = {False: np.zeros(4), True: np.array([1.0, 0.9, 0.4, 0.3]), "plays": PLAYS}[hyst]
    return K.Chain(b=np.array(FENG_B), a=np.array(FENG_A), dac_bits=16, dac_lo=-10.0, dac_hi=10.0,
                   adc_bits=16, adc_lo=-10.0, adc_hi=10.0, amp_gain=1.0, amp_lo=-10.0, amp_hi=10.0,
                   sensor_gain=1.0, sensor_offset=0.0, noise_rms=1e-3, cmd_lo=-10.0, cmd_hi=10.0,
                   slew_step=slew, hyst=vec)


def _inputs(n, amp, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    u = amp * np.sin(2 * np.pi * t / 97.0) + 0.3 * amp * rng.standard_normal(n)
    r = 0.5 * amp * np.sin(2 * np.pi * t / 131.0)
    return u, r, 1e-3 * rng.standard_normal(n)


def _run(fn, chain, cb, ca, u, r, noise):
    cb = np.asarray(cb, float)
    ca = np.asarray(ca, float)
    m = max(cb.size, ca.size)
    cb, ca = np.pad(cb, (0, m - cb.size)), np.pad(ca, (0, m - ca.size))
    y = np.empty_like(u)
    uo = np.empty_like(u)
    counts = fn(u, r, noise, chain.b, chain.a, cb, ca, K.kernel_params(chain), chain.hyst, y, uo)
    return y, uo, tuple(int(c) for c in counts)


def _ran_compiled(lazy, kernel_path, *args):
    """In the ahead-of-time run, the call with ``args`` takes the compiled module, not the JIT."""
    return kernel_path == "jit" or lazy.aot_function(*args) is not None


@pytest.mark.parametrize("case", ["lee-p", "feng", "feng-hyst-slew", "feng-plays", "lee-unstable-saturating"])
def test_closed_loop_compiled_equals_python(case, kernel_path):
    if case == "lee-p":
        chain, cb, ca, amp = _lee_chain(), [-5.0], [1.0], 2.0
    elif case == "feng":
        chain, cb, ca, amp = _feng_chain(), FENG_CB, FENG_CA, 1.0
    elif case == "feng-hyst-slew":
        chain, cb, ca, amp = _feng_chain(hyst=True, slew=0.05), FENG_CB, FENG_CA, 3.0
    elif case == "feng-plays":
        chain, cb, ca, amp = _feng_chain(hyst="plays"), FENG_CB, FENG_CA, 3.0
    else:  # a positive loop gain: the loop runs into every limit
        chain, cb, ca, amp = _lee_chain(), [40.0], [1.0], 4.0
    u, r, noise = _inputs(3000, amp)
    y_py, u_py, c_py = _run(K.closed_loop_kernel, chain, cb, ca, u, r, noise)
    y_nb, u_nb, c_nb = _run(K.closed_loop_jit.impl, chain, cb, ca, u, r, noise)
    z = np.zeros(3)
    assert _ran_compiled(K.closed_loop_jit, kernel_path, *([z] * 11))
    assert K.closed_loop_jit.py_func is K.closed_loop_kernel
    assert K.closed_loop_jit.impl is not K.closed_loop_kernel  # really compiled
    assert np.array_equal(y_py, y_nb) and np.array_equal(u_py, u_nb)
    assert c_py == c_nb
    if case == "lee-unstable-saturating":
        assert c_py[0] > 0 and c_py[1] > 0


def test_bouc_wen_and_slew_compiled_equal_python(kernel_path):
    u, _, _ = _inputs(5000, 3.0, seed=1)
    assert _ran_compiled(K.bouc_wen_jit, kernel_path, u, 0.9, 0.4, 0.3, u)
    assert _ran_compiled(K.slew_limit_jit, kernel_path, u, 0.1, 0.05)
    h_py = np.empty_like(u)
    K.bouc_wen_kernel(u, 0.9, 0.4, 0.3, h_py)
    h_nb = np.empty_like(u)
    K.bouc_wen_jit.impl(u, 0.9, 0.4, 0.3, h_nb)
    assert np.all(np.isfinite(h_py)) and np.array_equal(h_nb, h_py)
    s_py = u.copy()
    K.slew_limit_kernel(s_py, 0.1, 0.05)
    s_nb = u.copy()
    K.slew_limit_jit.impl(s_nb, 0.1, 0.05)
    assert np.array_equal(s_py, s_nb)
    assert np.max(np.abs(np.diff(s_nb, prepend=0.1))) <= 0.05 + 1e-15


def test_play_hysteresis_compiled_equals_python_and_the_play_operators(kernel_path):
    u, _, _ = _inputs(5000, 3.0, seed=3)
    assert _ran_compiled(K.play_hysteresis_jit, kernel_path, u, PLAYS, u)
    h_py, h_nb = np.empty_like(u), np.empty_like(u)
    K.play_hysteresis_kernel(u, PLAYS, h_py)
    K.play_hysteresis_jit.impl(u, PLAYS, h_nb)
    assert np.array_equal(h_py, h_nb)
    # the definition: w0 v + sum_i w_i p_i with the play operators started at 0
    r, w = PLAYS[3:6], PLAYS[6:9]
    p, ref = np.zeros(3), np.empty_like(u)
    for n, v in enumerate(u):
        p = np.minimum(np.maximum(p, v - r), v + r)
        ref[n] = PLAYS[2] * v + w @ p
    assert np.allclose(h_nb, ref, rtol=0, atol=1e-12)
    # below the smallest radius a reversal is answered linearly (gain w0), above it with a loop
    small = 2.0 + 0.09 * np.sin(np.linspace(0, 20 * np.pi, 4000))
    h = K.play_hysteresis(small, PLAYS)[1000:]
    assert np.allclose(np.diff(h), PLAYS[2] * np.diff(small[1000:]), rtol=0, atol=1e-12)
    big = 2.0 * np.sin(np.linspace(0, 4 * np.pi, 4000))
    h = K.play_hysteresis(big, PLAYS)
    up, down = (np.diff(big) > 0)[1999:], (np.diff(big) < 0)[1999:]
    x, y = big[2000:], h[2000:]
    assert np.max(np.abs(np.interp(0.0, np.sort(x[up]), y[up][np.argsort(x[up])])
                         - np.interp(0.0, np.sort(x[down]), y[down][np.argsort(x[down])]))) > 0.1


def test_open_loop_with_hysteresis_and_slew_uses_the_kernels():
    chain = _feng_chain(hyst=True, slew=0.05)
    u, _, noise = _inputs(2000, 3.0, seed=2)
    y, ua, clipped, _ = K.open_loop(chain, u, noise)
    lim = np.clip(u, chain.cmd_lo, chain.cmd_hi)
    K.slew_limit_kernel(lim, 0.0, 0.05)
    assert clipped == np.count_nonzero(lim != u)
    assert np.array_equal(ua, K.quantize(lim, 16, -10.0, 10.0))


@pytest.mark.slow
def test_uncacheable_location_still_runs(tmp_path):
    """No writable cache folder: the kernel compiles without a cache and gives the same result."""
    code = ("import numba.core.caching as c; c.CacheImpl._locator_classes = []\n"
            "import numpy as np\n"
            "from ilcrun.drivers import kernel as K\n"
            "h = K.bouc_wen(np.sin(np.arange(100) / 7.0), 0.9, 0.4, 0.3)\n"
            "ref = np.empty(100); K.bouc_wen_kernel(np.sin(np.arange(100) / 7.0), 0.9, 0.4, 0.3, ref)\n"
            "assert np.array_equal(h, ref)\n"
            "assert type(K.bouc_wen_jit.impl._cache).__name__ == 'NullCache'\n"
            "print('ok')\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), ILCRUN_JIT="always", ILCRUN_AOT="never")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout


@pytest.mark.slow
def test_cache_reused_from_a_non_editable_install(tmp_path):
    """Installed with pip (not editable), a second process loads the compiled kernel from the cache."""
    target = tmp_path / "site"
    # the JIT's cache is the subject: built without the ahead-of-time module
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(ROOT)],
                       capture_output=True, text=True, env=dict(os.environ, ILCRUN_AOT="never"))
    if r.returncode != 0:
        pytest.skip(f"pip could not build the package here: {r.stderr.strip().splitlines()[-1:]}")
    code = ("import numpy as np, ilcrun\n"
            "assert 'site' in ilcrun.__file__\n"
            "from ilcrun.drivers import kernel as K\n"
            "K.bouc_wen(np.sin(np.arange(100) / 7.0), 0.9, 0.4, 0.3)\n"
            "print('hits', sum(K.bouc_wen_jit.impl.stats.cache_hits.values()))\n")
    env = dict(os.environ, PYTHONPATH=str(target), ILCRUN_JIT="always", ILCRUN_AOT="never")
    env.pop("NUMBA_CACHE_DIR", None)
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
            for _ in range(2)]
    assert all(o.returncode == 0 for o in outs), [o.stderr for o in outs]
    assert "hits 0" in outs[0].stdout and "hits 1" in outs[1].stdout


def test_start_up_imports_no_compiler():
    """`ilcrun --help`, `--version` and importing the kernel module leave numba and scipy.signal unimported."""
    code = ("import sys\n"
            "from ilcrun.cli import main\n"
            "import ilcrun.drivers.kernel, ilcrun.drivers.sim, ilcrun.controllers.lee2008\n"
            "for args in (['--help'], ['--version']):\n"
            "    try:\n"
            "        main(args)\n"
            "    except SystemExit:\n"
            "        pass\n"
            "print('HEAVY', sorted(m for m in ('numba', 'scipy.signal', 'h5py') if m in sys.modules))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert "HEAVY []" in out.stdout, out.stdout[-300:]


def _double(x, out):
    for i in range(x.shape[0]):
        out[i] = 2.0 * x[i]


def test_small_jobs_run_python_then_the_compiled_kernel(monkeypatch):
    from ilcrun._jit import compiled

    monkeypatch.delenv("ILCRUN_JIT", raising=False)
    k = compiled(_double, python_budget=10)
    out = np.empty(8)
    k(np.ones(6), out[:6])
    k(np.ones(4), out[:4])
    assert k._impl is None                                # within the budget: no numba
    k(np.ones(8), out)                                    # over it: compiled from now on
    assert k._impl is not None and k._impl is not _double
    assert np.array_equal(out, np.full(8, 2.0))


def test_bouc_wen_fast_commands_stay_bounded_and_slow_ones_are_unchanged(kernel_path):
    alpha, beta, gamma = 0.131, 2.0, 2.0            # the Feng 2017 rig's hysteresis
    t = np.arange(4000) / 2500.0
    fast = 2.0 * np.sin(2 * np.pi * 500.0 * t)      # 2 V at 500 Hz: (beta + gamma) |dv| up to 10
    for fn in (K.bouc_wen_kernel, K.bouc_wen_jit.impl):
        h = np.empty_like(fast)
        fn(fast, alpha, beta, gamma, h)
        # every sub-step moves h at most to its asymptote alpha / (beta + gamma) (dv, h of one sign)
        # or leaves it (opposite signs, beta = gamma): h never leaves [-a, a] with a = alpha / (beta + gamma)
        assert np.all(np.isfinite(h)) and np.max(np.abs(h)) <= alpha / (beta + gamma) + 1e-12
    slow = 0.6 * np.sin(2 * np.pi * 20.0 * t)      # (beta + gamma) |dv| <= 0.12: one step per sample
    h = np.empty_like(slow)
    K.bouc_wen_jit.impl(slow, alpha, beta, gamma, h)
    ref, hp, vp = np.empty_like(slow), 0.0, 0.0
    for n, v in enumerate(slow):
        dv = v - vp
        hp = hp + alpha * dv - beta * abs(dv) * hp - gamma * dv * abs(hp)
        ref[n], vp = hp, v
    assert np.array_equal(h, ref)


def _iteration_arrays(path):
    import h5py

    out = {}
    with h5py.File(path) as f:
        for name in f["iterations"]:
            f[f"iterations/{name}"].visititems(
                lambda k, o: out.__setitem__(f"{name}/{k}", o[()].tobytes()) if hasattr(o, "dtype") else None)
    return out


@pytest.mark.parametrize("config, sets", [
    ("lee2008-scilc-bsn", ["trajectory.cycles=600", "iterations=2"]),   # 60 000 samples: compiled
    ("feng2017-c4", ["iterations=2"]),
    ("aarnoudse2019-walking-basis", ["iterations=2"]),
    ("aarnoudse2019-walking-grid", ["iterations=1"]),
])
def test_runs_on_the_ahead_of_time_kernels_equal_jit_runs(tmp_path, monkeypatch, aot_module, config, sets):
    from ilcrun import _jit, load_config, run_experiment

    monkeypatch.setenv("ILCRUN_JIT", "always")
    cfg = load_config(ROOT / "configs" / f"{config}.yaml", sets)
    got = {}
    try:
        for mode, module in (("jit", False), ("aot", aot_module)):
            _jit._AOT_MODULE = module
            for k in _jit.KERNELS:
                k._aot_funcs = None
            got[mode] = _iteration_arrays(run_experiment(cfg, tmp_path / f"{mode}.h5").path)
            used = [k.py_func.__name__ for k in _jit.KERNELS if k._aot_funcs]
            assert (mode == "jit") != bool(used)
    finally:
        _jit._AOT_MODULE = None
        for k in _jit.KERNELS:
            k._aot_funcs = None
    assert got["jit"].keys() == got["aot"].keys() and len(got["jit"]) > 10
    assert [k for k in got["jit"] if got["jit"][k] != got["aot"][k]] == []


def test_a_run_on_the_ahead_of_time_kernels_does_not_import_numba(tmp_path, aot_module):
    code = ("import importlib.util, sys\n"
            f"spec = importlib.util.spec_from_file_location('ilcrun._aot', {aot_module.__file__!r})\n"
            "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); sys.modules['ilcrun._aot'] = m\n"
            "from ilcrun.cli import main\n"
            "runs = (('lee2008-scilc-bsn', ['trajectory.cycles=600', 'iterations=1']),\n"
            "        ('aarnoudse2019-walking-basis', ['iterations=2']), ('feng2017-c4', ['iterations=3']),\n"
            "        ('feng2017-c1', ['iterations=3']), ('feng2017-fig10-open', ['iterations=1']))\n"
            "for cfg, sets in runs:\n"
            "    args = ['experiment', cfg, '--out', cfg + '.h5', '-q']\n"
            "    try:\n"
            "        main(args + [x for s in sets for x in ('--set', s)])\n"
            "    except SystemExit as exc:\n"
            "        assert exc.code in (0, None), exc.code\n"
            "print('NUMBA', 'numba' in sys.modules)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("ILCRUN_JIT", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "NUMBA False" in out.stdout


def test_a_changed_kernel_is_not_taken_from_an_older_build(aot_module):
    """A kernel whose Python definition differs from the one compiled runs on the JIT instead."""
    from ilcrun import _jit

    def slew_limit_kernel(out, u0, step):      # the name of a compiled kernel, another body
        for n in range(out.shape[0]):
            out[n] = min(max(out[n], u0 - step), u0 + step)

    saved = _jit._AOT_MODULE
    changed = _jit.compiled(slew_limit_kernel, aot=[("f8[::1]", "f8", "f8")])
    try:
        _jit._AOT_MODULE = aot_module
        K.slew_limit_jit._aot_funcs = None
        assert K.slew_limit_jit.aot_variants() and changed.aot_variants() == []
        x = np.linspace(-1.0, 1.0, 9)
        out = x.copy()
        changed(out, 0.0, 0.5)
        assert np.array_equal(out, np.clip(x, -0.5, 0.5))
    finally:
        _jit.KERNELS.remove(changed)
        _jit._AOT_MODULE = saved
        K.slew_limit_jit._aot_funcs = None
