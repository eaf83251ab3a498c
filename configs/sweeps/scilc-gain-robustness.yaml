# Lee, Wang & Chien 2008, section 7.2: SCILC with BSN filtering is robust to the choice
# of gains - L = K from -3 to -7 (the design value -5, +-2) all converge to the noise
# floor. `ilcrun sweep scilc-gain-robustness --check` asserts it.
name: scilc-gain-robustness
description: SCILC + BSN (B = 4), L = K in {-3 ... -7}, 10 Hz sine, 32 um (Lee 2008 sec. 7.2)
base: ../lee2008-scilc-bsn.yaml
zip:
  controller.learning_gain: [-3.0, -4.0, -5.0, -6.0, -7.0]
  controller.feedback_gain: [-3.0, -4.0, -5.0, -6.0, -7.0]
jobs: 2
check:
  - status == converged
  - final_over_floor < 2.0           # ends within 2x the rig's noise floor (0.15 % of stroke)
  - final_rms_pct < 0.3
  - max_rms_pct_after(20) < 0.5      # and stays there
