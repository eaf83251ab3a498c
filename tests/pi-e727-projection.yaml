# Projection ILC (Feng 2017 eq. 15) on the PI E-727 example rig, servo off (the tests run it
# against the controller double of tests/pi_double.py).
name: pi-e727-projection
seed: 2017
rig: feng2017-p561-e727
trajectory: {kind: triangle, frequency_hz: 20.0, stroke_um: 2.0, offset_um: 0.0, cycles: 4}
iterations: 10
controller:
  law: projection_ilc
  rig_feedback: false
  fir_order: 10
  lstsq_rcond: 0.001
  q_cutoff_hz: 120.0
convergence: {noise_floor_factor: null, rms_pct_below: null}
