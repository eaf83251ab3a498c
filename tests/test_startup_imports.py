"""Commands that never filter do not import scipy's subpackages (``import scipy.signal`` alone
takes about a second): ilcrun imports them inside the functions that use them. A run of a compiled
kernel also has what numba imports itself (``scipy.linalg``, for its BLAS check)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LEE = ROOT / "configs" / "lee2008-scilc-bsn.yaml"
SUBPACKAGES = ("signal", "ndimage", "linalg", "optimize", "interpolate", "fft", "stats", "sparse", "special")


def _scipy_subpackages(argv, cwd):
    """The scipy subpackages ``python -X importtime ARGV`` imports (its exit code checked), and all its modules."""
    out = subprocess.run([sys.executable, "-X", "importtime", *argv], capture_output=True,
                         text=True, cwd=cwd, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert out.returncode == 0, out.stderr[-2000:]
    modules = {line.rsplit("|", 1)[-1].strip() for line in out.stderr.splitlines() if line.startswith("import time:")}
    return sorted(m for m in modules if m.split(".")[:2][-1] in SUBPACKAGES and m.startswith("scipy.")), modules


def scipy_subpackages_imported(args, cwd):
    """The scipy subpackages ``python -X importtime -m ilcrun *args`` imports (its exit code checked)."""
    found, modules = _scipy_subpackages(["-m", "ilcrun", *args], cwd)
    assert "ilcrun.cli" in modules        # the report is read as it is written
    return found


@pytest.fixture(scope="module")
def numbas_own(tmp_path_factory):
    """The scipy subpackages numba imports itself when it runs a compiled function (its BLAS check
    imports ``scipy.linalg.cython_blas``): every run of a compiled kernel pays for these."""
    found, _ = _scipy_subpackages(["-c", "import numba; numba.njit(lambda x: x + 1)(1)"], tmp_path_factory.mktemp("nb"))
    return found


@pytest.fixture(scope="module")
def lee_experiment(tmp_path_factory):
    """``ilcrun experiment lee2008-scilc-bsn`` (three iterations): its run file and the subpackages it imported."""
    path = tmp_path_factory.mktemp("lee") / "lee.h5"
    imported = scipy_subpackages_imported(["experiment", str(LEE), "--out", str(path), "--set", "iterations=3", "-q"],
                                          path.parent)
    return path, imported


def test_the_lee_experiment_imports_no_scipy_subpackage_but_numbas_own(lee_experiment, numbas_own):
    assert set(lee_experiment[1]) <= set(numbas_own)
    assert not any(m.startswith(("scipy.signal", "scipy.ndimage")) for m in lee_experiment[1])


@pytest.mark.parametrize("args", [["--help"], ["validate", str(LEE)], ["inspect", "RUN"]],
                         ids=["help", "validate", "inspect"])
def test_commands_that_do_not_filter_import_no_scipy_subpackage(lee_experiment, args):
    run = lee_experiment[0]
    assert scipy_subpackages_imported([str(run) if a == "RUN" else a for a in args], run.parent) == []


def test_the_check_sees_a_command_that_filters(tmp_path):
    """The same check on a run that filters (Feng's C4 law, an LTV Q-filter) finds scipy.signal."""
    cfg = ROOT / "configs" / "feng2017-c4.yaml"
    assert "scipy.signal" in scipy_subpackages_imported(
        ["experiment", str(cfg), "--out", str(tmp_path / "c4.h5"), "--set", "iterations=1", "-q"], tmp_path)
