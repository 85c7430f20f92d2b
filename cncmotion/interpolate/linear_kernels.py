"""Compiled program axes of the linear path on its straight blocks and their corner blends.

``LinearPath.program_axes`` (and its ``feed_speed``, the norm of the d/du) is what the time law evaluates most:
the feed speed some 20 times per grid point (the 8 Gauss-Legendre nodes of the grid interval, 3 for each of the
Hermite checks at three fractions, ``timelaw.grid._hermite_certified``, and the speed and its difference quotient),
5.5 M evaluations on LinuxCNC's impeller, and the axes at three or four points per grid point (the TCP jets) and
at every sample.  In numpy each evaluation went through a few dozen whole-array passes (the
line's start and delta, the blend masks, the gathers of every blended row); here one pass per row
(``line_axes_kernel``) gives the line's axes, P + w (P[b + 1] - P[b]) (the programmed points themselves at
w = 0 and 1), its delta or zero, and for a row on a blend (``linear_blend.apply_blends``: the tail blend where
w > 1 - tail, else the head blend where w < head) its t = clip((u_local + l1) / (l1 + l2), 0, 1).
The blended rows' powers of t and 1 - t stay numpy's (``blend_powers``: numpy's ``**`` is not the C library's
pow on every machine, and the digests are numpy's); ``blend_axes_kernel`` forms the Bernstein basis
binom_i t^i (1 - t)^(n - i) and sums it left to right over the control points differenced ``order`` times, times 5!/(5 - order)!, over the span ** order (``_bernstein_sum``, whose
einsum sums in that order); ``feed_norms`` is numpy's norm of three terms.  Arcs and great-circle blocks are
left to the numpy formulas (``LinearPath._program_axes_numpy``).  ``tests/test_jit_linear.py`` holds the
result against those formulas bit for bit.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel

# binomial coefficients C(n, i) in row n (0 past i = n)
_BINOMIAL = np.array([[1.0, 0, 0, 0, 0, 0], [1.0, 1, 0, 0, 0, 0], [1.0, 2, 1, 0, 0, 0], [1.0, 3, 3, 1, 0, 0],
                      [1.0, 4, 6, 4, 1, 0], [1.0, 5, 10, 10, 5, 1]])


@kernel
def feed_norms(d, rotary):
    """|d[:, :3]| (m,), or |d[:, 3:]| where ``rotary`` (m,): numpy's norm of three terms, the squares summed left
    to right (``LinearPath.feed_speed`` of the program axes' d/du (m, 6))."""
    m = d.shape[0]
    out = np.empty(m)
    for r in range(m):
        c = 3 if rotary[r] else 0
        out[r] = np.sqrt(d[r, c] * d[r, c] + d[r, c + 1] * d[r, c + 1] + d[r, c + 2] * d[r, c + 2])
    return out


@kernel
def line_axes_kernel(piece, w, order, points, head, tail, head_blend, tail_blend, before, after):
    """Program axes (m, 6) of straight blocks ``piece`` (m,) at local w (m,), or their d^order/du^order (order
    0, 1, 2), where they are lines (``LinearPath.program_axes``: P + w D, the programmed points themselves at
    w = 0 and 1; D; 0), NaN on the rows on a corner blend; and those rows (n,), their blends (n,) and t (n,):
    the tail blend where w > 1 - tail, else the head blend where w < head (``linear_blend.apply_blends``),
    t = clip((u_local + l1) / (l1 + l2), 0, 1)."""
    m = piece.shape[0]
    out = np.empty((m, 6))
    rows = np.empty(m, dtype=np.int64)
    which = np.empty(m, dtype=np.int64)
    t_out = np.empty(m)
    n = 0
    k = before.shape[0]
    for r in range(m):
        b = piece[r]
        wr = w[r]
        on_blend = False
        blend = 0
        u_local = wr
        if k:
            if wr > 1.0 - tail[b]:
                on_blend, blend, u_local = True, tail_blend[b], wr - 1.0
            elif wr < head[b]:
                on_blend, blend = True, head_blend[b]
        if on_blend:
            if blend < 0:
                blend += k          # numpy's index -1 (a w beyond a block end without a blend): as numpy reads it
            l1 = before[blend]
            rows[n] = r
            which[n] = blend
            t_out[n] = min(max((u_local + l1) / (l1 + after[blend]), 0.0), 1.0)
            n += 1
            for c in range(6):
                out[r, c] = np.nan
            continue
        if order == 0:
            if wr == 1.0:
                for c in range(6):
                    out[r, c] = points[b + 1, c]
            elif wr == 0.0:
                for c in range(6):
                    out[r, c] = points[b, c]
            else:
                for c in range(6):
                    out[r, c] = points[b, c] + wr * (points[b + 1, c] - points[b, c])
        elif order == 1:
            for c in range(6):
                out[r, c] = points[b + 1, c] - points[b, c]
        else:
            for c in range(6):
                out[r, c] = 0.0
    return out, rows[:n], which[:n], t_out[:n]


@kernel
def blend_axes_kernel(out, rows, which, t, t_powers, s_powers, order, before, after, dcontrol):
    """Program axes or their d^order/du^order into ``out`` (m, 6) at ``rows`` (n,), which lie on the corner blends
    ``which`` (n,) at t (n,), from the powers 2 .. d of t and of 1 - t (n, d - 1 each, d = 5 - order:
    ``blend_powers``) and the control points differenced ``order`` times (k, d + 1, 6): the Bernstein basis
    binom_i t^i (1 - t)^(d - i) summed left to right, times 5!/(5 - order)!, over the span ** order
    (``linear_blend.blend_axes``)."""
    m = which.shape[0]
    n = t_powers.shape[1] + 1
    binom = _BINOMIAL[n]
    factor = 1.0 if order == 0 else (5.0 if order == 1 else 20.0)
    tp = np.empty(n + 1)
    sp = np.empty(n + 1)
    basis = np.empty(n + 1)
    for r in range(m):
        blend = which[r]
        span = before[blend] + after[blend]
        scale = 1.0 if order == 0 else (span if order == 1 else span * span)
        tp[0], tp[1] = 1.0, t[r]
        sp[0], sp[1] = 1.0, 1.0 - t[r]
        for i in range(2, n + 1):
            tp[i] = t_powers[r, i - 2]
            sp[i] = s_powers[r, i - 2]
        for i in range(n + 1):
            basis[i] = binom[i] * tp[i] * sp[n - i]
        for c in range(6):
            acc = 0.0
            for i in range(n + 1):
                acc += basis[i] * dcontrol[blend, i, c]
            out[rows[r], c] = (factor * acc) / scale


def blend_powers(t: np.ndarray, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """t^i and (1 - t)^i (m, degree - 1 each, i = 2 .. degree) as ``linear_blend._bernstein_sum`` computes them:
    numpy's ``**`` (not the C library's pow on every machine, and the digests are numpy's).  The exponents 0 and
    1, for which numpy's ``**`` gives 1 and the base itself (tests/test_jit_linear.py), are the kernel's."""
    i = np.arange(2, degree + 1)
    return t[:, None] ** i, (1.0 - t)[:, None] ** i


__all__ = ["blend_axes_kernel", "blend_powers", "feed_norms", "line_axes_kernel"]
