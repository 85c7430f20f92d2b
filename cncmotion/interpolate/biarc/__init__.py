"""Quaternion biarcs (dissertation ch. 3): a C1 piecewise line-symmetric motion through the key poses, made C2
within the path tolerance by quintic Hermite blends over its curvature jumps (``c2: blend``, ``blend.py``).

Orientation.  The key quaternions q_i (signs made consistent) are points of the image space.  Each key
interval [u_i, u_{i+1}] of length h is one biarc: two rational quadratic arcs in standard form
(Eqs. 3.22-3.23) with control quaternions (Eqs. 3.28-3.31, alpha = beta)::

    Q0 = q_i,  Q1 = Q0 + alpha T_i,  Q3 = Q4 - alpha T_{i+1},  Q4 = q_{i+1},  Q2 = (Q1 + Q3) / 2

where T_i is the tangent dC/du at key i and alpha = Delta_1 / (2 w1) = Delta_2 / (2 w3) (Eqs. 3.26-3.27).
With per-arc weights w1, w3 the interval is split so that alpha = beta holds:
Delta_1 = h w1 / (w1 + w3), Delta_2 = h w3 / (w1 + w3), hence alpha = h / (2 (w1 + w3)).  Each arc is
evaluated with its local parameter t = (u - u_arc) / Delta (Eq. 3.32).  A weight below 1 gives an
elliptic arc, 1 a parabolic, above 1 a hyperbolic one.  Each arc lies in one hyperplane through the
origin of R^4 (Eq. 3.6), so every piece is a line-symmetric motion.

Continuity, stated exactly.  The homogeneous curve C(u) in R^4 (the rational arcs before any
normalization) passes through every key (C(u_i) = q_i exactly) and is C1 everywhere: at the key and at
the arc junction Q2 both one-sided derivatives are equal (dC/du = T_i at the keys).  The rotation it
describes is the normalized curve q(u) = C(u) / |C(u)|, which is also C1 because the normalization is
smooth away from 0 (|C| > 0 is checked).  At a key its derivative is the part of T_i orthogonal to q_i,
dq/du = T_i - (q_i . T_i) q_i, so the normalized curve does not reproduce T_i itself unless T_i is
orthogonal to q_i (the Eq. 3.4 tangents are; the chord tangents of Fig. 3.3 are not).  Second
derivatives jump at keys and arc junctions (C1, not C2).  ``path(u, order)`` returns derivatives of the
normalized curve (analytic, orders 1 and 2); ``path.homogeneous(u, order)`` those of C(u).

C2 blend (``c2: blend``, the default; ``blend.py`` states it in full).  Where the key poses carry a path
tolerance (``KeyPoses.tolerance_mm`` / ``tolerance_deg``: G64), a window around every arc junction and inner key
is replaced, in C(u) and in the position curve alike, by the quintic Hermite of the biarc's value, first and
second derivative at the window's ends: the motion is C2, and the window is as long as half the distance to the
next break allows and the blend's departure from the C1 biarc, verified by sampling, stays within ``c2_share``
(default 1/2) of the tolerance (tool tip mm, rotation deg).  A key inside a window is then passed within that
share, not exactly; where the tolerance is 0 (G61, G61.1, the run's ends) or the keys carry none, nothing is
blended and the path is the C1 biarc described here.  ``c2: off`` keeps the C1 biarc everywhere.

Position.  The tool tip (TCP programs) or the linear joints (joint programs: program X Y Z are joint
coordinates; needs ``keys.kinematics``, else the key tips are used) follow the same biarc
construction in R^3 in the same path parameter u (own weight ``position_weight``, default 1: parabolic,
i.e. piecewise polynomial quadratic), with tangents (p_{i+1} - p_{i-1}) / (u_{i+1} - u_{i-1}) (ends:
the end chords) limited as described below, so position and orientation reach every key at the same u
and stay in step.  A block that only turns the tool keeps its position still (zero chord, zero
tangents at both of its keys).

Parameterization.  ``parameterization: chord`` (default): knot spacing
h_i = sqrt(|p_{i+1} - p_i|^2 + (L theta_i)^2) with theta_i the rotation angle between the keys (rad) and
L = ``angle_scale_mm`` (mm per rad): u is close to tool-tip arc length in mm where the tip moves and
to L times the turned angle where only the orientation changes, which keeps dp/du and dq/du near
constant for the time law.  ``uniform``: h_i = 2 for every key interval, i.e. Delta = 1 per arc as the
dissertation's example (Table 3.1, Figs. 3.4-3.8).  u is geometry only; the time law chooses u(t)
(DESIGN.md trap 5).  Coincident consecutive keys (a zero-length block) are refused: they must not
reach an interpolator.

Tangents.  ``tangent: local`` (Fig. 3.3): direction of q_{i+1} - q_{i-1}, end tangents along the end
chords.  ``tangent: angular_velocity`` (Eq. 3.4): T_i = omega_i q_i / 2 with omega_i (a pure
quaternion, workpiece frame) along the rotation axis from q_{i-1} to q_{i+1} (ends: end chords), or
given per key.  ``tangent: joints``: the image under the machine's forward kinematics of the Fig. 3.3
estimate of the rotary joints' rate (``joint_tangents``): tangent to the head's constraint manifold
(Eq. 3.8) at every key, so a key at the pole is left along the programmed C.  Magnitude
(``tangent_magnitude``):

* ``chord`` (default): the finite-difference estimate |q_{i+1} - q_{i-1}| / (u_{i+1} - u_{i-1})
  (angular_velocity: the rotation angle over the same span) times ``tangent_scale``, then limited so
  that no biarc can loop: |T_i| <= (w1 + w3) c / h for both adjacent intervals (c the chord length,
  h the knot spacing), and T_i = 0 where it points backwards along an adjacent chord (a turn over 90
  degrees: the motion stops at that key instead of looping).  With these limits the control points of
  every biarc project monotonically onto its chord, so by the variation-diminishing property the curve
  does too: no loops, no overshoot along the chord.  The same limiter shapes the position tangents.
* ``constant``: |T_i| = ``angular_velocity_rad_s`` / 2 for every key, the dissertation's choice
  (|dq/dt| = |omega| / 2 by Eq. 3.4; 0.2 rad/s gives the magnitude 0.1 used for Table 3.1).  "Per
  second" is the dissertation's wording: here it is per unit of u.  No limiter (as the dissertation).

Inverse kinematics (``ik``).  ``exact`` (default): the machine's ``kinematics.inverse`` (exact tool
axis).  ``projected``: the dissertation's Eqs. 3.12-3.13 for the positioning head of Eq. 3.7
(D = Rz(C) Rx(90 deg) Rz(A), (w, x, y, z) reading, atan2 and unwrapping: DESIGN.md traps 1-2), the
thesis head kinematics' ``inverse_projected``.  The interpolated quaternion leaves the head's
constraint manifold (Eq. 3.8), so the projected joints realize a tool axis that differs from the
biarc's (trap 4; ``cncmotion.compare.realized_axis_deviation_deg`` measures it).  In TCP programs the
linear joints put the tool tip on the interpolated tip path for the realized angles; in joint programs
they are the position curve either way.

Options: ``OPTIONS`` in ``options.py`` (defaults, allowed values, meaning; ``cncmotion convert --help`` lists
them); unknown keys and bad values raise ``MotionError`` naming the allowed ones.  The modules:
``spline.py`` (rational quadratic arcs, ``biarc_spline``) and its compiled ``spline_kernels.py``,
``tangents.py``, ``path.py`` (``BiarcPath`` and what the time law asks of it), ``blend.py`` (the C2 blend),
``build.py`` (``build_biarc``); the inverse kinematics' rates along the path are ``cncmotion.kinematics.rates``.

Table 3.1 of the dissertation is reproduced by ``{"weight": 0.5, "parameterization": "uniform",
"tangent_magnitude": "constant", "angular_velocity_rad_s": 0.2}`` (and ``"weight": 2``); with
``"ik": "projected"`` the tool axis of the joints then differs from the biarc's by up to 0.507 deg
(weight 0.5) and 0.170 deg (weight 2), DESIGN.md trap 4.  Beware that with weight 0.5 there
alpha (|T_i| + |T_{i+1}|) = 0.2 exceeds every key chord of Table 3.1 (0.07 .. 0.15), so every biarc
doubles back along its chord around its junction Q2 (kinks in the C-space plot, and a time law must
nearly stop there); the default ``chord`` tangents cannot do that.

For joint programs on the thesis head, ``ik: projected`` also has no trouble at the pole (A = 0, where
the tool axis does not fix C): it reads C from the whole quaternion.  The exact-axis IK must there
turn C to the direction in which the interpolated tool axis leaves the pole, which the program's C
need not match.
"""

from __future__ import annotations

from .build import biarc_knots, build_biarc
from .options import DEFAULT_OPTIONS, OPTIONS, validate_options
from .path import BiarcPath
from .spline import RationalQuadraticSpline, biarc_spline
from .tangents import angular_velocity_tangents, chord_directions, joint_tangents, limit_tangents, local_tangents

__all__ = ["DEFAULT_OPTIONS", "OPTIONS", "BiarcPath", "RationalQuadraticSpline", "angular_velocity_tangents",
           "biarc_knots", "biarc_spline", "build_biarc", "chord_directions", "joint_tangents", "limit_tangents",
           "local_tangents", "validate_options"]
