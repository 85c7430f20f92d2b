"""Corner blends of the classic controller's linear path: a G2 quintic in all program axes within the tolerance.

Under G64 a classic controller does not stop at the corner between two straight feed blocks: it leaves the
programmed corner by at most the path tolerance and passes it at the speed the rounding allows.  LinuxCNC's
planner (``src/emc/tp/tp.c``) puts a circular blend arc there, which is tangent to both lines (G1) but jumps in
curvature where it meets them; under a jerk limit a curvature jump dk passed at speed v is a jerk of
dk v^2 / T within one period (DESIGN.md, "What real programs taught").  The blends here are curvature
continuous (G2) instead, as the corner smoothing of the literature (Beudaert, Lavernhe and Tournier, "5-axis
local corner rounding of linear tool path discontinuities", IJMTM 2013; Sencer, Ishizaki and Shamoto's G2/C2
corner smoothing; Tajima and Sencer's FIR corner smoothing bounds the same contour error in closed form):

* The corner at key k (the end of block k - 1 and start of block k, program axes P, block deltas D1 = P - P_prev
  and D2 = P_next - P, x y z mm and a b c deg) is replaced over u in [k - l1, k + l2] by a quintic Bezier curve
  B(t), t = (u - k + l1) / (l1 + l2), in all six program axes at once.  Its first three control points lie on
  the incoming line and its last three on the outgoing one, spaced so that the curve meets each line with the
  line's own d/du and a zero second derivative: B0 = P - l1 D1, B1 = B0 + (l1 + l2) D1 / 5,
  B2 = B0 + 2 (l1 + l2) D1 / 5, and symmetrically B5 = P + l2 D2, B4 = B5 - (l1 + l2) D2 / 5,
  B3 = B5 - 2 (l1 + l2) D2 / 5.  The motion is so C2 in u where the blend meets the lines: the joints, their
  first and second derivatives (and J_s, J_ss in the feed measure) are continuous, only the third derivative
  jumps there (the path's ``quadrature_breaks``), and the time law sees no curvature jump.
* B2 lies on the incoming segment only if l2 <= 1.5 l1 (B3 likewise): the two fractions keep that ratio
  (``MAX_SIDE_RATIO``), and each is at most half of its block (``MAX_FRACTION``), so that the blends at the two
  ends of a block never overlap.  Within those bounds they are chosen so that the X Y Z lengths cut from the
  two blocks are as equal as the ratio allows.  Between blocks of very different lengths the ratio leaves the
  blend lopsided (a 27 mm block next to a 0.013 mm one: 9 mm of the one, 0.0065 mm of the other), turning
  within micrometres at its short end: the time law could not follow it on LinuxCNC's boat demo (line 372).
  Corners between lengths differing by more than ``MAX_LENGTH_RATIO`` get no such blend: a tiny block between
  long ones is merged into one blend of its neighbours, and other lopsided corners get a blend with t not
  linear in u (the two items below).
* Then both fractions are scaled down together until the blend keeps within the tolerance of the programmed
  path: the tool tip within ``tolerance_mm`` (under TCP the distance of the blend's X Y Z from the two
  programmed segments, exactly what ``compare`` measures; without TCP the distance of the tip, through the
  kinematics, from the tip of the unblended axis-linear motion at the same u, so that a rotary deviation moves
  the tip too), and the tool axis within ``tolerance_deg`` of the unblended motion's at the same u.  The
  deviations are evaluated at ``BLEND_SAMPLES`` points of the blend, aimed at ``BLEND_TARGET`` of the tolerance
  and accepted below ``BLEND_ACCEPT`` of it (room for the peak between two samples); a corner that does not
  reach it in ``BLEND_ROUNDS`` rounds, or only below ``MIN_SCALE`` of its largest size (or with fractions below
  ``MIN_FRACTION``), keeps its exact corner.  A blend that small is passed at a crawl, and the time law (one FIR
  profile over the whole chain of blocks passed at speed) then slows its neighbours more than a stop costs:
  Table 4.1 on the thesis head (TCP off, the 100 mm pivot turns the 0.01 mm tip tolerance into blends of
  0.8-3 % of their largest size) took 17.0 s blended against 10.6 s with exact stops, while the impeller's
  blends (42-100 %) made it 19 % faster.  The threshold is that measurement's, not a derived bound.
* The blend is split at u = k, its middle in u: the part before belongs to block k - 1 and the part after to
  block k, so the path keeps one piece per block; the block ends then lie on the blend (within the tolerance),
  not on the programmed points.

* Tiny blocks (CAM output: Hermle's posts put 0.007 mm blocks between 1-4 mm ones, 342 of the boat demo's
  1825 blocks, its two neighbours turning by 0.8 deg in the median).  A run of up to ``MERGE_MAX_BLOCKS`` G1
  blocks each at most ``MERGE_MAX_TOLERANCES`` tip tolerances long (and as many axis tolerances in rotary
  motion), between two G1 blocks more than ``MAX_LENGTH_RATIO`` times longer than the run whose X Y Z
  directions turn by at most ``MAX_TURN_DEG``, is merged, as LinuxCNC's G64 Q naive-CAM merging would: one
  quintic B(t) from the incoming line (the tail fraction l1) over the tiny blocks whole to the outgoing line
  (the head fraction l2), cutting the same X Y Z length, at most ``MAX_FRACTION`` of the shorter neighbour,
  from both.  t is piecewise linear in u: ``MERGE_SIDE_SHARE`` of it on each neighbour's part, the rest evenly
  on the tiny blocks (``merged_parameter``), and the control points are B0 = P_in - l1 D_in,
  B1 = B0 + l1 D_in / (5 share), B2 = B0 + 2 l1 D_in / (5 share), symmetrically on the outgoing line, so that the
  curve meets each line with its d/du and a zero second derivative (C2 in u there, as above; B2 and B3 stay on
  the lines for a share of 0.4 or more).  dt/du changes only at the knots, block ends, where the path's
  d/du may change anyway: the curve in the feed measure s is the one quintic, so J_s and J_ss are continuous
  there (G2).  Its deviations are measured as above at ``MERGE_SAMPLES`` points and refined, from all the
  programmed segments it spans; and every programmed point it passes (the tiny blocks' ends) must lie within
  the tip tolerance of the sampled curve, so that the merge keeps the program's points, not only its
  segments, within the tolerance.  Without TCP only runs whose rotary axes stand still are merged (the tip
  path is then the program polyline moved rigidly, measured as under TCP).  On the boat demo this took
  linear from 689.4 s (1.193 x TOPP-RA, 979 rest-to-rest chains, 848 of them one block) to 629.4 s (1.102 x,
  305 chains), with tiny blocks up to 2 tolerances and a share of 0.4375: a tiny block between two stops was a
  chain of 0.055 s where TOPP-RA needs 0.009 s.  ``MERGE_SIDE_SHARE`` and ``MERGE_MAX_TOLERANCES`` are the
  boat's measurements too (with the lopsided corners below): shares 0.40625 / 0.4375 / 0.46875 / 0.4921875 took
  628.6 / 625.6 / 623.0 / 633.1 s, and 5 tolerances instead of 2 then 621.9 s (1.096 x TOPP-RA's 567.6 s).
* Lopsided corners: a corner between two blocks whose lengths differ by more than ``MAX_LENGTH_RATIO``, the
  shorter longer than ``MERGE_MAX_TOLERANCES`` tip tolerances, is blended as a merged blend over no inner
  block: the same X Y Z length cut from both, t half on each (dt/du changes at the knot).  Only where it
  gained on the boat demo and the impeller, measured corner by corner against an exact stop: the corner turns
  by at most ``LOPSIDED_MAX_TURN_DEG``, the rotary motion per X Y Z mm changes by at most
  ``LOPSIDED_MAX_ROTARY_RATE`` deg/mm (the impeller's F636-F159 corners, 0.55 to 2.5 deg/mm, were 0.13 s slower
  each) and the programmed feeds differ by at most ``LOPSIDED_MAX_FEED_RATIO`` (``KeyPoses.block_feed_rate``;
  where G93 feeds jump 8-19 x the blended corner was 0.06-0.09 s slower each: one FIR filter over the joined
  chain).  Boat: 629.4 s to 625.6 s (1.097 x TOPP-RA); the impeller 1263.2 s to 1262.5 s.  Lopsided corners
  turning up to 30 deg took the boat 0.2 s longer.

Which corners are blended: ``corner_blends`` blends the inner keys whose tolerance (the run's
``KeyPoses.tolerance_mm`` / ``tolerance_deg``: 0 under G61 / G61.1, at rests, feed-mode and feed-measure
changes) is positive, whose two blocks are straight feed moves (G1) that move X Y Z, and whose X Y Z direction
turns by at most ``MAX_TURN_DEG``, the smoothing interpolators' default sharp-corner angle.  A sharper corner
within 0.01 mm would be passed at a crawl, and the time law (one FIR profile over the whole chain of blocks
passed at speed) then slows its neighbours more than a stop costs: blending every corner of LinuxCNC's
impeller took 1650 s, an exact stop at the sharper ones 1422 s (both before the length-ratio rule above).  Corners of rotary-only blocks stay exact for
the same reason: on a pivoting head the tip tolerance leaves blends of thousandths of a degree (the 100 mm
pivot of the thesis head turns 0.01 mm into 0.006 deg), and blending them made Table 3.1's linear motion take
14.35 s instead of 13.91 s.  Rapids stay exact: a G0 is the
straight move its programmer checked for collisions (LinuxCNC blends rapids too; cncmotion does not).  Arcs
stay exact too (a junction with an arc that is not tangent stays a stop of the time law).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..units import RAD_PER_DEG

MAX_FRACTION = 0.5        # a blend takes at most this share of each neighbouring block
MAX_TURN_DEG = 30.0       # corners whose feed direction turns more stay exact (blocks.segment.DEFAULT_CORNER_DEG)
MAX_LENGTH_RATIO = 4.0    # corners between blocks whose X Y Z lengths differ more stay exact (see below)
MIN_SCALE = 0.1           # a blend the tolerance shrinks below this share of its largest size is left out
MIN_FRACTION = 1e-6       # a blend smaller than this share of a block is left out: the corner stays exact
MAX_SIDE_RATIO = 1.5      # l2 / l1 within [1 / ratio, ratio]: B2 and B3 stay on their segments
BLEND_SAMPLES = 33        # points of a blend (both ends and the knot among them) at which its deviations are measured
REFINE_POINTS = 9         # ... then at this many points around the largest so far,
REFINE_ROUNDS = 2         # this many times (each round narrows the search by (REFINE_POINTS - 1) / 2)
BLEND_TARGET = 0.95       # share of the tolerance the scaling aims at
BLEND_ACCEPT = 0.99       # share of the tolerance a measured deviation may reach
BLEND_ROUNDS = 6          # scaling rounds before a corner is left exact
COLLINEAR_COS = 1.0 - 1e-14   # corners straighter than this (6-D directions) need no blend
LENGTH_GAUSS_NODES = 16   # Gauss-Legendre nodes per half blend for its exact-to-rounding length
MERGE_MAX_BLOCKS = 4      # at most this many tiny blocks in a row are merged into one blend of their neighbours
MERGE_MAX_TOLERANCES = 5.0   # a tiny block: X Y Z length at most this many tip tolerances, rotary as many axis ones
MERGE_SIDE_SHARE = 0.46875  # share of a merged blend's parameter t on each neighbour (>= 0.4: B2, B3 on the lines)
LOPSIDED_MAX_TURN_DEG = 15.0     # lopsided corners (module docstring) that turn more stay exact
LOPSIDED_MAX_ROTARY_RATE = 0.2   # ... and those where the rotary deg per X Y Z mm changes more
LOPSIDED_MAX_FEED_RATIO = 4.0    # ... and those between blocks whose programmed feeds differ more
MERGE_SAMPLES = 129       # points of a merged blend at which its deviations (and its inner points' distance) are taken

_GX, _GW = np.polynomial.legendre.leggauss(LENGTH_GAUSS_NODES)
_BINOM5 = np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])


@dataclass(frozen=True)
class CornerBlends:
    """The blends of one linear path (k blends over nb blocks).

    key (k,): the key pose each blend replaces (the corner between blocks key - 1 and key); before, after (k,):
    the fractions l1 of block key - 1 and l2 of block key it takes; control (k, 6, 6): its control points B0..B5
    in program axes.  head, tail (nb,): the fraction of each block taken by the blend at its start / end (0:
    none); head_blend, tail_blend (nb,): that blend's index, -1 for none.

    A merged blend (module docstring, "Tiny blocks") also covers ``inner`` (k,) whole blocks key .. key + inner
    - 1 between its two neighbours: its incoming line is block key - 1 and its outgoing one block key + inner;
    share_in, share_out (k,) are the shares of its parameter t on them (t is piecewise linear in u, the rest
    1 - share_in - share_out spread evenly over the inner blocks).  whole_blend (nb,): the merged blend a block
    lies on from end to end (-1: none), whole_index (nb,): which of its inner blocks it is.  A corner blend
    has inner 0 and t linear in u across its knot.
    """

    key: np.ndarray
    before: np.ndarray
    after: np.ndarray
    control: np.ndarray
    head: np.ndarray
    tail: np.ndarray
    head_blend: np.ndarray
    tail_blend: np.ndarray
    inner: np.ndarray
    share_in: np.ndarray
    share_out: np.ndarray
    whole_blend: np.ndarray
    whole_index: np.ndarray

    @property
    def n(self) -> int:
        return int(self.key.shape[0])

    @functools.cached_property
    def differenced_control(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The control points differenced 0, 1 and 2 times along the curve, (k, 6 - order, 6) each: what the
        blend's value, first and second derivatives sum (``blend_axes``), differenced once per path instead of
        at every evaluation (the same numbers: a difference of the gathered rows is the gathered difference)."""
        return self.control, np.diff(self.control, axis=1), np.diff(self.control, n=2, axis=1)


