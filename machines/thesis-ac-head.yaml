# The positioning head of the dissertation (Trujillo, ch. 3, Fig. 3.1, Eq. 3.7):
#   D(A, C) = Rz(C) Rx(90 deg) Rz(A)   (Hamilton products; Eq. 3.7's printed vector is (w, x, y, z): trap 1)
# The dissertation leaves the tool direction in the moving frame implicit (trap 3); here the tool lies along
# the moving y axis, so the tool axis is (-sin A cos C, -sin A sin C, cos A): A = 0 is the vertical tool and
# the pole of C, as on a standard A/C head.  A is limited to the +-90 deg of Eq. 3.12; C is endless.
# The limits are the same mid-size figures as ac-head.yaml (the dissertation gives none).
name: thesis-ac-head
description: Eq. 3.7 head, D = Rz(C) Rx(90) Rz(A), tool along the moving y axis, 100 mm pivot
joints:
  x: {min_mm: -1000, max_mm: 1000, vmax_mm_s: 500, amax_mm_s2: 3000, jmax_mm_s3: 50000}
  y: {min_mm: -800, max_mm: 800, vmax_mm_s: 500, amax_mm_s2: 3000, jmax_mm_s3: 50000}
  z: {min_mm: -600, max_mm: 600, vmax_mm_s: 400, amax_mm_s2: 3000, jmax_mm_s3: 50000}
  a: {min_deg: -90, max_deg: 90, vmax_deg_s: 60, amax_deg_s2: 600, jmax_deg_s3: 6000}
  c: {vmax_deg_s: 90, amax_deg_s2: 900, jmax_deg_s3: 9000}     # no min/max: endless
kinematics:
  type: thesis_head
  c_joint: c
  a_joint: a
  tool_direction: [0, 1, 0]   # the moving y axis (trap 3)
  pivot_mm: 100
  tool_length_mm: 0
  pole_deg: 0.02
program:
  tcp_default: false
  tcp_on_codes: [G43.4, G43.5]
  tcp_off_codes: [G49]
controller:
  period_ms: 1
  rapid_mm_s: 500
interpolation:
  corner_deg: 30
  linear: {}
  biarc: {}
  subdivision: {}
