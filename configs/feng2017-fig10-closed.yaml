# Feng et al. 2017 Fig. 10, "with feedback": the same 2 um, 0.25 Hz triangle tracked by C_fb(z) of
# eq. (29) alone (uff = 0). The MAX error is an outcome of the simulated rig, not a
# calibrated number (paper: 0.019 um, 0.95 % of 2 um).
name: feng2017-fig10-closed
description: 2 um, 0.25 Hz triangle, under C_fb (eq. 29), uff = 0 (Feng 2017 Fig. 10)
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
  rig_feedback: true
  gain: 0.0
convergence:
  noise_floor_factor: null
watchdog:
  saturation_share: null
