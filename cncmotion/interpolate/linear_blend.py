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

Which corners are blended (``linear_blend_fit``, which measures and sizes the blends this module constructs and
evaluates): ``corner_blends`` blends the inner keys whose tolerance (the run's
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


__all__ = ["CornerBlends", "apply_blends", "blend_axes", "blend_lengths", "bezier", "control_points", "merged_axes",
           "merged_control_points", "merged_lengths", "merged_parameter", "no_blends", "transition_parameters"]
