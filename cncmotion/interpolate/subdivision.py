"""Dual-quaternion 4-point subdivision motion (dissertation ch. 4, Eqs. 4.2-4.7; Appendix A).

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

Options (``build_subdivision(keys, options)``; unknown keys raise ``MotionError`` naming the allowed):

=================  ==========================================================================  ========
key                meaning                                                                     default
=================  ==========================================================================  ========
``w``              shape parameter, 0 < w < 1/8                                                 1/16
``ends``           ``tangent``: two ghost poses beyond each end, fixed at round 0, the inner    tangent
                   one solving Eq. 4.5 for the end tangent, the outer one on the cubic through
                   the end poses with that tangent; ``double``: the end pose entered twice at
                   every round (``fourpoint.refine``'s default, the dissertation's "take the
                   endpoints twice"; the discrete poses then equal ``fourpoint.subdivide``)
``start_velocity`` ``tangent`` ends: [wx, wy, wz, vx, vy, vz] angular velocity (rad per unit u)    auto
``end_velocity``   and tool-tip velocity (mm per unit u) at the first / last key, turned into a
                   dual-quaternion tangent by Eq. 4.6, Q' = (1/2) V Q; auto (null): the tangent
                   of the parabola through the three end poses (the chord for two keys)
``position``       ``screw``: subdivide the dual quaternions (orientation and tip coupled, the     auto
                   dissertation's motion); ``separate``: subdivide the tip positions (R^3) and the
                   orientation quaternions (R^4) separately with the same scheme, so collinear
                   programmed tips stay on their line (DESIGN.md trap 6); ``auto``: ``separate``
                   for tool-tip (TCP) keys, whose tips are what the program says, ``screw`` else
``tol_mm``         certified bound on the tool-tip distance to the limit motion, mm (> 0)       1e-3
``tol_deg``        certified bound on the orientation angle to the limit motion, deg (> 0)      1e-3
``max_level``      most refinement rounds per key interval before giving up (0..22)             18
``grade``          largest ratio of neighbouring key-interval lengths the scheme is given       2
                   (>= 1, or 0: off): longer blocks are split by programmed intermediate poses
                   (see "Uneven blocks" below)
``ik``             ``exact``: the machine's inverse kinematics, exact for the tool axis;          exact
                   ``projected``: the dissertation's Eqs. 3.12-3.13 (thesis head only), which
                   read C from the whole quaternion and so stay defined at the pole A = 0
=================  ==========================================================================  ========

Uneven blocks (``grade``).  The scheme is uniform in the key index, so a long block next to a short
one (the impeller: 2.57 mm, then 0.21 mm) carries the long block's speed into the short one: the tip
overshoots the short block's end, stops and runs back (a loop of 0.035 mm there; the tip speed
|d tip/du| nearly vanishes while the rotary axes still turn, so the feed measure stops being a
coordinate and the joints jump per sample whatever the feed).  Before refining, each block is
therefore split into n_i equal parts, the least counts for which neighbouring parts differ in length
by at most the factor ``grade`` (length: tip chord, or ``GRADE_MM_PER_RAD`` times the orientation
angle where that is longer).  The inserted poses are the programmed straight block: tips on the
chord and, where the keys carry the machine's kinematics (``keys.kinematics``), the
orientation of the linearly interpolated joints (what the program's axes mean), else the slerp of
the key orientations.  The path's ``knots`` stay one per key pose, at the inserted-pose index of
each key (not 0, 1, ..., n-1 once a block is split); ``levels`` and the bounds are per part.
``grade: 0`` is the dissertation's scheme on the keys alone.

Measured on the impeller (linuxcnc_impeller-7bl-xyzac.ngc, xyzac-trt, its six longest runs of 484
keys; ``tip_deviation_from_polyline``, 16 samples per block): largest tip distance from the
programmed blocks 0.083 mm ungraded (screw and separate alike), 0.0096 mm graded screw, 0.0099 mm
graded separate (grading splits 483 blocks into about 634 parts).  There the rotation per block is small, so the
screw coupling of trap 6 hardly shows; ``auto`` still chooses ``separate`` for TCP keys because it
keeps collinear programmed tips on their line whatever the tool turns (30 deg within a straight
50 mm pass: screw 0.1 mm off the line or more, separate 0).

With ``double`` ends the limit motion has zero velocity dQ/du at the first and last key: near an end
the boundary rule contracts first differences by 0.41 per round instead of 1/2 (eigenvalues of its
local subdivision matrix 1, 0.410, 0.152, -0.0625), so Q(u) - Q(0) behaves like u^1.29.  The motion is
still C1, but the time law must not divide by |d tip/du| at the ends.  ``tangent`` ends have none of this.

Evaluation at arbitrary u (the time law samples at the controller period).  Each key interval i is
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

These evaluations run as compiled loops over the parameters (``cncmotion.jit``): per u one pass locates the
quintic piece (key interval, then level interval: two floors), forms the six basis functions and their
u-derivatives by Horner's rule, the curve's jets against the piece's data row and from them the pose and its
derivatives up to the order asked (all orders of one u at once: the time law's joint jets take orders 0-2 in
one pass), with no temporaries.  The time law's tool-tip feed speed of a ``separate`` path is one pass from
(key interval, local w) to |d tip/dw| over the tip components only.  The joint jets then call the machine's
inverse kinematics and ``biarc``'s exact-axis rates and directional differences of ``inverse_tcp``.  The numpy
formulas these replace are the oracle of ``tests/test_jit_subdivision.py``; results agree to rounding.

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
rigorous up to rounding; measured errors against many more rounds are 1.5-3 times smaller.  The rounds
themselves are ``geometry.fourpoint.refine`` on a batch of windows; the candidate level's data, the Hermite
curve at the level points and the bound are one compiled pass over the windows (``_candidate_kernel``).

Trap 6.  The screw motion between poses moves the tip off the programmed straight line even where
the tips are collinear; ``tip_deviation_from_polyline(path, keys)`` measures the tip's distance from
each block's programmed segment (any ``Path``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import MotionError
from ..geometry.dualquat import dq_from_pose
from ..geometry.dualvel import dq_derivative_from_dual_velocity, vec_mul_conj
from ..geometry.fourpoint import W_DEFAULT, check_w, refine
from ..geometry.quat import make_signs_consistent, qmul, qmul1
from ..jit import inline_kernel, kernel
from .base import MEASURE_ROTARY, MEASURE_XYZ, KeyPoses, Path, PathPoint
from .biarc import _cross, _directional_jets, _flat, inverse_by_option, rotary_rates_by_option

DEFAULT_OPTIONS = {
    "w": W_DEFAULT,
    "ends": "tangent",
    "start_velocity": None,
    "end_velocity": None,
    "position": "auto",
    "tol_mm": 1e-3,
    "tol_deg": 1e-3,
    "max_level": 18,
    "grade": 2.0,
    "ik": "exact",
}
_CHOICES = {"ends": ("tangent", "double"), "position": ("auto", "screw", "separate"), "ik": ("exact", "projected")}
MAX_LEVEL_LIMIT = 22
GRADE_MM_PER_RAD = 10.0   # orientation angle counted as tip length in grading (a 10 mm lever)
MAX_PARTS = 256           # most parts one block is split into by grading
_MARGIN = 3            # level points kept beyond each end of a key interval (see _refine_windows)
_BATCH_FLOATS = 4_000_000  # window floats refined at once (about 32 MB)


# ----------------------------------------------------------------------------------------- options

def validate_options(options: dict | None) -> dict:
    """Options merged over ``DEFAULT_OPTIONS``; unknown keys and bad values raise ``MotionError``."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(DEFAULT_OPTIONS))
    if unknown:
        raise MotionError(f"unknown subdivision option {', '.join(unknown)}; allowed: {', '.join(DEFAULT_OPTIONS)}")
    merged = {**DEFAULT_OPTIONS, **options}
    try:
        merged["w"] = check_w(merged["w"])
    except (TypeError, ValueError):
        raise MotionError(f"subdivision option w must be a number with 0 < w < 1/8 (got {merged['w']!r})") from None
    for key, allowed in _CHOICES.items():
        if merged[key] not in allowed:
            raise MotionError(f"subdivision option {key} must be one of {', '.join(allowed)} (got {merged[key]!r})")
    for key in ("tol_mm", "tol_deg"):
        try:
            value = float(merged[key])
        except (TypeError, ValueError):
            raise MotionError(f"subdivision option {key} must be a number > 0 (got {merged[key]!r})") from None
        if not (math.isfinite(value) and value > 0.0):
            raise MotionError(f"subdivision option {key} must be a number > 0 (got {merged[key]!r})")
        merged[key] = value
    grade = merged["grade"]
    try:
        grade = float(grade)
    except (TypeError, ValueError):
        grade = float("nan")
    if not (grade == 0.0 or (math.isfinite(grade) and grade >= 1.0)) or isinstance(merged["grade"], bool):
        raise MotionError(f"subdivision option grade must be 0 (off) or a number >= 1 (got {merged['grade']!r})")
    merged["grade"] = grade
    level = merged["max_level"]
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= MAX_LEVEL_LIMIT:
        raise MotionError(f"subdivision option max_level must be an integer in 0..{MAX_LEVEL_LIMIT} (got {level!r})")
    for key in ("start_velocity", "end_velocity"):
        value = merged[key]
        if value is None:
            continue
        if merged["ends"] != "tangent":
            raise MotionError(f"subdivision option {key} needs ends: tangent (got ends: {merged['ends']})")
        try:
            vec = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            vec = None
        if vec is None or vec.shape != (6,) or not np.all(np.isfinite(vec)):
            raise MotionError(f"subdivision option {key} must be 6 numbers [wx, wy, wz, vx, vy, vz] "
                              f"(rad and mm per unit u; got {value!r})")
        merged[key] = vec
    return merged


