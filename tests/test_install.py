"""A non-editable install from pyproject.toml alone, run from another directory, finds the built-in rigs and
configs, runs, and keeps numba's cache beside the installed sources."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT


@pytest.mark.slow
def test_non_editable_install_finds_profiles(tmp_path):
    target = tmp_path / "site"
    # pyproject.toml alone builds it (no compiled extension, no build step of its own)
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q",
                        "--target", str(target), str(ROOT)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not list(target.glob("ilcrun/*.so"))
    env = dict(os.environ, PYTHONPATH=str(target))
    env.pop("NUMBA_CACHE_DIR", None)
    code = ("import ilcrun, ilcrun.drivers.profile as p, ilcrun.config as c; "
            "assert 'site' in ilcrun.__file__, ilcrun.__file__; "
            "print(sorted(p.builtin_profiles())); print(sorted(c.builtin_configs()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert "lee2008-12bit" in out.stdout and "lee2008-scilc-bsn" in out.stdout
    run = subprocess.run([sys.executable, "-m", "ilcrun", "experiment", "--set", "iterations=2", "-q",
                          "--out", str(tmp_path / "r.h5")], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr
    # numba cached the compiled trial beside the installed sources; the next process loads it
    assert list((target / "ilcrun" / "drivers" / "__pycache__").glob("kernel.closed_loop_kernel-*.nbi"))
    probe = ("from ilcrun.cli import main\n"
             "try:\n"
             "    main(['experiment', '--set', 'iterations=2', '-q', '--out', 'r2.h5'])\n"
             "except SystemExit as exc:\n"
             "    assert exc.code in (0, None), exc.code\n"
             "from ilcrun.drivers import kernel as K\n"
             "s = K.closed_loop_kernel.stats\n"
             "print('hits', sum(s.cache_hits.values()), 'misses', sum(s.cache_misses.values()))\n")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert "hits 1 misses 0" in out.stdout, out.stdout
