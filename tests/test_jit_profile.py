"""The compiled profile kernels (``cncmotion.timelaw.profile``, ``cncmotion.timelaw.speed_bounds``) against the
numpy formulas they replaced (the ORACLE_* functions below, kept here and not in the package) and against exact
integer arithmetic.

Minima (bounds, range_min, erode) and per-interval formulas (interval_times) must equal the
oracle bit for bit, NaN included.  The sums are computed differently: the oracle took differences of
longdouble prefix sums over the whole grid, the kernels run double-double sums restarted at each chain, and
the reachability passes run the sequential recursion instead of prefix sums and scans.  There the kernels
must agree with the oracle within the oracle's own rounding, and be at least as close as the oracle to the
exact result.
"""

from __future__ import annotations

from itertools import accumulate

import numpy as np
from hypothesis import given, settings, strategies as st
from test_timelaw import _passes_reference

from cncmotion.timelaw import profile
from cncmotion.timelaw.profile import bounds, erode, interval_times, passes, range_min, sample_filtered
from cncmotion.timelaw.sampling import _Fir
from cncmotion.timelaw.speed_bounds import speed_bounds

EPS = np.finfo(float).eps


# ----------------------------------------------------------------------------------------------- oracles
# the numpy code of cncmotion/timelaw/profile.py before the kernels (BETA and X_FLOOR from the package)

def ORACLE_seg_scan_min(v, start):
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


def ORACLE_seg_cumsum_before(c, start):
    tot = np.concatenate(([0.0], np.cumsum(c, dtype=np.longdouble)))
    return (tot[np.arange(c.shape[0])] - tot[start]).astype(float)


def ORACLE_speed_bounds(js, jss, limit, fir, jmax, points, chain):
    """``sampling.planned_speed``'s bounds before ``timelaw.speed_bounds`` (its ``_sloped_bounds`` inlined)."""
    budget = fir.budget(points, chain)
    x_cap, accel, decel = bounds(js, jss, limit, budget)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.min(np.where(np.abs(jss) > 0, (fir.jerk_share[points] * 1.0)[:, None] * jmax /
                                (3.0 * np.abs(jss) * np.sqrt(np.maximum(x_cap, 1e-300))[:, None]), np.inf), axis=1)
    accel = np.minimum(accel, cross)
    decel = np.minimum(decel, cross)
    at_rest = np.minimum(profile.accel_at_rest(js, budget), cross)
    with np.errstate(divide="ignore", invalid="ignore"):
        usable = ~fir.exact[chain] & (x_cap > 0) & np.isfinite(x_cap) & (x_cap < 1e12)
        k_plus = np.where(usable, np.maximum(at_rest - accel, 0.0) / np.where(usable, x_cap, 1.0), 0.0)
        k_minus = np.where(usable, np.maximum(at_rest - decel, 0.0) / np.where(usable, x_cap, 1.0), 0.0)
    k_plus, k_minus = np.nan_to_num(k_plus, nan=0.0, posinf=0.0), np.nan_to_num(k_minus, nan=0.0, posinf=0.0)
    accel = np.where(k_plus > 0, np.maximum(at_rest, accel), accel)
    decel = np.where(k_minus > 0, np.maximum(at_rest, decel), decel)
    return x_cap, accel, decel, k_plus, k_minus


def ORACLE_bounds(js, jss, limit_x, budget):
    abs_ss = np.abs(jss)
    with np.errstate(divide="ignore", invalid="ignore"):
        centripetal = np.where(abs_ss > 0, profile.BETA * budget / abs_ss, np.inf).min(axis=1)
    L = np.minimum(limit_x, centripetal)
    g = np.sign(js) * jss
    abs_s = np.abs(js)
    with np.errstate(divide="ignore", invalid="ignore"):
        num_plus = budget - np.maximum(0.0, g * L[:, None])
        num_minus = budget - np.maximum(0.0, -g * L[:, None])
        a_plus = np.where(abs_s > 1e-300, num_plus / abs_s, np.inf).min(axis=1)
        a_minus = np.where(abs_s > 1e-300, num_minus / abs_s, np.inf).min(axis=1)
    big = 1e12
    return L, np.minimum(a_plus, big), np.minimum(a_minus, big)


