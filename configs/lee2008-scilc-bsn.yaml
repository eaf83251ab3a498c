# Lee, Wang & Chien 2008, Fig. 12a: SCILC (eq. 4) with a BSN filter of half width B = 4,
# tracking a 10 Hz single sinusoid of 32 um, five cycles per iteration, on the 12-bit rig.
name: lee2008-scilc-bsn
description: SCILC + BSN (B = 4, L = K = -5), single sinusoid 10 Hz / 32 um (Lee 2008 Fig. 12a)
seed: 2008
rig: lee2008-12bit
trajectory:
  kind: sine
  frequency_hz: 10.0
  stroke_um: 32.0
  offset_um: 0.0
  cycles: 5
iterations: 50
controller:
  law: scilc
  learning_gain: -5.0
  feedback_gain: -5.0
  filter:
    kind: bsn
    half_width: 4
