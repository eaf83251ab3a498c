"""What decides C2 (Q at 240 Hz) against C1 (Q at 120 Hz) over the first iterations of Feng 2017.

    python studies/feng2017_c2_parts.py [ITERATIONS]
    python studies/feng2017_c2_parts.py shapes [ITERATIONS]
    python studies/feng2017_c2_parts.py plays [ITERATIONS]

Runs configs/feng2017-c1.yaml and -c2.yaml on the rig profile as it is and with one part
of what identification misses taken out of the simulated axis at a time (the Bouc-Wen
hysteresis, the unmodelled mode (924 Hz), the sensor noise; then hysteresis and mode
together), and prints the RMS error of iterations 0..ITERATIONS (default 6) in nm with
the iterations at which C2 is below C1. The laws and their model are the same in every
row: only the simulated axis changes.

``shapes``: the same comparison for other Bouc-Wen loop shapes (beta, gamma), each
with alpha calibrated (bisection) so that configs/feng2017-fig10-open.yaml gives the
profile's Fig. 10 maximum error (117.4 nm, 5.87 %), as the profile's own shape is.

``plays``: the same with a Prandtl-Ishlinskii hysteresis in place of the Bouc-Wen one
(profile ``plant.hysteresis.kind: prandtl_ishlinskii``: the amplifier voltage v becomes
``w0 v + sum_i w_i p_i(v)``, here with equal weights), for several sets of play radii
[V] against the 0.62 V excursion of the 2 um triangle, the weights calibrated to Fig. 10
the same way. Unlike Bouc-Wen's, such a hysteresis is linear for reversals smaller than
its smallest radius. Iterations default to 30 here.
"""

import copy
import sys
import tempfile
from pathlib import Path

import numpy  # noqa: F401  (threadpoolctl limits the BLAS already loaded)
from threadpoolctl import threadpool_limits

threadpool_limits(1)  # one BLAS thread, as the ilcrun command runs: the same numbers as 'ilcrun experiment'

import yaml  # noqa: E402

from ilcrun import load_config, open_run, run_experiment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "drivers" / "feng2017-p561-pci6289.yaml"
VARIANTS = {
    "as profiled": [],
    "no hysteresis": [("plant", "hysteresis")],
    "no unmodelled mode": [("plant", "extra_modes")],
    "no sensor noise": [("sensor", "noise_v_rms")],
    "no hysteresis, no mode": [("plant", "hysteresis"), ("plant", "extra_modes")],
}


SHAPES = [(2.0, 2.0), (0.5, 0.5), (1.0, 1.0), (4.0, 4.0), (8.0, 8.0), (3.0, 1.0), (1.0, 3.0), (2.0, 0.5)]
FIG10_MAX_NM = 117.4


def _c1_c2(rig, tmp, n, tag):
    rms = {}
    for law in ("c1", "c2"):
        cfg = load_config(ROOT / "configs" / f"feng2017-{law}.yaml", [f"rig={rig}", f"iterations={n}"])
        run = open_run(run_experiment(cfg, tmp / f"{law}-{tag}.h5", force=True).path)
        rms[law] = [1000 * v for v in run.summary["rms_um"]]
    return rms


