"""Two-parameter motions: the tensor-product 4-point scheme (Eq. 5.2) and the swept surface of a cylinder (ch. 5).

A grid of key poses (n_i x n_j) is turned into dual quaternions (signs made consistent down the first column
and along every row) and refined by Eq. 5.2: one round inserts along i (axis 0) and then along j (axis 1),
open patches by repeated boundary rows and columns (``fourpoint.refine`` doubles the end points); the two
orders give the same net (Fig. 5.1; the two one-dimensional refinements are linear maps on different axes
and commute).  At every position Q of the net the motion has two directions, the limit tangents D_u along i
and D_v along j (Eq. 4.5 in each direction, as the dissertation does for the velocities V_i, V_j), i.e. two
screw lines Q + tau D_u and Q + tau D_v through Q.

Cylindrical face (Xia and Ge).  On a ruling s the point of the u-characteristic curve is the wedge of
[H] M_0^1(s), [H] M_1^1(s), [K_u] M(s) and that of the v-curve uses [K_v] M(s) (``cylinder.py``); the
intersection of the two curves is where these four planes are concurrent:

    det [ [H] M_0^1(s); [H] M_1^1(s); [K_u] M(s); [K_v] M(s) ] = 0,

a polynomial of degree 1 + 1 + 2 + 2 = 6 in s (Xia and Ge reduce it to a quartic by removing a factor
that has no roots on the cylinder).  Its coefficients are exact (the determinant is multilinear in the
rows), its real roots in [0, 1] come from ``polyroots.unit_interval_roots`` (companion matrix, real-root
filtering, Newton polish), each half of the cylinder separately; the points are kept on the finite cylinder.

Top and bottom faces: the point where the face's u- and v-rulings meet, the wedge [H] F ^ [K_u] F ^ [K_v] F,
kept when it lies in the disc.

Circular edges: Eq. 2.44, (N_0 . V_u)(N_1 . V_u) <= 0 and (N_0 . V_v)(N_1 . V_v) <= 0, is necessary but
not sufficient for a two-parameter envelope (it asks for some normal of the edge's normal cone
perpendicular to V_u and some, possibly other, normal perpendicular to V_v).  The points kept here have
one normal n perpendicular to both: n is parallel to V_u x V_v, must be perpendicular to the edge tangent T,
((V_u x V_v) . T = 0, solved on ``n_edge`` angles by sign changes and bisection) and must lie in the cone
((n . N_0)(n . N_1) >= 0); they satisfy Eq. 2.44 (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MotionError
from ..geometry import fourpoint
from ..geometry.dualquat import dq_make_signs_consistent
from .cylinder import cylinder_keys
from .model import FEATURE_CODES, Cylinder, PoseFrames
from .planes import line_velocity, plane_matrix, transform_planes, wedge_point
from .polyroots import unit_interval_roots


# ------------------------------------------------------------------ the tensor-product scheme (Eq. 5.2)
def refine_grid(points: np.ndarray, w: float = fourpoint.W_DEFAULT, order: str = "ij") -> np.ndarray:
    """One round of Eq. 5.2 on a grid (n_i, n_j, ...): along i then j (``order="ij"``) or j then i."""
    if order not in ("ij", "ji"):
        raise MotionError(f"refinement order must be 'ij' or 'ji' (got {order!r})")
    p = np.asarray(points, dtype=float)
    axes = (0, 1) if order == "ij" else (1, 0)
    for ax in axes:
        p = np.moveaxis(fourpoint.refine(np.moveaxis(p, ax, 0), w), 0, ax)
    return p


def subdivide_grid(points: np.ndarray, rounds: int, w: float = fourpoint.W_DEFAULT, order: str = "ij") -> np.ndarray:
    """``rounds`` rounds of ``refine_grid`` (open patch: repeated boundary rows and columns)."""
    w = fourpoint.check_w(w)
    if int(rounds) < 0:
        raise MotionError(f"number of subdivision rounds must be >= 0 (got {rounds})")
    p = np.asarray(points, dtype=float)
    if p.ndim < 2 or p.shape[0] < 2 or p.shape[1] < 2:
        raise MotionError(f"a grid of poses needs at least 2 x 2 entries (got {p.shape[:2]})")
    for _ in range(int(rounds)):
        p = refine_grid(p, w, order)
    return p


def grid_signs_consistent(d: np.ndarray) -> np.ndarray:
    """Flip signs of a grid of dual quaternions (n_i, n_j, 8): down the first column, then along every row.

    Raises MotionError when a column then still has neighbours of opposite sign (the grid turns by more
    than a half turn around a loop, no consistent choice exists).
    """
    d = np.array(d, dtype=float, copy=True)
    d[:, 0] = dq_make_signs_consistent(d[:, 0])
    for i in range(d.shape[0]):
        d[i] = dq_make_signs_consistent(d[i])
    dots = np.sum(d[1:, :, :4] * d[:-1, :, :4], axis=-1)
    if np.any(dots < 0):
        i, j = np.argwhere(dots < 0)[0]
        raise MotionError(f"grid orientations at ({i}, {j}) and ({i + 1}, {j}) differ by more than a half turn "
                          "after making rows consistent; no consistent quaternion signs")
    return d


@dataclass(frozen=True)
class GridMotion:
    """Positions (M_i, M_j, 8) of a subdivided two-parameter motion with the tangents along i (du) and j (dv)."""

    q: np.ndarray
    du: np.ndarray
    dv: np.ndarray
    rounds: int
    w: float

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.q.shape[0]), int(self.q.shape[1])


def subdivide_grid_motion(tip: np.ndarray, quat: np.ndarray, cyl: Cylinder, rounds: int,
                          w: float = fourpoint.W_DEFAULT, line: str = "tangent",
                          tool_axis_local=(0.0, 0.0, 1.0)) -> GridMotion:
    """Key poses (n_i, n_j, 3) + (n_i, n_j, 4) -> the subdivided grid of cylinder-frame dual quaternions."""
    if line != "tangent":
        raise MotionError("two-parameter motions use the tangent screw lines (Eq. 4.5 along i and j); "
                          f"--line {line} is for one-parameter motions")
    tip = np.asarray(tip, dtype=float)
    quat = np.asarray(quat, dtype=float)
    ni, nj = tip.shape[:2]
    keys = cylinder_keys(tip.reshape(-1, 3), quat.reshape(-1, 4), cyl, tool_axis_local).reshape(ni, nj, 8)
    w = fourpoint.check_w(w)
    q = subdivide_grid(grid_signs_consistent(keys), rounds, w)
    du = fourpoint.limit_tangent(q, int(rounds), w)
    dv = np.swapaxes(fourpoint.limit_tangent(np.swapaxes(q, 0, 1), int(rounds), w), 0, 1)
    return GridMotion(q=q, du=du, dv=dv, rounds=int(rounds), w=w)


# ------------------------------------------------------------------ the swept surface
@dataclass
class GridFeature:
    """Points of one feature at every grid position: points (M_i, M_j, K, 3), valid (M_i, M_j, K).

    The K slots (roots in order) are meshed separately over the (i, j) grid.
    """

    name: str
    points: np.ndarray
    valid: np.ndarray

    @property
    def code(self) -> int:
        return FEATURE_CODES[self.name]


@dataclass
class GridSweptSurface:
    motion: GridMotion
    cylinder: Cylinder
    features: dict = field(default_factory=dict)

    def point_set(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(points (N, 3), feature code (N,), flat position index i * M_j + j (N,)) of all valid points."""
        pts, codes, pos = [], [], []
        mj = self.motion.q.shape[1]
        for f in self.features.values():
            i, j, _ = np.nonzero(f.valid)
            pts.append(f.points[f.valid])
            codes.append(np.full(i.shape, f.code, dtype=np.uint8))
            pos.append((i * mj + j).astype(np.int32))
        return np.concatenate(pts), np.concatenate(codes), np.concatenate(pos)

    def count(self) -> dict:
        return {name: int(np.count_nonzero(f.valid)) for name, f in self.features.items()}


