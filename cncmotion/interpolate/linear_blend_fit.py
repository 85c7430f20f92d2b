"""Choosing the linear path's blends: which corners and runs of tiny blocks, and how large within the tolerance.

The construction, the rules and the measurements behind every constant are in ``linear_blend``'s docstring; this
module measures each candidate blend's deviations from the programmed path (``blend_deviations``,
``merged_deviations``), shrinks it until it keeps within the tolerance (``_scaled_to_tolerance``) and returns the
path's ``CornerBlends`` (``corner_blends``).
"""

from __future__ import annotations

import numpy as np

from ..kinematics.base import vector_angle
from ..units import RAD_PER_DEG
from .linear_blend import (BLEND_ACCEPT, BLEND_ROUNDS, BLEND_SAMPLES, BLEND_TARGET, COLLINEAR_COS,
                           LOPSIDED_MAX_FEED_RATIO, LOPSIDED_MAX_ROTARY_RATE, LOPSIDED_MAX_TURN_DEG, MAX_FRACTION,
                           MAX_LENGTH_RATIO, MAX_SIDE_RATIO, MAX_TURN_DEG, MERGE_MAX_BLOCKS, MERGE_MAX_TOLERANCES,
                           MERGE_SAMPLES, MERGE_SIDE_SHARE, MIN_FRACTION, MIN_SCALE, REFINE_POINTS, REFINE_ROUNDS,
                           CornerBlends, bezier, control_points, merged_control_points, no_blends)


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
        axis_dev = np.degrees(vector_angle(axis_b, axis_l))
        return tip_dev.reshape(k, m), axis_dev.reshape(k, m)

    half = np.linspace(0.0, 1.0, (samples + 1) // 2)
    knot = (before / span)[:, None]
    t = np.concatenate((knot * half[None], knot + (1.0 - knot) * half[None, 1:]), axis=1)
    devs = deviation(t)
    out = []
    rows = np.arange(k)
    for which in range(2):
        dev = devs[which]
        i = np.argmax(dev, axis=1)
        at = t[rows, i]
        width = np.maximum(t[rows, np.minimum(i + 1, t.shape[1] - 1)] - at, at - t[rows, np.maximum(i - 1, 0)])
        out.append(_refined_maximum(lambda tr: deviation(tr)[which], dev[rows, i], at, width))
    return out[0], out[1]


def _refined_maximum(deviation, best, at, width):
    """The largest deviation (k,) near ``at`` (k,): ``deviation(t)`` ((k, m) -> (k, m)) taken ``REFINE_ROUNDS``
    times at ``REFINE_POINTS`` points within ``width`` of the largest so far (``best`` at ``at`` to begin with),
    each round narrowing the width by (REFINE_POINTS - 1) / 2."""
    rows = np.arange(best.shape[0])
    local = np.linspace(-1.0, 1.0, REFINE_POINTS)
    for _ in range(REFINE_ROUNDS):
        tr = np.clip(at[:, None] + width[:, None] * local[None], 0.0, 1.0)
        d = deviation(tr)
        j = np.argmax(d, axis=1)
        better = d[rows, j] > best
        best, at = np.where(better, d[rows, j], best), np.where(better, tr[rows, j], at)
        width = 2.0 * width / (REFINE_POINTS - 1)
    return best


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
        blend = bezier(control[rows], t.reshape(-1), 0)
        line = _merged_unblended(points, first, count, before, after, share_in, share_out, t).reshape(-1, 6)
        tip_b, axis_b = pose(blend)
        tip_l, axis_l = pose(line)
        seg = np.full(k * m, np.inf)
        for j in range(MERGE_MAX_BLOCKS + 2):
            blk = np.minimum(first - 1 + j, first + count)[rows]
            seg = np.minimum(seg, _segment_distance(blend[:, :3], points[blk, :3], points[blk + 1, :3]))
        tip_dev = np.where(geometric[rows], seg, np.linalg.norm(tip_b - tip_l, axis=1))
        axis_dev = np.degrees(vector_angle(axis_b, axis_l))
        return tip_dev.reshape(k, m), axis_dev.reshape(k, m), blend.reshape(k, m, 6)

    tip_dev, axis_dev, blend = deviation(t)
    out = []
    rows = np.arange(k)
    step = 1.0 / (MERGE_SAMPLES - 1)
    for which, dev in enumerate((tip_dev, axis_dev)):
        i = np.argmax(dev, axis=1)
        out.append(_refined_maximum(lambda tr: deviation(tr)[which], dev[rows, i], t[rows, i], np.full(k, step)))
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


__all__ = ["blend_deviations", "corner_blends", "initial_fractions", "merged_blends", "merged_deviations"]
