"""The time law's grid: points along every block where the speed limits are computed, and its chains.

A block is ``grid_intervals`` equal parameter steps (by its time at the programmed feed), plus the path's
``quadrature_breaks`` and, beside a block of a lower feed, a point just beyond that feed's reach for each
filter length the planner tries (``_feed_step_points``); at every point the grid holds the joint derivatives
in the feed measure s (J_s, J_ss), the limit on x = sdot^2 from the feed and the joint velocities, and whether
the interval after it is inverted by the certified quintic Hermite u(s) (``hermite``, ``_hermite_certified``).
The chains (motion from rest to rest) start at the blocks that must begin at rest and at corners whose joint
velocity change exceeds ``CORNER_FRACTION`` of one period's acceleration and jerk allowance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..blocks.segment import blendable_junctions
from ..interpolate.base import MEASURE_ROTARY
from ..parallel import ordered_map
from .hermite import hermite_inverse
from .limits import check_grid
from .reach import FILTER_STENCIL, FIR_TRIAL_SHARES, REACH_SHARE

PLAN_MARGIN = (0.995, 0.99, 0.98)   # planned fraction of vmax, amax, jmax (room for discretization); the feed F
                                    # itself is planned exactly (the sampler meets it without drift)
CORNER_FRACTION = 0.25      # a corner may change a joint's velocity by this share of min(amax T, jmax T^2)
PASS_RATIO = 0.5            # a corner is passed when its speed is at least this share of the neighbours'
DT_GRID_S = 0.004           # grid spacing in time at the programmed feed
MIN_INTERVALS_CURVED = 8    # grid intervals per block where the joint map is curved
MAX_INTERVALS = 4000
KINK_SIDE = 1e-5            # one-sided jets at a curvature break this share of the piece's span away
HERMITE_TOL_ABS = 1e-7      # mm or deg: a grid interval's Hermite inverse u(s) may miss the exact arc length
HERMITE_TOL_REL = 1e-13     # by this much (plus this share of s) at its midpoint, else Newton is used
HERMITE_JERK_SHARE = 1e-3   # ... nor move a joint by more than this share of jmax T^3 (steep joints per mm)
HERMITE_CHECK_Z = (0.5, 0.25, 0.75)   # fractions of an interval where the Hermite inverse is checked
FEED_STEP_RATIO = 1.25      # a block whose feed is this many times its neighbour's gets ``_feed_step_points``
FEED_STEP_MARGIN = 1e-4     # ... this share beyond the reach of each trial filter's (``plan.fastest_fir``)
HERMITE_SCREEN = 0.25      # a check whose 3-point quadrature misses by at most this share of the tolerance
                            # passes without the 8-point one (``_hermite_certified``)


@dataclass
class _Grid:
    path: np.ndarray
    piece: np.ndarray
    block: np.ndarray
    u: np.ndarray
    s_block: np.ndarray       # measure from the block start
    js: np.ndarray
    jss: np.ndarray
    limit: np.ndarray         # feed / joint-velocity limit on x = sdot^2
    feed_x: np.ndarray        # feed^2 alone
    sigma: np.ndarray         # d s / d u (the feed measure's parametric speed)
    dsigma: np.ndarray        # d^2 s / d u^2
    first: np.ndarray         # (nb,) first grid index of each block
    last: np.ndarray
    hermite: np.ndarray       # (G,) interval [i, i + 1] inverted by the quintic Hermite u(s) (certified)
    kink: np.ndarray          # (k,) grid intervals holding a curvature break of the path inside a piece
    kink_jss: np.ndarray      # (k, nj) |jump of J_ss| at each of them
    path_s_before: np.ndarray | None = None   # (nb,) the running sum of the path's measure at each block start


def _block_feeds(blocks, lengths: np.ndarray, machine) -> np.ndarray:
    """Feed of each motion block in measure units per second (LinuxCNC's rule, G93 inverse time, rapids)."""
    feed = np.where(blocks.feed_mode == 93, lengths * blocks.feed / 60.0, blocks.feed / 60.0)
    rapid = np.where(blocks.measure == MEASURE_ROTARY, np.inf, machine.rapid_mm_s)
    return np.where(blocks.motion == 0, rapid, feed)


def _grid_intervals(measures, path_blocks, blocks, machine, min_intervals=None):
    """Grid intervals (nb,) of every block, fixed before the grid is built, and the grid points (nb,) they make.

    A block is ceil(its time at the programmed feed / DT_GRID_S) intervals (MIN_INTERVALS_CURVED where the
    joint map is curved), at most MAX_INTERVALS: so a block shorter than the grid spacing is one interval
    whatever its feed, and the grid is linear in the program.  ``min_intervals`` (nb,) raises the count
    where a block must be more (``_lone_intervals``).  Points: n + 1 per block plus the path's
    ``quadrature_breaks`` inside it (``_grid_parameters``) and its ``_feed_step_points``."""
    n_sub_all = np.ones(blocks.n, dtype=np.int64)
    points = np.zeros(blocks.n, dtype=np.int64)
    for pm, (b0, b1) in zip(measures, path_blocks):
        nb = b1 - b0
        lengths = pm.piece_lengths()
        feed = _block_feeds(_Slice(blocks, b0, b1), lengths, machine)
        curved = np.ones(nb, dtype=bool)
        if pm.native and not pm.tcp:
            curved = np.isin(blocks.motion[b0:b1], (2, 3))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            n_time = np.ceil(lengths / np.where(np.isfinite(feed), feed, machine.rapid_mm_s) / DT_GRID_S)
        n_time = np.nan_to_num(n_time, nan=1.0, posinf=MAX_INTERVALS)
        n_sub = np.clip(np.maximum(np.where(curved, MIN_INTERVALS_CURVED, 1), n_time), 1, MAX_INTERVALS).astype(np.int64)
        if min_intervals is not None:
            n_sub = np.maximum(n_sub, min_intervals[b0:b1])
        n_sub_all[b0:b1] = n_sub
        points[b0:b1] = n_sub + 1
        ub = _inner_breaks(pm)
        if ub.size:
            pb = np.clip(np.searchsorted(pm.knots, ub, side="right") - 1, 0, nb - 1)
            points[b0:b1] += np.bincount(pb, minlength=nb)
        step_piece, _ = _feed_step_points(pm, blocks, b0, b1, machine, n_sub)
        points[b0:b1] += np.bincount(step_piece, minlength=nb)
    return n_sub_all, points


def _inner_breaks(pm) -> np.ndarray:
    """The path's ``quadrature_breaks`` strictly inside its parameter interval (none for most paths)."""
    extra = getattr(pm.path, "quadrature_breaks", None)
    if extra is None:
        return np.zeros(0)
    ub = np.asarray(extra(), dtype=float)
    return ub[(ub > pm.knots[0]) & (ub < pm.knots[-1])]


def _build_grid(measures, path_blocks, blocks, machine, n_sub_all, reuse: dict | None = None, s_origin: float = 0.0):
    """The time-law grid of ``n_sub_all`` (nb,) intervals per block (``_grid_intervals``) and the feed of every
    block (``_block_feeds`` of the lengths the sampler will integrate).  ``reuse``: a dict kept between calls;
    a path whose intervals did not change since the last call reuses its part.  ``s_origin``: where the first
    path's running sum of the measure starts (``path_s_before`` of the block it starts at, for the rest of a
    path whose first blocks were planned in a window before: ``cncmotion.streaming``).  Each path's part
    depends on that path alone: the parts are computed on ``parallel.workers()`` threads, assembled in order."""
    feeds = np.zeros(blocks.n)
    path_s_before = np.zeros(blocks.n)
    todo = [p for p in range(len(measures)) if not (
        reuse is not None and p in reuse and np.array_equal(reuse[p][0], n_sub_all[path_blocks[p][0]:path_blocks[p][1]]))]
    made = dict(zip(todo, ordered_map(
        lambda p: _path_part(p, measures[p], path_blocks[p], blocks, machine, n_sub_all, s_origin), todo)))
    parts = []
    kinks = []
    offset = 0
    for p, (b0, b1) in enumerate(path_blocks):
        if p in made:
            part, kink, kink_jss, feed, s_before = made[p]
            if reuse is not None:
                reuse[p] = (n_sub_all[b0:b1].copy(), part, kink, kink_jss, feed, s_before.copy())
        else:
            _, part, kink, kink_jss, feed, s_before = reuse[p]
        feeds[b0:b1] = feed
        path_s_before[b0:b1] = s_before
        kinks.append((kink + offset, kink_jss))
        offset += part[0].shape[0]
        parts.append(part)
    cols = [np.concatenate([q[i] for q in parts]) for i in range(12)]
    block = cols[2]
    starts = np.flatnonzero(np.concatenate(([True], block[1:] != block[:-1])))
    ends = np.append(starts[1:] - 1, block.shape[0] - 1)
    grid = _Grid(*cols[:11], first=starts, last=ends, hermite=cols[11],
                 kink=np.concatenate([k[0] for k in kinks]), kink_jss=np.concatenate([k[1] for k in kinks]),
                 path_s_before=path_s_before)
    return grid, feeds


def _path_part(p, pm, span, blocks, machine, n_sub_all, s_origin):
    """Path ``p``'s columns of the grid (its own indices), its curvature breaks, its blocks' feeds and the running
    sum of its measure at each block start (``_build_grid``)."""
    b0, b1 = span
    vlim_feed = np.minimum(machine.vmax, machine.vmax) * PLAN_MARGIN[0]
    vlim_rapid = np.minimum(machine.rapid_vmax, machine.vmax) * PLAN_MARGIN[0]
    n_sub = n_sub_all[b0:b1]
    piece, u, first, last = _grid_parameters(pm, n_sub, _feed_step_points(pm, blocks, b0, b1, machine, n_sub))
    jets = pm.jets(piece, u)
    sigma, dsigma = pm.speed(piece, u, with_derivative=True)
    sigma = np.maximum(sigma, 1e-12)
    seg = np.zeros(piece.shape[0])
    inner = np.flatnonzero(piece[1:] == piece[:-1])
    seg[inner + 1] = pm.length(piece[inner], u[inner], u[inner + 1])
    seg[first] = 0.0
    s_block = np.cumsum(seg) if p or not s_origin else np.cumsum(np.concatenate(([s_origin], seg)))[1:]
    s_before = s_block[first]
    s_block -= s_block[first][piece]
    lengths = s_block[last]                   # the lengths the sampler will integrate
    feed = _block_feeds(_Slice(blocks, b0, b1), lengths, machine)
    js = jets[1] / sigma[:, None]
    jss = (jets[2] - jets[1] * (dsigma / sigma)[:, None]) / (sigma * sigma)[:, None]
    rapid = blocks.motion[b0:b1][piece] == 0
    vl = np.where(rapid[:, None], vlim_rapid, vlim_feed)
    with np.errstate(divide="ignore"):
        joint_x = np.min(np.where(np.abs(js) > 0, (vl / np.abs(js)) ** 2, np.inf), axis=1)
    feed_x = np.minimum(feed[piece], 1e12) ** 2
    hermite = np.zeros(piece.shape[0], dtype=bool)
    # a miss of ds moves joint j by |J_s| ds: keep that a small share of one period's jerk allowance
    allowance = HERMITE_JERK_SHARE * machine.jmax * machine.period_s ** 3
    steep = np.maximum(np.abs(js[inner]), np.abs(js[inner + 1]))
    with np.errstate(divide="ignore"):
        joint_tol = np.min(np.where(steep > 0, allowance / steep, np.inf), axis=1)
    hermite[inner] = _hermite_certified(pm, piece[inner], u[inner], u[inner + 1], s_block[inner],
                                        s_block[inner + 1], sigma[inner], sigma[inner + 1], dsigma[inner],
                                        dsigma[inner + 1], joint_tol)
    kink, kink_jss = _curvature_breaks(pm, u, 0)
    part = (np.full(piece.shape[0], p), piece, piece + b0, u, s_block, js, jss,
            np.minimum(feed_x, joint_x), feed_x, sigma, dsigma, hermite)
    return part, kink, kink_jss, feed, s_before


def _grid_parameters(pm, n_sub, extra=None):
    """Grid of one path: (piece, u) of n_sub[p] equal parameter steps on every piece p (both ends included,
    the end exactly its knot), with the path's ``quadrature_breaks`` added as points (a subdivision path's
    quintic spans: no grid interval then spans a break, so the Hermite inverse and the quadrature see a
    smooth speed) and the (piece, u) pairs ``extra`` (``_feed_step_points``), and the first and last grid
    index of every piece."""
    pieces = np.arange(n_sub.shape[0])
    piece = np.repeat(pieces, n_sub + 1)
    start = np.concatenate(([0], np.cumsum(n_sub + 1)[:-1]))
    j = np.arange(piece.shape[0]) - start[piece]
    k0, k1 = pm.knots[piece], pm.knots[piece + 1]
    u = np.where(j == n_sub[piece], k1, k0 + (j / n_sub[piece]) * (k1 - k0))
    ub = _inner_breaks(pm)
    pb = np.clip(np.searchsorted(pm.knots, ub, side="right") - 1, 0, pieces.shape[0] - 1)
    if extra is not None and extra[0].size:
        pb, ub = np.concatenate((pb, extra[0])), np.concatenate((ub, extra[1]))
    if ub.size:
        piece = np.concatenate((piece, pb))
        u = np.concatenate((u, ub))
        order = np.lexsort((u, piece))
        piece, u = piece[order], u[order]
        keep = np.ones(u.shape[0], dtype=bool)
        keep[1:] = (piece[1:] != piece[:-1]) | (u[1:] != u[:-1])      # a break on a uniform point: once
        piece, u = piece[keep], u[keep]
    first = np.flatnonzero(np.concatenate(([True], piece[1:] != piece[:-1])))
    last = np.append(first[1:] - 1, piece.shape[0] - 1)
    return piece, u, first, last


def _feed_step_points(pm, blocks, b0, b1, machine, n_sub):
    """(piece, u) of the grid points added in a block of the path ``pm`` (blocks [b0, b1)) next to a block of a
    lower feed F: in the faster block, FEED_STEP_MARGIN beyond REACH_SHARE (M + FILTER_STENCIL) T F from their
    junction for each filter length M that ``plan.fastest_fir`` tries (``trial_taps``), where that is inside
    the block's half next to the junction.  Only at a junction of two G1 blocks that a corner blend may pass
    (``blocks.segment.blendable_junctions``, with ``key_tolerances``: no rest, no change of feed mode, measure or
    TCP, a tip tolerance > 0): so none on the exact path (G61, tolerance 0: its streams stay byte-identical, tests/test_stream_hashes.py),
    and none where ``streaming`` may begin a window inside a linear path (its windows' grids are the whole
    program's).

    The time law holds the slower block's feed over its reach into the faster block (``reach.limit_reach``:
    REACH_SHARE (M + FILTER_STENCIL) T v, v the least of the feed and the point's other limits) and one grid
    point further (``profile.spread_limits``: x = sdot^2 is linear in s between grid points, so where the
    profile is held at the feed up to the last point within the reach, the point beyond must keep the feed
    too).  Where that point is a long grid interval of the faster block away, the slow feed is held over
    it as well: on the impeller (G93, 3.6-4.8 mm blocks at 9.5-12.7 mm/s beside 0.4-0.6 mm ones at 1.2-1.6
    mm/s, lines 3404 and 4181 of each blade) subdivision's 0.03 mm intervals held it about 19 samples longer
    than biarc's there, most of its 244-sample loss against linear.  With a point just beyond the reach the
    feed is held no further than the reach.  The points are placed by Newton's method on the exact measure
    (``PathMeasure.length``).  Only these few points: a geometric sequence of 40 per junction (covering any
    filter length) sampled the joint curvature next to the junctions so finely that their acceleration
    bounds slowed the ramps out of the slow blocks more than the shorter hold gained (measured on
    tests/test_timelaw_speed.G93_FEEDS: subdivision 3424 -> 3457 samples; 3425 with these).  A reach of
    another length (the ramp rule's filter, a point limited below its feed) keeps the grid as it was; the
    guarantee does not depend on these points (the spread holds whatever the grid)."""
    nb = n_sub.shape[0]
    none = (np.zeros(0, dtype=np.int64), np.zeros(0))
    if nb < 2:
        return none
    lengths = pm.piece_lengths()
    feed = _block_feeds(_Slice(blocks, b0, b1), lengths, machine)
    passable = blendable_junctions(blocks, b0, b1)      # junction j: between pieces j and j + 1
    period_s = float(machine.period_s)
    shares = REACH_SHARE * period_s * (trial_taps(machine) + FILTER_STENCIL) * (1.0 + FEED_STEP_MARGIN)
    pieces, us = [], []
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for side in (0, 1):                  # 0: the junction at the block's end, 1: at its start
            b = np.arange(nb - 1) + side     # the faster block
            other = b + 1 - 2 * side
            want = (passable & np.isfinite(feed[b]) & (feed[b] > FEED_STEP_RATIO * feed[other])
                    & (feed[other] > 0))
            b, other = b[want], other[want]
            d = feed[other][:, None] * shares[None, :]
            rows, cols = np.nonzero(d < 0.5 * lengths[b][:, None])
            if not rows.size:
                continue
            piece, d = b[rows], d[rows, cols]
            u = _measure_inverse(pm, piece, d, side)
            inside = (u > pm.knots[piece]) & (u < pm.knots[piece + 1])
            pieces.append(piece[inside])
            us.append(u[inside])
    if not pieces:
        return none
    return np.concatenate(pieces).astype(np.int64), np.concatenate(us)


def _measure_inverse(pm, piece, d, side, iterations=4):
    """u on each ``piece`` whose measure from the piece's end (side 0) or start (side 1) is ``d``: Newton's
    method on ``PathMeasure.length`` from the parametric speed at that end."""
    k0, k1 = pm.knots[piece], pm.knots[piece + 1]
    end = np.where(side == 0, k1, k0)
    sign = -1.0 if side == 0 else 1.0
    u = end + sign * d / np.maximum(pm.speed(piece, end), 1e-12)
    for _ in range(iterations):
        u = np.clip(u, k0, k1)
        got = pm.length(piece, u, k1) if side == 0 else pm.length(piece, k0, u)
        u = u - sign * (got - d) / np.maximum(pm.speed(piece, u), 1e-12)
    return u


def trial_taps(machine) -> np.ndarray:
    """The filter lengths (taps) that ``plan.fastest_fir`` tries besides the ramp rule's: FIR_TRIAL_SHARES of
    2 amax / jmax at the planned margins, in periods."""
    longest = float(np.max(2.0 * (machine.amax * PLAN_MARGIN[1]) / (machine.jmax * PLAN_MARGIN[2])))
    period_s = float(machine.period_s)
    return np.array([max(2, int(np.ceil(share * longest / period_s - 1e-9))) for share in FIR_TRIAL_SHARES],
                    dtype=float)


def _curvature_breaks(pm, u, offset):
    """Grid intervals (global indices) of one path's curvature breaks inside pieces and the jump of J_ss
    there: the joint jets one-sidedly at KINK_SIDE of the piece's parameter span before and after."""
    nj = pm.kinematics.n_joints
    breaks = getattr(pm.path, "curvature_breaks", None)
    if breaks is None:
        return np.zeros(0, dtype=np.int64), np.zeros((0, nj))
    ub = np.asarray(breaks(), dtype=float)
    ub = ub[(ub > pm.knots[0]) & (ub < pm.knots[-1])]
    if not ub.size:
        return np.zeros(0, dtype=np.int64), np.zeros((0, nj))
    piece = np.clip(np.searchsorted(pm.knots, ub, side="right") - 1, 0, pm.n_pieces - 1)
    i = np.clip(np.searchsorted(u, ub, side="right") - 1, 0, max(u.shape[0] - 2, 0))
    eps = KINK_SIDE * (pm.knots[piece + 1] - pm.knots[piece])
    both = np.concatenate((piece, piece))
    at = np.concatenate((np.maximum(ub - eps, pm.knots[piece]), np.minimum(ub + eps, pm.knots[piece + 1])))
    _, j1, j2 = pm.jets(both, at)
    sigma, dsigma = pm.speed(both, at, with_derivative=True)
    sigma = np.maximum(sigma, 1e-12)
    jss = (j2 - j1 * (dsigma / sigma)[:, None]) / (sigma * sigma)[:, None]
    n = ub.shape[0]
    return i + offset, np.abs(jss[n:] - jss[:n])


def _hermite_certified(pm, piece, u0, u1, s0, s1, sigma0, sigma1, dsigma0, dsigma1, joint_tol) -> np.ndarray:
    """Intervals whose Hermite inverse is within HERMITE_TOL_ABS of the exact arc length, and within
    ``joint_tol`` (the miss that would move a joint by HERMITE_JERK_SHARE of a period's jerk allowance), at
    every fraction ``HERMITE_CHECK_Z`` of the interval.

    The interpolation error of a quintic Hermite (zero at both ends with its first two derivatives) is
    z^3 (1 - z)^3 times a polynomial in z: the sixth derivative's term is symmetric and largest at the
    middle, the seventh's antisymmetric, zero at the middle and largest near z = 0.31 and 0.69.  Where the
    speed changes fast within the interval (a subdivision path's spans on short uneven blocks) the second
    dominates, so a check at the midpoint alone passes misses of 1e-6 mm (a jerk spike of twice jmax on
    xyzac-trt at 5 mm/s); the quarter points see 89 % of it.  The check evaluates the exact measure
    (Gauss-Legendre) at the interpolated u of each fraction.  Where it fails (or the data are not finite, or
    the parametric speed vanishes) samples are found by Newton's method on the exact arc length.

    The measure is first taken with 3-point Gauss-Legendre (``PathMeasure.short_length``, 3 evaluations of the
    speed instead of 8: the check is most of the grid's cost); a miss of at most HERMITE_SCREEN of the
    tolerance passes, every other is measured again with the 8-point rule and decided by it as before.  So the
    decisions are the 8-point rule's wherever the two rules differ by less than (1 - HERMITE_SCREEN) of the
    tolerance: on LinuxCNC's impeller they differ by at most 1.3e-5 of it (linear), 1.6e-4 (biarc,
    subdivision), and ``tests/test_timelaw.py`` holds the decisions equal on the pinned programs."""
    h = s1 - s0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok = (h > 0) & (sigma0 > 0) & (sigma1 > 0) & np.isfinite(dsigma0) & np.isfinite(dsigma1)
        rows = np.flatnonzero(ok)
        tol = np.minimum(HERMITE_TOL_ABS + HERMITE_TOL_REL * np.abs(s1[rows]), joint_tol[rows])
        for z in HERMITE_CHECK_Z:
            ur = hermite_inverse(z, u0[rows], u1[rows], h[rows], sigma0[rows], sigma1[rows], dsigma0[rows],
                                 dsigma1[rows])
            err = pm.short_length(piece[rows], u0[rows], ur) - z * h[rows]
            unsure = np.flatnonzero(~(np.abs(err) <= HERMITE_SCREEN * tol))
            if unsure.size:
                again = rows[unsure]
                err[unsure] = pm.length(piece[again], u0[again], ur[unsure]) - z * h[again]
            passed = np.abs(err) <= tol
            ok[rows[~passed]] = False
            rows, tol = rows[passed], tol[passed]
    return ok


class _Slice:
    """The block columns ``_block_feeds`` reads, for blocks [b0, b1)."""

    def __init__(self, blocks, b0, b1):
        self.feed_mode = blocks.feed_mode[b0:b1]
        self.feed = blocks.feed[b0:b1]
        self.measure = blocks.measure[b0:b1]
        self.motion = blocks.motion[b0:b1]


def _chains(grid: _Grid, blocks, machine):
    """Rest flags per block (True = the chain starts at this block) and corner limits at passed junctions."""
    nb = blocks.n
    rest = blocks.rest_before.copy()
    corner_x = np.full(nb, np.inf)            # limit at the junction before block b
    if nb > 1:
        left, right = grid.last[:-1], grid.first[1:]
        djs = grid.js[right] - grid.js[left]
        period_s = machine.period_s
        eps = CORNER_FRACTION * np.minimum(machine.amax * period_s, machine.jmax * period_s * period_s)
        with np.errstate(divide="ignore"):
            vc = np.min(np.where(np.abs(djs) > 0, eps / np.abs(djs), np.inf), axis=1)
        neighbours = np.minimum(grid.limit[left], grid.limit[right])
        stop = (vc * vc < PASS_RATIO ** 2 * neighbours) | (blocks.measure[1:] != blocks.measure[:-1])
        rest[1:] |= stop
        corner_x[1:] = vc * vc
    rest[0] = True
    return rest, corner_x


def _grid_and_chains(measures, path_blocks, blocks, machine, limits, filename, s_origin: float = 0.0):
    """The grid (its size checked against ``limits`` before it is built), the blocks' feeds and the chains.

    A chain that is one block of one grid interval (a block shorter than the grid spacing, at rest before
    and after: a stop, a corner) would have no point inside: both ends of its only interval are at rest, so
    the profile (constant path acceleration per interval) could not move, and its time would be the
    interval over the profile's standstill floor (``profile.X_FLOOR``: seconds per micrometre).  Such a
    block is given two intervals (``_lone_blocks``), whatever its feed; no other grid changes.  ``s_origin``:
    ``_build_grid``'s."""

    n_sub, points = _grid_intervals(measures, path_blocks, blocks, machine)
    reuse = {}
    while True:
        check_grid(points, blocks, limits, filename)
        grid, feeds = _build_grid(measures, path_blocks, blocks, machine, n_sub, reuse, s_origin)
        rest, corner_x = _chains(grid, blocks, machine)
        lone = _lone_blocks(grid, rest)
        if not lone.size:
            return grid, feeds, rest, corner_x
        points[lone] += 2 - n_sub[lone]      # each round turns blocks of one interval into two: it ends
        n_sub[lone] = 2


def _lone_blocks(grid: _Grid, rest) -> np.ndarray:
    """Blocks that are a whole chain (at rest before and after) of a single grid interval."""
    rest_after = np.append(rest[1:], True)
    return np.flatnonzero(rest & rest_after & (grid.last - grid.first == 1))


