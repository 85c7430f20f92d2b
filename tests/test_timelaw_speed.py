"""The time law's speed (issue 13): sloped acceleration bounds, the limits' reach and spread, each chain's fastest
filter, and the exact path (G61, tolerance 0) planned as before."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cncmotion.commands.tolerance_options import with_tolerances
from cncmotion.gcode import parse_text
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw.profile import SPREAD_TOL, erode, passes, passes_sloped, spread_limits
from cncmotion.timelaw.reach import REACH_ROUNDS, REACH_SHARE, _widened, filter_reach, limit_reach
from cncmotion.timelaw.sampling import _Chains


def _chains_of(n, cuts):
    first = np.concatenate(([0], np.asarray(cuts, dtype=np.int64))).astype(np.int64)
    last = np.append(np.asarray(cuts, dtype=np.int64) - 1, n - 1).astype(np.int64)
    seg = np.repeat(np.arange(first.size), last - first + 1)
    return first, last, first[seg], last[seg], seg


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 150), st.integers(0, 2**31 - 1))
def test_sloped_passes_keep_the_bound_at_each_steps_end(n, seed):
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, n), size=min(3, n - 1), replace=False))
    _, _, start, end, _ = _chains_of(n, cuts)
    s = np.cumsum(rng.uniform(0, 1, n))
    s -= s[start]
    L = rng.uniform(0.1, 10, n)
    a0, d0 = rng.uniform(1, 5, n), rng.uniform(1, 5, n)
    kp, km = rng.uniform(0, 0.5, n) * a0 / L, rng.uniform(0, 0.5, n) * d0 / L   # a - k x >= a / 2 on [0, L]
    got = passes_sloped(s, L, a0, d0, kp, km, start, end)
    assert np.all(got >= 0) and np.all(got <= L)
    assert np.all(got[start] == 0) and np.all(got[end] == 0)
    same = end[:-1] >= np.arange(1, n)
    ds = np.diff(s)[same]
    up = np.diff(got)[same]
    # forward: the bound at the step's larger x (its end on a rise) holds for the whole step
    a_up = np.minimum(a0[:-1], a0[1:])[same] - np.maximum(kp[:-1], kp[1:])[same] * got[1:][same]
    assert np.all(up <= np.maximum(2 * ds * a_up, 0.0) + 1e-9)
    a_down = np.minimum(d0[:-1], d0[1:])[same] - np.maximum(km[:-1], km[1:])[same] * got[:-1][same]
    assert np.all(-up <= np.maximum(2 * ds * a_down, 0.0) + 1e-9)
    # never faster than the bound at rest allows; with no slope, the passes themselves
    assert np.all(got <= passes(s, L, a0, d0, start, end) + 1e-9)
    zero = np.zeros(n)
    assert np.array_equal(passes_sloped(s, L, a0, d0, zero, zero, start, end), passes(s, L, a0, d0, start, end))


def test_filter_reach_covers_half_the_filter_travel_at_the_fastest_speed_around():
    """A slow stretch beside a fast one: the reach of a slow point near the fast stretch grows to the fast
    speed's (the positions the filter averages there come from the fast stretch too), one far away keeps
    its own."""
    n = 1001
    s = np.linspace(0.0, 100.0, n)
    speed = np.where(s < 50.0, 1.0, 10.0)
    first, last, start, end, seg = _chains_of(n, [])
    chains = _Chains(rest=np.array([True]), of_point=seg, first=first, last=last, start=start, end=end, s=s,
                     key_offset=np.zeros(1), s_key=s)
    tj = np.full(n, 0.5)
    reach = filter_reach(chains, speed, tj)
    assert np.all(reach >= REACH_SHARE * tj * speed - 1e-12)
    near = np.flatnonzero((s > 50.0 - REACH_SHARE * 0.5 * 1.0) & (s < 50.0))   # the fast speed within own reach
    assert near.size and np.all(reach[near] >= REACH_SHARE * 0.5 * 10.0 - 1e-12)
    far = np.flatnonzero(s < 49.5)
    assert np.allclose(reach[far], REACH_SHARE * 0.5 * 1.0)


def _widened_every_point(chains, reach, speed, span, cap=np.inf):
    """``reach._widened`` as it was: every round erodes at every point."""
    for _ in range(REACH_ROUNDS):
        fastest, = erode(chains.s_key, [-speed], reach + 1e-12, chains.start, chains.end)
        wider = np.maximum(reach, REACH_SHARE * span * np.minimum(cap, -fastest))
        if np.all(wider <= reach):
            break
        reach = wider
    return reach


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 200), st.integers(0, 2**31 - 1), st.booleans())
def test_widened_looking_again_only_where_a_reach_grew_equals_every_point_every_round(n, seed, capped):
    """The reach widened with each round's erosion at the points whose reach grew only (``reach._erode_at``)
    is bit for bit the reach of rounds that erode at every point, at rests (speed 0) and slow and fast
    stretches of several chains."""
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, n), size=min(int(rng.integers(0, 4)), n - 1), replace=False))
    first, last, start, end, seg = _chains_of(n, cuts)
    s = np.cumsum(rng.uniform(0.0, 1.0, n) * (rng.random(n) > 0.05))
    s -= s[start]
    chains = _Chains(rest=np.ones(first.size, dtype=bool), of_point=seg, first=first, last=last, start=start,
                     end=end, s=s, key_offset=np.zeros(first.size), s_key=s + 1e3 * seg)
    speed = rng.uniform(0.0, 10.0, n) * np.where(rng.random(n) < 0.2, 10.0, 1.0)
    speed[first] = speed[last] = 0.0
    span = rng.uniform(0.01, 0.5, n)
    cap = rng.uniform(0.0, 20.0, n) if capped else np.inf
    reach = REACH_SHARE * span * np.minimum(cap, speed)
    got = _widened(chains, reach, speed, span, cap)
    want = _widened_every_point(chains, reach, speed, span, cap)
    np.testing.assert_array_equal(got, want)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 80), st.integers(0, 2**31 - 1))
def test_spread_limits_gives_each_point_the_least_value_of_the_points_whose_reach_covers_it(n, seed):
    """Against the definition point by point: out[q] = min v[p] over p of q's chain with |s_q - s_p| <= reach_p,
    and with ``beyond`` also over p whose reach ends strictly between q and the point before it (towards p)."""
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, n), size=min(2, n - 1), replace=False))
    _, _, start, end, seg = _chains_of(n, cuts)
    s_key = np.cumsum(rng.uniform(0.0, 1.0, n)) + 10.0 * seg
    v = rng.uniform(0.0, 5.0, n)
    reach = np.where(rng.uniform(size=n) < 0.2, 0.0, rng.uniform(0.0, 3.0, n))
    plain, beyond = spread_limits(s_key, [v, v], [False, True], reach, start, end)
    for q in range(n):
        want, want_beyond = v[q], v[q]
        for p in range(start[q], end[q] + 1):
            d = abs(s_key[q] - s_key[p])
            if d <= reach[p] + SPREAD_TOL:
                want = min(want, v[p])
                want_beyond = min(want_beyond, v[p])
            elif abs(s_key[q - np.sign(q - p)] - s_key[p]) < reach[p] - SPREAD_TOL:
                want_beyond = min(want_beyond, v[p])     # the first point past p's reach
        assert plain[q] == want and beyond[q] == want_beyond


def test_a_slow_point_beside_a_fast_stretch_holds_its_limit_over_its_own_reach():
    """A point limited to 1 (a corner, a block of low F) with the plan at 10 around it: its reach is the way its
    own speed covers in one window, not the fast speed's; a point limited to 10 beside it reaches as far as
    the fast speed around it covers."""
    n = 1001
    s = np.linspace(0.0, 100.0, n)
    first, last, start, end, seg = _chains_of(n, [])
    chains = _Chains(rest=np.array([True]), of_point=seg, first=first, last=last, start=start, end=end, s=s,
                     key_offset=np.zeros(1), s_key=s)
    limit_speed = np.where(np.abs(s - 50.0) < 1e-9, 1.0, 10.0)
    speed = np.full(n, 10.0)
    window = np.full(n, 0.5)
    reach = limit_reach(chains, limit_speed, speed, window)
    assert reach[500] == pytest.approx(REACH_SHARE * 0.5 * 1.0)
    assert np.allclose(np.delete(reach, 500), REACH_SHARE * 0.5 * 10.0)
    # the unfiltered plan slower than the limit around it: the plan's fastest speed within the reach sets it
    speed = np.where(s < 50.0, 2.0, 8.0)
    reach = limit_reach(chains, np.full(n, 10.0), speed, window)
    assert np.all(reach >= REACH_SHARE * 0.5 * speed - 1e-12)
    near = np.flatnonzero((s > 50.0 - REACH_SHARE * 0.5 * 2.0) & (s < 50.0))
    assert near.size and np.all(reach[near] >= REACH_SHARE * 0.5 * 8.0 - 1e-12)


G93_FEEDS = ("G21 G90 G94 G17\nG0 X0 Y0 Z20 A-30 C0\nG93\n"
             "G1 X0.2 Y0.05 F636\nG1 X0.4 Y0.1 F636\nG1 X0.6 Y0.15 F636\nG1 X2.4 Y0.8 C3 F159\n"
             "G1 X2.6 Y0.85 C3.2 F159\nG1 X2.8 Y0.9 C3.4 F159\nG1 X4.6 Y1.5 C6 F159\nG94\nM2\n")


@pytest.mark.parametrize("interpolator", ["linear", "biarc"])
def test_each_chains_fastest_filter_is_no_slower_than_the_ramp_rules(monkeypatch, interpolator):
    """Short slow blocks beside long fast ones (the impeller's F636 / F159 stretches): the filter lengths
    tried per chain keep the one whose plan is fastest, so the motion takes no longer than with the ramp
    rule's lengths alone, and keeps every limit (the measured check)."""
    import cncmotion.timelaw.plan as plan

    machine = load_machine("xyzac-trt")
    program = parse_text(G93_FEEDS, "g93-feeds.ngc")
    fastest = plan_motion(program, machine, interpolator)
    monkeypatch.setattr(plan, "FIR_TRIAL_SHARES", ())
    ramp_rule = plan_motion(program, machine, interpolator)
    assert fastest.n_samples <= ramp_rule.n_samples
    assert not fastest.stats["fir_fallback"]


@pytest.mark.parametrize("interpolator", ["linear", "biarc", "subdivision"])
def test_limits_held_over_their_own_reach_are_no_slower_than_eroded_over_the_fastest_speeds(monkeypatch,
                                                                                          interpolator):
    """The G93 blocks of F636 and F159: each point's limits held over the reach of its own speed
    (``limit_reach``) plan the motion no longer than the erosion over the fastest speed around
    (``filter_reach``, the fallback), within every limit and the feed (the measured check, no fallback)."""
    import cncmotion.timelaw.plan as plan
    from dataclasses import replace

    machine = load_machine("xyzac-trt")
    program = parse_text(G93_FEEDS, "g93-feeds.ngc")
    spread = plan_motion(program, machine, interpolator)
    assert spread.stats["limits_spread"] and not spread.stats["fir_fallback"]
    lengths = plan.fir_lengths
    monkeypatch.setattr(plan, "fir_lengths", lambda *a, **k: replace(f := lengths(*a, **k), spread=~f.spread))
    eroded = plan_motion(program, machine, interpolator)
    assert not eroded.stats["limits_spread"]
    assert spread.n_samples <= eroded.n_samples


def test_the_exact_path_keeps_the_ramp_rules_filters(monkeypatch):
    """Under tolerance 0 (G61) the chains keep the ramp rule's filter lengths and the former reach: trying
    other lengths changes nothing there (the exact-path streams stay byte-identical)."""
    import cncmotion.timelaw.plan as plan

    machine = with_tolerances(load_machine("xyzac-trt"), (0.0, 0.0))
    program = parse_text(G93_FEEDS, "g93-feeds.ngc")
    tried = plan_motion(program, machine, "linear")
    monkeypatch.setattr(plan, "FIR_TRIAL_SHARES", ())
    ramp_rule = plan_motion(program, machine, "linear")
    assert np.array_equal(tried.joints, ramp_rule.joints)
