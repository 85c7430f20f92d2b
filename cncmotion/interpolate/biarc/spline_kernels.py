"""Compiled kernels of ``biarc.spline``: the rational quadratic arcs' values, derivatives and speed.

Per parameter: find the arc (``_arc_index``: the arc of the previous u or the next one, else a binary search
over the breaks), then form C = (b0 P0 + b1 w P1 + b2 P2) / W and its u-derivatives by the quotient rule
(``_arc_jets``), the normalized curve's jets (``_unit_jets``) or |C'| (``_spline_speed``) in one pass without
temporaries; term for term the numpy formulas of tests/test_jit_biarc.py.
"""

from __future__ import annotations

import numpy as np

from ...jit import inline_kernel, kernel


@inline_kernel
def _arc_index(breaks, x, hint):
    """searchsorted(breaks, x, side="right") - 1 clipped to the arcs (nan: the last arc), trying first the arc
    ``hint`` and the one after it (increasing parameters walk the arcs in order)."""
    last = breaks.size - 2
    if breaks[hint] <= x and x < breaks[hint + 1]:
        return hint
    if hint < last and breaks[hint + 1] <= x and x < breaks[hint + 2]:
        return hint + 1
    if not x >= breaks[1]:
        return last if x != x else 0
    if x >= breaks[last]:
        return last
    lo, hi = 1, last                      # breaks[lo] <= x < breaks[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if breaks[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@kernel
def _locate(breaks, u, k, t):
    j = 0
    for n in range(u.size):
        j = _arc_index(breaks, u[n], j)
        k[n] = j
        t[n] = (u[n] - breaks[j]) / (breaks[j + 1] - breaks[j])


@inline_kernel
def _arc_jets(breaks, p0, wp1, p2, weight, x, j, out, n):
    """out[o, n] = d^o C / du^o (o < out.shape[0]) at x on arc j: C = (b0 P0 + b1 w P1 + b2 P2) / W with
    b0, b1, b2 = s^2, 2 t s, t^2 (s = 1 - t), W = b0 + b1 w + b2, its t-derivatives by the quotient rule
    (C' = (num' - C W') / W, C'' = (num'' - 2 C' W' - C W'') / W) and du = delta dt."""
    orders = out.shape[0]
    delta = breaks[j + 1] - breaks[j]
    t = (x - breaks[j]) / delta
    s = 1.0 - t
    b0, b1, b2 = s * s, 2.0 * t * s, t * t
    w = weight[j]
    den = b0 + b1 * w + b2
    e0, e1, e2 = -2.0 * s, 2.0 - 4.0 * t, 2.0 * t
    den1 = e0 + e1 * w + e2
    den2 = 2.0 - 4.0 * w + 2.0
    for d in range(p0.shape[1]):
        a, b, c = p0[j, d], wp1[j, d], p2[j, d]
        v = (b0 * a + b1 * b + b2 * c) / den
        out[0, n, d] = v
        if orders > 1:
            v1 = (e0 * a + e1 * b + e2 * c - v * den1) / den
            out[1, n, d] = v1 / delta
            if orders > 2:
                out[2, n, d] = (2.0 * a - 4.0 * b + 2.0 * c - 2.0 * v1 * den1 - v * den2) / den / (delta * delta)


@kernel
def _spline_jets(breaks, p0, wp1, p2, weight, u, out):
    j = 0
    for n in range(u.size):
        j = _arc_index(breaks, u[n], j)
        _arc_jets(breaks, p0, wp1, p2, weight, u[n], j, out, n)


@kernel
def _unit_jets(breaks, p0, wp1, p2, weight, u, out):
    orders = out.shape[0]
    dim = p0.shape[1]
    least = np.inf
    j = 0
    for n in range(u.size):
        j = _arc_index(breaks, u[n], j)
        _arc_jets(breaks, p0, wp1, p2, weight, u[n], j, out, n)
        r = 0.0
        for d in range(dim):
            r += out[0, n, d] * out[0, n, d]
        r = np.sqrt(r)
        if r < least or r != r:
            least = r
        if orders == 1:
            for d in range(dim):
                out[0, n, d] = out[0, n, d] / r
            continue
        r1 = 0.0                                    # d|C|/du = q . C'
        s11 = 0.0
        s02 = 0.0
        for d in range(dim):
            r1 += out[0, n, d] / r * out[1, n, d]
            if orders > 2:
                s11 += out[1, n, d] * out[1, n, d]
                s02 += out[0, n, d] * out[2, n, d]
        r2 = (s11 + s02 - r1 * r1) / r
        for d in range(dim):
            q = out[0, n, d] / r
            q1 = (out[1, n, d] - q * r1) / r
            out[0, n, d] = q
            out[1, n, d] = q1
            if orders > 2:
                out[2, n, d] = (out[2, n, d] - 2.0 * q1 * r1 - q * r2) / r
    return least


@kernel
def _spline_speed(breaks, p0, wp1, p2, weight, u, out):
    """|C'(u)| = |num' W - num W'| / (W^2 delta) with num' W - num W' = p0 (-2 s W - s^2 W')
    + wp1 ((2 - 4t) W - 2ts W') + p2 (2t W - t^2 W')."""
    j = 0
    for n in range(u.size):
        x = u[n]
        j = _arc_index(breaks, x, j)
        delta = breaks[j + 1] - breaks[j]
        t = (x - breaks[j]) / delta
        s = 1.0 - t
        w = weight[j]
        den = s * s + 2.0 * t * s * w + t * t
        den1 = -2.0 * s + (2.0 - 4.0 * t) * w + 2.0 * t
        c0 = -2.0 * s * den - s * s * den1
        c1 = (2.0 - 4.0 * t) * den - 2.0 * t * s * den1
        c2 = 2.0 * t * den - t * t * den1
        acc = 0.0
        for d in range(p0.shape[1]):
            v = c0 * p0[j, d] + c1 * wp1[j, d] + c2 * p2[j, d]
            acc += v * v
        out[n] = np.sqrt(acc) / (den * den * delta)
