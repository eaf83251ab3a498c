"""Print the Feng 2017 comparison (Tables I-II, Fig. 10, Fig. 12 locations) from fresh runs, and draw Fig. 13-14.

    python studies/feng2017_tables.py [OUTDIR]
"""

import sys
from pathlib import Path

import numpy  # noqa: F401  (threadpoolctl limits the BLAS already loaded)
from threadpoolctl import threadpool_limits

threadpool_limits(1)  # one BLAS thread, as the ilcrun command runs: the same numbers as 'ilcrun experiment'

import h5py  # noqa: E402

from ilcrun import load_config, open_run, run_experiment  # noqa: E402
from ilcrun.analysis.hf_peaks import envelope_peaks, match_offsets  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/feng2017")
out.mkdir(parents=True, exist_ok=True)
runs = {c: open_run(run_experiment(load_config(CONFIGS / f"feng2017-{c}.yaml"), out / f"{c}.h5", force=True).path)
        for c in ("fig10-open", "fig10-closed", "c1", "c2", "c3", "c4")}
for k in ("fig10-open", "fig10-closed"):
    s = runs[k].summary
    print(f"{k:13s} MAX {1000 * s['max_um'][0]:7.1f} nm ({s['max_pct'][0]:.2f} %)  clipped {s['clipped'][0]}")
for c in ("c1", "c2", "c3", "c4"):
    r = runs[c]
    s = r.summary
    print(f"{c}: status {r.status} {r.attrs.get('stop_reason', '')}")
    print("  RMS nm", " ".join(f"{v:.1f}" for v in 1000 * s["rms_um"]))
    print("  MAX nm", " ".join(f"{v:.1f}" for v in 1000 * s["max_um"]))
print("Table I (RMS / MAX nm)")
for i in (11, 21):
    print(f"  e{i}: " + "  ".join(f"{c} {1000 * runs[c].summary['rms_um'][i]:.1f} / {1000 * runs[c].summary['max_um'][i]:.1f}"
                              for c in ("c1", "c3", "c4")))
print("Table II, iteration 10 (r1), 20 (r2), 30 (r3) (RMS / MAX nm)")
for i in (10, 20, 30):
    print(f"  it {i}: " + "  ".join(f"{c} {1000 * runs[c].summary['rms_um'][i]:.1f} / {1000 * runs[c].summary['max_um'][i]:.1f}"
                                for c in ("c1", "c2", "c3", "c4")))
for c in ("c3", "c4"):
    with h5py.File(runs[c].path) as f:
        leads = [int(f[f"iterations/{i:05d}/state/fir_lead"][()].ravel()[0]) for i in range(len(runs[c].iterations))]
    print(f"{c} FIR lead (eq. 9 least residual) per update: {leads}")
with h5py.File(runs["c4"].path) as f:
    for i in (7, 14, 15, 28):
        loc = f[f"iterations/{i:05d}/state/hf_locations"][:]
        e = runs["c4"].iterations[i].e
        ref = envelope_peaks(e, 2500.0)
        half = envelope_peaks(e, 2500.0, count=None, rel_height=0.5)
        print(f"C4 iteration {i}: DWT {loc.tolist()}  envelope peaks {ref.tolist()}  offsets {match_offsets(loc, ref).tolist()}"
              f"  (to peaks >= half the highest {half.tolist()}: {match_offsets(loc, half).tolist()})")
from ilcrun.analysis.run import compare_runs  # noqa: E402
from ilcrun.analysis.run_plots import plot_sweep  # noqa: E402

fig = out / "fig13.png"
plot_sweep(compare_runs([runs[c] for c in ("c1", "c2", "c3", "c4")]), fig,
           title="Feng 2017 Fig. 13 on the simulated rig: RMS error of C1-C4 over the reference changes")
print(f"wrote {fig}")
from ilcrun.analysis.run import errors_at  # noqa: E402
from ilcrun.analysis.run_plots import plot_errors  # noqa: E402

fig = out / "fig14.png"
plot_errors(errors_at([runs[c] for c in ("c1", "c3", "c4")], 20), fig,
            title="Feng 2017 Fig. 14 on the simulated rig: errors of r2 at iteration 20")
print(f"wrote {fig}")
