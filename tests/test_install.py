"""A non-editable install, run from another directory, still finds the built-in rigs and configs."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT


@pytest.mark.slow
def test_non_editable_install_finds_profiles(tmp_path):
    target = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q",
                        "--target", str(target), str(ROOT)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"pip could not build the package here: {r.stderr.strip().splitlines()[-1:]}")
    env = dict(os.environ, PYTHONPATH=str(target))
    code = ("import ilcrun, ilcrun.drivers.profile as p, ilcrun.config as c; "
            "assert 'site' in ilcrun.__file__, ilcrun.__file__; "
            "print(sorted(p.builtin_profiles())); print(sorted(c.builtin_configs()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert "lee2008-12bit" in out.stdout and "lee2008-scilc-bsn" in out.stdout
    run = subprocess.run([sys.executable, "-m", "ilcrun", "experiment", "--set", "iterations=2", "-q",
                          "--out", str(tmp_path / "r.h5")], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr
