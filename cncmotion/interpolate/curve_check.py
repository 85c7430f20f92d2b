"""The check that holds a smooth curve to the programmed path (step 3 of ``reduce``'s module docstring, which
says what is checked, how densely and why): the parameters of the programmed keys on the curve, their distances
from it, and the curve between every two keys against the programmed chords and great-circle axis arcs."""

from __future__ import annotations

import numpy as np

from .base import KeyPoses, Path
from .path_distance import _angle, arc_angle, orientation_point_rates, orientation_points, segment_distance

BASE_SAMPLES = 8           # intervals of a piece over which the curve's second differences are estimated
CHECK_SAMPLES = 257        # at most this many curve points per piece checked against the programmed path
BETWEEN_SHARE = 0.1        # share of the tolerance left for the curve between two checked points
CURVATURE_SAFETY = 4.0     # on the estimated |p''| (2 on the spacing): the estimate is from 9 points only
PROJECTION_STEPS = 4       # Gauss-Newton steps from the chord-proportional parameter to a key's nearest point
CHECK_SLACK = 1.0 + 1e-9   # rounding allowed on the tolerance in the check
POLYLINE_WINDOW = 1        # programmed blocks either side of a block that its curve piece is measured against


def guarded_blocks(keys: KeyPoses) -> np.ndarray:
    """(n - 1,) bool: the blocks whose curve piece is checked against the programmed polyline and great circle
    (``reduce`` module docstring, step 3): a tip and an axis tolerance above 0 (the block's own, else the larger of its keys'),
    in a tool-tip program or in pose space (a joint program's smooth curve is in joint space)."""
    n = keys.n
    if n < 2 or not (keys.tcp or keys.kinematics is None):
        return np.zeros(max(n - 1, 0), dtype=bool)
    tol_mm, tol_deg = block_tolerances(keys)
    return (tol_mm > 0) & (tol_deg > 0)


def block_tolerances(keys: KeyPoses) -> tuple[np.ndarray, np.ndarray]:
    """(n - 1,) tip mm and axis deg tolerance of each block: ``KeyPoses.block_tolerance_*``, else the larger of its
    two keys' (0 without tolerances)."""
    n1 = max(keys.n - 1, 0)
    out = []
    for block_tol, key_tol in ((keys.block_tolerance_mm, keys.tolerance_mm),
                               (keys.block_tolerance_deg, keys.tolerance_deg)):
        if block_tol is not None:
            out.append(np.asarray(block_tol, dtype=float))
        elif key_tol is not None:
            key_tol = np.asarray(key_tol, dtype=float)
            out.append(np.maximum(key_tol[:-1], key_tol[1:]))
        else:
            out.append(np.zeros(n1))
    return out[0], out[1]


def _pose_error(coarse: Path, keys: KeyPoses, u: np.ndarray, target_tip, target_ori, factor):
    """Tip distance (mm) and orientation angle (rad) of the coarse curve at u from the targets (broadcast)."""
    point = coarse(u)
    ori, _ = orientation_points(keys, point.quat)
    return np.linalg.norm(point.tip_mm - target_tip, axis=-1), factor * _angle(ori, target_ori)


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


