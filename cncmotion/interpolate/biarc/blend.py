"""Curvature-continuous (G2 / C2) biarc motion: quintic Hermite blends over the biarc's curvature jumps.

The biarc (``spline.biarc_spline``) is C1: its second derivatives jump at every arc junction Q2 and at every
inner key.  Under a jerk limit a jump dk of the joint-space curvature passed at speed v is a jerk of
dk v^2 / T in one period T, so the time law must cap v <= sqrt(jmax T / dk) there.  Here a short window
[c - d, c + d] around every such break c is replaced, in the position curve (R^3) and in the homogeneous
orientation curve C(u) (R^4) alike, by the quintic Hermite polynomial that matches the value and the first and
second u-derivatives of the biarc at both window ends.  The blended curves are C2 in u; the unit orientation
C / |C| is then C2 too (the normalization is smooth where |C| > 0), and so are the joints the inverse kinematics
makes of (tip, orientation) and their derivatives in the feed measure (J_s, J_ss): no jump is left for the time
law to cap.  This is the "quintic Hermite in R^4, normalized" construction; the quintic (degree-5) Hermite
is the least degree that interpolates second-order jets at both ends.  It is a local smoothing of the kind
CNC corner rounding uses (a transition curve inserted within a tolerance band), applied to a curvature jump
rather than to a tangent corner.

How long a window may be.  The blend stays within a share ``c2_share`` (default 1/2) of the path tolerance of
the biarc it replaces: the other half is left to the CAM key-pose reduction that runs before the interpolator
(it drops key poses within the tolerance).  At an inner key i the budget is that share of
``KeyPoses.tolerance_mm[i]`` (tool tip, mm) and ``tolerance_deg[i]`` (orientation, deg); at the junction inside
key interval i, of the larger of its two keys' tolerances (each of them is at most the block's own: a key's
tolerance is the smaller of its two blocks').  A break with budget 0 (G61 / G61.1, the run's ends, or
``KeyPoses`` without tolerances) keeps its jump: with tolerance 0 everywhere the path is the C1 biarc itself.
For a jump D of the second derivative the Hermite departs from the two arcs by at most
``_HERMITE_KINK_DEVIATION`` |D| d^2 (0.01074, the exact maximum for two parabolas), which gives a first d;
it is also kept to half the distance to the nearer neighbouring break (windows never overlap; a window is
symmetric about its break: an uneven one, reaching far into a long arc beside a short one, was tried and can
nearly stop the tip inside it) and then verified: the blended path is sampled inside every window
(``_VERIFY_SAMPLES`` Chebyshev points, denser towards the ends) against the C1 biarc, tool tip (the position
curve in TCP programs, the forward kinematics of the joints in joint programs) and full rotation angle (which
bounds the tool axis' angle), and the speed of the position curve (the feed measure) must stay above
``_MIN_SPEED_SHARE`` of the biarc's there; each window that fails is shrunk and tried again, and one that
still fails after ``_VERIFY_ROUNDS`` keeps its jump.

What the blend changes.  A key pose inside a window is no longer passed exactly, but within the budget; the
window around a key is split at the key and each half belongs to its key interval (the knots are unchanged).
Inside a window the third derivative is bounded (of the order |D| / (2 d)), at the window ends it jumps:
the ends are the path's ``quadrature_breaks`` (the time law's grid puts points there) and the breaks a window covers are
no longer ``curvature_breaks``.
"""

from __future__ import annotations

import numpy as np

from ...errors import MotionError
from ...jit import kernel
from .spline import RationalQuadraticSpline, derivative_of_order

# max |H(u) - C(u)| / (|D| d^2) over a window [-d, d] when C is two parabolas whose second derivatives differ by
# D at 0 and H the quintic Hermite of C's jets at +-d (the maximum is at u = -0.265 d, by symmetry also +0.265 d).
_HERMITE_KINK_DEVIATION = 0.010736

# Window half-width at most this share of the distance to the neighbouring break (windows never overlap).
_NEIGHBOUR_SHARE = 0.5

# Verification: points sampled inside every window, rounds of shrinking, and the shrink factor's floor.
_VERIFY_SAMPLES = 15
_VERIFY_ROUNDS = 6
_SHRINK_FLOOR = 0.3

# Inside a window the blend's position speed |P'| stays above this share of the C1 biarc's least there.
_MIN_SPEED_SHARE = 0.5

# Two breaks of the two curves closer than this share of the domain are one break.
_SAME_BREAK = 1e-12


