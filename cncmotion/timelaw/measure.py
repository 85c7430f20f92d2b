"""Feed measure along a path: its parametric speed, exact arc length and the inverse (Farouki Eq. 21).

The feed of a block is a rate of its *feed measure* (LinuxCNC's rule): the X Y Z path length in mm when
any of X Y Z moves (the tool tip under TCP, the X Y Z joints without), else the rotary motion in degrees.
``PathMeasure`` wraps one ``Path`` together with the measure of each of its pieces and gives

* ``speed(piece, u)``: sigma = |d measure / du| and d sigma / du,
* ``jets(piece, u)``: joints J and dJ/du, d2J/du2 (one-sided at the piece ends, where a linear path has corners),
* ``length(piece, u_a, u_b)``: the arc length of the measure by Gauss-Legendre quadrature (exact for lines,
  arcs and every polynomial speed up to degree 15), split at the path's ``quadrature_breaks`` and
  ``curvature_breaks`` (where the speed loses smoothness, a quadrature rule spanning one loses its order),
* ``invert(piece, u_lo, u_hi, target)``: the u with length(piece, u_lo, u) = target, by Newton's method on
  the exact arc length, safeguarded by bisection: the interpolation equation (21) of Farouki's survey solved
  to machine precision for every reference point, instead of the drifting Taylor interpolator (22).

What a path gives is the contract of ``cncmotion.interpolate.base``: a path with ``native_rates`` supplies
``feed_speed(piece, w, measure)`` and ``piece_jets(piece, w)`` (exact and cheap); otherwise speeds come from
``path(u, order=1)`` (tool tip under TCP) or from central differences of ``path.joints`` (joint measures), and
the jets from central differences of ``path.joints``.  A native path's rows, local w, measure and du/dw (and the
quadrature's nodes) are laid out by one compiled pass (``_native_arguments``) with the numpy formulas'
operations, so the speeds and lengths are those numbers bit for bit (``tests/test_jit_measure.py``).
"""

from __future__ import annotations

import numpy as np

from ..interpolate.base import MEASURE_ROTARY, MEASURE_XYZ, Path
from ..jit import kernel
from ..parallel import ordered_map, row_ranges
from ..units import DEG_PER_RAD
GAUSS_NODES = 8
_GX, _GW = np.polynomial.legendre.leggauss(GAUSS_NODES)
_GX3, _GW3 = np.polynomial.legendre.leggauss(3)
SPEED_FLOOR = 1e-3          # least parametric speed, relative to the piece's mean (generic paths only)
FD_REL_STEP = 1e-5           # central-difference step, relative to the piece's parameter interval
NEWTON_MAX_ITER = 30
SPLIT_ROWS = 20000          # intervals a worker gets at least where a native path's quadrature is split
CHUNK = 32768               # parameters evaluated at once on a path without its own fast methods (memory bound)


def joints_chunked(path, u, kinematics, seed) -> np.ndarray:
    """``path.joints`` over increasing u in chunks, each seeded by the last joints of the one before.

    A chunk never ends inside the pole zone (``Kinematics.near_pole``; the zone may be longer than a chunk
    where the time law crawls past the pole): it is doubled until its last sample lies outside, so that the
    inverse kinematics interpolates the zone's outer angle between the samples around it, as one call over u
    would.  Cut inside, the first chunk would hold the angle to its end and the next turn it within the rest
    of the zone: a step in its rate that no slow-down removes.
    """
    u = np.asarray(u, dtype=float)
    seed = np.asarray(seed, dtype=float)
    n = u.shape[0]
    if n <= CHUNK:
        return path.joints(u, kinematics, seed)
    out = []
    a = 0
    while a < n:
        b = min(n, a + CHUNK)
        while b < n and in_pole_zone(path, u[b - 1:b], kinematics)[0]:
            b = min(n, a + 2 * (b - a))
        j = path.joints(u[a:b], kinematics, seed)
        seed = j[-1]
        out.append(j)
        a = b
    return np.concatenate(out)


