# Aarnoudse (2019) Table 5.2 / Figs. 5.10-5.11: basis-function alpha-domain ILC during
# open-loop walking (Definition 1.1, y_d = c_r alpha), drive frequency 1-9 Hz changing
# between iterations.
description: >-
  Basis-function ILC, walking, c_r = 3e-7 m/rad, 30 inverse quadratic RBFs (eta = 1),
  W_e = 1, W_u = 0, W_du = 4.68e-17; drive frequencies of Fig. 5.10, two iterations each.
seed: 2
rig: piezo-stepper
drive:
  mode: between
  experiment: walking
  sequence: fig_5_10           # 1, 3, 7, 5, 9, 4 Hz
  iterations_per_frequency: 2
  duration_s: 1.0
  c_r_um_per_rad: 0.3
iterations: 15
controller:
  law: alpha_basis
  basis: inverse_quadratic
  n_functions: 30
  eta: 1.0
  W_e: 1.0
  W_u: 0.0
  W_du: 4.68e-17
watchdog:
  # The total error rises whenever the drive frequency changes, because the step
  # depends on it (section 4.5, Fig. 5.4; the law does not model it), while the
  # deviation from the trend line keeps falling. A rise over the best iteration is
  # therefore not divergence here; a rise over the initial error still is.
  rise_over_best: null
  rise_over_initial: 2.0
