"""Where a smooth G93 run's blocks end: at the places along the path where the linear path's blocks end.

Under G93 (inverse time) each block takes 1/F minutes, so its feed is its own piece's length times F
(``blocks.segment.programmed_feed_rate``, the time law's ``block_feed``): with one F over blocks of different
lengths, as the impeller's CAM output writes (F159 over 0.5-2.4 mm blocks, F636 over 0.1-0.3 mm ones), the
programmed speed jumps at every junction by the ratio of the two lengths, and the time law must make each jump
within the slower block's feed on its side (a ramp of one FIR filter length after the junction, or before it).
The linear interpolator's blocks do not end at the programmed keys: a corner blend (``linear_blend``) is split
at u = k, the middle of its parameter, and as both fractions are cut to about the same X Y Z length from both
blocks, the split lies on the longer block's side (0.031-0.035 mm past the key at the impeller's 1.0 / 1.5 mm
blocks of lines 4163-4167, for blends that cut the corner by 0.01 mm): a short block's piece is longer than its
chord and a long one's shorter, and the G93 speed jumps are smaller (there 2.82 / 3.79 mm/s against the
chords' 2.64 / 3.98).  A smooth curve cut at the keys has the programmed jumps: on that 32-block run (lines
4150-4181) biarc took 23 ms and subdivision 8 ms longer than linear, and the fastest FIR filter for its chain was
41 periods against linear's 21, every one of the 30 feed jumps of the run costing 2-12 ms more.

``linear_split_knots`` moves each inner block end of such a run (G93, a tip and an axis tolerance above 0 on
both sides, both blocks longer than ``MIN_LENGTH_TOLERANCES`` tip tolerances) along the smooth curve by the
linear path's offset there: the signed distance, along the curve's tangent, from the programmed key to the
linear path's block end; only where the linear path's blocks make the speed jump there smaller than the
programmed one (their lengths, summed at ``LENGTH_POINTS`` points each, times the blocks' F).  On LinuxCNC's
boat demo (Hermle output: G93 with F written per block for a nearly constant feed) moving every end the linear
path moves made biarc 0.39 s and subdivision 0.76 s slower (604.510 / 605.969 s against 604.117 / 605.208 s;
linear 608.857 s), as the linear path's splits there make jumps where the program has none; with the rule
biarc takes 604.148 s.  The curve itself is unchanged (so is every tolerance check of ``reduce``); only the
parameters t_b where the time law changes block (its feed, its per-block account) move, by at most
``MAX_SHIFT_SHARE`` of the piece they move into, and a block's end stays on the curve within the tolerance of
the programmed path, as the linear path's does (``block_pieces`` module docstring: a block's end is then not
the key pose exactly).  Tiny blocks (CAM output like the boat's 0.007 mm blocks, which the linear path merges
into one blend of their neighbours and the smooth curve mostly leaves out) keep their ends, and so do the keys
of tolerance 0 (G61), where the linear path has no blend: a run under G61 or tolerance 0, or under G94, is
returned as it is.

Measured (xyzac-trt, 0.01 mm / 0.1 deg, samples at 1 ms against linear's): the impeller's 32-block run of lines
4150-4181 biarc +23 -> -13, subdivision +8 -> +3; its 95-block run of lines 3833-3927 biarc +61 -> +1,
subdivision +105 -> +61; the whole impeller (with the one-block runs of ``blocks.segment.split_runs``) biarc
1,245,669 -> 1,244,991, subdivision 1,245,658 -> 1,245,273 against linear's 1,244,980.  What is left there: 49
samples at line 3506, a G0 between rests that the linear path also plans alone, where the time law's choice of
its filter length (``timelaw.plan.fastest_fir``) flips between 102 and 61 periods on differences of 1e-11 in
the joints' jets (the inverse kinematics seeded at the path's own start), and subdivision's curvature at the
F636 -> F159 junctions (line 3897: its joint-space curvature caps the speed at 4.1 mm/s in the last 17 grid
points of the 3.6 mm block, biarc's and linear's not).
"""

