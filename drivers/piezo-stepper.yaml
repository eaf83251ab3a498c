# Aarnoudse (2019), chapters 1, 4 and 5: a piezo-stepper actuator with two clamp
# elements and two shear groups driven by four amplifier channels, open loop, and a
# position encoder sampled at 10 kHz. The actuator is simulated
# (ilcrun.drivers.stepper.PiezoStepper); its disturbance parameters were calibrated
# against the thesis' open-loop numbers only (Table 5.2, Figs. 4.4, 4.13).
name: piezo-stepper
description: >-
  Piezo-stepper (Aarnoudse 2019): clamps and shears at +-150 V standard waveforms,
  amplifier limits +-250 V per channel, sitoff/liftoff of Table 4.1, tilted-clamp
  disturbance, take-over slip, rate-dependent step, Prandtl-Ishlinskii shear
  hysteresis; encoder 1 nm at 10 kHz.
driver: stepper
fs_hz: 10000.0
actuator:
  step_um: 2.10                       # step at low drive frequency, standard waveforms
  shear_waveform_v: [-150.0, 150.0]   # Fig. 1.3
  clamp_waveform_v: [-150.0, 150.0]
  sitoff_v: [-9.5, -16.0]             # Table 4.1, groups 1 and 2
  liftoff_v: [-20.5, -23.5]
  rate_kappa: 0.10                    # section 4.5, Fig. 4.13
  rate_fc_hz: 8.0
  hysteresis_w0: 0.70                 # section 4.1, Fig. 4.2
  hysteresis_radii_v: [8.0, 25.0, 60.0]
  hysteresis_weights: [0.14, 0.10, 0.06]
  tilt_sitoff_um: [0.200, -0.175]     # sections 4.3-4.4 (the four sum to 0)
  tilt_liftoff_um: [-0.135, 0.110]
  tilt_width_rad: 0.10
  tilt_lag_rad: 0.20
  slip_positive: [1.0, 1.0]           # Fig. 4.12
  slip_negative: [-0.9, -0.6]
  slip_width_rad: 0.12
limits_v:
  clamp: [-250.0, 250.0]
  shear: [-250.0, 250.0]
encoder:
  resolution_nm: 1.0
  noise_nm: 1.0
