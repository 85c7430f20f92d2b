"""Time law: u(t) along any interpolated path at the programmed feed within every joint's limits.

One time law serves linear, biarc and subdivision paths (``plan.plan_time_law``):

* feed: F along the tool tip under TCP, along the X Y Z joints without (LinuxCNC's rule), rotary-only
  blocks in deg/min, G93 inverse time (the block's feed is its length * F per minute), rapids at the
  machine's rapid rate and per-joint rapid velocities; never exceeded (``measure``, ``profile``);
* limits: |v| <= vmax, |a| <= amax, |jerk| <= jmax for every joint, measured on the emitted joints by
  finite differences at the period and re-planned locally until they hold within ``limits.TOLERANCE``
  (2e-3, i.e. ratios <= 1.002; planned with margins ``grid.PLAN_MARGIN``);
* jerk-limited feed ramps: an FIR (moving-average) S-curve over Tj = M periods, with acceleration budgets
  min(amax, jmax Tj) where the path acceleration does not reverse within one filter length, min(amax, jmax Tj / 2)
  where it does (``profile``, ``reversal``);
* rests at program start/end, dwells (held samples), stops, tool changes, M-codes, TCP switches and corners
  that cannot be passed within the limits (``grid.CORNER_FRACTION``);
* sampling solves Farouki's interpolation equation (21) per reference point on the exact arc length, so the
  feed is met without a Taylor interpolator's drift: by a quintic Hermite inverse u(s) on each grid interval,
  certified against the exact arc length when the grid is built (``hermite.hermite_inverse``: its miss may move
  no joint by more than ``grid.HERMITE_JERK_SHARE`` of jmax T^3, nor exceed ``grid.HERMITE_TOL_ABS``), else
  by Newton's method (``measure.PathMeasure.invert``); the quadrature splits where the path's speed loses
  smoothness (a biarc's arc joints, a subdivision path's spans);
* curvature jumps of C1 paths (a biarc's keys and arc joints) are planned as one-period jerk spikes
  (``curvature.KINK_JERK_SHARE``).
"""

from .measure import PathMeasure
from .plan import TOLERANCE, TimeLawResult, check_stream, plan_time_law, ratio_components

__all__ = ["PathMeasure", "TOLERANCE", "TimeLawResult", "check_stream", "plan_time_law", "ratio_components"]
