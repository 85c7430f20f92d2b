"""Measures that hold one joint stream against another, as pure functions on arrays (figures: ``plots``).

Every stream is sampled at a fixed period: ``t_s`` (m,), ``joints`` (m, nj) in internal units (mm, rad).
Derivatives are backward differences at the period, exactly what a controller that consumes one sample
per servo tick sees: v_k = (x_k - x_{k-1}) / T, a = dv / T, j = da / T.  Figures and the table are in
output units (mm, deg) and seconds.

The measures (``stream_metrics``):

* ``cycle_time_s``: motion time, from the last sample still at the start pose to the first sample already at
  the final pose (a recorded stream's rest ticks at either end do not count).
* per joint: max |v|, |a|, |j| and their ratios to the machine's limits.
* junction jumps: per joint, the largest difference between the one-sided linear extrapolations of the
  sampled velocity (and acceleration) to a block change (``junction_jumps``).  A smooth motion has
  velocity jumps of the order jmax T^2; a corner passed without stopping, one of the order of the velocity.
* tool-tip deviation (mm, max and RMS over the samples of feed moves): distance of the realized tool tip
  from the programmed path (nearest point of the whole path): straight blocks are the chords between their
  end points, arcs (G2 / G3) the programmed arc cut into pieces within ``ARC_SAGITTA_MM`` of it
  (``reference_path``; the deviation so carries up to that much of the reference's own error).
* tool-axis deviation (deg, max over the samples of feed moves): angle of the realized tool axis from
  the programmed orientations' great-circle path (the arcs between consecutive key tool axes, along an arc
  block those at its pieces' ends; nearest point of the whole path).  Rapids (G0) do not cut and are left
  out of both.  Axis-linear motion (the linear interpolator, LinuxCNC) departs from the great circle by
  itself: its rotary axes move linearly, its tool axis does not follow the great-circle arc.
* both against the path tolerance in effect (``tolerance_ratios``): the largest deviation / tolerance of
  the sample's block (G64 P, the machine's default, 0 under G61), and the source line where it is.
* (``cncmotion compare`` adds, for its own streams, the largest angle between the interpolated
  orientation's tool axis and the one the joints realize: ``realized_axis_deviation_deg``.)
* feed: the program-axis speed (X Y Z path, or rotary deg/s for rotary-only blocks, LinuxCNC's feed rule)
  against the programmed F of the block being executed: max and mean of speed / F over the samples with a
  programmed feed.  Under G93 (inverse time) the block's feed is its length times F per minute: the length
  the time law gave the block on cncmotion's own (possibly smoothed) path, the chord's for a recorded stream.

Beside them, the per-block time account (``block_time_account``): each motion block's programmed time
(length / F, 1 / F under G93) against the time its samples take, and the time lost.

The nearest-point searches are exact against every segment for short paths (``BRUTE_FORCE_SEGMENTS``);
longer ones use a k-d tree over points spread along the path (at most ``DENSE_POINTS``) and then the
exact distance to the segments those points belong to and their neighbours, searching more points where
those cannot hold the nearest tip segment (``_tree_nearest``: exact but for samples far from a path dense
with points); the exact distances of every sample's candidates are one compiled loop (``_nearest_candidate``).
"""

from __future__ import annotations

import math

import numpy as np

from .differences import backward_differences
from .errors import CncMotionError
from .jit import kernel
from .units import DEG_PER_RAD


# Upper bound of the points spread along a path for the nearest-point searches.
DENSE_POINTS = 400_000

# Nearest dense points examined per sample, at first and at most (``_tree_nearest``).
NEAREST_K = 6
NEAREST_K_MAX = 384
NEAREST_CHUNK = 131072   # samples searched at once (bounds the candidate arrays)

# Up to this many segments every sample is measured against every segment (exact, no tree).
BRUTE_FORCE_SEGMENTS = 64

# A joint counts as moving when it changes by more than this (internal units) between samples.
REST_TOL = 1e-9


# ------------------------------------------------------------------------------------------------
# Joint-stream measures
# ------------------------------------------------------------------------------------------------

def motion_time_s(values: np.ndarray, period_s: float, tol: float = REST_TOL) -> float:
    """Time from the last sample at the start pose to the first sample at the final pose."""
    values = np.asarray(values, dtype=float)
    if values.shape[0] < 2:
        return 0.0
    off_start = np.flatnonzero(np.any(np.abs(values - values[0]) > tol, axis=1))
    off_end = np.flatnonzero(np.any(np.abs(values - values[-1]) > tol, axis=1))
    if not off_start.size:
        return 0.0
    k0 = off_start[0] - 1
    k1 = off_end[-1] + 1
    return float((k1 - k0) * period_s)


def _abs_max(x: np.ndarray, nj: int) -> np.ndarray:
    return np.max(np.abs(x), axis=0) if x.shape[0] else np.zeros(nj)


def joint_peaks(values: np.ndarray, period_s: float, vmax, amax, jmax) -> dict:
    """Per joint max |v|, |a|, |j| (units of ``values`` per s, s^2, s^3) and their ratios to the limits."""
    values = np.asarray(values, dtype=float)
    nj = values.shape[1]
    v, a, j = backward_differences(values, period_s)
    out = {}
    for name, d, limit in (("v", v, vmax), ("a", a, amax), ("j", j, jmax)):
        peak = _abs_max(d, nj)
        limit = np.broadcast_to(np.asarray(limit, dtype=float), (nj,))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(limit > 0, peak / limit, np.nan)
        out[f"{name}_max"] = peak
        out[f"{name}_ratio"] = ratio
    return out


