"""Path-speed profile over a grid of many chains at once: limits, reachability passes, erosion, FIR, sampling.

A *chain* is a stretch of path between two rests; the grid holds all chains back to back (arrays of length G,
``start[i]`` = index of the first point of i's chain).  In the measure coordinate s (mm or deg, see
``measure``) with x = sdot^2 the joint velocity is J_s sdot and the joint acceleration J_ss x + J_s sddot.

1. ``bounds``: x <= L (feed^2, joint velocity, corner speed, and |J_ss| x <= beta A' so that a fraction
   1 - beta of every joint's acceleration budget A' is left for the path acceleration), and constant
   path-acceleration bounds a+ and a- valid for every x in [0, L] (the constraint is linear in x).
2. ``passes``: backward then forward reachability passes with constant sddot per grid interval (TOPP-RA's
   discretization, with the one-dimensional LP solved by the bounds above), segmented prefix scans.
3. Jerk: the profile is converted to time and filtered by a moving average of M samples (Tj = M * period,
   an FIR "S-curve" filter).  The average of accelerations within [a-, a+] changes by at most (a+ + a-)/Tj
   per second, so with budgets A' = min(A, J Tj / 2) every joint's tangential jerk stays within J.  Because
   the filtered speed at a place is the mean of the unfiltered speeds up to Tj earlier, the limits are first
   *eroded* (minimum over +-D, D = Tj times the local speed): the filtered profile then keeps every limit
   of the points it averages over, and overshoot of the feed is impossible by construction.
4. ``sample_filtered``: samples the (exact, piecewise quadratic) unfiltered s(t) at the period and
   averages; the first sample of a chain is its start and the last its end, exactly.
"""

from __future__ import annotations

import numpy as np

BETA = 0.8                  # share of the acceleration budget that path curvature may take
X_FLOOR = 1e-10             # (measure/s)^2: interior points never plan a standstill (it would take forever)


