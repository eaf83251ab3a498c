"""What the placement of the unmodelled mode decides on the simulated Feng 2017 axis.

    python studies/feng2017_mode_parts.py [F_HZ ...]

The rig profile's true axis is eq. (28) plus a lightly damped mode (zeta 0.03, unit DC
gain) that the identification of sec. IV.B misses; the profile puts it above the
0.1-500 Hz band of that identification, at 924 Hz. This script moves it (default: 320 Hz,
inside the band, then 500, 600, 750 and 924 Hz, and none) and prints, for each placement:

* ``fit``: the largest deviation, 1-500 Hz, of an ``ilcrun identify`` of eq. (28)'s order
  (5,5; multisine, 0.5-500 Hz, 200 mV as in sec. IV.B, refined) from the simulated axis; Fig. 9 shows
  eq. (28) fitting the measured response over that band;
* ``eq5``: ``max |Q (1 - L S P)|`` of eq. (5) for C1 (Q at 120 Hz) and C2 (240 Hz), with
  L = ZPETC(P) + C_fb of the model and S P of the simulated axis;
* C2 against C1 (configs/feng2017-c1.yaml, -c2.yaml): the iterations 1-10 at which C2's
  RMS error is below C1's, and the mean RMS error of iterations 26-30;
* C4 against C3: at how many of iterations 15-20 (converged on r2) C4's MAX error is
  below C3's;
* at iteration 15, how many of C4's five DWT locations lie within +-6 samples of the
  five highest peaks of the error's cD2-band envelope (and of any of its peaks at least
  half as high as the highest).

The laws and their model are the same in every row: only the simulated axis changes.
"""

import copy
import sys
import tempfile
from pathlib import Path

import numpy  # noqa: F401  (threadpoolctl limits the BLAS already loaded)
from threadpoolctl import threadpool_limits

threadpool_limits(1)  # one BLAS thread, as the ilcrun command runs: the same numbers as 'ilcrun experiment'

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from scipy import signal  # noqa: E402

from ilcrun import load_config, open_run, run_experiment  # noqa: E402
from ilcrun.analysis.hf_peaks import envelope_peaks, match_offsets  # noqa: E402
from ilcrun.design import identify  # noqa: E402
from ilcrun.design.identify import max_deviation_db  # noqa: E402
from ilcrun.design.qfilter import FENG2017_FEEDBACK, FENG2017_PLANT, zero_phase_butter_response  # noqa: E402
from ilcrun.drivers import make_driver  # noqa: E402
from ilcrun.drivers.profile import load_profile  # noqa: E402
from ilcrun.filters.zpetc import zpetc  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "drivers" / "feng2017-p561-pci6289.yaml"
FS = 2500.0
ZETA = 0.03


def mode(f_n_hz, zeta=ZETA, fs_hz=FS):
    """``w_n^2 / (s^2 + 2 zeta w_n s + w_n^2)`` by Tustin, prewarped at ``f_n_hz``: (b, a) in z^-1."""
    wn = 2 * np.pi * f_n_hz
    k = wn / np.tan(wn / (2 * fs_hz))
    a = np.array([k * k + 2 * zeta * wn * k + wn * wn, 2 * (wn * wn - k * k), k * k - 2 * zeta * wn * k + wn * wn])
    return (wn * wn * np.array([1.0, 2.0, 1.0]) / a[0]).tolist(), (a / a[0]).tolist()


def eq5(chain):
    f = np.linspace(0.0, FS / 2, 8193)[1:]          # C_fb's integrator: S P = 0 at DC
    c = signal.freqz(*FENG2017_FEEDBACK, worN=f, fs=FS)[1]
    p = signal.freqz(chain.b, chain.a, worN=f, fs=FS)[1]
    lsp = (zpetc(*FENG2017_PLANT, margin=0.0).frequency_response(f / FS) + c) * p / (1 + c * p)
    return [np.abs(zero_phase_butter_response(f, fc, FS, 4) * (1 - lsp)).max() for fc in (120.0, 240.0)]


def main():
    placements = [float(x) for x in sys.argv[1:]] or [320.0, 500.0, 600.0, 750.0, 924.0, None]
    base = yaml.safe_load(PROFILE.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for k, f_n in enumerate(placements):
            prof = copy.deepcopy(base)
            if f_n is None:
                del prof["plant"]["extra_modes"]
            else:
                b, a = mode(f_n)
                prof["plant"]["extra_modes"] = [{"b": b, "a": a}]
            rig = tmp / f"rig{k}.yaml"
            rig.write_text(yaml.safe_dump(prof, sort_keys=False))
            fit = identify(str(rig), "5,5", excitation="multisine", band_hz=(0.5, 500.0), amplitude_v=0.2,
                           refine=True)
            fit_db = max_deviation_db(fit.model.tf, fit.nominal, FS, 500.0, f_min_hz=1.0)
            q120, q240 = eq5(make_driver(load_profile(rig)[0]).chain)
            s, c4_15 = {}, None
            for c in ("c1", "c2", "c3", "c4"):
                cfg = load_config(ROOT / "configs" / f"feng2017-{c}.yaml", [f"rig={rig}"])
                run = open_run(run_experiment(cfg, tmp / f"{c}-{k}.h5").path)
                s[c] = {key: 1000 * np.asarray(run.summary[key]) for key in ("rms_um", "max_um")}
                if c == "c4":
                    c4_15 = run.iterations[15]
            ahead = [i for i in range(1, 11) if s["c2"]["rms_um"][i] < s["c1"]["rms_um"][i]]
            below = int(np.sum(s["c4"]["max_um"][15:21] < s["c3"]["max_um"][15:21]))
            loc = np.asarray(c4_15.state["hf_locations"], int)
            e15 = np.asarray(c4_15.e, float)
            off = match_offsets(loc, envelope_peaks(e15, FS))
            on = match_offsets(loc, envelope_peaks(e15, FS, count=None, rel_height=0.5))
            label = "none" if f_n is None else f"{f_n:.0f} Hz"
            print(f"mode {label:>7}: fit {fit_db:5.2f} dB  eq5 {q120:.3f} / {q240:.3f}  "
                  f"C2 < C1 at {ahead}  26-30: C1 {s['c1']['rms_um'][26:].mean():.1f}, "
                  f"C2 {s['c2']['rms_um'][26:].mean():.1f} nm  C4 MAX < C3 at {below}/6 of 15-20  "
                  f"DWT it. 15 within 6: {int(np.sum(np.abs(off) <= 6))}/5 (of a half-height peak: "
                  f"{int(np.sum(np.abs(on) <= 6))}/5)")


if __name__ == "__main__":
    main()