def quintic_hermite_coefficients(p0, v0, a0, p1, v1, a1, h):
    """Coefficients (m, 6, dim) in t = (u - a) / h of the quintic matching value, first and second u-derivative
    (p, v, a each (m, dim)) at both ends of windows of length h (m,)."""
    h = np.asarray(h, dtype=float)[:, None]
    v0, v1, a0, a1 = v0 * h, v1 * h, a0 * h * h, a1 * h * h
    d = p1 - p0
    c = np.empty(p0.shape[:1] + (6,) + p0.shape[1:])
    c[:, 0] = p0
    c[:, 1] = v0
    c[:, 2] = 0.5 * a0
    c[:, 3] = 10.0 * d - 6.0 * v0 - 4.0 * v1 - 0.5 * (3.0 * a0 - a1)
    c[:, 4] = -15.0 * d + 8.0 * v0 + 7.0 * v1 + 0.5 * (3.0 * a0 - 2.0 * a1)
    c[:, 5] = 6.0 * d - 3.0 * (v0 + v1) - 0.5 * (a0 - a1)
    return c


def _window_jets(coef, j, t, h, max_order):
    """[H, H', H''] per u (d/du = d/dt / h) of the quintics ``coef[j]`` (coef (k, 6, dim), j (m,)) at t (m,), up
    to ``max_order``, in one compiled pass (``_window_jets_kernel``)."""
    value, first, second = _window_jets_kernel(coef, np.ascontiguousarray(j, dtype=np.int64),
                                               np.ascontiguousarray(t, dtype=float),
                                               np.ascontiguousarray(h, dtype=float), max_order)
    return [value, first, second][:max_order + 1]


@kernel
def _window_jets_kernel(coef, j, t, h, max_order):
    """Horner's scheme of the value, d/du and d2/du2 of quintics coef[j] (k, 6, dim) at t (m,), term for term
    the numpy formulas this replaced (value = value * t + c_k; k c_k and k (k - 1) c_k; over h and h * h)."""
    m = j.shape[0]
    dim = coef.shape[2]
    value = np.empty((m, dim))
    first = np.empty((m if max_order >= 1 else 0, dim))
    second = np.empty((m if max_order >= 2 else 0, dim))
    for r in range(m):
        c = coef[j[r]]
        tr = t[r]
        for d in range(dim):
            v = c[5, d]
            for k in range(4, -1, -1):
                v = v * tr + c[k, d]
            value[r, d] = v
            if max_order >= 1:
                f = 5.0 * c[5, d]
                for k in range(4, 0, -1):
                    f = f * tr + k * c[k, d]
                first[r, d] = f / h[r]
            if max_order >= 2:
                g = 20.0 * c[5, d]
                for k in range(4, 1, -1):
                    g = g * tr + (k * (k - 1)) * c[k, d]
                second[r, d] = g / (h[r] * h[r])
    return value, first, second


@kernel
def _window_speed_kernel(lo, hi, coef, j, u, out):
    """|H'(u)| into ``out`` (m,) at the u (m,) inside a window (j (m,): the window at or before each u,
    ``searchsorted(lo, u, "right") - 1``; inside where j >= 0 and u < hi[j]): the windows' quintics coef
    (k, 6, dim) at t = (u - lo) / h by the Horner of ``_window_jets_kernel``, over h, and numpy's norm (the
    squares summed left to right)."""
    dim = coef.shape[2]
    for r in range(u.shape[0]):
        w = j[r]
        if w < 0 or not u[r] < hi[w]:
            continue
        h = hi[w] - lo[w]
        tr = (u[r] - lo[w]) / h
        total = 0.0
        for d in range(dim):
            f = 5.0 * coef[w, 5, d]
            for k in range(4, 0, -1):
                f = f * tr + k * coef[w, k, d]
            f = f / h
            total += f * f
        out[r] = np.sqrt(total)


def unit_jets_of(jets):
    """[C/|C|, (C/|C|)', (C/|C|)''] from [C, C', C''] (as many orders as given; ``RationalQuadraticSpline.unit_jets``'s
    quotient rule) and |C| per row."""
    c = jets[0]
    norm = np.linalg.norm(c, axis=-1)
    q = c / norm[:, None]
    out = [q]
    if len(jets) > 1:
        c1 = jets[1]
        n1 = np.sum(q * c1, axis=-1)
        q1 = (c1 - q * n1[:, None]) / norm[:, None]
        out.append(q1)
        if len(jets) > 2:
            c2 = jets[2]
            n2 = (np.sum(c1 * c1, axis=-1) + np.sum(c * c2, axis=-1) - n1 * n1) / norm
            out.append((c2 - 2.0 * q1 * n1[:, None] - q * n2[:, None]) / norm[:, None])
    return out, norm


