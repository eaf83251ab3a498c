"""Where C4's DWT locations fall on the simulated Feng 2017 axis, and what moves them.

    python studies/feng2017_dwt_parts.py

Runs configs/feng2017-c4.yaml (iterations 0-20) on the rig profile as it is and with
the unmodelled mode (924 Hz) and the sensor noise taken out of the simulated axis, and
prints for iterations 12-20 (reference r2, corners at 25 + 62.5 k samples):

* ``within 6``: how many of the five DWT locations (``state/hf_locations``) lie within
  +-6 samples of the five highest peaks of the error's cD2-band envelope
  (:func:`ilcrun.analysis.hf_peaks.envelope_peaks`), the check of the issue;
* ``on a peak``: how many lie within +-6 samples of any envelope peak at least half as
  high as the highest (``rel_height=0.5``): the record has eight corners with nearly
  equal high-frequency error, of which "the five highest" is decided by noise;
* ``peak/median``: the lowest of those peaks over the envelope's median, how much the
  high-frequency error stands out at its peaks;
* the offsets of the DWT locations to the nearest corner of the reference;
* the DWT locations of iteration 15's error delayed by 1, 2 and 3 samples: which of the
  nearly equal corners the decimated DWT picks.

Then the same locator and envelope on an impulse at sample 150 through the 226.7 Hz
closed-loop mode of eq. (28) under C_fb (eq. 29), the ringing that follows every corner.
The laws and their model are the same in every row: only the simulated axis changes.
"""

import copy
import tempfile
from pathlib import Path

import numpy  # noqa: F401  (threadpoolctl limits the BLAS already loaded)
from threadpoolctl import threadpool_limits

threadpool_limits(1)  # one BLAS thread, as the ilcrun command runs: the same numbers as 'ilcrun experiment'

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from ilcrun import load_config, open_run, run_experiment  # noqa: E402
from ilcrun.analysis.hf_peaks import band_envelope, envelope_peaks, match_offsets  # noqa: E402
from ilcrun.filters.wavelet import high_frequency_locations  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "drivers" / "feng2017-p561-pci6289.yaml"
FS = 2500.0
CORNERS = 25 + 62.5 * np.arange(8)      # r2 = r1 delayed by 0.01 s: 25 samples
ITERATIONS = range(12, 21)
VARIANTS = {
    "as profiled": [],
    "no unmodelled mode": [("plant", "extra_modes")],
    "no unmodelled mode, no noise": [("plant", "extra_modes"), ("sensor", "noise_v_rms")],
}


def closed_loop_mode(prof, near_hz=226.0):
    """The closed-loop pole of the model's P (eq. 28) under C_fb (eq. 29) nearest ``near_hz``."""
    m = prof["model"]
    bp, ap = m["plant"]["b"], m["plant"]["a"]
    bc, ac = m["feedback"]["b"], m["feedback"]["a"]
    poles = np.roots(np.polyadd(np.polymul(ap, ac), np.polymul(bp, bc)))
    hz = np.abs(np.angle(poles)) * FS / (2 * np.pi)
    return poles[np.argmin(np.abs(hz - near_hz))]


def main():
    base = yaml.safe_load(PROFILE.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for k, (label, removed) in enumerate(VARIANTS.items()):
            prof = copy.deepcopy(base)
            for section, key in removed:
                if key == "noise_v_rms":
                    prof[section][key] = 0.0
                else:
                    del prof[section][key]
            rig = tmp / f"rig{k}.yaml"
            rig.write_text(yaml.safe_dump(prof, sort_keys=False))
            cfg = load_config(ROOT / "configs" / "feng2017-c4.yaml", [f"rig={rig}", "iterations=20"])
            run = open_run(run_experiment(cfg, tmp / f"c4-{k}.h5").path)
            print(label)
            to_corner = []
            for i in ITERATIONS:
                it = run.iterations[i]
                loc = np.asarray(it.state["hf_locations"], int)
                e = np.asarray(it.e, float)
                ref = envelope_peaks(e, FS)
                env = band_envelope(e, FS, (FS / 8, FS / 4))
                off = match_offsets(loc, ref)
                on_peak = match_offsets(loc, envelope_peaks(e, FS, count=None, rel_height=0.5))
                d = loc[:, None] - CORNERS[None, :]
                to_corner += list(d[np.arange(loc.size), np.argmin(np.abs(d), axis=1)])
                print(f"  iteration {i:2d}: DWT {loc.tolist()}  envelope peaks {ref.tolist()}  "
                      f"within 6: {int(np.sum(np.abs(off) <= 6))}  on a peak: {int(np.sum(np.abs(on_peak) <= 6))}  peak/median {env[ref].min() / np.median(env):.2f}")
            print(f"  DWT location - nearest corner: median {np.median(to_corner):+.1f} samples, "
                  f"range {min(to_corner):+.1f} .. {max(to_corner):+.1f}")
            e15 = np.asarray(run.iterations[15].e, float)
            moved = [(high_frequency_locations(np.concatenate([np.zeros(s), e15[:e15.size - s]]), FS) - s).tolist()
                     for s in (1, 2, 3)]
            print(f"  iteration 15's error delayed by 1, 2, 3 samples: DWT (less the delay) {moved}")
    z = closed_loop_mode(base)
    h = np.real(z ** np.arange(350))
    x = np.zeros(500)
    x[150:] = h
    print(f"impulse at 150 through the closed-loop mode at {abs(np.angle(z)) * FS / (2 * np.pi):.1f} Hz "
          f"(|z| = {abs(z):.5f}, {-1 / np.log(abs(z)):.0f} samples): "
          f"DWT {high_frequency_locations(x, FS, count=1).tolist()}  envelope {envelope_peaks(x, FS, count=1).tolist()}")


if __name__ == "__main__":
    main()
