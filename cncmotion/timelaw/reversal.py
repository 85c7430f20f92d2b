"""Where the FIR filter leaves the path acceleration the whole jerk budget: away from its reversals.

The filter (``profile`` item 3) averages the unfiltered profile s(t) over M samples, Tj = M T.  The filtered
path jerk at t is (a(t) - a(t - Tj)) / Tj, a the unfiltered path acceleration sddot (in the samples: the
third difference of the filtered s is the difference of two second differences of the unfiltered s, M
samples apart, over M T^3; each second difference a mean of sddot over its two periods).  A joint's
filtered acceleration is J_s sddot_f + J_ss sdot_f^2; its jerk J_s sddot_f''' + 3 J_ss sdot sddot + J_sss
sdot^3.  The last two are the curvature's share (``curvature``: the cross term bounds sddot where J_ss is
large, the share of jmax they take is ``jerk_share``); the first, the tangential part, is J_s (a(t) -
a(t - Tj)) / Tj with one J_s for both (the joint's at the filtered sample).  Each joint's budget B bounds
|J_s a| <= B at every point the unfiltered profile passes (``profile.bounds``, held over the filter's reach
by ``sampling.planned_speed``).  So:

* where a(t) and a(t - Tj) have the same sign (or one is 0), |a(t) - a(t - Tj)| <= max(|a(t)|, |a(t - Tj)|)
  and the tangential jerk is at most B / Tj: the budget may be the whole B = (1 - share) jmax Tj (at most
  amax), a ramp from rest to speed, a deceleration to a rest, a change of speed between two cruises;
* only where they have opposite signs, a reversal of the path acceleration within one filter length, is it
  |a(t)| + |a(t - Tj)|, and the budget must be shared: half of it on either side, as every point had before.

``reversal_marks`` finds, on a planned profile, the points whose acceleration has an opposite one within one
check's window in time ((M + ``reach.FILTER_STENCIL``) T on the unfiltered profile's clock) and whose two
usages of the whole budget sum to more than 1 (|J_s a| / ((1 - share) jmax Tj), the largest over the joints);
a usage of at most ``NOISE_USE`` on either side is rounding, no reversal: next to a ramp at the whole budget
(usage 1 up to rounding) any opposite usage above 0 tipped the sum over 1, and the plans of one G0 block of the
impeller (line 3506, between rests, the same chain in linear's and the smooth motions' plans) differed by 1e-11 in
the joints' jets (the inverse kinematics seeded at a different path start), so that biarc's got 4 marks at a
filter of 102 periods and linear's none: biarc chose 61 periods and took 477 ms there against linear's 428.  With
the floor both take 428 ms; every pinned stream of tests/test_stream_hashes.py but the impeller's three as-written
smooth rows stays the same.
``plan.fastest_fir`` plans each trial filter length with the whole budget, marks, and plans the marked chains
again (the time it compares is that plan's); ``plan._planned_within_reversals`` starts from the marks of the
length chosen, plans those points with the half budget (``sampling._Fir.relaxed``) and looks again,
REVERSAL_ROUNDS times; a chain still marked then is planned with the half budget throughout, the plan before
this one.  Half-budget points use at most 1/2 each, so a pair of them is never marked, and marks only
accumulate: the rounds end.  The measured check (``checks``, ``plan._replan_until_within``) remains the
guarantee, and a re-planning round marks the reversals its slow-downs make in the same way.

A rest between two chains is a reversal too (the one decelerates into it, the next accelerates out of it), but
the two are filtered apart: ``sampling._chain_holds`` holds each chain's start pose ``sampling.REST_HOLDS`` samples, so that
one check's differences never span both ramps.

Everything is per chain (the chain's own clock, restarted at its start), so a window of ``streaming`` marks a
chain as the whole program does.
"""

from __future__ import annotations

import numpy as np

from .profile import _chain_times, _erode_ranges, range_min
from .reach import FILTER_STENCIL

