"""ilcrun design norm-optimal: the lifted rate against the dense norm, the margins against simulation."""

import json
import tracemalloc

import numpy as np
import pytest
import scipy.linalg as sl

from conftest import ROOT

from ilcrun.controllers.norm_optimal import lifted_apply, norm_optimal_step, process_model
from ilcrun.design import LEE2008_PLANT
from ilcrun.design.norm_optimal import frequency_margins, lifted_rate, norm_optimal_design, relative_degree


def lee_sys():
    return process_model({"b": list(LEE2008_PLANT[0]), "a": list(LEE2008_PLANT[1])}, None, 1000.0)


def random_sys(rng, order):
    """A random stable, strictly proper model of ``order`` poles (radius <= 0.95)."""
    poles = []
    while len(poles) < order:
        if order - len(poles) >= 2 and rng.random() < 0.5:
            z = 0.95 * np.sqrt(rng.random()) * np.exp(1j * np.pi * rng.random())
            poles += [z, np.conj(z)]
        else:
            poles.append(0.95 * (2 * rng.random() - 1))
    a = np.real(np.poly(poles))
    b = np.r_[0.0, rng.standard_normal(order)]
    return process_model({"b": list(b), "a": list(a)}, None, 1.0)


def dense_g(sys, n):
    imp = np.zeros(n)
    imp[0] = 1.0
    return sl.toeplitz(lifted_apply(sys, imp), np.zeros(n))


def dense_rate(sys, n, q, r, s):
    """||L|| = ||r (q G' G'^T + r + s)^-1||, G' the rows of G the input reaches (dense, test only)."""
    g = dense_g(sys, n)[relative_degree(sys):]
    lam = np.linalg.eigvalsh(r * np.linalg.inv(q * g @ g.T + (r + s) * np.eye(g.shape[0])))
    return lam.max()


@pytest.mark.parametrize("seed", range(6))
def test_lifted_rate_equals_the_dense_norm(seed):
    rng = np.random.default_rng(seed)
    sys = random_sys(rng, 1 + seed % 6)
    n = int(rng.integers(60, 300))
    q, r = float(rng.uniform(0.5, 2)), float(10 ** rng.uniform(-3, -1))
    s = 0.0 if seed % 2 == 0 else float(10 ** rng.uniform(-3, -1))
    got = lifted_rate(sys, n, q, r, s, tol=1e-10)
    assert got.converged and got.delay == 1 and got.n_samples == n
    assert got.rate == pytest.approx(dense_rate(sys, n, q, r, s), rel=1e-8)
    assert got.rate == pytest.approx(r / (r + s) * got.e0_norm, rel=1e-12)
    if s > 0:
        assert got.rate <= r / (r + s) + 1e-12


@pytest.mark.parametrize("s", [0.0, 3e-3])
def test_model_exact_error_shrinks_at_no_less_than_the_predicted_rate(s):
    sys = lee_sys()
    n, q, r = 400, 1.0, 1e-2
    rate = lifted_rate(sys, n, q, r, s).rate
    g = dense_g(sys, n)
    yd = np.sin(2 * np.pi * 5 * np.arange(n) / 1000.0) + 0.3 * np.random.default_rng(0).standard_normal(n)
    # the limit of the iteration on the exact model (dense, test only): u_inf = (q G^T G + s)^+ q G^T yd
    u_inf = np.linalg.lstsq(q * g.T @ g + s * np.eye(n), q * g.T @ yd, rcond=1e-13)[0]
    e_inf = yd - g @ u_inf
    u = np.zeros(n)
    dist = []
    for _ in range(25):
        e = yd - lifted_apply(sys, u)
        dist.append(np.linalg.norm((e - e_inf)[1:]))
        u = norm_optimal_step(sys, e, u, q=q, r=r, s=s)
    ratios = np.array(dist[1:]) / np.array(dist[:-1])
    assert np.all(ratios <= rate * (1 + 1e-9)), (ratios.max(), rate)
    assert 0.3 * rate < ratios.max() < rate   # a real error is slower than nothing, faster than the worst case
    if s > 0:
        assert np.linalg.norm(e_inf[1:]) > 1e-3  # s > 0: the error tends to a nonzero limit


