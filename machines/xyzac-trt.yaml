# LinuxCNC's xyzac-trt-kins sim machine (configs/sim/axis/vismach/5axis/table-rotary-tilting/xyzac-trt.ini):
# A tilts the table about X, the C rotary table rides on A and carries the part; fixed vertical spindle.
# Kinematics parameters as its HAL file sets them: y-offset 20, z-offset 10, x/y/z-rot-point 0,
# conventional-directions 0 (the formulas of trtfuncs.c as written), tool-offset = the tool table's Z of the
# tool in the spindle (the impeller demo uses no tool offset: 0).  Limits, velocities and accelerations are
# the INI's [JOINT_n] values; servo period 1 ms.
name: xyzac-trt
description: LinuxCNC xyzac-trt-kins sim (A tilt table, C rotary table), limits of its INI
joints:
  x: {min_mm: -200, max_mm: 200, vmax_mm_s: 20, amax_mm_s2: 300, jmax_mm_s3: 3000}
  y: {min_mm: -100, max_mm: 100, vmax_mm_s: 20, amax_mm_s2: 300, jmax_mm_s3: 3000}
  z: {min_mm: -120, max_mm: 120, vmax_mm_s: 20, amax_mm_s2: 300, jmax_mm_s3: 3000}
  a: {min_deg: -100, max_deg: 50, vmax_deg_s: 30, amax_deg_s2: 300, jmax_deg_s3: 3000}
  c: {min_deg: -36000, max_deg: 36000, vmax_deg_s: 30, amax_deg_s2: 300, jmax_deg_s3: 3000}
# Jerk: LinuxCNC 2.9 is not jerk-limited and the INI gives none.  Chosen here: 10 x the acceleration limit
# per second (full acceleration reached in 0.1 s, 100 servo periods).
kinematics:
  type: trt
  table_axes:                 # base first: A on the base, C on A
    - {joint: a, direction: [1, 0, 0], point_mm: [0, 20, 10]}   # rot-point + (0, y-offset, z-offset)
    - {joint: c, direction: [0, 0, 1], point_mm: [0, 0, 0]}     # rot-point
  tool_direction: [0, 0, 1]
  tool_length_mm: 0           # LinuxCNC tool-offset (motion.tooloffset.z)
program:
  tcp_default: false          # sparm=identityfirst: the sim starts in identity (joint) kinematics
  tcp_on_codes: [M428]        # remapped: switchkins-type 1 = xyzac-trt-kins
  tcp_off_codes: [M429]       # remapped: switchkins-type 0 = identity
  tool_table: linuxcnc-sim.tbl   # the sims' tool.tbl: G43 H1 (the boat demos) has length 0
controller:
  period_ms: 1                # [EMCMOT] SERVO_PERIOD = 1000000 ns
  rapid_mm_s: 35              # [TRAJ] MAX_LINEAR_VELOCITY (the joints' 20 mm/s cap it further)
interpolation:
  corner_deg: 30
  linear: {}
  biarc: {}
  subdivision: {}