def ORACLE_passes(s, L, a_plus, a_minus, start, end):
    n = s.shape[0]
    ds = np.zeros(n)
    same = np.arange(n - 1) + 1 <= end[:-1]
    ds[:-1] = np.where(same, np.diff(s), 0.0)
    ap = np.minimum(a_plus, np.append(a_plus[1:], np.inf))
    am = np.minimum(a_minus, np.append(a_minus[1:], np.inf))
    c_up = 2.0 * ds * ap
    c_down = 2.0 * ds * am
    x = np.array(L, dtype=float, copy=True)
    x[start == np.arange(n)] = 0.0
    x[end == np.arange(n)] = 0.0
    E = ORACLE_seg_cumsum_before(c_down, start)
    rev_start = (n - 1 - end)[::-1]
    back = ORACLE_seg_scan_min((x + E)[::-1], rev_start)[::-1] - E
    C = ORACLE_seg_cumsum_before(c_up, start)
    fwd = C + ORACLE_seg_scan_min(back - C, start)
    return np.maximum(np.minimum(fwd, back), 0.0), E, C


def ORACLE_range_min(v, lo, hi):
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


def ORACLE_erode(s_key, values, reach, start, end):
    lo = np.searchsorted(s_key, s_key - reach, side="left")
    hi = np.searchsorted(s_key, s_key + reach, side="right") - 1
    lo = np.clip(lo, start, end)
    hi = np.clip(hi, start, end)
    return [ORACLE_range_min(v, lo, hi) for v in values]


