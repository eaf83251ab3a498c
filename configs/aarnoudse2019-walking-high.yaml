# Aarnoudse (2019) Table 5.2 / Fig. 5.12, extended to 50 Hz: basis-function ILC during
# walking at high drive frequencies (200 samples per step at 50 Hz and 10 kHz).
description: >-
  Basis-function ILC, walking, drive frequency 20-50 Hz changing every iteration,
  0.5 s per iteration.
seed: 4
rig: piezo-stepper
drive:
  mode: between
  experiment: walking
  frequencies_hz: [30, 45, 25, 50, 22, 40, 20, 35, 28, 48, 32, 27, 42, 24, 38, 33]
  iterations_per_frequency: 1
  duration_s: 0.5
  c_r_um_per_rad: 0.3
iterations: 15
controller:
  law: alpha_basis
  n_functions: 30
  W_du: 4.68e-17
