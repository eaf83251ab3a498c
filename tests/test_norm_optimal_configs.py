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
