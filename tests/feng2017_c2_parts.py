"""What decides C2 (Q at 240 Hz) against C1 (Q at 120 Hz) over the first iterations of Feng 2017.

    python tests/feng2017_c2_parts.py [ITERATIONS]

Runs configs/feng2017-c1.yaml and -c2.yaml on the rig profile as it is and with one part
of what identification misses taken out of the simulated axis at a time (the Bouc-Wen
hysteresis, the unmodelled 320 Hz mode, the sensor noise; then hysteresis and mode
together), and prints the RMS error of iterations 0..ITERATIONS (default 6) in nm with
the iterations at which C2 is below C1. The laws and their model are the same in every
row: only the simulated axis changes.
"""

import copy
import sys
import tempfile
from pathlib import Path

from ilcrun._blas import one_blas_thread

one_blas_thread()  # as the ilcrun command does: the same numbers as 'ilcrun experiment'

import yaml  # noqa: E402

from ilcrun import load_config, open_run, run_experiment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "drivers" / "feng2017-p561-pci6289.yaml"
VARIANTS = {
    "as profiled": [],
    "no hysteresis": [("plant", "hysteresis")],
    "no 320 Hz mode": [("plant", "extra_modes")],
    "no sensor noise": [("sensor", "noise_v_rms")],
    "no hysteresis, no mode": [("plant", "hysteresis"), ("plant", "extra_modes")],
}


def main():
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
