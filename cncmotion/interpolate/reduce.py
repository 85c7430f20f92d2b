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
3. **The check** (``curve_check``): every programmed key pose b gets the parameter t_b of the point of the coarse
   curve nearest to it (tip distance and tool-axis angle, each relative to its tolerance; kept keys: their
   knot), made strictly increasing; the curve's pose at t_b must be within the key's tolerance (tip mm and
   axis deg).  Then the curve between every two consecutive keys of every block with a tip and an axis
   tolerance (``guarded_blocks``: every block of the run, not only those near left-out keys) must lie within
   the block's own tolerance of the programmed path: the tip of the straight chords of the blocks b - 1, b,
   b + 1, the tool axis of their great-circle arcs, as ``compare`` measures the motion.  The check is dense
   enough to be a guarantee: between two checked points at parameter spacing h a C2 curve leaves their chord
   by at most h^2 M / 8, M the largest |p''| between them, so each piece is checked at N + 1 points with
   M / (8 N^2) <= ``BETWEEN_SHARE`` of the tolerance (M estimated from the curve's second differences at
   ``BASE_SAMPLES`` + 1 points of the piece, times ``CURVATURE_SAFETY``; N at most ``CHECK_SAMPLES`` - 1), and
   the points must lie within 1 - ``BETWEEN_SHARE`` of the tolerance.  A failing piece next to a left-out key
   keeps that key again (the worst of its stretch); a failing piece between two kept keys gets a key
   **inserted** in its middle, on the programmed path: the tip on the block's chord, the tool axis on its
   great-circle arc at the same fraction (``augmented_keys``: the machine's rotary joints for that axis, so
   the orientation is one the machine has), and the coarse path is rebuilt through the kept and the inserted
   keys.  So a long block beside short ones, where an interpolating curve bulges, and a block that turns the
   axis far get keys of their own until the curve holds the band.  At most ``MAX_ROUNDS`` rounds; a run that
   still fails then takes the last resort (``last_resort``): its linear motion, within the tolerance by
   construction (chords, the great-circle axis, corner blends within it).
   **Where the band forces the chords** (the interpolators' option ``band_forced``, default ``chords``): a piece
   that needs a key inserted says that the tolerance band holds the curve onto the programmed chords there (a
   1-4 mm chord of a curve of radius R leaves it by its sagitta c^2 / 8R, more than 0.01 mm already for R below
   200 mm at 4 mm).  A curve through the kept corner key and the inserted one in the chord's middle must turn
   twice between them (an S: it leaves the corner with the tangent between the two chords and meets the middle
   along the chord), so its curvature peaks are higher than those of the chords with corner blends cutting the
   corner by up to the tolerance, and its motion slower under the same limits: on ``bench_optimality``'s
   generated CAM program (keys inserted into most blocks) biarc took 105.4 s and subdivision 106.8 s against
   linear's 100.7 s (3 % more per block in the median).  Measured on the samples there, the curves turned
   about twice as far as the blended chords (the tip's integral of |curvature| over a block: line 151
   13.7 / 13.6 deg biarc / subdivision against linear's 6.7, line 44 25.8 / 28.2 against 13.1) with higher
   peaks (line 155: 6.0 / 5.7 per mm against 0.96, 40.5 / 44.4 deg against 7.5; line 158: 3.1 / 4.6 per mm
   against 1.9).  Such a run therefore takes, as soon as a round would insert a key, its chords with the G2 quintic corner
   blends of ``interpolate.linear`` (``chord_path``): a biarc of infinite radius is a line, and the chords with
   corner blends within the tolerance are the shape a curve held to the band by ever more inserted keys tends
   to, with the turn at each corner spread over as much of the band as its blend can take.  The motion is C2
   where the blends meet the lines (a corner no blend can take within the tolerance is an exact stop, as in
   the linear interpolator), within the tolerance by construction, and the same as linear's for that run.  The
   choice is per run: inside a run the smooth curve and the chords meet at no key with one tangent (the curve
   crosses a key between its two chords, the chords leave it along one of them), so a switch there would be a
   corner.  ``band_forced: keys`` builds the curve through the inserted keys as described above.  On the
   impeller the seven runs of 483 blocks whose curves needed 10 inserted keys each then take their chords too:
   their curves had been 1.3 s slower than linear each, though only 0.3 s of that in the blocks holding the
   inserted keys (most at the long blocks where the feed or the rotary rate per mm changes, lines 125, 248, 288
   of the first: the chords' corner blends pass those faster than the curve).
4. The coarse path is presented with one piece per programmed block (``block_pieces.BlockPieces``, knots t_b;
   inserted keys are coarse knots inside a block's piece), which is what the time law needs.

Corners: ``blocks.corners`` keeps the run-splitting corner rule from cutting runs at tiny blocks' rounded
corners (``passable_corners``, ``reduced_runs``), with this module's ``kept_keys`` and ``band_turns``.

With tolerance 0 (G61, or no tolerances at all: the seeds' examples) nothing is left out and the interpolator's
own path is returned unchanged.  Only tool-tip programs (TCP) and pose-space keys (no kinematics) are reduced:
in a joint program the smooth position curve is in joint space, where the tip tolerance does not apply.
Tool-axis angles use the machine's tool axis (``kinematics.tool_axis``); without kinematics the whole rotation
angle between orientations (an upper bound of the tool axis's angle).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .base import BAND_FORCED, KeyPoses, Path
from .block_pieces import BlockPieces
from .curve_check import block_tolerances, check_curve, guarded_blocks, key_parameters
from .path_distance import arc_angle, arc_coordinates, orientation_points, segment_distance

REDUCED_INTERPOLATORS = ("biarc", "subdivision")   # the smooth interpolators the pipeline reduces for
TOLERANCE_SHARE = 0.5      # share of a key's tolerance its distance from the chord between kept keys may take
MAX_ROUNDS = 10            # check-and-keep-again (or insert) rounds before a run takes the last resort
BAND_FACTOR = 4.0          # the band over which a junction's directions are taken: this many tip tolerances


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
                   tolerance_deg=pick(keys.tolerance_deg), block_tolerance_mm=None, block_tolerance_deg=None)


def reduce_and_build(build, keys: KeyPoses, options) -> Path:
    """The smooth path of ``build`` for one run, held within the path tolerance (module docstring): ``build(keys,
    options)`` itself where nothing is left out and its curve passes the check (or nothing is checked), else a
    ``BlockPieces`` over the coarse path through the kept and the inserted keys, or, where the rounds do not
    bring the curve within the tolerance, the run's linear motion (``last_resort``)."""
    kept = kept_keys(keys)
    guarded = guarded_blocks(keys)
    if kept.all() and not guarded.any():
        return build(keys, options)
    extra_block = np.zeros(0, dtype=np.int64)          # inserted keys: the block each lies in, its fraction there
    extra_w = np.zeros(0)
    rounds = 0
    while True:
        aug, prog, piece_block, frac, (extra_block, extra_w) = augmented_keys(keys, extra_block, extra_w)
        aug_kept = np.ones(aug.n, dtype=bool)
        aug_kept[prog] = kept
        coarse = build(subset_keys(aug, aug_kept), options) if not aug_kept.all() or extra_w.size else (
            build(keys, options))
        check = check_curve(coarse, aug, aug_kept, guarded[piece_block], piece_block, BAND_FACTOR)
        culprit, split = check["culprit"], check["split"]
        if not culprit.size and not split.size:
            break
        rounds += 1
        if rounds > MAX_ROUNDS:
            return last_resort(build, keys, options, check)
        if split.size and keys.program is not None and band_forced(options) == "chords":
            return chord_path(keys, check, split.size, rounds)
        keep_again = np.zeros(aug.n, dtype=bool)
        keep_again[culprit] = True
        kept |= keep_again[prog]
        if split.size:
            # the middle of each failing piece, in its block's fraction (a programmed key's is 0 or 1)
            lo, hi = frac[split], np.where(np.isin(split + 1, prog), 1.0, frac[split + 1])
            extra_block = np.concatenate((extra_block, piece_block[split]))
            extra_w = np.concatenate((extra_w, 0.5 * (lo + hi)))
    if kept.all() and not extra_w.size:
        return coarse
    report = {"keys": keys.n, "kept": int(kept.sum()), "inserted": int(extra_w.size), "rounds": rounds,
              "max_tip_ratio": check["tip_ratio"], "max_axis_ratio": check["axis_ratio"], "max_tip_mm": check["tip_mm"],
              "max_axis_deg": check["axis_deg"], "max_polyline_ratio": check["polyline_ratio"],
              "max_polyline_mm": check["polyline_mm"], "max_polyline_deg": check["polyline_deg"]}
    return BlockPieces(coarse, check["t"][prog], kept, report)


def band_forced(options) -> str:
    """The ``band_forced`` option of the smooth interpolator's ``options`` (its default where they lack it: a plain
    dict from a test or a script, which the builder validates)."""
    return (options or {}).get("band_forced", BAND_FORCED.default)


def chord_path(keys: KeyPoses, check: dict, forced: int, rounds: int) -> Path:
    """The run's chords with G2 corner blends within the tolerance (``interpolate.linear``: the linear
    interpolator's path, one piece per block), where the tolerance band forces the smooth curve onto the chords
    (module docstring, step 3, ``band_forced: chords``); ``report`` says so and how many pieces forced it."""
    from .linear import build_linear
    path = build_linear(keys, {})
    path.report = {"keys": keys.n, "chords": "linear", "forced_pieces": int(forced), "rounds": rounds,
                   "max_polyline_ratio": check["polyline_ratio"]}
    return path


def last_resort(build, keys: KeyPoses, options, check: dict) -> Path:
    """What holds the tolerance for certain where the rounds did not: the run's linear motion (chords, the
    great-circle axis where axis-linear leaves it, corner blends within the tolerance: ``interpolate.linear``),
    one piece per block; without program data (pose keys) the interpolator's curve through every key."""
    if keys.program is None:
        return build(keys, options)
    from .linear import build_linear
    path = build_linear(keys, {})
    path.report = {"keys": keys.n, "last_resort": "linear", "max_polyline_ratio": check["polyline_ratio"]}
    return path


def augmented_keys(keys: KeyPoses, extra_block: np.ndarray, extra_w: np.ndarray):
    """The programmed keys with inserted keys on the programmed path (module docstring, step 3): at fraction w of
    block b, the tool tip on the block's chord and the tool axis on its great-circle arc at the same fraction
    (the machine's rotary joints for that axis nearest the axis-linear ones, ``great_circle``; the orientation
    is theirs).  Returns (augmented ``KeyPoses``, the augmented index of every programmed key (n,), the block of
    every augmented piece, each augmented key's fraction of its block (0 at programmed keys), and the inserted
    keys sorted by block and fraction (block, w))."""
    order = np.lexsort((extra_w, extra_block))
    eb, ew = np.asarray(extra_block, dtype=np.int64)[order], np.asarray(extra_w, dtype=float)[order]
    n, m = keys.n, eb.size
    prog = np.arange(n) + np.searchsorted(eb, np.arange(n), side="left")
    at = eb + 1 + np.arange(m)
    key_block = np.empty(n + m, dtype=np.int64)
    key_block[prog], key_block[at] = np.arange(n), eb
    frac = np.zeros(n + m)
    frac[at] = ew
    tol_mm, tol_deg = block_tolerances(keys)
    if not m:
        return replace(keys, block_tolerance_mm=tol_mm, block_tolerance_deg=tol_deg), prog, key_block[:-1], frac, (eb, ew)
    tip0, tip1 = np.asarray(keys.tip_mm, dtype=float)[eb], np.asarray(keys.tip_mm, dtype=float)[eb + 1]
    tip = tip0 + ew[:, None] * (tip1 - tip0)
    joints = np.asarray(keys.joints, dtype=float)
    j_lin = joints[eb] + ew[:, None] * (joints[eb + 1] - joints[eb])
    kin = keys.kinematics
    if kin is not None and hasattr(kin, "axis_solutions"):
        from .great_circle import rotary_on_great_circle, slerp_axis
        axis = slerp_axis(kin.tool_axis(keys.quat[eb]), kin.tool_axis(keys.quat[eb + 1]), ew)
        rot = rotary_on_great_circle(kin, axis, j_lin[:, kin.rotary_index])
        j_new = kin.inverse_tcp(tip, rot) if keys.tcp else j_lin
        quat = kin.forward(j_new)[1]
    else:
        from ..geometry.quat import qconj, qexp, qlog, qmul
        q0, q1 = np.asarray(keys.quat, dtype=float)[eb], np.asarray(keys.quat, dtype=float)[eb + 1]
        quat = qmul(q0, qexp(ew[:, None] * qlog(qmul(qconj(q0), q1))))
        j_new = j_lin
    from ..geometry.quat import make_signs_consistent
    all_tip, all_quat = np.empty((n + m, 3)), np.empty((n + m, 4))
    all_joints = np.empty((n + m, joints.shape[1]))
    all_tip[prog], all_tip[at] = keys.tip_mm, tip
    all_quat[prog], all_quat[at] = keys.quat, quat
    all_joints[prog], all_joints[at] = joints, j_new
    key_tol = []
    for k_tol, b_tol in ((keys.tolerance_mm, tol_mm), (keys.tolerance_deg, tol_deg)):
        t = np.empty(n + m)
        t[prog], t[at] = np.asarray(k_tol, dtype=float), b_tol[eb]
        key_tol.append(t)
    aug = replace(keys, tip_mm=all_tip, quat=make_signs_consistent(all_quat), joints=all_joints, program=None,
                  tolerance_mm=key_tol[0], tolerance_deg=key_tol[1], block_tolerance_mm=tol_mm[key_block[:-1]],
                  block_tolerance_deg=tol_deg[key_block[:-1]])
    return aug, prog, key_block[:-1], frac, (eb, ew)


__all__ = ["BAND_FACTOR", "REDUCED_INTERPOLATORS", "TOLERANCE_SHARE", "BlockPieces", "arc_angle", "arc_coordinates",
           "augmented_keys", "band_forced", "chord_path", "band_turns", "block_tolerances", "guarded_blocks", "key_parameters", "kept_keys",
           "last_resort", "orientation_points", "reduce_and_build", "reducible", "reduction_metric",
           "segment_distance", "subset_keys", "synchronized_excess"]
