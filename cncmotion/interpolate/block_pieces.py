"""A coarse smooth path presented with one piece per programmed block (the time law's contract, ``base.Path``).

Where ``interpolate.reduce`` has left out key poses that lie within the path tolerance, the smooth interpolator
builds its curve through the kept keys only: its pieces are the intervals between kept keys, fewer than the
run's blocks.  The time law needs one piece per motion block (feeds, rests, G93 times and the per-block
account are per block), so ``BlockPieces`` presents that coarse path with the block structure again: its knots
are the parameters t_b of the programmed key poses on the coarse curve (t_b = the coarse knot for a kept key,
the parameter of the nearest point of the curve for a left-out one; strictly increasing), and its piece b is
the coarse curve over [t_b, t_{b+1}].

The wrapper's parameter *is* the coarse path's parameter (the linear map of each piece onto [t_b, t_{b+1}] is
the identity), so poses, derivatives in u, joints, joint jets and the dual velocity are the coarse path's as
they are.  Only what is asked per piece and local parameter w changes, by the chain rule: a row on piece b at
w is the coarse piece p that holds u = t_b + w (t_{b+1} - t_b), at w' = (u - K_p) / (K_{p+1} - K_p), and
d/dw = r d/dw' with r = (t_{b+1} - t_b) / (K_{p+1} - K_p) (``feed_speed`` times r, ``piece_jets``' first
derivatives times r, second times r^2).  Where u is a coarse knot the coarse piece on the side of piece b is
taken (a biarc is only C1 at its keys: each side's second derivatives are its own).  Coarse knots inside a
block's piece are where the coarse curve may be only C1: they are ``curvature_breaks`` (the time law reads
the jump of the second derivatives there, none for a C2 path).

What this changes of the contract: a block's end is the point of the curve nearest its programmed key pose,
within the path tolerance of it (``reduce`` checks that), not the key pose exactly; the run's ends and every
key of tolerance 0 are kept, so there they are exact.  In a G93 run ``g93_split`` moves the block ends along
the curve to where the linear path's blocks end (its module docstring); the curve is the same.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel
from .base import Path, PathPoint, flat_parameters


class BlockPieces(Path):
    """The coarse path ``inner`` with piece b = [t_b, t_{b+1}] of its parameter (module docstring).

    ``knots`` (n_keys,) the t_b, strictly increasing, first and last the inner path's ends; ``inner`` the coarse
    path; ``kept`` (n_keys,) bool, the programmed keys the coarse path passes through; ``report`` a dict of what
    the reduction measured (``reduce.reduce_and_build``).
    """

    def __init__(self, inner: Path, knots: np.ndarray, kept: np.ndarray, report: dict | None = None):
        knots = np.ascontiguousarray(knots, dtype=float)
        inner_knots = np.asarray(inner.knots, dtype=float)
        if knots.ndim != 1 or knots.size < 2 or not np.all(np.diff(knots) > 0):
            raise ValueError("block knots must be strictly increasing (at least 2)")
        if knots[0] != inner_knots[0] or knots[-1] != inner_knots[-1]:
            raise ValueError("block knots must start and end where the coarse path does")
        self.inner = inner
        self.knots = knots
        self.kept = np.asarray(kept, dtype=bool)
        self.report = dict(report or {})
        self._inner_knots = inner_knots
        n_inner = inner_knots.size - 1
        # the coarse pieces each block's piece may touch: from the one holding t_b (right side) to the one
        # holding t_{b+1} (left side)
        self._first_inner = np.clip(np.searchsorted(inner_knots, knots[:-1], side="right") - 1, 0, n_inner - 1)
        self._last_inner = np.clip(np.searchsorted(inner_knots, knots[1:], side="left") - 1, 0, n_inner - 1)

    # -- geometry: the coarse path's, same parameter ----------------------------------------------------
    def __call__(self, u, order: int = 0) -> PathPoint:
        return self.inner(u, order)

    def orientation_at(self, u) -> np.ndarray:
        return self.inner.orientation_at(u)

    def curvature_breaks(self) -> np.ndarray:
        """The coarse path's curvature breaks and its knots strictly inside a block's piece (module docstring)."""
        inner = np.asarray(self.inner.curvature_breaks(), dtype=float)
        interior = self._inner_knots[1:-1]
        return self._inside_pieces(np.concatenate((inner, interior)))

    def quadrature_breaks(self) -> np.ndarray:
        return self._inside_pieces(np.asarray(self.inner.quadrature_breaks(), dtype=float))

    def _inside_pieces(self, u: np.ndarray) -> np.ndarray:
        """The parameters u that are not one of the block knots, sorted and unique."""
        u = np.unique(u)
        return u[~np.isin(u, self.knots) & (u > self.knots[0]) & (u < self.knots[-1])]

    # -- joints -------------------------------------------------------------------------------------------
    def joints(self, u, kinematics, seed_joints: np.ndarray) -> np.ndarray:
        return self.inner.joints(u, kinematics, seed_joints)

    @property
    def native_rates(self) -> bool:
        return bool(self.inner.native_rates)

    def joint_jets(self, u, seed_joints: np.ndarray, second: bool = True):
        return self.inner.joint_jets(u, seed_joints, second)

    def inner_rows(self, piece, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(coarse piece p, its local w', dw'/dw = r) of block pieces ``piece`` at local ``w`` (module docstring);
        a piece the path does not have is an ``IndexError``."""
        piece = np.asarray(piece).reshape(-1).astype(np.int64)
        w = flat_parameters(w)
        if piece.size != w.size:
            piece, w = (np.ascontiguousarray(a) for a in np.broadcast_arrays(piece, w))
        if piece.size and (piece.min() < 0 or piece.max() >= self.knots.size - 1):
            bad = piece[(piece < 0) | (piece >= self.knots.size - 1)][0]
            raise IndexError(f"block piece {bad} of a path with {self.knots.size - 1} pieces")
        return _inner_rows_kernel(self.knots, self._inner_knots, self._first_inner, self._last_inner, piece,
                                  np.ascontiguousarray(w, dtype=float))

    def feed_speed(self, piece, w, measure) -> np.ndarray:
        inner, w_inner, r = self.inner_rows(piece, w)
        measure = np.broadcast_to(np.asarray(measure).reshape(-1), inner.shape)
        return self.inner.feed_speed(inner, w_inner, measure) * r

    def piece_jets(self, piece, w):
        inner, w_inner, r = self.inner_rows(piece, w)
        j0, j1, j2 = self.inner.piece_jets(inner, w_inner)
        return j0, j1 * r[:, None], j2 * (r * r)[:, None]

    # -- what a report may ask ------------------------------------------------------------------------------
    @property
    def provides_dual_velocity(self) -> bool:
        return bool(self.inner.provides_dual_velocity)

    def dual_velocity(self, u):
        return self.inner.dual_velocity(u)


