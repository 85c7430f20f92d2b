"""G5 (cubic spline) and G5.1 (quadratic B-spline) in the XY plane, as LinuxCNC 2.9 moves along them.

The interpreter (``interp_convert.cc`` ``convert_spline``) makes one NURBS of weight-1 control points from
the current point: G5.1 X Y I J has the control points (current, current + (I, J), end), order 3; G5 X Y
I J P Q has (current, current + (I, J), end + (P, Q), end), order 4, where I J left out repeat the last
G5's (-P, -Q).  ``rs274 -g`` prints it as ``NURBS_FEED(order, ...)``; the controller's canon
(``emccanon.cc`` ``NURBS_FEED``) moves along it as biarcs: the knot range is cut into 4 x (control points)
equal steps, and each step from P(u0) to P(u1) with the unit tangents there becomes two tangent arcs
(``biarc``, equal tangent lengths), an arc whose chord is along its tangent being a straight feed.  The
points come from the clamped uniform knot vector and the Cox-de Boor recursion of
``nurbs_additional_functions.cc`` (``nurbs_G5_*``), the tangents from its central difference (DU = 1e-5).

:func:`spline_pieces` gives those moves; a step whose biarc LinuxCNC cannot fit (it then moves nowhere
for that step and continues from there with arcs that no longer meet) is refused by the caller.
"""

from __future__ import annotations

import math

SPLINES = {50: 4, 51: 3}  # G5, G5.1 (ten times the number) -> the order of the NURBS they make
_AXES = "xyzabc"
DU = 1e-5          # the tangent's difference step (nurbs_additional_functions.cc)
STRAIGHT_DEN = 1e-6  # arc(): below this the arc is a straight feed (emccanon.cc)


class BiarcFailure(ValueError):
    """LinuxCNC's biarc() finds no fit for one step of the spline."""


def knot_vector(n, k):
    """Clamped uniform knots of n + 1 control points and order k (nurbs_G5_knot_vector_creator)."""
    return [0 if i < k else (i - k + 1 if i <= n else n - k + 2) for i in range(n + k + 1)]


def _basis(i, k, u, knots):
    if k == 1:
        return 1.0 if knots[i] <= u <= knots[i + 1] else 0.0
    left = knots[i + k - 1] - knots[i]
    right = knots[i + k] - knots[i + 1]
    if left == 0 and right != 0:
        return (knots[i + k] - u) * _basis(i + 1, k - 1, u, knots) / right
    if right == 0 and left != 0:
        return (u - knots[i]) * _basis(i, k - 1, u, knots) / left
    if left == 0 and right == 0:
        return 0.0
    return ((u - knots[i]) * _basis(i, k - 1, u, knots) / left
            + (knots[i + k] - u) * _basis(i + 1, k - 1, u, knots) / right)


def point(u, k, points, knots):
    """P(u) of weight-1 control points (nurbs_G5_point)."""
    weights = [_basis(i, k, u, knots) for i in range(len(points))]
    den = sum(weights)
    return (sum(p[0] * w / den for p, w in zip(points, weights)),
            sum(p[1] * w / den for p, w in zip(points, weights)))


def tangent(u, k, points, knots):
    """Unit tangent at u by the central difference LinuxCNC takes (nurbs_G5_tangent)."""
    umax = len(points) - 1 - k + 2
    lo, hi = max(0.0, u - DU), min(umax, u + DU)
    p1, p3 = point(lo, k, points, knots), point(hi, k, points, knots)
    return _unit((p3[0] - p1[0]) / (hi - lo), (p3[1] - p1[1]) / (hi - lo))


def _unit(x, y):
    h = math.hypot(x, y)
    return (x / h, y / h) if h != 0 else (x, y)


def _arc(p0, p1, d):
    """('arc', end, centre, turn) or ('line', end) from p0 to p1 leaving p0 along unit d (emccanon's arc())."""
    x, y = p1[0] - p0[0], p1[1] - p0[1]
    den = 2 * (y * d[0] - x * d[1])
    if abs(den) > STRAIGHT_DEN:
        r = -(x * x + y * y) / den
        return ("arc", p1, (p0[0] + d[1] * r, p0[1] - d[0] * r), 1 if r < 0 else -1)
    return ("line", p1)


