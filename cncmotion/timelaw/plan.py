"""The time law of a whole program: grid, chains, profile, sampling, and the measured check with re-planning.

``plan_time_law`` takes the paths of a program (each with the motion blocks it covers) and returns, for every
sample at the controller period, the path, the path parameter u and the joints.  What it guarantees, checked
by finite differences on the emitted joints at the period (``check_stream``) and re-planned locally until
it holds (see ``TOLERANCE``):

* every joint's |v| <= vmax, |a| <= amax, |jerk| <= jmax, and the feed measure's rate <= the block's feed;
* rest (zero velocity) at the program start and end, before and after dwells, stops, tool changes, M-codes,
  TCP switches and at every corner whose joint velocity change would exceed ``CORNER_FRACTION`` of one
  period's acceleration and jerk allowance (a C0 corner of linear blocks is therefore an exact stop);
* at a rest, a sample lies exactly on the block end (the chain's last sample is its end pose); where the
  motion passes a block end at speed (tangent blocks, smooth paths), the end lies on the path between two
  samples, passed at the planned speed.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..errors import KinematicsError, LimitError, located
from ..interpolate.base import MEASURE_ROTARY
from ..jit import kernel
from .limits import TOLERANCE, ResourceLimits, check_grid, check_samples
from .measure import PathMeasure, joints_chunked, pole_zone_start
from .profile import bounds, erode, passes, sample_filtered

log = logging.getLogger("cncmotion.timelaw")

PLAN_MARGIN = (0.995, 0.99, 0.98)   # planned fraction of vmax, amax, jmax (room for discretization); the feed F
                                    # itself is planned exactly (the sampler meets it without drift)
CORNER_FRACTION = 0.25      # a corner may change a joint's velocity by this share of min(amax T, jmax T^2)
CURVATURE_JERK_SHARE = 0.25  # share of jmax left to the path's curvature terms (J_sss v^3, jumps of J_ss)
PASS_RATIO = 0.5            # a corner is passed when its speed is at least this share of the neighbours'
DT_GRID_S = 0.004           # grid spacing in time at the programmed feed
MIN_INTERVALS_CURVED = 8    # grid intervals per block where the joint map is curved
MAX_INTERVALS = 4000
REPLAN_LOCAL = 8            # local re-planning rounds, then whole-chain slow-downs
REPLAN_GLOBAL = 12
POLE_NOTE_DEG = 1.0         # a refusal where the tool axis is this near the pole of the outer rotary axis says so
SEAM_TOL = 1e-9            # joints (rad, mm) of one key pose computed at the end of a path and the start of the next
JUMP_RATIO = 20.0           # a joint step this many times vmax * period is a discontinuity, not a speed
STALL_ROUNDS = 3            # re-planning rounds without a 1 % gain in one block's worst ratio mean a step there
MAX_SLOWDOWN = 20.0         # re-planning may lengthen the stream at most this many times
CHECK_CHUNK = 65536         # stream samples measured at once (the differences stay in cache)
REUSE_TOL_ABS = 1e-10       # mm or deg: a re-planned chain's sample within this (plus REUSE_TOL_REL of s) of its
REUSE_TOL_REL = 1e-13       # previous value keeps its previous u and joints
KINK_JERK_SHARE = 0.9       # share of jmax a curvature break's one-period jerk spike may take at steady speed
KINK_SIDE = 1e-5            # one-sided jets at a curvature break this share of the piece's span away
HERMITE_TOL_ABS = 1e-7      # mm or deg: a grid interval's Hermite inverse u(s) may miss the exact arc length
HERMITE_TOL_REL = 1e-13     # by this much (plus this share of s) at its midpoint, else Newton is used
HERMITE_JERK_SHARE = 1e-3   # ... nor move a joint by more than this share of jmax T^3 (steep joints per mm)


@dataclass
class TimeLawResult:
    """Samples of the whole program: path index, u, joints (m, nj); block (m,) motion-block index or -1."""

    path: np.ndarray
    u: np.ndarray
    joints: np.ndarray
    block: np.ndarray
    s: np.ndarray
    warnings: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    block_feed: np.ndarray | None = None    # (n motion blocks,) planned feed, measure units/s (G93: its own
                                            # path length / (1/F)); inf for rotary rapids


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
    ``quadrature_breaks`` inside it (``_grid_parameters``)."""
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
    return n_sub_all, points


def _inner_breaks(pm) -> np.ndarray:
    """The path's ``quadrature_breaks`` strictly inside its parameter interval (none for most paths)."""
    extra = getattr(pm.path, "quadrature_breaks", None)
    if extra is None:
        return np.zeros(0)
    ub = np.asarray(extra(), dtype=float)
    return ub[(ub > pm.knots[0]) & (ub < pm.knots[-1])]


