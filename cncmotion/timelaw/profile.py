"""Path-speed profile over a grid of many chains at once: limits, reachability passes, erosion, FIR, sampling.

A *chain* is a stretch of path between two rests; the grid holds all chains back to back (arrays of length G,
``start[i]`` = index of the first point of i's chain).  In the measure coordinate s (mm or deg, see
``measure``) with x = sdot^2 the joint velocity is J_s sdot and the joint acceleration J_ss x + J_s sddot.

1. ``bounds``: x <= L (feed^2, joint velocity, corner speed, and |J_ss| x <= beta A' so that a fraction
   1 - beta of every joint's acceleration budget A' is left for the path acceleration), and constant
   path-acceleration bounds a+ and a- valid for every x in [0, L] (the constraint is linear in x).
2. ``passes``: backward then forward reachability passes with constant sddot per grid interval (TOPP-RA's
   discretization, with the one-dimensional LP solved by the bounds above): x_i = min(x_i, x_i+1 + 2 ds a-)
   from each chain's end back, then x_i = min(x_i, x_i-1 + 2 ds a+) from its start on, one rounding a step
   (so x <= L exactly).
3. Jerk: the profile is converted to time and filtered by a moving average of M samples (Tj = M * period,
   an FIR "S-curve" filter).  The average of accelerations within [a-, a+] changes by at most (a+ + a-)/Tj
   per second, so with budgets A' = min(A, J Tj / 2) every joint's tangential jerk stays within J; where the
   path acceleration does not reverse within one filter length the change is at most max(a+, a-)/Tj and the
   budget is min(A, J Tj) (``reversal``: which points, ``sampling._Fir.budget``).  Because
   the filtered speed at a place is the mean of the unfiltered speeds up to Tj earlier, every point's limits
   are first held over its reach D (about Tj times the speed there, ``reach.limit_reach``): ``spread_limits``
   gives each point the least limit of the points whose reach covers it, the speed limit and the feed one grid
   point further since x is linear in s between grid points (``sampling.planned_speed``); on the exact path
   they are *eroded* as before, the minimum over each point's own +-D (``erode``; ``range_min``, a sparse
   table built one level at a time).  The filtered profile then keeps every limit of the points it averages
   over, and overshoot of the feed is impossible by construction.
4. ``sample_filtered``: samples the (exact, piecewise quadratic) unfiltered s(t) at the period and
   averages; the first sample of a chain is its start and the last its end, exactly, and every sample lies
   in [start, end].  Per chain: the grid times (running sum of the interval times), the samples j T by
   walking the grid intervals forward, then the moving average as a running window sum (add the newest
   sample, subtract the one M back; the sequence held at its start before and at its end after).

The sums that run along a chain (the grid times, the FIR's window) are double-double sums (TwoSum: a float64
pair carrying about 106 bits) restarted at every chain, so a long chain loses no digits and chains do not
interfere; each sum is rounded once to float64 (the FIR's then divided by M).  Measured against exact
integer arithmetic the filtered samples are within 1 ulp (the former longdouble prefix sums over the whole
grid were off by up to 7e-12 mm, 7e-13 of a chain's length, on the impeller program).

Every stage is a compiled loop (``cncmotion.jit.kernel``) over the grid or the samples; the wrappers convert
the arguments to contiguous float64 and int64 arrays so that each kernel compiles once.  Minima propagate
NaN as ``np.minimum`` does.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel
from ..scalar import max_nan as _max
from ..scalar import min_nan as _min

BETA = 0.8                  # share of the acceleration budget that path curvature may take
X_FLOOR = 1e-10             # (measure/s)^2: interior points never plan a standstill (it would take forever)
SPREAD_TOL = 1e-12          # (s): ``spread_limits`` reaches this much further, and past a point only beyond it
A_CAP = 1e12                # (measure/s^2): path acceleration bounds are capped here (no joint limits them)


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _i64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int64)


@kernel
def _two_sum(a, b):
    """(a + b rounded, its rounding error exactly): Knuth's TwoSum; the error is 0 once the sum is not finite."""
    s = a + b
    if not math.isfinite(s):
        return s, 0.0
    bp = s - a
    return s, (a - (s - bp)) + (b - bp)


