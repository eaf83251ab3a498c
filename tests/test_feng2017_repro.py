"""Qualitative reproduction of Feng 2017 Tables I-II and Fig. 13 on the simulated rig (C1-C4, 31 iterations)."""

import h5py
import numpy as np
import pytest

from ilcrun import load_config, open_run, run_experiment

from conftest import CONFIGS


@pytest.fixture(scope="module")
def feng_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("feng")
    return {c: open_run(run_experiment(load_config(CONFIGS / f"feng2017-{c}.yaml"), d / f"{c}.h5").path)
            for c in ("c1", "c2", "c3", "c4")}


def test_schedule_of_fig11_is_recorded(feng_runs):
    for run in feng_runs.values():
        assert list(run.summary["reference_id"]) == [0] * 11 + [1] * 10 + [2] * 10
    r = feng_runs["c1"]
    r1, r2, r3 = (r.iterations[i].r_um for i in (0, 11, 21))
    np.testing.assert_allclose(r2[25:], r1[:-25])          # 0.01 s at 2.5 kHz
    np.testing.assert_allclose(r3, 0.75 * r1)
    assert r1.max() == pytest.approx(2.0, abs=0.02) and r1.size == 500    # peaks fall between samples


@pytest.mark.parametrize("i", [11, 21])
def test_projection_laws_are_insensitive_to_reference_changes(feng_runs, i):
    """Table I: at the reference changes C3 and C4 keep the RMS error >= 10x below C1's."""
    rms = {c: run.summary["rms_um"][i] for c, run in feng_runs.items()}
    assert rms["c3"] * 10 <= rms["c1"] and rms["c4"] * 10 <= rms["c1"]


def test_frequency_ilc_learns_each_reference(feng_runs):
    s = feng_runs["c1"].summary["rms_um"]
    assert s[10] < 0.15 * s[0] and s[20] < 0.1 * s[11] and s[30] < 0.1 * s[21]


def test_every_run_records_the_watchdog_verdict(feng_runs):
    for run in feng_runs.values():
        assert run.status in ("completed", "converged", "diverged")
        assert "stop_reason" in run.attrs
        assert len(run.iterations) == 31 or run.status == "diverged"


def test_c4_records_its_wavelet_locations_per_iteration(feng_runs):
    run = feng_runs["c4"]
    with h5py.File(run.path) as f:
        for i in range(31):
            st = f[f"iterations/{i:05d}/state"]
            loc, om = st["hf_locations"][:], st["bandwidth_hz"][:]
            assert 1 <= loc.size <= 5 and np.all((loc >= 0) & (loc < 500))
            assert om.shape == (500,) and om.min() >= 100 - 1e-9 and om.max() <= 250 + 1e-9
            assert np.all(om[loc] > 175)                      # omega_h at the located regions


def test_ltv_q_filter_lowers_the_max_error_once_converged_on_r2(feng_runs):
    """Table II, r2: with the wavelet LTV Q-filter (C4) the MAX error is below the fixed
    120 Hz Q (C3) once both have converged on the delayed reference (iterations 17-20)."""
    c3, c4 = feng_runs["c3"].summary["max_um"], feng_runs["c4"].summary["max_um"]
    assert np.all(c4[17:21] < c3[17:21])


def test_reproduction_page_table_is_what_the_runs_give(feng_runs):
    """The Feng 2017 table of docs/reproductions/feng2017.md (from studies/feng2017_tables.py) holds
    the numbers these runs give, within 10 % (another CPU or numpy build moves the last bits of a
    long simulation)."""
    import re

    from conftest import ROOT

    page = (ROOT / "docs" / "reproductions" / "feng2017.md").read_text()
    head = "| | C1 | C2 | C3 | C4 |"
    rows = page[page.index(head):].split("\n\n", 1)[0].splitlines()[2:]
    assert len(rows) == 4
    for row in rows:
        label, *cells = [c.strip() for c in row.strip("|").split("|")]
        i = int(re.search(r"iteration (\d+)", label).group(1))
        keys = ["rms_um", "max_um"] if "RMS / MAX" in label else ["rms_um"]
        for c, cell in zip(("c1", "c2", "c3", "c4"), cells):
            shown = [float(x) for x in re.findall(r"[\d.]+", re.sub(r"\[.*?\]", "", cell))]
            got = [1000 * feng_runs[c].summary[k][i] for k in keys]
            assert shown == pytest.approx(got, rel=0.10), (label, c, shown, got)
