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


def _curvature_jerk_limit(grid: _Grid, machine, rest, chain, chain_first,
                          exact=None) -> tuple[np.ndarray, np.ndarray]:
    """Limit on x from the jerk the path's shape alone causes, and each grid point's share of jmax given to it.

    Between two grid points J_ss changes by D; passed at speed v the joint acceleration J_ss v^2 changes by
    D v^2 within max(T, ds / v), a jerk of D min(v^2 / T, v^3 / ds): a curvature jump of a C1 path (ds -> 0,
    or inside an interval) and a smooth change (J_sss v^3) alike.  The share of jmax is what the smooth changes
    need at the feed and velocity limits, at least 2 % and at most CURVATURE_JERK_SHARE; the rest goes to the
    ramps.  A jump at one place (a passed junction, a break inside a piece) is a one-period spike: it may take
    KINK_JERK_SHARE of jmax where the speed is steady, and the measured check re-plans the rare one on a ramp.

    The share is each point's own (``_point_shares``): what the smooth changes and the cross term 3 J_ss v a
    need there and at its grid neighbours, so that one sharp blend does not take the ramps' jerk from a whole
    chain.  A chain of ``exact`` (nc,) bool (the exact path: G61, tolerance 0) keeps one share for all its
    points, the largest need over the chain, as before the shares were the points' own (its streams stay
    byte-identical).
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
    exact = np.zeros(chain_first.shape[0], dtype=bool) if exact is None else np.asarray(exact, dtype=bool)
    if not pair.size:
        # no smooth shape change to share jmax with; the cross term still needs its share at every point (a
        # window of the stream without such pairs must give its points the shares the whole program gives them)
        share_point = _point_shares(grid, machine, np.zeros(n_points), pair, jp, chain)
        return out, np.where(exact[chain], 0.02, share_point)
    x_limit = np.minimum(np.minimum(grid.limit[pair], grid.limit[pair + 1]), 1e12)
    with np.errstate(divide="ignore", invalid="ignore"):
        usage_pair = rel * np.minimum(x_limit / period_s, np.where(ds > 0, x_limit ** 1.5 / ds, np.inf))
    usage = np.zeros(n_points)
    _scatter_max(usage, pair, np.nan_to_num(usage_pair, nan=0.0))
    share_chain = np.clip(np.maximum.reduceat(usage, chain_first), 0.02, CURVATURE_JERK_SHARE)
    share_point = _point_shares(grid, machine, usage, pair, jp, chain)
    share_point = np.where(exact[chain], share_chain[chain], share_point)
    share = np.where(exact[chain[pair]], share_chain[chain[pair]],
                     np.maximum(share_point[pair], share_point[pair + 1]))
    with np.errstate(divide="ignore", invalid="ignore"):
        cap_jump = np.where(rel > 0, share * period_s / rel, np.inf)
        cap_smooth = np.where((rel > 0) & (ds > 0), (share * ds / np.where(rel > 0, rel, 1.0)) ** (2.0 / 3.0), 0.0)
    cap = np.maximum(cap_jump, cap_smooth)
    _scatter_min_pairs(out, pair, cap)
    return out, share_point


def _point_shares(grid: _Grid, machine, usage, pair, jp, chain) -> np.ndarray:
    """(G,) each grid point's share of jmax for the path's curvature terms: the larger of what its smooth shape
    changes use at the limit speed (``usage``, of the pairs it belongs to) and what the cross term 3 J_ss v a
    would use at the limit speed and the path acceleration the joints allow, the largest of it and its grid
    neighbours in its chain, within [2 %, CURVATURE_JERK_SHARE]."""
    need = usage.copy()
    np.maximum.at(need, pair + 1, usage[pair])
    amax = machine.amax * PLAN_MARGIN[1]
    v = np.sqrt(np.minimum(grid.limit, 1e12))
    with np.errstate(divide="ignore", invalid="ignore"):
        accel = np.min(np.where(np.abs(grid.js) > 0, amax / np.abs(grid.js), np.inf), axis=1)
        cross = np.max(3.0 * np.abs(grid.jss) * (v * np.minimum(accel, 1e12))[:, None] / jp, axis=1)
    need = np.maximum(need, np.nan_to_num(cross, nan=0.0, posinf=CURVATURE_JERK_SHARE))
    # the neighbours within the point's own chain (``chain`` (G,)): a chain's shares are its own, so that a
    # window of the stream plans a chain as the whole program does
    same_next = np.append(chain[1:] == chain[:-1], False)
    after = np.where(same_next, np.append(need[1:], 0.0), 0.0)
    before = np.where(np.insert(same_next[:-1], 0, False), np.insert(need[:-1], 0, 0.0), 0.0)
    need = np.maximum(need, np.maximum(after, before))
    return np.clip(need, 0.02, CURVATURE_JERK_SHARE)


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


