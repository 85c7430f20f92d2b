"""Distance of points from a path: a polyline in space (mm) or great-circle arcs on the unit sphere (rad).

``nearest_path_distance`` gives each sample's distance from the nearest point of the whole path (and, if asked,
the nearest segment): what ``compare`` measures tool-tip and tool-axis deviations with.  The trees of the last
two paths searched are kept (a stream measured a chunk at a time searches the same paths again) until
``forget_trees``.

The nearest-point searches are exact against every segment for short paths (``BRUTE_FORCE_SEGMENTS``);
longer ones use a k-d tree over points spread along the path (at most ``DENSE_POINTS``) and then the
exact distance to the segments those points belong to and their neighbours, searching more points where
those cannot hold the nearest tip segment (``_tree_nearest``: exact but for samples far from a path dense
with points); the exact distances of every sample's candidates are one compiled loop (``_nearest_candidate``).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel


# Upper bound of the points spread along a path for the nearest-point searches.
DENSE_POINTS = 400_000

# Nearest dense points examined per sample, at first and at most (``_tree_nearest``).
NEAREST_K = 6
NEAREST_K_MAX = 384
NEAREST_CHUNK = 131072   # samples searched at once (bounds the candidate arrays)

# Up to this many segments every sample is measured against every segment (exact, no tree).
BRUTE_FORCE_SEGMENTS = 64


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
    if not return_segment and vertices.shape[0] > 2:
        vertices = _without_repeats(vertices)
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
    tree, seg, gap = _path_tree(vertices, spherical, cKDTree)
    best_d = np.empty(samples.shape[0])
    best_s = np.empty(samples.shape[0], dtype=np.int64)
    # samples in chunks: the candidates' coordinates are (chunk, 2 k + 1, 3) arrays, a few hundred MB at once
    # for a million samples otherwise
    for lo in range(0, samples.shape[0], NEAREST_CHUNK):
        part = samples[lo:lo + NEAREST_CHUNK]
        best_d[lo:lo + part.shape[0]], best_s[lo:lo + part.shape[0]] = _tree_nearest(
            tree, seg, gap, part, vertices, spherical)
    return (best_d, best_s) if return_segment else best_d


def _without_repeats(vertices: np.ndarray) -> np.ndarray:
    """The vertices without those equal to the one before (at least two kept): the same path, the same distances
    (a zero-length segment's distance is its end's, which the segments beside it measure too), and no k-d tree
    over thousands of coincident dense points (a 3-axis program's constant tool axis), whose every query then
    visits all of them."""
    keep = np.concatenate(([True], np.any(vertices[1:] != vertices[:-1], axis=1)))
    if keep.all():
        return vertices
    kept = vertices[keep]
    return kept if kept.shape[0] > 1 else vertices[:2]


# the trees of the last paths searched (a stream measured a chunk of samples at a time searches the same paths
# again): (spherical, shape, digest of the vertices) -> (tree, segment of each dense point, gap)
_TREES: dict = {}
TREES_KEPT = 2          # the tool tip's path and the tool axis's


def forget_trees() -> None:
    """Let go of the kept trees (``reference_path.ReferenceWindow`` moves on to another stretch of the path)."""
    _TREES.clear()


def _path_tree(vertices: np.ndarray, spherical: bool, tree_class):
    """The k-d tree over the dense points of the path (``_dense_path``), the segment of each point and the
    largest spacing of the points ``gap``: every point of the path lies within ``gap`` (tree metric) of a dense
    point of its own segment or of the next one's start.  Kept for the ``TREES_KEPT`` paths searched last."""
    import hashlib
    key = (bool(spherical), vertices.shape, hashlib.blake2b(np.ascontiguousarray(vertices).data).hexdigest())
    if key in _TREES:
        return _TREES[key]
    pts, seg = _dense_path(vertices, spherical)
    gap = float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1))) if pts.shape[0] > 1 else 0.0
    while len(_TREES) >= TREES_KEPT:
        del _TREES[next(iter(_TREES))]
    _TREES[key] = entry = (tree_class(pts), seg, gap)
    return entry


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
