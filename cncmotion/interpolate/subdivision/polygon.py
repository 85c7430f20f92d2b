"""The points the scheme refines: key poses as dual quaternions (or tip + quaternion) and the ghost points
beyond each end that give the end tangents (4-point: through Eq. 4.5; 6-point: through its limit stencil).
"""

from __future__ import annotations

import numpy as np

from ...geometry.dualquat import dq_from_pose
from ...geometry.dualvel import dq_derivative_from_dual_velocity, vec_mul_conj
from ...geometry.fourpoint import ghost_after, ghost_before
from ...geometry.quat import make_signs_consistent, qmul
from ..base import KeyPoses
from .schemes import SIX_TANGENT


def key_points(keys: KeyPoses, position: str) -> np.ndarray:
    """The points the scheme refines: (n, 8) dual quaternions (``screw``) or (n, 7) tip + quaternion."""
    quat = make_signs_consistent(np.asarray(keys.quat, dtype=float))
    tip = np.asarray(keys.tip_mm, dtype=float)
    if position == "screw":
        return dq_from_pose(quat, tip)
    return np.concatenate((tip, quat), axis=-1)


def _tangent_from_velocity(point: np.ndarray, velocity: np.ndarray, position: str) -> np.ndarray:
    """Component tangent dP/du at a key from [omega, tip velocity] (Eq. 4.6 for the dual quaternion)."""
    omega, v_tip = velocity[:3], velocity[3:]
    if position == "screw":
        tip = 2.0 * vec_mul_conj(point[4:], point[:4])
        return dq_derivative_from_dual_velocity(point, omega, v_tip - np.cross(omega, tip))  # v0: body point at 0
    return np.concatenate((v_tip, 0.5 * qmul(np.append(omega, 0.0), point[3:])))


def _cubic_ghost(p0, p1, p2, tangent):
    """c(-2) of the cubic with c(0) = p0, c'(0) = tangent, c(1) = p1, c(2) = p2 (u = key index)."""
    return _end_cubic((p0, p1, p2), tangent)(-2.0)


def _end_cubic(p, tangent):
    """The cubic c(u) with c(0) = p[0], c'(0) = tangent, c(1) = p[1], c(2) = p[2] (u = key index), as a function."""
    a = p[1] - p[0] - tangent          # c2 + c3
    b = p[2] - p[0] - 2.0 * tangent    # 4 c2 + 8 c3
    c3 = (b - 4.0 * a) / 4.0
    c2 = a - c3
    return lambda u: p[0] + tangent * u + c2 * u * u + c3 * u * u * u  # noqa: E731


def _hermite_cubic(p0, p1, t0, t1):
    """The cubic Hermite curve of p0, p1 with tangents t0, t1 at u = 0, 1, as a function."""
    d = p1 - p0
    return lambda t: (p0 + t0 * t + (3.0 * d - 2.0 * t0 - t1) * t * t  # noqa: E731
                      + (t0 + t1 - 2.0 * d) * t * t * t)


def _auto_tangent(p0, p1, p2):
    """Tangent at p0 of the parabola through p0, p1, p2 at u = 0, 1, 2."""
    return 0.5 * (-3.0 * p0 + 4.0 * p1 - p2)


# The parabola at u = 0, 1, 2 puts the end tangent at (3 - r) / 2 of the end chord on a straight line whose
# interval before the end one is r times as long: backwards from r = 3 on (the curve runs past the end and back,
# a kink the time law cannot follow).  Beyond this ratio the end tangent is the chord-length parabola's.
UNEVEN_END_RATIO = 2.5


def uneven_end_tangents(p: np.ndarray, lengths: np.ndarray):
    """(start tangent, end tangent) dP/du for ``extended_polygon``: at an end whose interval is more than
    ``UNEVEN_END_RATIO`` times shorter than the one beside it (``lengths`` (n-1,), e.g. a 31 nm block after a
    30 um one that grading could not split evenly), the tangent of the parabola through the three end points at
    their chord-length parameters 0, h1, h1 + h2, per unit u of the end interval (``_chord_tangent``); None
    (the parabola at u = 0, 1, 2, unchanged) elsewhere and for fewer than three points."""
    if p.shape[0] < 3:
        return None, None
    h = np.asarray(lengths, dtype=float)
    start = _chord_tangent(p[0], p[1], p[2], h[0], h[1]) if h[1] > UNEVEN_END_RATIO * h[0] > 0.0 else None
    end = -_chord_tangent(p[-1], p[-2], p[-3], h[-1], h[-2]) if h[-2] > UNEVEN_END_RATIO * h[-1] > 0.0 else None
    return start, end


def _chord_tangent(p0, p1, p2, h1: float, h2: float):
    """h1 times the derivative at p0 of the parabola through p0, p1, p2 at parameters 0, h1, h1 + h2 (the
    tangent per unit u when the interval p0-p1 is one unit of u); ``_auto_tangent`` for h1 = h2."""
    return (-(2.0 * h1 + h2) / (h1 + h2) * p0 + (h1 + h2) / h2 * p1 - h1 * h1 / (h2 * (h1 + h2)) * p2)


