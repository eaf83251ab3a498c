"""Where the Feng 2017 projection laws' error comes from on the simulated axis.

    python studies/feng2017_projection_parts.py

* C3 (configs/feng2017-c3.yaml, iterations 0-12) with the FIR window of eq. (12) at
  lead 0 (the causal FIR as printed), 5 (centred) and 10, and with the default
  (``fir_lead_samples: null``: each update takes the lead of least eq. (9) residual,
  printed per update): RMS error at iterations 1, 5, 10, 11 and 12, and the eq. (9)
  residual of the first update (relative to ``||S P uff_1||^2``) for every lead 0..20.
* C3 with its Q cutoff at 80, 120, 180 and 240 Hz and without Q: RMS and MAX error at
  iterations 17-20 (converged on r2), how much the Q-filter's bandwidth matters once the
  10-tap FIR is what limits the feedforward.
* C1 (configs/feng2017-c1.yaml): the error's RMS in 50-sample blocks at iteration 10
  (r1, which rises from sample 0) and 20 (r2, which holds still for 25 samples): the
  start from rest, carried through the record by the loop's 29 Hz pole.
"""

import tempfile
from pathlib import Path

import numpy  # noqa: F401  (threadpoolctl limits the BLAS already loaded)
from threadpoolctl import threadpool_limits

threadpool_limits(1)  # one BLAS thread, as the ilcrun command runs: the same numbers as 'ilcrun experiment'

import h5py  # noqa: E402
import numpy as np  # noqa: E402

from ilcrun import load_config, open_run, run_experiment  # noqa: E402
from ilcrun.controllers.feng2017 import fir_basis  # noqa: E402
from ilcrun.drivers import driver_info  # noqa: E402
from ilcrun.drivers.profile import load_profile  # noqa: E402
from ilcrun.runner import prepare  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SHOW = [1, 5, 10, 11, 12]


def main():
    with tempfile.TemporaryDirectory() as tmp:
        print("C3, RMS nm at iterations", SHOW)
        for lead in (0, 5, 10, None):
            cfg = load_config(CONFIGS / "feng2017-c3.yaml", [f"controller.fir_lead_samples={'null' if lead is None else lead}",
                                                            "iterations=12"])
            run = open_run(run_experiment(cfg, Path(tmp) / f"c3-{lead}.h5").path)
            rms = 1000 * run.summary["rms_um"]
            line = f"  lead {'null' if lead is None else lead:>4}: " + " ".join(f"{rms[i]:6.1f}" for i in SHOW)
            if lead is None:
                with h5py.File(run.path) as f:
                    leads = [int(f[f"iterations/{i:05d}/state/fir_lead"][()].ravel()[0]) for i in range(12)]
                line += f"   leads taken: {leads}"
            print(line)
            if lead == 0:          # iteration 0 runs C_fb alone: the same record for every lead
                prof, _ = load_profile(cfg["_rig_path"])
                law = prepare(cfg, prof).law
                it0 = run.iterations[0]
                y = law.model.sp(law.learn({}, it0))
                J = []
                for L in range(21):
                    A = law.model.sp(fir_basis(it0.r, 10, L))
                    theta, *_ = np.linalg.lstsq(A, y, rcond=law.rcond)
                    J.append(np.sum((y - A @ theta) ** 2) / np.sum(y ** 2))
                print("  eq. (9) residual of the first update, lead 0..20:", " ".join(f"{j:.2e}" for j in J))
        print("C3 by Q cutoff, iterations 17-20 (r2), nm")
        for q in (80, 120, 180, 240, "null"):
            cfg = load_config(CONFIGS / "feng2017-c3.yaml", [f"controller.q_cutoff_hz={q}", "iterations=20"])
            s = open_run(run_experiment(cfg, Path(tmp) / f"c3-q{q}.h5").path).summary
            print(f"  q_cutoff_hz {q:>4}: RMS " + " ".join(f"{1000 * v:5.1f}" for v in s["rms_um"][17:21])
                  + "   MAX " + " ".join(f"{1000 * v:6.1f}" for v in s["max_um"][17:21]))
        cfg = load_config(CONFIGS / "feng2017-c1.yaml", ["iterations=20"])
        prof, _ = load_profile(cfg["_rig_path"])
        rig = driver_info(prof)
        run = open_run(run_experiment(cfg, Path(tmp) / "c1.h5").path)
        print("C1, error RMS nm per 50-sample block")
        for i in (10, 20):
            e_nm = 1000 * np.asarray(rig.sensor_to_um(run.iterations[i].e))
            blocks = [np.sqrt(np.mean(e_nm[k:k + 50] ** 2)) for k in range(0, e_nm.size, 50)]
            print(f"  iteration {i}: " + " ".join(f"{b:5.1f}" for b in blocks))

if __name__ == "__main__":
    main()
