# Aarnoudse (2019) Table 5.2 / Figs. 5.2-5.5: alpha-domain ILC on a nominal grid
# (Algorithm 5.1) during open-loop walking, the same drive frequencies as
# aarnoudse2019-walking-basis for a side-by-side comparison.
description: >-
  Nominal-grid ILC, walking, f_n = 1 Hz (N = 10000 points per step), Q = 1,
  L = 1.67e8 V/m, beta = 0.3; drive frequencies of Fig. 5.10, two iterations each.
seed: 2
rig: piezo-stepper
drive:
  mode: between
  experiment: walking
  sequence: fig_5_10
  iterations_per_frequency: 2
  duration_s: 1.0
  c_r_um_per_rad: 0.3
iterations: 15
controller:
  law: alpha_grid
  f_nominal_hz: 1.0
  beta: 0.3
  Q: 1.0
  L_v_per_m: 1.67e+8
watchdog:
  # The total error rises whenever the drive frequency changes, because the step
  # depends on it (section 4.5, Fig. 5.4; the law does not model it), while the
  # deviation from the trend line keeps falling. A rise over the best iteration is
  # therefore not divergence here; a rise over the initial error still is.
  rise_over_best: null
  rise_over_initial: 2.0