def test_frequency_margins_are_the_edges_of_the_disk():
    g = np.array([0.01, 0.1, 0.5, 2.0]) * np.exp(1j * np.array([0.3, -1.0, 2.0, 0.0]))
    for q, r, s in ((1.0, 1e-2, 0.0), (2.0, 1e-3, 1e-2), (1.0, 1.0, 0.5)):
        mg = frequency_margins(g, q, r, s)
        gg = q * np.abs(g) ** 2
        m = gg + r + s

        def lam(delta):
            return np.abs(r / m - gg / m * delta)

        theta = np.linspace(0, 2 * np.pi, 3601)[:, None]
        assert np.all(lam(0.999 * mg["radius"] * np.exp(1j * theta)) < 1)        # any phase inside: monotone
        assert np.all(np.max(lam(1.001 * mg["radius"] * np.exp(1j * theta)), axis=0) > 1)
        phi = np.radians(mg["phase_margin_deg"])
        assert np.all(lam(np.exp(1j * 0.999 * phi) - 1) < 1)
        edge = phi < np.pi                                                        # 180 deg: every phase is fine
        assert np.all(lam(np.exp(1j * 1.001 * phi) - 1)[edge] > 1)
        assert np.all(lam(np.exp(1j * np.pi) - 1)[~edge] < 1)
        assert np.allclose(lam(mg["gain_margin"] - 1), 1.0)
        assert np.allclose(mg["factor"], lam(0.0))
        assert np.all(mg["phase_margin_deg"] >= 60 - 1e-9) and np.all(mg["gain_margin"] >= 2)
        assert np.allclose(mg["radius"], 1 + s / gg)


def _run(sys, true, n, q, r, s, iterations):
    yd = np.random.default_rng(1).standard_normal(n)
    u = np.zeros(n)
    norms = []
    for _ in range(iterations):
        e = yd - true(u)
        norms.append(np.linalg.norm(e[1:]))
        u = norm_optimal_step(sys, e, u, q=q, r=r, s=s)
    return np.array(norms)


def test_a_gain_error_just_inside_the_margin_converges_just_outside_diverges():
    sys = lee_sys()
    n, q, r = 500, 1.0, 1e-2
    gm = norm_optimal_design(sys, 1000.0, n, q, r).gain_margin_min[0]   # at DC, where |Gp| is largest
    inside = _run(sys, lambda u: 0.95 * gm * lifted_apply(sys, u), n, q, r, 0.0, 60)
    outside = _run(sys, lambda u: 1.05 * gm * lifted_apply(sys, u), n, q, r, 0.0, 60)
    assert np.all(np.diff(inside) < 0)
    assert outside[-1] > 10 * outside[0]


def test_an_error_of_any_phase_inside_the_radius_converges_outside_diverges():
    # Delta(z) = kappa z^-1: |Delta| = kappa at every frequency, -kappa at Nyquist, where
    # q |Gp|^2 = 1e-4: r = 1e-5 makes the update act there (lambda = 1 + 0.09 (kappa - 1))
    sys = lee_sys()
    n, q, r = 500, 1.0, 1e-5
    d0 = norm_optimal_design(sys, 1000.0, n, q, r)
    assert d0.radius_min[0] == pytest.approx(1.0)

    def true(kappa):
        def apply(u):
            y = lifted_apply(sys, u)
            return y + kappa * np.r_[0.0, y[:-1]]
        return apply

    assert np.all(np.diff(_run(sys, true(0.9), n, q, r, 0.0, 80)) < 0)
    grows = _run(sys, true(1.1), n, q, r, 0.0, 80)
    assert grows[-1] > 10 * grows[0]
    # an unmodelled delay (G_true = G z^-1, |Delta| <= 2) diverges with s = 0 and converges once
    # s lifts the radius above 2 at every frequency
    r = 1e-2
    def delayed(u):
        return np.r_[0.0, lifted_apply(sys, u)[:-1]]

    assert _run(sys, delayed, n, q, r, 0.0, 60)[-1] > 100
    s = 0.1
    assert norm_optimal_design(sys, 1000.0, n, q, r, s).radius_min[0] > 2
    late = _run(sys, delayed, n, q, r, s, 120)
    assert abs(late[-1] - late[-2]) < 1e-9 * late[-1] and late[-1] < late[0]