# ----------------------------------------------------------------------------------- grading

def grade_counts(keys: KeyPoses, grade: float) -> np.ndarray:
    """(n-1,) parts per block so that neighbouring parts differ in length by at most ``grade`` (module docstring)."""
    n = keys.n
    counts = np.ones(n - 1, dtype=np.int64)
    if grade == 0.0 or n < 3:
        return counts
    tip = np.asarray(keys.tip_mm, dtype=float)
    quat = make_signs_consistent(np.asarray(keys.quat, dtype=float))
    chord = np.linalg.norm(np.diff(tip, axis=0), axis=1)
    dot = np.clip(np.abs(np.sum(quat[1:] * quat[:-1], axis=1)), 0.0, 1.0)
    length = np.maximum(chord, GRADE_MM_PER_RAD * 2.0 * np.arccos(dot))
    scale = max(float(length.max()), 1e-300)
    real = length > 1e-9 * scale          # blocks that do not move at all impose nothing on their neighbours
    for _ in range(4 * MAX_PARTS):
        part = np.where(real, length / counts, np.inf)
        neighbour = np.minimum(np.append(np.inf, part[:-1]), np.append(part[1:], np.inf))
        need = np.where(real & np.isfinite(neighbour), np.ceil(length / (grade * neighbour) - 1e-9), 1.0)
        new = np.clip(np.maximum(counts, need.astype(np.int64)), 1, MAX_PARTS)
        if np.array_equal(new, counts):
            break
        counts = new
    return counts


def graded_keys(keys: KeyPoses, counts: np.ndarray) -> KeyPoses:
    """The key poses with each block i split into counts[i] equal parts of the programmed straight block."""
    n = keys.n
    blk = np.repeat(np.arange(n - 1), counts)
    t = (np.arange(blk.size) - np.repeat(np.cumsum(counts) - counts, counts)) / np.repeat(counts, counts)
    tip0 = np.asarray(keys.tip_mm, dtype=float)
    quat0 = make_signs_consistent(np.asarray(keys.quat, dtype=float))
    tip = tip0[blk] + t[:, None] * (tip0[blk + 1] - tip0[blk])
    joints0 = np.asarray(keys.joints, dtype=float)
    kin = keys.kinematics
    if kin is not None and joints0.shape[0] == n:
        joints = joints0[blk] + t[:, None] * (joints0[blk + 1] - joints0[blk])
        ftip, quat = kin.forward(joints)
        if not keys.tcp:
            tip = ftip
        quat = np.where(np.sum(quat * quat0[blk], axis=1, keepdims=True) < 0, -quat, quat)
    else:
        joints = np.zeros((blk.size,) + joints0.shape[1:])
        quat = _slerp(quat0[blk], quat0[blk + 1], t)
    tip = np.vstack((tip, tip0[-1:]))
    quat = np.vstack((quat, quat0[-1:]))
    joints = np.vstack((joints, joints0[-1:] if joints0.shape[0] == n else np.zeros((1,) + joints.shape[1:])))
    first = np.concatenate(([0], np.cumsum(counts)))
    tip[first], quat[first] = tip0, quat0      # the keys themselves exactly
    return KeyPoses(tip, quat, joints, keys.tcp, kinematics=keys.kinematics, program=None)


