"""Compiled evaluation of the subdivision motion: per parameter, locate the quintic piece, form the curve's
jets by Horner's rule and from them the pose and its derivatives (or the dual velocity), in one pass.
"""

from __future__ import annotations

import math

import numpy as np

from ...geometry.quat import qmul1
from ...jit import inline_kernel, kernel
from ...scalar import cross3, vec_mul_conj1
from .quintic import _QUINTIC_JETS


# ------------------------------------------------------------------------------- compiled evaluation
# Per parameter: locate the quintic piece (``_locate``), form the curve's jets there (``_jets_at``: the basis of
# ``_QUINTIC_JETS`` by Horner's rule against the piece's six data rows), then the pose and its derivatives from
# them (``_separate_pose_at``, ``_screw_pose_at``, ``_dual_velocity_at``, ``_tip_dq_at``), in one pass without
# temporaries.  The formulas are term for term the numpy ones they replaced (tests/test_jit_subdivision.py).

@inline_kernel
def _slack(levels):
    """How far outside [0, n intervals] a parameter may lie (rounding in a time law) and be clipped onto it."""
    return 1e-9 * max(1.0, float(levels.size))


@inline_kernel
def _locate(levels, offset, x, slack):
    """(row of x's quintic piece in the pairs, local s in [0, 1], the level's 2^k as a float, key interval, x clipped
    onto [0, n intervals]); row -1 where x is farther outside than ``slack`` (or nan).  The last interval holds
    x = n, the last piece of an interval its end."""
    hi = float(levels.size)
    if not (x >= -slack and x <= hi + slack):
        return -1, 0.0, 0.0, 0, x
    x = min(max(x, 0.0), hi)
    span = int(x)
    if span > levels.size - 1:
        span = levels.size - 1
    count = 1 << levels[span]
    y = (x - span) * float(count)
    j = int(y)
    if j > count - 1:
        j = count - 1
    return offset[span] + j, y - j, float(count), span, x


@inline_kernel
def _horner(order, b, s):
    """The order-th s-derivative of basis function b at s, from ``_QUINTIC_JETS`` (a constant of the compiled code)."""
    c = _QUINTIC_JETS
    return ((((c[order, b, 5] * s + c[order, b, 4]) * s + c[order, b, 3]) * s + c[order, b, 2]) * s
            + c[order, b, 1]) * s + c[order, b, 0]


@inline_kernel
def _basis_at(order, s, scale):
    """The six basis functions' order-th s-derivatives at s, times scale."""
    return (_horner(order, 0, s) * scale, _horner(order, 1, s) * scale, _horner(order, 2, s) * scale,
            _horner(order, 3, s) * scale, _horner(order, 4, s) * scale, _horner(order, 5, s) * scale)


@inline_kernel
def _jets_at(pairs, row, s, steps, out, n):
    """out[o, n, c] = d^o/du^o of component c of the quintic piece ``row`` at local s (o < out.shape[0])."""
    scale = 1.0
    for o in range(out.shape[0]):
        b0, b1, b2, b3, b4, b5 = _basis_at(o, s, scale)
        for c in range(pairs.shape[2]):
            out[o, n, c] = (b0 * pairs[row, 0, c] + b1 * pairs[row, 1, c] + b2 * pairs[row, 2, c]
                            + b3 * pairs[row, 3, c] + b4 * pairs[row, 4, c] + b5 * pairs[row, 5, c])
        scale *= steps


@inline_kernel
def _curve_at(levels, offset, pairs, x, slack, out, n):
    """The curve's jets at x into out[:, n] (``_locate``, ``_jets_at``); returns (key interval, x clipped), the
    interval -1 where x lies outside the domain."""
    row, s, steps, span, x = _locate(levels, offset, x, slack)
    if row < 0:
        return -1, x
    _jets_at(pairs, row, s, steps, out, n)
    return span, x


@kernel
def _curve_kernel(levels, offset, pairs, u, clipped, span, out):
    """``HermiteCurve.pieces``: u clipped, its key interval and the curve's jets out (orders, m, C); returns the
    first u outside the domain (or -1)."""
    slack = _slack(levels)
    for n in range(u.size):
        span[n], clipped[n] = _curve_at(levels, offset, pairs, u[n], slack, out, n)
        if span[n] < 0:
            return n
    return -1


@inline_kernel
def _omega_times(wx, wy, wz, q, o, n):
    """The quaternion (omega, 0) q for the quaternion q[o, n, :4]: (q_w omega + omega x q_v, -omega . q_v)."""
    x, y, z, w = q[o, n, 0], q[o, n, 1], q[o, n, 2], q[o, n, 3]
    cx, cy, cz = cross3(wx, wy, wz, x, y, z)
    return w * wx + cx, w * wy + cy, w * wz + cz, -(wx * x + wy * y + wz * z)