def control_points(corner: np.ndarray, d_in: np.ndarray, d_out: np.ndarray, before: np.ndarray,
                   after: np.ndarray) -> np.ndarray:
    """Control points (k, 6, 6) of the blends at corners (k, 6) between lines of deltas d_in, d_out (k, 6) per
    unit u, taking the fractions before, after (k,) of them (module docstring)."""
    span = (before + after)[:, None]
    b0 = corner - before[:, None] * d_in
    b5 = corner + after[:, None] * d_out
    return np.stack((b0, b0 + span * d_in / 5.0, b0 + 2.0 * span * d_in / 5.0,
                     b5 - 2.0 * span * d_out / 5.0, b5 - span * d_out / 5.0, b5), axis=1)


def bezier(control: np.ndarray, t: np.ndarray, order: int = 0) -> np.ndarray:
    """d^order/dt^order (order 0, 1, 2) of the quintic Bezier curves ``control`` (m, 6, dim) at t (m,)."""
    if order not in (0, 1, 2):
        raise ValueError("order must be 0, 1 or 2")
    return _bernstein_sum(np.diff(control, n=order, axis=1) if order else control, t, order)


def _bernstein_sum(points: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
    """The order-th derivative of quintic Bezier curves from their control points differenced ``order`` times
    (m, 6 - order, dim): 5!/(5 - order)! times the Bernstein sum of degree 5 - order at t (m,)."""
    t = np.asarray(t, dtype=float)[:, None]
    s = 1.0 - t
    deg, factor = {0: (5, 1.0), 1: (4, 5.0), 2: (3, 20.0)}[order]
    binom = {5: _BINOM5, 4: np.array([1.0, 4.0, 6.0, 4.0, 1.0]), 3: np.array([1.0, 3.0, 3.0, 1.0])}[deg]
    i = np.arange(deg + 1)
    basis = binom * t ** i * s ** (deg - i)                      # (m, deg + 1)
    return factor * np.einsum("mi,mid->md", basis, points)


def blend_axes(blends: CornerBlends, which: np.ndarray, u_local: np.ndarray, order: int = 0) -> np.ndarray:
    """Program axes (m, 6) or their d^order/du^order on blends ``which`` (m,) at u - key = u_local (m,)."""
    before, span = blends.before[which], blends.before[which] + blends.after[which]
    t = np.clip((u_local + before) / span, 0.0, 1.0)
    return _bernstein_sum(blends.differenced_control[order][which], t, order) / (span ** order)[:, None]


def no_blends(nb: int) -> CornerBlends:
    """No corner blended (the exact path, G61)."""
    empty = np.zeros(0)
    return CornerBlends(np.zeros(0, dtype=np.int64), empty, empty, np.zeros((0, 6, 6)), np.zeros(nb), np.zeros(nb),
                        np.full(nb, -1, dtype=np.int64), np.full(nb, -1, dtype=np.int64),
                        np.zeros(0, dtype=np.int64), empty, empty, np.full(nb, -1, dtype=np.int64),
                        np.zeros(nb, dtype=np.int64))


def initial_fractions(length_in: np.ndarray, length_out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The largest fractions (l1, l2) of two blocks of feed lengths length_in, length_out that keep
    l1, l2 <= MAX_FRACTION and l2 / l1 within MAX_SIDE_RATIO, cutting lengths as equal as that ratio allows."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.clip(length_in / length_out, 1.0 / MAX_SIDE_RATIO, MAX_SIDE_RATIO)      # l2 / l1
    ratio = np.nan_to_num(ratio, nan=1.0)
    before = np.minimum(MAX_FRACTION, MAX_FRACTION / ratio)
    return before, before * ratio


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (...,) of points p from the segments [a, b] (..., 3), broadcast."""
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(den > 0, np.clip(np.sum((p - a) * ab, axis=-1) / np.where(den > 0, den, 1.0), 0.0, 1.0), 0.0)
    return np.linalg.norm(p - (a + f[..., None] * ab), axis=-1)


def blend_deviations(control, before, after, corner, d_in, d_out, pose, tcp: bool, samples: int = BLEND_SAMPLES):
    """Largest tool-tip (mm) and tool-axis (deg) deviations (k,) of the blends from the programmed path (module
    docstring for what each is measured against).

    Each is measured at ``samples`` points of the blend (both halves alike, so that the knot is one: the same-u
    distance from the unblended motion has its kink there) and then again, ``REFINE_ROUNDS`` times, at
    ``REFINE_POINTS`` points around the largest so far (a distance from two segments peaks at a kink too, where
    the nearer segment changes).  ``pose(p)``: tool tips (m, 3) and unit tool axes (m, 3) of program axes (m, 6)."""
    k = corner.shape[0]
    span = before + after

    def deviation(t):                       # t (k, m) -> tip, axis deviations (k, m)
        m = t.shape[1]
        rows = np.repeat(np.arange(k), m)
        tt = t.reshape(-1)
        blend = bezier(control[rows], tt, 0)
        u_local = tt * span[rows] - before[rows]
        line = corner[rows] + np.where((u_local < 0)[:, None], d_in[rows], d_out[rows]) * u_local[:, None]
        tip_b, axis_b = pose(blend)
        tip_l, axis_l = pose(line)
        if tcp:
            c = corner[rows, :3]
            tip_dev = np.minimum(_segment_distance(blend[:, :3], c - d_in[rows, :3], c),
                                 _segment_distance(blend[:, :3], c, c + d_out[rows, :3]))
        else:
            tip_dev = np.linalg.norm(tip_b - tip_l, axis=1)
        axis_dev = np.degrees(np.arctan2(np.linalg.norm(np.cross(axis_b, axis_l), axis=1),
                                         np.sum(axis_b * axis_l, axis=1)))
        return tip_dev.reshape(k, m), axis_dev.reshape(k, m)

    half = np.linspace(0.0, 1.0, (samples + 1) // 2)
    knot = (before / span)[:, None]
    t = np.concatenate((knot * half[None], knot + (1.0 - knot) * half[None, 1:]), axis=1)
    devs = deviation(t)
    out = []
    rows = np.arange(k)
    local = np.linspace(-1.0, 1.0, REFINE_POINTS)
    for which in range(2):
        dev = devs[which]
        i = np.argmax(dev, axis=1)
        best, at = dev[rows, i], t[rows, i]
        width = np.maximum(t[rows, np.minimum(i + 1, t.shape[1] - 1)] - at, at - t[rows, np.maximum(i - 1, 0)])
        for _ in range(REFINE_ROUNDS):
            tr = np.clip(at[:, None] + width[:, None] * local[None], 0.0, 1.0)
            d = deviation(tr)[which]
            j = np.argmax(d, axis=1)
            better = d[rows, j] > best
            best, at = np.where(better, d[rows, j], best), np.where(better, tr[rows, j], at)
            width = 2.0 * width / (REFINE_POINTS - 1)
        out.append(best)
    return out[0], out[1]


def _scaled_to_tolerance(before, after, tol_mm, tol_deg, deviations):
    """The scales (k,) of fractions before, after (k,) at which ``deviations(todo, b1, b2)`` (the tip and axis
    deviations (m,) of blends ``todo`` with fractions b1, b2) keeps within the tolerances (module docstring), and
    whether it does within ``BLEND_ROUNDS`` rounds at ``MIN_SCALE`` or more (and ``MIN_FRACTION``)."""
    scale = np.ones(before.size)
    ok = np.zeros(before.size, dtype=bool)
    for _ in range(BLEND_ROUNDS):
        todo = np.flatnonzero(~ok & (scale > 0))
        if not todo.size:
            break
        tip_dev, axis_dev = deviations(todo, before[todo] * scale[todo], after[todo] * scale[todo])
        with np.errstate(divide="ignore", invalid="ignore"):
            used = np.maximum(np.where(tip_dev > 0, tip_dev / tol_mm[todo], 0.0),
                              np.where(axis_dev > 0, axis_dev / tol_deg[todo], 0.0))
        used = np.nan_to_num(used, nan=np.inf, posinf=np.inf)
        within = used <= BLEND_ACCEPT
        ok[todo[within]] = True
        shrink = todo[~within]
        scale[shrink] *= np.where(np.isfinite(used[~within]), BLEND_TARGET / used[~within], 0.0)
    ok &= (scale >= MIN_SCALE) & (scale * np.minimum(before, after) >= MIN_FRACTION)
    return scale, ok


def _merged_candidates(points, motion, xyz_len, rot_len, tolerance_mm, tolerance_deg, max_turn_deg, tcp):
    """Runs of tiny blocks to merge (module docstring, "Tiny blocks"): (first inner block i, count m) arrays."""
    nb = motion.shape[0]
    tol_block_mm = np.minimum(tolerance_mm[:-1], tolerance_mm[1:])
    tol_block_deg = np.minimum(tolerance_deg[:-1], tolerance_deg[1:])
    tiny = ((motion == 1) & (tol_block_mm > 0) & (tol_block_deg >= 0)
            & (xyz_len <= MERGE_MAX_TOLERANCES * tol_block_mm) & (rot_len <= MERGE_MAX_TOLERANCES * tol_block_deg))
    first, count = [], []
    b = 1
    while b < nb - 1:
        if not tiny[b]:
            b += 1
            continue
        e = b
        while e < nb - 1 and tiny[e] and e - b < MERGE_MAX_BLOCKS:
            e += 1
        a, out = b - 1, e
        run = float(np.sum(xyz_len[b:e]))
        if (not tiny[e] and motion[a] == 1 and motion[out] == 1 and not tiny[a]
                and min(xyz_len[a], xyz_len[out]) > MAX_LENGTH_RATIO * run
                and np.all(tolerance_mm[b:e + 1] > 0) and np.all(tolerance_deg[b:e + 1] >= 0)
                and (tcp or not np.any(rot_len[a:out + 1]))):
            da, db = points[b] - points[a], points[out + 1] - points[out]
            cos = float(np.dot(da[:3], db[:3]) / (xyz_len[a] * xyz_len[out]))
            if cos >= np.cos(np.radians(max_turn_deg)) - 1e-12:
                first.append(b)
                count.append(e - b)
        b = e + 1 if e > b else b + 1
    return np.array(first, dtype=np.int64), np.array(count, dtype=np.int64)


def merged_control_points(p_in, d_in, before, p_out, d_out, after, share_in, share_out):
    """Control points (k, 6, 6) of merged blends from the incoming line (deltas d_in per unit u, ending at
    p_in) to the outgoing one (d_out, starting at p_out), taking the fractions before / after of them, with
    the shares share_in / share_out of t on them: the curve meets each line with its d/du and a zero second
    derivative (dt/du = share / fraction there)."""
    leg_in = d_in * (before / (5.0 * share_in))[:, None]
    leg_out = d_out * (after / (5.0 * share_out))[:, None]
    b0 = p_in - before[:, None] * d_in
    b5 = p_out + after[:, None] * d_out
    return np.stack((b0, b0 + leg_in, b0 + 2.0 * leg_in, b5 - 2.0 * leg_out, b5 - leg_out, b5), axis=1)


def _merged_unblended(points, first, count, before, after, share_in, share_out, t):
    """The unblended (axis-linear) program axes (k, n, 6) at the u of the merged blends' t (k, n)."""
    k, n = t.shape
    t_out = share_in + (1.0 - share_in - share_out)
    a, out = first - 1, first + count
    res = np.empty((k, n, 6))
    on_in = t <= share_in[:, None]
    on_out = t >= t_out[:, None]
    w_in = 1.0 - before[:, None] + before[:, None] * (t / share_in[:, None])
    w_out = after[:, None] * (t - t_out[:, None]) / (1.0 - t_out[:, None])
    tau = np.where(count > 0, t_out - share_in, 1.0)[:, None]          # no inner block: t never falls there
    x = np.clip((t - share_in[:, None]) / tau * count[:, None], 0.0, None)
    j = np.clip(np.floor(x).astype(np.int64), 0, np.maximum(count[:, None] - 1, 0))
    blk = first[:, None] + j
    w_mid = x - j
    blk = np.where(on_in, a[:, None], np.where(on_out, out[:, None], blk))
    w = np.where(on_in, w_in, np.where(on_out, w_out, w_mid))
    res = points[blk] + w[..., None] * (points[blk + 1] - points[blk])
    return res


def merged_deviations(points, first, count, control, before, after, share_in, share_out, pose, tcp):
    """Largest tool-tip (mm) and tool-axis (deg) deviations (k,) of merged blends from the programmed path, as
    ``blend_deviations`` measures them (TCP: distance from the programmed segments, the incoming and outgoing
    lines whole; else the tip's distance from the unblended motion's at the same u), and, under TCP, the
    distance of the programmed points inside the blend (first .. first + count) from the blend at
    ``MERGE_SAMPLES`` points, so that every programmed point is within the tolerance of the curve."""
    k = first.shape[0]
    t = np.broadcast_to(np.linspace(0.0, 1.0, MERGE_SAMPLES), (k, MERGE_SAMPLES))
    geometric = np.full(k, bool(tcp)) | (count > 0)     # without TCP a merged run's rotary axes stand still

    def deviation(t):
        m = t.shape[1]
        rows = np.repeat(np.arange(k), m)
        blend = _bernstein_sum(control[rows], t.reshape(-1), 0)
        line = _merged_unblended(points, first, count, before, after, share_in, share_out, t).reshape(-1, 6)
        tip_b, axis_b = pose(blend)
        tip_l, axis_l = pose(line)
        seg = np.full(k * m, np.inf)
        for j in range(MERGE_MAX_BLOCKS + 2):
            blk = np.minimum(first - 1 + j, first + count)[rows]
            seg = np.minimum(seg, _segment_distance(blend[:, :3], points[blk, :3], points[blk + 1, :3]))
        tip_dev = np.where(geometric[rows], seg, np.linalg.norm(tip_b - tip_l, axis=1))
        axis_dev = np.degrees(np.arctan2(np.linalg.norm(np.cross(axis_b, axis_l), axis=1),
                                         np.sum(axis_b * axis_l, axis=1)))
        return tip_dev.reshape(k, m), axis_dev.reshape(k, m), blend.reshape(k, m, 6)

    tip_dev, axis_dev, blend = deviation(t)
    out = []
    rows = np.arange(k)
    local = np.linspace(-1.0, 1.0, REFINE_POINTS)
    step = 1.0 / (MERGE_SAMPLES - 1)
    for dev in (tip_dev, axis_dev):
        i = np.argmax(dev, axis=1)
        best, at, width = dev[rows, i], t[rows, i], np.full(k, step)
        for _ in range(REFINE_ROUNDS):
            tr = np.clip(at[:, None] + width[:, None] * local[None], 0.0, 1.0)
            d = deviation(tr)[0 if dev is tip_dev else 1]
            j = np.argmax(d, axis=1)
            better = d[rows, j] > best
            best, at = np.where(better, d[rows, j], best), np.where(better, tr[rows, j], at)
            width = 2.0 * width / (REFINE_POINTS - 1)
        out.append(best)
    for j in range(MERGE_MAX_BLOCKS + 1):
        pt = points[np.minimum(first + j, first + count), :3]
        near = np.min(np.linalg.norm(blend[..., :3] - pt[:, None], axis=-1), axis=1)
        out[0] = np.where(geometric, np.maximum(out[0], near), out[0])
    return out[0], out[1]


def merged_blends(points, first, count, tolerance_mm, tolerance_deg, pose, tcp):
    """The merged blends of a linear path (module docstring, "Tiny blocks" and "Lopsided corners") over the
    runs of ``count`` (k,) inner blocks from block ``first`` (k,) on (count 0: the corner at key ``first``
    between blocks of very different lengths): (first, count, before, after, control, share_in, share_out) of
    the runs blended, each (k', ...)."""
    delta = np.diff(points, axis=0)
    xyz_len = np.linalg.norm(delta[:, :3], axis=1)
    empty = (np.zeros(0, dtype=np.int64),) * 2 + (np.zeros(0),) * 2 + (np.zeros((0, 6, 6)),) + (np.zeros(0),) * 2
    if not first.size:
        return empty
    a, out = first - 1, first + count
    cut = MAX_FRACTION * np.minimum(xyz_len[a], xyz_len[out])      # the same X Y Z length from either line
    before, after = cut / xyz_len[a], cut / xyz_len[out]
    share = np.where(count > 0, MERGE_SIDE_SHARE, 0.5)
    tol_mm = np.array([tolerance_mm[f:f + c + 1].min() for f, c in zip(first, count)])
    tol_deg = np.array([tolerance_deg[f:f + c + 1].min() for f, c in zip(first, count)])

    def deviations(todo, b1, b2):
        ctrl = merged_control_points(points[first[todo]], delta[a[todo]], b1, points[out[todo]], delta[out[todo]], b2,
                                     share[todo], share[todo])
        return merged_deviations(points, first[todo], count[todo], ctrl, b1, b2, share[todo], share[todo], pose, tcp)

    scale, ok = _scaled_to_tolerance(before, after, tol_mm, tol_deg, deviations)
    if not np.any(ok):
        return empty
    first, count, a, out = first[ok], count[ok], a[ok], out[ok]
    before, after, share = before[ok] * scale[ok], after[ok] * scale[ok], share[ok]
    control = merged_control_points(points[first], delta[a], before, points[out], delta[out], after, share, share)
    return first, count, before, after, control, share, share.copy()


def corner_blends(points: np.ndarray, motion: np.ndarray, tolerance_mm: np.ndarray, tolerance_deg: np.ndarray,
                  pose, tcp: bool, max_turn_deg: float = MAX_TURN_DEG, feed_rate=None) -> CornerBlends:
    """The corner blends of a linear path through program points (n, 6) with block motions (n - 1,), key
    tolerances (n,) and the pose map ``pose`` (``blend_deviations``): module docstring."""
    nb = motion.shape[0]
    out = no_blends(nb)
    if nb < 2:
        return out
    delta = np.diff(points, axis=0)
    k = np.arange(1, nb)
    d_in, d_out = delta[k - 1], delta[k]
    scaled_in = d_in * np.where(np.arange(6) < 3, 1.0, RAD_PER_DEG)          # directions with rad, not deg
    scaled_out = d_out * np.where(np.arange(6) < 3, 1.0, RAD_PER_DEG)
    n_in, n_out = np.linalg.norm(scaled_in, axis=1), np.linalg.norm(scaled_out, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos = np.sum(scaled_in * scaled_out, axis=1) / (n_in * n_out)
    xyz_in, xyz_out = np.linalg.norm(d_in[:, :3], axis=1), np.linalg.norm(d_out[:, :3], axis=1)
    xyz_moves = (xyz_in > 0) & (xyz_out > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        feed_cos = np.sum(d_in[:, :3] * d_out[:, :3], axis=1) / (xyz_in * xyz_out)
    shape_ok = ((motion[k - 1] == 1) & (motion[k] == 1) & xyz_moves & (tolerance_mm[k] > 0) & (tolerance_deg[k] >= 0)
                & (feed_cos >= np.cos(np.radians(max_turn_deg)) - 1e-12)
                & np.isfinite(cos) & (cos < COLLINEAR_COS) & (cos > -COLLINEAR_COS))
    ratio_ok = np.maximum(xyz_in, xyz_out) <= MAX_LENGTH_RATIO * np.minimum(xyz_in, xyz_out)
    candidate = shape_ok & ratio_ok
    run_first, run_count = _merged_candidates(points, motion, np.linalg.norm(delta[:, :3], axis=1),
                                              np.linalg.norm(delta[:, 3:], axis=1), tolerance_mm, tolerance_deg,
                                              max_turn_deg, tcp)
    in_run = np.zeros(nb + 1, dtype=bool)
    for f, n in zip(run_first, run_count):           # a merged blend's corners are its own
        in_run[f:f + n + 1] = True
    tiny = np.minimum(xyz_in, xyz_out) <= MERGE_MAX_TOLERANCES * tolerance_mm[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        rate_change = np.abs(np.linalg.norm(d_out[:, 3:], axis=1) / xyz_out
                             - np.linalg.norm(d_in[:, 3:], axis=1) / xyz_in)     # rotary deg per X Y Z mm
    lopsided = (shape_ok & ~ratio_ok & ~tiny & ~in_run[k] & (feed_cos >= np.cos(np.radians(LOPSIDED_MAX_TURN_DEG)))
                & (rate_change <= LOPSIDED_MAX_ROTARY_RATE))     # "Lopsided corners"
    if feed_rate is not None:
        feed_rate = np.asarray(feed_rate, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            lopsided &= (np.maximum(feed_rate[k - 1], feed_rate[k])
                         <= LOPSIDED_MAX_FEED_RATIO * np.minimum(feed_rate[k - 1], feed_rate[k]))
    lopsided = np.flatnonzero(lopsided)
    m_first, m_count, m_before, m_after, m_control, m_share_in, m_share_out = merged_blends(
        points, np.concatenate((run_first, k[lopsided])),
        np.concatenate((run_count, np.zeros(lopsided.size, np.int64))), tolerance_mm, tolerance_deg, pose, tcp)
    candidate &= ~in_run[k]
    c = np.flatnonzero(candidate)
    if c.size:
        before, after = initial_fractions(xyz_in[c], xyz_out[c])
        corner, di, do = points[k[c]], d_in[c], d_out[c]
        tol_mm, tol_deg = tolerance_mm[k[c]], tolerance_deg[k[c]]

        def deviations(todo, b1, b2):
            ctrl = control_points(corner[todo], di[todo], do[todo], b1, b2)
            return blend_deviations(ctrl, b1, b2, corner[todo], di[todo], do[todo], pose, tcp)

        scale, ok = _scaled_to_tolerance(before, after, tol_mm, tol_deg, deviations)
        c, before, after = c[ok], before[ok] * scale[ok], after[ok] * scale[ok]
    else:
        before = after = np.zeros(0)
    if not c.size and not m_first.size:
        return out
    key = k[c]
    control = control_points(points[key], d_in[c], d_out[c], before, after)
    n_corner = key.size
    head, tail = np.zeros(nb), np.zeros(nb)
    head_blend, tail_blend = np.full(nb, -1, dtype=np.int64), np.full(nb, -1, dtype=np.int64)
    head[key], tail[key - 1] = after, before
    head_blend[key] = tail_blend[key - 1] = np.arange(n_corner)
    merged_index = n_corner + np.arange(m_first.size)
    head[m_first + m_count], tail[m_first - 1] = m_after, m_before
    head_blend[m_first + m_count] = tail_blend[m_first - 1] = merged_index
    whole_blend, whole_index = np.full(nb, -1, dtype=np.int64), np.zeros(nb, dtype=np.int64)
    for i, f, n in zip(merged_index, m_first, m_count):
        whole_blend[f:f + n] = i
        whole_index[f:f + n] = np.arange(n)
    return CornerBlends(np.concatenate((key, m_first)).astype(np.int64), np.concatenate((before, m_before)),
                        np.concatenate((after, m_after)), np.concatenate((control, m_control)), head, tail,
                        head_blend, tail_blend, inner=np.concatenate((np.zeros(n_corner, dtype=np.int64), m_count)),
                        share_in=np.concatenate((np.zeros(n_corner), m_share_in)),
                        share_out=np.concatenate((np.zeros(n_corner), m_share_out)),
                        whole_blend=whole_blend, whole_index=whole_index)

def apply_blends(blends: CornerBlends, out: np.ndarray, piece: np.ndarray, w: np.ndarray, order: int) -> np.ndarray:
    """``out`` (m, 6), the unblended program axes (or their order-th u-derivatives) of blocks ``piece`` at w,
    with the rows that fall on a blend replaced by the blend's."""
    if not blends.n:
        return out
    at_head = np.flatnonzero(w < blends.head[piece])
    at_tail = np.flatnonzero(w > 1.0 - blends.tail[piece])
    merged = bool(np.any(blends.share_in))
    for rows, which, local in ((at_head, blends.head_blend, None), (at_tail, blends.tail_blend, -1.0)):
        if not rows.size:
            continue
        b = which[piece[rows]]
        if merged:
            m = blends.share_in[b] > 0
            if np.any(m):
                out[rows[m]] = merged_axes(blends, b[m], 1 if local is None else 0, w[rows[m]], order)
                rows, b = rows[~m], b[~m]
        if rows.size:
            out[rows] = blend_axes(blends, b, w[rows] if local is None else w[rows] - 1.0, order)
    if merged:
        whole = np.flatnonzero(blends.whole_blend[piece] >= 0)
        if whole.size:
            out[whole] = merged_axes(blends, blends.whole_blend[piece[whole]], 2, w[whole], order,
                                     blends.whole_index[piece[whole]])
    return out


def merged_parameter(blends: CornerBlends, which: np.ndarray, part: int, w: np.ndarray, index=None):
    """t on merged blends ``which`` (m,) and dt/du there, at local w of their incoming line's tail (part 0),
    their outgoing line's head (part 1) or their inner block ``index`` (part 2): t is linear in u on each
    block, share_in of it on the incoming line, share_out on the outgoing one, the rest even on the inner."""
    share_in = blends.share_in[which]
    t_out = share_in + (1.0 - share_in - blends.share_out[which])   # where the outgoing line's part begins
    if part == 0:
        before = blends.before[which]
        return share_in * ((w - 1.0 + before) / before), share_in / before
    if part == 1:
        after = blends.after[which]
        return t_out + (1.0 - t_out) * (w / after), (1.0 - t_out) / after
    m = blends.inner[which].astype(float)
    tau = t_out - share_in
    return share_in + tau * ((index + w) / m), tau / m


def merged_axes(blends: CornerBlends, which: np.ndarray, part: int, w: np.ndarray, order: int = 0,
                index=None) -> np.ndarray:
    """Program axes (m, 6) or their d^order/du^order on merged blends ``which`` (``merged_parameter``)."""
    t, rate = merged_parameter(blends, which, part, np.asarray(w, dtype=float), index)
    t = np.clip(t, 0.0, 1.0)
    return _bernstein_sum(blends.differenced_control[order][which], t, order) * (rate ** order)[:, None]


def transition_parameters(blends: CornerBlends, first_piece: int = 0) -> np.ndarray:
    """Parameters u (sorted) where a blend meets its line, strictly inside the blocks: the third derivative
    jumps there (the path's ``quadrature_breaks``); the first block is the piece ``first_piece`` (its u from
    there to the next integer)."""
    nb = blends.head.shape[0]
    b = np.arange(nb, dtype=float) + first_piece
    u = np.concatenate(((b + blends.head)[blends.head > 0], (b + 1.0 - blends.tail)[blends.tail > 0]))
    return np.unique(u)


def blend_lengths(blends: CornerBlends) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """X Y Z (mm) and rotary (deg) lengths of every blend's part before its key and after it (each (k,)):
    Gauss-Legendre with LENGTH_GAUSS_NODES nodes on each part (the speed is smooth there; rounding-exact)."""
    k = blends.n
    parts = []
    for lo, hi in ((-blends.before, np.zeros(k)), (np.zeros(k), blends.after)):
        half = 0.5 * (hi - lo)
        nodes = (0.5 * (lo + hi))[:, None] + half[:, None] * _GX[None]
        which = np.repeat(np.arange(k), _GX.size)
        d = blend_axes(blends, which, nodes.reshape(-1), 1).reshape(k, _GX.size, 6)
        xyz = half * (np.linalg.norm(d[..., :3], axis=-1) @ _GW)
        rot = half * (np.linalg.norm(d[..., 3:], axis=-1) @ _GW)
        parts.append((xyz, rot))
    (xyz_before, rot_before), (xyz_after, rot_after) = parts
    return xyz_before, rot_before, xyz_after, rot_after


def merged_lengths(blends: CornerBlends, which: np.ndarray, t0: np.ndarray, t1: np.ndarray):
    """X Y Z (mm) and rotary (deg) lengths of merged blends ``which`` (m,) over t in [t0, t1] (m,): the same
    Gauss-Legendre rule in t (the length does not depend on how t runs with u)."""
    half = 0.5 * (t1 - t0)
    nodes = (0.5 * (t0 + t1))[:, None] + half[:, None] * _GX[None]
    rows = np.repeat(which, _GX.size)
    d = _bernstein_sum(blends.differenced_control[1][rows], nodes.reshape(-1), 1).reshape(which.size, _GX.size, 6)
    return half * (np.linalg.norm(d[..., :3], axis=-1) @ _GW), half * (np.linalg.norm(d[..., 3:], axis=-1) @ _GW)


__all__ = ["CornerBlends", "corner_blends", "apply_blends", "blend_axes", "blend_deviations", "blend_lengths",
           "bezier", "control_points", "initial_fractions", "merged_axes", "merged_lengths", "merged_parameter",
           "no_blends", "transition_parameters"]