class BlendedSpline:
    """A ``RationalQuadraticSpline`` with the windows [lo_j, hi_j] (sorted, disjoint, inside the domain) replaced
    by the quintic Hermite of its jets at the window ends; the same evaluation interface (``jets``, ``unit_jets``,
    ``speed``, ``__call__``), ``breaks`` and ``ctrl`` those of the spline it blends (``base``)."""

    def __init__(self, base: RationalQuadraticSpline, lo: np.ndarray, hi: np.ndarray):
        self.base = base
        self.breaks = base.breaks
        self.ctrl = base.ctrl
        self.lo = np.ascontiguousarray(lo, dtype=float)
        self.hi = np.ascontiguousarray(hi, dtype=float)
        h = self.hi - self.lo
        start, end = base.jets(self.lo, 2), base.jets(self.hi, 2)
        self.coef = quintic_hermite_coefficients(start[0], start[1], start[2], end[0], end[1], end[2], h)

    @property
    def dim(self) -> int:
        return self.base.dim

    def _inside(self, u: np.ndarray):
        """Rows of flat u inside a window, their window and local t in [0, 1]."""
        j = np.searchsorted(self.lo, u, side="right") - 1
        rows = np.flatnonzero((j >= 0) & (u < self.hi[np.maximum(j, 0)]))
        j = j[rows]
        h = self.hi[j] - self.lo[j]
        return rows, j, (u[rows] - self.lo[j]) / h, h

    def _blend_jets(self, u: np.ndarray, max_order: int):
        rows, j, t, h = self._inside(u)
        return rows, _window_jets(self.coef, j, t, h, max_order)

    def __call__(self, u, order: int = 0) -> np.ndarray:
        """C(u) or its derivative of ``order`` (0, 1, 2), shape u.shape + (dim,)."""
        return derivative_of_order(self, u, order)

    def jets(self, u, max_order: int = 2) -> list[np.ndarray]:
        """[C(u), C'(u), ...] up to ``max_order`` (<= 2), each u.shape + (dim,)."""
        u = np.asarray(u, dtype=float)
        flat = u.reshape(-1)
        out = self.base.jets(flat, max_order)
        rows, blend = self._blend_jets(flat, min(max_order, 2))
        for v, b in zip(out, blend):
            v[rows] = b
        return [v.reshape(u.shape + (self.dim,)) for v in out]

    def unit_jets(self, u, max_order: int = 2) -> tuple[list[np.ndarray], float]:
        """``RationalQuadraticSpline.unit_jets`` of the blended curve (flat u): the normalized jets and the least
        |C| (of the spline at every u and of the blend inside the windows)."""
        u = np.ascontiguousarray(np.asarray(u, dtype=float).reshape(-1))
        out, least = self.base.unit_jets(u, max_order)
        rows, blend = self._blend_jets(u, min(max_order, 2))
        if rows.size:
            unit, norm = unit_jets_of(blend)
            for v, b in zip(out, unit):
                v[rows] = b
            least = min(least, float(np.min(norm)))
        return out, least

    def speed(self, u) -> np.ndarray:
        """|C'(u)| (u.shape): the spline's, and inside the windows the blend's (``_window_speed_kernel``)."""
        u = np.asarray(u, dtype=float)
        flat = np.ascontiguousarray(u.reshape(-1))
        out = self.base.speed(flat)
        j = np.searchsorted(self.lo, flat, side="right") - 1
        _window_speed_kernel(self.lo, self.hi, self.coef, j, flat, out)
        return out.reshape(u.shape)


def break_centres(path) -> np.ndarray:
    """The C1 biarc's curvature breaks inside its domain: every inner key and every arc junction of the
    orientation and the position curve (sorted, a junction the two curves share counted once)."""
    c = np.concatenate((path.orientation.breaks[1:-1], path.position.breaks[1:-1]))
    c = np.sort(c)
    if c.size:
        keep = np.concatenate(([True], np.diff(c) > _SAME_BREAK * (path.u_end - path.u_start)))
        c = c[keep]
    return c


def blend_budgets(knots, centres, tolerance_mm, tolerance_deg, share):
    """(tip mm, rotation rad) each centre's blend may depart from the biarc: ``share`` of its key's tolerance at
    a key, of the larger of the two keys' tolerances at a junction inside a key interval."""
    i = np.clip(np.searchsorted(knots, centres, side="right") - 1, 0, knots.size - 2)
    at_key = knots[i] == centres
    tip = np.where(at_key, tolerance_mm[i], np.maximum(tolerance_mm[i], tolerance_mm[i + 1]))
    axis = np.where(at_key, tolerance_deg[i], np.maximum(tolerance_deg[i], tolerance_deg[i + 1]))
    return share * tip, share * np.radians(axis)


def _second_derivative_jump(spline, centres):
    """|C''(c+) - C''(c-)| of a spline at parameters c (the left side one ulp before c)."""
    right = spline(centres, 2)
    left = spline(np.nextafter(centres, -np.inf), 2)
    return np.linalg.norm(right - left, axis=-1)