def _build_grid(measures, path_blocks, blocks, machine, n_sub_all, feeds_out: list, reuse: dict | None = None) -> _Grid:
    """The time-law grid of ``n_sub_all`` (nb,) intervals per block (``_grid_intervals``).  ``reuse``: a dict
    kept between calls; a path whose intervals did not change since the last call reuses its part."""
    vlim_feed = np.minimum(machine.vmax, machine.vmax) * PLAN_MARGIN[0]
    vlim_rapid = np.minimum(machine.rapid_vmax, machine.vmax) * PLAN_MARGIN[0]
    parts = []
    kinks = []
    offset = 0
    feeds = np.zeros(blocks.n)
    for p, (pm, (b0, b1)) in enumerate(zip(measures, path_blocks)):
        n_sub = n_sub_all[b0:b1]
        if reuse is not None and p in reuse and np.array_equal(reuse[p][0], n_sub):
            _, part, kink, kink_jss, feed = reuse[p]
            feeds[b0:b1] = feed
            kinks.append((kink + offset, kink_jss))
            offset += part[0].shape[0]
            parts.append(part)
            continue
        piece, u, first, last = _grid_parameters(pm, n_sub)
        jets = pm.jets(piece, u)
        sigma, dsigma = pm.speed(piece, u, with_derivative=True)
        sigma = np.maximum(sigma, 1e-12)
        seg = np.zeros(piece.shape[0])
        inner = np.flatnonzero(piece[1:] == piece[:-1])
        seg[inner + 1] = pm.length(piece[inner], u[inner], u[inner + 1])
        seg[first] = 0.0
        s_block = np.cumsum(seg)
        s_block -= s_block[first][piece]
        lengths = s_block[last]                   # the lengths the sampler will integrate
        feed = _block_feeds(_Slice(blocks, b0, b1), lengths, machine)
        feeds[b0:b1] = feed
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
        if reuse is not None:
            reuse[p] = (n_sub.copy(), part, kink, kink_jss, feed)
        kinks.append((kink + offset, kink_jss))
        offset += piece.shape[0]
        parts.append(part)
    cols = [np.concatenate([q[i] for q in parts]) for i in range(12)]
    block = cols[2]
    starts = np.flatnonzero(np.concatenate(([True], block[1:] != block[:-1])))
    ends = np.append(starts[1:] - 1, block.shape[0] - 1)
    feeds_out.append(feeds)
    return _Grid(*cols[:11], first=starts, last=ends, hermite=cols[11],
                 kink=np.concatenate([k[0] for k in kinks]), kink_jss=np.concatenate([k[1] for k in kinks]))


def _grid_parameters(pm, n_sub):
    """Grid of one path: (piece, u) of n_sub[p] equal parameter steps on every piece p (both ends included,
    the end exactly its knot), with the path's ``quadrature_breaks`` added as points (a subdivision path's
    quintic spans: no grid interval then spans a break, so the Hermite inverse and the quadrature see a
    smooth speed), and the first and last grid index of every piece."""
    pieces = np.arange(n_sub.shape[0])
    piece = np.repeat(pieces, n_sub + 1)
    start = np.concatenate(([0], np.cumsum(n_sub + 1)[:-1]))
    j = np.arange(piece.shape[0]) - start[piece]
    k0, k1 = pm.knots[piece], pm.knots[piece + 1]
    u = np.where(j == n_sub[piece], k1, k0 + (j / n_sub[piece]) * (k1 - k0))
    ub = _inner_breaks(pm)
    if ub.size:
        pb = np.clip(np.searchsorted(pm.knots, ub, side="right") - 1, 0, pieces.shape[0] - 1)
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


@kernel
def _hermite_u(z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1):
    d0, d1 = h / sigma0, h / sigma1
    dd0, dd1 = -h * h * dsigma0 / sigma0 ** 3, -h * h * dsigma1 / sigma1 ** 3
    # the polynomial in the power basis of z, from the Hermite data (a0 = u0, a1 = d0, a2 = dd0 / 2)
    du = u1 - u0
    a3 = 10.0 * du - 6.0 * d0 - 4.0 * d1 - 1.5 * dd0 + 0.5 * dd1
    a4 = -15.0 * du + 8.0 * d0 + 7.0 * d1 + 1.5 * dd0 - dd1
    a5 = 6.0 * du - 3.0 * d0 - 3.0 * d1 - 0.5 * dd0 + 0.5 * dd1
    u = u0 + z * (d0 + z * (0.5 * dd0 + z * (a3 + z * (a4 + z * a5))))
    return min(max(u, min(u0, u1)), max(u0, u1))


@kernel
def _hermite_loop(z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1):
    out = np.empty(z.shape[0])
    for k in range(z.shape[0]):
        out[k] = _hermite_u(z[k], u0[k], u1[k], h[k], sigma0[k], sigma1[k], dsigma0[k], dsigma1[k])
    return out


def hermite_inverse(z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1):
    """u at the fraction z in [0, 1] of a grid interval's measure, by the quintic Hermite interpolant of the
    inverse map u(s): it matches u, du/ds = 1/sigma and d2u/ds2 = -sigma'/sigma^3 at both ends (h = the
    interval's measure length).  The result is clipped to [u0, u1].  Arguments broadcast (1-D result)."""
    args = np.broadcast_arrays(*(np.asarray(a, dtype=float).reshape(-1) for a in
                                 (z, u0, u1, h, sigma0, sigma1, dsigma0, dsigma1)))
    return _hermite_loop(*(np.ascontiguousarray(a) for a in args))