def test_lifted_rate_allocates_no_n_by_n_array():
    sys = lee_sys()
    n = 20_000
    lifted_rate(sys, 1000, 1.0, 1e-3, tol=1e-3, max_iter=1)   # compile the kernels first
    tracemalloc.start()
    got = lifted_rate(sys, n, 1.0, 1e-3, tol=1e-3, max_iter=1)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert got.applications >= 1
    assert peak < 100e6   # N x N float64 would be 3.2 GB; Lanczos keeps 40 vectors (6.4 MB)


# ---------------------------------------------------------------- the command


def one_line_error(code, err):
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and err.startswith(("ilcrun: error:", "Error:")), err


def test_design_norm_optimal_command(tmp_path, cli):
    code, out, err = cli("design", "norm-optimal", "--rig", "lee2008-12bit", "--r", "1e-3", "1e-2", "--s", "0",
                         "--samples", "500", "--out", tmp_path, "--json")
    assert code == 0, err
    d = json.loads(out)
    from ilcrun.cli.design import NORM_OPTIMAL_FIELDS

    documented = {k.strip() for key in NORM_OPTIMAL_FIELDS for k in key.split(",")}
    assert set(d) == documented
    page = (ROOT / "docs" / "reference" / "design.md").read_text()
    _, helptext, _ = cli("design", "norm-optimal", "--help")
    for field in documented:
        assert f"`{field}`" in page, field
        assert field in helptext, field
    fast, slow = d["designs"]
    assert fast["r"] == 1e-3 and slow["r"] == 1e-2 and d["n_samples"] == 500 and d["learning_model"]["delay"] == 1
    assert fast["rate"] == pytest.approx(dense_rate(lee_sys(), 500, 1.0, 1e-3, 0.0), rel=1e-6)
    assert fast["rate"] < slow["rate"] < 1
    assert fast["phase_margin_min_deg"]["value"] < slow["phase_margin_min_deg"]["value"]
    assert fast["radius_min"]["value"] == pytest.approx(1.0) and not fast["linear_part_only"]
    assert len(fast["curves"]["factor"]) == len(d["f_hz"]) == len(d["g_mag"])
    assert (tmp_path / "norm-optimal.json").is_file()
    png = tmp_path / "norm-optimal-margins.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, err = cli("design", "norm-optimal", "--rig", "lee2008-12bit", "--r", "1e-3", "--s", "1e-3",
                         "--samples", "300", "--out", tmp_path, "--no-plots")
    assert code == 0, err
    assert "nonzero limit" in out and "||L||" in out


