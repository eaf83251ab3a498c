"""The ready norm-optimal configs: the constrained Lee run never clips, the free one does; the Feng run
converges with the weights the design command chose and diverges without s, as it predicts."""

import json

import pytest

from conftest import ROOT

LEE = ROOT / "configs" / "norm-optimal-lee2008-constrained.yaml"
FENG = ROOT / "configs" / "norm-optimal-feng2017.yaml"


def _summary(cli, run):
    code, out, err = cli("inspect", run, "--json")
    assert code == 0, err
    return json.loads(out)["summary"]


def test_constrained_lee_config_never_clips_and_the_free_update_does(tmp_path, cli):
    code, _, err = cli("experiment", LEE, "--out", tmp_path / "c.h5", "--set", "iterations=4", "-q")
    assert code == 0, err
    s = _summary(cli, tmp_path / "c.h5")
    assert len(s["clipped"]) == 5
    assert all(n == 0 for n in s["clipped"]) and all(n == 0 for n in s["saturated"])
    assert max(s["at_command_bound"]) > 0            # the bound is active: the constraint does something
    assert set(s["solver_status"][1:]) <= {1.0}       # solved (polished, KKT-checked)
    code, _, err = cli("experiment", LEE, "--out", tmp_path / "u.h5", "--set", "iterations=4", "-q",
                       "--set", "controller.constraints.enabled=false")
    assert code == 0, err
    free = _summary(cli, tmp_path / "u.h5")
    assert free["clipped"][0] == 0 and all(n > 0 for n in free["clipped"][1:])
    assert free["rms_um"][-1] > s["rms_um"][-1]      # learning against a clipped input does worse


@pytest.mark.parametrize("s_weight, diverges", [(None, False), ("0", True)])
def test_feng_config_weights_converge_and_no_input_weight_diverges(tmp_path, cli, s_weight, diverges):
    extra = ["--set", f"controller.s={s_weight}"] if s_weight is not None else []
    code, out, err = cli("experiment", FENG, "--out", tmp_path / "f.h5", "--set", "iterations=6", "-q", *extra)
    assert code == (1 if diverges else 0), err
    s = _summary(cli, tmp_path / "f.h5")
    if diverges:   # the unmodelled 924 Hz mode lies outside the s = 0 margin (design norm-optimal --against-chain)
        assert "status   diverged" in out
    else:
        assert "status   completed" in out and len(s["rms_um"]) == 7
        assert s["rms_um"][6] < 0.05 * s["rms_um"][0]


def _page_row(page: str, label: str):
    import re

    text = (ROOT / "docs" / "reproductions" / page).read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith(f"| {label} |"))
    return [[float(x) for x in re.findall(r"\d+\.?\d*", c)] for c in row.strip("|").split("|")[1:]]


@pytest.mark.parametrize("label, extra", [
    ("norm_optimal, r = 1e-4, s = 0.01", []),
    ("norm_optimal, Fourier basis (121), s = 0",
     ["--set", "controller.s=0", "--set", "controller.basis.kind=fourier", "--set", "controller.basis.n_functions=121"]),
])
def test_feng_page_rows_are_what_the_runs_give(tmp_path, cli, label, extra):
    code, _, err = cli("experiment", FENG, "--out", tmp_path / "f.h5", "-q", *extra)
    assert code == 0, err
    s = _summary(cli, tmp_path / "f.h5")
    rms, mx = [1000 * x for x in s["rms_um"]], [1000 * x for x in s["max_um"]]
    got = [[rms[11]], [rms[21]], [rms[20], mx[20]], [rms[30], mx[30]]]
    for shown, value in zip(_page_row("feng2017.md", label), got):
        assert shown == pytest.approx(value, rel=0.10), (label, shown, value)


def test_lee_page_rows_are_what_the_runs_give(tmp_path, cli):
    rows = {}
    for name, extra in (("constrained", []), ("constraints removed", ["--set", "controller.constraints.enabled=false"])):
        code, _, err = cli("experiment", LEE, "--out", tmp_path / f"{len(rows)}.h5", "-q", *extra)
        assert code == 0, err
        rows[name] = _summary(cli, tmp_path / f"{len(rows)}.h5")
    c, u = rows["constrained"], rows["constraints removed"]
    assert not any(c["clipped"]) and not any(c["saturated"]) and not any(u["saturated"])
    assert u["clipped"] == [0] + [2] * 6 + [3] * 14
    assert _page_row("lee2008.md", "constrained")[-1] == pytest.approx([c["rms_um"][1], c["rms_um"][20]], rel=0.1)
    assert _page_row("lee2008.md", "constraints removed")[-1] == pytest.approx([u["rms_um"][1], u["rms_um"][20]],
                                                                               rel=0.1)
