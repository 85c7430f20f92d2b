"""The pose-space polyline: straight tool-tip lines and slerp of the orientation between key poses.

What ``linear.build_linear`` builds for key poses without program data (``KeyPoses.program`` None: tests and
callers that only have poses), and the differences of a piecewise-smooth pose map that it and the linear path
take their pose derivatives from (``fd_pose``)."""

from __future__ import annotations

import numpy as np

from ..geometry.quat import qconj, qexp, qlog, qmul
from .base import KeyPoses, Path, PathPoint

# Step (in u, a block is one unit) of the central differences used where the joint map is not linear
# (the linear path under TCP) and for the derivatives of ``__call__``; the truncation error is ~1e-8 relative.
FD_STEP = 1e-4


class PosePolyline(Path):
    """Straight tool-tip lines and constant-rate rotation (slerp) between consecutive key poses."""

    def __init__(self, keys: KeyPoses):
        self.keys = keys
        self.tip = np.asarray(keys.tip_mm, dtype=float)
        self.quat = np.asarray(keys.quat, dtype=float)
        self.knots = np.arange(keys.n, dtype=float)
        self._rel = qlog(qmul(qconj(self.quat[:-1]), self.quat[1:]))     # rotation vector of each step

    def piece_of(self, u):
        u = np.asarray(u, dtype=float)
        piece = np.clip(np.floor(u).astype(np.int64), 0, self.keys.n - 2)
        return piece, u - piece

    def _pose(self, u):
        piece, w = self.piece_of(u)
        tip = self.tip[piece] + w[:, None] * (self.tip[piece + 1] - self.tip[piece])
        quat = qmul(self.quat[piece], qexp(w[:, None] * self._rel[piece]))
        return tip, quat

    def __call__(self, u, order: int = 0) -> PathPoint:
        u = np.asarray(u, dtype=float)
        shape = u.shape
        flat = u.reshape(-1)
        tip, quat = self._pose(flat) if order == 0 else fd_pose(self._pose, flat, order, self.knots)
        return PathPoint(tip.reshape(shape + (3,)), quat.reshape(shape + (4,)))


def fd_pose(pose, u, order, knots):
    """Derivative of order 1 or 2 of a piecewise-smooth pose map by differences inside each piece."""
    if order not in (1, 2):
        raise ValueError("order must be 0, 1 or 2")
    h = FD_STEP
    piece = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, len(knots) - 2)
    lo, hi = knots[piece] + h, knots[piece + 1] - h
    c = np.clip(u, lo, hi)
    (t0, q0), (t1, q1), (t2, q2) = (pose(c + k * h) for k in (-1, 0, 1))
    q0 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q0, q0)
    q2 = np.where(np.sum(q2 * q1, axis=-1, keepdims=True) < 0, -q2, q2)
    if order == 1:
        return (t2 - t0) / (2 * h), (q2 - q0) / (2 * h)
    return (t2 - 2 * t1 + t0) / h ** 2, (q2 - 2 * q1 + q0) / h ** 2