def _hermite_certified(pm, piece, u0, u1, s0, s1, sigma0, sigma1, dsigma0, dsigma1, joint_tol) -> np.ndarray:
    """Intervals whose Hermite inverse is within HERMITE_TOL_ABS of the exact arc length, and within
    ``joint_tol`` (the miss that would move a joint by HERMITE_JERK_SHARE of a period's jerk allowance).

    The interpolation error of a quintic Hermite goes as z^3 (1 - z)^3 times the sixth derivative, largest at
    the middle of a short interval; the check evaluates the exact measure (Gauss-Legendre) at the
    interpolated u of the interval's midpoint.  Where it fails (or the data are not finite, or the
    parametric speed vanishes) samples are found by Newton's method on the exact arc length."""
    h = s1 - s0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok = (h > 0) & (sigma0 > 0) & (sigma1 > 0) & np.isfinite(dsigma0) & np.isfinite(dsigma1)
        rows = np.flatnonzero(ok)
        tol = np.minimum(HERMITE_TOL_ABS + HERMITE_TOL_REL * np.abs(s1[rows]), joint_tol[rows])
        ur = hermite_inverse(0.5, u0[rows], u1[rows], h[rows], sigma0[rows], sigma1[rows], dsigma0[rows],
                             dsigma1[rows])
        err = pm.length(piece[rows], u0[rows], ur) - 0.5 * h[rows]
        ok[rows[~(np.abs(err) <= tol)]] = False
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
        T = machine.period_s
        eps = CORNER_FRACTION * np.minimum(machine.amax * T, machine.jmax * T * T)
        with np.errstate(divide="ignore"):
            vc = np.min(np.where(np.abs(djs) > 0, eps / np.abs(djs), np.inf), axis=1)
        neighbours = np.minimum(grid.limit[left], grid.limit[right])
        stop = (vc * vc < PASS_RATIO ** 2 * neighbours) | (blocks.measure[1:] != blocks.measure[:-1])
        rest[1:] |= stop
        corner_x[1:] = vc * vc
    rest[0] = True
    return rest, corner_x


def _shape_jerk(grid: _Grid, rest):
    """Changes of J_ss between consecutive grid points that the motion passes at speed: (first index of each
    pair, their distance ds (0 at a junction), |change of J_ss| (k, nj))."""
    G = grid.u.shape[0]
    i = np.arange(G - 1)
    same_block = grid.block[1:] == grid.block[:-1]
    passed_junction = np.zeros(G - 1, dtype=bool)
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
    G = grid.u.shape[0]
    jp = machine.jmax * PLAN_MARGIN[2]
    T = machine.period_s
    out = np.full(G, np.inf)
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
            cap_j = np.where(rel[jump] > 0, KINK_JERK_SHARE * T / rel[jump], np.inf)
        _scatter_min_pairs(out, pair[jump], cap_j)
        pair, ds, rel = pair[~jump], ds[~jump], rel[~jump]
    if not pair.size:
        return out, np.full(chain_first.shape[0], 0.02)
    L = np.minimum(np.minimum(grid.limit[pair], grid.limit[pair + 1]), 1e12)
    with np.errstate(divide="ignore", invalid="ignore"):
        usage_pair = rel * np.minimum(L / T, np.where(ds > 0, L ** 1.5 / ds, np.inf))
    usage = np.zeros(G)
    _scatter_max(usage, pair, np.nan_to_num(usage_pair, nan=0.0))
    share_chain = np.clip(np.maximum.reduceat(usage, chain_first), 0.02, CURVATURE_JERK_SHARE)
    share = share_chain[chain[pair]]
    with np.errstate(divide="ignore", invalid="ignore"):
        cap_jump = np.where(rel > 0, share * T / rel, np.inf)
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


def _grid_and_chains(measures, path_blocks, blocks, machine, limits, filename):
    """The grid (its size checked against ``limits`` before it is built), the blocks' feeds and the chains.

    A chain that is one block of one grid interval (a block shorter than the grid spacing, at rest before
    and after: a stop, a corner) would have no point inside: both ends of its only interval are at rest, so
    the profile (constant path acceleration per interval) could not move, and its time would be the
    interval over the profile's standstill floor (``profile.X_FLOOR``: seconds per micrometre).  Such a
    block is given two intervals (``_lone_blocks``), whatever its feed; no other grid changes."""

    n_sub, points = _grid_intervals(measures, path_blocks, blocks, machine)
    reuse = {}
    while True:
        check_grid(points, blocks, limits, filename)
        feeds_out = []
        grid = _build_grid(measures, path_blocks, blocks, machine, n_sub, feeds_out, reuse)
        rest, corner_x = _chains(grid, blocks, machine)
        lone = _lone_blocks(grid, rest)
        if not lone.size:
            return grid, feeds_out[0], rest, corner_x
        points[lone] += 2 - n_sub[lone]      # each round turns blocks of one interval into two: it ends
        n_sub[lone] = 2


def _lone_blocks(grid: _Grid, rest) -> np.ndarray:
    """Blocks that are a whole chain (at rest before and after) of a single grid interval."""
    rest_after = np.append(rest[1:], True)
    return np.flatnonzero(rest & rest_after & (grid.last - grid.first == 1))