def ORACLE_interval_times(s, x, end):
    n = s.shape[0]
    dt = np.zeros(n)
    if n < 2:
        return dt
    v = np.sqrt(np.maximum(x, 0.0))
    same = np.arange(n - 1) + 1 <= end[:-1]
    ds = np.where(same, np.diff(s), 0.0)
    vsum = v[:-1] + v[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        dt[:-1] = np.where(ds > 0, 2.0 * ds / np.maximum(vsum, np.sqrt(profile.X_FLOOR)), 0.0)
    return dt


def ORACLE_sample_filtered(s, x, chain_first, chain_last, taps, period_s):
    n = s.shape[0]
    chain_of = np.repeat(np.arange(chain_first.shape[0]), chain_last - chain_first + 1)
    end = chain_last[chain_of]
    dt = ORACLE_interval_times(s, x, end)
    t_grid = ORACLE_seg_cumsum_before(dt, chain_first[chain_of])
    duration = t_grid[chain_last]
    n_raw = np.ceil(duration / period_s - 1e-9).astype(np.int64) + 1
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


# ------------------------------------------------------------------------------------ exact references

def _as_ints(a):
    """Floats a as Python ints times 2^-K, exactly: (ints, K)."""
    mant, e = np.frexp(np.asarray(a, dtype=float))
    nz = mant != 0
    K = int(53 - e[nz].min()) if nz.any() else 0
    q = (mant * 2.0 ** 53).astype(np.int64).tolist()
    shift = (e - 53 + K).astype(np.int64).tolist()
    return [int(v) << int(t) if v else 0 for v, t in zip(q, shift)], K


def _exact_cumsum_before(c, first, last):
    """Chain-local exclusive prefix sums of c, each correctly rounded (int / int rounds correctly)."""
    ints, K = _as_ints(c)
    out = np.empty(len(c))
    for f, l in zip(first.tolist(), last.tolist()):
        acc = 0
        for i in range(f, l + 1):
            out[i] = acc / (1 << K)
            acc += ints[i]
    return out


def _exact_sample_filtered(s, x, first, last, taps, period_s):
    """sample_filtered with exact grid times and exact window sums (chain-relative s: s[first] == 0), each
    rounded once; the quadratic pieces by the kernels' float formulas."""
    chain_of = np.repeat(np.arange(first.shape[0]), last - first + 1)
    dt = ORACLE_interval_times(s, x, last[chain_of])
    t_grid = _exact_cumsum_before(dt, first, last)
    v = np.sqrt(np.maximum(x, 0.0))
    dsa = np.diff(s, append=s[-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        acc = np.where(dsa > 0, (np.append(x[1:], 0.0) - x) / (2.0 * np.where(dsa > 0, dsa, 1.0)), 0.0)
    out = []
    for c, (f, l) in enumerate(zip(first.tolist(), last.tolist())):
        assert s[f] == 0.0
        dur = t_grid[l]
        nr = int(np.ceil(dur / period_s - 1e-9)) + 1
        t = np.arange(nr) * period_s
        k = np.clip(f + np.searchsorted(t_grid[f:l + 1], t, side="right") - 1, f, max(l - 1, f))
        tau = np.clip(t - t_grid[k], 0.0, dt[k])
        raw = np.maximum(np.where(t >= dur, s[l], np.minimum(s[k] + v[k] * tau + 0.5 * acc[k] * tau * tau, s[l])),
                         0.0)
        m = int(taps[c])
        ints, K = _as_ints(np.concatenate((raw, np.full(m - 1, s[l]))))
        P = [0] + list(accumulate(ints))
        vals = np.array([(P[q + 1] - P[max(q - m + 1, 0)]) / (m << K) for q in range(nr + m - 1)])
        vals[0], vals[-1] = 0.0, s[l]
        out.append(np.minimum(vals, s[l]))
    return np.concatenate(out), t_grid[last]


# ------------------------------------------------------------------------------------------- helpers

def _chains(rng, n, n_chains):
    """(first, last) of n_chains contiguous chains covering [0, n), and the per-point start and end."""
    cuts = np.sort(rng.choice(np.arange(1, n), size=min(n_chains - 1, n - 1), replace=False))
    first = np.concatenate(([0], cuts)).astype(np.int64)
    last = np.append(cuts - 1, n - 1).astype(np.int64)
    chain = np.repeat(np.arange(first.shape[0]), last - first + 1)
    return first, last, first[chain], last[chain]


def _profile_grid(rng, n, n_chains, zero_share=0.05, ds_max=0.5, x_max=400.0):
    """Chain-relative s (duplicate points at a share of the intervals) and a planned x at rest at the ends,
    within [1, x_max] elsewhere except at some isolated points near standstill (not next to a rest: every
    interval has an end at speed, so it lasts at most 2 ds)."""
    first, last, start, end = _chains(rng, n, n_chains)
    ds = rng.uniform(0.0, ds_max, n)
    ds[rng.random(n) < zero_share] = 0.0
    s = np.cumsum(ds)
    s -= s[start]
    s[last[last == first + 1]] = 0.0            # a chain of two points at rest: no length (it would take ages)
    x = rng.uniform(1.0, x_max, n)
    slow = (rng.random(n) < 0.05) & (np.arange(n) % 2 == 0)
    slow[np.clip(np.concatenate((first + 1, last - 1)), 0, n - 1)] = False
    x[slow] = rng.uniform(0.0, 1e-6, int(slow.sum()))
    x[first] = 0.0
    x[last] = 0.0
    return s, x, first, last, start, end


def _oracle_tolerance(values, scale, duration, x):
    """The oracle's error bound: its window sums are differences of longdouble prefix sums that run over all
    chains (magnitude about the sum of all values), and its grid times likewise (the sum of all durations,
    an error moving a sample by the speed times it)."""
    eps_ld = np.finfo(np.longdouble).eps
    return (4 * eps_ld * (np.sum(np.abs(values)) + np.sum(duration) * np.sqrt(np.max(x))) + 8 * EPS * scale)


def _ulps(a, ref):
    return np.abs(a - ref) / np.spacing(np.maximum(np.abs(ref), np.finfo(float).tiny))


# -------------------------------------------------------------------------------- bit-identical kernels

@settings(max_examples=40, deadline=None)
@given(st.integers(1, 300), st.integers(1, 8), st.integers(0, 2**31 - 1))
def test_bounds_equal_the_oracle_bit_for_bit(n, nj, seed):
    rng = np.random.default_rng(seed)
    js = rng.normal(size=(n, nj)) * 10.0 ** rng.integers(-4, 3, size=(n, nj))
    jss = rng.normal(size=(n, nj)) * 10.0 ** rng.integers(-4, 3, size=(n, nj))
    js[rng.random((n, nj)) < 0.15] = 0.0                  # joints that do not move, or do not curve
    jss[rng.random((n, nj)) < 0.15] = 0.0
    js[rng.random((n, nj)) < 0.05] = 1e-301               # below the 1e-300 cutoff
    js[rng.random((n, nj)) < 0.02] = np.nan
    jss[rng.random((n, nj)) < 0.02] = np.nan
    limit = rng.uniform(0, 1e4, n)
    limit[rng.random(n) < 0.1] = np.inf
    budget = rng.uniform(1.0, 1e3, (n, nj))
    for b in (budget, np.broadcast_to(budget[0], (n, nj))):    # per point, and the plan's broadcast row
        got, want = bounds(js, jss, limit, b), ORACLE_bounds(js, jss, limit, b)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)
        assert not np.any(got[1] > profile.A_CAP) and not np.any(got[2] > profile.A_CAP)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 300), st.integers(1, 6), st.integers(1, 5), st.booleans(), st.integers(0, 2**31 - 1))
