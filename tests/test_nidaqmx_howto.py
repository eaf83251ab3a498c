"""The NI-DAQmx part of docs/howto/hardware.md, played as a reader would, against the card double.

Each command runs as its own ``ilcrun`` process; ``tests/nidaqmx_site/sitecustomize.py`` puts the
card double (over Lee 2008's simulated chain) under the real nidaqmx package in that process.
"""

from __future__ import annotations

import re

from conftest import ROOT
from test_howto import play

PAGE = ROOT / "docs" / "howto" / "hardware.md"


def ni_section() -> str:
    """The page's '## NI-DAQmx' section (up to the next '## ' heading)."""
    text = PAGE.read_text()
    m = re.search(r"^## NI-DAQmx.*?(?=^## |\Z)", text, flags=re.S | re.M)
    assert m, "docs/howto/hardware.md has no '## NI-DAQmx' section"
    return m.group(0)


def test_the_hardware_howto_runs_against_the_card_double(tmp_path, monkeypatch):
    from ilcrun import open_run

    page = tmp_path / "ni.md"
    page.write_text(ni_section())
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.setenv("ILCRUN_CARD_DOUBLE", "lee2008-12bit")
    ran = play(page, work, pythonpath=[ROOT / "tests" / "nidaqmx_site"])
    assert [c.split()[2] for c, _ in ran] == ["validate", "validate", "identify", "experiment"]
    run = open_run(work / "runs" / "lee-scilc-sp.h5")
    assert run.status == "converged" and run.rig["driver"] == "nidaqmx"
