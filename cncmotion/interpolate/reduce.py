"""Key poses a smooth interpolator need not pass: CAM output approximated within the path tolerance.

CAM posts write sub-0.01 mm blocks between mm blocks (Hermle, NX: LinuxCNC's boat demo).  A biarc or a
subdivision motion forced through every one of them takes its tangents from the tiny chords and swings: a
nearly straight 3.6 mm block of the boat took 27 s instead of 0.5 s.  The path tolerance (``KeyPoses.
tolerance_mm`` / ``tolerance_deg``, from G64 P / G61 and the machine's defaults) says how far the motion may
leave the programmed path, so the smooth interpolators approximate instead of interpolating there:

1. **Kept keys** (``kept_keys``).  Douglas-Peucker on each stretch between keys that must be passed (the run's
   ends and every key of tolerance 0: G61, G61.1): a stretch whose inner keys all lie within ``TOLERANCE_SHARE``
   of their tolerance from the straight motion between its end keys keeps only its ends, else it is split at the
   key farthest out.  The straight motion moves the tool tip along the chord and the tool axis along the
   great-circle arc in step, and a key's distance from it is taken in the metric where its tip and its axis
   tolerance share are 1 (``synchronized_excess``): a key whose tip lies on the chord but whose axis is far ahead
   of or behind where the chord's tip would have it is not left out.  A kept key that lies within that share of
   a kept neighbour is then left out where the stretch around it passes the same test.  The tangents of the
   smooth construction are then estimated from the kept keys, i.e. over the band, not from one tiny chord.
2. **The coarse path**: the interpolator's own construction through the kept keys.
3. **The check** (``_check``): every programmed key pose b gets the parameter t_b of the point of the coarse
   curve nearest to it (tip distance and tool-axis angle, each relative to its tolerance; kept keys: their
   knot), made strictly increasing; the curve's pose at t_b must be within the key's tolerance (tip mm and
   axis deg), and the curve between t_b and t_{b+1} within the tolerance of the programmed polyline (the blocks
   b - 1, b, b + 1: straight tip chords and great-circle axis arcs, at ``SAMPLES_PER_PIECE`` - 1 inner points a
   block), the tip's allowance widened by the bulge any curve through every key has where the polyline turns
   (``construction_bulge``: on a circle of 3 mm chords and radius 40 mm, 0.028 mm; keeping keys again cannot
   remove it).  In each stretch between kept keys that fails, the left-out key with the largest failure is
   kept again and the coarse path rebuilt, for at most ``MAX_ROUNDS`` rounds; a stretch that still fails then
   keeps all its keys.
4. The coarse path is presented with one piece per programmed block (``block_pieces.BlockPieces``, knots t_b),
   which is what the time law needs.

Corners (``passable_corners``): CAM posts round their coordinates, so a tiny block's own direction is mostly
rounding and the run-splitting corner rule (``segment.split_runs``) would cut the run at it; a junction whose
directions taken over the band (``BAND_FACTOR`` tolerances of path length) turn by less than the corner angle
is not cut, so that the smooth interpolators see the whole stretch.

With tolerance 0 (G61, or no tolerances at all: the seeds' examples) nothing is left out and the interpolator's
own path is returned unchanged.  Only tool-tip programs (TCP) and pose-space keys (no kinematics) are reduced:
in a joint program the smooth position curve is in joint space, where the tip tolerance does not apply.
Tool-axis angles use the machine's tool axis (``kinematics.tool_axis``); without kinematics the whole rotation
angle between orientations (an upper bound of the tool axis's angle).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .base import KeyPoses, Path
from .block_pieces import BlockPieces

REDUCED_INTERPOLATORS = ("biarc", "subdivision")   # the smooth interpolators the pipeline reduces for
TOLERANCE_SHARE = 0.5      # share of a key's tolerance its distance from the chord between kept keys may take
MAX_ROUNDS = 8             # check-and-keep-again rounds before a failing stretch keeps all its keys
SAMPLES_PER_PIECE = 4      # curve points per block checked against the programmed polyline
PROJECTION_STEPS = 4       # Gauss-Newton steps from the chord-proportional parameter to a key's nearest point
CHECK_SLACK = 1.0 + 1e-9   # rounding allowed on the tolerance in the check
BAND_FACTOR = 4.0          # the band over which a junction's directions are taken: this many tip tolerances
BULGE_MARGIN = 1.5         # on the estimated deviation of an interpolating curve from a turning chord
POLYLINE_WINDOW = 1        # programmed blocks either side of a block that its curve piece is measured against


def passable_corners(blocks, corner_deg: float) -> np.ndarray:
    """(nb,) bool: junctions before each block that a smooth interpolator need not treat as a corner, because
    the turn is made by blocks within the path tolerance: the directions into and out of the junction taken
    over the band (from the last key at least ``BAND_FACTOR`` tolerances of polyline length before it, to the
    first one that far after it) turn by less than ``corner_deg``, and the junction lies within
    ``TOLERANCE_SHARE`` of the tolerance from the chord between those two keys (a 0.02 mm jog between two
    corners is a real one).  Only between G1 blocks of the X Y Z
    measure, both with a tip and an axis tolerance above 0; where both blocks are longer than the band these
    are the blocks' own chords, the corner rule as it was.  CAM output rounds the coordinates of its tiny
    blocks, so their own directions are mostly rounding: without this every one would cut the run (a stop)."""
    from .base import MEASURE_XYZ
    nb = blocks.n
    out = np.zeros(nb, dtype=bool)
    if nb < 2:
        return out
    key = np.vstack((blocks.start[:1, :3], blocks.end[:, :3]))              # key k: start of block k
    k = np.arange(1, nb)
    tol = np.minimum(blocks.tolerance_mm[k - 1], blocks.tolerance_mm[k])
    band = np.zeros(nb + 1)
    band[k] = BAND_FACTOR * tol
    turn, before, after = band_turns(key, band, with_ends=True)
    off_chord = segment_distance(key[k], key[before[k]], key[after[k]])
    eligible = ((blocks.motion[k - 1] == 1) & (blocks.motion[k] == 1) & (blocks.measure[k - 1] == MEASURE_XYZ)
                & (blocks.measure[k] == MEASURE_XYZ) & (blocks.tcp[k - 1] == blocks.tcp[k])
                & (np.minimum(blocks.tolerance_mm[k - 1], blocks.tolerance_mm[k]) > 0)
                & (np.minimum(blocks.tolerance_deg[k - 1], blocks.tolerance_deg[k]) > 0))
    out[1:] = eligible & (turn[k] < np.radians(corner_deg)) & (off_chord <= TOLERANCE_SHARE * tol)
    return out


def reduced_runs(blocks, machine, corner_deg: float, interpolator: str):
    """``segment.split_runs`` with the junctions of ``passable_corners`` not cut, except where a run's own
    Douglas-Peucker (``kept_keys``) keeps the junction's key: a key the smooth curve passes through is a corner
    again (its blocks turn by more than the corner angle; passed at speed it is a kink), and the run is cut
    there as before.  Repeated (at most ``MAX_ROUNDS`` times) until no run keeps such a key."""
    from .segment import run_keys, split_runs
    passable = passable_corners(blocks, corner_deg)
    for _ in range(MAX_ROUNDS):
        runs = split_runs(blocks, corner_deg, interpolator, passable)
        changed = False
        for f, s, name in zip(runs.first.tolist(), runs.stop.tolist(), runs.interpolator):
            if name not in REDUCED_INTERPOLATORS or not passable[f + 1:s].any():
                continue
            kept = kept_keys(run_keys(blocks, machine, f, s))
            junction = f + 1 + np.flatnonzero(passable[f + 1:s] & kept[1:-1])
            if junction.size:
                passable[junction] = False
                changed = True
        if not changed:
            return runs
    return split_runs(blocks, corner_deg, interpolator, passable)


def band_turns(points: np.ndarray, band: np.ndarray, with_ends: bool = False):
    """(n,) the turn (rad) of the polyline ``points`` (n, 3) at each inner point, its directions taken over
    ``band`` (n,) of polyline length: from the last point at least that far before it, to the first one at
    least that far after it (the adjacent chords where they are longer); 0 at the ends, pi where a direction
    has no length.  ``with_ends``: also those two points' indices (n,) each (the point itself at the ends)."""
    n = points.shape[0]
    s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
    k = np.arange(1, n - 1)
    before = np.clip(np.searchsorted(s, s[k] - band[k], side="right") - 1, 0, k - 1)
    after = np.clip(np.searchsorted(s, s[k] + band[k], side="left"), k + 1, n - 1)
    d_in, d_out = points[k] - points[before], points[after] - points[k]
    n_in, n_out = np.linalg.norm(d_in, axis=1), np.linalg.norm(d_out, axis=1)
    turn = np.zeros(n)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_turn = np.sum(d_in * d_out, axis=1) / (n_in * n_out)
    turn[k] = np.where((n_in > 0) & (n_out > 0), np.arccos(np.clip(cos_turn, -1.0, 1.0)), np.pi)
    if not with_ends:
        return turn
    first, last = np.arange(n), np.arange(n)
    first[k], last[k] = before, after
    return turn, first, last


