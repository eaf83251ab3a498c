import json
import subprocess
import sys

from conftest import CONFIGS, ROOT


def test_experiment_and_inspect(tmp_path, cli):
    out = tmp_path / "run.h5"
    code, stdout, err = cli("experiment", CONFIGS / "lee2008-scilc-bsn.yaml", "--out", out,
                            "--set", "iterations=5", "-q")
    assert code == 0, err
    assert "status" in stdout and "noise floor" in stdout
    code, stdout, _ = cli("inspect", out, "--json")
    data = json.loads(stdout)
    assert code == 0 and len(data["summary"]["rms_pct"]) == 6
    code, stdout, _ = cli("inspect", out)
    assert code == 0 and "RMS um" in stdout


def test_diverged_exit_code(tmp_path, cli):
    code, stdout, _ = cli("experiment", CONFIGS / "lee2008-cite-bsn.yaml", "--out", tmp_path / "c.h5", "-q")
    assert code == 1 and "diverged" in stdout


def test_inspect_bad_file(tmp_path, cli):
    p = tmp_path / "x.h5"
    p.write_text("not hdf5")
    code, _, err = cli("inspect", p)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_drivers_lists_rigs(cli):
    code, out, _ = cli("drivers", "--json")
    data = json.loads(out)
    assert code == 0 and "sim" in data["drivers"] and "lee2008-12bit" in data["rigs"]


def test_python_dash_m_and_version():
    r = subprocess.run([sys.executable, "-m", "ilcrun", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and "ilcrun" in r.stdout