def first_half_widths(path, centres, tip_budget, rot_budget):
    """Half-widths d of the windows from the second-derivative jumps (``_HERMITE_KINK_DEVIATION``) and the
    neighbouring breaks; 0 where the budget is 0."""
    edges = np.concatenate(([path.u_start], centres, [path.u_end]))
    gap = np.minimum(np.diff(edges)[:-1], np.diff(edges)[1:])
    d = _NEIGHBOUR_SHARE * gap
    dp = _second_derivative_jump(path.position, centres)
    norm = np.linalg.norm(path.orientation(centres), axis=-1)
    dq = _second_derivative_jump(path.orientation, centres) / norm
    with np.errstate(divide="ignore", invalid="ignore"):
        # rotation angle ~ 2 |delta q| for a unit quaternion
        d = np.minimum(d, np.sqrt(tip_budget / (_HERMITE_KINK_DEVIATION * dp)))
        d = np.minimum(d, np.sqrt(rot_budget / (2.0 * _HERMITE_KINK_DEVIATION * dq)))
    d = np.where((tip_budget > 0) & (rot_budget > 0), d, 0.0)
    return np.nan_to_num(d, nan=0.0)


def window_deviation(path, c1_path, lo, hi):
    """Largest (tip mm, rotation rad) of ``path`` from ``c1_path`` at ``_VERIFY_SAMPLES`` Chebyshev points inside
    each window [lo, hi] (each (m,)), and whether the blend's position speed stays above ``_MIN_SPEED_SHARE`` of the
    C1 biarc's least at those points (m,) bool."""
    t = 0.5 * (1.0 - np.cos(np.pi * np.arange(1, _VERIFY_SAMPLES + 1) / (_VERIFY_SAMPLES + 1)))  # denser at the ends
    u = (lo[:, None] + t[None, :] * (hi - lo)[:, None]).reshape(-1)
    a, b = path(u), c1_path(u)
    tip = np.linalg.norm(a.tip_mm - b.tip_mm, axis=-1).reshape(lo.size, -1).max(axis=1)
    dot = np.clip(np.abs(np.sum(a.quat * b.quat, axis=-1)), 0.0, 1.0)
    rot = (2.0 * np.arccos(dot)).reshape(lo.size, -1).max(axis=1)
    speed = path.position.speed(u).reshape(lo.size, -1).min(axis=1)
    c1_speed = c1_path.position.speed(u).reshape(lo.size, -1).min(axis=1)
    return tip, rot, speed >= _MIN_SPEED_SHARE * c1_speed


def blend_path(c1_path, tolerance_mm, tolerance_deg, share):
    """The C2 blend of the C1 ``BiarcPath`` within ``share`` of the key tolerances (module docstring), a new
    ``BiarcPath``; the C1 path itself where no break has a budget."""
    if tolerance_mm is None or tolerance_deg is None:
        return c1_path
    knots = c1_path.knots
    tolerance_mm = np.asarray(tolerance_mm, dtype=float)
    tolerance_deg = np.asarray(tolerance_deg, dtype=float)
    if tolerance_mm.shape != knots.shape or tolerance_deg.shape != knots.shape:
        raise MotionError(f"biarc: {knots.size} key poses but {tolerance_mm.size} / {tolerance_deg.size} "
                          "tolerances")
    centres = break_centres(c1_path)
    if not centres.size:
        return c1_path
    tip_budget, rot_budget = blend_budgets(knots, centres, tolerance_mm, tolerance_deg, share)
    d = first_half_widths(c1_path, centres, tip_budget, rot_budget)
    for _ in range(_VERIFY_ROUNDS + 1):
        live = np.flatnonzero(d > 0)
        if not live.size:
            return c1_path
        path = c1_path.with_blends(centres[live] - d[live], centres[live] + d[live], centres[live])
        tip, rot, speed_kept = window_deviation(path, c1_path, centres[live] - d[live], centres[live] + d[live])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.maximum(tip / tip_budget[live], rot / rot_budget[live])
        over = ~(ratio <= 1.0) | ~speed_kept         # nan (a failed evaluation) counts as over
        if not np.any(over):
            return path
        # deviation ~ d^2: shrink to the budget with a margin (by half where only the speed fell)
        factor = np.clip(0.9 / np.sqrt(np.where(np.isfinite(ratio), ratio, np.inf)), _SHRINK_FLOOR, 0.95)
        factor = np.where(ratio <= 1.0, 0.5, factor)
        d[live[over]] *= factor[over]
    d[live[over]] = 0.0
    live = np.flatnonzero(d > 0)
    if not live.size:
        return c1_path
    return c1_path.with_blends(centres[live] - d[live], centres[live] + d[live], centres[live])
