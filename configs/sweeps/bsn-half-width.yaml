# Lee, Wang & Chien 2008, section 5: the half width B of the B-spline network filter
# trades noise rejection against tracking bandwidth. SCILC with L = K = -5 as in
# Fig. 12a, B from 3 to 6.
name: bsn-half-width
description: SCILC, L = K = -5, BSN half width B = 3 ... 6 (Lee 2008 sec. 5, Fig. 12a)
base: ../lee2008-scilc-bsn.yaml
grid:
  controller.filter.half_width: {start: 3, stop: 6, step: 1}
jobs: 2
check:
  - status in (converged, completed)
  - final_rms_pct < 0.5
