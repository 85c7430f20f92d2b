"""The bounds ``sampling.planned_speed`` plans every chain with, in compiled passes over the grid points.

``planned_speed`` runs for every trial filter length of ``plan.fastest_fir`` and every re-planning round; its
bounds were a dozen whole-array numpy passes over (G, nj) arrays, a third of its time.  Here, per point:

* the joints' acceleration budget min(amax, (1 - jerk_share) jmax M T h) (``sampling._Fir.budget``: h = 1 at
  the ``relaxed`` points, 1/2 elsewhere);
* ``profile.bounds`` of it: the cap L on x = sdot^2 and the path acceleration bounds a+, a-;
* the cross term 3 J_ss sdot sddot of the joint jerk: a+ and a- at most min_j share jmax_j / (3 |J_ss,j| sqrt L)
  where the joints curve;
* the sloped bounds a - k x (``profile.passes_sloped``) from the bounds at x = 0 and at x = L: the joints' bound
  is concave in x (a minimum of lines), so its chord between the two lies below it.  At rest the bound is
  min_j budget_j / |J_s,j| (at most ``profile.A_CAP``) and the cross term; k = max(at rest - bound at L, 0) / L
  where L is finite, positive and below 1e12, and 0 elsewhere and on the exact-path points (their streams stay
  byte-identical); a sloped bound starts from the larger of the two.

Each number is the numpy formula's (the same IEEE operations in the same order, NaN propagated as
``np.minimum`` / ``np.maximum`` / ``np.min`` do: ``tests/test_jit_profile.py`` holds them equal bit for bit).
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel
from ..scalar import max_nan as _max
from ..scalar import min_nan as _min
from .profile import A_CAP, bounds

_NEG_INF_AS = -np.finfo(float).max     # np.nan_to_num's default for -inf


@kernel
def _budget_loop(share, tj, half, amax, jmax):
    n, nj = share.shape[0], amax.shape[0]
    out = np.empty((n, nj))
    for i in range(n):
        for j in range(nj):
            out[i, j] = _min(amax[j], (1.0 - share[i]) * jmax[j] * tj[i] * half[i])
    return out


@kernel
def _finite_or_zero(k):
    """np.nan_to_num(k, nan=0.0, posinf=0.0) of one value."""
    if k != k or k == np.inf:
        return 0.0
    return _NEG_INF_AS if k == -np.inf else k


@kernel
def _sloped_loop(js, jss, x_cap, accel, decel, budget, share, jmax, exact):
    n, nj = js.shape
    k_plus = np.empty(n)
    k_minus = np.empty(n)
    for i in range(n):
        root = np.sqrt(_max(x_cap[i], 1e-300))
        cross = np.inf
        at_rest = np.inf
        for j in range(nj):
            abs_ss = abs(jss[i, j])
            cross = _min(cross, share[i] * 1.0 * jmax[j] / (3.0 * abs_ss * root) if abs_ss > 0 else np.inf)
            abs_s = abs(js[i, j])
            at_rest = _min(at_rest, budget[i, j] / _max(abs_s, 1e-300) if abs_s > 1e-300 else np.inf)
        a = _min(accel[i], cross)
        d = _min(decel[i], cross)
        at_rest = _min(_min(at_rest, A_CAP), cross)
        x = x_cap[i]
        usable = not exact[i] and x > 0 and np.isfinite(x) and x < 1e12
        kp = _finite_or_zero(_max(at_rest - a, 0.0) / x) if usable else 0.0
        km = _finite_or_zero(_max(at_rest - d, 0.0) / x) if usable else 0.0
        accel[i] = _max(at_rest, a) if kp > 0 else a
        decel[i] = _max(at_rest, d) if km > 0 else d
        k_plus[i] = kp
        k_minus[i] = km
    return k_plus, k_minus


def speed_bounds(js, jss, limit, fir, jmax, points, chain):
    """(L, a+, a-, k+, k-) (G,) each of the grid rows js, jss (G, nj) with the x limit ``limit`` (G,) under the
    filters ``fir`` (``sampling._Fir``) at the whole grid's points ``points`` of chains ``chain`` (G,); ``jmax``
    (nj,) the planned jerk limits of the cross term (module docstring)."""
    share = np.ascontiguousarray(fir.jerk_share[points], dtype=np.float64)
    tj = np.ascontiguousarray((fir.taps * fir.period_s)[chain], dtype=np.float64)
    half = (np.full(np.shape(points), 0.5) if fir.relaxed is None else
            np.where(fir.relaxed[points], 1.0, 0.5))
    budget = _budget_loop(share, tj, np.ascontiguousarray(half, dtype=np.float64),
                          np.ascontiguousarray(fir.amax, dtype=np.float64),
                          np.ascontiguousarray(fir.jmax, dtype=np.float64))
    js = np.ascontiguousarray(js, dtype=np.float64)
    jss = np.ascontiguousarray(jss, dtype=np.float64)
    x_cap, accel, decel = bounds(js, jss, limit, budget)
    k_plus, k_minus = _sloped_loop(js, jss, x_cap, accel, decel, budget, share,
                                   np.ascontiguousarray(jmax, dtype=np.float64),
                                   np.ascontiguousarray(fir.exact[chain], dtype=np.bool_))
    return x_cap, accel, decel, k_plus, k_minus


__all__ = ["speed_bounds"]