def _det4(a, b, c, d):
    return np.linalg.det(np.stack((a, b, c, d), axis=-2))


def concurrency_coefficients(h, ku, kv, radius: float, lower: bool) -> np.ndarray:
    """Coefficients (m, 7), lowest power first, of det[[H]A(s); [H]B(s); [K_u]M(s); [K_v]M(s)] on one half."""
    m0 = np.array([1.0, 0.0, 0.0, -radius])
    m1 = np.array([0.0, -1.0 if lower else 1.0, 0.0, 0.0])
    m2 = np.array([-1.0, 0.0, 0.0, -radius])
    a = [transform_planes(h, x) for x in (m0, m1 - m0)]
    b = [transform_planes(h, x) for x in (m1, m2 - m1)]
    mt = (m0, 2.0 * (m1 - m0), m0 - 2.0 * m1 + m2)
    cu = [transform_planes(ku, x) for x in mt]
    cv = [transform_planes(kv, x) for x in mt]
    out = np.zeros(h.shape[:-2] + (7,))
    for i in range(2):
        for j in range(2):
            for k in range(3):
                for l in range(3):
                    out[..., i + j + k + l] += _det4(a[i], b[j], cu[k], cv[l])
    return out


def _eval_planes(h, k, radius, lower, s):
    """[H] A(s), [H] B(s), [K] M(s) at s (..., R) for matrices (..., 4, 4)."""
    m0 = np.array([1.0, 0.0, 0.0, -radius])
    m1 = np.array([0.0, -1.0 if lower else 1.0, 0.0, 0.0])
    m2 = np.array([-1.0, 0.0, 0.0, -radius])
    s = s[..., None]
    a = (1 - s) * m0 + s * m1
    b = (1 - s) * m1 + s * m2
    mt = (1 - s) * a + s * b
    hh = h[..., None, :, :]
    return (np.einsum("...ij,...j->...i", hh, a), np.einsum("...ij,...j->...i", hh, b),
            np.einsum("...ij,...j->...i", k[..., None, :, :], mt))


