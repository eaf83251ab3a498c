"""``ilcrun report``: one self-contained HTML page of runs and sweep folders (ilcrun.report_page)."""

from __future__ import annotations

import base64
import io
import re
from html.parser import HTMLParser

import numpy as np
import pytest

from conftest import CONFIGS

VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}
PNG = b"\x89PNG\r\n\x1a\n"


class Page(HTMLParser):
    """The page's structure: every tag closed in order, the sections (by class) and the images."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.sections: list[str] = []
        self.ids: list[str] = []
        self.images: list[str] = []
        self.external: list[str] = []
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.append(a["id"])
        if tag == "section":
            self.sections.append(a.get("class", ""))
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag in ("script", "link", "iframe") or (tag == "img" and not a.get("src", "").startswith("data:")):
            self.external.append(tag)
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else 'nothing'}>")
            return
        self.stack.pop()


def decoded_images(page: Page) -> list:
    """Every embedded image as a decoded array; asserts it is a base64 PNG."""
    from matplotlib.image import imread

    out = []
    for src in page.images:
        head, _, data = src.partition(",")
        assert head == "data:image/png;base64", head[:40]
        raw = base64.b64decode(data, validate=True)
        assert raw.startswith(PNG)
        img = imread(io.BytesIO(raw), format="png")
        assert img.ndim == 3 and min(img.shape[:2]) > 50
        out.append(img)
    return out


def well_formed(text: str) -> Page:
    assert text.startswith("<!DOCTYPE html>")
    page = Page(text)
    assert not page.errors, page.errors[:5]
    assert not page.stack, f"unclosed: {page.stack}"
    assert not page.external, "the page must stand alone"
    assert len(page.ids) == len(set(page.ids)), "ids must be unique"
    return page


RUN_SECTIONS = ["status", "rig", "config", "convergence", "errors", "state", "design"]


def _run(tmp_path_factory, name, *overrides):
    from ilcrun import load_config, run_experiment

    cfg = load_config(CONFIGS / f"{name}.yaml", list(overrides))
    return run_experiment(cfg, tmp_path_factory.mktemp("report") / f"{name}.h5").path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Short runs of a Lee, a Feng and a stepper experiment."""
    return {
        "lee": _run(tmp_path_factory, "lee2008-scilc-bsn", "iterations=3"),
        "feng": _run(tmp_path_factory, "feng2017-c3", "iterations=3"),
        "feng-ltv": _run(tmp_path_factory, "feng2017-c4", "iterations=1"),
        "stepper": _run(tmp_path_factory, "aarnoudse2019-walking-10s", "iterations=2", "drive.duration_s=0.5",
                        "drive.iterations_per_frequency=1"),
    }


@pytest.fixture(scope="module")
def pages(runs, tmp_path_factory):
    """The page of one run, written once per run (``(ReportPage, path)``)."""
    from ilcrun import lab_report

    made = {}

    def page(which):
        if which not in made:
            out = tmp_path_factory.mktemp("pages") / "sub" / "page.html"
            made[which] = (lab_report(runs[which], out), out)
        return made[which]

    return page


@pytest.mark.parametrize("which, checks", [
    ("lee", ["convergence bandwidth f_b(a)", "eq. (35)", "min f_b", "holds"]),
    ("feng", ["||Q (1 - L S P)||_inf", "eq. (5)", "LTI Q 120 Hz"]),
    ("feng-ltv", ["sigma_max(Q_LTV (I - L S P))", "eq. (27)", "whole record", "40 samples at each end left out"]),
    ("stepper", ["No design check of this tool applies to the law alpha_basis"]),
])
def test_one_run_has_every_section_and_embedded_figures(runs, pages, which, checks):
    from ilcrun import open_run

    rep, out = pages(which)
    text = out.read_text(encoding="utf-8")
    assert text == rep.html
    page = well_formed(text)
    assert page.sections == RUN_SECTIONS
    run = open_run(runs[which])
    n = len(run.iterations)
    best = int(np.nanargmin(run.summary["rms_pct"]))
    shown = sorted({0, best, n - 1})
    # the iterations analysed: first, best and last, each with its WVD and DWT figures
    assert [int(i.rsplit("-it", 1)[1]) for i in page.ids if "-it" in i] == shown
    images = decoded_images(page)
    per_iteration = 3                                    # WVD, DWT detail coefficients, DWT modulus maxima
    design = {"lee": 2, "feng": 1, "feng-ltv": 2, "stepper": 0}[which]
    assert len(images) == 1 + per_iteration * len(shown) + design
    for needle in checks:
        assert needle in text.replace("&lt;", "<").replace("&#x27;", "'"), needle
    # the config and the rig as recorded, the status and the law's state
    assert run.config_text.splitlines()[1].strip() in text
    assert f'class="status-{run.status}"' in text
    assert f"after iteration {n - 1}" in text
    assert run.rig["name"] in text
    assert "Limits" in text


