# Feng et al. 2017 Fig. 10, "without feedback": a 2 um triangle driven open loop through
# the identified static gain, u = r / P(1) (eq. 28), C_fb off. The run's MAX error is the
# hysteresis figure (paper: 0.1172 um, 5.86 % of 2 um). A slow triangle (0.25 Hz), so that
# the error is mostly hysteresis, not the axis dynamics.
name: feng2017-fig10-open
description: 2 um, 0.25 Hz triangle, open loop (u = r / P(1)), no feedback (Feng 2017 Fig. 10)
seed: 2017
rig: feng2017-p561-pci6289
trajectory:
  kind: triangle
  frequency_hz: 0.25
  stroke_um: 2.0
  offset_um: 0.0
  cycles: 1
iterations: 0
controller:
  law: static
  rig_feedback: false
convergence:
  noise_floor_factor: null
watchdog:
  saturation_share: null
