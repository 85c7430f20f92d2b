"""How far a point's limits must hold on the unfiltered profile so that the FIR-filtered samples keep them.

The filtered position of a sample is the mean of the M unfiltered positions before it, so the limits of a point
bind the unfiltered profile over a reach around it (Tajima & Sencer, "Kinematic corner smoothing for high speed
machine tools", IJMTM 108 (2016): an FIR filter's output at a place is the average of its input over the
filter's window; Biagiotti & Melchiorri, Trajectory Planning for Automatic Machines and Robots, 2008, sec. 4.4).
``limit_reach`` gives each point's own reach (the planner holds its limits over it, ``profile.spread_limits``);
``filter_reach`` the older reach of the fastest speed around a point, over which ``eroded_plan`` erodes the limits
(the exact path's plan, G61 and tolerance 0, and the fallback of a refused chain).  ``chains`` is the
grid's ``sampling._Chains`` throughout.
"""

from __future__ import annotations

import numpy as np

from ..jit import kernel
from ..scalar import min_nan as _min
from .profile import _gallop, erode, passes_sloped

REACH_SHARE = 0.55          # a point's reach: this share of (M + FILTER_STENCIL) T times its held speed
REACH_ROUNDS = 4            # widenings of the reach until the fastest speed within it is covered
FILTER_STENCIL = 3          # periods beyond the filter's M that one check's differences (v, a, jerk) span
FIR_TRIAL_SHARES = (0.05, 0.1, 0.2, 0.3, 0.5, 1.0)    # filter lengths tried per chain, shares of 2 amax / jmax
                            # (``plan.fastest_fir``; here for ``grid._feed_step_points``, which places points at
                            # their reaches)
EXACT_REACH_SHARE = 1.1     # on an exact-path chain (G61, tolerance 0) the reach is this share of Tj times the
                            # speed at the point and its neighbours, as before ``filter_reach``: those streams stay
                            # byte-identical (tests/test_stream_hashes.py)


def eroded_plan(grid, chains, fir, period_s, x_full, x_cap, accel, decel, k_plus, k_minus):
    """The plan with every limit eroded over a reach around the point that receives it: on the exact-path
    chains (G61, tolerance 0) EXACT_REACH_SHARE M T v, v the unfiltered speed at the point and its neighbours
    (their streams stay byte-identical, tests/test_stream_hashes.py), on the others ``filter_reach`` (the
    fastest speed around); the feed also over a grid interval beyond.  The plan before ``spread_limits``, and
    the fallback where a plan with it is refused (``fir.spread`` False)."""
    tj = (fir.taps * period_s)[chains.of_point]
    speed = np.sqrt(x_full)
    window = np.where(fir.exact[chains.of_point], EXACT_REACH_SHARE * tj * _near(speed),
                      filter_reach(chains, speed, tj))
    x_cap, accel, decel, k_plus, k_minus = erode(chains.s_key, [x_cap, accel, decel, -k_plus, -k_minus],
                                                 window + 1e-12, chains.start, chains.end)
    feed_reach = np.maximum(window, window / 1.1 + _longer_interval(chains))
    feed_cap, = erode(chains.s_key, [grid.feed_x], feed_reach + 1e-12, chains.start, chains.end)
    return passes_sloped(chains.s, np.minimum(x_cap, feed_cap), accel, decel, -k_plus, -k_minus, chains.start,
                         chains.end)


def _near(speed: np.ndarray) -> np.ndarray:
    """(G,) the largest speed at each point and its two neighbours."""
    return np.maximum(speed, np.maximum(np.append(speed[1:], 0.0), np.insert(speed[:-1], 0, 0.0)))


def filter_reach(chains, speed: np.ndarray, tj: np.ndarray) -> np.ndarray:
    """(G,) how far from each point the unfiltered positions that the filter averages into a sample there may
    lie: REACH_SHARE Tj V, V the largest planned speed within the reach (found by widening it until it holds).

    The filtered position of a sample is the mean of the unfiltered s(t - tau), tau in [0, Tj]; the newest of
    them is ahead of it by (1 / Tj) int v(sigma) (sigma - t + Tj) dsigma <= Tj max v / 2, the oldest behind it
    by as much (the weights sigma - t + Tj and t - sigma each integrate to Tj^2 / 2).  So a reach of half the
    filter's travel at the fastest speed around covers the averaged positions; REACH_SHARE adds a margin for
    the speed the erosion itself lowers no further than the unfiltered ``speed``."""
    return _widened(chains, REACH_SHARE * tj * _near(speed), speed, tj)