def check_parameters(coarse: Path, keys: KeyPoses, t: np.ndarray, pieces: np.ndarray, tol_mm: np.ndarray,
                     tol_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The parameters (k,) at which pieces ``pieces`` (m,) of the curve (piece i: [t_i, t_{i+1}]) are checked and
    the row of ``pieces`` each belongs to (k,): N + 1 points a piece, dense enough for the bound of ``reduce``'s module
    docstring, step 3: from the curve's second differences at ``BASE_SAMPLES`` + 1 points, an estimate M of
    |p''| (tip mm, tool axis rad, per unit of the piece's parameter squared, times ``CURVATURE_SAFETY``), and N
    so that M / (8 N^2) <= ``BETWEEN_SHARE`` of the tolerance (at least ``BASE_SAMPLES``, at most
    ``CHECK_SAMPLES`` - 1)."""
    base = np.linspace(0.0, 1.0, BASE_SAMPLES + 1)
    lo, span = t[pieces], t[pieces + 1] - t[pieces]
    point = coarse(lo[:, None] + base[None, :] * span[:, None])
    ori, factor = orientation_points(keys, point.quat)
    h2 = (1.0 / BASE_SAMPLES) ** 2
    d2_tip = np.linalg.norm(np.diff(point.tip_mm, 2, axis=1), axis=-1).max(axis=1) / h2
    d2_ori = factor * np.linalg.norm(np.diff(ori, 2, axis=1), axis=-1).max(axis=1) / h2
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.maximum(d2_tip / (8.0 * BETWEEN_SHARE * tol_mm), d2_ori / (8.0 * BETWEEN_SHARE * tol_rad))
    n = np.ceil(np.sqrt(CURVATURE_SAFETY * np.nan_to_num(need, nan=np.inf, posinf=1e12)))
    n = np.clip(n, BASE_SAMPLES, CHECK_SAMPLES - 1).astype(np.int64)
    row = np.repeat(np.arange(pieces.size), n + 1)
    first = np.concatenate(([0], np.cumsum(n + 1)[:-1]))
    frac = (np.arange(row.size) - first[row]) / n[row]
    return lo[row] + frac * span[row], row


def check_curve(coarse: Path, keys: KeyPoses, kept: np.ndarray, guarded: np.ndarray, piece_block: np.ndarray,
                band_factor: float) -> dict:
    """The key parameters t and the check (``reduce`` module docstring, step 3) over the (augmented) keys: ``culprit`` (the
    left-out keys to keep again, at most one per failing stretch), ``split`` (failing pieces between two kept
    keys, to get a key inserted), and the largest errors measured, absolute and over the tolerance."""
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

    # the curve between t_i and t_{i+1} against the programmed blocks around piece i (straight tip chords and
    # great-circle axis arcs), for every guarded piece, at the block's own tolerance
    piece_mm, piece_deg = block_tolerances(keys)
    piece_rad = np.radians(piece_deg)
    checked = np.flatnonzero(guarded)
    piece_ratio = np.zeros(n - 1)
    dist_tip = dist_rad = np.zeros(0)
    if checked.size:
        u, row = check_parameters(coarse, keys, t, checked, piece_mm[checked], piece_rad[checked])
        point = coarse(u)
        c_ori, _ = orientation_points(keys, point.quat)
        dist_tip = np.full(u.shape, np.inf)
        dist_rad = np.full(u.shape, np.inf)
        for off in range(-POLYLINE_WINDOW, POLYLINE_WINDOW + 1):
            j = np.clip(checked[row] + off, 0, n - 2)
            dist_tip = np.minimum(dist_tip, segment_distance(point.tip_mm, tip[j], tip[j + 1]))
            dist_rad = np.minimum(dist_rad, factor * arc_angle(c_ori, ori[j], ori[j + 1]))
        allowed = 1.0 - BETWEEN_SHARE
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.maximum(dist_tip / (allowed * piece_mm[checked[row]]),
                               dist_rad / (allowed * piece_rad[checked[row]]))
        np.maximum.at(piece_ratio, checked[row], ratio)
    # a failing piece of a block longer than the band, or between two kept keys, gets a key inserted; that of a
    # tiny block (within the band) is charged to its left-out end keys
    block_chord = np.bincount(piece_block, weights=np.linalg.norm(np.diff(tip, axis=0), axis=1))[piece_block]
    split_it = (piece_ratio > CHECK_SLACK) & ((block_chord > band_factor * piece_mm) | (kept[:-1] & kept[1:]))
    tiny_ratio = np.where(split_it, 0.0, piece_ratio)
    charge = np.maximum(key_ratio, 0.0)
    charge[:-1] = np.maximum(charge[:-1], np.where(kept[:-1], 0.0, tiny_ratio))
    charge[1:] = np.maximum(charge[1:], np.where(kept[1:], 0.0, tiny_ratio))
    charge[kept] = 0.0
    stretch = np.cumsum(kept) - 1
    culprit = []
    bad = np.flatnonzero(charge > CHECK_SLACK)
    for st in np.unique(stretch[bad]).tolist():
        rows = bad[stretch[bad] == st]
        culprit.append(int(rows[np.argmax(charge[rows])]))
    split = np.flatnonzero(split_it)
    return {"t": t, "culprit": np.asarray(culprit, dtype=np.int64), "split": split.astype(np.int64),
            "tip_ratio": float(tip_ratio.max(initial=0.0)), "axis_ratio": float(axis_ratio.max(initial=0.0)),
            "tip_mm": float(np.where(kept, 0.0, d_tip).max(initial=0.0)),
            "axis_deg": float(np.degrees(np.where(kept, 0.0, d_rad)).max(initial=0.0)),
            "polyline_ratio": float(piece_ratio.max(initial=0.0)),
            "polyline_mm": float(dist_tip.max(initial=0.0)),
            "polyline_deg": float(np.degrees(dist_rad.max(initial=0.0)))}


__all__ = ["BETWEEN_SHARE", "CHECK_SAMPLES", "block_tolerances", "check_curve", "check_parameters", "guarded_blocks",
           "key_parameters"]
