# Feng, Ling, Ming & Xiao 2017, section IV.A, the paper's wiring on real hardware:
#   NI PCI-6289 AO0 (16-bit) -> PI E-503.00 amplifier (x10, 0-100 V) -> P-561.3CD x axis
#   PI E-509 capacitive-sensor monitor (0-10 V for 0-100 um)       -> PCI-6289 AI0 (18-bit)
# at 2.5 kHz. Buffered finite trials: AO0 clocked by ai/SampleClock, N samples, open loop
# at the card. C_fb of eq. (29) ran in Simulink Real-Time in the paper; here it is either
# closed on the E-509's servo (feedback on the amplifier: identify the closed axis) or, in
# a single_point copy of this profile, on the host. The voltages are absolute (0 V AO is
# 0 V at the amplifier), so references are offset into the 0-100 um stroke.
name: feng2017-p561-pci6289-hw
description: >-
  PCI-6289 AO0 -> E-503 (x10) -> P-561.3CD x axis, E-509 monitor -> AI0 (0.1 V/um),
  2.5 kHz buffered finite trials (Feng et al. 2017, sec. IV.A).
driver: nidaqmx
device: Dev1
mode: buffered
fs_hz: 2500.0
ao:
  channel: ao0
  range_v: [-10.0, 10.0]          # the card's +-10 V AO range; the limits keep it at 0-10 V
  bits: 16
ai:
  channel: ai0
  range_v: [-10.0, 10.0]
  bits: 18                        # PCI-6289: 18-bit AI
  terminal: diff
amplifier:
  gain: 10.0                      # E-503.00, fixed gain 10
sensor:
  gain_v_per_um: 0.1              # E-509: 0-10 V for 0-100 um
  offset_v: 0.0
  noise_v_rms: 0.0002             # an assumption (the paper gives none); measure it on the rig
stroke_um: [0.0, 100.0]
limits:
  command_v: [0.0, 10.0]          # E-503 input 0-10 V -> 0-100 V on the piezo
  slew_v_per_s: 2000.0            # 20 V per ms at the amplifier: below its slew at the stage's load
safe_output_v: 0.0
timeout_margin_s: 2.0
model:
  description: identified P(z) of eq. (28) (tfest on a 0.1-500 Hz sweep, ZOH), AO V -> AI V
  plant:
    b: [0.0, 0.0128, -0.055, 0.113, -0.108, 0.0417]
    a: [1.0, -4.11, 7.09, -6.382, 2.983, -0.5796]
  feedback: null
