"""Compiled kernels of ``kinematics.rates``: the exact-axis joint rates and the directional differences.

``_axis_rates`` solves, sample by sample, J theta' = t' and J theta'' = t'' - H(theta', theta') for the rotary
rates of a tool-axis curve (``_damped_solve``: the 2x2 normal equations, damped at the pole); ``_stencil`` and
``_stencil_jets`` form the rows and the differences of ``rates.directional_jets``.  Each is the numpy formula
of ``rates`` term for term (tests/test_jit_biarc.py holds them against it).
"""

from __future__ import annotations

import numpy as np

from ..jit import inline_kernel, kernel
from ..scalar import cross3

CURV_STEP = 1e-4         # rad along theta', second directional differences (linear joints under TCP)


@inline_kernel
def _axis_second(u, jac, v_o, n, o, i, ro, ri):
    """H(r, r) of ``_axis_derivatives`` at row n for the rates (ro, ri) of the outer and the inner joint."""
    co0, co1, co2 = jac[n, 0, o], jac[n, 1, o], jac[n, 2, o]
    ci0, ci1, ci2 = jac[n, 0, i], jac[n, 1, i], jac[n, 2, i]
    a0, a1, a2 = cross3(u[0], u[1], u[2], co0, co1, co2)
    b0, b1, b2 = cross3(u[0], u[1], u[2], ci0, ci1, ci2)
    c0, c1, c2 = cross3(v_o[n, 0], v_o[n, 1], v_o[n, 2], ci0, ci1, ci2)
    hoo, hoi, hii = ro * ro, 2.0 * ro * ri, ri * ri
    return hoo * a0 + hoi * b0 + hii * c0, hoo * a1 + hoi * b1 + hii * c1, hoo * a2 + hoi * b2 + hii * c2


@kernel
def _second_rows(u, jac, v_o, r, o, i, out):
    for n in range(out.shape[0]):
        out[n, 0], out[n, 1], out[n, 2] = _axis_second(u, jac, v_o, n, o, i, r[n, o], r[n, i])


@inline_kernel
def _damped_solve(jac, n, r0, r1, r2, damping):
    """Damped least-squares theta of J theta = r for the 3x2 J = jac[n]: (J^T J + damping I) theta = J^T r,
    the 2x2 normal equations by Gaussian elimination with partial pivoting (as LAPACK's gesv).

    At the pole the outer column of J vanishes and the exact rate is unbounded; the inverse
    kinematics interpolates the outer angle across its pole zone instead.  The damping (the square
    of sin(pole_rad)) keeps the rates finite there, of the order of the interpolated ones; outside the
    zone it changes them by less than a factor 2 near its edge and not at all farther away (the time
    law's measured check catches the difference).
    """
    a00 = jac[n, 0, 0] * jac[n, 0, 0] + jac[n, 1, 0] * jac[n, 1, 0] + jac[n, 2, 0] * jac[n, 2, 0] + damping
    a01 = jac[n, 0, 0] * jac[n, 0, 1] + jac[n, 1, 0] * jac[n, 1, 1] + jac[n, 2, 0] * jac[n, 2, 1]
    a11 = jac[n, 0, 1] * jac[n, 0, 1] + jac[n, 1, 1] * jac[n, 1, 1] + jac[n, 2, 1] * jac[n, 2, 1] + damping
    b0 = jac[n, 0, 0] * r0 + jac[n, 1, 0] * r1 + jac[n, 2, 0] * r2
    b1 = jac[n, 0, 1] * r0 + jac[n, 1, 1] * r1 + jac[n, 2, 1] * r2
    if abs(a01) > abs(a00):             # pivot on the second row: [a01 a11; a00 a01] x = [b1; b0]
        f = a00 / a01
        x1 = (b0 - f * b1) / (a01 - f * a11)
        return (b1 - a11 * x1) / a01, x1
    f = a01 / a00
    x1 = (b1 - f * b0) / (a11 - f * a01)
    return (b0 - a01 * x1) / a00, x1


