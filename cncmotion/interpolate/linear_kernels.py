"""Compiled program axes of the linear path on its straight blocks and their corner blends.

``LinearPath.program_axes`` (and its ``feed_speed``, the norm of the d/du) is what the time law evaluates most:
the feed speed some 35 times per grid point (the Gauss-Legendre nodes of the grid intervals and of the Hermite
checks at three fractions), 9 M evaluations on LinuxCNC's impeller, and the axes at four points per grid point
(the TCP jets) and at every sample.  In numpy each evaluation went through a few dozen whole-array passes (the
line's start and delta, the blend masks, the gathers of every blended row); here one pass per row
(``line_axes_kernel``) gives the line's axes, P + w (P[b + 1] - P[b]) (the programmed points themselves at
w = 0 and 1), its delta or zero, and for a row on a blend (``linear_blend.apply_blends``: the tail blend where
w > 1 - tail, else the head blend where w < head; ``_blend_at``) its t = clip((u_local + l1) / (l1 + l2), 0, 1).
The blended rows' Bernstein basis stays numpy's (``blend_basis``: numpy's ``**`` is not the C library's pow on
every machine, and the digests are numpy's), and ``blend_axes_kernel`` sums it left to right over the control
points differenced ``order`` times, times 5!/(5 - order)!, over the span ** order (``_bernstein_sum``, whose
einsum sums in that order); ``feed_norms`` is numpy's norm of three terms.  Arcs and great-circle blocks are
left to the numpy formulas (``LinearPath._program_axes_numpy``).  ``tests/test_linear_kernels.py`` holds the
result against those formulas bit for bit.
"""

from __future__ import annotations

import numpy as np

from ..jit import inline_kernel, kernel

_BINOMIAL = {3: np.array([1.0, 3.0, 3.0, 1.0]), 4: np.array([1.0, 4.0, 6.0, 4.0, 1.0]),
             5: np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])}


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


@inline_kernel
def _blend_at(b, wr, head, tail, head_blend, tail_blend, before, after):
    """The corner blend (index, t) that block b's program axes at w lie on (``linear_blend.apply_blends``: the
    tail blend where w > 1 - tail, else the head blend where w < head; t = clip((u_local + l1) / (l1 + l2),
    0, 1)), or (-1, NaN) where they are on the line."""
    k = before.shape[0]
    if not k:
        return -1, np.nan
    if wr > 1.0 - tail[b]:
        blend, u_local = tail_blend[b], wr - 1.0
    elif wr < head[b]:
        blend, u_local = head_blend[b], wr
    else:
        return -1, np.nan
    if blend < 0:
        blend += k          # numpy's index -1 (a w beyond a block end without a blend): as numpy reads it
    l1 = before[blend]
    return blend, min(max((u_local + l1) / (l1 + after[blend]), 0.0), 1.0)


@kernel
def line_axes_kernel(piece, w, order, points, head, tail, head_blend, tail_blend, before, after):
    """Program axes (m, 6) of straight blocks ``piece`` (m,) at local w (m,), or their d^order/du^order (order
    0, 1, 2), where they are lines (``LinearPath.program_axes``: P + w D, the programmed points themselves at
    w = 0 and 1; D; 0), and for the rows on a corner blend (NaN rows) the blend's index (m,) and t (m,) as
    ``_blend_at`` gives them (-1 and NaN elsewhere)."""
    m = piece.shape[0]
    out = np.empty((m, 6))
    which = np.full(m, -1, dtype=np.int64)
    t_out = np.full(m, np.nan)
    for r in range(m):
        b = piece[r]
        wr = w[r]
        blend, t = _blend_at(b, wr, head, tail, head_blend, tail_blend, before, after)
        if blend >= 0:
            which[r] = blend
            t_out[r] = t
            for c in range(6):
                out[r, c] = np.nan
        elif order == 0:
            for c in range(6):
                if wr == 1.0:
                    out[r, c] = points[b + 1, c]
                elif wr == 0.0:
                    out[r, c] = points[b, c]
                else:
                    out[r, c] = points[b, c] + wr * (points[b + 1, c] - points[b, c])
        elif order == 1:
            for c in range(6):
                out[r, c] = points[b + 1, c] - points[b, c]
        else:
            for c in range(6):
                out[r, c] = 0.0
    return out, which, t_out


@kernel
def blend_axes_kernel(which, basis, order, before, after, dcontrol):
    """Program axes (m, 6) or their d^order/du^order on the corner blends ``which`` (m,) from the Bernstein basis
    of degree 5 - order (m, 6 - order) at their t (``blend_basis``) and the control points differenced
    ``order`` times (k, 6 - order, 6): summed left to right, times 5!/(5 - order)!, over the span ** order
    (``linear_blend.blend_axes``)."""
    m = which.shape[0]
    n = basis.shape[1]
    factor = 1.0 if order == 0 else (5.0 if order == 1 else 20.0)
    out = np.empty((m, 6))
    for r in range(m):
        blend = which[r]
        span = before[blend] + after[blend]
        scale = 1.0 if order == 0 else (span if order == 1 else span * span)
        for c in range(6):
            acc = 0.0
            for i in range(n):
                acc += basis[r, i] * dcontrol[blend, i, c]
            out[r, c] = (factor * acc) / scale
    return out


def blend_basis(t: np.ndarray, degree: int = 4) -> np.ndarray:
    """The Bernstein basis of ``degree`` (m, degree + 1) at t (m,), as ``linear_blend._bernstein_sum`` computes
    it (numpy's ``**`` is not the C library's pow on every machine: it stays numpy's)."""
    t = t[:, None]
    i = np.arange(degree + 1)
    return _BINOMIAL[degree] * t ** i * (1.0 - t) ** (degree - i)


__all__ = ["blend_axes_kernel", "blend_basis", "feed_norms", "line_axes_kernel"]