@kernel
def _dd_add(hi, lo, x):
    """The double-double (hi, lo) plus x, renormalized."""
    s, e = _two_sum(hi, x)
    return _two_sum(s, lo + e)


@kernel
def _cumsum_before_into(c, i0, i1, hi, lo, out):
    """out[i] = (hi, lo) + sum of c[i0 .. i) for i in [i0, i1), a double-double running sum rounded once."""
    for i in range(i0, i1):
        out[i] = hi + lo
        hi, lo = _dd_add(hi, lo, c[i])


def bounds(js: np.ndarray, jss: np.ndarray, limit_x: np.ndarray, budget: np.ndarray):
    """Velocity cap x <= L and path acceleration bounds (a+, a- magnitudes) per point.

    js, jss (G, nj) joint derivatives in s; limit_x (G,) feed/velocity/corner limit; budget (G, nj) joint
    acceleration allowed.  Returns (L, a_plus, a_minus); a+ and a- are at most A_CAP.
    """
    # writable like the other arguments: a read-only array (broadcast_to's view of a full-shape budget) is another
    # numba type, and would compile the kernel a second time
    budget = np.require(np.broadcast_to(budget, np.shape(js)), np.float64, ["C", "W"])
    return _bounds_loop(_f64(js), _f64(jss), _f64(limit_x), budget)


@kernel
def _bounds_loop(js, jss, limit_x, budget):
    n, nj = js.shape
    L = np.empty(n)
    a_plus = np.empty(n)
    a_minus = np.empty(n)
    for i in range(n):
        centripetal = np.inf
        for j in range(nj):
            abs_ss = abs(jss[i, j])
            centripetal = _min(centripetal, BETA * budget[i, j] / abs_ss if abs_ss > 0 else np.inf)
        li = _min(limit_x[i], centripetal)
        ap = np.inf
        am = np.inf
        for j in range(nj):
            abs_s = abs(js[i, j])
            if abs_s > 1e-300:
                g = np.sign(js[i, j]) * jss[i, j]
                ap = _min(ap, (budget[i, j] - _max(0.0, g * li)) / abs_s)
                am = _min(am, (budget[i, j] - _max(0.0, -g * li)) / abs_s)
        L[i] = li
        a_plus[i] = _min(ap, A_CAP)
        a_minus[i] = _min(am, A_CAP)
    return L, a_plus, a_minus


def accel_at_rest(js: np.ndarray, budget: np.ndarray) -> np.ndarray:
    """(G,) the path acceleration the joint budgets allow at x = 0 (no centripetal term): min_j budget / |J_s|,
    at most A_CAP (``bounds`` gives it at x = L)."""
    budget = np.require(np.broadcast_to(budget, np.shape(js)), np.float64, ["C", "W"])
    with np.errstate(divide="ignore"):
        a = np.min(np.where(np.abs(js) > 1e-300, budget / np.maximum(np.abs(js), 1e-300), np.inf), axis=1)
    return np.minimum(a, A_CAP)