def sweep_cylinder_grid(motion: GridMotion, cyl: Cylinder, n_edge: int = 360) -> GridSweptSurface:
    """Swept surface of ``cyl`` under the two-parameter ``motion`` (module docstring)."""
    mi, mj = motion.shape
    scale = 1.0 / np.linalg.norm(motion.q[..., :4], axis=-1, keepdims=True)
    q = (motion.q * scale).reshape(-1, 8)
    du = (motion.du * scale).reshape(-1, 8)
    dv = (motion.dv * scale).reshape(-1, 8)
    frames = PoseFrames.of(q)
    h, ku, kv = plane_matrix(q), plane_matrix(q, du), plane_matrix(q, dv)
    surf = GridSweptSurface(motion=motion, cylinder=cyl)
    tol = 1e-9 * max(cyl.height, cyl.radius)

    # cylindrical face: roots of the concurrency polynomial on both halves
    pts_all, ok_all = [], []
    for lower in (False, True):
        s = unit_interval_roots(concurrency_coefficients(h, ku, kv, cyl.radius, lower))  # (m, 6)
        a, b, cu = _eval_planes(h, ku, cyl.radius, lower, np.where(np.isfinite(s), s, 0.0))
        p = wedge_point(a, b, cu)
        size = np.max(np.abs(p), axis=-1)
        ok = np.isfinite(s) & (np.abs(p[..., 3]) > 1e-9 * np.where(size > 0, size, 1.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            x = p[..., :3] / np.where(ok, p[..., 3], 1.0)[..., None]
        z = np.einsum("mi,mri->mr", frames.rot[:, :, 2], x - frames.t[:, None, :])
        ok &= (z >= -tol) & (z <= cyl.height + tol)
        # a root at s = 1 of one half and s = 0 of the other are the same ruling: keep it once
        if lower:
            ok &= ~((s < 1e-12) | (s > 1 - 1e-12))
        pts_all.append(np.where(ok[..., None], x, np.nan))
        ok_all.append(ok)
    pts = np.concatenate(pts_all, axis=1)
    ok = np.concatenate(ok_all, axis=1)
    slots = max(1, int(np.max(np.sum(ok, axis=1))))
    order = np.argsort(~ok, axis=1, kind="stable")[:, :slots]
    pts = np.take_along_axis(pts, order[..., None], axis=1)
    ok = np.take_along_axis(ok, order, axis=1)
    surf.features["cylinder"] = GridFeature("cylinder", pts.reshape(mi, mj, slots, 3), ok.reshape(mi, mj, slots))

    # top and bottom faces: the wedge of the face plane and its two derivative planes
    for name, plane in (("top", np.array([0.0, 0.0, 1.0, -cyl.height])), ("bottom", np.array([0.0, 0.0, -1.0, 0.0]))):
        p = wedge_point(transform_planes(h, plane), transform_planes(ku, plane), transform_planes(kv, plane))
        size = np.max(np.abs(p), axis=-1)
        good = np.abs(p[:, 3]) > 1e-9 * np.where(size > 0, size, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = p[:, :3] / np.where(good, p[:, 3], 1.0)[:, None]
        loc = frames.to_local(x[:, None, :])[:, 0]
        good &= np.hypot(loc[:, 0], loc[:, 1]) <= cyl.radius
        surf.features[name] = GridFeature(name, np.where(good[:, None], x, np.nan).reshape(mi, mj, 1, 3),
                                          good.reshape(mi, mj, 1))

    # circular edges: (V_u x V_v) . T = 0 with the normal in the edge's cone
    for name, z_e, n0z in (("top_edge", cyl.height, 1.0), ("bottom_edge", 0.0, -1.0)):
        x, good = edge_envelope_points(frames, q, du, dv, cyl.radius, z_e, n0z, n_edge)
        k = good.shape[1]
        surf.features[name] = GridFeature(name, x.reshape(mi, mj, k, 3), good.reshape(mi, mj, k))
    return surf


def _local_velocities(frames, q, d):
    omega, _, dt = line_velocity(q, d)
    return np.einsum("mji,mj->mi", frames.rot, omega), np.einsum("mji,mj->mi", frames.rot, dt)


def _bisect(fn, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray, f_lo: np.ndarray, iters: int = 50) -> np.ndarray:
    """Roots of fn(rows, phi) in the sign-change brackets [lo, hi] (one per entry) by bisection."""
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        fm = fn(rows, mid)
        left = np.signbit(fm) == np.signbit(f_lo)
        lo, f_lo, hi = np.where(left, mid, lo), np.where(left, fm, f_lo), np.where(left, hi, mid)
    return 0.5 * (lo + hi)


def _slots(rows: np.ndarray, values: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Scatter per-root values (k, 3) of positions ``rows`` (sorted) into (m, K, 3) slots and a (m, K) mask."""
    counts = np.bincount(rows, minlength=m)
    k = max(1, int(counts.max()) if counts.size else 1)
    slot = np.arange(rows.size) - np.repeat(np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
    out = np.full((m, k, 3), np.nan)
    good = np.zeros((m, k), dtype=bool)
    out[rows, slot] = values
    good[rows, slot] = True
    return out, good


def edge_envelope_points(frames, q, du, dv, radius, z_e, n0z, n_edge, iters: int = 50):
    """Edge points where V_u x V_v is a normal of the edge: world points (m, K, 3) in angle order, valid (m, K).

    (V_u x V_v) . T is sampled at n_edge angles; each sign change is refined by bisection (on those
    brackets only) and kept when the normal lies in the edge's cone, (n . N_0)(n . N_1) >= 0.
    """
    om_u, v_u = _local_velocities(frames, q, du)
    om_v, v_v = _local_velocities(frames, q, dv)
    m = q.shape[0]

    def normal_tangent(rows, phi):  # rows (k,), phi (k, ...) -> n = V_u x V_v, N1, T, p in the cutter frame
        c, s = np.cos(phi), np.sin(phi)
        p = np.stack((radius * c, radius * s, np.full(phi.shape, z_e)), axis=-1)
        shape = (rows.size,) + (1,) * (phi.ndim - 1) + (3,)
        vu = v_u[rows].reshape(shape) + np.cross(om_u[rows].reshape(shape), p)
        vv = v_v[rows].reshape(shape) + np.cross(om_v[rows].reshape(shape), p)
        n = np.cross(vu, vv)
        t = np.stack((-s, c, np.zeros_like(c)), axis=-1)
        n1 = np.stack((c, s, np.zeros_like(c)), axis=-1)
        return n, n1, t, p

    phi = np.linspace(0.0, 2 * np.pi, n_edge + 1)
    all_rows = np.arange(m)
    n, _, t, _ = normal_tangent(all_rows, np.broadcast_to(phi, (m, phi.size)))
    f = np.sum(n * t, axis=-1)
    rows, cols = np.nonzero(np.signbit(f[:, :-1]) != np.signbit(f[:, 1:]))

    def fn(rr, ph):
        nm, _, tm, _ = normal_tangent(rr, ph)
        return np.sum(nm * tm, axis=-1)

    root = _bisect(fn, rows, phi[cols], phi[cols + 1], f[rows, cols], iters)
    n, n1, _, p = normal_tangent(rows, root)
    keep = ((n0z * n[:, 2]) * np.sum(n * n1, axis=-1) >= 0.0) & (np.linalg.norm(n, axis=-1) > 0)
    rows, p = rows[keep], p[keep]
    return _slots(rows, np.einsum("kij,kj->ki", frames.rot[rows], p) + frames.t[rows], m)


# ------------------------------------------------------------------ the independent check
@dataclass
class GridCheckReport:
    max_distance: dict = field(default_factory=dict)
    n_points: dict = field(default_factory=dict)
    unmatched: dict = field(default_factory=dict)
    velocity_source: str = ""

    def worst(self) -> float:
        return max(self.max_distance.values()) if self.max_distance else 0.0

    def lines(self) -> list[str]:
        out = [f"envelope check, two-parameter (velocity: {self.velocity_source})"]
        for name in self.max_distance:
            out.append(f"  {name:12s} points {self.n_points[name]:7d}  max distance {self.max_distance[name]:.3e}"
                       f"  swept-surface points without a check point {self.unmatched[name]}")
        return out


def envelope_check_grid(surface: GridSweptSurface, n_phi: int = 1440) -> GridCheckReport:
    """Check a two-parameter swept surface against N . V_u = N . V_v = 0 with the App. A dual velocity.

    Cylindrical face: on each of n_phi sampled rulings N . V_u is linear in the height, so the ruling's
    u-characteristic height is z_u(phi) = -alpha_u / beta_u (and z_v likewise); envelope points are where
    the two coincide (sign changes of alpha_u beta_v - alpha_v beta_u over the rulings, refined by
    bisection) inside the finite cylinder.  Faces: the point of the face plane where V_u . N_0 and V_v . N_0
    both vanish (two lines in the plane).  Edges: at 2 n_phi edge angles, the angle in the edge's cone of
    normals at which n . V_u = 0 and the one at which n . V_v = 0 (each defined where Eq. 2.44 holds);
    envelope points are where the two coincide.  Each check point's distance to the nearest swept-surface point of the same
    feature and position is reported, and swept-surface points no check point comes near (1e-6 of the size);
    on the edges about 1 % are expected at n_phi = 720 (0.4 % at 1440): where V_u or V_v is nearly along the
    edge tangent the cone angles turn by more than the check's jump guard between two samples, and the
    crossing is skipped (their number falls as n_phi grows).
    """
    from ..geometry import dualvel

    motion, cyl = surface.motion, surface.cylinder
    mi, mj = motion.shape
    q = motion.q.reshape(-1, 8)
    frames = PoseFrames.of(q)
    rep = GridCheckReport(velocity_source="geometry.dualvel.dual_velocity (Appendix A)")
    fields = []
    for d in (motion.du, motion.dv):
        omega, v0 = dualvel.dual_velocity(q, d.reshape(-1, 8))
        dt = v0 + np.cross(omega, frames.t)  # velocity of the cutter-frame origin
        fields.append((np.einsum("mji,mj->mi", frames.rot, omega), np.einsum("mji,mj->mi", frames.rot, dt)))
    (om_u, v_u), (om_v, v_v) = fields
    r, height = cyl.radius, cyl.height
    size = max(r, height)

    # N . V = alpha(phi) + z beta(phi), alpha = v_x c + v_y s, beta = om_y c - om_x s (cutter frame)
    def ab(rows, phi):
        c, s = np.cos(phi), np.sin(phi)
        au = v_u[rows, 0] * c + v_u[rows, 1] * s
        bu = om_u[rows, 1] * c - om_u[rows, 0] * s
        av = v_v[rows, 0] * c + v_v[rows, 1] * s
        bv = om_v[rows, 1] * c - om_v[rows, 0] * s
        return au, bu, av, bv

    def g(rows, phi):
        au, bu, av, bv = ab(rows, phi)
        return au * bv - av * bu

    m = q.shape[0]
    phi = np.linspace(0.0, 2 * np.pi, n_phi + 1)
    gg = g(np.arange(m)[:, None], phi[None, :])
    rows, cols = np.nonzero(np.signbit(gg[:, :-1]) != np.signbit(gg[:, 1:]))
    root = _bisect(g, rows, phi[cols], phi[cols + 1], gg[rows, cols])
    au, bu, av, bv = ab(rows, root)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(np.abs(bu) >= np.abs(bv), -au / bu, -av / bv)
    keep = np.isfinite(z) & (z >= 0) & (z <= height)
    rows, root, z = rows[keep], root[keep], z[keep]
    p_loc, check_ok = _slots(rows, np.stack((r * np.cos(root), r * np.sin(root), z), axis=-1), m)
    _compare(rep, "cylinder", frames.to_world(np.where(check_ok[..., None], p_loc, 0.0)), check_ok,
             surface.features["cylinder"], size)

    for name, z_face in (("top", height), ("bottom", 0.0)):
        # V_z(x, y) = v_z + om_x y - om_y x at height z_face: two linear equations in (x, y)
        a11, a12 = -om_u[:, 1], om_u[:, 0]
        a21, a22 = -om_v[:, 1], om_v[:, 0]
        det = a11 * a22 - a12 * a21
        bu_, bv_ = -v_u[:, 2], -v_v[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (bu_ * a22 - a12 * bv_) / det
            y = (a11 * bv_ - bu_ * a21) / det
        ok = np.isfinite(x) & np.isfinite(y) & (np.hypot(x, y) <= r)
        p_loc = np.stack((np.where(ok, x, 0), np.where(ok, y, 0), np.full(x.shape, z_face)), axis=-1)[:, None, :]
        _compare(rep, name, frames.to_world(p_loc), ok[:, None], surface.features[name], size)

    for name, z_e, n0z in (("top_edge", height, 1.0), ("bottom_edge", 0.0, -1.0)):
        # the cone of normals n(a) = cos(a) N1 + sin(a) N0, a in [0, pi/2]: n . V = 0 at
        # a = atan(-(N1 . V) / (N0 . V)), defined where Eq. 2.44 holds; envelope where a_u = a_v
        def cone_angle(rows, ph, om, v):
            c, s = np.cos(ph), np.sin(ph)
            p = np.stack((r * c, r * s, np.full(ph.shape, z_e)), axis=-1)
            shape = rows.shape + (1,) * (ph.ndim - rows.ndim) + (3,)
            vel = v[rows].reshape(shape) + np.cross(om[rows].reshape(shape), p)
            a1 = vel[..., 0] * c + vel[..., 1] * s
            a0 = n0z * vel[..., 2]
            return np.where(a0 * a1 <= 0, np.arctan2(np.abs(a1), np.abs(a0)), np.nan)

        def h(rows, ph):
            return cone_angle(rows, ph, om_u, v_u) - cone_angle(rows, ph, om_v, v_v)

        phe = np.linspace(0.0, 2 * np.pi, 2 * n_phi + 1)
        hh = h(np.arange(m)[:, None], phe[None, :])
        change = (np.signbit(hh[:, :-1]) != np.signbit(hh[:, 1:])) & np.isfinite(hh[:, :-1]) & np.isfinite(hh[:, 1:])
        # a jump of the angles (not a crossing) shows as a large difference on both sides
        change &= (np.abs(hh[:, :-1]) < 0.5) & (np.abs(hh[:, 1:]) < 0.5)
        rows, cols = np.nonzero(change)
        root = _bisect(h, rows, phe[cols], phe[cols + 1], hh[rows, cols])
        p_loc, check_ok = _slots(rows, np.stack((r * np.cos(root), r * np.sin(root), np.full(root.shape, z_e)),
                                                axis=-1), m)
        _compare(rep, name, frames.to_world(np.where(check_ok[..., None], p_loc, 0.0)), check_ok,
                 surface.features[name], size)
    return rep


def _compare(rep: GridCheckReport, name: str, check_pts, check_ok, feat: GridFeature, size: float):
    sp = feat.points.reshape(check_pts.shape[0], -1, 3)
    sv = feat.valid.reshape(check_pts.shape[0], -1)
    d = np.linalg.norm(check_pts[:, :, None, :] - sp[:, None, :, :], axis=-1)
    d = np.where(check_ok[:, :, None] & sv[:, None, :], d, np.inf)
    near = np.min(d, axis=2)[check_ok]
    rep.max_distance[name] = float(np.max(near)) if near.size else 0.0
    rep.n_points[name] = int(np.count_nonzero(check_ok))
    back = np.min(d, axis=1)[sv]
    rep.unmatched[name] = int(np.count_nonzero(back > 1e-6 * size))