def shapes(n):
    base = yaml.safe_load(PROFILE.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        def rig(alpha, beta, gamma):
            prof = copy.deepcopy(base)
            prof["plant"]["hysteresis"] = {"kind": "bouc_wen", "alpha": alpha, "beta": beta, "gamma": gamma}
            path = tmp / "rig.yaml"
            path.write_text(yaml.safe_dump(prof, sort_keys=False))
            return path

        def fig10_max_nm(path):
            cfg = load_config(ROOT / "configs" / "feng2017-fig10-open.yaml", [f"rig={path}"])
            return 1000 * open_run(run_experiment(cfg, tmp / "fig10.h5", force=True).path).summary["max_um"][0]

        print(f"Bouc-Wen shapes calibrated to Fig. 10 ({FIG10_MAX_NM} nm); RMS error in nm, iterations 1..{n}")
        for beta, gamma in SHAPES:
            lo, hi = 0.0, 1.0
            if fig10_max_nm(rig(hi, beta, gamma)) < FIG10_MAX_NM:
                print(f"beta {beta} gamma {gamma}: alpha 1 stays below Fig. 10")
                continue
            for _ in range(22):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if fig10_max_nm(rig(mid, beta, gamma)) < FIG10_MAX_NM else (lo, mid)
            path = rig(hi, beta, gamma)
            m = fig10_max_nm(path)
            rms = _c1_c2(path, tmp, n, "shape")
            below = [i for i in range(1, n + 1) if rms["c2"][i] < rms["c1"][i]]
            print(f"beta {beta:3.1f} gamma {gamma:3.1f} alpha {hi:.4f} (Fig. 10 {m:.1f} nm)  "
                  f"C1 " + " ".join(f"{v:5.1f}" for v in rms["c1"][1:]) + "  C2 "
                  + " ".join(f"{v:5.1f}" for v in rms["c2"][1:]) + f"  C2 below C1 at {below or 'none'}")


PLAY_RADII_V = [(0.02, 0.05, 0.1), (0.05, 0.15, 0.3), (0.2,), (0.05, 0.1, 0.2, 0.4, 0.8), (0.1, 0.3, 0.6),
                (0.3, 0.6)]


def plays(n):
    base = yaml.safe_load(PROFILE.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        def rig(radii, total):
            prof = copy.deepcopy(base)
            prof["plant"]["hysteresis"] = {"kind": "prandtl_ishlinskii", "radii_v": list(radii),
                                           "weights": [total / len(radii)] * len(radii)}
            path = tmp / "rig.yaml"
            path.write_text(yaml.safe_dump(prof, sort_keys=False))
            return path

        def fig10(path, kind="open"):
            cfg = load_config(ROOT / "configs" / f"feng2017-fig10-{kind}.yaml", [f"rig={path}"])
            return 1000 * open_run(run_experiment(cfg, tmp / "fig10.h5", force=True).path).summary["max_um"][0]

        print(f"Prandtl-Ishlinskii hysteresis calibrated to Fig. 10 ({FIG10_MAX_NM} nm); RMS error in nm")
        for radii in PLAY_RADII_V:
            lo, hi = 0.0, 0.999
            for _ in range(16):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if fig10(rig(radii, mid)) < FIG10_MAX_NM else (lo, mid)
            path = rig(radii, hi)
            rms = _c1_c2(path, tmp, n, "plays")
            last = min(len(rms["c1"]), len(rms["c2"])) - 1      # a run the watchdog stopped is shorter
            below = [i for i in range(1, last + 1) if rms["c2"][i] < rms["c1"][i]]
            show = [i for i in (1, 2, 3, 5, 10, 20, 29, 30) if i <= last]
            stopped = [f"{law} stopped after iteration {len(v) - 1}" for law, v in rms.items() if len(v) - 1 < n]
            print(f"radii {radii} V, weights {hi / len(radii):.4f} each (Fig. 10: {fig10(path):.1f} nm open, "
                  f"{fig10(path, 'closed'):.1f} nm closed)")
            print("   iteration " + " ".join(f"{i:6d}" for i in show))
            print("   C1        " + " ".join(f"{rms['c1'][i]:6.1f}" for i in show))
            print("   C2        " + " ".join(f"{rms['c2'][i]:6.1f}" for i in show)
                  + f"   C2 below C1 at {len(below)} of {last} iterations, from 1: "
                  + ", ".join(str(i) for i in below[:6]) + (" ..." if len(below) > 6 else "")
                  + "".join(f"; {s}" for s in stopped))


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "shapes":
        return shapes(int(sys.argv[2]) if len(sys.argv) > 2 else 6)
    if len(sys.argv) > 1 and sys.argv[1] == "plays":
        return plays(int(sys.argv[2]) if len(sys.argv) > 2 else 30)
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 6
    base = yaml.safe_load(PROFILE.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print(f"RMS error in nm, iterations 0..{n}")
        for k, (label, removed) in enumerate(VARIANTS.items()):
            prof = copy.deepcopy(base)
            for section, key in removed:
                if key == "noise_v_rms":
                    prof[section][key] = 0.0
                else:
                    del prof[section][key]
            rig = tmp / f"rig{k}.yaml"
            rig.write_text(yaml.safe_dump(prof, sort_keys=False))
            rms = {}
            for law in ("c1", "c2"):
                cfg = load_config(ROOT / "configs" / f"feng2017-{law}.yaml", [f"rig={rig}", f"iterations={n}"])
                run = open_run(run_experiment(cfg, tmp / f"{law}-{k}.h5").path)
                rms[law] = [1000 * v for v in run.summary["rms_um"]]
            below = [i for i in range(1, n + 1) if rms["c2"][i] < rms["c1"][i]]
            print(f"{label:24s} C1 " + " ".join(f"{v:6.1f}" for v in rms["c1"]))
            print(f"{'':24s} C2 " + " ".join(f"{v:6.1f}" for v in rms["c2"])
                  + f"   C2 below C1 at iterations {below or 'none'}")


if __name__ == "__main__":
    main()