def reducible(keys: KeyPoses) -> bool:
    """True when the run has inner keys that the tolerance lets the curve pass by (module docstring)."""
    if keys.tolerance_mm is None or keys.tolerance_deg is None or keys.n < 3:
        return False
    if not (keys.tcp or keys.kinematics is None):
        return False
    return bool(np.any(_droppable(keys)))


def _droppable(keys: KeyPoses) -> np.ndarray:
    """(n,) bool: keys the curve may pass by: inner keys with a tip and an axis tolerance above 0."""
    free = (np.asarray(keys.tolerance_mm) > 0) & (np.asarray(keys.tolerance_deg) > 0)
    free[0] = free[-1] = False
    return free


def orientation_points(keys: KeyPoses, quat: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit points whose great-circle angles measure orientation distances, and the factor to the angle in rad:
    the tool axes (factor 1) with kinematics, else the quaternions themselves (factor 2: their rotation angle)."""
    quat = np.asarray(quat, dtype=float)
    tool_axis = getattr(keys.kinematics, "tool_axis", None)
    if tool_axis is not None:
        return tool_axis(quat), 1.0
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    return q, 2.0


def segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (..., ) of points x from the straight segments a-b (broadcast, last axis the coordinates)."""
    d = b - a
    dd = np.sum(d * d, axis=-1)
    t = np.clip(np.sum((x - a) * d, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(x - (a + t[..., None] * d), axis=-1)


def arc_angle(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) of unit points x from the shorter great-circle arcs a-b of the unit sphere (broadcast)."""
    x, a, b = np.broadcast_arrays(x, a, b)
    ab = np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)
    e2 = b - ab[..., None] * a
    n2 = np.linalg.norm(e2, axis=-1)
    e2 = e2 / np.where(n2 > 0, n2, 1.0)[..., None]
    theta = np.arctan2(n2, ab)
    x1, x2 = np.sum(x * a, axis=-1), np.sum(x * e2, axis=-1)
    phi = np.arctan2(x2, x1)
    to_a = np.arctan2(np.linalg.norm(x - np.sum(x * a, axis=-1)[..., None] * a, axis=-1), np.sum(x * a, axis=-1))
    to_b = np.arctan2(np.linalg.norm(x - np.sum(x * b, axis=-1)[..., None] * b, axis=-1), np.sum(x * b, axis=-1))
    onto = np.hypot(x1, x2)
    off_plane = np.arctan2(np.sqrt(np.maximum(0.0, 1.0 - onto * onto)), onto)
    inside = (n2 > 1e-15) & (phi >= 0.0) & (phi <= theta)
    return np.where(inside, off_plane, np.minimum(to_a, to_b))


def arc_coordinates(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Unit points x (k, d) in the frame of the great circle from a to b: (angle along it from a, angle off its
    plane, both rad (k,)) and the arc's own angle theta; a degenerate arc (a = b) has every point along 0."""
    ab = float(np.clip(a @ b, -1.0, 1.0))
    e2 = b - ab * a
    n2 = float(np.linalg.norm(e2))
    x1 = x @ a
    if n2 <= 1e-15:
        return np.zeros(x.shape[0]), np.arctan2(np.linalg.norm(x - x1[:, None] * a, axis=1), x1), 0.0
    e2 = e2 / n2
    x2 = x @ e2
    onto = np.hypot(x1, x2)
    return np.arctan2(x2, x1), np.arctan2(np.sqrt(np.maximum(0.0, 1.0 - onto * onto)), onto), float(np.arctan2(n2, ab))


def synchronized_excess(tip, ori, tip_a, ori_a, tip_b, ori_b, inv_mm, inv_rad) -> np.ndarray:
    """Distance (k,) of poses (tip (k, 3), ori (k, d) unit) from the straight motion between pose a and pose b
    (tip along the chord, orientation along the great-circle arc, in step), in the metric where each key's
    tolerance share is 1: tip mm times ``inv_mm`` (k,) and orientation rad (of ``ori``'s sphere) times
    ``inv_rad`` (k,).  The orientation is taken in the arc's frame (angle along it, angle off it), so the
    straight motion is a segment of R^5 and the distance a segment distance there."""
    along, off, theta = arc_coordinates(ori, ori_a, ori_b)
    y = np.column_stack((tip * inv_mm[:, None], along * inv_rad, off * inv_rad))
    start = np.column_stack((tip_a[None, :] * inv_mm[:, None], np.zeros((tip.shape[0], 2))))
    end = np.column_stack((tip_b[None, :] * inv_mm[:, None], theta * inv_rad, np.zeros(tip.shape[0])))
    return segment_distance(y, start, end)


def kept_keys(keys: KeyPoses, share: float = TOLERANCE_SHARE) -> np.ndarray:
    """(n,) bool: the keys the smooth curve is built through (module docstring, step 1): Douglas-Peucker on each
    stretch between keys that must be passed, in the ``synchronized_excess`` metric, then a kept key within its
    share of a kept neighbour left out where the stretch around it passes (``reduce_kernels``, compiled)."""
    if not reducible(keys):
        return np.ones(keys.n, dtype=bool)
    from .reduce_kernels import kept_keys_kernel
    return kept_keys_kernel(*reduction_metric(keys, share))


def reduction_metric(keys: KeyPoses, share: float = TOLERANCE_SHARE):
    """What ``kept_keys`` measures with: tips (n, 3), unit orientation points (n, d), the inverse tolerance shares
    of tip (1/mm) and orientation (1/rad of those points; inf at keys that must be passed) and the droppable
    keys (n,) bool."""
    free = _droppable(keys)
    tip = np.ascontiguousarray(keys.tip_mm, dtype=float)
    ori, factor = orientation_points(keys, keys.quat)
    with np.errstate(divide="ignore"):
        inv_mm = np.where(free, 1.0 / (share * np.asarray(keys.tolerance_mm, dtype=float)), np.inf)
        inv_rad = np.where(free, 1.0 / (share * np.radians(np.asarray(keys.tolerance_deg, dtype=float)) / factor),
                           np.inf)
    return tip, np.ascontiguousarray(ori, dtype=float), inv_mm, inv_rad, np.ascontiguousarray(free)


def subset_keys(keys: KeyPoses, kept: np.ndarray) -> KeyPoses:
    """The key poses ``kept`` (program axes left out: the smooth interpolators do not read them)."""
    sel = np.flatnonzero(kept)
    pick = lambda a: None if a is None else np.asarray(a)[sel]
    return replace(keys, tip_mm=np.asarray(keys.tip_mm)[sel], quat=np.asarray(keys.quat)[sel],
                   joints=np.asarray(keys.joints)[sel], program=None, tolerance_mm=pick(keys.tolerance_mm),
                   tolerance_deg=pick(keys.tolerance_deg))


def reduce_and_build(build, keys: KeyPoses, options) -> Path:
    """The smooth path of ``build`` for one run, through the kept keys only where the tolerance allows
    (module docstring): ``build(keys, options)`` itself where nothing can be left out, else a ``BlockPieces``
    over the coarse path."""
    kept = kept_keys(keys)
    if kept.all():
        return build(keys, options)
    free = _droppable(keys)
    stretch_of = np.cumsum(kept) - 1                  # stretch (between kept keys) of every key
    rounds = 0
    while True:
        coarse = build(subset_keys(keys, kept), options)
        check = _check(coarse, keys, kept)
        failing = np.unique(stretch_of[check["culprit"]]) if check["culprit"].size else np.zeros(0, dtype=int)
        if not failing.size:
            break
        rounds += 1
        if rounds > MAX_ROUNDS:
            # what still fails keeps every key of its stretch (the interpolator's own construction there)
            kept |= np.isin(stretch_of, failing) & free
            coarse = build(subset_keys(keys, kept), options)
            if kept.all():
                return coarse
            check = _check(coarse, keys, kept)
            break
        kept[check["culprit"]] = True
        stretch_of = np.cumsum(kept) - 1
    report = {"keys": keys.n, "kept": int(kept.sum()), "rounds": rounds, "max_tip_ratio": check["tip_ratio"],
              "max_axis_ratio": check["axis_ratio"], "max_tip_mm": check["tip_mm"], "max_axis_deg": check["axis_deg"],
              "max_polyline_ratio": check["polyline_ratio"], "max_polyline_mm": check["polyline_mm"],
              "max_polyline_deg": check["polyline_deg"]}
    return BlockPieces(coarse, check["t"], kept, report)


def _pose_error(coarse: Path, keys: KeyPoses, u: np.ndarray, target_tip, target_ori, factor):
    """Tip distance (mm) and orientation angle (rad) of the coarse curve at u from the targets (broadcast)."""
    point = coarse(u)
    ori, _ = orientation_points(keys, point.quat)
    return np.linalg.norm(point.tip_mm - target_tip, axis=-1), factor * _angle(ori, target_ori)


def _angle(x, y) -> np.ndarray:
    dot = np.sum(x * y, axis=-1)
    return np.arctan2(np.linalg.norm(x - dot[..., None] * y, axis=-1), dot)


def key_parameters(coarse: Path, keys: KeyPoses, kept: np.ndarray) -> np.ndarray:
    """t_b (n,) of every programmed key on the coarse curve: kept keys their knot, the others the parameter of
    the nearest point (tip and axis, each over its tolerance) within their stretch, made strictly increasing
    with at least a quarter of the chord-proportional spacing between neighbours (module docstring, step 3)."""
    knots = np.asarray(coarse.knots, dtype=float)
    stretch = np.cumsum(kept) - 1
    lo, hi = knots[np.minimum(stretch, knots.size - 2)], knots[np.minimum(stretch + 1, knots.size - 1)]
    tip = np.asarray(keys.tip_mm, dtype=float)
    ori, factor = orientation_points(keys, keys.quat)
    # the chord-proportional parameters: each stretch's knot interval shared by the blocks' combined lengths
    step = np.hypot(np.linalg.norm(np.diff(tip, axis=0), axis=1),
                    factor * _angle(ori[1:], ori[:-1]) * 180.0 / np.pi * _mm_per_deg(keys))
    cum = np.concatenate(([0.0], np.cumsum(np.maximum(step, 1e-12))))
    first_of = np.flatnonzero(kept)
    start_cum = cum[first_of[np.minimum(stretch, first_of.size - 1)]]
    end_cum = cum[first_of[np.minimum(stretch + 1, first_of.size - 1)]]
    frac = np.where(kept, 0.0, (cum - start_cum) / np.where(end_cum > start_cum, end_cum - start_cum, 1.0))
    proportional = np.where(kept, knots[np.minimum(stretch, knots.size - 1)], lo + frac * (hi - lo))
    t = proportional.copy()
    drop = np.flatnonzero(~kept)
    if not drop.size:
        return t
    t[drop] = _nearest(coarse, keys, tip[drop], ori[drop], factor, lo[drop], hi[drop], drop, proportional[drop])
    # strictly increasing: t_b >= t_{b-1} + g_b (g a quarter of the proportional spacing), with room left for the
    # keys after it in the stretch.  With G the running sum of g and C_b = G_b - G_(stretch start), clipped t_b
    # lies in [start + C_b, end - (G_(stretch end) - G_b)], and the pass is a running max of t - C, plus C: it
    # cannot carry over from one stretch to the next (the values of a stretch lie at or above its start knot
    # and those of the one before at or below it)
    g = np.concatenate(([0.0], 0.25 * np.diff(proportional)))
    G = np.cumsum(g)
    start_key = first_of[np.minimum(stretch, first_of.size - 1)]
    end_key = first_of[np.minimum(stretch + 1, first_of.size - 1)]
    C = G - G[start_key]
    low, high = lo + C, hi - (G[end_key] - G)
    td = np.clip(t[drop], low[drop], high[drop])
    t[drop] = np.maximum.accumulate(td - C[drop]) + C[drop]
    return t


def _mm_per_deg(keys: KeyPoses) -> float:
    """How the orientation counts against the tip in the proportional spacing: tolerance ratio (mm per deg)."""
    tol_mm = np.asarray(keys.tolerance_mm, dtype=float)
    tol_deg = np.asarray(keys.tolerance_deg, dtype=float)
    free = (tol_mm > 0) & (tol_deg > 0)
    return float(np.median(tol_mm[free] / tol_deg[free])) if free.any() else 0.1


def orientation_point_rates(keys: KeyPoses, quat: np.ndarray, quat_rate: np.ndarray) -> np.ndarray:
    """d/du of ``orientation_points`` along a curve of unit orientations ``quat`` with derivative ``quat_rate``:
    the tool axis turns at omega x axis (omega = 2 vec(q' q*), world frame); without kinematics the unit
    quaternion's own derivative."""
    if getattr(keys.kinematics, "tool_axis", None) is None:
        return np.asarray(quat_rate, dtype=float)
    from ..geometry.quat import qconj, qmul
    omega = 2.0 * qmul(quat_rate, qconj(quat))[..., :3]
    return np.cross(omega, keys.kinematics.tool_axis(quat))


def _nearest(coarse, keys, tip, ori, factor, lo, hi, rows, guess) -> np.ndarray:
    """The parameter in [lo, hi] of the coarse curve's point nearest each target (tip, ori) in the metric of its
    tolerances (tip mm / tolerance, orientation chord / tolerance): Gauss-Newton from ``guess`` on the residual,
    ``PROJECTION_STEPS`` steps, keeping the best parameter seen."""
    tol_mm = np.asarray(keys.tolerance_mm, dtype=float)[rows]
    tol_rad = np.radians(np.asarray(keys.tolerance_deg, dtype=float)[rows]) / factor
    u = np.clip(guess, lo, hi)
    best, best_cost = u.copy(), np.full(u.shape, np.inf)
    for _ in range(PROJECTION_STEPS + 1):
        p0, p1 = coarse(u), coarse(u, 1)
        o0, _ = orientation_points(keys, p0.quat)
        o1 = orientation_point_rates(keys, p0.quat, p1.quat)
        r_tip, j_tip = (p0.tip_mm - tip) / tol_mm[:, None], p1.tip_mm / tol_mm[:, None]
        r_ori, j_ori = (o0 - ori) / tol_rad[:, None], o1 / tol_rad[:, None]
        cost = np.sum(r_tip * r_tip, axis=1) + np.sum(r_ori * r_ori, axis=1)
        better = cost < best_cost
        best, best_cost = np.where(better, u, best), np.where(better, cost, best_cost)
        num = np.sum(j_tip * r_tip, axis=1) + np.sum(j_ori * r_ori, axis=1)
        den = np.sum(j_tip * j_tip, axis=1) + np.sum(j_ori * j_ori, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(den > 0, -num / den, 0.0)
        u = np.clip(u + np.nan_to_num(step), lo, hi)
    return best


def construction_bulge(tip: np.ndarray, tol_mm: np.ndarray) -> np.ndarray:
    """(n-1,) mm: how far a smooth curve through every programmed key already leaves a block's chord where the
    polyline turns, BULGE_MARGIN c (phi_0 + phi_1) / 16 for a chord c turning by phi_0, phi_1 at its ends over
    the band (a circle through the keys: its sagitta c^2 / 8R = c phi / 8).  The check allows it beside the
    tolerance: it is the interpolating construction's own deviation, which no key kept again would remove."""
    band = BAND_FACTOR * tol_mm
    turn = np.minimum(band_turns(tip, band), 0.5 * np.pi)
    chord = np.linalg.norm(np.diff(tip, axis=0), axis=1)
    return BULGE_MARGIN * chord * (turn[:-1] + turn[1:]) / 16.0


def _check(coarse: Path, keys: KeyPoses, kept: np.ndarray) -> dict:
    """The key parameters t and the check of module docstring step 3: ``culprit`` (the left-out keys to keep
    again, at most one per failing stretch), and the largest errors measured, absolute and over the tolerance."""
    n = keys.n
    t = key_parameters(coarse, keys, kept)
    tip = np.asarray(keys.tip_mm, dtype=float)
    ori, factor = orientation_points(keys, keys.quat)
    tol_mm = np.asarray(keys.tolerance_mm, dtype=float)
    tol_rad = np.radians(np.asarray(keys.tolerance_deg, dtype=float))
    d_tip, d_rad = _pose_error(coarse, keys, t, tip, ori, factor)
    with np.errstate(divide="ignore", invalid="ignore"):
        key_ratio = np.maximum(np.where(d_tip > 0, d_tip / tol_mm, 0.0), np.where(d_rad > 0, d_rad / tol_rad, 0.0))
    key_ratio[kept] = 0.0
    tip_ratio = np.where(kept, 0.0, d_tip / np.where(tol_mm > 0, tol_mm, np.inf))
    axis_ratio = np.where(kept, 0.0, d_rad / np.where(tol_rad > 0, tol_rad, np.inf))

    # the curve between t_b and t_{b+1} against the programmed blocks around block b, for the blocks of stretches
    # with keys left out (elsewhere the curve is the interpolator's own)
    stretch = np.cumsum(kept) - 1
    has_drop = np.bincount(stretch[~kept], minlength=int(stretch[-1]) + 1) > 0
    checked = np.flatnonzero(has_drop[stretch[:-1]])
    s = np.arange(1, SAMPLES_PER_PIECE) / SAMPLES_PER_PIECE
    u = t[checked, None] + s[None, :] * (t[checked + 1] - t[checked])[:, None]           # (m, S)
    point = coarse(u)
    c_ori, _ = orientation_points(keys, point.quat)
    dist_tip = np.full(u.shape, np.inf)
    dist_rad = np.full(u.shape, np.inf)
    for off in range(-POLYLINE_WINDOW, POLYLINE_WINDOW + 1):
        j = np.clip(checked + off, 0, n - 2)
        dist_tip = np.minimum(dist_tip, segment_distance(point.tip_mm, tip[j][:, None], tip[j + 1][:, None]))
        dist_rad = np.minimum(dist_rad, factor * arc_angle(c_ori, ori[j][:, None], ori[j + 1][:, None]))
    block_mm = (np.maximum(tol_mm[:-1], tol_mm[1:]) + construction_bulge(tip, tol_mm))[checked]
    block_rad = np.maximum(tol_rad[:-1], tol_rad[1:])[checked]
    piece_ratio = np.zeros(n - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        piece_ratio[checked] = np.max(np.maximum(np.where(dist_tip > 0, dist_tip / block_mm[:, None], 0.0),
                                                 np.where(dist_rad > 0, dist_rad / block_rad[:, None], 0.0)),
                                      axis=1, initial=0.0)
    # a block's failure is charged to its left-out end keys (a stretch of kept keys only is the interpolator's own)
    charge = np.maximum(key_ratio, 0.0)
    charge[:-1] = np.maximum(charge[:-1], np.where(kept[:-1], 0.0, piece_ratio))
    charge[1:] = np.maximum(charge[1:], np.where(kept[1:], 0.0, piece_ratio))
    charge[kept] = 0.0
    culprit = []
    bad = np.flatnonzero(charge > CHECK_SLACK)
    for st in np.unique(stretch[bad]).tolist():
        rows = bad[stretch[bad] == st]
        culprit.append(int(rows[np.argmax(charge[rows])]))
    return {"t": t, "culprit": np.asarray(culprit, dtype=np.int64),
            "tip_ratio": float(tip_ratio.max(initial=0.0)), "axis_ratio": float(axis_ratio.max(initial=0.0)),
            "tip_mm": float(np.where(kept, 0.0, d_tip).max(initial=0.0)),
            "axis_deg": float(np.degrees(np.where(kept, 0.0, d_rad)).max(initial=0.0)),
            "polyline_ratio": float(piece_ratio.max(initial=0.0)),
            "polyline_mm": float(dist_tip.max(initial=0.0)),
            "polyline_deg": float(np.degrees(dist_rad.max(initial=0.0)))}


__all__ = ["BAND_FACTOR", "REDUCED_INTERPOLATORS", "TOLERANCE_SHARE", "BlockPieces", "arc_angle", "arc_coordinates",
           "band_turns", "construction_bulge", "key_parameters", "kept_keys", "orientation_point_rates",
           "orientation_points", "passable_corners", "reduce_and_build", "reduced_runs", "reducible", "reduction_metric",
           "segment_distance",
           "subset_keys", "synchronized_excess"]
