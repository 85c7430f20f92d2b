"""Coupler motion of a 4R chain by constrained 4-point subdivision of planar quaternions (dissertation 6.2).

Key positions are exact coupler planar quaternions (``key_positions``).  Each round of the 4-point scheme
(``cncmotion.geometry.fourpoint.refine``, Eq. 4.2, shape parameter w) keeps every point and inserts one
candidate between each pair.  In a *constrained* round every candidate is then corrected: its Z3, Z4 (the
coupler orientation) are kept and Z1, Z2 are replaced by the intersection of the two constraint circles of
that slice (Eqs. 6.11-6.12), taking the intersection on the side of the line of centres where both
neighbours lie (the nearest one to the candidate if they lie on different sides, i.e. around an extreme of
the coupler angle).  Where the circles do not meet (the candidate turned the coupler beyond its reachable
orientation) the candidate is replaced by the exact position at the mean input angle of its neighbours and
counted in ``CouplerMotion.fallbacks``.  Later rounds are unconstrained.

A linkage whose input link turns fully gives a closed curve (keys equally spaced in theta1, or in the
coupler curve's arc length in the image space).  A linkage whose input rocks gives an open curve on one
branch of Eq. 6.15, from limit position to limit position, with the end points doubled at every round
(ch. 6: "effectively counting the point Z0 twice").  A closed curve along which the coupler turns
through 2 pi (double crank) comes back as -Z; it is refined with that sign at the wrap.

Deviation (``deviation``): the Euclidean distance from a generated planar quaternion to the exact one with
the same Z3, Z4 (the nearer intersection of the slice's two circles, Eqs. 6.13-6.14), divided by the exact
one's magnitude, as the dissertation measures it.  Homogeneous scale cancels.  A point whose slice has no
exact position is measured against the nearest point of the exact curve instead (counted as unreachable).
``measure="nearest"`` measures every point that way (well conditioned where the coupler angle is extreme).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import MotionError
from ..geometry.fourpoint import check_w, refine
from .linkage import FourBar, LinkageError, _check_branch
from .planar import pq_normalize, pq_scale

_TRACE_PER_GAP = 64
_REFERENCE_SAMPLES = 4000

PLACEMENTS = ("input-angle", "arc-length")
MEASURES = ("slice", "nearest")


@dataclass(frozen=True)
class KeyPositions:
    """Exact key positions: input angles (n,), planar quaternions (n, 4), branch per key, topology.

    Signs of ``z`` follow the curve continuously.  ``wrap_sign`` (closed curves) is -1 when going once
    around the curve turns the coupler through 2 pi, so that the first key reappears as -z[0] after the last.
    """

    theta1: np.ndarray
    z: np.ndarray
    branch: np.ndarray
    closed: bool
    wrap_sign: int = 1


@dataclass(frozen=True)
class CouplerMotion:
    """Result of ``constrained_subdivision``.

    ``z`` (N, 4) homogeneous planar quaternions in curve order; ``level`` (N,) the round that inserted each
    point (0 = key); ``constrained`` (N,) True for keys and points corrected onto the constraint curve;
    ``fallbacks`` how many corrected points had no exact position at their orientation.
    """

    z: np.ndarray
    level: np.ndarray
    constrained: np.ndarray
    closed: bool
    fallbacks: int
    keys: KeyPositions = field(repr=False)


@dataclass(frozen=True)
class DeviationStats:
    """Relative deviations of generated positions from the exact curve (``deviation``), in percent."""

    max_pct: float
    rms_pct: float
    argmax: int
    unreachable: int
    per_point: np.ndarray = field(repr=False)


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _choose_interval(linkage: FourBar, interval: int) -> tuple[float, float]:
    ranges = linkage.input_range()
    if not 0 <= interval < len(ranges):
        raise LinkageError(f"input interval {interval} does not exist: this four-bar has {len(ranges)} "
                           f"input interval(s)")
    return ranges[interval]


def key_positions(linkage: FourBar, n_keys: int, branch: int = 1, *, placement: str = "input-angle",
                  phase: float = 0.0, interval: int = 0) -> KeyPositions:
    """Exact key positions of the coupler.

    Input link turning fully: closed curve on ``branch``, n_keys keys equally spaced from theta1 = ``phase``
    (rad) in the input angle (``placement="input-angle"``) or in the arc length of the planar quaternion
    curve (``"arc-length"``, starting at the same point).  Input rocking: keys on ``interval`` of
    ``linkage.input_range()``, an open curve on ``branch`` with both limit positions as end keys
    (``phase`` unused), spaced the same two ways.
    """
    branch = _check_branch(branch)
    n_keys = int(n_keys)
    if placement not in PLACEMENTS:
        raise LinkageError(f"key placement must be one of {', '.join(PLACEMENTS)} (got {placement!r})")
    lo, hi = _choose_interval(linkage, interval)
    rotates = hi - lo >= 2.0 * math.pi - 1e-12
    closed = rotates
    if n_keys < (3 if closed else 2):
        raise LinkageError(f"a {'closed' if closed else 'open'} coupler curve needs at least "
                           f"{3 if closed else 2} key positions (got {n_keys})")

    if rotates:
        def curve(u):  # u in [0, 1) around the closed curve
            theta = phase + 2.0 * math.pi * u
            return theta, np.full(theta.shape, branch)
    else:
        def curve(u):  # u in [0, 1] from one limit position to the other
            return lo + (hi - lo) * u, np.full(u.shape, branch)

    u = np.arange(n_keys) / n_keys if closed else np.linspace(0.0, 1.0, n_keys)
    if placement == "arc-length":
        u = _arc_length_parameters(linkage, curve, n_keys, closed)
    theta1, branches = curve(u)
    # Z and -Z are one position; take signs by continuity along a dense trace through the keys (keys alone
    # are too sparse to tell whether the coupler angle passed through pi between them).
    end = 1.0 if closed else u[-1]
    gaps = np.diff(np.concatenate((u, [end])))
    trace_u = (u[:, None] + gaps[:, None] * np.linspace(0.0, 1.0, _TRACE_PER_GAP, endpoint=False)[None, :]).ravel()
    trace_u = np.concatenate((trace_u, [end]))
    trace = _exact_on_branches(linkage, *curve(trace_u))
    z = trace[:-1:_TRACE_PER_GAP].copy()
    wrap_sign = int(np.sign(np.dot(trace[-1], trace[0]))) if closed else 1
    return KeyPositions(theta1=theta1, z=z, branch=branches.astype(int), closed=closed, wrap_sign=wrap_sign)


def _exact_by_branch(linkage: FourBar, theta1: np.ndarray, branches: np.ndarray) -> np.ndarray:
    z_plus = linkage.coupler(theta1, 1)
    z_minus = linkage.coupler(theta1, -1)
    return np.where((branches > 0)[..., None], z_plus, z_minus)


def _exact_on_branches(linkage: FourBar, theta1: np.ndarray, branches: np.ndarray) -> np.ndarray:
    return _continuous_sign(_exact_by_branch(linkage, theta1, branches))


def _continuous_sign(z: np.ndarray) -> np.ndarray:
    # Z and -Z are the same position; the 4-point scheme needs neighbours of one sign.  Along an exact curve
    # Z4 = cos(alpha / 2) only changes sign if the coupler turns through pi, so flip by continuity.
    z = np.array(z, dtype=float, copy=True)
    if len(z) > 1:
        dots = np.einsum("ij,ij->i", z[1:, 2:], z[:-1, 2:])
        z[1:] *= np.cumprod(np.where(dots < 0.0, -1.0, 1.0))[:, None]
    return z


def _arc_length_parameters(linkage: FourBar, curve, n_keys: int, closed: bool, samples: int = 4097) -> np.ndarray:
    u = np.linspace(0.0, 1.0, samples)
    theta, branches = curve(u)
    z = _exact_on_branches(linkage, theta, branches)
    s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(z, axis=0), axis=1))))
    targets = s[-1] * (np.arange(n_keys) / n_keys if closed else np.linspace(0.0, 1.0, n_keys))
    return np.interp(targets, s, u)


def constrain_candidates(linkage: FourBar, candidates: np.ndarray, left: np.ndarray, right: np.ndarray):
    """Correct candidate positions onto the constraint curve keeping Z3, Z4 (two-circle intersection).

    ``left``/``right`` are the exact neighbours of each candidate (same shape (m, 4)).  Returns
    (corrected (m, 4), fallback mask (m,)): where the candidate's orientation is unreachable the point is
    the exact position at the mean input angle of its neighbours, at the candidate's homogeneous weight.
    """
    cand = np.asarray(candidates, dtype=float)
    plus, minus, reachable = linkage.slice_solutions(cand[:, 2], cand[:, 3])
    side_left = linkage.slice_side(left)
    side_right = linkage.slice_side(right)
    d_plus = np.sum((plus - cand[:, :2]) ** 2, axis=1)
    d_minus = np.sum((minus - cand[:, :2]) ** 2, axis=1)
    agree = (side_left == side_right) & (side_left != 0)
    take_plus = np.where(agree, side_left > 0, d_plus <= d_minus)
    out = cand.copy()
    out[:, :2] = np.where(take_plus[:, None], plus, minus)
    fallback = ~reachable
    if np.any(fallback):
        idx = np.flatnonzero(fallback)
        th_l = linkage.input_angle(left[idx])
        th_r = linkage.input_angle(right[idx])
        theta = th_l + 0.5 * _wrap(th_r - th_l)
        br = linkage.assembly_branch(left[idx])
        br = np.where(br == 0, linkage.assembly_branch(right[idx]), br)
        br = np.where(br == 0, 1, br)
        exact = _exact_by_branch(linkage, theta, br)
        exact *= (pq_scale(cand[idx]) * np.sign(np.sum(exact[:, 2:] * cand[idx, 2:], axis=1)))[:, None]
        out[idx] = exact
    return out, fallback


def check_shape_parameter(w: float) -> float:
    """``check_w`` (0 < w < 1/8, the dissertation's C1 condition), plus w = 1/8 exactly.

    Ch. 6 runs its Figs. 6.5-6.6 example at w = 1/8, the end point of that (sufficient) condition, where
    the 4-point scheme still converges; it is accepted so that the example can be reproduced.
    """
    try:
        return check_w(w)
    except MotionError:
        if float(w) == 0.125:
            return 0.125
        raise


def _refine_curve(z: np.ndarray, w: float, closed: bool, wrap_sign: int) -> np.ndarray:
    if not closed or wrap_sign > 0:
        return refine(z, w, closed)
    # A closed curve along which the planar quaternion comes back negated (the coupler turns fully):
    # refine it open through the repeated first point, with the wrapped neighbours as ghost points.
    extended = np.concatenate((z, -z[:1]), axis=0)
    return refine(extended, w, False, ghost_start=-z[-1], ghost_end=-z[1])[:-1]


def constrained_subdivision(linkage: FourBar, keys: KeyPositions, w: float = 1.0 / 16.0, rounds: int = 5,
                            constrained_rounds: int = 1) -> CouplerMotion:
    """``rounds`` rounds of the 4-point scheme on the key planar quaternions, the first
    ``constrained_rounds`` of them corrected onto the 4R constraint curve."""
    w = check_shape_parameter(w)
    rounds = int(rounds)
    constrained_rounds = int(constrained_rounds)
    if rounds < 0:
        raise LinkageError(f"number of subdivision rounds must be >= 0 (got {rounds})")
    if not 0 <= constrained_rounds <= rounds:
        raise LinkageError(f"constrained rounds must be between 0 and the number of rounds {rounds} "
                           f"(got {constrained_rounds})")
    closed = keys.closed
    z = np.asarray(keys.z, dtype=float)
    level = np.zeros(len(z), dtype=int)
    constrained = np.ones(len(z), dtype=bool)
    fallbacks = 0
    for r in range(rounds):
        z = _refine_curve(z, w, closed, keys.wrap_sign)
        new_level = np.empty(len(z), dtype=int)
        new_level[0::2] = level
        new_level[1::2] = r + 1
        new_constrained = np.empty(len(z), dtype=bool)
        new_constrained[0::2] = constrained
        new_constrained[1::2] = r < constrained_rounds
        if r < constrained_rounds:
            left = z[0::2][: len(z[1::2])]
            if closed:
                right = np.roll(z[0::2], -1, axis=0)
                right[-1] *= keys.wrap_sign
            else:
                right = z[2::2]
            z[1::2], fallback = constrain_candidates(linkage, z[1::2], left, right)
            fallbacks += int(np.count_nonzero(fallback))
        level, constrained = new_level, new_constrained
    return CouplerMotion(z=z, level=level, constrained=constrained, closed=closed, fallbacks=fallbacks, keys=keys)


def exact_curve(linkage: FourBar, samples: int, branch: int = 1, *, interval: int = 0,
                phase: float = 0.0) -> np.ndarray:
    """Dense exact coupler curve (samples, 4) of the same curve ``key_positions`` samples (for plots)."""
    return key_positions(linkage, samples, branch, phase=phase, interval=interval).z


def deviation(linkage: FourBar, z: np.ndarray, *, measure: str = "slice",
              reference: np.ndarray | None = None) -> DeviationStats:
    """Relative deviation of positions ``z`` (N, 4) from the exact coupler curve, in percent.

    ``measure="slice"`` is the dissertation's: the distance to the exact planar quaternion with the same
    Z3, Z4 (the nearer of the slice's two circle intersections) over that quaternion's magnitude.  It is
    ill-conditioned where the coupler angle is extreme (the circles touch, so a small error in Z3, Z4
    moves the exact Z1, Z2 a long way, or leaves the slice without an exact position; such points are
    measured as by "nearest" and counted in ``unreachable``).  ``measure="nearest"`` is the distance to
    the nearest point of the exact curve (both branches of every input interval, densely sampled, or
    ``reference`` (M, 4)) over that point's magnitude, after normalizing Z3^2 + Z4^2 = 1.
    """
    if measure not in MEASURES:
        raise LinkageError(f"deviation measure must be one of {', '.join(MEASURES)} (got {measure!r})")
    z = np.asarray(z, dtype=float)
    if measure == "nearest":
        rel = _nearest_relative(linkage, z, reference)
        unreachable = np.zeros(len(z), dtype=bool)
    else:
        plus, minus, reachable = linkage.slice_solutions(z[:, 2], z[:, 3])
        d_plus = np.linalg.norm(plus - z[:, :2], axis=1)
        d_minus = np.linalg.norm(minus - z[:, :2], axis=1)
        nearest = np.where((d_plus <= d_minus)[:, None], plus, minus)
        ww = z[:, 2] ** 2 + z[:, 3] ** 2
        rel = np.minimum(d_plus, d_minus) / np.sqrt(np.sum(nearest ** 2, axis=1) + ww)
        unreachable = ~reachable
        if np.any(unreachable):
            rel[unreachable] = _nearest_relative(linkage, z[unreachable], reference)
    pct = 100.0 * rel
    return DeviationStats(max_pct=float(pct.max()), rms_pct=float(np.sqrt(np.mean(pct ** 2))),
                          argmax=int(np.argmax(pct)), unreachable=int(np.count_nonzero(unreachable)),
                          per_point=pct)


def _nearest_relative(linkage: FourBar, z: np.ndarray, reference: np.ndarray | None) -> np.ndarray:
    from scipy.spatial import cKDTree

    unit = pq_normalize(z)
    if reference is not None:
        ref = pq_normalize(reference)
        ref = np.concatenate((ref, -ref), axis=0)  # Z and -Z are the same position
        distance, index = cKDTree(ref).query(unit)
        return distance / np.linalg.norm(ref[index], axis=1)
    # Dense samples of every branch of every input interval, then four rounds of local resampling in theta1
    # around the nearest sample (each 1/32 of the previous step): sampling error ~1e-9 relative.
    pieces = []
    for lo, hi in linkage.input_range():
        theta = np.linspace(lo, hi, _REFERENCE_SAMPLES)
        for branch in (1, -1):
            pieces.append((theta, np.full(theta.shape, branch), np.full(theta.shape, lo), np.full(theta.shape, hi)))
    theta, branch, lo, hi = (np.concatenate(column) for column in zip(*pieces))
    ref = _exact_by_branch(linkage, theta, branch)
    ref = np.concatenate((ref, -ref), axis=0)
    _, index = cKDTree(ref).query(unit)
    index %= len(theta)
    best_theta, best_branch, best_lo, best_hi = theta[index], branch[index], lo[index], hi[index]
    step = (hi[index] - lo[index]) / (_REFERENCE_SAMPLES - 1)
    offsets = np.linspace(-1.0, 1.0, 65)
    for _ in range(4):
        grid = np.clip(best_theta[:, None] + step[:, None] * offsets[None, :], best_lo[:, None], best_hi[:, None])
        cand = _exact_by_branch(linkage, grid, np.broadcast_to(best_branch[:, None], grid.shape))
        dist = np.minimum(np.linalg.norm(cand - unit[:, None, :], axis=2),
                          np.linalg.norm(cand + unit[:, None, :], axis=2))
        rel = dist / np.linalg.norm(cand, axis=2)
        pick = np.argmin(rel, axis=1)
        best_theta = grid[np.arange(len(grid)), pick]
        best = rel[np.arange(len(grid)), pick]
        step = step / 32.0
    return best
