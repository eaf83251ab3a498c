import h5py
import numpy as np
import pytest

from ilcrun import load_config, open_run, run_experiment

from conftest import CONFIGS


def test_scilc_reaches_the_noise_floor(lee_runs):
    """Lee 2008 Fig. 12a: SCILC converges to about the background noise (0.16 % vs 0.15 %)."""
    run = open_run(lee_runs["lee2008-scilc-bsn"])
    assert run.status in ("completed", "converged")
    s = run.summary
    assert len(run.iterations) == 51
    assert all(run.iterations[i].e.size == 500 for i in (0, 25, 50))
    floor = run.attrs["noise_floor_pct"]
    assert floor == pytest.approx(0.15, rel=0.03)
    first = int(np.argmax(s["rms_pct"] <= 2 * floor))
    assert s["rms_pct"][first] <= 2 * floor and first <= 10
    assert np.all(s["rms_pct"][first:] <= 2.5 * floor)


def test_cite_is_stopped_by_the_watchdog(lee_runs):
    """Lee 2008 Fig. 12c: CITE-ILC with the same gains first converges, then diverges."""
    run = open_run(lee_runs["lee2008-cite-bsn"])
    assert run.status == "diverged"
    assert "RMS" in run.attrs["stop_reason"]
    s = run.summary
    assert s["rms_pct"].min() < 0.1 * s["rms_pct"][0]          # it did learn first
    assert len(run.iterations) < 51


@pytest.mark.parametrize("name", ["lee2008-scilc-bsn", "lee2008-cite-bsn"])
def test_no_command_beyond_the_rig_limits(lee_runs, name):
    run = open_run(lee_runs[name])
    lo, hi = run.rig["limits"]["command_v"]
    for it in run.iterations:
        assert it.u.min() >= lo and it.u.max() <= hi


def test_same_seed_bit_identical(tmp_path, lee_runs):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=50"])
    again = run_experiment(cfg, tmp_path / "again.h5").path
    with h5py.File(lee_runs["lee2008-scilc-bsn"]) as a, h5py.File(again) as b:
        for i in range(51):
            for k in ("t", "r", "u", "u_ff", "y", "e"):
                key = f"iterations/{i:05d}/{k}"
                assert a[key][:].tobytes() == b[key][:].tobytes(), key


def test_other_seed_other_noise(tmp_path):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=1", "seed=7"])
    r = open_run(run_experiment(cfg, tmp_path / "s7.h5").path)
    cfg0 = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=1"])
    r0 = open_run(run_experiment(cfg0, tmp_path / "s0.h5").path)
    assert not np.array_equal(r.iterations[1].y, r0.iterations[1].y)


def test_multisine_scilc_converges(tmp_path):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn-multisine.yaml", ["iterations=15"])
    res = run_experiment(cfg, tmp_path / "ms.h5")
    run = open_run(res.path)
    assert run.summary["rms_pct"][-1] < 2.5 * run.attrs["noise_floor_pct"]


def test_p_type_open_loop_learns(tmp_path):
    text = (CONFIGS / "lee2008-scilc-bsn.yaml").read_text()
    text = text.replace("law: scilc", "law: p").replace("  feedback_gain: -5.0\n", "")
    (tmp_path / "p.yaml").write_text(text)
    cfg = load_config(tmp_path / "p.yaml", ["iterations=12", "controller.learning_gain=-3"])
    res = run_experiment(cfg, tmp_path / "p.h5")
    s = open_run(res.path).summary
    assert s["rms_pct"][-1] < 0.05 * s["rms_pct"][0]


def test_convergence_stop_rule(tmp_path):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["convergence.stop=true"])
    res = run_experiment(cfg, tmp_path / "c.h5")
    assert res.status == "converged" and res.iterations < 20


def test_watchdog_saturation_rule(tmp_path):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml",     # the whole stroke, a learning gain that overshoots
                      ["trajectory.offset_um=-8", "trajectory.stroke_um=48", "controller.learning_gain=-20",
                       "iterations=10"])
    res = run_experiment(cfg, tmp_path / "sat.h5")
    run = open_run(res.path)
    assert run.status == "diverged" and "clipped or saturated" in run.attrs["stop_reason"]
    lo, hi = run.rig["limits"]["command_v"]
    assert all(it.u.max() <= hi for it in run.iterations)


def test_schedule_changes_reference(tmp_path):
    cfg = load_config(CONFIGS / "lee2008-scilc-bsn.yaml", ["iterations=4"])
    cfg["schedule"] = [{"iteration": 2, "delay_s": 0.01, "scale": 0.5, "trajectory": None}]
    run = open_run(run_experiment(cfg, tmp_path / "sch.h5").path)
    assert list(run.summary["reference_id"]) == [0, 0, 1, 1, 1]
    r0, r2 = run.iterations[0].r_um, run.iterations[2].r_um
    np.testing.assert_allclose(r2[10:], 0.5 * r0[:-10])


def test_stored_config_text_is_pyyamls_safe_dump():
    """The config text a run stores (and a sweep hashes) does not depend on libyaml being present."""
    import yaml

    from ilcrun.runner import config_text

    for path in sorted(CONFIGS.glob("*.yaml")):
        cfg = load_config(path)
        public = {k: v for k, v in cfg.items() if not k.startswith("_")}
        assert config_text(cfg) == yaml.safe_dump(public, sort_keys=False), path.name
    odd = {"text": "é \u2013 'quoted' \"double\": yes", "tiny": 4.68e-17, "inf": float("inf"), "nan": float("nan"),
           "long": "x " * 200, "list": [1, 2.5, None, True], "nested": {"a": [{"b": -0.0}]}}
    assert config_text(odd) == yaml.safe_dump(odd, sort_keys=False)
