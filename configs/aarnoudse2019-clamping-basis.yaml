# Aarnoudse (2019) Table 5.2 / Fig. 5.9: basis-function alpha-domain ILC during open-loop
# clamping (Definition 1.2, y_d = 0), drive frequency 1-15 Hz changing between iterations.
description: >-
  Basis-function ILC, clamping, 30 inverse quadratic RBFs (eta = 1), W_e = 1, W_u = 0,
  W_du = 3.6e-17; drive frequencies of Fig. 5.9, two iterations each, 1 s per iteration.
seed: 1
rig: piezo-stepper
drive:
  mode: between
  experiment: clamping
  sequence: fig_5_9            # 1, 7, 11, 10, 6, 2, 9, 15 Hz
  iterations_per_frequency: 2
  duration_s: 1.0              # whole steps in 1 s, at least 2
iterations: 15
controller:
  law: alpha_basis
  basis: inverse_quadratic
  n_functions: 30
  eta: 1.0
  W_e: 1.0
  W_u: 0.0
  W_du: 3.6e-17
