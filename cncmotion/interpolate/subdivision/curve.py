"""The evaluated component curve: quintic Hermite pieces through the refined points with their exact limit
tangents (C2 everywhere), and the dual quaternion of a (tip, quaternion) curve.
"""

from __future__ import annotations

import numpy as np

from ...errors import MotionError
from ..base import flat_parameters
from .eval_kernels import _curve_kernel, _tip_dq_rows


class HermiteCurve:
    """C2 component curve through refined points of the scheme: quintic Hermite pieces with limit tangents.

    Parameter u in [0, n-1] (point i at u = i); interval i holds its 2^levels[i] + 1 level points
    ``values``, their tangents times the level step and second derivatives times its square.
    ``curve(u, order)`` (order 0, 1, 2) returns
    (..., C); ``curve.pieces(u, order)`` also the interval index of each u.  ``bounds`` (n-1, k): the
    certified error figures of each interval (``fourpoint_curve``: the component distance; the pose
    path: mm, deg).  Evaluation is one compiled pass over the parameters (``_curve_kernel``).
    """

    def __init__(self, spans: list):
        self.levels = np.array([sp[0] for sp in spans], dtype=np.int64)
        self.bounds = np.array([sp[3] for sp in spans], dtype=float)
        counts = (1 << self.levels) + 1
        self._offset = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
        self.values = np.concatenate([sp[1] for sp in spans], axis=0)
        self.tangents = np.concatenate([sp[2] for sp in spans], axis=0)
        self.n_intervals = len(spans)
        self.accels = np.concatenate([sp[4] for sp in spans], axis=0)
        # the data of each quintic piece in one row: its two end points, scaled tangents and accelerations
        self._pairs = np.ascontiguousarray(np.stack((self.values[:-1], self.tangents[:-1], self.accels[:-1],
                                                     self.values[1:], self.tangents[1:], self.accels[1:]), axis=1))

    def level_points(self, i: int) -> np.ndarray:
        """The 2^levels[i] + 1 refined points of interval i (exact points of the limit curve)."""
        o = self._offset[i]
        return self.values[o:o + (1 << int(self.levels[i])) + 1]

    def pieces(self, u, order: int):
        """(u clipped, interval index, [curve, d/du, ...] up to ``order``) at u (each of u's shape)."""
        u = np.asarray(u, dtype=float)
        flat = flat_parameters(u)
        clipped, span = np.empty(flat.size), np.empty(flat.size, dtype=np.int64)
        out = np.empty((order + 1, flat.size, self._pairs.shape[2]))
        self._check(flat, _curve_kernel(self.levels, self._offset, self._pairs, flat, clipped, span,
                                        out))
        return (clipped.reshape(u.shape), span.reshape(u.shape),
                [v.reshape(u.shape + (self._pairs.shape[2],)) for v in out])

    def __call__(self, u, order: int = 0) -> np.ndarray:
        _check_order(order, 2)
        return self.pieces(u, order)[2][order]

    def _check(self, u, bad: int) -> None:
        """Raise for the kernels' first parameter outside [0, n-1] (``bad``; -1: none)."""
        if bad >= 0:
            raise MotionError(f"subdivision path evaluated at u = {float(u[bad])!r} outside [0, {self.n_intervals}]")


def _check_order(order, highest):
    if order not in range(highest + 1):
        raise MotionError(f"subdivision path derivatives of order 0..{highest} only (got {order!r})")


def _tip_dq(q: np.ndarray, order: int) -> np.ndarray:
    """(R, (1/2) P R) or its derivative of the given order (m, 8) for a (tip P, quaternion R) curve with the
    jets q (>= order + 1, m, 7) (``_tip_dq_at``, one compiled pass)."""
    q = np.ascontiguousarray(q, dtype=float)
    out = np.empty(q.shape[1:-1] + (8,))
    _tip_dq_rows(q.reshape(q.shape[0], -1, q.shape[-1]), order, out.reshape(-1, 8))
    return out