def _end_ghosts(p: np.ndarray, t0: np.ndarray, t1: np.ndarray, w: float):
    """Ghosts (p_{-2}, p_{-1}, p_n, p_{n+1}) giving the end tangents t0, t1 (per unit u) by Eq. 4.5.

    The outer ghosts lie on the cubic through the end poses with the end tangent (for two keys the
    cubic Hermite curve of p0, p1, t0, t1); the inner ones then solve Eq. 4.5 at p_0 and p_{n-1}
    exactly.  For w = 1/16 both lie on that cubic, so cubics are reproduced up to the ends.
    """
    n = p.shape[0]
    if n >= 3:
        g2s = _cubic_ghost(p[0], p[1], p[2], t0)
        g2e = _cubic_ghost(p[-1], p[-2], p[-3], -t1)
        g1s = ghost_before(p[1], p[2], g2s, t0, w)
        g1e = ghost_after(p[-2], g2e, p[-3], t1, w)
        return g2s, g1s, g1e, g2e
    # two keys: Eq. 4.5 at p0 and p1 couple p_{-1} and p_2
    p0, p1 = p[0], p[1]
    hermite = _hermite_cubic(p0, p1, t0, t1)
    g2s, g2e = hermite(-2.0), hermite(3.0)
    k0 = (1.0 - 4.0 * w) * t0
    k1 = (1.0 - 4.0 * w) * t1
    # 1/2 (p1 - gm) - w (gp - g2s) = k0 ;  1/2 (gp - p0) - w (g2e - gm) = k1
    gp = (k1 + 0.5 * p0 + w * g2e - w * p1 + 2.0 * w * k0 - 2.0 * w * w * g2s) / (0.5 - 2.0 * w * w)
    gm = p1 - 2.0 * k0 - 2.0 * w * (gp - g2s)
    return g2s, gm, gp, g2e


def extended_polygon(points: np.ndarray, w: float, ends: str, start_tangent=None, end_tangent=None,
                     scheme: str = "4point") -> np.ndarray:
    """The points with three (4-point) or four (6-point) more beyond each end, as the refinement needs.

    4-point, ``tangent``: positions -2, -1 and n, n+1 are the ghosts of ``_end_ghosts`` for the end tangents
    dP/du (default: the parabola through the three end points; the chord for two points), regular
    points of the scheme from round 0 on; -3 and n+2 are copies that never reach [0, n-1].
    ``double``: copies of the end points, rewritten with the end point at every round.
    6-point (``tangent`` ends only): positions -4 .. -1 and n .. n+3 are the ghosts of ``_six_point_ghosts``, all
    of them read by the limit on [0, n-1].
    """
    p = np.asarray(points, dtype=float)
    n = p.shape[0]
    if ends == "double":
        return np.concatenate((np.repeat(p[:1], 3, axis=0), p, np.repeat(p[-1:], 3, axis=0)), axis=0)
    if start_tangent is None:
        start_tangent = _auto_tangent(p[0], p[1], p[2]) if n >= 3 else p[1] - p[0]
    if end_tangent is None:
        end_tangent = -_auto_tangent(p[-1], p[-2], p[-3]) if n >= 3 else p[1] - p[0]
    start_tangent, end_tangent = np.asarray(start_tangent, float), np.asarray(end_tangent, float)
    if scheme == "6point":
        return _six_point_ghosts(p, start_tangent, end_tangent)
    g2s, g1s, g1e, g2e = _end_ghosts(p, start_tangent, end_tangent, w)
    return np.concatenate((g2s[None], g2s[None], g1s[None], p, g1e[None], g2e[None], g2e[None]), axis=0)


def _six_point_ghosts(p: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Positions -4 .. n+3 for the 6-point scheme with limit tangents t0 at p_0 and t1 at p_{n-1} (per unit u).

    The ghosts -1 .. -4 lie on the cubic through p_0, p_1, p_2 with the tangent t0 at p_0 (for two keys, on the
    cubic Hermite curve of p_0, p_1, t0, t1), those beyond the other end likewise; p_{-1} and p_n are then moved
    so that the limit tangents (``schemes.SIX_TANGENT`` on p_{-4} .. p_4 and on p_{n-5} .. p_{n+3}) are t0 and t1
    exactly (a 2 x 2 linear system per component; the two couple for n <= 4).  The scheme reproduces quintics,
    so keys on a cubic with its own end tangents come out as that cubic up to the ends, and every key (and
    every ghost) is a point of the limit motion.
    """
    n = p.shape[0]
    u = np.arange(1.0, 5.0)[:, None]
    if n >= 3:
        before = _end_cubic(p, t0)(-u)                      # positions -1, -2, -3, -4
        after = _end_cubic(p[::-1], -t1)(-u)                # positions n, n+1, n+2, n+3
    else:
        hermite = _hermite_cubic(p[0], p[1], t0, t1)
        before, after = hermite(-u), hermite(1.0 + u)
    ext = np.concatenate((before[::-1], p, after), axis=0)   # ext[k] is position k - 4
    ghosts, centres = (3, n + 4), (4, n + 3)                 # p_{-1}, p_n; p_0, p_{n-1}
    coef = np.array([[SIX_TANGENT[g - c + 4] if abs(g - c) <= 4 else 0.0 for g in ghosts] for c in centres])
    ext[list(ghosts)] = 0.0
    have = np.stack([np.tensordot(SIX_TANGENT, ext[c - 4:c + 5], axes=(0, 0)) for c in centres])
    ext[list(ghosts)] = np.linalg.solve(coef, np.stack((t0, t1)) - have)
    return ext