def test_speed_bounds_equal_the_oracle_bit_for_bit(n, nj, n_chains, relaxed, seed):
    rng = np.random.default_rng(seed)
    js = rng.normal(size=(n, nj)) * 10.0 ** rng.integers(-4, 3, size=(n, nj))
    jss = rng.normal(size=(n, nj)) * 10.0 ** rng.integers(-4, 3, size=(n, nj))
    js[rng.random((n, nj)) < 0.15] = 0.0
    jss[rng.random((n, nj)) < 0.15] = 0.0
    js[rng.random((n, nj)) < 0.05] = 1e-301
    js[rng.random((n, nj)) < 0.02] = np.nan
    jss[rng.random((n, nj)) < 0.02] = np.nan
    limit = rng.uniform(0, 1e4, n)
    limit[rng.random(n) < 0.1] = np.inf
    limit[rng.random(n) < 0.05] = 2e12
    chain = np.sort(rng.integers(0, n_chains, n))
    share = rng.uniform(0.0, 0.9, n)
    share[rng.random(n) < 0.2] = 0.0
    jmax = rng.uniform(1e3, 1e5, nj)
    fir = _Fir(taps=rng.integers(2, 200, n_chains), jerk_share=share, exact=rng.random(n_chains) < 0.3,
               jmax=jmax, amax=rng.uniform(10.0, 1e3, nj), period_s=1e-3, spread=np.ones(n_chains, dtype=bool),
               relaxed=(rng.random(n) < 0.7) if relaxed else None)
    points = np.arange(n)
    got = speed_bounds(js, jss, limit, fir, jmax * 0.999, points, chain)
    want = ORACLE_speed_bounds(js, jss, limit, fir, jmax * 0.999, points, chain)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
        np.testing.assert_array_equal(np.signbit(g), np.signbit(w))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 300), st.integers(1, 6), st.integers(0, 2**31 - 1))
def test_interval_times_equal_the_oracle(n, n_chains, seed):
    rng = np.random.default_rng(seed)
    s, x, first, last, start, end = _profile_grid(rng, n, n_chains)
    x[rng.random(n) < 0.05] = -1e-9                       # slightly negative planned x: clipped to 0
    np.testing.assert_array_equal(interval_times(s, x, end), ORACLE_interval_times(s, x, end))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 400), st.integers(0, 200), st.integers(0, 2**31 - 1))
def test_range_min_equals_the_oracle_bit_for_bit(n, longest, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=n)
    v[rng.random(n) < 0.03] = np.nan
    v[rng.random(n) < 0.03] = -np.inf
    lo = rng.integers(0, n, size=n)
    hi = np.minimum(lo + rng.integers(0, longest + 1, size=n), n - 1)
    np.testing.assert_array_equal(range_min(v, lo, hi), ORACLE_range_min(v, lo, hi))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 400), st.integers(1, 6), st.integers(0, 2**31 - 1))
def test_erode_equals_the_oracle_bit_for_bit(n, n_chains, seed):
    rng = np.random.default_rng(seed)
    s, x, first, last, start, end = _profile_grid(rng, n, n_chains, zero_share=0.2)
    chain_len = s[last]
    offset = np.concatenate(([0.0], np.cumsum(chain_len + 1.0)[:-1]))
    s_key = offset[np.repeat(np.arange(first.shape[0]), last - first + 1)] + s
    reach = rng.uniform(0.0, 5.0, n) * rng.choice([0.0, 1e-12, 1.0, 10.0], n)
    reach[rng.random(n) < 0.02] = np.nan
    values = [rng.normal(size=n), rng.uniform(0, 1, n)]
    for got, want in zip(erode(s_key, values, reach, start, end), ORACLE_erode(s_key, values, reach, start, end)):
        np.testing.assert_array_equal(got, want)


# ------------------------------------------------------------------------------------------------- sums

@settings(max_examples=40, deadline=None)
@given(st.integers(2, 300), st.integers(1, 6), st.integers(0, 2**31 - 1))
def test_passes_are_the_sequential_recursion_and_agree_with_the_oracle(n, n_chains, seed):
    rng = np.random.default_rng(seed)
    s, _, first, last, start, end = _profile_grid(rng, n, n_chains)
    L = rng.uniform(0, 1e4, n) * rng.choice([1e-6, 1.0, 1.0], n)
    ap = rng.uniform(0.1, 1e3, n)
    am = rng.uniform(0.1, 1e3, n)
    ap[rng.random(n) < 0.05] = profile.A_CAP              # no joint limits the path acceleration there
    am[rng.random(n) < 0.05] = profile.A_CAP
    got = passes(s, L, ap, am, start, end)
    # the recursion of the module docstring, one rounding a step
    np.testing.assert_array_equal(got, _passes_reference(s, L, ap, am, start, end))
    assert np.all(got <= L) and np.all(got >= 0.0)
    assert np.all(got[first] == 0.0) and np.all(got[last] == 0.0)
    # the oracle subtracts prefix sums E, C of the increments: it is off by their rounding
    want, E, C = ORACLE_passes(s, L, ap, am, start, end)
    np.testing.assert_allclose(got, want, rtol=0, atol=16 * EPS * (np.max(np.abs(E) + np.abs(C)) + np.max(L)))