@inline_kernel
def _omega(q, p, n):
    """Vector part of 2 p q* at row n (q* = (-x, -y, -z, w)): the angular velocity of q for p = q'."""
    cx, cy, cz, cw = -q[n, 0], -q[n, 1], -q[n, 2], q[n, 3]
    px, py, pz, pw = p[n, 0], p[n, 1], p[n, 2], p[n, 3]
    return (2.0 * (pw * cx + px * cw + py * cz - pz * cy), 2.0 * (pw * cy - px * cz + py * cw + pz * cx),
            2.0 * (pw * cz + px * cy - py * cx + pz * cw))


@kernel
def _axis_rates(q, q1, q2, t, jac, u, v_o, o, i, damping, second, rot1, rot2):
    for n in range(q.shape[0]):
        wx, wy, wz = _omega(q, q1, n)
        tx, ty, tz = t[n, 0], t[n, 1], t[n, 2]
        t1x, t1y, t1z = cross3(wx, wy, wz, tx, ty, tz)
        rot1[n, 0], rot1[n, 1] = _damped_solve(jac, n, t1x, t1y, t1z, damping)
        if not second:
            rot2[n, 0], rot2[n, 1] = np.nan, np.nan
            continue
        vx, vy, vz = _omega(q, q2, n)
        a0, a1, a2 = cross3(vx, vy, vz, tx, ty, tz)
        b0, b1, b2 = cross3(wx, wy, wz, t1x, t1y, t1z)
        h0, h1, h2 = _axis_second(u, jac, v_o, n, o, i, rot1[n, o], rot1[n, i])
        rot2[n, 0], rot2[n, 1] = _damped_solve(jac, n, a0 + b0 - h0, a1 + b1 - h1, a2 + b2 - h2, damping)


@inline_kernel
def _step(a, b, n):
    """CURV_STEP / max(|a[n]| + 0.01 |b[n]|, 1e-12) (nan stays nan, as np.maximum)."""
    sa, sb = 0.0, 0.0
    for d in range(a.shape[1]):
        sa += a[n, d] * a[n, d]
    for d in range(b.shape[1]):
        sb += b[n, d] * b[n, d]
    scale = np.sqrt(sa) + np.sqrt(sb) * 1e-2
    if scale < 1e-12:
        scale = 1e-12
    return CURV_STEP / scale


@kernel
def _stencil(x, y, x1, y1, x2, y2, xs, ys, h, g):
    """Rows of fn's arguments: +h, -h (and with five blocks of rows: 0, +g, -g) along (x', y') and (x'', y'')."""
    m = x.shape[0]
    second = xs.shape[0] > 2 * m
    for n in range(m):
        h[n] = _step(y1, x1, n)
        g[n] = _step(y2, x2, n) if second else np.nan
        _stencil_rows(x, x1, x2, n, h[n], g[n], second, xs)
        _stencil_rows(y, y1, y2, n, h[n], g[n], second, ys)


@inline_kernel
def _stencil_rows(a, a1, a2, n, h, g, second, rows):
    m = a.shape[0]
    for d in range(a.shape[1]):
        rows[n, d] = a[n, d] + h * a1[n, d]
        rows[m + n, d] = a[n, d] - h * a1[n, d]
        if second:
            rows[2 * m + n, d] = a[n, d]
            rows[3 * m + n, d] = a[n, d] + g * a2[n, d]
            rows[4 * m + n, d] = a[n, d] - g * a2[n, d]


@kernel
def _stencil_jets(f, h, g, d1, d2):
    m = h.size
    second = f.shape[0] > 2 * m
    for n in range(m):
        for c in range(f.shape[1]):
            plus, minus = f[n, c], f[m + n, c]
            d1[n, c] = (plus - minus) / (2.0 * h[n])
            if second:
                d2[n, c] = ((plus - 2.0 * f[2 * m + n, c] + minus) / (h[n] * h[n])
                            + (f[3 * m + n, c] - f[4 * m + n, c]) / (2.0 * g[n]))
            else:
                d2[n, c] = np.nan


@kernel
def _solve_rows(jac, r, damping, out):
    """out[n] = the damped least-squares theta of J theta = r[n] for every row (``_damped_solve``)."""
    for n in range(out.shape[0]):
        out[n, 0], out[n, 1] = _damped_solve(jac, n, r[n, 0], r[n, 1], r[n, 2], damping)