@kernel
def _inner_rows_kernel(knots, inner_knots, first_inner, last_inner, piece, w):
    """``BlockPieces.inner_rows`` in one pass, the numpy formulas per row: u = lo + w (hi - lo), the coarse piece
    ``searchsorted(inner_knots, u, "right") - 1`` (a bisection; NaN sorts last, as numpy's) clipped to the block's
    first and last coarse piece, w' = (u - K_p) / (K_p+1 - K_p) and r = (hi - lo) / (K_p+1 - K_p)."""
    m = piece.shape[0]
    inner = np.empty(m, dtype=np.int64)
    w_inner = np.empty(m)
    ratio = np.empty(m)
    n = inner_knots.shape[0]
    for r in range(m):
        b = piece[r]
        lo, hi = knots[b], knots[b + 1]
        u = lo + w[r] * (hi - lo)
        a, z = 0, n                       # the first index with u < inner_knots[index] (n: none)
        while a < z:
            mid = (a + z) >> 1
            if u < inner_knots[mid]:
                z = mid
            else:
                a = mid + 1
        p = min(max(a - 1, first_inner[b]), last_inner[b])
        k0, k1 = inner_knots[p], inner_knots[p + 1]
        inner[r] = p
        w_inner[r] = (u - k0) / (k1 - k0)
        ratio[r] = (hi - lo) / (k1 - k0)
    return inner, w_inner, ratio


__all__ = ["BlockPieces"]