def test_sample_filtered_agrees_with_the_oracle_and_is_closer_to_the_exact_profile():
    # five chains of 40 000 grid points, slow enough for ~0.5 M samples: the oracle's longdouble prefix
    # sums over all of them lose digits that the kernel's double-double sums keep
    rng = np.random.default_rng(20261214)
    s, x, first, last, _, _ = _profile_grid(rng, 200_000, 5, ds_max=0.02, x_max=50.0)
    taps = np.array([143, 2, 37, 1, 60])
    got, counts, duration = sample_filtered(s, x, first, last, taps, 1e-3)
    want, w_counts, w_duration = ORACLE_sample_filtered(s, x, first, last, taps, 1e-3)
    exact, exact_duration = _exact_sample_filtered(s, x, first, last, taps, 1e-3)
    np.testing.assert_array_equal(counts, w_counts)
    assert got.shape == want.shape == exact.shape == (counts.sum(),)
    np.testing.assert_array_equal(duration, exact_duration)
    np.testing.assert_allclose(duration, w_duration, rtol=1e-15)
    scale = np.repeat(s[last], counts)
    err_new = np.abs(got - exact)
    err_oracle = np.abs(want - exact)
    assert np.max(_ulps(got, exact)) <= 1.0
    assert err_new.max() <= err_oracle.max()
    assert np.all(np.abs(got - want) <= _oracle_tolerance(got, scale, duration, x))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 400), st.integers(1, 6), st.integers(1, 30), st.floats(1e-4, 5e-2),
       st.integers(0, 2**31 - 1))
def test_sample_filtered_keeps_its_guarantees_on_random_chains(n, n_chains, max_taps, period, seed):
    rng = np.random.default_rng(seed)
    s, x, first, last, _, _ = _profile_grid(rng, n, n_chains, zero_share=0.2)
    taps = rng.integers(1, max_taps + 1, size=first.shape[0])
    got, counts, duration = sample_filtered(s, x, first, last, taps, period)
    want, w_counts, w_duration = ORACLE_sample_filtered(s, x, first, last, taps, period)
    np.testing.assert_array_equal(counts, w_counts)
    # both round a sum carried past float64 once: a few float64 ulps of each chain's duration apart at most
    np.testing.assert_allclose(duration, w_duration, rtol=4 * EPS, atol=0.0)
    c_first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    chain = np.repeat(np.arange(counts.shape[0]), counts)
    s0, s1 = s[first][chain], s[last][chain]
    assert np.all(np.abs(got - want) <= _oracle_tolerance(got, s1, duration, x))
    assert np.array_equal(got[c_first], s[first]) and np.array_equal(got[c_first + counts - 1], s[last])
    assert np.all(got >= s0) and np.all(got <= s1)
    same = chain[1:] == chain[:-1]
    assert np.all(np.diff(got)[same] >= -1e-12 * (1.0 + s1[1:][same]))     # x >= 0: the motion never backs up
    # one chain alone gives its values in the batch (chains do not interfere): bit for bit
    c = int(rng.integers(0, first.shape[0]))
    alone, a_counts, _ = sample_filtered(s[first[c]:last[c] + 1], x[first[c]:last[c] + 1], np.array([0]),
                                         np.array([last[c] - first[c]]), taps[c:c + 1], period)
    np.testing.assert_array_equal(alone, got[c_first[c]:c_first[c] + counts[c]])


def test_empty_inputs():
    e = np.zeros(0)
    ei = np.zeros(0, dtype=np.int64)
    values, counts, duration = sample_filtered(e, e, ei, ei, ei, 1e-3)
    assert values.shape == counts.shape == duration.shape == (0,)
    assert passes(e, e, e, e, ei, ei).shape == (0,)
    assert range_min(e, ei, ei).shape == (0,)
    assert all(b.shape == (0,) for b in bounds(np.zeros((0, 5)), np.zeros((0, 5)), e, np.ones(5)))