def junction_samples(block: np.ndarray) -> np.ndarray:
    """Sample indices k where block[k] differs from block[k - 1] (the first sample of a new block)."""
    block = np.asarray(block)
    return np.flatnonzero(block[1:] != block[:-1]) + 1


def junction_jumps(values: np.ndarray, period_s: float, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest velocity and acceleration jumps (per joint) at block changes.

    The junction lies between samples k - 1 and k (``junction_samples``); its jump is measured at the middle
    of that interval, t* = t_k - T/2, as the difference of two one-sided linear extrapolations to t*: from
    the two last sampled values wholly before the junction and from the two first wholly after it (the
    backward differences that straddle the junction are left out).  The slope of each side is so removed:

    * a discontinuity shows in full wherever it falls between the samples;
    * velocity: where the acceleration is continuous and the jerk bounded by J, the jump measured is at most
      2 J T^2 (each side's extrapolation error is a second difference, J T^2); an acceleration step da at
      the junction adds at most |da| T / 2;
    * acceleration: where the jerk is bounded by J it is at most 6 J T (each side extrapolates 1.5 T from
      values 1 T apart: 3 J T), 0 where the jerk is constant on both sides.

    Junctions without both stencils inside the stream (within 3 samples of its ends, or 4 for the
    acceleration) are left out.  Blocks shorter than the stencil put neighbouring junctions in it; the
    measure then still says how far the motion is from smooth over those few samples.
    """
    values = np.asarray(values, dtype=float)
    nj = values.shape[1]
    v, a, _ = backward_differences(values, period_s)
    ks = junction_samples(block)
    # v[i] is centred at t_i + T/2: before the junction v[k-3] (t* - 2T), v[k-2] (t* - T); after v[k] (t* + T),
    # v[k+1] (t* + 2T).  a[i] is centred at t_{i+1}: a[k-4] (t* - 2.5T), a[k-3] (t* - 1.5T); a[k] (t* + 1.5T),
    # a[k+1] (t* + 2.5T).
    out = []
    for d, (b2, b1, f1, f2), reach in ((v, (-3, -2, 0, 1), 1.0), (a, (-4, -3, 0, 1), 1.5)):
        k = ks[(ks + b2 >= 0) & (ks + f2 < d.shape[0])]
        if not k.size:
            out.append(np.zeros(nj))
            continue
        before = d[k + b1] + reach * (d[k + b1] - d[k + b2])
        after = d[k + f1] - reach * (d[k + f2] - d[k + f1])
        out.append(np.max(np.abs(after - before), axis=0))
    return out[0], out[1]


# ------------------------------------------------------------------------------------------------
# Geometric deviations
# ------------------------------------------------------------------------------------------------

def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle (rad) between unit vectors, accurate for small angles."""
    return 2.0 * np.arctan2(np.linalg.norm(u - v, axis=-1), np.linalg.norm(u + v, axis=-1))


@kernel
def _segment_distance1(p, a, b):
    """Euclidean distance of point p (3,) from the segment [a, b]."""
    ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    pa0, pa1, pa2 = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    den = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
    t = (pa0 * ab0 + pa1 * ab1 + pa2 * ab2) / den if den > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    d0, d1, d2 = pa0 - t * ab0, pa1 - t * ab1, pa2 - t * ab2
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@kernel
def _angle1(u0, u1, u2, v0, v1, v2):
    d0, d1, d2 = u0 - v0, u1 - v1, u2 - v2
    s0, s1, s2 = u0 + v0, u1 + v1, u2 + v2
    return 2.0 * math.atan2(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2), math.sqrt(s0 * s0 + s1 * s1 + s2 * s2))


@kernel
def _arc_distance1(p, a, b):
    """Angle (rad) of unit vector p (3,) from the shorter great-circle arc between unit a and b: the angle to
    the arc's plane where p's foot lies between a and b, else the angle to the nearer end."""
    end = min(_angle1(p[0], p[1], p[2], a[0], a[1], a[2]), _angle1(p[0], p[1], p[2], b[0], b[1], b[2]))
    n0, n1, n2 = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not nn > 1e-15:
        return end
    n0, n1, n2 = n0 / nn, n1 / nn, n2 / nn
    pn = p[0] * n0 + p[1] * n1 + p[2] * n2
    f0, f1, f2 = p[0] - pn * n0, p[1] - pn * n1, p[2] - pn * n2
    # foot between a and b: (a x foot) . n >= 0 and (foot x b) . n >= 0
    after_a = (a[1] * f2 - a[2] * f1) * n0 + (a[2] * f0 - a[0] * f2) * n1 + (a[0] * f1 - a[1] * f0) * n2
    before_b = (f1 * b[2] - f2 * b[1]) * n0 + (f2 * b[0] - f0 * b[2]) * n1 + (f0 * b[1] - f1 * b[0]) * n2
    if after_a >= 0 and before_b >= 0:
        return min(math.asin(min(abs(pn), 1.0)), end)
    return end


@kernel
def _nearest_candidate_loop(p, a, b, cand, spherical):
    m, k = cand.shape
    best_d = np.empty(m)
    best_s = np.empty(m, dtype=np.int64)
    for i in range(m):
        for j in range(k):
            c = cand[i, j]
            d = _arc_distance1(p[i], a[c], b[c]) if spherical else _segment_distance1(p[i], a[c], b[c])
            if j == 0 or d < best_d[i]:
                best_d[i], best_s[i] = d, c
    return best_d, best_s


def _rank_segments(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances (m, n) of points p (m, 3) from segments [a, b] (n, 3) by matrix products."""
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    pa = p @ ab.T - np.einsum("ij,ij->i", a, ab)[None]               # (p - a) . ab
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.where(den > 0, pa / np.where(den > 0, den, 1.0), 0.0), 0.0, 1.0)
    pp = np.einsum("ij,ij->i", p, p)[:, None]
    aa = np.einsum("ij,ij->i", a, a)[None]
    # |p - a - t ab|^2 = |p - a|^2 - 2 t (p - a).ab + t^2 |ab|^2
    return pp - 2.0 * (p @ a.T) + aa - 2.0 * t * pa + t * t * den[None]


def _rank_arcs(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A monotone stand-in (m, n) for the angle of unit p (m, 3) from the great-circle arcs [a, b] (n, 3)."""
    n = np.cross(a, b)
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(nn > 1e-15, n / np.where(nn > 0, nn, 1.0), 0.0)
    pn = np.abs(p @ n.T)
    # inside the arc's wedge: p . (n x a) >= 0 and p . (b x n) >= 0 (foot of p between a and b)
    inside = (p @ np.cross(n, a).T >= 0) & (p @ np.cross(b, n).T >= 0) & (nn[:, 0] > 1e-15)[None]
    # outside: the nearer end, 1 - cos of its angle; inside: 1 - cos of the angle to the plane
    end = 1.0 - np.maximum(p @ a.T, p @ b.T)
    plane = 1.0 - np.sqrt(np.maximum(1.0 - pn * pn, 0.0))
    return np.where(inside, np.minimum(plane, end), end)


def _dense_path(vertices: np.ndarray, spherical: bool) -> tuple[np.ndarray, np.ndarray]:
    """Points spread along each segment (at most ``DENSE_POINTS``) and the segment of each point."""
    a, b = vertices[:-1], vertices[1:]
    lengths = _angle(a, b) if spherical else np.linalg.norm(b - a, axis=1)
    total = float(np.sum(lengths))
    n_seg = a.shape[0]
    budget = max(DENSE_POINTS - n_seg, n_seg)
    spacing = total / budget if total > 0 else 1.0
    pieces = np.maximum(1, np.ceil(lengths / spacing).astype(np.int64))
    seg = np.repeat(np.arange(n_seg), pieces)
    start = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    frac = (np.arange(seg.size) - start[seg]) / pieces[seg]
    pts = a[seg] + frac[:, None] * (b[seg] - a[seg])
    if spherical:
        norm = np.linalg.norm(pts, axis=1, keepdims=True)
        pts = pts / np.where(norm > 0, norm, 1.0)
    pts = np.concatenate((pts, vertices[-1:]))
    seg = np.concatenate((seg, [n_seg - 1]))
    return pts, seg


def nearest_path_distance(samples: np.ndarray, vertices: np.ndarray, spherical: bool = False,
                          return_segment: bool = False):
    """Distance of each sample from the polyline through ``vertices`` (mm; or rad on the unit sphere).

    ``spherical``: samples and vertices are unit vectors and the path is the great-circle arcs between
    consecutive vertices.  With ``return_segment`` also the index of the nearest segment of each sample.
    """
    from scipy.spatial import cKDTree

    samples = np.asarray(samples, dtype=float)
    vertices = np.asarray(vertices, dtype=float)
    if vertices.shape[0] == 1:
        d = _angle(samples, vertices[0]) if spherical else np.linalg.norm(samples - vertices[0], axis=1)
        return (d, np.zeros(samples.shape[0], dtype=int)) if return_segment else d
    n_seg = vertices.shape[0] - 1
    if n_seg <= BRUTE_FORCE_SEGMENTS:
        # few segments: every sample against every segment, in chunks of bounded memory; candidates ranked
        # by a matrix-product form of the distance (rounding ~1e-8 near zero), the best two then measured
        # exactly
        best_d = np.empty(samples.shape[0])
        best_s = np.empty(samples.shape[0], dtype=np.int64)
        chunk = max(1, 2_000_000 // n_seg)
        rank = _rank_arcs if spherical else _rank_segments
        a, b = vertices[:-1], vertices[1:]
        for lo in range(0, samples.shape[0], chunk):
            p = samples[lo:lo + chunk]
            approx = rank(p, a, b)
            k = min(2, n_seg)
            cand = np.argpartition(approx, k - 1, axis=1)[:, :k] if n_seg > k else np.broadcast_to(
                np.arange(n_seg), (p.shape[0], n_seg))
            best_d[lo:lo + chunk], best_s[lo:lo + chunk] = _nearest_candidate(p, a, b, cand, spherical)
        return (best_d, best_s) if return_segment else best_d
    pts, seg = _dense_path(vertices, spherical)
    tree = cKDTree(pts)
    # every point of the path lies within ``gap`` (tree metric) of a dense point of its own segment or of the
    # next one's start
    gap = float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1))) if pts.shape[0] > 1 else 0.0
    best_d = np.empty(samples.shape[0])
    best_s = np.empty(samples.shape[0], dtype=np.int64)
    # samples in chunks: the candidates' coordinates are (chunk, 2 k + 1, 3) arrays, a few hundred MB at once
    # for a million samples otherwise
    for lo in range(0, samples.shape[0], NEAREST_CHUNK):
        part = samples[lo:lo + NEAREST_CHUNK]
        best_d[lo:lo + part.shape[0]], best_s[lo:lo + part.shape[0]] = _tree_nearest(
            tree, seg, gap, part, vertices, spherical)
    return (best_d, best_s) if return_segment else best_d


