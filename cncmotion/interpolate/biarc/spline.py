"""Rational quadratic splines in standard form (Eqs. 3.22-3.23) and the biarcs built of them (Eqs. 3.28-3.31).

A ``RationalQuadraticSpline`` is a chain of rational quadratic Bezier arcs with end weights 1 in any dimension
(R^4 for the orientation, R^3 for the position).  ``biarc_spline`` joins points with given tangents by two
arcs per interval with alpha = beta (so the curve is C1 at every point and at every arc junction Q2).
"""

from __future__ import annotations

import numpy as np

from ..base import flat_parameters
from .spline_kernels import _locate, _spline_jets, _spline_speed, _unit_jets


class RationalQuadraticSpline:
    """Piecewise rational quadratic Bezier arcs in standard form (end weights 1, Eqs. 3.22-3.23).

    breaks: (n_arcs + 1,) strictly increasing parameters of the arc ends.
    ctrl:   (n_arcs, 3, dim) control points P0, P1, P2 of each arc.
    weight: (n_arcs,) middle weight of each arc (> 0).

    Evaluation is one compiled pass over the parameters (``_spline_jets``, ``_spline_speed``): each u finds
    its arc (``_arc_index``: the arc of the previous u or the next one, else a binary search; the arc k with
    breaks[k] <= u < breaks[k + 1], the first arc below the domain and the last from its end on, as
    ``searchsorted(breaks, u, side="right") - 1`` clipped) and the arc's value and derivatives are formed
    there without temporaries.
    """

    def __init__(self, breaks: np.ndarray, ctrl: np.ndarray, weight: np.ndarray):
        self.breaks = np.ascontiguousarray(breaks, dtype=float)
        self.ctrl = np.asarray(ctrl, dtype=float)
        self.weight = np.ascontiguousarray(weight, dtype=float)
        self._p0 = np.ascontiguousarray(self.ctrl[:, 0])
        self._wp1 = np.ascontiguousarray(self.ctrl[:, 1] * self.weight[:, None])
        self._p2 = np.ascontiguousarray(self.ctrl[:, 2])

    @property
    def dim(self) -> int:
        return int(self.ctrl.shape[-1])

    def locate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc index and local parameter t in [0, 1] (Eq. 3.32) of flat parameters u (in the domain)."""
        u = flat_parameters(u)
        k = np.empty(u.size, dtype=np.int64)
        t = np.empty(u.size)
        _locate(self.breaks, u, k, t)
        return k, t

    def __call__(self, u, order: int = 0) -> np.ndarray:
        """C(u) or its derivative d^order C / du^order (order 0, 1, 2), shape u.shape + (dim,)."""
        return derivative_of_order(self, u, order)

    def jets(self, u, max_order: int = 2) -> list[np.ndarray]:
        """[C(u), C'(u), ...] up to ``max_order`` (<= 2), each u.shape + (dim,), located once."""
        u = np.asarray(u, dtype=float)
        out = np.empty((min(max_order, 2) + 1, u.size, self.dim))
        _spline_jets(self.breaks, self._p0, self._wp1, self._p2, self.weight, flat_parameters(u), out)
        return [v.reshape(u.shape + (self.dim,)) for v in out]

    def unit_jets(self, u, max_order: int = 2) -> tuple[list[np.ndarray], float]:
        """[C/|C|, (C/|C|)', (C/|C|)''] up to ``max_order`` (flat u, each (m, dim)) and the least |C| (nan if
        some |C| is nan, inf for no u): the derivatives of the normalized curve by the quotient rule,
        |C|' = q . C', |C|'' = (|C'|^2 + C . C'' - |C|'^2) / |C|, q' = (C' - q |C|') / |C| and
        q'' = (C'' - 2 q' |C|' - q |C|'') / |C|, in the same pass as C."""
        u = flat_parameters(u)
        out = np.empty((min(max_order, 2) + 1, u.size, self.dim))
        least = _unit_jets(self.breaks, self._p0, self._wp1, self._p2, self.weight, u, out)
        return list(out), least

    def speed(self, u) -> np.ndarray:
        """|C'(u)| (u.shape): the quotient rule's numerator num' W - num W' over W^2 without forming C."""
        u = np.asarray(u, dtype=float)
        out = np.empty(u.size)
        _spline_speed(self.breaks, self._p0, self._wp1, self._p2, self.weight, flat_parameters(u), out)
        return out.reshape(u.shape)




def derivative_of_order(curve, u, order: int) -> np.ndarray:
    """``curve.jets(u, order)[order]`` for order 0, 1 or 2 (a ``ValueError`` for any other)."""
    if order not in (0, 1, 2):
        raise ValueError("order must be 0, 1 or 2")
    return curve.jets(u, order)[order]


def biarc_spline(points: np.ndarray, tangents: np.ndarray, knots: np.ndarray,
                 w1: np.ndarray, w3: np.ndarray) -> RationalQuadraticSpline:
    """Biarcs through ``points`` (n, dim) with derivatives ``tangents`` (n, dim) at ``knots`` (n,).

    Key interval i gets the arcs (Q0, Q1, Q2) with weight w1[i] and (Q2, Q3, Q4) with weight w3[i],
    Eqs. 3.28-3.31 with alpha = beta = h / (2 (w1 + w3)) and the interval split in the ratio w1 : w3.
    """
    h = np.diff(knots)
    wsum = w1 + w3
    alpha = (h / (2.0 * wsum))[:, None]
    q0, q4 = points[:-1], points[1:]
    q1 = q0 + alpha * tangents[:-1]
    q3 = q4 - alpha * tangents[1:]
    q2 = 0.5 * (q1 + q3)
    n_seg = h.size
    ctrl = np.empty((2 * n_seg, 3, points.shape[1]))
    ctrl[0::2, 0], ctrl[0::2, 1], ctrl[0::2, 2] = q0, q1, q2
    ctrl[1::2, 0], ctrl[1::2, 1], ctrl[1::2, 2] = q2, q3, q4
    weight = np.empty(2 * n_seg)
    weight[0::2], weight[1::2] = w1, w3
    breaks = np.empty(2 * n_seg + 1)
    breaks[0:-1:2] = knots[:-1]
    breaks[1::2] = knots[:-1] + h * w1 / wsum
    breaks[-1] = knots[-1]
    # Keys exactly on the knots they were given (no rounding from the split arithmetic).
    breaks[2:-1:2] = knots[1:-1]
    return RationalQuadraticSpline(breaks, ctrl, weight)
