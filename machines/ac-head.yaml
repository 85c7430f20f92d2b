# An ISO A/C fork head (ISO 6983 axis names, right-hand positive rotations of the tool): C about the machine
# Z axis carried by the ram, A about X carried by C, tool along +Z at A = 0.  The rotary axes meet at the
# pivot point, which X Y Z position; the tool tip is pivot_mm + tool_length_mm from it along the tool axis.
# A mid-size gantry mill's figures (not one vendor's data sheet): 30 m/min rapid, 0.3 g on the linear axes.
name: ac-head
description: ISO A/C fork head (C about Z, A about X, tool +Z at A = 0), 150 mm pivot
joints:
  x: {min_mm: -1000, max_mm: 1000, vmax_mm_s: 500, amax_mm_s2: 3000, jmax_mm_s3: 50000}
  y: {min_mm: -800, max_mm: 800, vmax_mm_s: 500, amax_mm_s2: 3000, jmax_mm_s3: 50000}
  z: {min_mm: -600, max_mm: 600, vmax_mm_s: 400, amax_mm_s2: 3000, jmax_mm_s3: 50000}
  a: {min_deg: -110, max_deg: 110, vmax_deg_s: 60, amax_deg_s2: 600, jmax_deg_s3: 6000}
  c: {min_deg: -3600, max_deg: 3600, vmax_deg_s: 90, amax_deg_s2: 900, jmax_deg_s3: 9000}
kinematics:
  type: ac_head
  head_axes:                  # ram first
    - {joint: c, direction: [0, 0, 1]}
    - {joint: a, direction: [1, 0, 0]}
  tool_direction: [0, 0, 1]   # tool frame: from the tip towards the spindle
  pivot_mm: 150               # pivot point to the spindle gauge line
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