@inline_kernel
def _dot4(a, o, i, b, p, j):
    """a[o, 0, i:i+4] . b[p, 0, j:j+4]."""
    return a[o, 0, i] * b[p, 0, j] + a[o, 0, i + 1] * b[p, 0, j + 1] + a[o, 0, i + 2] * b[p, 0, j + 2] \
        + a[o, 0, i + 3] * b[p, 0, j + 3]


@inline_kernel
def _vmc(q, o, i, p, j):
    """``vec_mul_conj1`` of q[o, 0, i:i+4] and q[p, 0, j:j+4]."""
    return vec_mul_conj1(q[o, 0, i], q[o, 0, i + 1], q[o, 0, i + 2], q[o, 0, i + 3],
                         q[p, 0, j], q[p, 0, j + 1], q[p, 0, j + 2], q[p, 0, j + 3])


@inline_kernel
def _dual_velocity_at(q, o):
    """``dualvel.dual_velocity`` (o = 1) or ``dual_velocity_derivative`` (o = 2) of the homogeneous dual-quaternion
    jets q (>= o + 1, 1, 8) = (R, S), (R', S'), ...: V = 2 vec(Q' Q*) / (Q Q*), V' = (2 vec(Q'' Q*) - V (Q Q*)') /
    (Q Q*), divided by the dual number Q Q* = |R|^2 + eps 2 R . S as (a + eps b) / (c + eps d) = a / c +
    eps (b / c - (a / c) (d / c)).  Returns the six components of omega (or omega') and v0 (or v0')."""
    norm2 = _dot4(q, 0, 0, q, 0, 0)
    dual = 2.0 * _dot4(q, 0, 0, q, 0, 4)
    r0, r1, r2 = _vmc(q, 1, 0, 0, 0)
    a0, a1, a2 = _vmc(q, 1, 0, 0, 4)
    b0, b1, b2 = _vmc(q, 1, 4, 0, 0)
    wx, wy, wz = 2.0 * r0 / norm2, 2.0 * r1 / norm2, 2.0 * r2 / norm2
    f = dual / norm2
    vx, vy, vz = 2.0 * (a0 + b0) / norm2 - wx * f, 2.0 * (a1 + b1) / norm2 - wy * f, 2.0 * (a2 + b2) / norm2 - wz * f
    if o == 1:
        return wx, wy, wz, vx, vy, vz
    dn = 2.0 * _dot4(q, 1, 0, q, 0, 0)
    dd = 2.0 * (_dot4(q, 1, 0, q, 0, 4) + _dot4(q, 1, 4, q, 0, 0))
    r0, r1, r2 = _vmc(q, 2, 0, 0, 0)
    a0, a1, a2 = _vmc(q, 2, 0, 0, 4)
    b0, b1, b2 = _vmc(q, 2, 4, 0, 0)
    n0, n1, n2 = 2.0 * r0 - wx * dn, 2.0 * r1 - wy * dn, 2.0 * r2 - wz * dn
    m0 = 2.0 * (a0 + b0) - (vx * dn + wx * dd)
    m1 = 2.0 * (a1 + b1) - (vy * dn + wy * dd)
    m2 = 2.0 * (a2 + b2) - (vz * dn + wz * dd)
    ux, uy, uz = n0 / norm2, n1 / norm2, n2 / norm2
    return ux, uy, uz, m0 / norm2 - ux * f, m1 / norm2 - uy * f, m2 / norm2 - uz * f