def seg_scan_min(v: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Inclusive running minimum within segments (start[i] = first index of i's segment), Hillis-Steele."""
    out = np.array(v, dtype=float, copy=True)
    n = out.shape[0]
    if n == 0:
        return out
    idx = np.arange(n)
    reach = idx - start
    shift = 1
    longest = int(reach.max()) + 1
    while shift < longest:
        prev = np.full(n, np.inf)
        prev[shift:] = out[:-shift]
        out = np.where(reach >= shift, np.minimum(out, prev), out)
        shift <<= 1
    return out


def seg_cumsum_before(c: np.ndarray, start: np.ndarray) -> np.ndarray:
    """sum_{k < i, k in i's segment} c[k] (exclusive, extended precision so chains do not interfere)."""
    tot = np.concatenate(([0.0], np.cumsum(c, dtype=np.longdouble)))
    return (tot[np.arange(c.shape[0])] - tot[start]).astype(float)


def bounds(js: np.ndarray, jss: np.ndarray, limit_x: np.ndarray, budget: np.ndarray):
    """Velocity cap x <= L and path acceleration bounds (a+, a- magnitudes) per point.

    js, jss (G, nj) joint derivatives in s; limit_x (G,) feed/velocity/corner limit; budget (G, nj) joint
    acceleration allowed.  Returns (L, a_plus, a_minus).
    """
    abs_ss = np.abs(jss)
    with np.errstate(divide="ignore", invalid="ignore"):
        centripetal = np.where(abs_ss > 0, BETA * budget / abs_ss, np.inf).min(axis=1)
    L = np.minimum(limit_x, centripetal)
    g = np.sign(js) * jss
    abs_s = np.abs(js)
    num_plus = budget - np.maximum(0.0, g * L[:, None])
    num_minus = budget - np.maximum(0.0, -g * L[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        a_plus = np.where(abs_s > 1e-300, num_plus / abs_s, np.inf).min(axis=1)
        a_minus = np.where(abs_s > 1e-300, num_minus / abs_s, np.inf).min(axis=1)
    big = 1e12
    return L, np.minimum(a_plus, big), np.minimum(a_minus, big)


def passes(s: np.ndarray, L: np.ndarray, a_plus: np.ndarray, a_minus: np.ndarray, start: np.ndarray,
           end: np.ndarray) -> np.ndarray:
    """Largest x <= L reachable from rest at each chain start and stopping at rest at each chain end.

    Interval k (points k, k+1 of one chain) uses constant sddot within [-min(a-_k, a-_k+1), min(a+_k, a+_k+1)].
    """
    n = s.shape[0]
    ds = np.zeros(n)
    same = np.arange(n - 1) + 1 <= end[:-1]
    ds[:-1] = np.where(same, np.diff(s), 0.0)
    ap = np.minimum(a_plus, np.append(a_plus[1:], np.inf))
    am = np.minimum(a_minus, np.append(a_minus[1:], np.inf))
    c_up = 2.0 * ds * ap          # interval k: x[k+1] <= x[k] + c_up[k]
    c_down = 2.0 * ds * am        # interval k: x[k] <= x[k+1] + c_down[k]
    x = np.array(L, dtype=float, copy=True)
    x[start == np.arange(n)] = 0.0
    x[end == np.arange(n)] = 0.0
    # backward: x_i = min_{j >= i} (L_j + E_j) - E_i, E_i = sum_{k < i} c_down[k] (chain-local)
    E = seg_cumsum_before(c_down, start)
    rev_start = (n - 1 - end)[::-1]
    back = seg_scan_min((x + E)[::-1], rev_start)[::-1] - E
    # forward on the backward result: x_i = C_i + min_{j <= i} (B_j - C_j)
    C = seg_cumsum_before(c_up, start)
    fwd = C + seg_scan_min(back - C, start)
    return np.maximum(np.minimum(fwd, back), 0.0)


def range_min(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min(v[lo[i] .. hi[i]]) for every i (inclusive bounds), sparse table built one level at a time."""
    n = v.shape[0]
    length = np.maximum(hi - lo + 1, 1)
    level_of = np.floor(np.log2(length)).astype(np.int64)
    out = np.empty(n)
    table = np.array(v, dtype=float, copy=True)
    level = 0
    top = int(level_of.max()) if n else 0
    while True:
        sel = np.flatnonzero(level_of == level)
        if sel.size:
            out[sel] = np.minimum(table[lo[sel]], table[hi[sel] - (1 << level) + 1])
        if level >= top:
            break
        step = 1 << level
        nxt = table.copy()
        nxt[:-step] = np.minimum(table[:-step], table[step:])
        table = nxt
        level += 1
    return out


def erode(s_key: np.ndarray, values: list[np.ndarray], reach: np.ndarray, start: np.ndarray, end: np.ndarray):
    """Each array of ``values`` replaced by its minimum over points within +-reach (s) in the same chain."""
    lo = np.searchsorted(s_key, s_key - reach, side="left")
    hi = np.searchsorted(s_key, s_key + reach, side="right") - 1
    lo = np.clip(lo, start, end)
    hi = np.clip(hi, start, end)
    return [range_min(v, lo, hi) for v in values]


def interval_times(s: np.ndarray, x: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Duration of each grid interval at constant sddot (0 for zero-length or cross-chain intervals)."""
    n = s.shape[0]
    dt = np.zeros(n)
    if n < 2:
        return dt
    v = np.sqrt(np.maximum(x, 0.0))
    same = np.arange(n - 1) + 1 <= end[:-1]
    ds = np.where(same, np.diff(s), 0.0)
    vsum = v[:-1] + v[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        dt[:-1] = np.where(ds > 0, 2.0 * ds / np.maximum(vsum, np.sqrt(X_FLOOR)), 0.0)
    return dt


def sample_filtered(s: np.ndarray, x: np.ndarray, chain_first: np.ndarray, chain_last: np.ndarray,
                    taps: np.ndarray, period_s: float):
    """Filtered measure positions at the period for every chain.

    s, x: grid (chain-relative s, planned x); chain_first/last (nc,) grid index ranges; taps (nc,) FIR length M.
    Returns (values (K,), counts (nc,)) with the samples of all chains back to back, chain c's first value its
    start s and its last its end s exactly; the last sample is the first at which the chain is at rest.
    """
    n = s.shape[0]
    chain_of = np.repeat(np.arange(chain_first.shape[0]), chain_last - chain_first + 1)
    end = chain_last[chain_of]
    dt = interval_times(s, x, end)
    t_grid = seg_cumsum_before(dt, chain_first[chain_of])
    duration = t_grid[chain_last]
    n_raw = np.ceil(duration / period_s - 1e-9).astype(np.int64) + 1           # samples of unfiltered s
    gap = duration + 1.0
    offset = np.concatenate(([0.0], np.cumsum(gap)[:-1]))
    key_grid = offset[chain_of] + t_grid
    raw_chain = np.repeat(np.arange(n_raw.shape[0]), n_raw)
    raw_start = np.concatenate(([0], np.cumsum(n_raw)[:-1]))
    j = np.arange(raw_chain.shape[0]) - raw_start[raw_chain]
    t = j * period_s
    k = np.searchsorted(key_grid, offset[raw_chain] + t, side="right") - 1
    k = np.clip(k, chain_first[raw_chain], np.maximum(chain_last[raw_chain] - 1, chain_first[raw_chain]))
    v = np.sqrt(np.maximum(x, 0.0))
    ds = np.diff(s, append=s[-1] if n else 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        acc = np.where(ds > 0, (np.append(x[1:], 0.0) - x) / (2.0 * np.where(ds > 0, ds, 1.0)), 0.0)
    tau = np.clip(t - t_grid[k], 0.0, dt[k])
    raw = s[k] + v[k] * tau + 0.5 * acc[k] * tau * tau
    s_end = s[chain_last]
    raw = np.where(t >= duration[raw_chain], s_end[raw_chain], np.minimum(raw, s_end[raw_chain]))
    raw = np.maximum(raw, s[chain_first][raw_chain])
    rel = raw - s[chain_first][raw_chain]
    # moving average of M samples, the sequence held at its start before and at its end after
    prefix = np.concatenate(([0.0], np.cumsum(rel, dtype=np.longdouble)))
    counts = n_raw + taps - 1
    out_chain = np.repeat(np.arange(counts.shape[0]), counts)
    out_start = np.concatenate(([0], np.cumsum(counts)[:-1]))
    kk = np.arange(out_chain.shape[0]) - out_start[out_chain]
    m = taps[out_chain]
    nr = n_raw[out_chain]
    base = raw_start[out_chain]
    a = np.maximum(kk - m + 1, 0)
    b = np.minimum(kk, nr - 1)
    r_end = (s_end - s[chain_first])[out_chain]
    total = prefix[base + b + 1] - prefix[base + a] + np.maximum(kk - nr + 1, 0) * np.longdouble(1) * r_end
    values = (total / m).astype(float) + s[chain_first][out_chain]
    last = out_start + counts - 1
    values[out_start] = s[chain_first]
    values[last] = s_end
    values = np.minimum(np.maximum(values, s[chain_first][out_chain]), s_end[out_chain])
    return values, counts, duration
