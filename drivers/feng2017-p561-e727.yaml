# The x axis of the PI P-561.3CD of Feng, Ling, Ming & Xiao 2017 (sec. IV.A), driven by a
# PI E-727 digital piezo controller instead of the PCI-6289 card and E-503 amplifier: the
# E-727 plays the learned waveform from its wave table and records the stage's
# capacitive sensor with its data recorder, both on its own 20 kHz servo clock
# (50 us cycle; 8 cycles per sample at 2.5 kHz).
#
# Servo off: the wave is the piezo voltage about the operating point (50 V of 0-100 V),
# and the recorder reports the actual position in um. The model is eq. (28) with its
# units moved from the card to the controller: P(z) maps DAC V to sensor V through the
# E-503 (x10) and the E-509 (0.1 V/um), so the same coefficients map piezo V to um.
# With `servo: true` the E-727's own servo closes the loop (it is then the rig's
# feedback): the wave is the target position in um and the model must be the identified
# closed servo loop, target um -> position um (`ilcrun identify` on this profile).
name: feng2017-p561-e727
description: >-
  PI P-561.3CD x axis (100 um) on a PI E-727 (wave generator + data recorder, 20 kHz
  servo cycle), 2.5 kHz, servo off, piezo volts about 50 V; model eq. (28) (Feng et al. 2017).
driver: pi
fs_hz: 2500.0
controller: E-727
connection:
  interface: usb
  serial: "0123456789"            # the E-727's serial number (label, or 'ilcrun drivers --probe')
servo_cycle_s: 0.00005
axis: "1"
wave_generator: 1
wave_table: 1
record_tables: [1, 2]
record_options:
  applied: 7                      # piezo voltage of the axis' output channel
  measured: 2                     # actual position of the axis, um
servo: false
safe_output: 0.0                  # the operating point
timeout_s: 5.0
sensor:
  units: um
  gain_v_per_um: 1.0              # the recorder reports um
  offset_v: 0.0
  noise_v_rms: 0.002              # 2 nm RMS, as the simulated rig's sensor
stroke_um: [-50.0, 50.0]
limits:
  command_v: [-50.0, 50.0]        # 0-100 V about 50 V
  slew_v_per_s: null
  quantum_v: 0.0
model:
  description: eq. (28) of Feng et al. 2017 (piezo V -> um), no feedback (servo off)
  plant:
    b: [0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417]
    a: [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]
  feedback: null