def in_pole_zone(path, u, kinematics) -> np.ndarray:
    """(m,) bool: the parameters u (m,) where the inverse kinematics puts the path's orientation in the pole
    zone (False everywhere for a kinematics without one)."""
    near_pole = getattr(kinematics, "near_pole", None)
    if near_pole is None or not getattr(kinematics, "pole_rad", 0.0) > 0.0:
        return np.zeros(np.shape(u), dtype=bool)
    return near_pole(path.orientation_at(u))


def pole_zone_start(path, u, kinematics, f: int, first: int = 0) -> int:
    """The index from which joints over u must be computed anew to include sample f: f itself, or where the
    pole zone holding sample f - 1 begins (not before ``first``), so that a restart never takes a seed the
    zone's interpolation put between two anchors (its kept samples lead to the old anchor, the new ones
    would lead from there to the new: a kink)."""
    step = 1
    while f > first:
        # the samples [lo, f) in doubling steps back from f: the last one outside the zone ends the search
        lo = max(first, f - step)
        outside = np.flatnonzero(~in_pole_zone(path, u[lo:f], kinematics))
        if outside.size:
            return lo + int(outside[-1]) + 1
        f, step = lo, 2 * step
    return f


def call_chunked(path, u, order: int = 0):
    """``path(u, order)`` in chunks: (tip_mm (m, 3), quat (m, 4))."""
    u = np.asarray(u, dtype=float)
    if u.shape[0] <= CHUNK:
        p = path(u, order)
        return p.tip_mm, p.quat
    tips, quats = [], []
    for a in range(0, u.shape[0], CHUNK):
        p = path(u[a:a + CHUNK], order)
        tips.append(p.tip_mm)
        quats.append(p.quat)
    return np.concatenate(tips), np.concatenate(quats)


@kernel
def _native_arguments(piece, u, nodes, knots, measure):
    """What a path with native rates is asked at (piece, u) (m,), or, with ``nodes`` (g,) given (g > 0), at the
    g quadrature nodes (a + b) / 2 + (b - a) / 2 nodes[j] of every interval [a, b] = [u[0, r], u[1, r]] (u (2, m)):
    each row's piece (m g,), local w = (u - knot) / (next knot - knot), feed measure and d u / d w, in one pass
    and with the operations of the numpy formulas (``PathMeasure.speed``, ``_quadrature``)."""
    m = piece.shape[0]
    g = max(nodes.shape[0], 1)
    rows = np.empty(m * g, dtype=np.int64)
    w = np.empty(m * g)
    meas = np.empty(m * g, dtype=np.int8)
    span = np.empty(m * g)
    for r in range(m):
        p = piece[r]
        lo = knots[p]
        k = knots[p + 1] - lo
        mid = 0.0
        half = 0.0
        if nodes.shape[0]:
            mid = 0.5 * (u[0, r] + u[1, r])
            half = 0.5 * (u[1, r] - u[0, r])
        for j in range(g):
            i = r * g + j
            x = mid + half * nodes[j] if nodes.shape[0] else u[0, r]
            rows[i] = p
            w[i] = (x - lo) / k
            meas[i] = measure[p]
            span[i] = k
    return rows, w, meas, span


_NO_NODES = np.zeros(0)


