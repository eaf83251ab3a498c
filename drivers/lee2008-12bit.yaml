# Lee, Wang & Chien 2008, sections 2 and 7: a piezoelectric actuator with a built-in
# strain gauge, a x30 power amplifier and a DAQ with 12-bit A/D and D/A at 1 kS/s.
name: lee2008-12bit
description: >-
  Piezo actuator (-8...40 um for -30...+150 V), power amplifier x30, strain-gauge
  amplifier +0.2...-1 V, 12-bit A/D and D/A at 1 kS/s (Lee, Wang & Chien 2008, sec. 2, 7).
driver: sim
fs_hz: 1000.0
dac:
  bits: 12
  range_v: [-5.0, 5.0]
amplifier:
  gain: 30.0
  limits_v: [-30.0, 150.0]        # the actuator's input range
plant:
  # The identified Gp(z) of section 7.1.2 maps DAC volts to sensor volts. The
  # amplifier (x30) and the sensor (-0.025 V/um) are blocks of their own here, so the
  # plant block carries Gp / (30 * -0.025): gain = -1/0.75 um per amplifier volt overall.
  b: [0.0, -0.0823, -0.0068, 0.0564]
  a: [1.0, -0.873]
  gain: -1.3333333333333333
  hysteresis: {kind: none}
sensor:
  # +0.2 V at -8 um, -1 V at 40 um: -1.2 V over 48 um.
  gain_v_per_um: -0.025
  offset_v: 0.0
  # Background noise about 0.15 % of a 32 um stroke (section 7.2): 0.048 um RMS in all.
  # With the ADC's quantization noise (LSB/sqrt(12) = 0.141 mV = 0.0056 um) the sensor
  # contributes sqrt(0.048^2 - 0.0056^2) = 0.0477 um = 1.192 mV RMS.
  noise_v_rms: 0.001192
adc:
  bits: 12
  range_v: [-1.0, 1.0]
stroke_um: [-8.0, 40.0]
limits:
  command_v: [-1.0, 5.0]          # amplifier input that keeps the actuator within -30...+150 V
  slew_v_per_s: null