def passes_sloped(s: np.ndarray, L: np.ndarray, a_plus: np.ndarray, a_minus: np.ndarray, k_plus: np.ndarray,
                  k_minus: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """``passes`` with path acceleration bounds that fall with x: a+ - k+ x and a- - k- x (k >= 0, valid for x up
    to the point's L).  The joint acceleration J_s sddot + J_ss x leaves less to sddot the faster the path runs,
    so a ramp from a low speed may accelerate harder than the bound at L allows.  A step solves its bound at
    its own end, x_i = (x_i-1 + 2 ds a) / (1 + 2 ds k) with the interval's least a and largest k (the bound at
    the larger x of the step holds for the whole step), and never below x_i-1 (a bound that has no
    acceleration left at that speed holds it: the speed limit L, not the ramp, lowers it); with k = 0 it is
    ``passes``."""
    return _passes_sloped_loop(_f64(s), _f64(L), _f64(a_plus), _f64(a_minus), _f64(k_plus), _f64(k_minus),
                               _i64(start), _i64(end))


@kernel
def _passes_sloped_loop(s, L, a_plus, a_minus, k_plus, k_minus, start, end):
    n = s.shape[0]
    x = L.copy()
    for i in range(n):
        if start[i] == i or end[i] == i:
            x[i] = 0.0
    for i in range(n - 2, -1, -1):              # backward: stop at rest at the chain's end
        if end[i] > i:
            two_ds = 2.0 * (s[i + 1] - s[i])
            c_down = two_ds * _min(a_minus[i], a_minus[i + 1])
            k = _max(k_minus[i], k_minus[i + 1])
            if k > 0:
                x[i] = _min(x[i], _max((x[i + 1] + c_down) / (1.0 + two_ds * k), x[i + 1]))
            else:
                x[i] = _min(x[i], x[i + 1] + c_down)
    for i in range(1, n):                       # forward: start from rest
        if start[i] < i:
            two_ds = 2.0 * (s[i] - s[i - 1])
            c_up = two_ds * _min(a_plus[i - 1], a_plus[i])
            k = _max(k_plus[i - 1], k_plus[i])
            if k > 0:
                x[i] = _min(x[i], _max((x[i - 1] + c_up) / (1.0 + two_ds * k), x[i - 1]))
            else:
                x[i] = _min(x[i], x[i - 1] + c_up)
    for i in range(n):
        x[i] = _max(x[i], 0.0)
    return x


def passes(s: np.ndarray, L: np.ndarray, a_plus: np.ndarray, a_minus: np.ndarray, start: np.ndarray,
           end: np.ndarray) -> np.ndarray:
    """Largest x <= L reachable from rest at each chain start and stopping at rest at each chain end.

    Interval k (points k, k+1 of one chain) uses constant sddot within [-min(a-_k, a-_k+1), min(a+_k, a+_k+1)]:
    ``passes_sloped`` with no slope (a step's x_i-1 + 2 ds a divided by exactly 1)."""
    zero = np.zeros(np.shape(s))
    return _passes_sloped_loop(_f64(s), _f64(L), _f64(a_plus), _f64(a_minus), zero, zero, _i64(start), _i64(end))


def range_min(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min(v[lo[i] .. hi[i]]) for every i (inclusive bounds), sparse table built one level at a time: at level
    l the table holds the minima over 2^l points, and a range of length in [2^l, 2^(l+1)) is the minimum of
    two overlapping table entries."""
    return _range_min_loop(_f64(v), _i64(lo), _i64(hi))


@kernel
def _range_min_loop(v, lo, hi):
    n = v.shape[0]
    out = np.empty(n)
    level_of = np.zeros(n, dtype=np.int64)
    top = 0
    for i in range(n):
        length = max(hi[i] - lo[i] + 1, 1)
        level = 0
        while (2 << level) <= length:
            level += 1
        level_of[i] = level
        top = max(top, level)
    table = v.copy()
    for level in range(top + 1):
        width = 1 << level
        for i in range(n):
            if level_of[i] == level:
                out[i] = _min(table[lo[i]], table[hi[i] - width + 1])
        if level < top:
            for i in range(n - width):          # in place: table[i + width] is still the level's
                table[i] = _min(table[i], table[i + width])
    return out


def erode(s_key: np.ndarray, values: list[np.ndarray], reach: np.ndarray, start: np.ndarray, end: np.ndarray):
    """Each array of ``values`` replaced by its minimum over points within +-reach (s) in the same chain.

    s_key (G,) increasing over the whole grid (chain offsets plus s); the range of point i is the points of
    [start[i], end[i]] whose key is within [s_key[i] - reach[i], s_key[i] + reach[i]] (at least i itself).
    """
    lo, hi = _erode_ranges(_f64(s_key), _f64(reach), _i64(start), _i64(end))
    return [range_min(v, lo, hi) for v in values]


def spread_limits(s_key: np.ndarray, values: list[np.ndarray], beyond: list[bool], reach: np.ndarray,
                  start: np.ndarray, end: np.ndarray) -> list[np.ndarray]:
    """Each array of ``values`` lowered, at every point of a chain, to the least value of the points whose own
    ``reach`` (s) covers it: out[q] = min v[p] over p in q's chain with |s_key[q] - s_key[p]| <= reach[p]; where
    ``beyond`` (one flag per array) also at the first point past each end of p's reach (a quantity linear
    in s between grid points, such as x, then keeps the value over the whole reach; not where the reach ends
    on a point, within SPREAD_TOL).

    ``erode`` is the same with the reach of the point that receives the minimum (q's) instead of the one that
    gives it (p's); a limit that holds at the filtered samples near p needs the unfiltered profile to keep
    it only as far as the filter's window can reach from p at p's own (held) speed."""
    stacked = np.ascontiguousarray(np.column_stack([_f64(v) for v in values]))
    out = _spread_loop(_f64(s_key), stacked, np.asarray(beyond, dtype=np.bool_), _f64(reach), _i64(start),
                       _i64(end))
    return [np.ascontiguousarray(out[:, k]) for k in range(out.shape[1])]


@kernel
def _spread_loop(s_key, values, beyond, reach, start, end):
    n, nv = values.shape
    out = values.copy()
    for p in range(n):
        r = reach[p]
        q = p + 1
        while q <= end[p] and s_key[q] - s_key[p] <= r + SPREAD_TOL:
            for k in range(nv):
                out[q, k] = _min(out[q, k], values[p, k])
            q += 1
        if q <= end[p] and s_key[q - 1] - s_key[p] < r - SPREAD_TOL:
            for k in range(nv):
                if beyond[k]:
                    out[q, k] = _min(out[q, k], values[p, k])
        q = p - 1
        while q >= start[p] and s_key[p] - s_key[q] <= r + SPREAD_TOL:
            for k in range(nv):
                out[q, k] = _min(out[q, k], values[p, k])
            q -= 1
        if q >= start[p] and s_key[p] - s_key[q + 1] < r - SPREAD_TOL:
            for k in range(nv):
                if beyond[k]:
                    out[q, k] = _min(out[q, k], values[p, k])
    return out


@kernel
def _erode_ranges(s_key, reach, start, end):
    """lo[i], hi[i]: ``np.searchsorted`` of s_key -+ reach (left, right - 1) clipped to [start, end], each
    found by galloping from i within its chain (the ranges are short and near i)."""
    n = s_key.shape[0]
    lo = np.empty(n, dtype=np.int64)
    hi = np.empty(n, dtype=np.int64)
    for i in range(n):
        a, b = start[i], end[i]
        lo[i] = min(_gallop(s_key, s_key[i] - reach[i], a, b, i, False), b)
        hi[i] = max(_gallop(s_key, s_key[i] + reach[i], a, b, i, True) - 1, a)
    return lo, hi


@kernel
def _before(key, q, j, right):
    return key[j] <= q if right else key[j] < q


@kernel
def _gallop(key, q, a, b, g, right):
    """Insertion point of q in the sorted key[a .. b] (a position in [a, b + 1]), side left (first key >= q) or
    right (first key > q), as ``np.searchsorted`` (a NaN q goes after every key), by an exponential search
    from g in [a, b] and then bisection."""
    if q != q:
        return b + 1
    step = 1
    if _before(key, q, g, right):
        lo, hi = g + 1, b + 1
        while g + step <= b:
            if not _before(key, q, g + step, right):
                hi = g + step
                break
            lo = g + step + 1
            step *= 2
    else:
        lo, hi = a, g
        while g - step >= a:
            if _before(key, q, g - step, right):
                lo = g - step + 1
                break
            hi = g - step
            step *= 2
    while lo < hi:
        mid = (lo + hi) // 2
        if _before(key, q, mid, right):
            lo = mid + 1
        else:
            hi = mid
    return lo


def interval_times(s: np.ndarray, x: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Duration of each grid interval at constant sddot (0 for zero-length or cross-chain intervals)."""
    s = _f64(s)
    dt = np.zeros(s.shape[0])
    _interval_times_into(s, _f64(x), _i64(end), 0, s.shape[0], dt)
    return dt


@kernel
def _interval_times_into(s, x, end, i0, i1, dt):
    """dt[i] for i in [i0, i1): 2 ds / (v_i + v_i+1) (the sum at least sqrt(X_FLOOR)), 0 where ds <= 0 or the
    interval leaves i's chain (end[i] <= i)."""
    floor_v = math.sqrt(X_FLOOR)
    for i in range(i0, i1):
        dt[i] = 0.0
        if end[i] > i:
            ds = s[i + 1] - s[i]
            if ds > 0:
                vsum = math.sqrt(_max(x[i], 0.0)) + math.sqrt(_max(x[i + 1], 0.0))
                dt[i] = 2.0 * ds / _max(vsum, floor_v)


def sample_filtered(s: np.ndarray, x: np.ndarray, chain_first: np.ndarray, chain_last: np.ndarray,
                    taps: np.ndarray, period_s: float, before_allocating=None):
    """Filtered measure positions at the period for every chain.

    s, x: grid (chain-relative s, planned x); chain_first/last (nc,) grid index ranges; taps (nc,) FIR length M.
    Returns (values (K,), counts (nc,), duration (nc,)) with the samples of all chains back to back, chain c's
    first value its start s and its last its end s exactly, every value within [start s, end s]; the last
    sample is the first at which the chain is at rest.  duration is each chain's unfiltered time.

    ``before_allocating``: optional callable ``f(duration, taps)`` called with the chains' unfiltered
    durations (float, possibly huge or inf) before the samples are counted in integers and allocated: it may
    raise to refuse them (``cncmotion.timelaw.limits``).
    """
    s, x, chain_first, chain_last, taps = _f64(s), _f64(x), _i64(chain_first), _i64(chain_last), _i64(taps)
    period_s = float(period_s)
    dt, t_grid, duration = _chain_times(s, x, chain_first, chain_last)
    if before_allocating is not None:
        before_allocating(duration, taps)
    return _sample_filtered_loop(s, x, chain_first, chain_last, taps, period_s, dt, t_grid, duration)


@kernel
def _chain_times(s, x, chain_first, chain_last):
    """Grid interval times dt, the unfiltered profile's time t_grid at every grid point from its chain's start,
    and each chain's duration."""
    n = s.shape[0]
    nc = chain_first.shape[0]
    dt = np.zeros(n)
    t_grid = np.zeros(n)
    end = np.empty(n, dtype=np.int64)
    duration = np.empty(nc)
    for c in range(nc):
        f, last = chain_first[c], chain_last[c]
        end[f:last + 1] = last
        _interval_times_into(s, x, end, f, last + 1, dt)
        _cumsum_before_into(dt, f, last + 1, 0.0, 0.0, t_grid)
        duration[c] = t_grid[last]
    return dt, t_grid, duration


@kernel
def _sample_filtered_loop(s, x, chain_first, chain_last, taps, period_s, dt, t_grid, duration):
    n = s.shape[0]
    nc = chain_first.shape[0]
    n_raw = np.empty(nc, dtype=np.int64)
    counts = np.empty(nc, dtype=np.int64)
    for c in range(nc):
        n_raw[c] = np.int64(np.ceil(duration[c] / period_s - 1e-9)) + 1       # samples of unfiltered s
        counts[c] = n_raw[c] + taps[c] - 1
    values = np.empty(counts.sum())
    raw = np.empty(n_raw.max() if nc else 0)
    pos = 0
    for c in range(nc):
        f, last = chain_first[c], chain_last[c]
        s0, s1 = s[f], s[last]
        nr, m = n_raw[c], taps[c]
        # the unfiltered s(t) at t = j T: grid interval k holding t, then the quadratic of constant sddot
        k = f
        k_max = max(last - 1, f)
        for j in range(nr):
            t = j * period_s
            while k < k_max and t_grid[k + 1] <= t:
                k += 1
            if t >= duration[c]:
                r = s1
            else:
                tau = _min(_max(t - t_grid[k], 0.0), dt[k])
                acc = 0.0
                if k + 1 < n:
                    ds = s[k + 1] - s[k]
                    if ds > 0:
                        acc = (x[k + 1] - x[k]) / (2.0 * ds)
                r = _min(s[k] + math.sqrt(_max(x[k], 0.0)) * tau + 0.5 * acc * tau * tau, s1)
            raw[j] = _max(r, s0) - s0
        # moving average of M samples, the sequence held at its start (0) before and at its end after
        r_end = s1 - s0
        hi = 0.0
        lo = 0.0
        for q in range(nr + m - 1):
            hi, lo = _dd_add(hi, lo, raw[q] if q < nr else r_end)
            if q >= m:
                hi, lo = _dd_add(hi, lo, -raw[q - m])
            values[pos + q] = _min(_max((hi + lo) / m + s0, s0), s1)
        values[pos] = s0
        values[pos + nr + m - 2] = s1
        pos += nr + m - 1
    return values, counts, duration
