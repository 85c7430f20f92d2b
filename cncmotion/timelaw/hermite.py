"""The quintic Hermite inverse u(s) of a grid interval (the sampler's solution of the interpolation equation)."""

from __future__ import annotations

import numpy as np

from ..jit import kernel


@kernel
def _hermite_u(z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1):
    d0, d1 = h / sigma0, h / sigma1
    dd0, dd1 = -h * h * dsigma0 / sigma0 ** 3, -h * h * dsigma1 / sigma1 ** 3
    # the polynomial in the power basis of z, from the Hermite data (a0 = u0, a1 = d0, a2 = dd0 / 2)
    du = u1 - u0
    a3 = 10.0 * du - 6.0 * d0 - 4.0 * d1 - 1.5 * dd0 + 0.5 * dd1
    a4 = -15.0 * du + 8.0 * d0 + 7.0 * d1 + 1.5 * dd0 - dd1
    a5 = 6.0 * du - 3.0 * d0 - 3.0 * d1 - 0.5 * dd0 + 0.5 * dd1
    u = u0 + z * (d0 + z * (0.5 * dd0 + z * (a3 + z * (a4 + z * a5))))
    return min(max(u, min(u0, u1)), max(u0, u1))


@kernel
def _hermite_loop(z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1):
    out = np.empty(z.shape[0])
    for k in range(z.shape[0]):
        out[k] = _hermite_u(z[k], u0[k], u1[k], h[k], sigma0[k], sigma1[k], dsigma0[k], dsigma1[k])
    return out


def hermite_inverse(z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1):
    """u at the fraction z in [0, 1] of a grid interval's measure, by the quintic Hermite interpolant of the
    inverse map u(s): it matches u, du/ds = 1/sigma and d2u/ds2 = -sigma'/sigma^3 at both ends (h = the
    interval's measure length).  The result is clipped to [u0, u1].  Arguments broadcast (1-D result)."""
    args = np.broadcast_arrays(*(np.asarray(a, dtype=float).reshape(-1) for a in
                                 (z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1)))
    return _hermite_loop(*(np.ascontiguousarray(a) for a in args))