def _slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    dot = np.clip(np.sum(q0 * q1, axis=1), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-9
    sin = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / sin)
    b = np.where(small, t, np.sin(t * theta) / sin)
    q = a[:, None] * q0 + b[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# ------------------------------------------------------------------------------- key point polygon

def key_points(keys: KeyPoses, position: str) -> np.ndarray:
    """The points the scheme refines: (n, 8) dual quaternions (``screw``) or (n, 7) tip + quaternion."""
    quat = make_signs_consistent(np.asarray(keys.quat, dtype=float))
    tip = np.asarray(keys.tip_mm, dtype=float)
    if position == "screw":
        return dq_from_pose(quat, tip)
    return np.concatenate((tip, quat), axis=-1)


def _tangent_from_velocity(point: np.ndarray, velocity: np.ndarray, position: str) -> np.ndarray:
    """Component tangent dP/du at a key from [omega, tip velocity] (Eq. 4.6 for the dual quaternion)."""
    omega, v_tip = velocity[:3], velocity[3:]
    if position == "screw":
        tip = 2.0 * vec_mul_conj(point[4:], point[:4])
        return dq_derivative_from_dual_velocity(point, omega, v_tip - np.cross(omega, tip))  # v0: body point at 0
    return np.concatenate((v_tip, 0.5 * qmul(np.append(omega, 0.0), point[3:])))


def _cubic_ghost(p0, p1, p2, tangent):
    """c(-2) of the cubic with c(0) = p0, c'(0) = tangent, c(1) = p1, c(2) = p2 (u = key index)."""
    a = p1 - p0 - tangent          # c2 + c3
    b = p2 - p0 - 2.0 * tangent    # 4 c2 + 8 c3
    c3 = (b - 4.0 * a) / 4.0
    c2 = a - c3
    return p0 - 2.0 * tangent + 4.0 * c2 - 8.0 * c3


def _auto_tangent(p0, p1, p2):
    """Tangent at p0 of the parabola through p0, p1, p2 at u = 0, 1, 2."""
    return 0.5 * (-3.0 * p0 + 4.0 * p1 - p2)


def _end_ghosts(p: np.ndarray, t0: np.ndarray, t1: np.ndarray, w: float):
    """Ghosts (p_{-2}, p_{-1}, p_n, p_{n+1}) giving the end tangents t0, t1 (per unit u) by Eq. 4.5.

    The outer ghosts lie on the cubic through the end poses with the end tangent (for two keys the
    cubic Hermite curve of p0, p1, t0, t1); the inner ones then solve Eq. 4.5 at p_0 and p_{n-1}
    exactly.  For w = 1/16 both lie on that cubic, so cubics are reproduced up to the ends.
    """
    n = p.shape[0]
    if n >= 3:
        g2s = _cubic_ghost(p[0], p[1], p[2], t0)
        g2e = _cubic_ghost(p[-1], p[-2], p[-3], -t1)
        g1s = p[1] - 2.0 * ((1.0 - 4.0 * w) * t0 + w * (p[2] - g2s))
        g1e = p[-2] + 2.0 * ((1.0 - 4.0 * w) * t1 + w * (g2e - p[-3]))
        return g2s, g1s, g1e, g2e
    # two keys: Eq. 4.5 at p0 and p1 couple p_{-1} and p_2
    p0, p1 = p[0], p[1]
    d = p1 - p0
    hermite = lambda t: (p0 + t0 * t + (3.0 * d - 2.0 * t0 - t1) * t * t  # noqa: E731
                         + (t0 + t1 - 2.0 * d) * t * t * t)
    g2s, g2e = hermite(-2.0), hermite(3.0)
    k0 = (1.0 - 4.0 * w) * t0
    k1 = (1.0 - 4.0 * w) * t1
    # 1/2 (p1 - gm) - w (gp - g2s) = k0 ;  1/2 (gp - p0) - w (g2e - gm) = k1
    gp = (k1 + 0.5 * p0 + w * g2e - w * p1 + 2.0 * w * k0 - 2.0 * w * w * g2s) / (0.5 - 2.0 * w * w)
    gm = p1 - 2.0 * k0 - 2.0 * w * (gp - g2s)
    return g2s, gm, gp, g2e


def extended_polygon(points: np.ndarray, w: float, ends: str, start_tangent=None, end_tangent=None) -> np.ndarray:
    """The points with three more beyond each end (positions -3 .. n+2), as the refinement needs.

    ``tangent``: positions -2, -1 and n, n+1 are the ghosts of ``_end_ghosts`` for the end tangents
    dP/du (default: the parabola through the three end points; the chord for two points), regular
    points of the scheme from round 0 on; -3 and n+2 are copies that never reach [0, n-1].
    ``double``: copies of the end points, rewritten with the end point at every round.
    """
    p = np.asarray(points, dtype=float)
    n = p.shape[0]
    if ends == "double":
        return np.concatenate((np.repeat(p[:1], 3, axis=0), p, np.repeat(p[-1:], 3, axis=0)), axis=0)
    if start_tangent is None:
        start_tangent = _auto_tangent(p[0], p[1], p[2]) if n >= 3 else p[1] - p[0]
    if end_tangent is None:
        end_tangent = -_auto_tangent(p[-1], p[-2], p[-3]) if n >= 3 else p[1] - p[0]
    g2s, g1s, g1e, g2e = _end_ghosts(p, np.asarray(start_tangent, float), np.asarray(end_tangent, float), w)
    return np.concatenate((g2s[None], g2s[None], g1s[None], p, g1e[None], g2e[None], g2e[None]), axis=0)


# ---------------------------------------------------------------------------- window refinement

def _refine_windows(win: np.ndarray, margin: int, level: int, start: np.ndarray, n: int, double: bool, w: float):
    """One round on a batch of windows (m, length, C); returns (windows, margin) at level + 1.

    Window r covers key interval start[r] plus ``margin`` level points beyond each end.  A round keeps
    the old points; new points computed from a window's outermost points are wrong (the window does not
    hold their neighbours), so the correct part shrinks by one old step per side; it is cut to at most
    ``_MARGIN`` points beyond the interval (Eq. 4.5 and the second differences of the bound need two).
    With ``double`` ends, points beyond a true end are reset to the end point (the ghost of that round).
    """
    new = np.swapaxes(refine(np.swapaxes(win, 0, 1), w), 0, 1)
    valid = 2 * margin - 2
    keep = min(valid, _MARGIN)
    cut = 2 * margin - keep
    if cut:
        new = new[:, cut:new.shape[1] - cut]
    level += 1
    if double:
        _reset_double_ghosts(new, keep, level, start, n)
    return new, keep


def _reset_double_ghosts(win: np.ndarray, margin: int, level: int, start: np.ndarray, n: int) -> None:
    """Set window points beyond position 0 / n-1 to the end point (``double`` ends), in place."""
    steps = 1 << level
    length = win.shape[1]
    # index of position 0 and of position n-1 in each window
    zero = margin - start * steps
    last = margin + (n - 1 - start) * steps
    for r in np.nonzero(zero > 0)[0]:
        z = int(zero[r])
        win[r, :z] = win[r, z]
    for r in np.nonzero(last < length - 1)[0]:
        e = int(last[r])
        win[r, e + 1:] = win[r, e]


# Quintic Hermite basis on s in [0, 1], data order (p0, h m0, h^2 a0, p1, h m1, h^2 a1); rows = basis
# functions, columns = coefficients of s^0 .. s^5.
_QUINTIC = np.array([
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
])


def _basis_coefficients(order: int) -> np.ndarray:
    """Coefficients (6 basis, 6 - order powers) of s^0, s^1, ... of the basis differentiated ``order`` times."""
    coef = _QUINTIC
    for _ in range(order):
        coef = coef[:, 1:] * np.arange(1, coef.shape[1])
    return coef


def _quintic_basis(s: np.ndarray, order: int) -> np.ndarray:
    """The six basis functions (..., 6) differentiated ``order`` times with respect to s, at s."""
    coef = _basis_coefficients(order)
    powers = np.asarray(s, dtype=float)[..., None] ** np.arange(coef.shape[1])
    return powers @ coef.T


# The same for the evaluation kernels: (order 0..2, basis, power 0..5) zero-padded, read by Horner's rule.
_QUINTIC_JETS = np.zeros((3, 6, 6))
for _order in range(3):
    _QUINTIC_JETS[_order, :, :6 - _order] = _basis_coefficients(_order)


# The basis and its s-derivatives (orders 0..3) at the level points of one piece, s = 0, 1/4, 1/2, 3/4 and 1:
# (4 orders, 5 points, 6 basis functions), what ``_candidate_kernel`` forms the Hermite curve with.
_B_LEVEL = np.stack([_quintic_basis(np.array([0.0, 0.25, 0.5, 0.75, 1.0]), d) for d in range(4)])


def _candidate(win, margin, level, start, n, double, w, key_accels, parts):
    """Level (level - 2) points with limit tangents and second derivatives, and the bounds of their Hermite curve.

    Returns (values, tangents, accels, bounds, key_accels): values (m, 2^k + 1, C) of the level-k points of
    each window's key interval (k = level - 2), tangents h m_j and accels h^2 a_j at them, bounds (m, parts, 3)
    the (e, rho, sigma) of each component part, key_accels (m, 2, C).  Tangents are Eq. 4.5 at the finer level,
    where every level-k vertex but a ``double`` end (tangent 0) is regular; second derivatives are the finer
    level's second differences (one-sided at a ``double`` end, where the limit's is unbounded).  At level 2 the
    second derivatives d2P/du^2 at the two keys are recorded (``key_accels``: the level-2 second differences /
    h^2), the same data for both intervals of a key, and every later level uses them, so the curve is C2 at
    the keys.  One compiled pass over the windows (``_candidate_kernel``).
    """
    win = np.ascontiguousarray(win, dtype=float)
    m, _, dim = win.shape
    points = (1 << (level - 2)) + 1
    values, tangents, accels = (np.empty((m, points, dim)) for _ in range(3))
    first = key_accels is None
    key_accels = np.empty((m, 2, dim)) if first else np.ascontiguousarray(key_accels)
    bounds = np.empty((m, len(parts), 3))
    lo = np.array([sl.start for sl in parts], dtype=np.int64)
    hi = np.array([sl.stop for sl in parts], dtype=np.int64)
    _candidate_kernel(win, margin, level, w, double, np.ascontiguousarray(start, dtype=np.int64), n, first,
                      key_accels, lo, hi, values, tangents, accels, bounds)
    return values, tangents, accels, bounds, key_accels


@inline_kernel
def _max_nan(a, b):
    """np.maximum of two floats (nan if either is)."""
    return a if (a > b or a != a) else b


@inline_kernel
def _min_nan(a, b):
    """np.minimum of two floats (nan if either is)."""
    return a if (a < b or a != a) else b


@inline_kernel
def _distance(a, i, b, j, lo, hi):
    """|a[i, lo:hi] - b[j, lo:hi]|."""
    acc = 0.0
    for c in range(lo, hi):
        d = a[i, c] - b[j, c]
        acc += d * d
    return math.sqrt(acc)


@inline_kernel
def _length(a, i, lo, hi):
    """|a[i, lo:hi]|."""
    acc = 0.0
    for c in range(lo, hi):
        acc += a[i, c] * a[i, c]
    return math.sqrt(acc)


@kernel
def _candidate_kernel(win, margin, level, w, double, start, n, first, key_accels, part_lo, part_hi, values, tangents,
                      accels, bounds):
    """``_candidate`` for every window r: its level-k data, the Hermite curve H at the level points, then per
    component part [lo, hi) the bound of the module docstring: on each level interval j the Bernstein
    coefficients (f_j, f_j + g_j / 3, f_(j+1) - g_(j+1) / 3, f_(j+1)) of the second derivative of H in the level
    step (f = H'' / 16, g = H''' / 64), herm_j their largest norm / 8, and
    e = max_j [max(|H - Q|(x_j), |H - Q|(x_(j+1))) + herm_j] + 4 w D (D the largest second difference of Q
    about the interval), rho = min_j [dist(0, chord_j) - herm_j], sigma = max_j [max(|H|(x_j), |H|(x_(j+1)))
    + herm_j] (maxima and minima nan-propagating, as numpy's)."""
    m, _, dim = win.shape
    steps = 1 << level
    points = values.shape[1]
    c45 = 1.0 - 4.0 * w
    scale = 0.25 ** (level - 2)
    h = np.empty((steps + 1, dim))
    f = np.empty((steps + 1, dim))
    g = np.empty((steps + 1, dim))
    block = np.empty((6, dim))
    for r in range(m):
        at_start = double and start[r] == 0
        at_end = double and start[r] == n - 2
        for i in range(points):
            j = margin + 4 * i
            for c in range(dim):
                values[r, i, c] = win[r, j, c]
                tan = (0.5 * (win[r, j + 1, c] - win[r, j - 1, c]) - w * (win[r, j + 2, c] - win[r, j - 2, c])) / c45
                d2 = win[r, j - 1, c] - 2.0 * win[r, j, c] + win[r, j + 1, c]
                if i == 0 and at_start:
                    tan = 0.0
                    d2 = win[r, j, c] - 2.0 * win[r, j + 1, c] + win[r, j + 2, c]
                if i == points - 1 and at_end:
                    tan = 0.0
                    d2 = win[r, j, c] - 2.0 * win[r, j - 1, c] + win[r, j - 2, c]
                tangents[r, i, c] = 4.0 * tan
                accels[r, i, c] = 16.0 * d2
        for c in range(dim):
            if first:
                key_accels[r, 0, c] = accels[r, 0, c]
                key_accels[r, 1, c] = accels[r, points - 1, c]
            else:
                accels[r, 0, c] = key_accels[r, 0, c] * scale
                accels[r, points - 1, c] = key_accels[r, 1, c] * scale
        for p in range(points - 1):
            for c in range(dim):
                block[0, c], block[1, c], block[2, c] = values[r, p, c], tangents[r, p, c], accels[r, p, c]
                block[3, c], block[4, c], block[5, c] = values[r, p + 1, c], tangents[r, p + 1, c], accels[r, p + 1, c]
            for q in range(5 if p == points - 2 else 4):
                j = 4 * p + q
                for c in range(dim):
                    v0, v2, v3 = 0.0, 0.0, 0.0
                    for b in range(6):
                        v0 += _B_LEVEL[0, q, b] * block[b, c]
                        v2 += _B_LEVEL[2, q, b] * block[b, c]
                        v3 += _B_LEVEL[3, q, b] * block[b, c]
                    h[j, c], f[j, c], g[j, c] = v0, v2 / 16.0, v3 / 64.0
        exact = win[r]
        for k in range(part_lo.size):
            lo, hi = part_lo[k], part_hi[k]
            d_max = -np.inf
            for j in range(margin - 1, margin + steps + 2):
                acc = 0.0
                for c in range(lo, hi):
                    d = exact[j - 1, c] - 2.0 * exact[j, c] + exact[j + 1, c]
                    acc += d * d
                d_max = _max_nan(d_max, math.sqrt(acc))
            e, rho, sigma = -np.inf, np.inf, -np.inf
            at_prev, norm_prev = _distance(h, 0, exact, margin, lo, hi), _length(h, 0, lo, hi)
            for j in range(steps):
                herm = -np.inf
                for i in range(4):
                    acc = 0.0
                    for c in range(lo, hi):
                        if i == 0:
                            b = f[j, c]
                        elif i == 1:
                            b = f[j, c] + g[j, c] / 3.0
                        elif i == 2:
                            b = f[j + 1, c] - g[j + 1, c] / 3.0
                        else:
                            b = f[j + 1, c]
                        acc += b * b
                    herm = _max_nan(herm, math.sqrt(acc))
                herm = herm / 8.0
                at, norm = _distance(h, j + 1, exact, margin + j + 1, lo, hi), _length(h, j + 1, lo, hi)
                e = _max_nan(e, _max_nan(at_prev, at) + herm)
                sigma = _max_nan(sigma, _max_nan(norm_prev, norm) + herm)
                dd, ad = 0.0, 0.0                                 # distance from 0 to the chord [H_j, H_(j+1)]
                for c in range(lo, hi):
                    d = h[j + 1, c] - h[j, c]
                    dd += d * d
                    ad += h[j, c] * d
                t = -ad / (dd if dd > 0.0 else 1.0)
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
                acc = 0.0
                for c in range(lo, hi):
                    x = h[j, c] + t * (h[j + 1, c] - h[j, c])
                    acc += x * x
                rho = _min_nan(rho, math.sqrt(acc) - herm)
                at_prev, norm_prev = at, norm
            bounds[r, k, 0] = e + 4.0 * w * d_max
            bounds[r, k, 1] = rho
            bounds[r, k, 2] = sigma


def _pose_bounds(bounds, position):
    """Certified (tip mm, orientation deg) from the component bounds (module docstring)."""
    if position == "screw":
        (e_r, rho, _), (e_s, _, sigma) = bounds
    else:
        (e_p, _, _), (e_r, rho, _) = bounds
    ok = rho > e_r
    safe_rho = np.where(ok, rho, 1.0)
    deg = np.where(ok, np.degrees(2.0 * np.arcsin(np.minimum(e_r / safe_rho, 1.0))), np.inf)
    if position == "screw":
        gap = np.where(ok, rho - e_r, 1.0)
        mm = np.where(ok, 2.0 * (e_s / gap + sigma * e_r / (gap * safe_rho)), np.inf)
    else:
        mm = e_p
    return mm, deg


def _refine_spans(ext: np.ndarray, n: int, w: float, double: bool, max_level: int, frames, parts, accept,
                  units=("",)):
    """Refine every key interval to its own level; returns per interval (level, values, tangents, bounds).

    ``parts`` are the component slices bounded separately, ``accept(bounds)`` maps their
    (e, rho, sigma) triples to (done mask, error figures tuple) for a batch of intervals; ``units``
    label the figures in the error raised when ``max_level`` is not enough.
    """
    idx = np.arange(n - 1)
    windows = np.stack([ext[i:i + 8] for i in idx])            # positions i-3 .. i+4
    if frames is not None:
        windows = _shift_frame(windows, -frames[:, None, :])
    result = {}
    stack = [(idx, windows, 3, 0, None)]
    while stack:
        spans, win, margin, level, key_acc = stack.pop()
        if level >= 2:
            values, tangents, accels, bounds, key_acc = _candidate(win, margin, level, spans, n, double, w, key_acc,
                                                                   parts)
            done, figures = accept([tuple(bounds[:, k, i] for i in range(3)) for k in range(len(parts))])
            for r in np.nonzero(done)[0]:
                result[int(spans[r])] = (level - 2, values[r].copy(), tangents[r].copy(),
                                         tuple(float(f[r]) for f in figures), accels[r].copy())
            todo = np.nonzero(~done)[0]
            if todo.size == 0:
                continue
            if level - 2 >= max_level:
                r = int(todo[0])
                shown = ", ".join(f"{f[r]:.3g}{unit}" for f, unit in zip(figures, units))
                raise MotionError(f"subdivision: key interval {int(spans[r])}..{int(spans[r]) + 1} is not within the "
                                  f"tolerance after max_level={max_level} rounds (bound {shown}); "
                                  "raise max_level or the tolerances")
            spans, win, key_acc = spans[todo], win[todo], key_acc[todo]
        per_batch = max(1, _BATCH_FLOATS // (2 * win.shape[1] * win.shape[2]))
        for lo in range(0, spans.size, per_batch):
            part, part_margin = _refine_windows(win[lo:lo + per_batch], margin, level, spans[lo:lo + per_batch],
                                                n, double, w)
            stack.append((spans[lo:lo + per_batch], part, part_margin, level + 1,
                          None if key_acc is None else key_acc[lo:lo + per_batch]))
    return [result[i] for i in range(n - 1)]


def _shift_frame(points: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Left-multiply homogeneous dual quaternions (..., 8) by the translation by ``offset`` (..., 3)."""
    offset = np.asarray(offset, dtype=float)
    pure = np.concatenate((offset, np.zeros(offset.shape[:-1] + (1,))), axis=-1)
    out = np.array(points, dtype=float, copy=True)
    out[..., 4:] = points[..., 4:] + 0.5 * qmul(pure, points[..., :4])
    return out


# -------------------------------------------------------------------------------------- the path

class HermiteCurve:
    """C2 component curve through refined 4-point points: quintic Hermite pieces with limit tangents.

    Parameter u in [0, n-1] (point i at u = i); interval i holds its 2^levels[i] + 1 level points
    ``values``, their tangents times the level step and second derivatives times its square.
    ``curve(u, order)`` (order 0, 1, 2) returns
    (..., C); ``curve.pieces(u, order)`` also the interval index of each u.  ``bounds`` (n-1, k): the
    certified error figures of each interval (``fourpoint_curve``: the component distance; the pose
    path: mm, deg).  Evaluation is one compiled pass over the parameters (``_curve_kernel``).
    """

    def __init__(self, spans: list):
        self.levels = np.array([sp[0] for sp in spans], dtype=np.int64)
        self.bounds = np.array([sp[3] for sp in spans], dtype=float)
        counts = (1 << self.levels) + 1
        self._offset = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
        self.values = np.concatenate([sp[1] for sp in spans], axis=0)
        self.tangents = np.concatenate([sp[2] for sp in spans], axis=0)
        self.n_intervals = len(spans)
        self.accels = np.concatenate([sp[4] for sp in spans], axis=0)
        # the data of each quintic piece in one row: its two end points, scaled tangents and accelerations
        self._pairs = np.ascontiguousarray(np.stack((self.values[:-1], self.tangents[:-1], self.accels[:-1],
                                                     self.values[1:], self.tangents[1:], self.accels[1:]), axis=1))

    def level_points(self, i: int) -> np.ndarray:
        """The 2^levels[i] + 1 refined points of interval i (exact points of the limit curve)."""
        o = self._offset[i]
        return self.values[o:o + (1 << int(self.levels[i])) + 1]

    def pieces(self, u, order: int):
        """(u clipped, interval index, [curve, d/du, ...] up to ``order``) at u (each of u's shape)."""
        u = np.asarray(u, dtype=float)
        flat = _flat(u)
        clipped, span = np.empty(flat.size), np.empty(flat.size, dtype=np.int64)
        out = np.empty((order + 1, flat.size, self._pairs.shape[2]))
        self._check(flat, _curve_kernel(self.levels, self._offset, self._pairs, flat, clipped, span,
                                        out))
        return (clipped.reshape(u.shape), span.reshape(u.shape),
                [v.reshape(u.shape + (self._pairs.shape[2],)) for v in out])

    def __call__(self, u, order: int = 0) -> np.ndarray:
        _check_order(order, 2)
        return self.pieces(u, order)[2][order]

    def _check(self, u, bad: int) -> None:
        """Raise for the kernels' first parameter outside [0, n-1] (``bad``; -1: none)."""
        if bad >= 0:
            raise MotionError(f"subdivision path evaluated at u = {float(u[bad])!r} outside [0, {self.n_intervals}]")


class SubdivisionPath(Path):
    """The C1 limit motion of the 4-point scheme, evaluated C2 within the certified tolerance.

    ``levels`` (n-1,) refinement rounds of each key interval, ``bound_mm`` / ``bound_deg`` (n-1,) the
    certified distances to the limit motion (module docstring), ``options`` the validated options,
    ``curve`` the component ``HermiteCurve`` (dual quaternions in each interval's frame, or tip and
    quaternion).  ``path(u, order)`` for order 0, 1, 2; ``path.dual_velocity(u)``;
    ``path.homogeneous(u, order)`` the world-frame homogeneous dual-quaternion curve (screw) or
    (R, (1/2) tip R) (separate).
    """

    def __init__(self, keys: KeyPoses, options: dict, spans: list, frames: np.ndarray | None,
                 knots: np.ndarray | None = None):
        self.knots = np.ascontiguousarray(np.arange(keys.n) if knots is None else knots, dtype=float)
        self.options = options
        self.position = options["position"]
        self.ik = options["ik"]
        self.curve = HermiteCurve(spans)
        self.levels = self.curve.levels
        self.bound_mm = self.curve.bounds[:, 0]
        self.bound_deg = self.curve.bounds[:, 1]
        self._screw = self.position == "screw"
        # screw: the frame each span's dual quaternions were refined in (``_shift_frame``); none otherwise
        self._frame_rows = np.ascontiguousarray(frames if self._screw else np.zeros((0, 3)), dtype=float)
        self._key_tip = np.ascontiguousarray(keys.tip_mm, dtype=float)
        self._key_quat = np.ascontiguousarray(make_signs_consistent(np.asarray(keys.quat, dtype=float)))
        self.tcp = bool(keys.tcp)
        self.kinematics = keys.kinematics
        self.key_joints = np.asarray(keys.joints, dtype=float)[np.round(self.knots).astype(np.int64)] \
            if self.kinematics is not None else None

    @property
    def n_points(self) -> int:
        """Number of refined points stored (the sum over key intervals of 2^level + 1)."""
        return int(self.curve.values.shape[0])

    def joints(self, u, kinematics, seed_joints: np.ndarray) -> np.ndarray:
        """Joints at increasing u by the inverse kinematics the ``ik`` option names (``Path.joints``)."""
        tip, quat = self._pose_jets(_flat(u), 0)
        return inverse_by_option(self.ik, kinematics, tip[0], quat[0], seed_joints, "subdivision")

    def refined_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(u (N,), dq (N, 8)) of every refined point, keys included once, world frame, homogeneous.

        The discrete motion of the subdivision itself (exact points of the limit motion), e.g. for a
        swept-surface computation at the positions the scheme generated.
        """
        us, dqs = [], []
        for i, level in enumerate(self.levels.tolist()):
            pts = self.curve.level_points(i)
            last = i == len(self.levels) - 1
            pts = pts if last else pts[:-1]
            us.append(i + np.arange(pts.shape[0]) / float(1 << level))
            if self._screw:
                dqs.append(_shift_frame(pts, self._frame_rows[i]))
            else:
                dqs.append(_tip_dq(pts[None], 0))
        return np.concatenate(us), np.concatenate(dqs, axis=0)

    def homogeneous(self, u, order: int = 0) -> np.ndarray:
        """World-frame homogeneous dual quaternion (..., 8) of the motion at u, or its derivative."""
        _check_order(order, 2)
        _, span, q = self.curve.pieces(u, order)
        if self._screw:
            return _shift_frame(q[order], self._frame_rows[span])
        return _tip_dq(np.stack(q), order)

    def dual_velocity(self, u) -> tuple[np.ndarray, np.ndarray]:
        """(omega (..., 3) rad/u, v0 (..., 3) mm/u) at u, world frame (Appendix A; ``geometry.dualvel``).

        v0 is the velocity of the body point at the workpiece origin; the tool tip moves at
        v0 + omega x tip (= ``path(u, 1).tip_mm``).  One compiled pass (``_dual_velocity_kernel``).
        """
        u = np.asarray(u, dtype=float)
        flat = _flat(u)
        omega, v0 = np.empty((flat.size, 3)), np.empty((flat.size, 3))
        c = self.curve
        c._check(flat, _dual_velocity_kernel(c.levels, c._offset, c._pairs, self._screw,
                                             self._frame_rows, flat, omega, v0))
        return omega.reshape(u.shape + (3,)), v0.reshape(u.shape + (3,))

    def __call__(self, u, order: int = 0) -> PathPoint:
        _check_order(order, 2)
        u = np.asarray(u, dtype=float)
        tip, quat = self._pose_jets(_flat(u), order)
        return PathPoint(tip_mm=tip[order].reshape(u.shape + (3,)), quat=quat[order].reshape(u.shape + (4,)))

    def _pose_jets(self, u: np.ndarray, max_order: int) -> tuple[np.ndarray, np.ndarray]:
        """Tip (max_order + 1, m, 3) and unit quaternion (max_order + 1, m, 4) and their u-derivatives at flat u,
        world frame, in one compiled pass (``_pose_kernel``); at a graded key (integer u) the order-0 pose is the
        key's exactly."""
        tip, quat = np.empty((max_order + 1, u.size, 3)), np.empty((max_order + 1, u.size, 4))
        c = self.curve
        c._check(u, _pose_kernel(c.levels, c._offset, c._pairs, self._screw, self._frame_rows,
                                 self._key_tip, self._key_quat, u, tip, quat))
        return tip, quat

    def quadrature_breaks(self) -> np.ndarray:
        """Parameters inside the key intervals where the evaluation changes quintic span (the refined points,
        and the points grading put between keys): the motion is C2 there but its third derivative jumps,
        so the feed measure's quadrature is split there (``timelaw.measure.PathMeasure``)."""
        counts = 1 << self.levels.astype(np.int64)
        interval = np.repeat(np.arange(self.levels.size), counts)
        j = np.arange(interval.size) - np.repeat(np.cumsum(counts) - counts, counts)
        u = interval + j / counts[interval]
        keep = (u > self.knots[0]) & (u < self.knots[-1]) & ~np.isin(u, self.knots)
        return u[keep]

    # -- native feed measure and joint jets (the time law's route when the keys carry the kinematics) --------
    @property
    def native_rates(self) -> bool:
        """Analytic feed speed and joint jets instead of central differences through the inverse kinematics;
        only with the machine's kinematics (``base`` module docstring)."""
        return self.kinematics is not None

    def _piece_u(self, piece, w):
        """(piece, u, k) of local w on key intervals ``piece``: u = knot + w k clipped onto the path, k = next
        knot - knot, in one compiled pass (``_piece_kernel``); an interval the path does not have is an
        ``IndexError``."""
        piece = np.ascontiguousarray(np.asarray(piece).reshape(-1), dtype=np.int64)
        w = _flat(w)
        if piece.size != w.size:
            piece, w = (np.ascontiguousarray(a) for a in np.broadcast_arrays(piece, w))
        u, k = np.empty(w.size), np.empty(w.size)
        self._check_piece(piece, _piece_kernel(self.knots, piece, w, u, k))
        return piece, u, k

    def _check_piece(self, piece, bad: int) -> None:
        if bad >= 0:
            raise IndexError(f"key interval {piece[bad]} of a subdivision path with {self.knots.size - 1} intervals")

    def feed_speed(self, piece, w, measure) -> np.ndarray:
        """|d(feed measure)/dw| on key interval ``piece`` at local w in [0, 1] (u = knot + w (next knot - knot)).

        X Y Z measure with TCP: |d tip/du| of the path, analytic (``separate``: the curve's first three
        components, one compiled pass from (piece, w), ``_tip_speed_kernel``).  Otherwise (the linear joints'
        X Y Z length, or the rotary joints in deg): the first joint rates of ``joint_jets``.
        """
        piece = np.ascontiguousarray(np.asarray(piece).reshape(-1), dtype=np.int64)
        w = _flat(w)
        if piece.size != w.size:
            piece, w = (np.ascontiguousarray(a) for a in np.broadcast_arrays(piece, w))
        measure = np.broadcast_to(np.asarray(measure).reshape(-1), w.shape)
        tip = (measure == MEASURE_XYZ) & self.tcp
        if not self._screw and tip.all():
            speed = np.empty(w.size)
            c = self.curve
            if _tip_speed_kernel(c.levels, c._offset, c._pairs, self.knots, piece, w, speed) < 0:
                return speed
            # a bad interval or parameter: the general route below names it
        piece, u, k = self._piece_u(piece, w)
        speed = np.empty(u.shape)
        tip_rows = np.flatnonzero(tip)
        if tip_rows.size:
            tip1 = self._pose_jets(u[tip_rows], 1)[0][1]
            speed[tip_rows] = np.linalg.norm(tip1, axis=-1)
        other = np.flatnonzero(~tip)
        if other.size:
            kin = self.kinematics
            _, d1, _ = self.joint_jets(u[other], self.key_joints[piece[other[0]]], second=False)
            rot = measure[other] == MEASURE_ROTARY
            speed[other] = np.where(rot, np.linalg.norm(d1[:, kin.rotary_index], axis=-1) * np.degrees(1.0),
                                    np.linalg.norm(d1[:, kin.linear_index], axis=-1))
        return speed * k

    def piece_jets(self, piece, w):
        """Joints J and dJ/dw, d2J/dw2 (each (m, nj)) on key intervals ``piece`` at local w (see joint_jets)."""
        piece, u, k = self._piece_u(piece, w)
        if not u.size:
            nj = self.key_joints.shape[1]
            return np.zeros((0, nj)), np.zeros((0, nj)), np.zeros((0, nj))
        j0, j1, j2 = self.joint_jets(u, self.key_joints[piece[0]])
        return j0, j1 * k[:, None], j2 * (k * k)[:, None]

    def joint_jets(self, u, seed_joints, second: bool = True):
        """Joints (m, nj) at u and their first and second u-derivatives, without differences through IK.

        The joints are ``joints(u)`` (the ``ik`` option's inverse kinematics, u taken in increasing order and
        continuous from ``seed_joints``); the rotary rates are ``biarc.rotary_rates_by_option`` (exact: J theta'
        = t', J theta'' = t'' - H(theta', theta') for the tool axis t(u) of the path's orientation, J and H in
        closed form; projected: Eqs. 3.12-3.13 differentiated); the linear joints are directional differences
        of ``inverse_tcp`` along (tip', theta') (``biarc._directional_jets``).  The pose and its derivatives
        come from one pass of ``_pose_kernel``.  Without ``second`` the second derivatives are NaN.
        """
        kin = self.kinematics
        u = _flat(u)
        order = None if np.all(u[1:] >= u[:-1]) else np.argsort(u, kind="stable")   # (nan: not increasing)
        us = u if order is None else u[order]
        tip, q = self._pose_jets(us, 2 if second else 1)
        tip2, q2 = (tip[2], q[2]) if second else (np.zeros_like(tip[0]), np.zeros_like(q[0]))
        joints = inverse_by_option(self.ik, kin, tip[0], q[0], seed_joints, "subdivision")
        ri, li = np.asarray(kin.rotary_index), np.asarray(kin.linear_index)
        rot = joints[:, ri]
        rot1, rot2 = rotary_rates_by_option(self.ik, q[0], q[1], q2, rot, kin, second)
        lin1, lin2 = _directional_jets(lambda a, b: kin.inverse_tcp(a, b)[:, li], tip[0], rot, tip[1], rot1, tip2,
                                       rot2, second)
        d1 = np.empty_like(joints)
        d2 = np.empty_like(joints)
        d1[:, ri], d2[:, ri] = rot1, rot2
        d1[:, li], d2[:, li] = lin1, lin2
        if order is None:
            return joints, d1, d2
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        return joints[inverse], d1[inverse], d2[inverse]


def _check_order(order, highest):
    if order not in range(highest + 1):
        raise MotionError(f"subdivision path derivatives of order 0..{highest} only (got {order!r})")


def _tip_dq(q: np.ndarray, order: int) -> np.ndarray:
    """(R, (1/2) P R) or its derivative of the given order (m, 8) for a (tip P, quaternion R) curve with the
    jets q (>= order + 1, m, 7) (``_tip_dq_at``, one compiled pass)."""
    q = np.ascontiguousarray(q, dtype=float)
    out = np.empty(q.shape[1:-1] + (8,))
    _tip_dq_rows(q.reshape(q.shape[0], -1, q.shape[-1]), order, out.reshape(-1, 8))
    return out


# ------------------------------------------------------------------------------- compiled evaluation
# Per parameter: locate the quintic piece (``_locate``), form the curve's jets there (``_jets_at``: the basis of
# ``_QUINTIC_JETS`` by Horner's rule against the piece's six data rows), then the pose and its derivatives from
# them (``_separate_pose_at``, ``_screw_pose_at``, ``_dual_velocity_at``, ``_tip_dq_at``), in one pass without
# temporaries.  The formulas are term for term the numpy ones they replaced (tests/test_jit_subdivision.py).

@inline_kernel
def _slack(levels):
    """How far outside [0, n intervals] a parameter may lie (rounding in a time law) and be clipped onto it."""
    return 1e-9 * max(1.0, float(levels.size))


@inline_kernel
def _locate(levels, offset, x, slack):
    """(row of x's quintic piece in the pairs, local s in [0, 1], the level's 2^k as a float, key interval, x clipped
    onto [0, n intervals]); row -1 where x is farther outside than ``slack`` (or nan).  The last interval holds
    x = n, the last piece of an interval its end."""
    hi = float(levels.size)
    if not (x >= -slack and x <= hi + slack):
        return -1, 0.0, 0.0, 0, x
    x = min(max(x, 0.0), hi)
    span = int(x)
    if span > levels.size - 1:
        span = levels.size - 1
    count = 1 << levels[span]
    y = (x - span) * float(count)
    j = int(y)
    if j > count - 1:
        j = count - 1
    return offset[span] + j, y - j, float(count), span, x


@inline_kernel
def _horner(order, b, s):
    """The order-th s-derivative of basis function b at s, from ``_QUINTIC_JETS`` (a constant of the compiled code)."""
    c = _QUINTIC_JETS
    return ((((c[order, b, 5] * s + c[order, b, 4]) * s + c[order, b, 3]) * s + c[order, b, 2]) * s
            + c[order, b, 1]) * s + c[order, b, 0]


@inline_kernel
def _basis_at(order, s, scale):
    """The six basis functions' order-th s-derivatives at s, times scale."""
    return (_horner(order, 0, s) * scale, _horner(order, 1, s) * scale, _horner(order, 2, s) * scale,
            _horner(order, 3, s) * scale, _horner(order, 4, s) * scale, _horner(order, 5, s) * scale)


@inline_kernel
def _jets_at(pairs, row, s, steps, out, n):
    """out[o, n, c] = d^o/du^o of component c of the quintic piece ``row`` at local s (o < out.shape[0])."""
    scale = 1.0
    for o in range(out.shape[0]):
        b0, b1, b2, b3, b4, b5 = _basis_at(o, s, scale)
        for c in range(pairs.shape[2]):
            out[o, n, c] = (b0 * pairs[row, 0, c] + b1 * pairs[row, 1, c] + b2 * pairs[row, 2, c]
                            + b3 * pairs[row, 3, c] + b4 * pairs[row, 4, c] + b5 * pairs[row, 5, c])
        scale *= steps


@inline_kernel
def _curve_at(levels, offset, pairs, x, slack, out, n):
    """The curve's jets at x into out[:, n] (``_locate``, ``_jets_at``); returns (key interval, x clipped), the
    interval -1 where x lies outside the domain."""
    row, s, steps, span, x = _locate(levels, offset, x, slack)
    if row < 0:
        return -1, x
    _jets_at(pairs, row, s, steps, out, n)
    return span, x


@kernel
def _curve_kernel(levels, offset, pairs, u, clipped, span, out):
    """``HermiteCurve.pieces``: u clipped, its key interval and the curve's jets out (orders, m, C); returns the
    first u outside the domain (or -1)."""
    slack = _slack(levels)
    for n in range(u.size):
        span[n], clipped[n] = _curve_at(levels, offset, pairs, u[n], slack, out, n)
        if span[n] < 0:
            return n
    return -1


@inline_kernel
def _vec_mul_conj(ax, ay, az, aw, bx, by, bz, bw):
    """``dualvel.vec_mul_conj`` of one pair: b_w a_v - a_w b_v - a_v x b_v."""
    cx, cy, cz = _cross(ax, ay, az, bx, by, bz)
    return bw * ax - aw * bx - cx, bw * ay - aw * by - cy, bw * az - aw * bz - cz


@inline_kernel
def _omega_times(wx, wy, wz, q, o, n):
    """The quaternion (omega, 0) q for the quaternion q[o, n, :4]: (q_w omega + omega x q_v, -omega . q_v)."""
    x, y, z, w = q[o, n, 0], q[o, n, 1], q[o, n, 2], q[o, n, 3]
    cx, cy, cz = _cross(wx, wy, wz, x, y, z)
    return w * wx + cx, w * wy + cy, w * wz + cz, -(wx * x + wy * y + wz * z)


@inline_kernel
def _dot4(a, o, i, b, p, j):
    """a[o, 0, i:i+4] . b[p, 0, j:j+4]."""
    return a[o, 0, i] * b[p, 0, j] + a[o, 0, i + 1] * b[p, 0, j + 1] + a[o, 0, i + 2] * b[p, 0, j + 2] \
        + a[o, 0, i + 3] * b[p, 0, j + 3]


@inline_kernel
def _vmc(q, o, i, p, j):
    """``_vec_mul_conj`` of q[o, 0, i:i+4] and q[p, 0, j:j+4]."""
    return _vec_mul_conj(q[o, 0, i], q[o, 0, i + 1], q[o, 0, i + 2], q[o, 0, i + 3],
                         q[p, 0, j], q[p, 0, j + 1], q[p, 0, j + 2], q[p, 0, j + 3])


@inline_kernel
def _dual_velocity_at(q, o):
    """``dualvel.dual_velocity`` (o = 1) or ``dual_velocity_derivative`` (o = 2) of the homogeneous dual-quaternion
    jets q (>= o + 1, 1, 8) = (R, S), (R', S'), ...: V = 2 vec(Q' Q*) / (Q Q*), V' = (2 vec(Q'' Q*) - V (Q Q*)') /
    (Q Q*), divided by the dual number Q Q* = |R|^2 + eps 2 R . S as (a + eps b) / (c + eps d) = a / c +
    eps (b / c - (a / c) (d / c)).  Returns the six components of omega (or omega') and v0 (or v0')."""
    norm2 = _dot4(q, 0, 0, q, 0, 0)
    dual = 2.0 * _dot4(q, 0, 0, q, 0, 4)
    r0, r1, r2 = _vmc(q, 1, 0, 0, 0)
    a0, a1, a2 = _vmc(q, 1, 0, 0, 4)
    b0, b1, b2 = _vmc(q, 1, 4, 0, 0)
    wx, wy, wz = 2.0 * r0 / norm2, 2.0 * r1 / norm2, 2.0 * r2 / norm2
    f = dual / norm2
    vx, vy, vz = 2.0 * (a0 + b0) / norm2 - wx * f, 2.0 * (a1 + b1) / norm2 - wy * f, 2.0 * (a2 + b2) / norm2 - wz * f
    if o == 1:
        return wx, wy, wz, vx, vy, vz
    dn = 2.0 * _dot4(q, 1, 0, q, 0, 0)
    dd = 2.0 * (_dot4(q, 1, 0, q, 0, 4) + _dot4(q, 1, 4, q, 0, 0))
    r0, r1, r2 = _vmc(q, 2, 0, 0, 0)
    a0, a1, a2 = _vmc(q, 2, 0, 0, 4)
    b0, b1, b2 = _vmc(q, 2, 4, 0, 0)
    n0, n1, n2 = 2.0 * r0 - wx * dn, 2.0 * r1 - wy * dn, 2.0 * r2 - wz * dn
    m0 = 2.0 * (a0 + b0) - (vx * dn + wx * dd)
    m1 = 2.0 * (a1 + b1) - (vy * dn + wy * dd)
    m2 = 2.0 * (a2 + b2) - (vz * dn + wz * dd)
    ux, uy, uz = n0 / norm2, n1 / norm2, n2 / norm2
    return ux, uy, uz, m0 / norm2 - ux * f, m1 / norm2 - uy * f, m2 / norm2 - uz * f


@inline_kernel
def _screw_pose_at(q, tip, quat, n):
    """Tip (interval frame) and unit quaternion and their derivatives (orders < tip.shape[0]) at sample n from the
    Hermite dual-quaternion jets q (orders, 1, 8): t = 2 vec(S R*) / |R|^2, the tip velocity v0 + omega x t and
    the quaternion rate (1/2) omega q from the dual velocity, order 2 from its derivative."""
    orders = tip.shape[0]
    norm2 = _dot4(q, 0, 0, q, 0, 0)
    norm = math.sqrt(norm2)
    for d in range(4):
        quat[0, n, d] = q[0, 0, d] / norm
    t0, t1, t2 = _vmc(q, 0, 4, 0, 0)
    t0, t1, t2 = 2.0 * t0 / norm2, 2.0 * t1 / norm2, 2.0 * t2 / norm2
    tip[0, n, 0], tip[0, n, 1], tip[0, n, 2] = t0, t1, t2
    if orders == 1:
        return
    wx, wy, wz, vx, vy, vz = _dual_velocity_at(q, 1)
    c0, c1, c2 = _cross(wx, wy, wz, t0, t1, t2)
    tip[1, n, 0], tip[1, n, 1], tip[1, n, 2] = vx + c0, vy + c1, vz + c2
    x, y, z, w = _omega_times(wx, wy, wz, quat, 0, n)
    quat[1, n, 0], quat[1, n, 1], quat[1, n, 2], quat[1, n, 3] = 0.5 * x, 0.5 * y, 0.5 * z, 0.5 * w
    if orders == 2:
        return
    ux, uy, uz, ax, ay, az = _dual_velocity_at(q, 2)
    c0, c1, c2 = _cross(ux, uy, uz, t0, t1, t2)
    e0, e1, e2 = _cross(wx, wy, wz, tip[1, n, 0], tip[1, n, 1], tip[1, n, 2])
    tip[2, n, 0], tip[2, n, 1], tip[2, n, 2] = ax + c0 + e0, ay + c1 + e1, az + c2 + e2
    x, y, z, w = _omega_times(ux, uy, uz, quat, 0, n)
    x1, y1, z1, w1 = _omega_times(wx, wy, wz, quat, 1, n)
    quat[2, n, 0], quat[2, n, 1], quat[2, n, 2], quat[2, n, 3] = \
        0.5 * (x + x1), 0.5 * (y + y1), 0.5 * (z + z1), 0.5 * (w + w1)


@inline_kernel
def _separate_pose_at(q, tip, quat, n):
    """Tip and unit quaternion R / |R| and their derivatives (orders < tip.shape[0]) at sample n from the jets q
    (orders, 1, 7) of (tip, R): |R|' = q . R', |R|'' = (|R'|^2 + R . R'' - |R|'^2) / |R| and the quotient rule."""
    orders = tip.shape[0]
    for o in range(orders):
        for d in range(3):
            tip[o, n, d] = q[o, 0, d]
    norm = math.sqrt(_dot4(q, 0, 3, q, 0, 3))
    for d in range(4):
        quat[0, n, d] = q[0, 0, 3 + d] / norm
    if orders == 1:
        return
    n1 = 0.0
    for d in range(4):
        n1 += quat[0, n, d] * q[1, 0, 3 + d]
    for d in range(4):
        quat[1, n, d] = (q[1, 0, 3 + d] - quat[0, n, d] * n1) / norm
    if orders == 2:
        return
    n2 = (_dot4(q, 1, 3, q, 1, 3) + _dot4(q, 0, 3, q, 2, 3) - n1 * n1) / norm
    for d in range(4):
        quat[2, n, d] = (q[2, 0, 3 + d] - 2.0 * quat[1, n, d] * n1 - quat[0, n, d] * n2) / norm


@kernel
def _pose_kernel(levels, offset, pairs, screw, frames, key_tip, key_quat, u, tip, quat):
    """``SubdivisionPath._pose_jets``: tip (orders, m, 3) and quat (orders, m, 4) at u; returns the first u outside
    the domain (or -1)."""
    slack = _slack(levels)
    q = np.empty((tip.shape[0], 1, pairs.shape[2]))
    for n in range(u.size):
        span, x = _curve_at(levels, offset, pairs, u[n], slack, q, 0)
        if span < 0:
            return n
        if screw:
            _screw_pose_at(q, tip, quat, n)
            for d in range(3):
                tip[0, n, d] += frames[span, d]
        else:
            _separate_pose_at(q, tip, quat, n)
        if x == math.floor(x):                    # a graded key: its pose exactly
            k = int(x)
            for d in range(3):
                tip[0, n, d] = key_tip[k, d]
            for d in range(4):
                quat[0, n, d] = key_quat[k, d]
    return -1


@inline_kernel
def _tip_dq_at(q, o, out, n):
    """out[n] = the order-o derivative of (R, (1/2) P R) from the jets q (> o, 1, 7) of (tip P, quaternion R):
    (1/2) P R, (1/2) (P' R + P R'), (1/2) (P'' R + 2 P' R' + P R'') (``geometry.quat.qmul1``)."""
    for d in range(4):
        out[n, d] = q[o, 0, 3 + d]
    x, y, z, w = qmul1(q[o, 0, 0], q[o, 0, 1], q[o, 0, 2], 0.0, q[0, 0, 3], q[0, 0, 4], q[0, 0, 5], q[0, 0, 6])
    if o == 1:
        a, b, c, d = qmul1(q[0, 0, 0], q[0, 0, 1], q[0, 0, 2], 0.0, q[1, 0, 3], q[1, 0, 4], q[1, 0, 5], q[1, 0, 6])
        x, y, z, w = x + a, y + b, z + c, w + d
    elif o == 2:
        a, b, c, d = qmul1(q[1, 0, 0], q[1, 0, 1], q[1, 0, 2], 0.0, q[1, 0, 3], q[1, 0, 4], q[1, 0, 5], q[1, 0, 6])
        e, f, g, h = qmul1(q[0, 0, 0], q[0, 0, 1], q[0, 0, 2], 0.0, q[2, 0, 3], q[2, 0, 4], q[2, 0, 5], q[2, 0, 6])
        x, y, z, w = x + 2.0 * a + e, y + 2.0 * b + f, z + 2.0 * c + g, w + 2.0 * d + h
    out[n, 4], out[n, 5], out[n, 6], out[n, 7] = 0.5 * x, 0.5 * y, 0.5 * z, 0.5 * w


@kernel
def _tip_dq_rows(q, o, out):
    """``_tip_dq`` of every row of the jets q (> o, m, 7) into out (m, 8)."""
    one = np.empty((o + 1, 1, q.shape[2]))
    for n in range(q.shape[1]):
        for p in range(o + 1):
            for c in range(q.shape[2]):
                one[p, 0, c] = q[p, n, c]
        _tip_dq_at(one, o, out, n)


@kernel
def _dual_velocity_kernel(levels, offset, pairs, screw, frames, u, omega, v0):
    """``SubdivisionPath.dual_velocity``: omega and v0 (m, 3) at u, world frame (screw: v0 of the interval frame
    moved to the workpiece origin, v0 - omega x frame); returns the first u outside the domain (or -1)."""
    slack = _slack(levels)
    q = np.empty((2, 1, pairs.shape[2]))
    dq = np.empty((2, 1, 8))
    for n in range(u.size):
        span, _ = _curve_at(levels, offset, pairs, u[n], slack, q, 0)
        if span < 0:
            return n
        if screw:
            wx, wy, wz, vx, vy, vz = _dual_velocity_at(q, 1)
            c0, c1, c2 = _cross(wx, wy, wz, frames[span, 0], frames[span, 1], frames[span, 2])
            vx, vy, vz = vx - c0, vy - c1, vz - c2
        else:
            _tip_dq_at(q, 0, dq[0], 0)
            _tip_dq_at(q, 1, dq[1], 0)
            wx, wy, wz, vx, vy, vz = _dual_velocity_at(dq, 1)
        omega[n, 0], omega[n, 1], omega[n, 2] = wx, wy, wz
        v0[n, 0], v0[n, 1], v0[n, 2] = vx, vy, vz
    return -1


@inline_kernel
def _piece_parameter(knots, p, w, lo, hi):
    """(u, k) of local w on key interval p: u = knots[p] + w k clipped onto [lo, hi] (the first and the last knot;
    nan stays nan), k = knots[p + 1] - knots[p]."""
    k = knots[p + 1] - knots[p]
    x = knots[p] + w * k
    if x < lo:
        x = lo
    elif x > hi:
        x = hi
    return x, k


@kernel
def _piece_kernel(knots, piece, w, u, k):
    """``SubdivisionPath._piece_u``; returns the first row whose interval the path does not have (or -1)."""
    lo, hi = knots[0], knots[knots.size - 1]
    for n in range(u.size):
        p = piece[n]
        if p < 0 or p >= knots.size - 1:
            return n
        u[n], k[n] = _piece_parameter(knots, p, w[n], lo, hi)
    return -1


@kernel
def _tip_speed_kernel(levels, offset, pairs, knots, piece, w, out):
    """|d tip/dw| = |d tip/du| k of a ``separate`` path (tip = the curve's first three components) at local w on
    key intervals ``piece``; returns the first row whose interval the path lacks or whose u is outside it (or -1)."""
    slack = _slack(levels)
    first, last = knots[0], knots[knots.size - 1]
    for n in range(out.size):
        p = piece[n]
        if p < 0 or p >= knots.size - 1:
            return n
        x, k = _piece_parameter(knots, p, w[n], first, last)
        row, s, steps, span, x = _locate(levels, offset, x, slack)
        if row < 0:
            return n
        b0, b1, b2, b3, b4, b5 = _basis_at(1, s, steps)
        acc = 0.0
        for c in range(3):
            v = (b0 * pairs[row, 0, c] + b1 * pairs[row, 1, c] + b2 * pairs[row, 2, c] + b3 * pairs[row, 3, c]
                 + b4 * pairs[row, 4, c] + b5 * pairs[row, 5, c])
            acc += v * v
        out[n] = math.sqrt(acc) * k
    return -1


# ------------------------------------------------------------------------------------ public API

def build_subdivision(keys: KeyPoses, options: dict | None = None) -> SubdivisionPath:
    """The 4-point subdivision motion through the key poses of one run (module docstring)."""
    opts = validate_options(options)
    n = keys.n
    if n < 2:
        raise MotionError(f"subdivision needs at least 2 key poses (got {n})")
    tip = np.asarray(keys.tip_mm, dtype=float)
    quat = np.asarray(keys.quat, dtype=float)
    if tip.shape != (n, 3) or quat.shape != (n, 4):
        raise MotionError(f"subdivision key poses must be tip_mm (n, 3) and quat (n, 4) (got {tip.shape}, {quat.shape})")
    if not (np.all(np.isfinite(tip)) and np.all(np.isfinite(quat))):
        raise MotionError("subdivision key poses must be finite")
    if np.any(np.abs(np.linalg.norm(quat, axis=-1) - 1.0) > 1e-6):
        raise MotionError("subdivision key quaternions must be unit")
    counts = grade_counts(keys, opts["grade"])
    knots = np.concatenate(([0.0], np.cumsum(counts))).astype(float)
    if np.any(counts > 1):
        keys = graded_keys(keys, counts)
        n = keys.n
        tip = np.asarray(keys.tip_mm, dtype=float)
    if opts["position"] == "auto":
        opts["position"] = "separate" if keys.tcp else "screw"
    position = opts["position"]
    points = key_points(keys, position)
    start_tangent = end_tangent = None
    if opts["start_velocity"] is not None:
        start_tangent = _tangent_from_velocity(points[0], opts["start_velocity"], position)
    if opts["end_velocity"] is not None:
        end_tangent = _tangent_from_velocity(points[-1], opts["end_velocity"], position)
    ext = extended_polygon(points, opts["w"], opts["ends"], start_tangent, end_tangent)
    frames = tip[:-1].copy() if position == "screw" else None
    parts = (slice(0, 4), slice(4, 8)) if position == "screw" else (slice(0, 3), slice(3, 7))
    tol_mm, tol_deg = opts["tol_mm"], opts["tol_deg"]

    def accept(bounds):
        mm, deg = _pose_bounds(bounds, position)
        return (mm <= tol_mm) & (deg <= tol_deg), (mm, deg)

    spans = _refine_spans(ext, n, opts["w"], opts["ends"] == "double", int(opts["max_level"]), frames, parts, accept,
                          (" mm", " deg"))
    return SubdivisionPath(keys, opts, spans, frames, knots)


def fourpoint_curve(points, w: float = W_DEFAULT, ends: str = "tangent", tol: float = 1e-9,
                    start_tangent=None, end_tangent=None, max_level: int = 18) -> HermiteCurve:
    """The 4-point limit curve of arbitrary points (n, C), evaluable at any u in [0, n-1] within ``tol``.

    Component-wise, homogeneous, no normalization: the machinery of ``build_subdivision`` for any
    point set (R^3 points, quaternions, dual quaternions, planar quaternions).  ``tol`` bounds the
    Euclidean distance to the limit curve (the component bound e of the module docstring);
    ``start_tangent`` / ``end_tangent`` are dP/du at the ends (``tangent`` ends only).
    """
    w = check_w(w)
    if ends not in _CHOICES["ends"]:
        raise MotionError(f"ends must be one of {', '.join(_CHOICES['ends'])} (got {ends!r})")
    if ends == "double" and (start_tangent is not None or end_tangent is not None):
        raise MotionError("end tangents need ends='tangent'")
    if not (float(tol) > 0.0):
        raise MotionError(f"tol must be > 0 (got {tol!r})")
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[0] < 2 or not np.all(np.isfinite(p)):
        raise MotionError(f"fourpoint_curve needs finite points of shape (n >= 2, C) (got {p.shape})")
    ext = extended_polygon(p, w, ends, start_tangent, end_tangent)

    def accept(bounds):
        e = bounds[0][0]
        return e <= tol, (e,)

    spans = _refine_spans(ext, p.shape[0], w, ends == "double", int(max_level), None, (slice(0, p.shape[1]),),
                          accept)
    return HermiteCurve(spans)


def tip_deviation_from_polyline(path: Path, keys: KeyPoses, n: int = 32) -> tuple[float, float]:
    """(max, rms) distance in mm of the path's tool tip from the programmed straight blocks.

    On key interval i (u in [knots[i], knots[i+1]]) the tip is compared with the programmed segment
    from keys.tip_mm[i] to keys.tip_mm[i+1]: the straight line a program's G1 block means (DESIGN.md
    trap 6).  ``n`` samples per interval, uniform in u, both ends included; works for any ``Path``.
    """
    if int(n) < 2:
        raise MotionError(f"tip_deviation_from_polyline needs n >= 2 samples per interval (got {n!r})")
    knots = np.asarray(path.knots, dtype=float)
    s = np.linspace(0.0, 1.0, int(n))
    u = knots[:-1, None] + s[None, :] * np.diff(knots)[:, None]
    tip = path(u.ravel()).tip_mm.reshape(u.shape + (3,))
    key = np.asarray(keys.tip_mm, dtype=float)
    a = key[:-1, None, :]
    d = (key[1:] - key[:-1])[:, None, :]
    dd = np.sum(d * d, axis=-1)
    t = np.clip(np.sum((tip - a) * d, axis=-1) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(tip - (a + t[..., None] * d), axis=-1)
    return float(dist.max()), float(np.sqrt(np.mean(dist * dist)))


__all__ = ["DEFAULT_OPTIONS", "HermiteCurve", "SubdivisionPath", "build_subdivision", "extended_polygon",
           "fourpoint_curve", "key_points", "tip_deviation_from_polyline", "validate_options"]