@inline_kernel
def _screw_pose_at(q, tip, quat, n):
    """Tip (interval frame) and unit quaternion and their derivatives (orders < tip.shape[0]) at sample n from the
    Hermite dual-quaternion jets q (orders, 1, 8): t = 2 vec(S R*) / |R|^2, the tip velocity v0 + omega x t and
    the quaternion rate (1/2) omega q from the dual velocity, order 2 from its derivative."""
    orders = tip.shape[0]
    norm2 = _dot4(q, 0, 0, q, 0, 0)
    norm = math.sqrt(norm2)
    for d in range(4):
        quat[0, n, d] = q[0, 0, d] / norm
    t0, t1, t2 = _vmc(q, 0, 4, 0, 0)
    t0, t1, t2 = 2.0 * t0 / norm2, 2.0 * t1 / norm2, 2.0 * t2 / norm2
    tip[0, n, 0], tip[0, n, 1], tip[0, n, 2] = t0, t1, t2
    if orders == 1:
        return
    wx, wy, wz, vx, vy, vz = _dual_velocity_at(q, 1)
    c0, c1, c2 = cross3(wx, wy, wz, t0, t1, t2)
    tip[1, n, 0], tip[1, n, 1], tip[1, n, 2] = vx + c0, vy + c1, vz + c2
    x, y, z, w = _omega_times(wx, wy, wz, quat, 0, n)
    quat[1, n, 0], quat[1, n, 1], quat[1, n, 2], quat[1, n, 3] = 0.5 * x, 0.5 * y, 0.5 * z, 0.5 * w
    if orders == 2:
        return
    ux, uy, uz, ax, ay, az = _dual_velocity_at(q, 2)
    c0, c1, c2 = cross3(ux, uy, uz, t0, t1, t2)
    e0, e1, e2 = cross3(wx, wy, wz, tip[1, n, 0], tip[1, n, 1], tip[1, n, 2])
    tip[2, n, 0], tip[2, n, 1], tip[2, n, 2] = ax + c0 + e0, ay + c1 + e1, az + c2 + e2
    x, y, z, w = _omega_times(ux, uy, uz, quat, 0, n)
    x1, y1, z1, w1 = _omega_times(wx, wy, wz, quat, 1, n)
    quat[2, n, 0], quat[2, n, 1], quat[2, n, 2], quat[2, n, 3] = \
        0.5 * (x + x1), 0.5 * (y + y1), 0.5 * (z + z1), 0.5 * (w + w1)


@inline_kernel
def _separate_pose_at(q, tip, quat, n):
    """Tip and unit quaternion R / |R| and their derivatives (orders < tip.shape[0]) at sample n from the jets q
    (orders, 1, 7) of (tip, R): |R|' = q . R', |R|'' = (|R'|^2 + R . R'' - |R|'^2) / |R| and the quotient rule."""
    orders = tip.shape[0]
    for o in range(orders):
        for d in range(3):
            tip[o, n, d] = q[o, 0, d]
    norm = math.sqrt(_dot4(q, 0, 3, q, 0, 3))
    for d in range(4):
        quat[0, n, d] = q[0, 0, 3 + d] / norm
    if orders == 1:
        return
    n1 = 0.0
    for d in range(4):
        n1 += quat[0, n, d] * q[1, 0, 3 + d]
    for d in range(4):
        quat[1, n, d] = (q[1, 0, 3 + d] - quat[0, n, d] * n1) / norm
    if orders == 2:
        return
    n2 = (_dot4(q, 1, 3, q, 1, 3) + _dot4(q, 0, 3, q, 2, 3) - n1 * n1) / norm
    for d in range(4):
        quat[2, n, d] = (q[2, 0, 3 + d] - 2.0 * quat[1, n, d] * n1 - quat[0, n, d] * n2) / norm


@kernel
def _pose_kernel(levels, offset, pairs, screw, frames, key_tip, key_quat, u, tip, quat):
    """``SubdivisionPath._pose_jets``: tip (orders, m, 3) and quat (orders, m, 4) at u; returns the first u outside
    the domain (or -1)."""
    slack = _slack(levels)
    q = np.empty((tip.shape[0], 1, pairs.shape[2]))
    for n in range(u.size):
        span, x = _curve_at(levels, offset, pairs, u[n], slack, q, 0)
        if span < 0:
            return n
        if screw:
            _screw_pose_at(q, tip, quat, n)
            for d in range(3):
                tip[0, n, d] += frames[span, d]
        else:
            _separate_pose_at(q, tip, quat, n)
        if x == math.floor(x):                    # a graded key: its pose exactly
            k = int(x)
            for d in range(3):
                tip[0, n, d] = key_tip[k, d]
            for d in range(4):
                quat[0, n, d] = key_quat[k, d]
    return -1


@inline_kernel
def _tip_dq_at(q, o, out, n):
    """out[n] = the order-o derivative of (R, (1/2) P R) from the jets q (> o, 1, 7) of (tip P, quaternion R):
    (1/2) P R, (1/2) (P' R + P R'), (1/2) (P'' R + 2 P' R' + P R'') (``geometry.quat.qmul1``)."""
    for d in range(4):
        out[n, d] = q[o, 0, 3 + d]
    x, y, z, w = qmul1(q[o, 0, 0], q[o, 0, 1], q[o, 0, 2], 0.0, q[0, 0, 3], q[0, 0, 4], q[0, 0, 5], q[0, 0, 6])
    if o == 1:
        a, b, c, d = qmul1(q[0, 0, 0], q[0, 0, 1], q[0, 0, 2], 0.0, q[1, 0, 3], q[1, 0, 4], q[1, 0, 5], q[1, 0, 6])
        x, y, z, w = x + a, y + b, z + c, w + d
    elif o == 2:
        a, b, c, d = qmul1(q[1, 0, 0], q[1, 0, 1], q[1, 0, 2], 0.0, q[1, 0, 3], q[1, 0, 4], q[1, 0, 5], q[1, 0, 6])
        e, f, g, h = qmul1(q[0, 0, 0], q[0, 0, 1], q[0, 0, 2], 0.0, q[2, 0, 3], q[2, 0, 4], q[2, 0, 5], q[2, 0, 6])
        x, y, z, w = x + 2.0 * a + e, y + 2.0 * b + f, z + 2.0 * c + g, w + 2.0 * d + h
    out[n, 4], out[n, 5], out[n, 6], out[n, 7] = 0.5 * x, 0.5 * y, 0.5 * z, 0.5 * w