def test_several_runs_give_a_comparison(runs, tmp_path):
    from ilcrun import lab_report

    rep = lab_report([runs["lee"], runs["feng"]], tmp_path / "two.html")
    page = well_formed(rep.html)
    assert page.sections == ["comparison"] + RUN_SECTIONS * 2
    comparison = rep.html.split('class="comparison"', 1)[1].split("</section>", 1)[0]
    assert "lee2008-scilc-bsn" in comparison and "feng2017-c3" in comparison
    assert comparison.count("<img ") == 1
    decoded_images(page)


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    from ilcrun import run_sweep
    from ilcrun.sweep import load_sweep

    d = tmp_path_factory.mktemp("sweep")
    spec = d / "s.yaml"
    spec.write_text("""\
name: tiny
base:
  seed: 3
  rig: lee2008-12bit
  trajectory: {kind: sine, frequency_hz: 10, stroke_um: 32, cycles: 2}
  iterations: 2
  controller: {law: scilc, learning_gain: -5, feedback_gain: -5, filter: {kind: bsn, half_width: 4}}
grid:
  controller.filter.half_width: [3, 5]
""")
    run_sweep(load_sweep(spec), d / "out", jobs=1)
    return d / "out"


def test_a_sweep_folder_gives_the_sweep_section(sweep_dir, tmp_path):
    from ilcrun import lab_report

    rep = lab_report(sweep_dir, tmp_path / "sweep.html")
    page = well_formed(rep.html)
    assert page.sections == ["sweep"]
    table = rep.html.split('<table class="sweep">', 1)[1].split("</table>", 1)[0]
    assert "controller.filter.half_width" in table
    assert len(re.findall(r"<tr><td>\d+</td>", table)) == 2
    assert len(decoded_images(page)) == 1


def test_cli_writes_the_page(sweep_dir, tmp_path, cli):
    out = tmp_path / "r.html"
    code, stdout, err = cli("report", sweep_dir, "--out", out, "--title", "lab book <entry>")
    assert code == 0, err
    assert stdout.startswith(f"wrote    {out}")
    page = well_formed(out.read_text())
    assert "<title>lab book &lt;entry&gt;</title>" in out.read_text()
    assert page.sections == ["sweep"]


@pytest.mark.parametrize("make, needle", [
    (lambda d: d / "missing.h5", "no run file or sweep folder at"),
    (lambda d: d, "neither a run file nor a sweep folder"),
    (lambda d: (d / "x.h5").write_text("not hdf5") and d / "x.h5", "is not a readable run file"),
])
def test_not_a_run_is_one_line_and_exit_2(tmp_path, cli, make, needle):
    code, stdout, err = cli("report", make(tmp_path), "--out", tmp_path / "r.html")
    assert code == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "r.html").exists()


def test_unwritable_page_is_exit_3_before_the_work(sweep_dir, tmp_path, cli):
    from ilcrun import lab_report
    from ilcrun.errors import EnvironmentProblem

    (tmp_path / "file").write_text("")
    code, _, err = cli("report", sweep_dir, "--out", tmp_path / "file" / "r.html")
    assert code == 3 and err.startswith("ilcrun: error: cannot write") and err.count("\n") == 1
    with pytest.raises(EnvironmentProblem, match="it is a folder"):
        lab_report(sweep_dir, tmp_path)


def test_the_same_run_gives_the_same_page(runs, pages):
    from ilcrun import lab_report

    def body(rep):
        return re.sub(r"<p>Written [^<]*</p>", "", rep.html)

    again = lab_report(runs["stepper"], None)
    assert again.path is None
    assert body(again) == body(pages("stepper")[0])
