"""The 4-point interpolatory subdivision scheme (dissertation Eqs. 4.2-4.3, Dyn-Levin-Gregory).

One round keeps every point (p^{k+1}_{2i} = p^k_i) and inserts between p_i and p_{i+1}

    p_{i+1/2} = (1/2 + w)(p_i + p_{i+1}) - w(p_{i-1} + p_{i+2})          (Eq. 4.2)

The limit curve is C1 for 0 < w < 1/8; w = 1/16 reproduces cubics.  Points are arrays of shape
(n, ...) refined along axis 0, so the same code refines 3-D points, quaternions (n, 4), dual quaternions
(n, 8) and planar quaternions (n, 4) component-wise (homogeneous coordinates: no normalization here).

Closed polygons wrap around.  Open polygons need one extra point beyond each end at every round: by
default the end points are doubled (p_{-1} = p_0, p_{n} = p_{n-1}: "input the end positions twice",
ch. 4); callers that impose end tangents (Eq. 4.5) pass their own ghost points.
"""

from __future__ import annotations

import numpy as np

from ..errors import MotionError

W_DEFAULT = 1.0 / 16.0


def check_w(w: float) -> float:
    """Return w if the scheme is C1 with it (0 < w < 1/8), else raise MotionError."""
    w = float(w)
    if not (0.0 < w < 0.125) or not np.isfinite(w):
        raise MotionError(f"4-point scheme shape parameter w must satisfy 0 < w < 1/8 for a C1 limit (got {w!r})")
    return w


def refine(points: np.ndarray, w: float = W_DEFAULT, closed: bool = False,
           ghost_start: np.ndarray | None = None, ghost_end: np.ndarray | None = None) -> np.ndarray:
    """One round of Eq. 4.3.

    Open: returns 2n - 1 points (n - 1 inserted); ``ghost_start`` / ``ghost_end`` are p_{-1} and p_n
    (default: doubled end points).  Closed: returns 2n points.
    """
    p = np.asarray(points, dtype=float)
    n = p.shape[0]
    if closed:
        if n < 3:
            raise MotionError("a closed 4-point polygon needs at least 3 points")
        prev = np.roll(p, 1, axis=0)
        nxt = np.roll(p, -1, axis=0)
        nxt2 = np.roll(p, -2, axis=0)
        new = (0.5 + w) * (p + nxt) - w * (prev + nxt2)
        out = np.empty((2 * n,) + p.shape[1:])
        out[0::2] = p
        out[1::2] = new
        return out
    if n < 2:
        raise MotionError("an open 4-point polygon needs at least 2 points")
    g0 = p[0] if ghost_start is None else np.asarray(ghost_start, dtype=float)
    g1 = p[-1] if ghost_end is None else np.asarray(ghost_end, dtype=float)
    ext = np.concatenate((g0[None], p, g1[None]), axis=0)
    new = (0.5 + w) * (ext[1:-2] + ext[2:-1]) - w * (ext[:-3] + ext[3:])
    out = np.empty((2 * n - 1,) + p.shape[1:])
    out[0::2] = p
    out[1::2] = new
    return out


def subdivide(points: np.ndarray, rounds: int, w: float = W_DEFAULT, closed: bool = False) -> np.ndarray:
    """``rounds`` rounds of ``refine`` with doubled end points at every round for open polygons."""
    w = check_w(w)
    if rounds < 0:
        raise MotionError(f"number of subdivision rounds must be >= 0 (got {rounds})")
    p = np.asarray(points, dtype=float)
    for _ in range(int(rounds)):
        p = refine(p, w, closed)
    return p


def limit_tangent_at(p_m2, p_m1, p_p1, p_p2, w):
    """Eq. 4.5: the limit curve's tangent at p_i from its neighbours p_{i-2}, p_{i-1}, p_{i+1}, p_{i+2}, per unit
    of the parameter of their own round (p_i itself has weight 0):

        p'_i = [ (1/2)(p_{i+1} - p_{i-1}) - w (p_{i+2} - p_{i-2}) ] / (1 - 4w)

    Plain arithmetic, so it serves arrays and, compiled (``jit.inline_kernel``), the per-point loops of
    ``interpolate.subdivision``; ``ghost_before`` / ``ghost_after`` solve it for a ghost point."""
    return (0.5 * (p_p1 - p_m1) - w * (p_p2 - p_m2)) / (1.0 - 4.0 * w)


def ghost_before(p_p1, p_p2, p_m2, tangent, w):
    """p_{i-1} for which Eq. 4.5 at p_i gives ``tangent``, from p_{i+1}, p_{i+2} and p_{i-2}."""
    return p_p1 - 2.0 * ((1.0 - 4.0 * w) * tangent + w * (p_p2 - p_m2))


def ghost_after(p_m1, p_p2, p_m2, tangent, w):
    """p_{i+1} for which Eq. 4.5 at p_i gives ``tangent``, from p_{i-1}, p_{i+2} and p_{i-2}."""
    return p_m1 + 2.0 * ((1.0 - 4.0 * w) * tangent + w * (p_p2 - p_m2))


def limit_tangent(points: np.ndarray, k: int, w: float = W_DEFAULT, closed: bool = False) -> np.ndarray:
    """Tangents of the limit curve at the points of round k (Eq. 4.5, ``limit_tangent_at``), per unit of the
    round-0 parameter (2^k times the round-k tangent); open ends use doubled end points, as ``subdivide``."""
    p = np.asarray(points, dtype=float)
    if closed:
        ext = np.concatenate((p[-2:], p, p[:2]), axis=0)
    else:
        ext = np.concatenate((p[:1], p[:1], p, p[-1:], p[-1:]), axis=0)
    return 2.0 ** k * limit_tangent_at(ext[:-4], ext[1:-3], ext[3:-1], ext[4:], w)
