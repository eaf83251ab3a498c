"""Print the Lee 2008 comparison (Fig. 12-14: steady-state RMS error per trajectory) from fresh runs.

    python studies/lee2008_figures.py [OUTDIR]

Runs the ready Lee configs and, with ``--set``-style overrides, the other trajectories of
Fig. 12-14 (CITE-ILC on the multisine; 5 and 20 Hz, 16 and 40 um), and prints each run's
status, final and best RMS error in % of stroke (and um).
"""

import sys
from pathlib import Path

import numpy  # noqa: F401  (threadpoolctl limits the BLAS already loaded)
from threadpoolctl import threadpool_limits

threadpool_limits(1)  # one BLAS thread, as the ilcrun command runs: the same numbers as 'ilcrun experiment'

import numpy as np  # noqa: E402

from ilcrun import load_config, open_run, run_experiment  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SINE, MULTI = "lee2008-scilc-bsn", "lee2008-scilc-bsn-multisine"
RUNS = [("12a  SCILC, sine 10 Hz 32 um", SINE, []),
        ("12b  SCILC, multisine 10 Hz 32 um", MULTI, []),
        ("12c  CITE-ILC, sine 10 Hz 32 um", "lee2008-cite-bsn", []),
        ("12d  CITE-ILC, multisine 10 Hz 32 um", MULTI, ["controller.law=cite"]),
        ("13a  SCILC, sine 5 Hz 16 um", SINE, ["trajectory.frequency_hz=5", "trajectory.stroke_um=16"]),
        ("13b  SCILC, sine 5 Hz 40 um", SINE, ["trajectory.frequency_hz=5", "trajectory.stroke_um=40"]),
        ("13c  SCILC, sine 20 Hz 16 um", SINE, ["trajectory.frequency_hz=20", "trajectory.stroke_um=16"]),
        ("13d  SCILC, sine 20 Hz 40 um", SINE, ["trajectory.frequency_hz=20", "trajectory.stroke_um=40"]),
        ("14a  SCILC, multisine 5 Hz 16 um", MULTI, ["trajectory.frequency_hz=5", "trajectory.stroke_um=16"]),
        ("14b  SCILC, multisine 5 Hz 40 um", MULTI, ["trajectory.frequency_hz=5", "trajectory.stroke_um=40"]),
        ("14c  SCILC, multisine 10 Hz 16 um", MULTI, ["trajectory.stroke_um=16"]),
        ("14d  SCILC, multisine 10 Hz 40 um", MULTI, ["trajectory.stroke_um=40"])]

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/lee2008")
out.mkdir(parents=True, exist_ok=True)
print("Fig.  run                                   status     iterations  final RMS %  (um)      best RMS %")
for label, config, sets in RUNS:
    run = open_run(run_experiment(load_config(CONFIGS / f"{config}.yaml", sets), out / f"fig{label[:3]}.h5",
                                  force=True).path)
    s = run.summary
    print(f"{label:43s} {run.status:10s} {len(s['rms_pct']) - 1:4d}  {s['rms_pct'][-1]:10.3f}  ({s['rms_um'][-1]:.4f})"
          f"  {np.min(s['rms_pct']):8.3f}")
