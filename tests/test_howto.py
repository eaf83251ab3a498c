"""The how-tos' examples: a driver and a law written only from docs/howto/ run an experiment.

The page's blocks are played in order in an empty folder, as a reader would: a fenced
block that names a file (```` ```python toy_daq.py ````) is saved under that name,
every other ``python`` block runs, every ``$ ilcrun ...`` command runs as its own
process and must end with the exit code shown and print the lines shown (words and
whole numbers equal; decimals within 10 %).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

HOWTO = ROOT / "docs" / "howto"
DECIMAL = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _blocks(page: Path) -> list[tuple[str, str, str]]:
    """(language, file name or '', body) of the page's fenced blocks, in order."""
    return [(m.group(1), m.group(2) or "", m.group(3))
            for m in re.finditer(r"^```(\w+)(?: (\S+))?\n(.*?)^```$", page.read_text(), flags=re.S | re.M)]


def _same(shown: str, got: str) -> bool:
    a, b = DECIMAL.split(shown.rstrip()), DECIMAL.split(got.rstrip())
    x, y = DECIMAL.findall(shown), DECIMAL.findall(got)
    return a == b and len(x) == len(y) and all(
        abs(float(u) - float(v)) <= 0.1 * max(abs(float(u)), abs(float(v))) for u, v in zip(x, y))


def play(page: Path, folder: Path) -> list[tuple[str, subprocess.CompletedProcess]]:
    """Play a page's blocks in ``folder``; returns (command, process) of every command run."""
    ran = []
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for lang, name, body in _blocks(page):
        if name:
            (folder / name).write_text(body)
        elif lang == "python":
            old = os.getcwd()
            os.chdir(folder)
            try:
                exec(compile(body, str(page), "exec"), {"__name__": "howto"})
            finally:
                os.chdir(old)
        elif lang == "text" and body.startswith("$ ilcrun "):
            command, *shown = body.rstrip("\n").split("\n")
            want = int(shown.pop()[6:-1]) if shown and re.fullmatch(r"\(exit \d+\)", shown[-1]) else 0
            proc = subprocess.run([sys.executable, "-m", "ilcrun", *shlex.split(command)[2:]], cwd=folder,
                                  env=env, capture_output=True, text=True)
            got = (proc.stdout + (proc.stderr if want else "")).rstrip("\n").split("\n")
            assert proc.returncode == want, f"{command}: exit {proc.returncode}\n{proc.stdout}{proc.stderr}"
            assert len(got) == len(shown) and all(map(_same, shown, got)), f"{command} printed\n" + "\n".join(got)
            ran.append((command, proc))
    return ran


def test_a_driver_written_from_the_howto_runs_an_experiment(tmp_path, monkeypatch):
    from ilcrun import load_config, open_run
    from ilcrun.runner import prepare
    from test_driver_contract import check_driver

    ran = play(HOWTO / "new-driver.md", tmp_path)
    assert [c.split()[2] for c, _ in ran] == ["validate", "experiment", "experiment"]
    run = open_run(tmp_path / "runs" / "toy-scilc.h5")
    assert run.status == "completed" and len(run.summary["iteration"]) == 11
    assert run.summary["rms_pct"][-1] < 0.01 * run.summary["rms_pct"][0]
    # the refused run: one line on stderr, exit 2, and no run file
    refused = ran[2][1]
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert "cannot" in refused.stderr and "Traceback" not in refused.stderr
    assert not (tmp_path / "runs" / "refused.h5").exists()
    assert not (tmp_path / "runs" / "refused.h5.d").exists()
    # the same driver, in this process, keeps the contract every built-in driver keeps
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    cfg = load_config("toy-experiment.yaml")
    from ilcrun.drivers.profile import load_profile

    profile, _ = load_profile(cfg["_rig_path"])
    tr = check_driver(profile, prepare(cfg, profile).tasks.task(0))
    assert np.all(tr.y == 0.0)                        # zero command, rig at rest: nothing moves


def test_a_law_written_from_the_howto_runs_an_experiment(tmp_path):
    from ilcrun import open_run

    (tmp_path / "configs").symlink_to(ROOT / "configs")
    ran = play(HOWTO / "new-law.md", tmp_path)
    assert [c.split()[2] for c, _ in ran] == ["experiment", "validate"]
    run = open_run(tmp_path / "runs" / "forgetting-p.h5")
    assert run.attrs["law"] == "forgetting_p"
    rms = run.summary["rms_pct"]
    assert rms[-1] < 0.05 * rms[0]


def test_a_driver_that_cannot_close_a_loop_is_refused_for_scilc_with_feedback(tmp_path, cli):
    """The stepper runs open loop: SCILC with a feedback gain on it ends with exit 2 and one line
    naming the config key, before any run file exists; validate refuses it the same way."""
    config = str(ROOT / "configs" / "lee2008-scilc-bsn.yaml")
    out = tmp_path / "runs" / "scilc.h5"
    code, _, err = cli("experiment", config, "--set", "rig=piezo-stepper", "--out", out)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "lee2008-scilc-bsn.yaml:" in err and "controller.feedback_gain" in err and "'stepper' cannot" in err
    assert not out.parent.exists()
    code, _, err = cli("validate", config, "--set", "rig=piezo-stepper")
    assert code == 2 and "'stepper' cannot" in err
    # without the feedback gain the law asks for no in-trial feedback: nothing to refuse
    code, _, err = cli("validate", config, "--set", "rig=piezo-stepper", "--set", "controller.feedback_gain=0")
    assert code == 0, err