def test_design_norm_optimal_feng_axis_under_feedback(tmp_path, cli):
    code, out, err = cli("design", "norm-optimal", "--rig", "feng2017-p561-pci6289", "--r", "1e-3",
                         "--band-hz", "5", "300", "--samples", "1000", "--out", tmp_path, "--no-plots", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["feedback"] is not None and d["learning_model"]["order"] == 8
    x = d["designs"][0]
    # S P has a zero at DC (the integrator of C_fb): the lifted rate is 1 to rounding
    assert x["rate"] > 1 - 1e-6
    assert x["factor_max"]["value"] < 0.5 and 5 <= x["factor_max"]["f_hz"] <= 300


def test_against_chain_finds_the_unmodelled_mode_of_the_feng_axis(tmp_path, cli):
    # the simulated axis has a lightly damped mode at 924 Hz that eq. (28) lacks (|Delta| ~ 17 there)
    base = ["design", "norm-optimal", "--rig", "feng2017-p561-pci6289", "--samples", "300", "--out", tmp_path,
            "--no-plots", "--against-chain"]
    code, out, err = cli(*base, "--r", "1e-4", "--json")
    assert code == 0, err
    c = json.loads(out)["designs"][0]["chain"]
    assert not c["monotone"] and c["factor_max"] > 5 and 900 < c["f_hz"] < 950 and c["delta_abs"] > 10
    assert len(c["curves"]["factor"]) == len(json.loads(out)["f_hz"])
    # s widens the radius to 1 + s/(q |G|^2) where |G| is small: the same update is monotone on the chain
    code, out, err = cli(*[a for a in base if a != "--no-plots"], "--r", "1e-4", "--s", "1e-2")
    assert code == 0, err
    assert "monotone" in out and "DIVERGES" not in out
    assert (tmp_path / "norm-optimal-margins.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = cli("design", "norm-optimal", "--model", tmp_path / "none.yaml", "--r", "1e-3", "--against-chain",
                       "--out", tmp_path)
    one_line_error(code, err)


def test_design_norm_optimal_bad_input(tmp_path, cli):
    base = ["design", "norm-optimal", "--out", tmp_path, "--no-plots"]
    for extra, word in ((["--rig", "lee2008-12bit"], "--r"),
                        (["--rig", "lee2008-12bit", "--r", "0"], "--r > 0"),
                        (["--rig", "lee2008-12bit", "--r", "1e-3", "--s", "-1"], "--s >= 0"),
                        (["--rig", "lee2008-12bit", "--r", "1e-3", "--band-hz", "10", "600"], "Nyquist"),
                        (["--r", "1e-3"], "exactly one"),
                        (["--rig", "piezo-stepper", "--r", "1e-3"], "--model")):
        code, _, err = cli(*base, *extra)
        one_line_error(code, err)
        assert word in err, (extra, err)


def test_on_a_model_exact_noise_free_rig_the_error_falls_at_no_less_than_the_predicted_rate(tmp_path, cli):
    """End to end: the law on a simulated rig whose chain is exactly its model (32-bit converters,
    no noise, no limits in reach): ||e_(k+1)|| <= ||L|| ||e_k|| on the samples after the delay, every
    iteration, with ||L|| from the design command."""
    import h5py
    import yaml

    raw = yaml.safe_load((ROOT / "drivers" / "lee2008-12bit.yaml").read_text())
    raw.update(name="lee-model-exact", dac={"bits": 32, "range_v": [-50.0, 50.0]},
               adc={"bits": 32, "range_v": [-50.0, 50.0]}, limits={"command_v": [-50.0, 50.0], "slew_v_per_s": None})
    raw["amplifier"]["limits_v"] = [-1500.0, 1500.0]
    raw["sensor"]["noise_v_rms"] = 0.0
    raw["stroke_um"] = [-1000.0, 1000.0]
    rig = tmp_path / "rig.yaml"
    rig.write_text(yaml.safe_dump(raw))
    cfg = yaml.safe_load((ROOT / "configs" / "norm-optimal-lee2008-constrained.yaml").read_text())
    cfg.update(rig=str(rig), iterations=8, trajectory={"kind": "sine", "frequency_hz": 10.0, "stroke_um": 20.0,
                                                       "offset_um": 0.0, "cycles": 2})
    cfg["controller"]["constraints"] = {"enabled": False}
    cfg["controller"]["r"] = 0.01
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    code, _, err = cli("experiment", tmp_path / "c.yaml", "--out", tmp_path / "r.h5", "-q")
    assert code == 0, err
    code, out, err = cli("design", "norm-optimal", "--rig", rig, "--r", "0.01", "--samples", "200", "--json",
                         "--out", tmp_path, "--no-plots")
    assert code == 0, err
    rate = json.loads(out)["designs"][0]["rate"]
    norms = []
    for k in range(9):
        with h5py.File(tmp_path / "r.h5.d" / f"{k:05d}.h5", "r") as f:
            norms.append(np.linalg.norm(f["e"][1:]))
    ratios = np.array(norms[1:]) / np.array(norms[:-1])
    assert np.all(ratios <= rate * (1 + 1e-6)), (ratios, rate)
    # measured: 0.136 at the first iteration, rising to 0.878 at the eighth as the slowest
    # directions (near Nyquist, where |Gp| is least) are all that is left; ||L|| = 0.990
    assert ratios[-1] > 0.5 * rate
