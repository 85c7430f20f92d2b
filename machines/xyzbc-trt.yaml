# LinuxCNC's xyzbc-trt-kins sim machine (configs/sim/axis/vismach/5axis/table-rotary-tilting/xyzbc-trt.ini,
# as installed by Debian linuxcnc-uspace 2.9): B tilts the table about Y, the C rotary table rides on B and
# carries the part; fixed vertical spindle.  Kinematics parameters as its HAL file sets them: x-offset -20,
# z-offset -15, x/y/z-rot-point 0, tool-offset = the tool table's Z (0 here).  Limits, velocities and
# accelerations are the INI's [JOINT_n] values (B's joint range -100..50 deg); servo period 1 ms.
name: xyzbc-trt
description: LinuxCNC xyzbc-trt-kins sim (B tilt table, C rotary table), limits of its INI
joints:
  x: {min_mm: -200, max_mm: 200, vmax_mm_s: 20, amax_mm_s2: 300, jmax_mm_s3: 3000}
  y: {min_mm: -100, max_mm: 100, vmax_mm_s: 20, amax_mm_s2: 300, jmax_mm_s3: 3000}
  z: {min_mm: -120, max_mm: 120, vmax_mm_s: 20, amax_mm_s2: 300, jmax_mm_s3: 3000}
  b: {min_deg: -100, max_deg: 50, vmax_deg_s: 30, amax_deg_s2: 300, jmax_deg_s3: 3000}
  c: {min_deg: -36000, max_deg: 36000, vmax_deg_s: 30, amax_deg_s2: 300, jmax_deg_s3: 3000}
# Jerk: not limited by LinuxCNC 2.9 and absent from the INI; chosen as 10 x the acceleration limit per second.
kinematics:
  type: trt
  table_axes:                 # base first: B on the base, C on B
    - {joint: b, direction: [0, 1, 0], point_mm: [-20, 0, -15]}   # rot-point + (x-offset, 0, z-offset)
    - {joint: c, direction: [0, 0, 1], point_mm: [0, 0, 0]}       # rot-point
  tool_direction: [0, 0, 1]
  tool_length_mm: 0
program:
  tcp_default: false
  tcp_on_codes: [M428]
  tcp_off_codes: [M429]
  tool_table: linuxcnc-sim.tbl   # the sims' tool.tbl: G43 H1 (the boat demos) has length 0
controller:
  period_ms: 1
  rapid_mm_s: 35
interpolation:
  corner_deg: 30
  linear: {}
  biarc: {}
  subdivision: {}
