"""Compiled kernel of ``refine``: a candidate level's points, limit tangents (Eq. 4.5) and second derivatives,
the Hermite curve at the level points and its certified bound, in one pass over the windows.
"""

from __future__ import annotations

import math

import numpy as np

from ...geometry.fourpoint import limit_tangent_at
from ...jit import inline_kernel, kernel
from ...scalar import max_nan, min_nan
from .quintic import _B_LEVEL

limit_tangent1 = inline_kernel(limit_tangent_at)      # Eq. 4.5 of one component, for the loops below


@inline_kernel
def _distance(a, i, b, j, lo, hi):
    """|a[i, lo:hi] - b[j, lo:hi]|."""
    acc = 0.0
    for c in range(lo, hi):
        d = a[i, c] - b[j, c]
        acc += d * d
    return math.sqrt(acc)


@inline_kernel
def _length(a, i, lo, hi):
    """|a[i, lo:hi]|."""
    acc = 0.0
    for c in range(lo, hi):
        acc += a[i, c] * a[i, c]
    return math.sqrt(acc)


@kernel
def _candidate_kernel(win, margin, level, w, double, start, n, first, key_accels, part_lo, part_hi, values, tangents,
                      accels, bounds, six, six_tangent, six_accel, bound_factor, d_reach):
    """``_candidate`` for every window r: its level-k data, the Hermite curve H at the level points, then per
    component part [lo, hi) the bound of the module docstring: on each level interval j the Bernstein
    coefficients (f_j, f_j + g_j / 3, f_(j+1) - g_(j+1) / 3, f_(j+1)) of the second derivative of H in the level
    step (f = H'' / 16, g = H''' / 64), herm_j their largest norm / 8, and
    e = max_j [max(|H - Q|(x_j), |H - Q|(x_(j+1))) + herm_j] + bound_factor D (D the largest second difference of
    Q centred within d_reach level steps of the interval; 4-point: 4 w and 1), rho = min_j [dist(0, chord_j) -
    herm_j], sigma = max_j [max(|H|(x_j), |H|(x_(j+1))) + herm_j] (maxima and minima nan-propagating, as
    numpy's).  Tangents and second derivatives at the level-k points: 4-point, Eq. 4.5 and the second
    difference at level k + 2; ``six``, the 6-point scheme's limit stencils ``six_tangent`` and ``six_accel``
    (9 points) there."""
    m, _, dim = win.shape
    steps = 1 << level
    points = values.shape[1]
    scale = 0.25 ** (level - 2)
    h = np.empty((steps + 1, dim))
    f = np.empty((steps + 1, dim))
    g = np.empty((steps + 1, dim))
    block = np.empty((6, dim))
    for r in range(m):
        at_start = double and start[r] == 0
        at_end = double and start[r] == n - 2
        for i in range(points):
            j = margin + 4 * i
            for c in range(dim):
                values[r, i, c] = win[r, j, c]
                if six:
                    tan, d2 = 0.0, 0.0
                    for o in range(9):
                        tan += six_tangent[o] * win[r, j + o - 4, c]
                        d2 += six_accel[o] * win[r, j + o - 4, c]
                else:
                    tan = limit_tangent1(win[r, j - 2, c], win[r, j - 1, c], win[r, j + 1, c], win[r, j + 2, c], w)
                    d2 = win[r, j - 1, c] - 2.0 * win[r, j, c] + win[r, j + 1, c]
                if i == 0 and at_start:
                    tan = 0.0
                    d2 = win[r, j, c] - 2.0 * win[r, j + 1, c] + win[r, j + 2, c]
                if i == points - 1 and at_end:
                    tan = 0.0
                    d2 = win[r, j, c] - 2.0 * win[r, j - 1, c] + win[r, j - 2, c]
                tangents[r, i, c] = 4.0 * tan
                accels[r, i, c] = 16.0 * d2
        for c in range(dim):
            if first:
                key_accels[r, 0, c] = accels[r, 0, c]
                key_accels[r, 1, c] = accels[r, points - 1, c]
            else:
                accels[r, 0, c] = key_accels[r, 0, c] * scale
                accels[r, points - 1, c] = key_accels[r, 1, c] * scale
        for p in range(points - 1):
            for c in range(dim):
                block[0, c], block[1, c], block[2, c] = values[r, p, c], tangents[r, p, c], accels[r, p, c]
                block[3, c], block[4, c], block[5, c] = values[r, p + 1, c], tangents[r, p + 1, c], accels[r, p + 1, c]
            for q in range(5 if p == points - 2 else 4):
                j = 4 * p + q
                for c in range(dim):
                    v0, v2, v3 = 0.0, 0.0, 0.0
                    for b in range(6):
                        v0 += _B_LEVEL[0, q, b] * block[b, c]
                        v2 += _B_LEVEL[2, q, b] * block[b, c]
                        v3 += _B_LEVEL[3, q, b] * block[b, c]
                    h[j, c], f[j, c], g[j, c] = v0, v2 / 16.0, v3 / 64.0
        exact = win[r]
        for k in range(part_lo.size):
            lo, hi = part_lo[k], part_hi[k]
            d_max = -np.inf
            for j in range(margin - d_reach, margin + steps + 1 + d_reach):
                acc = 0.0
                for c in range(lo, hi):
                    d = exact[j - 1, c] - 2.0 * exact[j, c] + exact[j + 1, c]
                    acc += d * d
                d_max = max_nan(d_max, math.sqrt(acc))
            e, rho, sigma = -np.inf, np.inf, -np.inf
            at_prev, norm_prev = _distance(h, 0, exact, margin, lo, hi), _length(h, 0, lo, hi)
            for j in range(steps):
                herm = -np.inf
                for i in range(4):
                    acc = 0.0
                    for c in range(lo, hi):
                        if i == 0:
                            b = f[j, c]
                        elif i == 1:
                            b = f[j, c] + g[j, c] / 3.0
                        elif i == 2:
                            b = f[j + 1, c] - g[j + 1, c] / 3.0
                        else:
                            b = f[j + 1, c]
                        acc += b * b
                    herm = max_nan(herm, math.sqrt(acc))
                herm = herm / 8.0
                at, norm = _distance(h, j + 1, exact, margin + j + 1, lo, hi), _length(h, j + 1, lo, hi)
                e = max_nan(e, max_nan(at_prev, at) + herm)
                sigma = max_nan(sigma, max_nan(norm_prev, norm) + herm)
                dd, ad = 0.0, 0.0                                 # distance from 0 to the chord [H_j, H_(j+1)]
                for c in range(lo, hi):
                    d = h[j + 1, c] - h[j, c]
                    dd += d * d
                    ad += h[j, c] * d
                t = -ad / (dd if dd > 0.0 else 1.0)
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
                acc = 0.0
                for c in range(lo, hi):
                    x = h[j, c] + t * (h[j + 1, c] - h[j, c])
                    acc += x * x
                rho = min_nan(rho, math.sqrt(acc) - herm)
                at_prev, norm_prev = at, norm
            bounds[r, k, 0] = e + bound_factor * d_max
            bounds[r, k, 1] = rho
            bounds[r, k, 2] = sigma
