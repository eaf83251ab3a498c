# Performance benchmark: 10 s iterations at 10 kHz (100000 samples) of basis-function
# ILC during walking, drive frequencies of Fig. 5.10.
description: >-
  Basis-function ILC, walking, 10 s per iteration at 10 kHz, drive frequencies of
  Fig. 5.10 (two iterations each).
seed: 5
rig: piezo-stepper
drive:
  mode: between
  experiment: walking
  sequence: fig_5_10
  iterations_per_frequency: 2
  duration_s: 10.0
  c_r_um_per_rad: 0.3
iterations: 5
controller:
  law: alpha_basis
  n_functions: 30
  W_du: 4.68e-17