from __future__ import annotations

import numpy as np

from .base import Path
from .block_pieces import BlockPieces

MIN_LENGTH_TOLERANCES = 5.0   # blocks at most this many tip tolerances long keep their ends (linear_blend's tiny)
LENGTH_POINTS = 17            # points per block at which the linear path's piece lengths are summed
MAX_SHIFT_SHARE = 0.45        # a block end moves by at most this share of the piece it moves into (its parameter)


def linear_split_knots(path: Path, keys, g93: bool) -> Path:
    """``path`` (a smooth run's path, one piece per block, maybe a ``BlockPieces``) with its inner block ends
    moved to where the linear path's blocks end (module docstring); ``path`` itself where nothing moves."""
    if not g93 or keys.program is None or keys.n < 3 or keys.tolerance_mm is None or keys.tolerance_deg is None:
        return path
    if getattr(path, "report", None) and ("chords" in path.report or "last_resort" in path.report):
        return path                                       # the run's linear path already
    tol_mm = np.asarray(keys.tolerance_mm, dtype=float)
    tol_deg = np.asarray(keys.tolerance_deg, dtype=float)
    tip = np.asarray(keys.tip_mm, dtype=float)
    length = np.linalg.norm(np.diff(tip, axis=0), axis=1)          # (n - 1,) block chords
    k = np.arange(1, keys.n - 1)
    movable = ((tol_mm[k] > 0) & (tol_deg[k] > 0) & (np.minimum(length[k - 1], length[k])
                                                      > MIN_LENGTH_TOLERANCES * tol_mm[k]))
    if not movable.any() or keys.block_feed_rate is None:
        return path
    from .linear import build_linear
    linear = build_linear(keys, {})
    lin_knots = np.asarray(linear.knots, dtype=float)
    lin_end = linear(lin_knots[k]).tip_mm                           # the linear path's block ends
    # only where the linear path's blocks make the G93 speed jump smaller than the programmed one
    w = np.linspace(0.0, 1.0, LENGTH_POINTS)
    u = (lin_knots[:-1, None] + w[None, :] * np.diff(lin_knots)[:, None]).ravel()
    pts = linear(u).tip_mm.reshape(keys.n - 1, LENGTH_POINTS, 3)
    lin_length = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
    programmed = np.asarray(keys.block_feed_rate, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        planned = programmed * lin_length / length
        jump_programmed = np.maximum(programmed[k - 1], programmed[k]) / np.minimum(programmed[k - 1], programmed[k])
        jump_linear = np.maximum(planned[k - 1], planned[k]) / np.minimum(planned[k - 1], planned[k])
    movable &= jump_linear < jump_programmed
    if not movable.any():
        return path
    inner = path.inner if isinstance(path, BlockPieces) else path
    knots = np.asarray(path.knots, dtype=float).copy()
    t = knots[k]
    first = inner(t, 1).tip_mm                                      # d tip / du of the smooth curve there
    speed = np.linalg.norm(first, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        tangent = first / speed[:, None]
        shift = np.sum((lin_end - tip[k]) * tangent, axis=1) / speed
    width = np.diff(knots)
    shift = np.where(movable & np.isfinite(shift), np.clip(shift, -MAX_SHIFT_SHARE * width[k - 1],
                                                           MAX_SHIFT_SHARE * width[k]), 0.0)
    if not np.any(shift):
        return path
    knots[k] = t + shift
    kept = path.kept if isinstance(path, BlockPieces) else np.ones(keys.n, dtype=bool)
    report = dict(getattr(path, "report", None) or {})
    report["g93_split_moved"] = int(np.count_nonzero(shift))
    return BlockPieces(inner, knots, kept, report)


__all__ = ["MAX_SHIFT_SHARE", "MIN_LENGTH_TOLERANCES", "linear_split_knots"]
