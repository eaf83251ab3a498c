# Norm-optimal ILC (Amann, Owens & Rogers 1996) on the Lee 2008 rig with the actuator's
# stroke as a constraint: a 10 Hz sine over 46 of the 48 um the actuator travels
# (-8 ... 40 um for a command of -1 ... 5 V, the rig's limits.command_v). The profile has no
# model section, so the plant is given here: Gp(z) of Lee sec. 7.1.2 (DAC V -> sensor V).
# Weights chosen with
#   ilcrun design norm-optimal --rig lee2008-12bit --r 1e-3 1e-2 --samples 500
# r = 1e-3: ||L|| = 0.906 on the model (r = 1e-2: 0.990), phase margin 60.5 deg, gain margin 2.03x.
# The constrained update keeps u_ff within the rig's command limits, so the driver never clips;
# with controller.constraints.enabled=false the free update asks for more and is clipped.
name: norm-optimal-lee2008-constrained
description: norm-optimal ILC within the command limits, sine 10 Hz over 46 of 48 um (Lee 2008 rig)
seed: 2008
rig: lee2008-12bit
trajectory:
  kind: sine
  frequency_hz: 10.0
  stroke_um: 46.0
  offset_um: -7.0
  cycles: 5
iterations: 20
controller:
  law: norm_optimal
  q: 1.0
  r: 0.001
  s: 0.0
  model:
    b: [0.0, -0.0823, -0.0068, 0.0564]
    a: [1.0, -0.873]
  constraints:
    enabled: true
    command_v: null             # the rig's limits.command_v, [-1, 5] V
    slew_v_per_s: null
