# Norm-optimal ILC (Amann, Owens & Rogers 1996) on the Feng 2017 axis, under C_fb (eq. 29),
# with the references and schedule of Fig. 11 as configs/feng2017-c1 ... c4: r1 = 20 Hz
# triangle of 2 um (iterations 0-10), r2 = r1 delayed 0.01 s (11-20), r3 = 0.75 r1 (21-30).
# The learning model is S P of the profile's model section (eq. 28 and 29). Weights chosen with
#   ilcrun design norm-optimal --rig feng2017-p561-pci6289 --r 1e-4 1e-3 --s 1e-2 --band-hz 5 300 \
#       --samples 500 --against-chain
# On the simulated axis the model misses a lightly damped mode at 924 Hz (|Delta| = 17 there):
# with s = 0 every r makes the update grow there (|lambda| = 12 at r = 1e-4; the run diverges
# at iteration 4). s = 0.01 widens the margin to |Delta| < 1 + s / (q |S P|^2) where |S P| is
# small: |lambda| <= 0.43 on the axis' chain, at the price of a nonzero limit error where
# |S P|^2 is not far above s (the notch of S P near 175 Hz). r = 1e-4: at most 0.8 % of the
# error at 5-300 Hz left after one iteration (max r/m = 0.0083); ||L|| = 0.0099 on the model.
name: norm-optimal-feng2017
description: norm-optimal ILC, varying triangles (Feng 2017 Fig. 11 references, compared with C1-C4)
seed: 2017
rig: feng2017-p561-pci6289
trajectory:
  kind: triangle
  frequency_hz: 20.0
  stroke_um: 2.0
  offset_um: 0.0
  cycles: 4
schedule:
  - {iteration: 11, delay_s: 0.01}
  - {iteration: 21, scale: 0.75}
iterations: 30
controller:
  law: norm_optimal
  q: 1.0
  r: 0.0001
  s: 0.01
  constraints:
    enabled: false
convergence:
  noise_floor_factor: null
  rms_pct_below: null
