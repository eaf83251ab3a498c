import json
import subprocess
import sys

import pytest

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


def test_inspect_state_shows_what_the_law_chose(tmp_path, cli):
    import h5py
    import numpy as np

    out = tmp_path / "c4.h5"
    code, _, err = cli("experiment", CONFIGS / "feng2017-c4.yaml", "--out", out, "--set", "iterations=3", "-q")
    assert code == 0, err
    from ilcrun.runfile import iteration_dir

    with h5py.File(iteration_dir(out) / "00002.h5") as f:
        lead = int(f["state/fir_lead"][()].ravel()[0])
        loc = f["state/hf_locations"][:]
        bw = f["state/bandwidth_hz"][:]
    code, stdout, _ = cli("inspect", out, "--state")
    assert code == 0
    row = [ln for ln in stdout.splitlines() if ln.startswith("     2  ")][-1]
    assert f"fir_lead {lead} " in row and "hf_locations [" + " ".join(str(x) for x in loc) + "]" in row
    assert f"bandwidth_hz (500,) {bw.min():.6g} .. {bw.max():.6g}" in row
    code, stdout, _ = cli("inspect", out, "--state", "--json")
    st = json.loads(stdout)["state"]
    assert [s["iteration"] for s in st] == [0, 1, 2, 3]
    assert st[2]["state"]["fir_lead"] == lead and st[2]["state"]["hf_locations"] == loc.tolist()
    assert st[2]["state"]["bandwidth_hz"] == {"shape": [500], "min": float(np.min(bw)), "max": float(np.max(bw))}
    code, stdout, _ = cli("inspect", out)
    assert "fir_lead" not in stdout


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


@pytest.mark.parametrize("config, sets, says", [
    ("aarnoudse2019-walking-10s", ["controller.n_functions=1001"], "controller.n_functions: 1001 is out of range"),
    ("aarnoudse2019-walking-10s", ["drive.duration_s=1e9"], "drive.duration_s: 1e+09 is out of range"),
    ("aarnoudse2019-walking-10s", ["drive.duration_s=1e5"], "drive.duration_s: 100000 steps need more than"),
    ("aarnoudse2019-walking-basis", ["drive.steps=100000000"], "drive.steps: 100000000 is out of range"),
    ("aarnoudse2019-walking-basis", ["drive.steps=20000000"], "drive.steps: 20000000 steps need more than"),
    ("feng2017-c1", ["trajectory.frequency_hz=1e9"], "trajectory.frequency_hz: 1e+09 is out of range"),
    ("feng2017-c1", ["trajectory.frequency_hz=2000"], "trajectory: 2000 Hz is above half the sample rate"),
    ("feng2017-c1", ["trajectory.cycles=20000000"], "are 2.5e+09 samples at fs = 2500 Hz"),
    ("feng2017-c4", ["controller.wavelet=abc"], "controller.wavelet: 'abc' is not a discrete wavelet"),
    ("feng2017-c4", ["controller.detail_level=9"], "controller.detail_level: cD9 needs a DWT"),
    ("feng2017-c4", ["trajectory.frequency_hz=1000", "schedule=[]", "controller.fir_order=2",
                     "controller.fir_lead_samples=0"], "controller.dwt_levels: 4 levels of db1 need longer iterations"),
    ("feng2017-c4", ["trajectory.frequency_hz=1000", "schedule=[]"],
     "controller.fir_order: an FIR of order 10 with a preview of up to 20 samples needs records longer"),
    ("lee2008-scilc-bsn", ["controller.filter.half_width=100000000"], "controller.filter.half_width: 100000000 is out"),
    ("lee2008-scilc-bsn", ["controller.filter.half_width=1000000"], "the BSN support 2B + 1 = 2000001 is longer "
                                                                     "than the 500-sample record"),
    ("lee2008-scilc-bsn", ["trajectory.stroke_um=60"], "trajectory.stroke_um: the reference spans 0 to 60 um, beyond what"),
    ("lee2008-scilc-bsn", ["seed=18446744073709551616"], "seed: 18446744073709551616 is out of range"),
])
def test_records_and_laws_that_cannot_run_are_refused_before_the_run(cli, tmp_path, config, sets, says):
    """Sizes and settings a run cannot take are bad input (exit 2, one line, located), found
    before the first trial: no run file, no traceback, no memory error."""
    out = tmp_path / "r.h5"
    args = ["experiment", ROOT / "configs" / f"{config}.yaml", "--out", out]
    for s in sets:
        args += ["--set", s]
    code, _, err = cli(*args)
    assert code == 2 and len(err.strip().splitlines()) == 1 and says in err, err
    assert (f"{config}.yaml:" in err) or ("--set" in err)
    assert not out.exists()


def test_schedule_entries_and_set_options_that_cannot_run_are_located(cli, tmp_path):
    out = tmp_path / "r.h5"
    text = (ROOT / "configs" / "feng2017-c4.yaml").read_text()
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "{iteration: 11, delay_s: 0.01}" in t)
    for entry, says in (("{iteration: 11, delay_s: 0.2}", "schedule[0].delay_s: 0.2 s delays the reference past "
                                                           "the end of its 500-sample record (0.2 s)"),
                        ("{iteration: 11, trajectory: {kind: triangle, frequency_hz: 1e9, stroke_um: 2}}",
                         "schedule[0].trajectory.frequency_hz: 1e+09 is out of range"),
                        ("{iteration: 11, trajectory: {kind: triangle, frequency_hz: 0.001, stroke_um: 2, "
                         "cycles: 100000}}", "schedule[0].trajectory: 100000 cycles of 0.001 Hz are 2.5e+11")):
        cfg = tmp_path / "c.yaml"
        cfg.write_text(text.replace("{iteration: 11, delay_s: 0.01}", entry))
        code, _, err = cli("experiment", cfg, "--out", out)
        assert code == 2 and f"c.yaml:{line}: {says}" in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
    # a section an option makes up is located at that option, not in the file
    code, _, err = cli("experiment", ROOT / "configs" / "feng2017-c4.yaml", "--out", out, "--set", "controler.q_order=3")
    assert code == 2 and "--set controler.q_order=3: controler: unknown key 'controler'" in err
