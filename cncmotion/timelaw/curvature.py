"""Speed limits from the path's shape: the jerk its curvature changes cause when passed at speed."""

from __future__ import annotations

import numpy as np

from ..jit import kernel
from .grid import PLAN_MARGIN, _Grid

CURVATURE_JERK_SHARE = 0.25  # share of jmax left to the path's curvature terms (J_sss v^3, jumps of J_ss)
KINK_JERK_SHARE = 0.9       # share of jmax a curvature break's one-period jerk spike may take at steady speed


def _shape_jerk(grid: _Grid, rest):
    """Changes of J_ss between consecutive grid points that the motion passes at speed: (first index of each
    pair, their distance ds (0 at a junction), |change of J_ss| (k, nj))."""
    n_points = grid.u.shape[0]
    i = np.arange(n_points - 1)
    same_block = grid.block[1:] == grid.block[:-1]
    passed_junction = np.zeros(n_points - 1, dtype=bool)
    j = np.flatnonzero(~same_block)
    passed_junction[j] = ~rest[grid.block[j + 1]]
    pair = i[same_block | passed_junction]
    ds = np.where(same_block[pair], grid.s_block[pair + 1] - grid.s_block[pair], 0.0)
    return pair, ds, np.abs(grid.jss[pair + 1] - grid.jss[pair])


def _curvature_jerk_limit(grid: _Grid, machine, rest, chain, chain_first) -> tuple[np.ndarray, np.ndarray]:
    """Limit on x from the jerk the path's shape alone causes, and each chain's share of jmax given to it.

    Between two grid points J_ss changes by D; passed at speed v the joint acceleration J_ss v^2 changes by
    D v^2 within max(T, ds / v), a jerk of D min(v^2 / T, v^3 / ds): a curvature jump of a C1 path (ds -> 0,
    or inside an interval) and a smooth change (J_sss v^3) alike.  The share of jmax is what the smooth changes
    need at the feed and velocity limits, at least 2 % and at most CURVATURE_JERK_SHARE; the rest goes to the
    ramps.  A jump at one place (a passed junction, a break inside a piece) is a one-period spike: it may take
    KINK_JERK_SHARE of jmax where the speed is steady, and the measured check re-plans the rare one on a ramp.
    """
    n_points = grid.u.shape[0]
    jp = machine.jmax * PLAN_MARGIN[2]
    period_s = machine.period_s
    out = np.full(n_points, np.inf)
    pair, ds, d = _shape_jerk(grid, rest)
    if grid.kink.size:
        # a curvature break inside a piece is a jump at one place (ds = 0), as at a passed junction
        pair = np.concatenate((pair, grid.kink))
        ds = np.concatenate((ds, np.zeros(grid.kink.shape[0])))
        d = np.concatenate((d, grid.kink_jss))
    rel = np.max(d / jp, axis=1)                       # 1 / (jmax-normalized) per pair
    jump = ds <= 0
    if jump.any():
        # a one-period spike: KINK_JERK_SHARE of jmax at steady speed; the measured check re-plans the rare
        # one that falls on a feed ramp
        with np.errstate(divide="ignore"):
            cap_j = np.where(rel[jump] > 0, KINK_JERK_SHARE * period_s / rel[jump], np.inf)
        _scatter_min_pairs(out, pair[jump], cap_j)
        pair, ds, rel = pair[~jump], ds[~jump], rel[~jump]
    if not pair.size:
        return out, np.full(chain_first.shape[0], 0.02)
    x_limit = np.minimum(np.minimum(grid.limit[pair], grid.limit[pair + 1]), 1e12)
    with np.errstate(divide="ignore", invalid="ignore"):
        usage_pair = rel * np.minimum(x_limit / period_s, np.where(ds > 0, x_limit ** 1.5 / ds, np.inf))
    usage = np.zeros(n_points)
    _scatter_max(usage, pair, np.nan_to_num(usage_pair, nan=0.0))
    share_chain = np.clip(np.maximum.reduceat(usage, chain_first), 0.02, CURVATURE_JERK_SHARE)
    share = share_chain[chain[pair]]
    with np.errstate(divide="ignore", invalid="ignore"):
        cap_jump = np.where(rel > 0, share * period_s / rel, np.inf)
        cap_smooth = np.where((rel > 0) & (ds > 0), (share * ds / np.where(rel > 0, rel, 1.0)) ** (2.0 / 3.0), 0.0)
    cap = np.maximum(cap_jump, cap_smooth)
    _scatter_min_pairs(out, pair, cap)
    return out, share_chain


@kernel
def _scatter_min_pairs(out, pair, value):
    """out[i] = min(out[i], value[k]) for i = pair[k] and pair[k] + 1 (NaN propagating, as np.minimum.at)."""
    for k in range(pair.shape[0]):
        v = value[k]
        for i in (pair[k], pair[k] + 1):
            if v < out[i] or v != v:
                out[i] = v


@kernel
def _scatter_max(out, index, value):
    """out[index[k]] = max(out[index[k]], value[k]) (NaN-free values)."""
    for k in range(index.shape[0]):
        if value[k] > out[index[k]]:
            out[index[k]] = value[k]