def _biarc(p0, ts, p4, te, r=1.0):
    ts, te = _unit(*ts), _unit(*te)
    vx, vy = p0[0] - p4[0], p0[1] - p4[1]
    c = vx * vx + vy * vy
    b = 2 * (vx * (r * ts[0] + te[0]) + vy * (r * ts[1] + te[1]))
    a = 2 * r * (ts[0] * te[0] + ts[1] * te[1] - 1)
    if a == 0:  # equal tangents: LinuxCNC divides by zero here; the step is straight
        return [("line", p4)]
    discr = b * b - 4 * a * c
    if discr < 0:
        raise BiarcFailure("no biarc through the step")
    disq = math.sqrt(discr)
    beta1, beta2 = (-b - disq) / 2 / a, (-b + disq) / 2 / a
    if beta1 > 0 and beta2 > 0:
        raise BiarcFailure("both biarc solutions are positive")
    beta = max(beta1, beta2)
    alpha = beta * r
    ab = alpha + beta
    p1 = (p0[0] + alpha * ts[0], p0[1] + alpha * ts[1])
    p3 = (p4[0] - beta * te[0], p4[1] - beta * te[1])
    p2 = ((p1[0] * beta + p3[0] * alpha) / ab, (p1[1] * beta + p3[1] * alpha) / ab)
    tm = _unit(p3[0] - p2[0], p3[1] - p2[1])
    return [_arc(p0, p2, ts), _arc(p2, p4, tm)]


def spline_pieces(points, k):
    """The moves LinuxCNC's canon makes of the NURBS of weight-1 control ``points`` [(x, y)] and order
    ``k``: a list of ('arc', end, centre, turn) and ('line', end); the last piece ends on the last control point."""
    n = len(points) - 1
    umax = n - k + 2
    div = len(points) * 4
    knots = knot_vector(n, k)
    p0, t0 = point(0.0, k, points, knots), tangent(0.0, k, points, knots)
    pieces = []
    for i in range(1, div + 1):
        u = umax * i / div
        p1, t1 = point(u, k, points, knots), tangent(u, k, points, knots)
        if i == div:
            p1 = tuple(points[-1])
        pieces += _biarc(p0, t0, p1, t1)
        p0, t0 = p1, t1
    return pieces


class SplineMoves:
    """The executor's G5 / G5.1 block (a part of ``execute.Executor``)."""

    def _spline(self, src, k, ln, w, other_words, start, col, fail):
        """G5 / G5.1 from ``start`` to ``self.end``: the biarcs LinuxCNC's canon moves along (``splines``)."""
        name = "G5" if self.motion == 50 else "G5.1"
        if self.plane != 170:
            raise fail("g", f"{name} outside the XY plane", f"G17 with {name} (as LinuxCNC)")
        if self.comp.side:
            raise fail("g", f"{name} with cutter radius compensation on", f"G40 before {name} (as LinuxCNC)")
        if self.feed_mode == 930:
            raise fail("g", f"{name} under G93 inverse time is not supported", f"G94 with {name}")
        if self.feed == 0.0:
            raise fail("gf", f"{name} with a zero feed rate", "an F word > 0 before the spline")
        if any(ch in w for ch in "zabc"):
            raise fail("zabc", f"{name} with Z, A, B or C words: splines move in X and Y only", f"{name} X Y ...")
        x0, y0, x1, y1 = start[0], start[1], self.end[0], self.end[1]
        if self.motion == 51:
            if "i" not in w or "j" not in w:
                raise fail("g", "G5.1 without both I and J", "G5.1 X Y I J")
            points = [(x0, y0), (x0 + w["i"][0], y0 + w["j"][0]), (x1, y1)]
        else:
            if ("i" in w) != ("j" in w):
                raise fail("ij", "G5 with only one of I and J", "both I and J, or neither (the last G5's -P -Q)")
            i, j = (w["i"][0], w["j"][0]) if "i" in w else self.spline_ij
            if "p" not in w or "q" not in w:
                raise fail("g", "G5 without both P and Q", "G5 X Y [I J] P Q")
            p, q = w["p"][0], w["q"][0]
            points = [(x0, y0), (x0 + i, y0 + j), (x1 + p, y1 + q), (x1, y1)]
            self.spline_ij = (-p, -q)
        try:
            pieces = spline_pieces(points, SPLINES[self.motion])
        except BiarcFailure as exc:
            raise fail("g", f"{name}: LinuxCNC's biarc fit of this spline fails on one of its steps ({exc}), "
                       "where it leaves the step out and goes on with arcs that do not meet: not reproduced",
                       "a spline LinuxCNC moves along continuously") from None
        first = len(self.b_count)
        words = other_words
        for piece in pieces:
            end = piece[1]
            if piece[0] == "arc":
                c1, c2 = piece[2]
                if not self.arc_absolute:
                    c1, c2 = c1 - self.emitted[0], c2 - self.emitted[1]
                move = [("g", 3.0 if piece[3] > 0 else 2.0, col), ("i", c1, col), ("j", c2, col)]
            else:
                move = [("g", 1.0, col)]
            axes = [("x", end[0], col), ("y", end[1], col)] + [(ch, self.end[a], col) for a, ch in enumerate(_AXES)
                                                                 if a >= 2 and self.end[a] != self.emitted[a]]
            self._emit(src, k, ln, words + move + axes)
            words = []
        self.end[0], self.end[1] = x1, y1
        self.spline_blocks.append((first, len(self.b_count), SPLINES[self.motion]))
