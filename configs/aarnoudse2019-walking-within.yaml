# Aarnoudse (2019) Table 5.1 / Figs. 5.13-5.14: basis-function ILC while the drive
# frequency changes within steps and iterations (non-equidistant alpha samples).
description: >-
  Basis-function ILC, walking, drive-frequency profiles of Table 5.1 (each for two
  iterations), 8 s per iteration; the rank of every step's basis matrix is recorded.
seed: 3
rig: piezo-stepper
drive:
  mode: within
  experiment: walking
  sequence: table_5_1
  iterations_per_profile: 2
  duration_s: 8.0
  c_r_um_per_rad: 0.3
iterations: 9
controller:
  law: alpha_basis
  n_functions: 30
  W_du: 4.68e-17
