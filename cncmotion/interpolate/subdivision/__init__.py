"""Dual-quaternion subdivision motion (dissertation ch. 4, Eqs. 4.2-4.7; Appendix A): the 4-point scheme, or a
6-point C2 one (option ``scheme``, "Schemes" below).

The key poses of a run become unit dual quaternions Q_i = dq_from_pose(q_i, tip_i) (signs made
consistent first), and the 4-point interpolatory scheme (Eqs. 4.2-4.3, ``geometry.fourpoint``) refines
them component-wise as points of R^8: every round keeps the old points and inserts

    Q_{i+1/2} = (1/2 + w)(Q_i + Q_{i+1}) - w(Q_{i-1} + Q_{i+2})
              = S_i + 2w (S_i - T_i),  S_i = (Q_i + Q_{i+1})/2,  T_i = (Q_{i-1} + Q_{i+2})/2     (4.4, 4.7)

so each new pose lies on the line of the image space through the midpoint dual quaternions S_i and T_i:
a screw motion (Fig. 4.2).  The limit motion over the path parameter u in [0, N-1] (point i of the
polygon at u = i, level-k point j at u = j 2^-k; the polygon is the n keys, N = n, ``knots`` = 0, 1,
..., n-1, unless grading inserts poses into long blocks, see "Uneven blocks") is C1 for 0 < w < 1/8; w = 1/16 (default)
reproduces cubics.  The homogeneous limit curve Q(u) is normalized only for output: tool tip
t = 2 vec(S R*) / |R|^2 and orientation R / |R| for Q = (R, S).

Options: ``OPTIONS`` in ``options.py`` (``scheme``, ``w``, ``ends``, ``start_velocity`` / ``end_velocity``,
``position``, ``tol_mm`` / ``tol_deg``, ``max_level``, ``grade``, ``ik``: defaults, allowed values, meaning; ``cncmotion
convert --help`` lists them); unknown keys and bad values raise ``MotionError`` naming the allowed ones.
``position: separate`` subdivides the tip positions (R^3) and the orientation quaternions (R^4) apart with the
same scheme, so collinear programmed tips stay on their line (DESIGN.md trap 6); ``auto`` chooses it for
tool-tip (TCP) keys.  ``ends: tangent`` puts two ghost poses beyond each end, the inner one solving Eq. 4.5
for the end tangent (``geometry.fourpoint.ghost_before`` / ``ghost_after``), the outer one on the cubic
through the end poses with that tangent.

Schemes (``scheme``).  ``4point`` is the rule above (C1).  ``6point`` (the default: on the impeller and LinuxCNC's
boat demo it plans 3.5 % and 6.8 % faster, README "Subdivision schemes") is the Dubuc-Deslauriers rule
Q_{i+1/2} = [150 (Q_i + Q_{i+1}) - 25 (Q_{i-1} + Q_{i+2}) + 3 (Q_{i-2} + Q_{i+3})] / 256, the same construction
(an affine combination of the midpoint dual quaternions of the symmetric pairs, (300 S_i - 50 T_i + 6 U_i) / 256)
with one more pair: it reproduces quintics and its limit motion is C2 (``schemes.py``: spectrum, stencils, bound
constants).  Its ends are ``tangent`` only: four ghost poses beyond each end on the cubic through the three end
poses with the end tangent, the innermost ghost at each end then set so that the limit tangent at the end key is
that tangent exactly (``polygon._six_point_ghosts``); every key and ghost is a point of the limit, so every key
pose is interpolated.  Its evaluation uses the exact limit tangents and second derivatives at the refined points
(left eigenvectors of its local subdivision matrix), so the quintic Hermite curve below is C2 and its second
derivative converges to the limit's; with the 4-point scheme the second differences it reads instead do not
converge (C^(2-)), and the joints' curvature in the feed measure swings between refined points (on the
impeller's lines 246-248 its steepest change, joint Z's, is 19 times the 6-point one's:
``benchmarks/bench_subdivision_schemes.py``).
``w`` and ``double`` ends are the 4-point scheme's: with ``6point`` a ``w`` other than its default 1/16 and ``double``
ends are refused.

Uneven blocks (``grade``).  The scheme is uniform in the key index, so a long block next to a short
one carries the long block's speed into the short one: the tip overshoots the short block's end, stops
and runs back (the tip speed |d tip/du| nearly vanishes while the rotary axes still turn, so the feed
measure stops being a coordinate).  Before refining, each block is
therefore split into n_i equal parts, the least counts for which neighbouring parts differ in length
by at most the factor ``grade`` (length: tip chord, or ``GRADE_MM_PER_RAD`` times the orientation
angle where that is longer).  The inserted poses are the programmed straight block: tips on the
chord and, where the keys carry the machine's kinematics (``keys.kinematics``), the
orientation of the linearly interpolated joints (what the program's axes mean), else the slerp of
the key orientations.  The path's ``knots`` stay one per key pose, at the inserted-pose index of
each key (not 0, 1, ..., n-1 once a block is split); ``levels`` and the bounds are per part.
``grade: 0`` is the dissertation's scheme on the keys alone.
The end tangent (without ``start_velocity`` / ``end_velocity``) is the parabola's through the three end points at
u = 0, 1, 2; on a straight line whose second interval is r times the end one it is (3 - r) / 2 of the end chord,
backwards from r = 3 on (the curve runs past the end and back: a kink no feed can follow).  Grading keeps r <= 2
unless a block is more than 512 times shorter than its neighbour (``MAX_PARTS``: a 31 nm block after a 34 um one,
where a zigzag turns back); at an end where r > ``polygon.UNEVEN_END_RATIO`` (2.5) the tangent is then the
parabola's at the chord-length parameters (``polygon.uneven_end_tangents``), which is the end chord on a line.

With ``double`` ends the limit motion has zero velocity dQ/du at the first and last key: near an end
the boundary rule contracts first differences by 0.41 per round instead of 1/2 (eigenvalues of its
local subdivision matrix 1, 0.410, 0.152, -0.0625), so Q(u) - Q(0) behaves like u^1.29.  The motion is
still C1, but the time law must not divide by |d tip/du| at the ends.  ``tangent`` ends have none of this.

Evaluation at arbitrary u (the time law samples at the controller period; the 4-point scheme's figures, the
6-point ones in ``schemes.py``).  Each key interval i is
refined to its own level k_i, the least for which the certified bound below is within tol_mm and
tol_deg.  Between consecutive level-k points the motion is the quintic Hermite interpolant,
component-wise in R^8 (R^7 for ``separate``), of the points p_j, the exact limit tangents m_j and
second-derivative values a_j at them.  m_j is Eq. 4.5,
m_j = 2^K/(1 - 4w) [(p_{j+1} - p_{j-1})/2 - w (p_{j+2} - p_{j-2})], applied at level K = k + 2, where
every level-k vertex is regular (its 7-point neighbourhood refined by the interior rule; with
``double`` ends the end vertex itself has tangent 0).  a_j is the level-K second difference times
4^K (the limit has no second derivative in general: for w = 1/16 it is C^(2-)); at the keys it is
taken at level 2 for both neighbouring intervals, so one value serves every level.  The curve passes
through every level-k point (so through every key exactly), with the limit tangent there and the same
second derivative on both sides: it is C2 everywhere, also where neighbouring key intervals use
different levels (the time law's jerk sees no curvature jumps); it is then normalized.  Derivatives
(orders 1 and 2) are analytic: the dual velocity (Appendix A, ``geometry.dualvel``) of the Hermite
curve gives the angular velocity omega, the quaternion rate (1/2) omega q and the tip velocity
v0 + omega x tip; order 2 from its derivative.

The modules: ``options.py``, ``grading.py``, ``polygon.py`` (key points, end ghosts), ``refine.py`` and its
compiled ``refine_kernels.py`` (certified refinement), ``quintic.py``, ``curve.py`` (``HermiteCurve``),
``path.py`` (``SubdivisionPath`` and what the time law asks of it) with the compiled ``eval_kernels.py``, and
``build.py``; the inverse kinematics' rates along the path are ``cncmotion.kinematics.rates``.

Error bound (``SubdivisionPath.bound_mm`` / ``bound_deg`` per key interval), checked against the
level-(k+2) points, which lie exactly on the limit curve Q (the scheme interpolates).  Let L be the
polygon of those points and D the largest second difference |p_{j-1} - 2p_j + p_{j+1}| of them centred
on [i - h, i + 1 + h] (h = 2^-(k+2)).  One round moves each new point off the midpoint of its old edge
by w |D2_j + D2_{j+1}| <= 2w D and maps second differences to (1/2 - 2w) D2_j - w (D2_{j-1} + D2_{j+1})
(old points) and 2w (D2_j + D2_{j+1}) (new points), so for 0 < w <= 1/8 they contract by at least 1/2
per round (the ``double`` boundary rule too, reading the ghost as a point).  Summing the moves of all
later rounds, |Q - L| <= 2w D (1 + 1/2 + 1/4 + ...) = 4w D on the interval.  On each level-(k+2)
interval [x_j, x_{j+1}] the Hermite curve H differs from its own chord by at most max|H''| / 8 (per
interval length squared), bounded by the largest Bernstein coefficient B_j of H'' there (convex hull),
and its chord from L by at most max(|H - Q|(x_j), |H - Q|(x_{j+1})), computed exactly.  So, for the
real part R and the dual part S separately,

    e = max_j [ max(|H - Q|(x_j), |H - Q|(x_{j+1})) + B_j / 8 ] + 4w D.

With rho a lower bound of |R| of H on the interval (distance from 0 to its chords minus the Hermite
term) and sigma an upper bound of its |S|:

    orientation angle <= 2 arcsin(e_R / rho)
    tool tip          <= 2 [e_S / (rho - e_R) + sigma e_R / ((rho - e_R) rho)]      (t = 2 vec(S R^-1))

Because the scheme and the Hermite step are linear, they commute with a constant change of the fixed
frame (left multiplication by a translation); each key interval is therefore refined in a frame with
its origin at its first key's tip, which keeps sigma (and so the bound) independent of where the part
sits on the table.  With ``separate`` the tip bound is e of the tip components directly.  The bound is
rigorous up to rounding; measured errors against many more rounds are 1.5-3 times smaller (4-point; for the
6-point scheme, whose bound has the same second-order D term but a smoother limit, 10^2-10^4 times smaller).  The rounds
themselves are ``geometry.fourpoint.refine`` on a batch of windows; the candidate level's data, the Hermite
curve at the level points and the bound are one compiled pass over the windows (``_candidate_kernel``).

Trap 6.  The screw motion between poses moves the tip off the programmed straight line even where
the tips are collinear; ``tip_deviation_from_polyline(path, keys)`` measures the tip's distance from
each block's programmed segment (any ``Path``).
"""

from __future__ import annotations

from .build import build_subdivision, fourpoint_curve, subdivision_curve, tip_deviation_from_polyline
from .curve import HermiteCurve
from .grading import grade_counts, graded_keys
from .options import DEFAULT_OPTIONS, OPTIONS, validate_options
from .path import SubdivisionPath
from .polygon import extended_polygon, key_points
from .schemes import SCHEMES, make_scheme

__all__ = ["DEFAULT_OPTIONS", "OPTIONS", "SCHEMES", "HermiteCurve", "SubdivisionPath", "build_subdivision",
           "extended_polygon", "fourpoint_curve", "grade_counts", "graded_keys", "key_points", "make_scheme",
           "subdivision_curve", "tip_deviation_from_polyline", "validate_options"]