def plan_time_law(measures, path_blocks, blocks, machine, progress=None, limits=None,
                  filename: str = "<program>") -> TimeLawResult:
    """Sample the whole program at the period within the machine's limits (module docstring).

    ``limits``: the ``cncmotion.timelaw.limits.ResourceLimits`` of the grid and the samples (default: the defaults),
    checked before either is allocated; ``filename`` names the program in every refusal."""

    limits = limits or ResourceLimits()
    T = float(machine.period_s)
    nj = machine.n_joints
    grid, feeds, rest, corner_x = _grid_and_chains(measures, path_blocks, blocks, machine, limits, filename)
    if progress:
        progress("grid", 1, 1)
    G = grid.u.shape[0]
    chain_of_block = np.cumsum(rest) - 1
    n_chains = int(chain_of_block[-1]) + 1
    chain = chain_of_block[grid.block]
    # chain-relative s
    block_len = grid.s_block[grid.last]
    block_first_of_chain = np.flatnonzero(rest)
    cum = np.concatenate(([0.0], np.cumsum(block_len)))
    block_off = cum[:-1] - cum[block_first_of_chain][chain_of_block]
    s = block_off[grid.block] + grid.s_block
    chain_first = grid.first[block_first_of_chain]
    chain_last = np.append(chain_first[1:] - 1, G - 1)
    shape_limit, jerk_share = _curvature_jerk_limit(grid, machine, rest, chain, chain_first)
    limit = np.minimum(grid.limit, shape_limit)
    junction = np.flatnonzero(~rest[1:]) + 1            # blocks entered at speed
    limit[grid.first[junction]] = np.minimum(limit[grid.first[junction]], corner_x[junction])
    limit[grid.last[junction - 1]] = np.minimum(limit[grid.last[junction - 1]], corner_x[junction])
    start = chain_first[chain]
    end = chain_last[chain]
    chain_len = s[chain_last]
    chain_key_offset = np.concatenate(([0.0], np.cumsum(chain_len + 1.0)[:-1]))
    s_key = chain_key_offset[chain] + s

    amax, jmax, vmax = machine.amax * PLAN_MARGIN[1], machine.jmax * PLAN_MARGIN[2], machine.vmax
    derate = np.ones(G)

    # preliminary profile with the full budget: peak joint speeds choose each chain's FIR length
    L0, ap0, am0 = bounds(grid.js, grid.jss, limit, np.broadcast_to(amax, (G, nj)))
    x1 = passes(s, L0, ap0, am0, start, end)
    peak = np.maximum.reduceat(np.sqrt(x1)[:, None] * np.abs(grid.js), chain_first, axis=0)
    tj = np.max(np.minimum(2.0 * amax / jmax, np.sqrt(2.0 * peak / jmax)), axis=1)
    taps = np.maximum(2, np.ceil(tj / T - 1e-9)).astype(np.int64)
    budget_chain = np.minimum(amax[None], (1.0 - jerk_share)[:, None] * jmax[None] * (taps * T)[:, None] / 2.0)

    def plan(derate_now):
        budget = budget_chain[chain]
        L, ap, am = bounds(grid.js, grid.jss, limit, budget)
        # the cross term 3 J_ss sdot sddot of the joint jerk: path acceleration where the joints curve
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = np.min(np.where(np.abs(grid.jss) > 0, (jerk_share[chain] * 1.0)[:, None] * jmax /
                                    (3.0 * np.abs(grid.jss) * np.sqrt(np.maximum(L, 1e-300))[:, None]), np.inf),
                           axis=1)
        ap = np.minimum(ap, cross)
        am = np.minimum(am, cross)
        L = L * derate_now ** 2
        ap = ap * derate_now ** 2
        am = am * derate_now ** 2
        x2 = passes(s, L, ap, am, start, end)
        v2 = np.sqrt(x2)
        vn = np.maximum(v2, np.maximum(np.append(v2[1:], 0.0), np.insert(v2[:-1], 0, 0.0)))
        reach = (taps * T)[chain] * vn * 1.1 + 1e-12
        Le, ape, ame = erode(s_key, [L, ap, am], reach, start, end)
        x = passes(s, Le, ape, ame, start, end)
        return x

    chain_block = np.flatnonzero(rest)
    held = np.rint(blocks.dwell_before_s[chain_block] / T)          # float: checked before any integer count
    held[-1] += np.rint(blocks.dwell_after_s / T)

    def check_samples_of(redo, counts_before, duration, taps_redo):
        """Refuse (``limits.check_samples``) before the chains ``redo`` are sampled at ``duration``."""
        per_chain = counts_before.astype(float) + held
        per_chain[redo] = np.ceil(duration / T - 1e-9) + taps_redo + held[redo]
        check_samples(per_chain * T, per_chain, blocks.line[chain_block], T, limits, filename)

    warnings = []
    rounds = 0
    previous = None
    history = {}
    changed = np.ones(n_chains, dtype=bool)
    while True:
        x = plan(derate)
        values, counts = _sample_changed(s, x, chain_first, chain_last, taps, T, previous, changed, check_samples_of)
        samples, joints, fresh = _evaluate(values, counts, s, chain_first, chain_last, grid, measures, nj, previous,
                                           changed)
        values = samples.s
        stream, owner, held_block = _assemble(joints, samples, counts, blocks, rest, T)
        ratio, pos_of_sample = _check_fresh(stream, owner, fresh, samples, counts, previous, T, machine, blocks,
                                            filename)
        previous = _Previous(counts=counts, values=values, samples=samples, joints=joints, ratio=ratio,
                             pos_of_sample=pos_of_sample)
        if rounds == 0:
            first_length = stream.joints.shape[0]
        elif stream.joints.shape[0] > MAX_SLOWDOWN * first_length:
            k = int(np.argmax(ratio))
            raise _refusal(filename, blocks, stream, machine, k, _worst_joint(stream.joints, k, T, machine),
                           f"the limits cannot be met by slowing down (the stream grew "
                           f"{stream.joints.shape[0] / first_length:.0f}-fold while re-planning); the interpolated "
                           f"joint path is probably not smooth there")
        feed_ratio = _feed_ratio(values, samples, feeds, T)
        if progress:
            progress("time law", rounds + 1, REPLAN_LOCAL + REPLAN_GLOBAL + 1)
        worst = max(float(ratio.max(initial=0.0)), float(feed_ratio.max(initial=0.0)))
        if log.isEnabledFor(logging.DEBUG):
            k = int(np.argmax(ratio)) if ratio.size else 0
            log.debug("round %d: %d samples, worst joint ratio %.4f at sample %d (line %d), feed ratio %.4f, "
                      "%d samples over", rounds, stream.joints.shape[0], float(ratio.max(initial=0.0)), k,
                      int(blocks.line[stream.block[k]]) if ratio.size else 0, float(feed_ratio.max(initial=0.0)),
                      int(np.sum(ratio > 1 + TOLERANCE)))
        if worst <= 1.0 + TOLERANCE:
            break
        stalled = _stalled_block(history, ratio, stream.block)
        if stalled is not None:
            k = stalled
            j = _worst_joint(stream.joints, k, T, machine)
            raise _refusal(filename, blocks, stream, machine, k, j,
                           f"joint {machine.joint_names[j]} exceeds its limits by a factor {ratio[k]:.3g} at sample "
                           f"{k} however slowly the path is run: the interpolated joint path has a step or kink "
                           f"there (not smooth enough to follow)")
        rounds += 1
        if rounds > REPLAN_LOCAL + REPLAN_GLOBAL:
            # the worst place: a joint's (stream samples) or the feed's (samples before the dwells are held)
            if float(feed_ratio.max(initial=0.0)) > float(ratio.max(initial=0.0)):
                line, what = int(blocks.line[samples.block[int(np.argmax(feed_ratio))]]), "the feed"
            else:
                line, what = int(blocks.line[stream.block[int(np.argmax(ratio))]]), "the machine limits"
            raise LimitError(located(filename, line, f"the time law could not meet {what} (worst ratio "
                                      f"{worst:.4f} after {rounds - 1} re-plans); please report this program"))
        bad_chain, bad_s, factor = _violations(ratio, feed_ratio, stream, owner, values, counts)
        before = derate.copy()
        if rounds <= REPLAN_LOCAL:
            v_here = _local_speed(values, counts, bad_s, bad_chain, T)
            window = (1.5 * (taps * T)[bad_chain] + 4.0 * T) * v_here + 1e-9
            _lower_near(derate, s_key, chain_key_offset, bad_chain, bad_s, factor, window, start, end)
        else:
            mask = np.isin(chain, np.unique(bad_chain))
            derate[mask] *= 0.7
        changed = np.zeros(n_chains, dtype=bool)
        changed[np.unique(chain[derate != before])] = True
    if rounds:
        warnings.append(f"time law re-planned {rounds} time(s) where the measured stream exceeded a limit")
    stats = {"chains": n_chains, "grid_points": G, "replans": rounds, "fir_taps_max": int(taps.max(initial=0))}
    warnings += _feed_warnings(grid, samples, counts, blocks, feeds, T, machine, stream)
    res = TimeLawResult(path=stream.path, u=stream.u, joints=stream.joints, block=stream.block, s=stream.s,
                        warnings=warnings, stats=stats, block_feed=feeds)
    return res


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