NOISE_USE = 1e-6            # a usage this small is rounding, not an acceleration (``reversal_marks``)
REVERSAL_ROUNDS = 3         # plans that add half-budget points; a chain still marked after them gets the half budget


def _chain_points(chains, redo):
    """Grid indices of the chains ``redo`` back to back, and their first and last rows in that layout."""
    n_pts = chains.last[redo] - chains.first[redo] + 1
    sub_first = np.concatenate(([0], np.cumsum(n_pts)[:-1])).astype(np.int64)
    sub_last = sub_first + n_pts - 1
    idx = np.repeat(chains.first[redo] - sub_first, n_pts) + np.arange(int(n_pts.sum()))
    return idx, sub_first, sub_last, n_pts


def jerk_weights(js: np.ndarray, fir, idx=slice(None)) -> np.ndarray:
    """(k,) |J_s| over the jerk allowance (1 - share) jmax of every joint, the largest over the joints, at the
    grid points ``idx`` (default all): what ``reversal_marks`` multiplies a path acceleration by (it depends on
    the grid and the filters' jerk shares only, so ``plan.fastest_fir``'s trials take it once)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.max(np.abs(js[idx]) / ((1.0 - fir.jerk_share[idx])[:, None] * fir.jmax[None]), axis=1)


def reversal_marks(chains, x: np.ndarray, js: np.ndarray, fir, redo: np.ndarray, weights=None) -> np.ndarray:
    """(G,) bool: the points of the chains ``redo`` (chain indices) where the planned ``x`` reverses its path
    acceleration within a check's window and the two sides use more than the whole tangential jerk budget
    (module docstring).  ``js`` (G, nj) the grid's J_s; ``weights`` (G,), where given, ``jerk_weights`` of the
    whole grid."""
    out = np.zeros(x.shape[0], dtype=bool)
    if not redo.size:
        return out
    idx, sub_first, sub_last, n_pts = _chain_points(chains, redo)
    s, xs = chains.s[idx], x[idx]
    _, t, _ = _chain_times(s, xs, sub_first, sub_last)
    n = idx.shape[0]
    end = np.repeat(sub_last, n_pts)
    start = np.repeat(sub_first, n_pts)
    inner = end[:-1] > np.arange(n - 1)                  # interval i (points i, i + 1) inside a chain
    ds = np.diff(s)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(inner & (ds > 0), np.diff(xs) / (2.0 * np.where(ds > 0, ds, 1.0)), 0.0)
    # |J_s| over the jerk allowance (1 - share) jmax of every joint, per point; per interval the larger end
    w = jerk_weights(js, fir, idx) if weights is None else weights[idx]
    tj = np.repeat(fir.taps[redo] * fir.period_s, n_pts)
    use = np.maximum(w[:-1], w[1:]) * np.abs(a) / tj[:-1]
    use = np.nan_to_num(use, nan=0.0, posinf=0.0)
    up_i, down_i = np.where(a > 0, use, 0.0), np.where(a < 0, use, 0.0)
    # each point takes the usages of the intervals on either side of it in its chain
    up, down = np.zeros(n), np.zeros(n)
    up[:-1], down[:-1] = up_i, down_i
    up[1:] = np.maximum(up[1:], np.where(inner, up_i, 0.0))
    down[1:] = np.maximum(down[1:], np.where(inner, down_i, 0.0))
    window = np.repeat((fir.taps[redo] + FILTER_STENCIL) * fir.period_s, n_pts)
    lo, hi = _erode_ranges(t, window, start, end)
    up_near = -range_min(-up, lo, hi)
    down_near = -range_min(-down, lo, hi)
    marked = (((up > NOISE_USE) & (down_near > NOISE_USE) & (up + down_near > 1.0)) |
              ((down > NOISE_USE) & (up_near > NOISE_USE) & (down + up_near > 1.0)))
    out[idx[marked]] = True
    return out
