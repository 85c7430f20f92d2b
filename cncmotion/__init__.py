"""cncmotion: 5-axis CNC toolpath post-processor and interpolator.

Pipeline (each stage a subpackage, arrays not objects per block)::

    program text --gcode--> Program (columnar blocks)
      --machine/kinematics--> key poses (tool tip + orientation quaternion, workpiece frame)
      --interpolate--> path(u): linear | biarc | subdivision
      --timelaw--> u(t) at the programmed feed within joint limits, sampled at the period
      --kinematics--> joint values per sample
      --emit--> halstreamer text | CSV | NPY, written atomically

Conventions (stated once, here and in README "Conventions"):

* Internal units: mm, s, rad.  Degrees, mm/min and ms only at the G-code / YAML / output boundary.
* Quaternions are float arrays of shape (..., 4) ordered (x, y, z, w): scalar LAST, as the
  dissertation's Eq. 2.1 (q1, q2, q3, q4) and scipy's Rotation.  Dual quaternions are (..., 8):
  (real x y z w, dual x y z w).  Planar quaternions are (Z1, Z2, Z3, Z4) as Eq. 6.1.
* A quaternion and any non-zero multiple of it are the same rotation; curves are built homogeneous
  and normalized only where a unit is needed.  Consecutive keys are made to agree in sign.
* Batches are leading axes, components the last axis.
"""

__version__ = "0.1.0"
