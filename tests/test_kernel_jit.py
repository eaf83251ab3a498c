"""The compiled loop kernels equal their Python definitions (``.py_func``) bit for bit; numba's cache is used."""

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


@pytest.mark.parametrize("case", ["lee-p", "feng", "feng-hyst-slew", "feng-plays", "lee-unstable-saturating"])
def test_closed_loop_compiled_equals_python(case):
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
    y_py, u_py, c_py = _run(K.closed_loop_kernel.py_func, chain, cb, ca, u, r, noise)
    y_nb, u_nb, c_nb = _run(K.closed_loop_kernel, chain, cb, ca, u, r, noise)
    assert K.closed_loop_kernel.signatures        # really compiled
    assert np.array_equal(y_py, y_nb) and np.array_equal(u_py, u_nb)
    assert c_py == c_nb
    if case == "lee-unstable-saturating":
        assert c_py[0] > 0 and c_py[1] > 0


def test_bouc_wen_and_slew_compiled_equal_python():
    u, _, _ = _inputs(5000, 3.0, seed=1)
    h_py = np.empty_like(u)
    K.bouc_wen_kernel.py_func(u, 0.9, 0.4, 0.3, h_py)
    h_nb = np.empty_like(u)
    K.bouc_wen_kernel(u, 0.9, 0.4, 0.3, h_nb)
    assert np.all(np.isfinite(h_py)) and np.array_equal(h_nb, h_py)
    s_py = u.copy()
    K.slew_limit_kernel.py_func(s_py, 0.1, 0.05)
    s_nb = u.copy()
    K.slew_limit_kernel(s_nb, 0.1, 0.05)
    assert np.array_equal(s_py, s_nb)
    assert np.max(np.abs(np.diff(s_nb, prepend=0.1))) <= 0.05 + 1e-15


def test_play_hysteresis_compiled_equals_python_and_the_play_operators():
    u, _, _ = _inputs(5000, 3.0, seed=3)
    h_py, h_nb = np.empty_like(u), np.empty_like(u)
    K.play_hysteresis_kernel.py_func(u, PLAYS, h_py)
    K.play_hysteresis_kernel(u, PLAYS, h_nb)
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


_CACHE_PROBE = ("import sys, numpy as np\n"
                "from ilcrun.drivers import kernel as K\n"
                "K.limit_command(np.arange(5.0), -9.0, 9.0, 0.5)\n"
                "s = K.slew_limit_kernel.stats\n"
                "print('hits', sum(s.cache_hits.values()), 'misses', sum(s.cache_misses.values()), s.cache_path)\n")


def _probe(env, cwd):
    out = subprocess.run([sys.executable, "-c", _CACHE_PROBE], capture_output=True, text=True, cwd=cwd, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_a_second_process_loads_the_kernel_from_the_cache(tmp_path):
    """The first process compiles and saves the kernel; the next one loads it without compiling."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    first, second = _probe(env, tmp_path), _probe(env, tmp_path)
    assert "hits 0 misses 1" in first and "hits 1 misses 0" in second
    assert str(tmp_path / "cache") in second


def test_start_up_imports_no_compiler():
    """`ilcrun --help` and `--version` leave numba, scipy.signal and h5py unimported."""
    code = ("import sys\n"
            "from ilcrun.cli import main\n"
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


def test_bouc_wen_fast_commands_stay_bounded_and_slow_ones_are_unchanged():
    alpha, beta, gamma = 0.131, 2.0, 2.0            # the Feng 2017 rig's hysteresis
    t = np.arange(4000) / 2500.0
    fast = 2.0 * np.sin(2 * np.pi * 500.0 * t)      # 2 V at 500 Hz: (beta + gamma) |dv| up to 10
    for fn in (K.bouc_wen_kernel.py_func, K.bouc_wen_kernel):
        h = np.empty_like(fast)
        fn(fast, alpha, beta, gamma, h)
        # every sub-step moves h at most to its asymptote alpha / (beta + gamma) (dv, h of one sign)
        # or leaves it (opposite signs, beta = gamma): h never leaves [-a, a] with a = alpha / (beta + gamma)
        assert np.all(np.isfinite(h)) and np.max(np.abs(h)) <= alpha / (beta + gamma) + 1e-12
    slow = 0.6 * np.sin(2 * np.pi * 20.0 * t)      # (beta + gamma) |dv| <= 0.12: one step per sample
    h = np.empty_like(slow)
    K.bouc_wen_kernel(slow, alpha, beta, gamma, h)
    ref, hp, vp = np.empty_like(slow), 0.0, 0.0
    for n, v in enumerate(slow):
        dv = v - vp
        hp = hp + alpha * dv - beta * abs(dv) * hp - gamma * dv * abs(hp)
        ref[n], vp = hp, v
    assert np.array_equal(h, ref)
