# Lee, Wang & Chien 2008, sections 2 and 7, on real hardware: a DAQ card with 12-bit A/D and
# D/A at 1 kS/s, AO0 to the x30 power amplifier, AI0 from the strain-gauge amplifier.
# Hardware-timed single-point mode: the card's clock paces a read-compute-write loop on the
# host, so SCILC's in-trial feedback u = u_ff + K e (eq. 4, K = -5) is closed sample by
# sample. Every late sample fails the iteration (see docs/howto/hardware.md for the rate
# this host keeps up with).
name: lee2008-12bit-daqmx-sp
description: >-
  Lee 2008 rig on an NI card, hardware-timed single point at 1 kS/s: AO0 -> x30 amplifier,
  AI0 <- strain-gauge amplifier (+0.2...-1 V for -8...40 um), 12-bit AO/AI.
driver: nidaqmx
device: Dev1
mode: single_point
fs_hz: 1000.0
ao:
  channel: ao0
  range_v: [-5.0, 5.0]
  bits: 12
ai:
  channel: ai0
  range_v: [-1.0, 1.0]
  bits: 12
  terminal: diff
amplifier:
  gain: 30.0                      # power amplifier, x30
sensor:
  gain_v_per_um: -0.025           # +0.2 V at -8 um, -1 V at 40 um
  offset_v: 0.0
  noise_v_rms: 0.001192           # section 7.2: 0.15 % of a 32 um stroke, with the ADC's share removed
stroke_um: [-8.0, 40.0]
limits:
  command_v: [-1.0, 5.0]          # keeps the actuator within -30...+150 V
  slew_v_per_s: null
safe_output_v: 0.0