class PathMeasure:
    """One path, the feed measure of each piece, and the kinematics used to turn it into joints."""

    def __init__(self, path: Path, measure: np.ndarray, kinematics, seed_joints: np.ndarray, tcp: bool):
        self.path = path
        self.knots = np.asarray(path.knots, dtype=float)
        self.measure = np.asarray(measure, dtype=np.int8)
        self.kinematics = kinematics
        self.seed = np.asarray(seed_joints, dtype=float)
        self.tcp = bool(tcp)
        self.native = bool(path.native_rates)
        # parameters where the speed loses smoothness (a biarc's arc joints, a subdivision path's spans): a
        # quadrature never spans one (its error would jump the sampled u at grid points)
        self.breaks = np.sort(np.concatenate((np.asarray(path.quadrature_breaks(), dtype=float),
                                              np.asarray(path.curvature_breaks(), dtype=float))))
        self.linear_index = np.asarray(kinematics.linear_index)
        self.rotary_index = np.asarray(kinematics.rotary_index)
        # a smooth path may nearly stall the feed measure (the tip stops while the joints still move); the
        # speed is floored there at SPEED_FLOOR of the piece's mean so that s(u) stays a usable coordinate
        self.floor = np.zeros(self.n_pieces)
        if not self.native:
            self.floor = SPEED_FLOOR * self.piece_lengths() / np.diff(self.knots)

    @property
    def n_pieces(self) -> int:
        return len(self.knots) - 1

    def _w(self, piece, u):
        lo = self.knots[piece]
        return (u - lo) / (self.knots[piece + 1] - lo)

    def _du_dw(self, piece):
        return self.knots[piece + 1] - self.knots[piece]

    # -- joints and their u-derivatives ------------------------------------------------------------
    def joints(self, u) -> np.ndarray:
        return joints_chunked(self.path, u, self.kinematics, self.seed)

    def jets(self, piece, u):
        """J, dJ/du, d2J/du2 (m, nj) at increasing u on the given pieces (u inside [knot, next knot])."""
        piece = np.asarray(piece, dtype=np.int64)
        u = np.asarray(u, dtype=float)
        if self.native:
            j0, j1, j2 = self.path.piece_jets(piece, self._w(piece, u))
            k = self._du_dw(piece)[:, None]
            return j0, j1 / k, j2 / (k * k)
        h = FD_REL_STEP * self._du_dw(piece)
        lo, hi = self.knots[piece] + h, self.knots[piece + 1] - h
        c = np.clip(u, lo, hi)
        stencil = np.stack((c - h, c, c + h), axis=1).reshape(-1)
        f = self.joints(stencil).reshape(u.shape[0], 3, -1)
        d1 = (f[:, 2] - f[:, 0]) / (2 * h)[:, None]
        d2 = (f[:, 2] - 2 * f[:, 1] + f[:, 0]) / (h * h)[:, None]
        off = (u - c)[:, None]
        return f[:, 1] + off * d1 + 0.5 * off * off * d2, d1 + off * d2, d2

    # -- the feed measure -------------------------------------------------------------------------
    def speed(self, piece, u, with_derivative: bool = False):
        """sigma(u) = |d measure/du| (m,) and, if asked, d sigma/du (m,)."""
        piece = np.asarray(piece, dtype=np.int64)
        u = np.asarray(u, dtype=float)
        if self.native:
            piece, w, meas, k = _native_arguments(np.ascontiguousarray(piece), np.ascontiguousarray(u).reshape(1, -1),
                                                  _NO_NODES, self.knots, self.measure)
            return self._native_speed(piece, w, meas, k, with_derivative)
        meas = self.measure[piece]
        sigma = np.empty(u.shape)
        dsigma = np.zeros(u.shape)
        tip_rows = np.flatnonzero((meas == MEASURE_XYZ) & self.tcp)
        joint_rows = np.flatnonzero(~((meas == MEASURE_XYZ) & self.tcp))
        if tip_rows.size:
            d1 = call_chunked(self.path, u[tip_rows], 1)[0]
            sigma[tip_rows] = np.linalg.norm(d1, axis=-1)
            if with_derivative:
                d2 = call_chunked(self.path, u[tip_rows], 2)[0]
                dsigma[tip_rows] = np.sum(d1 * d2, axis=-1) / np.maximum(sigma[tip_rows], 1e-300)
        if joint_rows.size:
            _, j1, j2 = self.jets(piece[joint_rows], u[joint_rows])
            rot = meas[joint_rows] == MEASURE_ROTARY
            lin1, rot1 = j1[:, self.linear_index], j1[:, self.rotary_index] * DEG_PER_RAD
            lin2, rot2 = j2[:, self.linear_index], j2[:, self.rotary_index] * DEG_PER_RAD
            s_lin, s_rot = np.linalg.norm(lin1, axis=1), np.linalg.norm(rot1, axis=1)
            sigma[joint_rows] = np.where(rot, s_rot, s_lin)
            if with_derivative:
                ds_lin = np.sum(lin1 * lin2, axis=1) / np.maximum(s_lin, 1e-300)
                ds_rot = np.sum(rot1 * rot2, axis=1) / np.maximum(s_rot, 1e-300)
                dsigma[joint_rows] = np.where(rot, ds_rot, ds_lin)
        floor = self.floor[piece]
        low = sigma < floor
        sigma = np.where(low, floor, sigma)
        dsigma = np.where(low, 0.0, dsigma)
        return (sigma, dsigma) if with_derivative else sigma

    def _native_speed(self, piece, w, meas, k, with_derivative: bool):
        """``speed`` of a path with native rates at the rows of ``_native_arguments``."""
        sigma = self.path.feed_speed(piece, w, meas) / k
        if not with_derivative:
            return sigma
        h = 1e-6
        wc = np.clip(w, h, 1 - h)
        ds = (self.path.feed_speed(piece, wc + h, meas) - self.path.feed_speed(piece, wc - h, meas)) / (2 * h)
        return sigma, ds / (k * k)

    def constant_speed(self, piece) -> tuple[np.ndarray, np.ndarray]:
        """Pieces whose speed is constant (straight lines of a linear path) and that speed (0 elsewhere)."""
        piece = np.asarray(piece, dtype=np.int64)
        if self.native:
            mask, speed = self.path.constant_speed_pieces(self.measure)
            k = self._du_dw(piece)
            return mask[piece], speed[piece] / k
        return np.zeros(piece.shape, dtype=bool), np.zeros(piece.shape)

    def length(self, piece, u_a, u_b) -> np.ndarray:
        """Measure length from u_a to u_b on the given pieces: exact on straight pieces, else Gauss-Legendre
        with GAUSS_NODES nodes on each stretch between the path's breaks (``self.breaks``)."""
        return self._integrate(piece, u_a, u_b, _GX, _GW)

    def short_length(self, piece, u_a, u_b) -> np.ndarray:
        """``length`` with 3 Gauss-Legendre nodes a stretch: exact to rounding over a short step (Newton's,
        ``invert``), a first measure elsewhere (``grid._hermite_certified``)."""
        return self._integrate(piece, u_a, u_b, _GX3, _GW3)

    def _integrate(self, piece, u_a, u_b, gx, gw) -> np.ndarray:
        piece = np.asarray(piece, dtype=np.int64)
        u_a = np.asarray(u_a, dtype=float)
        u_b = np.asarray(u_b, dtype=float)
        const, sig_c = self.constant_speed(piece)
        out = sig_c * (u_b - u_a)
        rows = np.flatnonzero(~const)
        if not rows.size:
            return out
        a, b, pr = u_a[rows], u_b[rows], piece[rows]
        if self.breaks.size:
            # split [a, b] at the breaks strictly inside it (either order of a and b)
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            first = np.searchsorted(self.breaks, lo, side="right")
            n_in = np.searchsorted(self.breaks, hi, side="left") - first
            if n_in.max(initial=0) > 0:
                parts = n_in + 1
                owner = np.repeat(np.arange(rows.size), parts)
                k = np.arange(owner.size) - np.repeat(np.cumsum(parts) - parts, parts)
                left = np.where(k == 0, lo[owner], self.breaks[np.minimum(first[owner] + k - 1, self.breaks.size - 1)])
                right = np.where(k == parts[owner] - 1, hi[owner],
                                 self.breaks[np.minimum(first[owner] + k, self.breaks.size - 1)])
                pieces = self._quadrature(pr[owner], left, right, gx, gw)
                total = np.bincount(owner, weights=pieces, minlength=rows.size)
                out[rows] = np.where(b >= a, total, -total)
                return out
        out[rows] = self._quadrature(pr, a, b, gx, gw)
        return out

    def _quadrature(self, piece, a, b, gx, gw) -> np.ndarray:
        half = 0.5 * (b - a)
        if self.native:
            ends = np.stack((np.asarray(a, dtype=float), np.asarray(b, dtype=float)))
            piece = np.ascontiguousarray(piece, dtype=np.int64)

            def speeds(r):        # the speeds at the nodes are row by row: on the workers' row ranges
                rows, w, meas, k = _native_arguments(piece[r[0]:r[1]], np.ascontiguousarray(ends[:, r[0]:r[1]]),
                                                     gx, self.knots, self.measure)
                return self._native_speed(rows, w, meas, k, False)
            sig = np.concatenate(ordered_map(speeds, row_ranges(piece.shape[0], SPLIT_ROWS)))
            # (the weighted sums in one call: a BLAS product's rounding may depend on where its rows begin)
            return half * (sig.reshape(half.shape[0], gx.size) @ gw)
        nodes = (0.5 * (a + b))[:, None] + half[:, None] * gx[None]
        sig = self.speed(np.repeat(piece, gx.size), nodes.reshape(-1)).reshape(nodes.shape)
        return half * (sig @ gw)

    def piece_lengths(self, panels: int = 4) -> np.ndarray:
        """Measure length of every piece (exact for linear paths, composite quadrature otherwise)."""
        exact = self.path.measure_lengths() if self.native else None
        if exact is not None:
            xyz, rot = exact
            return np.where(self.measure == MEASURE_ROTARY, rot, xyz)
        p = np.repeat(np.arange(self.n_pieces), panels)
        frac = np.tile(np.arange(panels + 1) / panels, (self.n_pieces, 1))
        edges = self.knots[:-1, None] + frac * np.diff(self.knots)[:, None]
        a, b = edges[:, :-1].reshape(-1), edges[:, 1:].reshape(-1)
        return self.length(p, a, b).reshape(self.n_pieces, panels).sum(axis=1)

    def invert(self, piece, u_lo, u_hi, target) -> np.ndarray:
        """u in [u_lo, u_hi] with length(piece, u_lo, u) = target (0 <= target <= length of the bracket).

        Newton's method on the exact arc length (the speed is its derivative), started from the linear
        interpolate of the bracket and kept inside it by bisection; converges to machine precision.  On a
        straight piece the first Newton step is exact, and is taken in closed form.
        """
        piece = np.asarray(piece, dtype=np.int64)
        lo = np.asarray(u_lo, dtype=float).copy()
        hi = np.asarray(u_hi, dtype=float).copy()
        target = np.asarray(target, dtype=float)
        base = lo.copy()
        const, sig_c = self.constant_speed(piece)
        u = np.empty(piece.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            u_const = np.clip(lo + target / sig_c, lo, hi)
        u[const] = np.where(sig_c[const] > 0, u_const[const], lo[const])
        rows = np.flatnonzero(~const)
        if not rows.size:
            return u
        total = self.length(piece[rows], lo[rows], hi[rows])
        tr = target[rows]
        frac = np.where(total > 0, np.clip(tr / np.where(total > 0, total, 1.0), 0.0, 1.0), 0.0)
        ur = lo[rows] + frac * (hi[rows] - lo[rows])
        lo_r, hi_r, base_r, pr = lo[rows], hi[rows], base[rows], piece[rows]
        tol = 8.0 * np.finfo(float).eps * np.maximum(np.abs(total), 1e-300)
        active = np.flatnonzero((total > 0) & (frac > 0) & (frac < 1))
        f_all = np.zeros(rows.size)
        u_prev = base_r.copy()
        for it in range(NEWTON_MAX_ITER):
            if not active.size:
                break
            ua = ur[active]
            if it == 0:
                f = self.length(pr[active], base_r[active], ua) - tr[active]
            else:
                # the step since the last iterate is short: 3-point Gauss-Legendre is exact there to rounding
                f = f_all[active] + self.short_length(pr[active], u_prev[active], ua)
            f_all[active] = f
            u_prev[active] = ua
            lo_r[active] = np.where(f < 0, ua, lo_r[active])
            hi_r[active] = np.where(f > 0, ua, hi_r[active])
            sig = self.speed(pr[active], ua)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = ua - f / sig
            outside = ~np.isfinite(step) | (step < lo_r[active]) | (step > hi_r[active])
            step = np.where(outside, 0.5 * (lo_r[active] + hi_r[active]), step)
            small = np.abs(step - ua) <= 4.0 * np.finfo(float).eps * np.maximum(np.abs(ua), 1.0)
            done = (np.abs(f) <= tol[active]) | small
            ur[active] = np.where(np.abs(f) <= tol[active], ua, step)
            active = active[~done]
        u[rows] = ur
        return u