@kernel
def _tip_dq_rows(q, o, out):
    """``_tip_dq`` of every row of the jets q (> o, m, 7) into out (m, 8)."""
    one = np.empty((o + 1, 1, q.shape[2]))
    for n in range(q.shape[1]):
        for p in range(o + 1):
            for c in range(q.shape[2]):
                one[p, 0, c] = q[p, n, c]
        _tip_dq_at(one, o, out, n)


@kernel
def _dual_velocity_kernel(levels, offset, pairs, screw, frames, u, omega, v0):
    """``SubdivisionPath.dual_velocity``: omega and v0 (m, 3) at u, world frame (screw: v0 of the interval frame
    moved to the workpiece origin, v0 - omega x frame); returns the first u outside the domain (or -1)."""
    slack = _slack(levels)
    q = np.empty((2, 1, pairs.shape[2]))
    dq = np.empty((2, 1, 8))
    for n in range(u.size):
        span, _ = _curve_at(levels, offset, pairs, u[n], slack, q, 0)
        if span < 0:
            return n
        if screw:
            wx, wy, wz, vx, vy, vz = _dual_velocity_at(q, 1)
            c0, c1, c2 = cross3(wx, wy, wz, frames[span, 0], frames[span, 1], frames[span, 2])
            vx, vy, vz = vx - c0, vy - c1, vz - c2
        else:
            _tip_dq_at(q, 0, dq[0], 0)
            _tip_dq_at(q, 1, dq[1], 0)
            wx, wy, wz, vx, vy, vz = _dual_velocity_at(dq, 1)
        omega[n, 0], omega[n, 1], omega[n, 2] = wx, wy, wz
        v0[n, 0], v0[n, 1], v0[n, 2] = vx, vy, vz
    return -1


@inline_kernel
def _piece_parameter(knots, p, w, lo, hi):
    """(u, k) of local w on key interval p: u = knots[p] + w k clipped onto [lo, hi] (the first and the last knot;
    nan stays nan), k = knots[p + 1] - knots[p]."""
    k = knots[p + 1] - knots[p]
    x = knots[p] + w * k
    if x < lo:
        x = lo
    elif x > hi:
        x = hi
    return x, k


@kernel
def _piece_kernel(knots, piece, w, u, k):
    """``SubdivisionPath._piece_u``; returns the first row whose interval the path does not have (or -1)."""
    lo, hi = knots[0], knots[knots.size - 1]
    for n in range(u.size):
        p = piece[n]
        if p < 0 or p >= knots.size - 1:
            return n
        u[n], k[n] = _piece_parameter(knots, p, w[n], lo, hi)
    return -1


@kernel
def _tip_speed_kernel(levels, offset, pairs, knots, piece, w, out):
    """|d tip/dw| = |d tip/du| k of a ``separate`` path (tip = the curve's first three components) at local w on
    key intervals ``piece``; returns the first row whose interval the path lacks or whose u is outside it (or -1)."""
    slack = _slack(levels)
    first, last = knots[0], knots[knots.size - 1]
    for n in range(out.size):
        p = piece[n]
        if p < 0 or p >= knots.size - 1:
            return n
        x, k = _piece_parameter(knots, p, w[n], first, last)
        row, s, steps, span, x = _locate(levels, offset, x, slack)
        if row < 0:
            return n
        b0, b1, b2, b3, b4, b5 = _basis_at(1, s, steps)
        acc = 0.0
        for c in range(3):
            v = (b0 * pairs[row, 0, c] + b1 * pairs[row, 1, c] + b2 * pairs[row, 2, c] + b3 * pairs[row, 3, c]
                 + b4 * pairs[row, 4, c] + b5 * pairs[row, 5, c])
            acc += v * v
        out[n] = math.sqrt(acc) * k
    return -1