def limit_reach(chains, limit_speed: np.ndarray, speed: np.ndarray,
                window_s: np.ndarray) -> np.ndarray:
    """(G,) how far from each point p its limits must hold on the unfiltered profile (``profile.spread_limits``)
    so that the filtered samples near p keep them: REACH_SHARE W V, W the span of one check's window
    (``window_s``: (M + FILTER_STENCIL) T) and V the unfiltered profile's fastest speed within the reach:
    the least of p's own limit (``limit_speed``, which the spread keeps over the reach) and the largest
    ``speed`` (an upper bound on the plan: its passes before the limits are spread) within the reach, found
    by widening it until it holds (at most REACH_ROUNDS times).

    The filtered position of a sample is the mean of the M unfiltered positions before it; a step (or the
    differences of one check) that passes p averages unfiltered positions within W V / 2 of p when the
    unfiltered speed there is at most V: were the oldest of them further back, the mean of the others could
    not reach p at that speed (Biagiotti & Melchiorri, Trajectory Planning for Automatic Machines and Robots,
    2008, sec. 4.4: the moving average of a profile is bounded by the profile over the filter's window).  A
    slow point (a block of low F, a corner passed slowly) therefore holds its limit only over the short way
    that its own speed covers in one window, not over the way the fast motion around it would: the slow-down
    into a block of low feed begins W V_slow / 2 before it.  REACH_SHARE adds a margin."""
    return _widened(chains, REACH_SHARE * window_s * np.minimum(limit_speed, speed), speed, window_s, limit_speed)


def _widened(chains, reach: np.ndarray, speed: np.ndarray, span: np.ndarray, cap=np.inf) -> np.ndarray:
    """``reach`` (G,) widened to REACH_SHARE ``span`` times the fastest ``speed`` within it (at most ``cap``),
    until it holds or REACH_ROUNDS times.  After the first round only the points whose reach grew are looked at
    again (``_erode_at``): the others' ranges, and so their fastest speeds, are the round's before."""
    slower = -speed
    span = np.broadcast_to(span, reach.shape)
    cap = np.broadcast_to(cap, reach.shape)
    fastest, = erode(chains.s_key, [slower], reach + 1e-12, chains.start, chains.end)
    wider = np.maximum(reach, REACH_SHARE * span * np.minimum(cap, -fastest))
    for _ in range(REACH_ROUNDS - 1):
        grown = np.flatnonzero(~(wider <= reach))
        if not grown.size:
            return reach
        reach = wider
        fastest = _erode_at(np.ascontiguousarray(chains.s_key, dtype=np.float64),
                            np.ascontiguousarray(slower, dtype=np.float64), reach[grown] + 1e-12,
                            np.ascontiguousarray(chains.start, dtype=np.int64),
                            np.ascontiguousarray(chains.end, dtype=np.int64), grown)
        wider = reach.copy()
        wider[grown] = np.maximum(reach[grown], REACH_SHARE * span[grown] * np.minimum(cap[grown], -fastest))
    return wider


@kernel
def _erode_at(s_key, v, reach, start, end, idx):
    """``profile.erode`` of v at the points ``idx`` (k,) only, with their reaches (k,): the same ranges (the
    searches of ``profile._erode_ranges``) and the same minimum (NaN as ``profile.range_min``)."""
    out = np.empty(idx.shape[0])
    for k in range(idx.shape[0]):
        i = idx[k]
        a, b = start[i], end[i]
        lo = min(_gallop(s_key, s_key[i] - reach[k], a, b, i, False), b)
        hi = max(_gallop(s_key, s_key[i] + reach[k], a, b, i, True) - 1, a)
        m = _min(v[lo], v[hi])
        for j in range(lo + 1, hi):
            m = _min(m, v[j])
        out[k] = m
    return out


def _longer_interval(chains) -> np.ndarray:
    """(G,) the longer of each grid point's two intervals in its chain (0 beyond a chain's ends)."""
    ds = np.diff(chains.s)
    ds[chains.of_point[1:] != chains.of_point[:-1]] = 0.0
    return np.maximum(np.append(ds, 0.0), np.insert(ds, 0, 0.0))