def _sample_changed(s, x, chain_first, chain_last, taps, T, previous, changed, check):
    """``sample_filtered`` for the chains ``changed`` since ``previous``; the other chains' values are copied.
    ``check(redo, counts, duration, taps)`` is called before the chains ``redo`` are sampled (may raise)."""
    if previous is None:
        everything = np.arange(chain_first.shape[0])
        before = np.zeros(chain_first.shape[0], dtype=np.int64)
        return sample_filtered(s, x, chain_first, chain_last, taps, T,
                               lambda duration, m: check(everything, before, duration, m))[:2]
    redo = np.flatnonzero(changed)
    counts = previous.counts.copy()
    if not redo.size:
        return previous.values, counts
    n_pts = chain_last[redo] - chain_first[redo] + 1
    sub_first = _chain_starts(n_pts)
    idx = np.repeat(chain_first[redo] - sub_first, n_pts) + np.arange(int(n_pts.sum()))
    v_sub, c_sub, _ = sample_filtered(s[idx], x[idx], sub_first, sub_first + n_pts - 1, taps[redo], T,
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


def _check_fresh(stream, owner, fresh, samples, counts, previous, T, machine, blocks, filename):
    """``check_stream`` ratios of the assembled stream, measured anew where a sample (or one of the three
    before it) is fresh or a chain begins, copied from the previous round elsewhere; and the stream position
    of every sample.  Joint jumps are refused where measured (``_refuse_jumps``)."""
    m = stream.joints.shape[0]
    pos_of_sample = np.empty(owner.max(initial=-1) + 1 if m else 0, dtype=np.int64)
    pos_of_sample[owner] = np.arange(m)
    if previous is None:
        ratio = check_stream(stream.joints, T, machine.vmax, machine.amax, machine.jmax)
        _refuse_jumps_if(ratio, stream, blocks, machine, T, filename)
        return ratio, pos_of_sample
    first = _chain_starts(counts)
    measure = fresh[owner].copy()
    begins = np.zeros(fresh.shape[0], dtype=bool)
    begins[first[counts > 0]] = True
    measure |= begins[owner]
    for lag in (1, 2, 3):
        measure[lag:] |= measure[:-lag].copy()
    ratio = np.empty(m)
    copy = np.flatnonzero(~measure)
    if copy.size:
        o = owner[copy]
        c = samples.chain[o]
        prev_o = _chain_starts(previous.counts)[c] + (o - first[c])
        ratio[copy] = previous.ratio[previous.pos_of_sample[prev_o]]
    edges = np.flatnonzero(np.diff(np.concatenate(([0], measure.astype(np.int8), [0]))))
    for a, b in zip(edges[0::2].tolist(), edges[1::2].tolist()):
        lo = max(a - 3, 0)
        ratio[a:b] = check_stream(stream.joints[lo:b], T, machine.vmax, machine.amax, machine.jmax)[a - lo:]
    _refuse_jumps_if(ratio, stream, blocks, machine, T, filename)
    return ratio, pos_of_sample


def _worst_joint(joints, k, T, machine) -> int:
    """The joint whose |v|, |a| or |j| ending at sample k is the largest share of its limit."""
    window = joints[max(k - 3, 0):k + 1]
    worst = np.zeros(joints.shape[1])
    for order, lim in ((1, machine.vmax), (2, machine.amax), (3, machine.jmax)):
        if window.shape[0] > order:
            worst = np.maximum(worst, np.abs(np.diff(window, n=order, axis=0)[-1]) / (lim * T ** order))
    return int(np.argmax(worst))


def _refuse_jumps_if(ratio, stream, blocks, machine, T, filename):
    # a jump of JUMP_RATIO x vmax T is a velocity ratio beyond JUMP_RATIO: only then look for it
    if ratio.size and ratio.max() > JUMP_RATIO:
        _refuse_jumps(stream, blocks, machine, T, filename)


@dataclass
class _Stream:
    joints: np.ndarray
    path: np.ndarray
    u: np.ndarray
    block: np.ndarray
    s: np.ndarray


def _assemble(joints, samples, counts, blocks, rest, T):
    """Chains back to back (a chain's first sample is the previous one's last), dwells as held samples."""
    nc = counts.shape[0]
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    keep = np.ones(joints.shape[0], dtype=bool)
    keep[first[1:]] = False
    chain_block = np.flatnonzero(rest)
    dwell = blocks.dwell_before_s[chain_block]
    holds = np.rint(dwell / T).astype(np.int64)
    holds[0] = np.rint(blocks.dwell_before_s[0] / T).astype(np.int64)
    tail = int(np.rint(blocks.dwell_after_s / T))
    # index map: each kept sample, preceded by its chain's holds (copies of the chain's first sample)
    rep = keep.astype(np.int64)
    rep[first] += holds
    rep[-1] += tail
    idx = np.repeat(np.arange(joints.shape[0]), rep)
    owner = idx
    held_block = samples.block[idx]
    st = _Stream(joints=joints[idx], path=samples.path[idx], u=samples.u[idx], block=held_block, s=samples.s[idx])
    return st, owner, held_block


def _stalled_block(history: dict, ratio: np.ndarray, block: np.ndarray):
    """Sample index of the worst violation in a block that re-planning no longer improves, else None.

    ``history`` maps a block to the worst ratio over its samples beyond ``TOLERANCE`` in each of the
    consecutive rounds it has exceeded (updated here; a block within the limits drops out).  A block is
    stalled when it has exceeded for more than ``STALL_ROUNDS`` rounds and its ratio is not 1 % below the
    least of the ``STALL_ROUNDS`` rounds before.  Per block, because slowing one place down does not
    change the others: the stream's overall worst ratio may move from line to line as each is fixed.
    """
    bad = np.flatnonzero(ratio > 1.0 + TOLERANCE)
    blocks, inverse = np.unique(block[bad], return_inverse=True)
    worst = np.zeros(blocks.shape[0])
    np.maximum.at(worst, inverse, ratio[bad])
    now = dict(zip(blocks.tolist(), worst.tolist()))
    for b in list(history):
        if b not in now:
            del history[b]
    for b, r in now.items():
        history.setdefault(b, []).append(r)
    stalled = [b for b, h in history.items()
               if len(h) > STALL_ROUNDS and h[-1] > 0.99 * min(h[-STALL_ROUNDS - 1:-1])]
    if not stalled:
        return None
    b = max(stalled, key=lambda b: history[b][-1])
    rows = bad[block[bad] == b]
    return int(rows[np.argmax(ratio[rows])])


def _refuse_jumps(stream, blocks, machine, T, filename):
    """LimitError naming the line where a joint jumps between two samples (no time law can fix a jump)."""
    if stream.joints.shape[0] < 2:
        return
    step = np.abs(np.diff(stream.joints, axis=0)) / (machine.vmax * T)
    bad = np.argwhere(step > JUMP_RATIO)
    if not bad.size:
        return
    k, j = (int(v) for v in bad[0])
    # a path that leaves a joint's range before it jumps is refused for the range, as a linear one would be
    # (the jump is often where the inverse kinematics wraps far outside it)
    try:
        machine.check_limits(stream.joints[:k + 2])
    except KinematicsError as exc:
        raise KinematicsError(located(filename, int(blocks.line[stream.block[exc.sample]]), str(exc)),
                              sample=exc.sample) from None
    jump = (stream.joints[k + 1, j] - stream.joints[k, j]) * machine.output_scale[j]
    unit = machine.output_units[j]
    note = _pole_note(machine, stream.joints[k:k + 2], j)
    raise LimitError(located(
        filename, int(blocks.line[stream.block[k + 1]]), f"joint {machine.joint_names[j]} jumps by {jump:.6g} "
        f"{unit} between samples {k} and {k + 1}: the interpolated path's joints are not continuous there"
        f"{note or ' (an inverse-kinematics branch change or a pass through the pole)'}"))


def _refusal(filename, blocks, stream, machine, k: int, joint: int, what: str) -> LimitError:
    """The LimitError of a stream the time law gives up on at sample k, joint ``joint``: at k's line, with the
    pole's note where it applies."""
    return LimitError(located(filename, int(blocks.line[stream.block[k]]),
                               what + _pole_note(machine, stream.joints[max(k - 3, 0):k + 1], joint),
                               "a joint path smooth enough to follow within the machine's limits"))


def _pole_note(machine, joints, joint: int) -> str:
    """What a refusal of ``joint`` at the samples ``joints`` (k, nj) adds where their tool axis comes within
    ``POLE_NOTE_DEG`` of the pole of the outer rotary axis, else '': how near, why that is hard for the exact
    inverse kinematics, and what avoids it.  Only a rotary joint's refusal can be the pole's doing: a linear
    joint's says nothing of it (a vertical tool on a table machine is at the pole without any consequence)."""
    kin = machine.kinematics
    if not joints.shape[0] or not machine.rotary[joint]:
        return ""
    angle = float(np.degrees(np.min(kin.pole_angle(kin.forward(joints)[1]))))
    if not angle < POLE_NOTE_DEG:
        return ""
    outer = machine.joint_names[kin.outer_joint]
    projected = (", or ik: projected on this head (the option of biarc and subdivision: -O biarc.ik=projected "
                 "or -O subdivision.ik=projected, or interpolation: {biarc: {ik: projected}} in the machine YAML)"
                 if hasattr(kin, "inverse_projected") else "")
    return (f"; the tool axis is {angle:.2g} deg from the pole of joint {outer} there, where the exact inverse "
            f"kinematics turns {outer} by up to 180 deg (interpolates it within {np.degrees(kin.pole_rad):.2g} deg): "
            f"the linear interpolator{projected} avoids that")


def check_stream(joints: np.ndarray, period_s: float, vmax, amax, jmax) -> np.ndarray:
    """Per sample the worst ratio of |v|, |a|, |j| (finite differences at the period) to the limits.

    Returns (m,) ratios; the entry of sample k covers the differences that end at k.
    """
    m = joints.shape[0]
    out = np.zeros(m)
    if m < 2:
        return out
    T = float(period_s)
    scales = [1.0 / (np.asarray(lim, dtype=float) * T ** order) for order, lim in ((1, vmax), (2, amax), (3, jmax))]
    nj = joints.shape[1]
    for a in range(0, m, CHECK_CHUNK):
        lo = max(a - 3, 0)
        cols = np.ascontiguousarray(joints[lo:a + CHECK_CHUNK].T)        # (nj, n): differences in cache
        d = cols
        for order in range(3):
            d = d[:, 1:] - d[:, :-1]
            if not d.shape[1]:
                break
            worst = np.abs(d[0]) * scales[order][0]
            for j in range(1, nj):
                np.maximum(worst, np.abs(d[j]) * scales[order][j], out=worst)
            first = lo + order + 1                     # stream index of worst[0]
            skip = max(a - first, 0) if a else 0       # rows before a were written by the chunk before
            seg = out[first + skip:first + worst.shape[0]]
            np.maximum(seg, worst[skip:], out=seg)
    return out


def ratio_components(joints: np.ndarray, period_s: float, vmax, amax, jmax):
    """Max |v|/vmax, |a|/amax, |j|/jmax over the stream, each (nj,)."""
    d1 = np.diff(joints, axis=0) / period_s
    d2 = np.diff(d1, axis=0) / period_s
    d3 = np.diff(d2, axis=0) / period_s
    mx = lambda d, lim: (np.max(np.abs(d), axis=0) / lim) if d.shape[0] else np.zeros(joints.shape[1])
    return mx(d1, vmax), mx(d2, amax), mx(d3, jmax)


def _feed_ratio(values, samples, feeds, T):
    """Per sample (before assembly) the measure rate over the block's feed (the lesser of the two blocks a
    step joins; 0 at a chain's first sample and where the feed is not finite and positive)."""
    return _feed_ratio_loop(values, samples.chain.astype(np.int64), samples.block.astype(np.int64),
                            np.asarray(feeds, dtype=float), float(T))


@kernel
def _feed_ratio_loop(values, chain, block, feeds, T):
    out = np.zeros(values.shape[0])
    for k in range(1, values.shape[0]):
        if chain[k] != chain[k - 1]:
            continue
        f = min(feeds[block[k]], feeds[block[k - 1]])
        if np.isfinite(f) and f > 0:
            out[k] = (abs(values[k] - values[k - 1]) / T) / max(f, 1e-300)
    return out


def _violations(ratio, feed_ratio, stream, owner, values, counts):
    """Chains, positions and slow-down factors of the samples beyond the tolerance."""
    chain_of_sample = np.repeat(np.arange(counts.shape[0]), counts)
    bad = np.flatnonzero(ratio > 1.0 + TOLERANCE)
    src = owner[bad]
    factor_joint = 0.97 / np.sqrt(ratio[bad])
    badf = np.flatnonzero(feed_ratio > 1.0 + TOLERANCE)
    src = np.concatenate((src, badf))
    factor = np.concatenate((factor_joint, 0.99 / feed_ratio[badf]))
    return chain_of_sample[src], values[src], factor


def _local_speed(values, counts, bad_s, bad_chain, period_s):
    """Largest measure rate (per second) of the samples within 50 periods of each violation, in its chain."""
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    rate = np.abs(np.diff(values, append=values[-1:])) / period_s
    out = np.empty(bad_s.shape[0])
    for i, (c, sv) in enumerate(zip(bad_chain.tolist(), bad_s.tolist())):
        lo, hi = int(first[c]), int(first[c] + counts[c])
        j = lo + int(np.searchsorted(values[lo:hi], sv))
        out[i] = rate[max(lo, j - 50):min(hi, j + 50)].max(initial=0.0)
    return out


def _lower_near(derate, s_key, chain_key_offset, bad_chain, bad_s, factor, window, start, end):
    """Multiply the derate of grid points within ``window`` of each violation by its factor (once, the smallest)."""
    key = chain_key_offset[bad_chain] + bad_s
    lo = np.searchsorted(s_key, key - window, side="left")
    hi = np.searchsorted(s_key, key + window, side="right")
    order = np.lexsort((factor, lo))
    lo, hi, factor = lo[order], hi[order], factor[order]
    worst = np.ones(derate.shape[0])
    for a, b, f in zip(lo.tolist(), hi.tolist(), factor.tolist()):
        seg = worst[a:b]
        np.minimum(seg, f, out=seg)
    derate *= worst


def _feed_warnings(grid, samples, counts, blocks, feeds, T, machine, stream) -> list:
    """Blocks whose feed a joint velocity limit reduced, and G93 blocks too short to reach their feed."""
    out = []
    feed_x = grid.feed_x
    limited = (grid.limit < feed_x * (1 - 1e-9)) & (blocks.motion[grid.block] != 0)
    if limited.any():
        b = np.unique(grid.block[limited])
        js = np.abs(grid.js[limited])
        j_lim = np.argmax(js / machine.vmax, axis=1)
        names = ", ".join(sorted({machine.joint_names[k] for k in j_lim}))
        lines = ", ".join(str(int(blocks.line[k])) for k in b[:5])
        out.append(f"feed reduced below the programmed F by the velocity limit of joint(s) {names} in {b.size} "
                   f"block(s) (lines {lines}{', ...' if b.size > 5 else ''})")
    g93 = np.flatnonzero((blocks.feed_mode == 93) & (blocks.motion != 0))
    if g93.size:
        t_block = np.bincount(stream.block, minlength=blocks.n) * T
        wanted = 60.0 / blocks.feed[g93]
        slow = g93[t_block[g93] > wanted * 1.05 + 2 * T]
        if slow.size:
            lines = ", ".join(str(int(blocks.line[k])) for k in slow[:5])
            extra = float(np.sum(t_block[slow] - 60.0 / blocks.feed[slow]))
            out.append(f"{slow.size} of {g93.size} G93 block(s) take more than their 1/F (too short to reach "
                       f"their feed within the acceleration and jerk limits, or limited by a joint): lines {lines}"
                       f"{', ...' if slow.size > 5 else ''}; {extra:.3f} s longer in total")
    return out
