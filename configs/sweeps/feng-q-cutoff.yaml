# Feng 2017: frequency-domain ILC with a zero-phase Q filter; the Q cutoff trades
# convergence speed and final error against robustness to the unmodelled dynamics
# above it. Q cutoff 120, 180 and 240 Hz on the C1 experiment.
name: feng-q-cutoff
description: Feng 2017 frequency-domain ILC, Q filter cutoff 120 / 180 / 240 Hz
base: ../feng2017-c1.yaml
grid:
  controller.q_cutoff_hz: [120.0, 180.0, 240.0]
jobs: 2
check:
  - status in (converged, completed)