def _tree_nearest(tree, seg: np.ndarray, gap: float, part: np.ndarray, vertices: np.ndarray, spherical: bool):
    """Nearest segment of each sample of ``part`` by the k-d tree over the dense points ``seg`` belong to.

    The candidates of a sample are the segments of its k nearest dense points and the ones before them.  The
    nearest segment, at distance d <= the best candidate's d_best, has a point within d_best + gap of the
    sample (tree metric), which belongs to it or to the next segment: where the k-th nearest dense point is
    farther than that, the candidates hold the nearest segment.  Elsewhere (clusters of tiny blocks next to
    the sample's own segment) the sample is searched again with 4 k, up to ``NEAREST_K_MAX``; beyond that
    the result is the nearest of those candidates.  The tool-axis search (``spherical``) keeps the first k:
    its deviations are many dense spacings, so nearly every sample would be searched again (on the boat
    demo, 35 s more for one interpolator).
    """
    n_pts, n_seg = tree.n, vertices.shape[0] - 1
    a, b = vertices[:-1], vertices[1:]
    best_d = np.empty(part.shape[0])
    best_s = np.empty(part.shape[0], dtype=np.int64)
    todo = np.arange(part.shape[0])
    k = min(NEAREST_K, n_pts)
    while todo.size:
        again = []
        step = max(1, NEAREST_CHUNK * NEAREST_K // k)          # bounds the candidate arrays as k grows
        for lo in range(0, todo.size, step):
            rows = todo[lo:lo + step]
            dist, idx = tree.query(part[rows], k=k)
            dist, idx = dist.reshape(rows.size, k), idx.reshape(rows.size, k)
            cand = seg[idx]
            cand = np.concatenate((cand, np.clip(cand - 1, 0, n_seg - 1), np.clip(cand[:, :1] + 1, 0, n_seg - 1)),
                                  axis=1)
            d, s = _nearest_candidate(part[rows], a, b, cand, spherical)
            best_d[rows], best_s[rows] = d, s
            reach = (2.0 * np.sin(np.minimum(d, np.pi) / 2.0) if spherical else d) + gap
            again.append(rows[dist[:, -1] <= reach])
        if spherical or k >= min(n_pts, NEAREST_K_MAX):
            break
        todo = np.concatenate(again)
        k = min(4 * k, n_pts, NEAREST_K_MAX)
    return best_d, best_s


def _nearest_candidate(p: np.ndarray, a: np.ndarray, b: np.ndarray, cand: np.ndarray, spherical: bool):
    """Exact distance of each point p (m, 3) from the nearest of its candidate segments cand (m, k) of
    [a, b] (n, 3) (great-circle arcs of unit vectors where ``spherical``; the first of equal ones), and that
    segment's index: one compiled pass over the candidates."""
    f64 = lambda x: np.ascontiguousarray(x, dtype=np.float64)
    return _nearest_candidate_loop(f64(p), f64(a), f64(b), np.ascontiguousarray(cand, dtype=np.int64), bool(spherical))


def tool_axis_deviation_deg(axis_a: np.ndarray, axis_b: np.ndarray) -> np.ndarray:
    """Angle (deg) between two tool axes sample by sample (any non-zero lengths)."""
    a = np.asarray(axis_a, dtype=float)
    b = np.asarray(axis_b, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return _angle(a, b) * DEG_PER_RAD


def realized_axis_deviation_deg(path_quat: np.ndarray, joints: np.ndarray, kinematics) -> np.ndarray:
    """Angle (deg) between the interpolated orientation's tool axis and the one the joints realize.

    Zero to rounding for an exact-axis inverse kinematics; for the dissertation's projection (Eqs.
    3.12-3.13) the interpolated quaternion is off the head's constraint manifold (DESIGN.md trap 4).
    """
    return np.degrees(kinematics.tool_axis_deviation(np.asarray(path_quat, dtype=float),
                                                     np.asarray(joints, dtype=float)))


def feed_ratio(speed: np.ndarray, feed_ref: np.ndarray) -> tuple[float, float]:
    """Max and mean of speed / F over the samples with a programmed F (finite, > 0); NaN if none."""
    speed = np.asarray(speed, dtype=float)
    feed_ref = np.asarray(feed_ref, dtype=float)
    ok = np.isfinite(feed_ref) & (feed_ref > 0)
    if not np.any(ok):
        return float("nan"), float("nan")
    r = speed[ok] / feed_ref[ok]
    return float(np.max(r)), float(np.mean(r))


def program_axis_speed(program_xyz: np.ndarray, rotary_deg: np.ndarray, period_s: float,
                       rotary_only: np.ndarray) -> np.ndarray:
    """Speed (m,) between samples k-1 and k, padded at k = 0: X Y Z mm/s, or rotary deg/s where
    ``rotary_only`` (m,) (LinuxCNC's feed rule: F is along X Y Z if they move, else in deg/min)."""
    xyz = np.linalg.norm(np.diff(program_xyz, axis=0), axis=1) / period_s
    rot = np.linalg.norm(np.diff(rotary_deg, axis=0), axis=1) / period_s
    speed = np.where(np.asarray(rotary_only)[1:], rot, xyz)
    return np.concatenate((speed[:1], speed)) if speed.size else np.zeros(program_xyz.shape[0])


# ------------------------------------------------------------------------------------------------
# The programmed path (arcs densified) and the per-block time account
# ------------------------------------------------------------------------------------------------

def _program_pose(path, piece, blocks, machine, block, w) -> tuple[np.ndarray, np.ndarray]:
    """Programmed tool tip (m, 3) mm and tool axis (m, 3) of motion blocks ``block`` (m,) at fractions w (m,).

    The program axes of the linear interpolator (``blocks_program_path``): with TCP X Y Z are the tip, else
    the joints, whose forward kinematics give the tip.  The rotary axes move linearly in w, so the tool axis is
    the one the programmed (axis-linear) motion has at that fraction."""
    p = path.program_axes(piece[block], w)
    tcp = blocks.tcp[block]
    tip, quat = machine.kinematics.forward(machine.program_to_joints(p, tcp))
    return np.where(tcp[:, None], p[:, :3], tip), machine.kinematics.tool_axis(quat)


def _segment_sagitta(path, piece, blocks, machine, which: np.ndarray, pieces: np.ndarray) -> np.ndarray:
    """Per block of ``which`` cut into ``pieces`` (each (k,)), the largest distance of the programmed tip at a
    piece's middle from that piece's chord."""
    i = np.repeat(np.arange(which.size), pieces)
    b = which[i]
    start = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    k = np.arange(b.size) - start[i]
    w0, w1 = k / pieces[i], (k + 1) / pieces[i]
    p0, _ = _program_pose(path, piece, blocks, machine, b, w0)
    p1, _ = _program_pose(path, piece, blocks, machine, b, w1)
    pm, _ = _program_pose(path, piece, blocks, machine, b, 0.5 * (w0 + w1))
    chord = p1 - p0
    den = np.einsum("ij,ij->i", chord, chord)
    t = np.clip(np.einsum("ij,ij->i", pm - p0, chord) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    dev = np.linalg.norm(pm - p0 - t[:, None] * chord, axis=1)
    worst = np.zeros(which.size)
    np.maximum.at(worst, i, dev)
    return worst


# Arc blocks are measured against a polyline within this distance of the programmed arc (mm)...
ARC_SAGITTA_MM = 1e-6
# ... unless that takes more than this many points, then the tolerance is raised to fit (and reported).
ARC_POINTS_MAX = 2_000_000
# Refinement rounds of the arcs' pieces (one is enough for circles, FK-curved arcs may take a second).
ARC_ROUNDS = 6


def reference_path(blocks, machine, sagitta_mm: float = ARC_SAGITTA_MM):
    """The programmed path every stream is measured against, as vertices and the block of each segment.

    Returns (tip (n, 3) mm, tool axis (n, 3) unit, segment_block (n - 1,), sagitta_mm).  A straight block
    (G0 / G1) is one segment between its end points (its tool axis the great-circle arc between their
    axes).  An arc block (G2 / G3, helical too) is cut into pieces of equal fraction w of the programmed
    arc in program axes (the linear interpolator's own arc, ``blocks_program_path``), as many as keep every
    piece's middle within ``sagitta_mm`` of its chord (the tip path is the arc with TCP, the forward
    kinematics of the joint-space arc without); the tool axes are those at the same fractions.  When the
    arcs would need more than ``ARC_POINTS_MAX`` points the tolerance returned is raised to fit.
    """
    from .blocks.segment import blocks_program_path

    nb = blocks.n
    path, piece = blocks_program_path(blocks)
    arcs = np.flatnonzero(np.isin(blocks.motion, (2, 3)))
    pieces = np.ones(nb, dtype=np.int64)
    tol = float(sagitta_mm)
    if arcs.size:
        p = piece[arcs]
        radius = np.maximum(np.abs(path.arc_r0[p]), np.abs(path.arc_r0[p] + path.arc_dr[p]))
        # a circle's sagitta r (1 - cos(dth / 2)) <= tol first, then refined where the tip path bends more
        # (forward kinematics of a joint-space arc, rotary motion along it)
        step = 2.0 * np.arccos(np.clip(1.0 - tol / np.maximum(radius, tol), -1.0, 1.0))
        n = np.maximum(1, np.ceil(np.abs(path.arc_sweep[p]) / step)).astype(np.int64)
        for _ in range(ARC_ROUNDS):
            if n.sum() > ARC_POINTS_MAX:
                scale = n.sum() / ARC_POINTS_MAX
                n = np.maximum(1, np.ceil(n / scale)).astype(np.int64)
                tol *= scale * scale                     # the sagitta goes with 1 / pieces^2
            worst = _segment_sagitta(path, piece, blocks, machine, arcs, n)
            over = worst > tol
            if not over.any():
                break
            n[over] = np.ceil(n[over] * 1.1 * np.sqrt(worst[over] / tol)).astype(np.int64)
        else:
            tol = max(tol, float(np.max(_segment_sagitta(path, piece, blocks, machine, arcs, n))))
        pieces[arcs] = n
    b = np.repeat(np.arange(nb), pieces)
    start = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    w = (np.arange(b.size) - start[b] + 1) / pieces[b]
    b = np.concatenate(([0], b))
    w = np.concatenate(([0.0], w))
    tip, axis = _program_pose(path, piece, blocks, machine, b, w)
    return tip, axis, b[1:].astype(np.int64), tol


def block_feed_lengths(blocks) -> np.ndarray:
    """(nb,) each motion block's length in its feed measure: the X Y Z path (arcs and helices as such, full
    turns included: the linear interpolator's exact lengths), or the rotary length in deg of a rotary-only
    block."""
    from .interpolate.base import MEASURE_ROTARY
    from .blocks.segment import blocks_program_path

    if blocks.n == 0:
        return np.zeros(0)
    path, piece = blocks_program_path(blocks)
    xyz, rot = path.measure_lengths()
    return np.where(blocks.measure == MEASURE_ROTARY, rot[piece], xyz[piece])


def programmed_block_time_s(blocks) -> np.ndarray:
    """Programmed time (nb,) s of every motion block: its feed-measure length / F (``block_feed_lengths``),
    1 / F minutes under G93, plus the dwell programmed before it (and after the last); NaN for rapids (G0 has
    no programmed feed)."""
    if blocks.n == 0:
        return np.zeros(0)
    length = block_feed_lengths(blocks)
    minutes = np.where(blocks.feed_mode == 93, 1.0 / blocks.feed, length / blocks.feed)
    seconds = np.where(blocks.motion == 0, np.nan, 60.0 * minutes) + blocks.dwell_before_s
    seconds[-1] += blocks.dwell_after_s
    return seconds


def block_time_account(programmed_s: np.ndarray, block: np.ndarray, period_s: float, line: np.ndarray) -> dict:
    """Per motion block (columns, one list each): source line, programmed time, planned time (the samples
    that carry the block times the period) and the time lost (planned - programmed; NaN for rapids), with
    the totals over the feed blocks.  ``block`` (m,): motion block of each sample."""
    programmed_s = np.asarray(programmed_s, dtype=float)
    planned = np.bincount(np.asarray(block, dtype=np.int64), minlength=programmed_s.size)[:programmed_s.size]
    planned = planned * float(period_s)
    lost = planned - programmed_s
    feed = np.isfinite(programmed_s)
    return {
        "line": np.asarray(line, dtype=np.int64).tolist(),
        "programmed_s": _json_list(programmed_s),
        "planned_s": planned.tolist(),
        "lost_s": _json_list(lost),
        "programmed_total_s": float(np.sum(programmed_s[feed])),
        "planned_total_s": float(np.sum(planned[feed])),
        "lost_total_s": float(np.sum(lost[feed])),
    }


def trajectory_block_time(blocks, rows: np.ndarray, period_s: float, programmed_s: np.ndarray | None = None) -> dict:
    """``block_time_account`` of a cncmotion trajectory whose samples carry program rows ``rows`` (its
    ``block``); ``programmed_s`` defaults to ``programmed_block_time_s(blocks)``."""
    if programmed_s is None:
        programmed_s = programmed_block_time_s(blocks)
    block = np.clip(np.searchsorted(blocks.row, rows), 0, max(blocks.n - 1, 0))
    return block_time_account(programmed_s, block, period_s, blocks.line)


def trajectory_path_deviation(blocks, machine, joints: np.ndarray, rows: np.ndarray) -> dict:
    """A trajectory's deviations from the programmed path (``reference_path``) over its feed samples, and against
    the tolerance in effect (``tolerance_ratios``): what ``convert --report`` gives, the same measures as the
    ``compare`` table's.  joints (m, nj) internal units; rows (m,): the program row of each sample."""
    tip_ref, axis_ref, _, sagitta = reference_path(blocks, machine)
    block = np.clip(np.searchsorted(blocks.row, rows), 0, max(blocks.n - 1, 0))
    feed = blocks.motion[block] != 0
    tip, quat = machine.kinematics.forward(np.asarray(joints, dtype=float)[feed])
    tip_dev, axis_dev, _ = path_deviations(tip, machine.kinematics.tool_axis(quat), tip_ref, axis_ref)
    return {"tip_dev_max_mm": float(np.max(tip_dev, initial=0.0)),
            "axis_dev_max_deg": float(np.max(axis_dev, initial=0.0)),
            **tolerance_ratios(tip_dev, axis_dev, block[feed], blocks.tolerance_mm, blocks.tolerance_deg, blocks.line),
            "reference_sagitta_mm": sagitta}


def _json_list(x: np.ndarray) -> list:
    """x as a list with None for NaN (JSON has no NaN)."""
    return [None if not np.isfinite(v) else v for v in np.asarray(x, dtype=float).tolist()]


def slowest_blocks(account: dict, n: int = 10) -> list[tuple[int, float, float, float]]:
    """The n feed blocks that lose the most time: (line, programmed s, planned s, lost s), worst first."""
    programmed, planned, lost = (np.array(account[k], dtype=float) for k in ("programmed_s", "planned_s", "lost_s"))
    feed = np.flatnonzero(np.isfinite(lost))
    order = feed[np.argsort(-lost[feed], kind="stable")[:n]]
    cols = (programmed, planned)
    return [(int(account["line"][i]), float(cols[0][i]), float(cols[1][i]), float(lost[i])) for i in order]


def stream_metrics(joints: np.ndarray, period_s: float, *, rotary, vmax, amax, jmax,
                   tip_mm: np.ndarray, tool_axis: np.ndarray, key_tip_mm: np.ndarray, key_axis: np.ndarray,
                   block: np.ndarray | None = None, feed_speed: np.ndarray | None = None,
                   feed_ref: np.ndarray | None = None, feed_move: np.ndarray | None = None,
                   segment_block: np.ndarray | None = None, tolerance: tuple | None = None) -> dict:
    """All measures of one sampled stream (see the module docstring), values in output units (mm, deg).

    joints (m, nj) internal units; rotary (nj,) bool; vmax/amax/jmax (nj,) internal units.  tip_mm and
    tool_axis (m, 3) as the joints realize them (forward kinematics); key_tip_mm, key_axis (n, 3): the
    programmed polyline and tool axes.  block (m,): block index per sample (junction jumps; None: the
    nearest polyline segment stands in).  feed_speed, feed_ref (m,): program-axis speed and programmed F
    in the same unit (mm/s or deg/s), NaN where no feed applies.  feed_move (m,) bool: the samples the
    deviations are taken over (feed moves; rapids do not cut), default all.  segment_block (n - 1,): the
    block of each segment of the key path (``reference_path``; default: segment i is block i).  tolerance:
    (tolerance_mm, tolerance_deg, line), each (nb,) per motion block (``block`` then indexes them): adds the
    deviations against the tolerance in effect (``tolerance_ratios``).
    """
    rotary = np.asarray(rotary, dtype=bool)
    scale = np.where(rotary, DEG_PER_RAD, 1.0)
    out_values = np.asarray(joints, dtype=float) * scale
    peaks = joint_peaks(out_values, period_s, np.asarray(vmax) * scale, np.asarray(amax) * scale,
                        np.asarray(jmax) * scale)
    tip_dev, axis_dev, segment = path_deviations(tip_mm, tool_axis, key_tip_mm, key_axis)
    if block is None:
        block = segment if segment_block is None else np.asarray(segment_block)[segment]
    block = np.asarray(block)
    measured = np.ones(tip_dev.shape[0], dtype=bool)
    if feed_move is not None and np.any(feed_move):
        measured = np.asarray(feed_move, dtype=bool)
        tip_dev, axis_dev = tip_dev[measured], axis_dev[measured]
    jump_v, jump_a = junction_jumps(out_values, period_s, block)
    metrics = {
        "samples": int(out_values.shape[0]),
        "cycle_time_s": motion_time_s(out_values, period_s),
        **{k: v.tolist() for k, v in peaks.items()},
        "junction_v_jump": jump_v.tolist(),
        "junction_a_jump": jump_a.tolist(),
        "tip_dev_max_mm": float(np.max(tip_dev)) if tip_dev.size else 0.0,
        "tip_dev_rms_mm": float(np.sqrt(np.mean(tip_dev ** 2))) if tip_dev.size else 0.0,
        "axis_dev_max_deg": float(np.max(axis_dev)) if axis_dev.size else 0.0,
    }
    if tolerance is not None:
        metrics.update(tolerance_ratios(tip_dev, axis_dev, block[measured], *tolerance))
    if feed_speed is not None and feed_ref is not None:
        fmax, fmean = feed_ratio(feed_speed, feed_ref)
        metrics["feed_max_ratio"] = fmax
        metrics["feed_mean_ratio"] = fmean
    return metrics


def path_deviations(tip_mm, tool_axis, key_tip_mm, key_axis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: the tool tip's distance (mm) from the programmed path, the tool axis's angle (deg) from the
    programmed orientations' great-circle path (nearest points of the whole paths, module docstring), and the
    segment of the key path nearest the tip."""
    tip_dev, segment = nearest_path_distance(tip_mm, key_tip_mm, return_segment=True)
    axis_dev = nearest_path_distance(_unit(tool_axis), _unit(key_axis), spherical=True) * DEG_PER_RAD
    return tip_dev, axis_dev, segment


# A tolerance of 0 (G61, G61.1: the exact path) is taken as the reference path's own resolution
# (ARC_SAGITTA_MM, and as many degrees), so that rounding shows as a small ratio, a real departure as a large one.
EXACT_PATH_FLOOR = ARC_SAGITTA_MM


def tolerance_ratios(tip_dev, axis_dev, block, tolerance_mm, tolerance_deg, line) -> dict:
    """The deviations against the path tolerance in effect: for the tip and for the tool axis, the largest of
    deviation / tolerance over the samples (``block`` (m,): each sample's motion block, indexing the per-block
    ``tolerance_mm``, ``tolerance_deg`` and source ``line``), the source line of that sample and the tolerance
    there (a 0 tolerance is taken as ``EXACT_PATH_FLOOR``).  A ratio above 1 is a motion that left the band."""
    block = np.asarray(block, dtype=np.int64)
    out = {}
    for name, dev, tol, unit in (("tip", tip_dev, tolerance_mm, "mm"), ("axis", axis_dev, tolerance_deg, "deg")):
        dev = np.asarray(dev, dtype=float)
        if not dev.size:
            out.update({f"{name}_tolerance_ratio": 0.0, f"{name}_worst_line": None, f"{name}_tolerance_{unit}": None})
            continue
        band = np.maximum(np.asarray(tol, dtype=float)[block], EXACT_PATH_FLOOR)
        ratio = dev / band
        k = int(np.argmax(ratio))
        out.update({f"{name}_tolerance_ratio": float(ratio[k]), f"{name}_worst_line": int(np.asarray(line)[block[k]]),
                    f"{name}_tolerance_{unit}": float(np.asarray(tol, dtype=float)[block[k]])})
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ------------------------------------------------------------------------------------------------
# The table
# ------------------------------------------------------------------------------------------------

def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))                      # a source line
    x = float(x)
    if x == 0:
        return "0"
    if abs(x) >= 1e5 or abs(x) < 1e-3:
        return f"{x:.3e}"
    return f"{x:.4g}"


def metric_rows(joint_names, units) -> list[tuple[str, str, int | None]]:
    """(label, metric key, joint index or None) of every table row, in order."""
    rows = [("cycle time [s]", "cycle_time_s", None)]
    for i, (name, unit) in enumerate(zip(joint_names, units)):
        rows += [
            (f"{name} max|v| [{unit}/s]", "v_max", i), (f"{name} v/vmax", "v_ratio", i),
            (f"{name} max|a| [{unit}/s^2]", "a_max", i), (f"{name} a/amax", "a_ratio", i),
            (f"{name} max|j| [{unit}/s^3]", "j_max", i), (f"{name} j/jmax", "j_ratio", i),
            (f"{name} junction dv [{unit}/s]", "junction_v_jump", i),
            (f"{name} junction da [{unit}/s^2]", "junction_a_jump", i),
        ]
    rows += [
        ("tip deviation max [mm]", "tip_dev_max_mm", None),
        ("tip deviation RMS [mm]", "tip_dev_rms_mm", None),
        ("tool-axis deviation max [deg]", "axis_dev_max_deg", None),
        ("tip deviation/tolerance max", "tip_tolerance_ratio", None),
        ("  at line", "tip_worst_line", None),
        ("tool-axis deviation/tolerance max", "axis_tolerance_ratio", None),
        ("  at line", "axis_worst_line", None),
        ("IK tool-axis vs path max [deg]", "ik_axis_dev_max_deg", None),
        ("feed max speed/F", "feed_max_ratio", None),
        ("feed mean speed/F", "feed_mean_ratio", None),
    ]
    return rows


def format_table(columns: dict[str, dict], joint_names, units) -> str:
    """The comparison table: one row per measure, one column per stream (name -> ``stream_metrics``, or
    ``{"refused": message}`` for an interpolator that could not plan the program)."""
    rows = metric_rows(joint_names, units)
    names = list(columns)
    cells = []
    for row, (label, key, idx) in enumerate(rows):
        line = [label]
        for name in names:
            if columns[name].get("refused"):
                line.append("refused" if row == 0 else "-")     # the reason follows the table
                continue
            value = columns[name].get(key)
            if idx is not None and value is not None:
                value = value[idx]
            line.append(_fmt(value))
        cells.append(line)
    header = ["measure"] + names
    widths = [max(len(r[c]) for r in cells + [header]) for c in range(len(header))]
    lines = ["  ".join(h.ljust(w) if c == 0 else h.rjust(w) for c, (h, w) in enumerate(zip(header, widths)))]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append("  ".join(x.ljust(w) if c == 0 else x.rjust(w) for c, (x, w) in enumerate(zip(r, widths))))
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------
# Recorded streams (--against)
# ------------------------------------------------------------------------------------------------

def read_joint_stream(path: str, n_joints: int, period_s: float,
                      joint_names=None, units=None) -> tuple[np.ndarray, np.ndarray]:
    """Times (m,) s from 0 and joint values (m, n_joints) in output units (mm, deg) of a recorded stream.

    Read by ``cncmotion.emit.readers`` (any format cncmotion writes, LinuxCNC's recordings, halsampler text,
    CSV with or without header, NPY / NPZ); ``period_s`` is the period of a file that gives none (no
    metadata, no time column).  A stream whose metadata names other joints or units than ``joint_names`` /
    ``units`` is refused.
    """
    from .emit.readers import read_joint_stream as read_any

    values, layout, _ = read_any(path, n_joints=n_joints, joint_names=joint_names, default_period_s=period_s)
    layout.require_joints(joint_names, units)
    if values.shape[0] < 2:
        raise CncMotionError(f"{path}: a joint stream needs at least 2 samples (has {values.shape[0]})")
    return np.arange(values.shape[0]) * layout.period_s, values


def resample(t_s: np.ndarray, values: np.ndarray, period_s: float) -> np.ndarray:
    """Values linearly resampled at k * period_s from t_s[0] (for a stream recorded at another period)."""
    t_s = np.asarray(t_s, dtype=float)
    grid = t_s[0] + np.arange(int(np.floor((t_s[-1] - t_s[0]) / period_s + 1e-9)) + 1) * period_s
    return np.stack([np.interp(grid, t_s, values[:, i]) for i in range(values.shape[1])], axis=1)
