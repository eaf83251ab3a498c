# Lee, Wang & Chien 2008, Fig. 12b: SCILC (eq. 4) with a BSN filter of half width B = 4,
# tracking a 10 Hz fundamental plus its 20 Hz harmonic, 32 um stroke, five cycles per iteration, on the 12-bit rig.
name: lee2008-scilc-bsn-multisine
description: SCILC + BSN (B = 4, L = K = -5), multiple sinusoid 10 + 20 Hz / 32 um (Lee 2008 Fig. 12b)
seed: 2008
rig: lee2008-12bit
trajectory:
  kind: multisine
  frequency_hz: 10.0
  stroke_um: 32.0
  offset_um: 0.0
  cycles: 5
  harmonics: [1.0, 0.5]        # fundamental and 2nd harmonic (Fig. 4, dotted)
iterations: 50
controller:
  law: scilc
  learning_gain: -5.0
  feedback_gain: -5.0
  filter:
    kind: bsn
    half_width: 4
