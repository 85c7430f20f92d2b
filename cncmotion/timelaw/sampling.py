"""Sampling the time law: the FIR-filtered speed profile of every chain, its samples at the period, their u and joints.

The profile (``planned_speed``) is the largest x = sdot^2 within the grid's limits and the acceleration budgets
of each chain's FIR length (``fir_lengths``), eroded by the filter's reach so that the moving-average S-curve
(``profile.sample_filtered``) stays below it.  Each sample's u solves the interpolation equation on the exact
arc length (``_locate``); its joints follow the inverse kinematics' branch along the path (``_path_joints``).
A re-planning round recomputes only what changed (``_sample_changed``, ``_evaluate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..jit import kernel
from .grid import PLAN_MARGIN, _Grid
from .hermite import _hermite_u
from .limits import check_samples
from .measure import joints_chunked, pole_zone_start
from .profile import bounds, passes, passes_sloped, sample_filtered, spread_limits
from .reach import FILTER_STENCIL, eroded_plan, limit_reach
from .speed_bounds import speed_bounds

SEAM_TOL = 1e-9            # joints (rad, mm) of one key pose computed at the end of a path and the start of the next
REUSE_TOL_ABS = 1e-10       # mm or deg: a re-planned chain's sample within this (plus REUSE_TOL_REL of s) of its
REUSE_TOL_REL = 1e-13       # previous value keeps its previous u and joints


@dataclass
class _Samples:
    chain: np.ndarray
    path: np.ndarray
    piece: np.ndarray
    block: np.ndarray
    u: np.ndarray
    s: np.ndarray


def _locate(values, chain, s, chain_first, chain_last, grid, measures) -> _Samples:
    """Grid interval of every sample (chain ids ``chain``) and its u by the interpolation equation: the
    interval's certified Hermite inverse u(s), or Newton's method on the exact arc length where the interval
    is not certified (``_hermite_certified``)."""
    i, u = _hermite_locate(values, chain.astype(np.int64), s, chain_first, chain_last, grid.block, grid.u,
                           grid.sigma, grid.dsigma)
    newton = np.flatnonzero(~grid.hermite[i])
    if newton.size:
        path, piece = grid.path[i[newton]], grid.piece[i[newton]]
        target = np.clip(values[newton] - s[i[newton]], 0.0, None)
        inner = (values[newton] > s[i[newton]]) & (values[newton] < s[i[newton] + 1])
        for p in np.unique(path[inner]).tolist():
            sel = np.flatnonzero(inner & (path == p))
            k = i[newton[sel]]
            u[newton[sel]] = measures[p].invert(piece[sel], grid.u[k], grid.u[k + 1], target[sel])
    return _Samples(chain=chain, path=grid.path[i], piece=grid.piece[i], block=grid.block[i], u=u, s=values)


@kernel
def _hermite_locate(values, chain, s, chain_first, chain_last, block, gu, sigma, dsigma):
    """(interval i, u) of every sample: i the last grid point of its chain at or before it (an interval in one
    block: at a junction's duplicate point the one before), u its Hermite inverse, or the grid point's own u
    for a sample on one (the chain's last sample is the block end itself)."""
    n = values.shape[0]
    idx = np.empty(n, dtype=np.int64)
    u = np.empty(n)
    for k in range(n):
        c = chain[k]
        lo, last = chain_first[c], chain_last[c]
        hi = max(last - 1, lo)
        v = values[k]
        # largest i in [lo, hi] with s[i] <= v (lo when none)
        a, b = lo, hi
        while a < b:
            m = (a + b + 1) // 2
            if s[m] <= v:
                a = m
            else:
                b = m - 1
        i = a
        if i > lo and block[min(i + 1, s.shape[0] - 1)] != block[i]:
            i -= 1
        idx[k] = i
        if v >= s[i + 1]:
            u[k] = gu[i + 1]
        elif v <= s[i]:
            u[k] = gu[i]
        else:
            h = s[i + 1] - s[i]
            u[k] = _hermite_u((v - s[i]) / h, gu[i], gu[i + 1], h, sigma[i], sigma[i + 1], dsigma[i], dsigma[i + 1])
    return idx, u


@dataclass
class _Previous:
    """What one round of the re-planning loop leaves for the next (samples of all chains back to back)."""

    counts: np.ndarray
    values: np.ndarray
    samples: "_Samples"
    joints: np.ndarray
    ratio: np.ndarray            # per stream sample
    pos_of_sample: np.ndarray    # stream position of each sample (the last one, for held samples)


def _chain_starts(counts):
    return np.concatenate(([0], np.cumsum(counts)[:-1]))


def _sample_changed(s, x, chain_first, chain_last, taps, period_s, previous, changed, check):
    """``sample_filtered`` for the chains ``changed`` since ``previous``; the other chains' values are copied.
    ``check(redo, counts, duration, taps)`` is called before the chains ``redo`` are sampled (may raise)."""
    if previous is None:
        everything = np.arange(chain_first.shape[0])
        before = np.zeros(chain_first.shape[0], dtype=np.int64)
        return sample_filtered(s, x, chain_first, chain_last, taps, period_s,
                               lambda duration, m: check(everything, before, duration, m))[:2]
    redo = np.flatnonzero(changed)
    counts = previous.counts.copy()
    if not redo.size:
        return previous.values, counts
    n_pts = chain_last[redo] - chain_first[redo] + 1
    sub_first = _chain_starts(n_pts)
    idx = np.repeat(chain_first[redo] - sub_first, n_pts) + np.arange(int(n_pts.sum()))
    v_sub, c_sub, _ = sample_filtered(s[idx], x[idx], sub_first, sub_first + n_pts - 1, taps[redo], period_s,
                                      lambda duration, m: check(redo, counts, duration, m))
    counts[redo] = c_sub
    nc = counts.shape[0]
    chain = np.repeat(np.arange(nc), counts)
    within = np.arange(chain.shape[0]) - _chain_starts(counts)[chain]
    values = np.empty(chain.shape[0])
    keep = ~changed[chain]
    values[keep] = previous.values[_chain_starts(previous.counts)[chain[keep]] + within[keep]]
    values[~keep] = v_sub
    return values, counts


def _evaluate(values, counts, s, chain_first, chain_last, grid, measures, nj, previous, changed):
    """Samples and joints of every chain, and which samples' joints were computed anew (fresh).

    A changed chain keeps the samples of its previous round up to the first value that differs by more than
    REUSE_TOL (the profile before a slow-down is the same); from there its samples are located again.
    Joints are recomputed on each path from its first located sample to its end (``_path_joints``); the
    other joints are copied.
    """
    nc = counts.shape[0]
    chain = np.repeat(np.arange(nc), counts)
    if previous is None:
        samples = _locate(values, chain, s, chain_first, chain_last, grid, measures)
        joints = np.empty((values.shape[0], nj))
        return samples, joints, _path_joints(samples, np.arange(values.shape[0]), joints, measures)
    first = _chain_starts(counts)
    p_first = _chain_starts(previous.counts)
    within = np.arange(values.shape[0]) - first[chain]
    # the first sample of each changed chain that differs from the previous round
    common = within < previous.counts[chain]
    same = np.zeros(values.shape[0], dtype=bool)
    rows = np.flatnonzero(common & changed[chain])
    before = previous.values[p_first[chain[rows]] + within[rows]]
    # an unchanged stretch of a re-planned chain is sampled again to the same values; the tolerance only keeps
    # one whose profile moved by rounding
    same[rows] = np.abs(values[rows] - before) <= REUSE_TOL_ABS + REUSE_TOL_REL * np.abs(before)
    same |= ~changed[chain]
    differ = np.where(~same, within, np.iinfo(np.int64).max)
    first_diff = np.minimum.reduceat(differ, first) if values.size else np.zeros(0, np.int64)
    first_diff = np.where(counts > 0, first_diff, 0)
    reuse = within < np.minimum(first_diff, previous.counts)[chain]
    keep = np.flatnonzero(reuse)
    new = np.flatnonzero(~reuse)
    src = p_first[chain[keep]] + within[keep]
    values = values.copy()
    values[keep] = previous.values[src]
    located = _locate(values[new], chain[new], s, chain_first, chain_last, grid, measures)
    fields = {}
    for name in ("path", "piece", "block", "u"):
        arr = np.empty(values.shape[0], dtype=getattr(previous.samples, name).dtype)
        arr[keep] = getattr(previous.samples, name)[src]
        arr[new] = getattr(located, name)
        fields[name] = arr
    samples = _Samples(chain=chain, s=values, **fields)
    joints = np.empty((values.shape[0], nj))
    joints[keep] = previous.joints[src]
    return samples, joints, _path_joints(samples, new, joints, measures)


def _path_joints(samples: _Samples, new, joints, measures) -> np.ndarray:
    """Fill ``joints`` on every path holding a sample of ``new`` (sorted), from its first such sample to the
    path's end, seeded by the joints of the sample before it: the inverse kinematics follows its branch along
    the path and on into the next.  Returns which samples were computed (bool).

    A path's first sample continues the previous path's last (the same key pose): a path that passed near the
    pole may have arrived on the other branch of the inverse kinematics than the programmed joints (C + 180
    deg and A negated on an A/C head), and the next path must go on from there, not jump back.  So a later
    path whose first kept sample no longer continues the sample before it (to ``SEAM_TOL``) is computed again
    too, and the first path starts from its measure's seed (the programmed start, where the machine is).  A
    restart inside a pole zone goes back to where the zone begins (``pole_zone_start``).

    Samples lie in path order (chains in program order, each in increasing s), so each path's samples are one
    index range."""
    m = samples.u.shape[0]
    fresh = np.zeros(m, dtype=bool)
    if not new.size:
        return fresh
    begin = np.flatnonzero(np.concatenate(([True], samples.path[1:] != samples.path[:-1])))
    end = np.append(begin[1:], m)
    first_new = new[np.minimum(np.searchsorted(new, begin), new.size - 1)]
    start = int(np.searchsorted(end, new[0], side="right"))
    for a, b, f in zip(begin[start:].tolist(), end[start:].tolist(), first_new[start:].tolist()):
        if not a <= f < b:
            # no new sample: computed again only where the path before it now ends elsewhere
            if not (a > 0 and fresh[a - 1] and np.max(np.abs(joints[a] - joints[a - 1])) > SEAM_TOL):
                continue
            f = a
        pm = measures[int(samples.path[a])]
        f = pole_zone_start(pm.path, samples.u, pm.kinematics, f, a)
        seed = joints[f - 1] if f > 0 else pm.seed
        joints[f:b] = joints_chunked(pm.path, samples.u[f:b], pm.kinematics, seed)
        fresh[f:b] = True
    return fresh




REST_HOLDS = 2              # samples every chain holds its start pose besides its dwell (``_chain_holds``)


def _chain_holds(blocks, rest, period_s) -> np.ndarray:
    """(nc,) float: the samples each chain's start pose is held before it moves: its dwell at the period, and
    REST_HOLDS more.  Filtered apart, a chain's last acceleration into its rest and the next one's first out of
    it lie M - 1 samples apart in the stream, close enough for one check's differences to add the two (the
    budget ``reversal`` gives a ramp from or to a rest is the whole jerk's); REST_HOLDS more keep them apart.
    Added to the dwell, so that a dwell lengthens the motion by exactly its own samples."""
    return np.rint(blocks.dwell_before_s[np.flatnonzero(rest)] / period_s) + REST_HOLDS


@dataclass
class _Stream:
    joints: np.ndarray
    path: np.ndarray
    u: np.ndarray
    block: np.ndarray
    s: np.ndarray


def _assemble(joints, samples, counts, blocks, rest, period_s):
    """Chains back to back (a chain's first sample is the previous one's last), dwells as held samples."""
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    keep = np.ones(joints.shape[0], dtype=bool)
    keep[first[1:]] = False
    holds = _chain_holds(blocks, rest, period_s).astype(np.int64)
    tail = int(np.rint(blocks.dwell_after_s / period_s))
    # index map: each kept sample, preceded by its chain's holds (copies of the chain's first sample)
    rep = keep.astype(np.int64)
    rep[first] += holds
    rep[-1] += tail
    idx = np.repeat(np.arange(joints.shape[0]), rep)
    owner = idx
    held_block = samples.block[idx]
    st = _Stream(joints=joints[idx], path=samples.path[idx], u=samples.u[idx], block=held_block, s=samples.s[idx])
    return st, owner, held_block




@dataclass
class _Chains:
    """The grid's points in chains (motion from rest to rest), laid out along the feed measure s."""

    rest: np.ndarray          # (nb,) True where a chain starts at the block
    of_point: np.ndarray      # (G,) chain of every grid point
    first: np.ndarray         # (nc,) first grid point of every chain
    last: np.ndarray          # (nc,) its last
    start: np.ndarray         # (G,) first grid point of the point's chain
    end: np.ndarray           # (G,) last grid point of the point's chain
    s: np.ndarray             # (G,) measure from the chain's start
    key_offset: np.ndarray    # (nc,) added to a chain's s, it makes ``s_key`` increase over the whole grid
    s_key: np.ndarray         # (G,) s plus its chain's key_offset (chains one unit of s apart)
    block_cum: np.ndarray | None = None   # (nb + 1,) running sum of the block lengths before each block
    key_after: float = 0.0    # the key_offset a chain after the last would have
    path_s_before: np.ndarray | None = None   # (nb,) ``_Grid.path_s_before``

    def origin_at(self, block: int, inside_path: bool) -> ChainOrigin:
        """The ``ChainOrigin`` of a window that starts with the chain beginning at ``block``, there a path's
        first block or (``inside_path``) one inside it."""
        c = int(np.count_nonzero(self.rest[:block]))
        key = float(self.key_offset[c]) if c < self.key_offset.shape[0] else self.key_after
        path_s = float(self.path_s_before[block]) if inside_path else 0.0
        return ChainOrigin(block_cum=float(self.block_cum[block]), key=key, path_s=path_s)

    @property
    def n(self) -> int:
        return self.first.shape[0]


@dataclass(frozen=True)
class ChainOrigin:
    """Where the running sums of a grid start: the blocks' lengths before the first block and the first
    chain's ``key_offset`` (``lay_out_chains``), the first path's measure (``grid._build_grid``).  0 for a
    whole program; a window of one (``cncmotion.streaming``) starts from the whole program's values there, so
    that its chains' s and s_key round as the whole program's do."""

    block_cum: float = 0.0
    key: float = 0.0
    path_s: float = 0.0       # the first path's running sum of the measure (``grid._build_grid``'s s_origin)


def lay_out_chains(grid: _Grid, rest: np.ndarray, origin: ChainOrigin | None = None) -> _Chains:
    """The chains of the grid whose blocks ``rest`` (nb,) begin at rest (``grid._chains``); the running sums
    start at ``origin`` (default 0)."""
    origin = origin or ChainOrigin()
    n_points = grid.u.shape[0]
    chain_of_block = np.cumsum(rest) - 1
    chain = chain_of_block[grid.block]
    block_len = grid.s_block[grid.last]
    block_first_of_chain = np.flatnonzero(rest)
    cum = np.cumsum(np.concatenate(([origin.block_cum], block_len)))    # sequential: cum[b] = lengths before b
    block_off = cum[:-1] - cum[block_first_of_chain][chain_of_block]
    s = block_off[grid.block] + grid.s_block
    chain_first = grid.first[block_first_of_chain]
    chain_last = np.append(chain_first[1:] - 1, n_points - 1)
    key_offset = np.cumsum(np.concatenate(([origin.key], s[chain_last] + 1.0)))
    return _Chains(rest=rest, of_point=chain, first=chain_first, last=chain_last, start=chain_first[chain],
                   end=chain_last[chain], s=s, key_offset=key_offset[:-1], s_key=key_offset[chain] + s,
                   block_cum=cum, key_after=float(key_offset[-1]), path_s_before=grid.path_s_before)


@dataclass
class _Fir:
    """Each chain's FIR (moving-average) filter and the joint acceleration it leaves to the profile."""

    taps: np.ndarray          # (nc,) filter length M in periods: the jerk ramps take M periods
    jerk_share: np.ndarray    # (G,) share of jmax given to the path's curvature terms at each point (``curvature``)
    exact: np.ndarray         # (nc,) the chain runs the exact path (G61, tolerance 0): the former filter reach
    jmax: np.ndarray          # (nj,) planned jerk limits
    amax: np.ndarray          # (nj,) planned acceleration limits
    period_s: float
    spread: np.ndarray        # (nc,) the chain's limits held over each point's own reach (``reach.limit_reach``);
                              # False: eroded over the fastest speed's (``reach.filter_reach``), the fallback
    relaxed: np.ndarray | None = None   # (G,) the points planned with the whole jerk budget (no reversal of
                                        # the path acceleration within a filter length, ``reversal``); None: none

    def budget(self, points, chain) -> np.ndarray:
        """(k, nj) joint acceleration budget min(amax, (1 - jerk_share) jmax M T) at the ``relaxed`` grid points
        ``points`` (of chains ``chain``), half of that elsewhere: the filter's ramps take the rest of jmax, and
        where the path acceleration reverses within one filter length the two sides share it (``reversal``).
        ``planned_speed`` takes it from ``speed_bounds``, which computes these numbers in its compiled pass."""
        half = np.full(np.shape(points), 0.5) if self.relaxed is None else np.where(self.relaxed[points], 1.0, 0.5)
        return np.minimum(self.amax[None], (1.0 - self.jerk_share[points])[:, None] * self.jmax[None] *
                          (self.taps * self.period_s)[chain][:, None] * half[:, None])


def fir_lengths(grid: _Grid, chains: _Chains, limit: np.ndarray, jerk_share: np.ndarray, machine,
                exact: np.ndarray | None = None) -> _Fir:
    """Each chain's FIR length from a preliminary profile with the full acceleration budget: long enough that
    the filter's jerk reaches the chain's peak joint speeds within jmax, at most 2 amax / jmax.  ``exact``
    (nc,) bool: the chains on the exact path (default none)."""
    period_s = float(machine.period_s)
    n_points = grid.u.shape[0]
    amax, jmax = machine.amax * PLAN_MARGIN[1], machine.jmax * PLAN_MARGIN[2]
    x_cap, accel, decel = bounds(grid.js, grid.jss, limit, np.broadcast_to(amax, (n_points, machine.n_joints)))
    x_full_budget = passes(chains.s, x_cap, accel, decel, chains.start, chains.end)
    peak = np.maximum.reduceat(np.sqrt(x_full_budget)[:, None] * np.abs(grid.js), chains.first, axis=0)
    ramp_s = np.max(np.minimum(2.0 * amax / jmax, np.sqrt(2.0 * peak / jmax)), axis=1)
    taps = np.maximum(2, np.ceil(ramp_s / period_s - 1e-9)).astype(np.int64)
    exact = np.zeros(chains.n, dtype=bool) if exact is None else np.asarray(exact, dtype=bool)
    return _Fir(taps=taps, jerk_share=np.asarray(jerk_share, dtype=float), exact=exact, jmax=jmax, amax=amax,
                period_s=period_s, spread=np.ones(chains.n, dtype=bool))


def planned_speed(grid: _Grid | _ProfileRows, chains: _Chains, limit: np.ndarray, fir: _Fir, machine,
                  derate: np.ndarray, points: np.ndarray | None = None):
    """The planned x = sdot^2 (G,): the largest within ``limit`` and the chains' budgets, every limit scaled by
    ``derate`` squared (the re-planning's slow-downs), each point's limits held over the filter's reach so that
    the filtered motion does not exceed what the unfiltered profile respects.

    A filtered step from sample k - 1 to k moves at the mean unfiltered speed over the M periods before k, and
    the feed check holds it to the least feed of the blocks the step touches.  Each point's limits (its speed
    limit and feed, its acceleration bounds) are held (``profile.spread_limits``) over the points within its
    own reach (``reach.limit_reach``): the way the unfiltered profile can travel in one check's window at the
    fastest speed it may have there, at most the point's own limit.  The speed limit and the feed are held
    one grid point further (between grid points the unfiltered x is linear in s); beside a block of a lower
    feed the grid has a point just beyond that feed's reach for each trial filter length
    (``grid._feed_step_points``), so the feed is held no further than its reach there.  So a block of low feed,
    or a corner passed slowly, slows the motion only over the short way its own speed covers in a window,
    where the erosion it replaces (``reach.eroded_plan``, still the exact path's and the fallback's) held it over the
    way of the fastest speed around: on the impeller's long F159 blocks entered and left slowly beside F636
    ones, 0.2-0.5 s a block.  ``points``: the whole grid's index of each row of ``grid`` (default: the rows
    are the whole grid)."""
    period_s = float(machine.period_s)
    jmax = machine.jmax * PLAN_MARGIN[2]
    chain = chains.of_point
    points = np.arange(chain.shape[0]) if points is None else points
    # the budgets, their bounds, the cross term 3 J_ss sdot sddot of the joint jerk (path acceleration where the
    # joints curve) and the sloped bounds a - k x (``speed_bounds``)
    x_cap, accel, decel, k_plus, k_minus = speed_bounds(grid.js, grid.jss, limit, fir, jmax, points, chain)
    x_cap = x_cap * derate ** 2
    accel = accel * derate ** 2
    decel = decel * derate ** 2
    x_full = passes_sloped(chains.s, x_cap, accel, decel, k_plus, k_minus, chains.start, chains.end)
    eroded = fir.exact[chain] | ~fir.spread[chain]
    x_eroded = (eroded_plan(grid, chains, fir, period_s, x_full, x_cap, accel, decel, k_plus, k_minus)
                if np.any(eroded) else None)
    if np.all(eroded):
        return x_eroded
    # each point's limits hold over its reach: as far as the filter's window can extend from it at the fastest
    # speed around, and no faster than its own limit, which the spread keeps there (``limit_reach``)
    held = np.minimum(x_cap, grid.feed_x)
    reach = limit_reach(chains, np.sqrt(held), np.sqrt(x_full), ((fir.taps + FILTER_STENCIL) * period_s)[chain])
    held, accel, decel, k_plus, k_minus = spread_limits(chains.s_key, [held, accel, decel, -k_plus, -k_minus],
                                                        [True, False, False, False, False], reach,
                                                        chains.start, chains.end)
    x = passes_sloped(chains.s, held, accel, decel, -k_plus, -k_minus, chains.start, chains.end)
    return x if x_eroded is None else np.where(eroded, x_eroded, x)


@dataclass
class _ProfileRows:
    """The grid rows ``planned_speed`` reads, for a subset of the chains (``planned_speed_changed``)."""

    js: np.ndarray
    jss: np.ndarray
    feed_x: np.ndarray


def planned_speed_changed(grid: _Grid, chains: _Chains, limit: np.ndarray, fir: _Fir, machine, derate: np.ndarray,
                          previous_x, changed: np.ndarray) -> np.ndarray:
    """``planned_speed`` of the chains ``changed`` (nc,) bool, ``previous_x`` (the last round's) elsewhere;
    all of it when ``previous_x`` is None.  A chain's profile depends on its own grid points only (the passes,
    the erosion and the neighbours' speeds stop at its ends, where it is at rest), so a re-planning round
    plans only the chains whose derate changed, and their x equals what the whole grid would give."""
    if previous_x is None:
        return planned_speed(grid, chains, limit, fir, machine, derate)
    redo = np.flatnonzero(changed)
    if not redo.size:
        return previous_x
    n_pts = chains.last[redo] - chains.first[redo] + 1
    sub_first = _chain_starts(n_pts)
    sub_last = sub_first + n_pts - 1
    idx = np.repeat(chains.first[redo] - sub_first, n_pts) + np.arange(int(n_pts.sum()))
    rows = _ProfileRows(js=grid.js[idx], jss=grid.jss[idx], feed_x=grid.feed_x[idx])
    sub = _Chains(rest=chains.rest, of_point=chains.of_point[idx], first=sub_first, last=sub_last,
                  start=np.repeat(sub_first, n_pts), end=np.repeat(sub_last, n_pts), s=chains.s[idx],
                  key_offset=chains.key_offset[redo], s_key=chains.s_key[idx])
    x = previous_x.copy()
    x[idx] = planned_speed(rows, sub, limit[idx], fir, machine, derate[idx], idx)
    return x


class _SampleBudget:
    """The resource limit on the samples, checked (``limits.check_samples``) before chains are sampled."""

    def __init__(self, blocks, rest, period_s: float, limits, filename: str):
        chain_block = np.flatnonzero(rest)
        self.held = _chain_holds(blocks, rest, period_s)     # float: checked before any count
        self.held[-1] += np.rint(blocks.dwell_after_s / period_s)
        self.lines = blocks.line[chain_block]
        self.period_s, self.limits, self.filename = period_s, limits, filename

    def check(self, redo, counts_before, duration, taps_redo):
        """Refuse before the chains ``redo`` are sampled at ``duration`` (the others keep ``counts_before``)."""
        per_chain = counts_before.astype(float) + self.held
        per_chain[redo] = np.ceil(duration / self.period_s - 1e-9) + taps_redo + self.held[redo]
        check_samples(per_chain * self.period_s, per_chain, self.lines, self.period_s, self.limits, self.filename)
