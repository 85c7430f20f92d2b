"""Swept surface of a finite cylinder under a discrete one-parameter motion (dissertation ch. 4, Eqs. 2.38-2.43).

The cylinder frame: axis along +z, bottom face centre at the origin, the cylinder is r^2 >= x^2 + y^2,
0 <= z <= height.  The pose point of the key poses (tool tip, or Table 4.1's pivot) sits on the axis at
z = ``ref`` (``Cylinder.ref``: 0 = bottom face, height / 2 = midpoint).

At every position Q of a ``DiscreteMotion`` with screw line Q + tau D (``motion.py``):

Cylindrical face (Eqs. 2.38-2.42, 4.8-4.12).  Each half of the cylinder is the rational quadratic family
of tangent planes M(s) = (1-s)^2 M_0 + 2 s (1-s) M_1 + s^2 M_2 with M_0 = (1, 0, 0, -r),
M_1 = (0, +-1, 0, 0), M_2 = (-1, 0, 0, -r) (Eq. 2.39 with the axis along z instead of x).  The ruling at s
is the intersection of the de Casteljau planes M_0^1(s) = (1-s) M_0 + s M_1 and M_1^1(s) = (1-s) M_1 + s M_2;
moved by [H(Q)] (``planes.plane_matrix``) it meets the ruling of the moving tangent plane, whose second
plane is the polar matrix [K] = plane_matrix(Q, D) applied to M(s) (the derivative of the plane family
along the line; the dissertation's [H_1*] = [H(Q)] - [K] with S = Q - D, the same intersection).  So the
characteristic point is the wedge product (Eq. 2.42)

    P(s) = [H] M_0^1(s)  ^  [H] M_1^1(s)  ^  [K] M(s),

a quartic in s.  On the finite cylinder it is two branches, each an arc of rulings from its point at
z = 0 to its point at z = height (``face_characteristic``: end points by the quartic "P(s) at a given
height", samples along the arc at uniform heights and uniform angles), which keeps every sample on the
finite cylinder (the dissertation's distance check) and samples the branches evenly.  Where the motion does not tilt the axis (translation across
it, rotation about a parallel axis: the three-axis case) the wedge product vanishes on the two rulings that
form the whole characteristic curve; ``stationary_rulings`` gives them.

Top and bottom faces: the face plane F and [K] F meet in the face's ruling line; it is part of the swept
surface where it crosses the disc (distance from the centre <= r), sampled along that chord.

Circular edges (Eq. 2.43): a point of an edge is a grazing point when (N_0 . V)(N_1 . V) <= 0, N_0 the
face normal, N_1 the cylinder normal, V the point's velocity along the screw line (``planes.line_velocity``).
Both factors are first-order trigonometric in the edge angle, so the arcs' ends are found in closed form
(``grazing_arcs``: at most two arcs, the dissertation's "four arcs" of which alternate ones graze) and each
arc is sampled between its exact ends.
"""

from __future__ import annotations

import numpy as np

from ..errors import MotionError
from ..geometry.dualquat import dq_from_pose, dq_mul
from .model import Cylinder, Feature, PoseFrames, SweptSurface  # the data model; Cylinder and PoseFrames re-exported
from .motion import DiscreteMotion
from .planes import line_velocity, plane_matrix, transform_planes, wedge_point
from .polyroots import unit_interval_roots



def local_velocity(frames: PoseFrames, q: np.ndarray, d: np.ndarray, p_local: np.ndarray) -> np.ndarray:
    """Velocity (m, n, 3), in the cylinder frame, of cylinder-frame points p_local (m, n, 3) along the lines q + tau d."""
    omega, _, dt = line_velocity(q, d)
    om_l = np.einsum("mji,mj->mi", frames.rot, omega)
    dt_l = np.einsum("mji,mj->mi", frames.rot, dt)
    return dt_l[:, None, :] + np.cross(om_l[:, None, :], p_local)


def characteristic_coefficients(h: np.ndarray, k: np.ndarray, radius: float, lower: bool) -> np.ndarray:
    """Coefficients (m, 5, 4), lowest power of s first, of the quartic P(s) of Eq. 2.42 on one half.

    The wedge product is trilinear, so P(s) = sum over i + j + l = n of s^n [H]A_i ^ [H]B_j ^ [K]M_l with
    A(s) = A_0 + s A_1, B(s) = B_0 + s B_1 and M(s) = M_0' + s M_1' + s^2 M_2' (12 wedge products: exact
    coefficients, no fitting).
    """
    m0 = np.array([1.0, 0.0, 0.0, -radius])
    m1 = np.array([0.0, -1.0 if lower else 1.0, 0.0, 0.0])
    m2 = np.array([-1.0, 0.0, 0.0, -radius])
    a = (m0, m1 - m0)
    b = (m1, m2 - m1)
    mt = (m0, 2.0 * (m1 - m0), m0 - 2.0 * m1 + m2)
    ha = [transform_planes(h, x) for x in a]
    hb = [transform_planes(h, x) for x in b]
    km = [transform_planes(k, x) for x in mt]
    coeffs = np.zeros((h.shape[0], 5, 4))
    for i in range(2):
        for j in range(2):
            for l in range(3):
                coeffs[:, i + j + l] += wedge_point(ha[i], hb[j], km[l])
    return coeffs


def _characteristic_candidates(frames: PoseFrames, coeffs: list, cyl: Cylinder, z: np.ndarray,
                               upper: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Characteristic points at local heights z (m, L): candidates (m, L, 8, 3) world and their angles (m, L, 8).

    For each half (coefficients from ``characteristic_coefficients``) the quartic
    e . P(s)[:3] - (e . t + z) P_4(s) = 0 is solved for s in [0, 1]; roots whose point is at infinity,
    off the height or off the radius (extraneous roots) are NaN.  With ``upper`` (m, L) bool only the
    half it names is solved at each entry (the upper half, normals with y >= 0, where True; 4 candidates).
    """
    e = frames.rot[:, :, 2]
    et = np.einsum("mi,mi->m", e, frames.t)
    tol = 1e-6 * max(cyl.height, cyl.radius)
    if upper is None:
        per_entry = [np.broadcast_to(pc[:, None], (pc.shape[0], z.shape[1]) + pc.shape[1:]) for pc in coeffs]
    else:
        per_entry = [np.where(upper[..., None, None], coeffs[0][:, None], coeffs[1][:, None])]
    cand_x, cand_phi = [], []
    for pc in per_entry:  # (m, L, 5, 4)
        g = np.einsum("mi,mlni->mln", e, pc[..., :3]) - (et[:, None, None] + z[:, :, None]) * pc[..., 3]
        s = unit_interval_roots(g)  # (m, L, 4)
        s0 = np.where(np.isfinite(s), s, 0.0)
        p = np.zeros(s.shape + (4,))
        for n in range(pc.shape[2] - 1, -1, -1):  # Horner, (m, L, 4 roots, 4)
            p = p * s0[..., None] + pc[:, :, None, n]
        w4 = p[..., 3]
        size = np.max(np.abs(p), axis=-1)
        ok = np.isfinite(s) & (np.abs(w4) > 1e-9 * np.where(size > 0, size, 1.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            x = p[..., :3] / np.where(ok, w4, 1.0)[..., None]
        loc = np.einsum("mji,mzrj->mzri", frames.rot, x - frames.t[:, None, None, :])
        ok &= np.abs(loc[..., 2] - z[:, :, None]) <= tol
        ok &= np.abs(np.hypot(loc[..., 0], loc[..., 1]) - cyl.radius) <= tol
        phi = np.mod(np.arctan2(loc[..., 1], loc[..., 0]), 2.0 * np.pi)
        cand_x.append(np.where(ok[..., None], x, np.nan))
        cand_phi.append(np.where(ok, phi, np.nan))
    return np.concatenate(cand_x, axis=2), np.concatenate(cand_phi, axis=2)


def ruling_point(frames: PoseFrames, h: np.ndarray, k: np.ndarray, radius: float, phi: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The characteristic point of Eq. 2.42 on the ruling with normal angle phi (m, ...), for every position.

    s = sin(phi'/2) / (sin(phi'/2) + cos(phi'/2)) on the half holding phi (phi' = phi, or 2 pi - phi on the
    lower half).  Returns (world point (m, ..., 3), local height z (m, ...), finite (m, ...)).
    """
    phi = np.mod(np.asarray(phi, dtype=float), 2.0 * np.pi)
    lower = phi > np.pi
    half = np.where(lower, 2.0 * np.pi - phi, phi)
    sn, cs = np.sin(half / 2.0), np.cos(half / 2.0)
    sv = (sn / (sn + cs))[..., None]
    m0 = np.array([1.0, 0.0, 0.0, -radius])
    m2 = np.array([-1.0, 0.0, 0.0, -radius])
    m1 = np.zeros(phi.shape + (4,))
    m1[..., 1] = np.where(lower, -1.0, 1.0)
    a = (1.0 - sv) * m0 + sv * m1
    b = (1.0 - sv) * m1 + sv * m2
    mt = (1.0 - sv) * a + sv * b
    extra = (1,) * (phi.ndim - 1)
    hh = h.reshape(h.shape[:1] + extra + (4, 4))
    kk = k.reshape(k.shape[:1] + extra + (4, 4))
    p = wedge_point(np.einsum("...ij,...j->...i", hh, a), np.einsum("...ij,...j->...i", hh, b),
                    np.einsum("...ij,...j->...i", kk, mt))
    size = np.max(np.abs(p), axis=-1)
    finite = np.abs(p[..., 3]) > 1e-12 * np.where(size > 0, size, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = p[..., :3] / np.where(finite, p[..., 3], 1.0)[..., None]
    t = frames.t.reshape(frames.t.shape[:1] + extra + (3,))
    e = frames.rot[:, :, 2].reshape(frames.t.shape[:1] + extra + (3,))
    z = np.sum(e * (x - t), axis=-1)
    return x, np.where(finite, z, np.nan), finite


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + np.pi, 2.0 * np.pi) - np.pi


def face_characteristic(frames: PoseFrames, h: np.ndarray, k: np.ndarray, cyl: Cylinder, n_z: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Characteristic curve of the cylindrical face (Eq. 2.42): two branches of 2 n_z - 1 points per position.

    In the cutter frame N . V = alpha(phi) + z beta(phi) with alpha, beta first-order trigonometric, so at
    every height there are exactly two characteristic points, on opposite rulings, and the characteristic
    height z(phi) = -alpha / beta is monotone along each branch, which turns by less than pi.  Each branch of
    the finite cylinder is therefore the arc of rulings from its point at z = 0 to its point at z = height:

    1. the four end points are the roots of the quartic "P(s) at local height 0 (height)" on both halves,
       e . P(s)[:3] - (e . t + z) P_4(s) = 0 (``polyroots.unit_interval_roots``: companion matrix);
    2. the end at z = 0 is paired with the end at z = height whose shorter arc has its middle ruling's
       characteristic point inside the cylinder (the other arc's middle lies on neither branch);
    3. along the arc, n_z points at uniform heights (bisection on the monotone z(phi), wedge products only)
       and n_z - 1 points at uniform angles (the wedge of Eq. 2.42 on those rulings) are merged in order, so
       that a branch running nearly along a ruling and one turning nearly horizontally are both sampled
       finely; the second branch is the first turned by pi (same heights).

    Returns (points (m, 2, 2 n_z - 1, 3) world, valid (m, 2, 2 n_z - 1), normal angle phi (same)).
    """
    m = h.shape[0]
    n_z = int(n_z)
    coeffs = [characteristic_coefficients(h, k, cyl.radius, lower) for lower in (False, True)]
    ends = np.broadcast_to(np.array([0.0, cyl.height]), (m, 2))
    _, cphi = _characteristic_candidates(frames, coeffs, cyl, ends)  # (m, 2, 8)
    start = np.nanmin(np.where(np.isfinite(cphi[:, 0]), cphi[:, 0], np.inf), axis=1)
    stop_a = np.nanmin(np.where(np.isfinite(cphi[:, 1]), cphi[:, 1], np.inf), axis=1)
    ok = np.isfinite(start) & np.isfinite(stop_a)
    start = np.where(ok, start, 0.0)
    stop_a = np.where(ok, stop_a, 0.0)
    # the two candidate partners (stop_a and stop_a + pi) by their shorter arcs
    deltas = np.stack((_wrap(stop_a - start), _wrap(stop_a + np.pi - start)), axis=1)  # (m, 2)
    _, z_mid, fin = ruling_point(frames, h, k, cyl.radius, start[:, None] + 0.5 * deltas)
    inside = fin & (z_mid > 0) & (z_mid < cyl.height)
    badness = np.where(inside, 0.0, np.abs(np.nan_to_num(z_mid, nan=np.inf) - 0.5 * cyl.height))
    delta = np.take_along_axis(deltas, np.argmin(badness, axis=1)[:, None], axis=1)[:, 0]
    # arc parameter t in [0, 1]: phi = start + t delta, z increasing in t
    t_angle = np.arange(1, n_z) / n_z
    z_targets = np.linspace(0.0, cyl.height, n_z)
    lo = np.zeros((m, n_z))
    hi = np.ones((m, n_z))
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        _, zm, _ = ruling_point(frames, h, k, cyl.radius, start[:, None] + mid * delta[:, None])
        below = np.nan_to_num(zm, nan=0.0) < z_targets[None, :]
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    t_height = 0.5 * (lo + hi)
    t_all = np.sort(np.concatenate((t_height, np.broadcast_to(t_angle, (m, n_z - 1))), axis=1), axis=1)
    phi0 = start[:, None] + t_all * delta[:, None]
    phis = np.mod(np.stack((phi0, phi0 + np.pi), axis=1), 2.0 * np.pi)  # (m, 2, 2 n_z - 1)
    pts, z, fin = ruling_point(frames, h, k, cyl.radius, phis)
    # the end points are quartic roots, only as exact as a root can be where z(phi) is steep (and the arc
    # cannot be extended past them: the curve may run to infinity just beyond): accept them within 1e-4
    tol = 1e-4 * max(cyl.height, cyl.radius)
    valid = ok[:, None, None] & fin & (z >= -tol) & (z <= cyl.height + tol)
    pts = np.where(valid[..., None], pts, np.nan)
    # the same branch at consecutive positions: labels crossed relative to the previous position flip parity
    mean = np.angle(np.exp(1j * phis).mean(axis=2))
    same = _circ(mean[1:, 0], mean[:-1, 0]) + _circ(mean[1:, 1], mean[:-1, 1])
    cross = _circ(mean[1:, 0], mean[:-1, 1]) + _circ(mean[1:, 1], mean[:-1, 0])
    parity = np.concatenate(([0], np.cumsum(cross < same) % 2)).astype(bool)
    pts = np.where(parity[:, None, None, None], pts[:, ::-1], pts)
    phis = np.where(parity[:, None, None], phis[:, ::-1], phis)
    valid = np.where(parity[:, None, None], valid[:, ::-1], valid)
    return pts, valid, phis


def _circ(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.abs(np.mod(a - b + np.pi, 2.0 * np.pi) - np.pi)
    return np.where(np.isfinite(d), d, np.inf)


def face_planes(cyl: Cylinder) -> dict:
    """Top and bottom face planes in the cylinder frame, outward normals."""
    return {"top": np.array([0.0, 0.0, 1.0, -cyl.height]), "bottom": np.array([0.0, 0.0, -1.0, 0.0])}


def disc_rulings(frames: PoseFrames, k: np.ndarray, cyl: Cylinder, n_chord: int) -> dict:
    """Ruling line of each face plane clipped to its disc, sampled at n_chord points: name -> (points, valid)."""
    out = {}
    tau = np.linspace(-1.0, 1.0, int(n_chord))
    for name, plane in face_planes(cyl).items():
        z_face = cyl.height if name == "top" else 0.0
        moving = transform_planes(k, plane)  # (m, 4) world: the derivative plane [K] F
        loc = frames.plane_to_local(moving[:, None, :])[:, 0, :]
        nx, ny = loc[:, 0], loc[:, 1]
        c = loc[:, 2] * z_face + loc[:, 3]
        g2 = nx * nx + ny * ny
        scale = np.linalg.norm(loc, axis=-1)
        has_line = g2 > (1e-12 * np.where(scale > 0, scale, 1.0)) ** 2
        g2s = np.where(has_line, g2, 1.0)
        dist = np.abs(c) / np.sqrt(g2s)
        crosses = has_line & (dist <= cyl.radius)
        foot = -c[:, None] * np.stack((nx, ny), axis=-1) / g2s[:, None]
        along = np.stack((-ny, nx), axis=-1) / np.sqrt(g2s)[:, None]
        half = np.sqrt(np.clip(cyl.radius ** 2 - dist ** 2, 0.0, None))
        xy = foot[:, None, :] + (half[:, None, None] * tau[None, :, None]) * along[:, None, :]
        p_loc = np.concatenate((xy, np.full(xy.shape[:2] + (1,), z_face)), axis=-1)
        pts = frames.to_world(p_loc)
        valid = np.broadcast_to(crosses[:, None], pts.shape[:2]).copy()
        out[name] = (np.where(valid[..., None], pts, np.nan), valid)
    return out


def grazing_arcs(frames: PoseFrames, q: np.ndarray, d: np.ndarray, radius: float, z_e: float, n0z: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Exact grazing arcs of one circular edge (Eq. 2.43): (start angle, end angle) (m, 2), NaN where none.

    In the cutter frame, on the edge point at angle phi, N1 . V = A1 cos + B1 sin (A1 = V0_x + z_e omega_y,
    B1 = V0_y - z_e omega_x) and N0 . V = n0 (V0_z + r (omega_x sin - omega_y cos)): first-order trigonometric
    functions whose roots are closed-form.  The product changes sign at each of these (at most four)
    angles, so the grazing set (product <= 0) is at most two arcs; with no roots it is the whole edge or
    none.  Arcs run counter-clockwise from start to end (end > start, end - start <= 2 pi).
    """
    omega, _, dt = line_velocity(q, d)
    om = np.einsum("mji,mj->mi", frames.rot, omega)
    v0 = np.einsum("mji,mj->mi", frames.rot, dt)
    a1, b1 = v0[:, 0] + z_e * om[:, 1], v0[:, 1] - z_e * om[:, 0]
    c0, a0, b0 = n0z * v0[:, 2], -n0z * radius * om[:, 1], n0z * radius * om[:, 0]
    scale = np.abs(v0).sum(axis=1) + (radius + abs(z_e)) * np.abs(om).sum(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    r1 = np.hypot(a1, b1)
    r0 = np.hypot(a0, b0)
    th1 = np.arctan2(b1, a1)
    th0 = np.arctan2(b0, a0)
    roots = np.full((q.shape[0], 4), np.nan)
    has1 = r1 > 1e-13 * scale
    roots[:, 0] = np.where(has1, th1 + 0.5 * np.pi, np.nan)
    roots[:, 1] = np.where(has1, th1 - 0.5 * np.pi, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = -c0 / r0
    has0 = (r0 > 1e-13 * scale) & (np.abs(ratio) < 1.0)
    acos = np.arccos(np.clip(ratio, -1.0, 1.0))
    roots[:, 2] = np.where(has0, th0 + acos, np.nan)
    roots[:, 3] = np.where(has0, th0 - acos, np.nan)
    roots = np.sort(np.mod(roots, 2.0 * np.pi), axis=1)  # NaN last
    k = np.sum(np.isfinite(roots), axis=1)

    def product(phi):
        c, sn = np.cos(phi), np.sin(phi)
        return (a1[:, None] * c + b1[:, None] * sn) * (c0[:, None] + a0[:, None] * c + b0[:, None] * sn)

    nxt = np.where(np.arange(4)[None, :] + 1 < k[:, None], np.roll(roots, -1, axis=1), roots[:, :1] + 2 * np.pi)
    mids = 0.5 * (roots + nxt)
    graze_int = np.isfinite(roots) & (product(np.where(np.isfinite(mids), mids, 0.0)) <= 0.0)
    arcs = np.full((q.shape[0], 2, 2), np.nan)
    for slot in range(2):  # the first two grazing intervals (alternating signs: at most two)
        first = np.argmax(graze_int, axis=1)
        has = graze_int[np.arange(q.shape[0]), first]
        arcs[:, slot, 0] = np.where(has, roots[np.arange(q.shape[0]), first], np.nan)
        arcs[:, slot, 1] = np.where(has, nxt[np.arange(q.shape[0]), first], np.nan)
        graze_int[np.arange(q.shape[0]), first] = False
    none_left = k == 0  # no boundary: the whole edge grazes or none of it
    whole = none_left & (product(np.zeros((q.shape[0], 1)))[:, 0] <= 0.0)
    arcs[whole, 0] = [0.0, 2.0 * np.pi]
    arcs[none_left, 1] = np.nan
    return arcs


def edge_grazing(frames: PoseFrames, q: np.ndarray, d: np.ndarray, cyl: Cylinder, n_edge: int) -> dict:
    """Grazing arcs of the top and bottom circular edges (Eq. 2.43), each sampled at n_edge // 2 points
    between its exact end angles: name -> (points (m, 2 * (n_edge // 2), 3), valid, joins (m - 1, 2))."""
    n = max(2, n_edge // 2)
    t = np.linspace(0.0, 1.0, n)
    out = {}
    for name, z_e, n0z in (("top_edge", cyl.height, 1.0), ("bottom_edge", 0.0, -1.0)):
        arcs = grazing_arcs(frames, q, d, cyl.radius, z_e, n0z)  # (m, 2, 2)
        # the same arc at consecutive positions: labels crossed relative to the previous position flip parity
        mid = np.where(np.isfinite(arcs[..., 0]), 0.5 * (arcs[..., 0] + arcs[..., 1]), np.nan)
        same = _circ(mid[1:, 0], mid[:-1, 0]) + _circ(mid[1:, 1], mid[:-1, 1])
        cross = _circ(mid[1:, 0], mid[:-1, 1]) + _circ(mid[1:, 1], mid[:-1, 0])
        both = np.isfinite(same) & np.isfinite(cross)
        parity = np.concatenate(([0], np.cumsum(both & (cross < same)) % 2)).astype(bool)
        arcs = np.where(parity[:, None, None], arcs[:, ::-1], arcs)
        # an arc continues to the next position when its middle and its length move by less than 0.3 rad
        mid = np.where(np.isfinite(arcs[..., 0]), 0.5 * (arcs[..., 0] + arcs[..., 1]), np.nan)
        length = arcs[..., 1] - arcs[..., 0]
        joins = ((_circ(mid[1:], mid[:-1]) < 0.3) & (np.abs(length[1:] - length[:-1]) < 0.3))
        phi = arcs[..., :1] + t * (arcs[..., 1:] - arcs[..., :1])  # (m, 2, n)
        valid = np.isfinite(phi)
        phi0 = np.where(valid, phi, 0.0)
        p_loc = np.stack((cyl.radius * np.cos(phi0), cyl.radius * np.sin(phi0), np.full(phi0.shape, z_e)), axis=-1)
        m = q.shape[0]
        pts = frames.to_world(p_loc.reshape(m, -1, 3))
        valid = valid.reshape(m, -1)
        out[name] = (np.where(valid[..., None], pts, np.nan), valid, joins)
    return out


def _unit_lines(motion: DiscreteMotion) -> tuple[np.ndarray, np.ndarray]:
    scale = 1.0 / np.linalg.norm(motion.q[:, :4], axis=-1, keepdims=True)
    return motion.q * scale, motion.d * scale


def characteristic_at_heights(motion: DiscreteMotion, cyl: Cylinder, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wedge-product characteristic points (Eq. 2.42) of every position at local heights z (m, L).

    Returns candidates (m, L, 8, 3) world (NaN where none) and their normal angles (m, L, 8); in general
    two per height (on the two stationary rulings at positions where Eq. 2.42 degenerates,
    ``stationary_rulings``).  Used by the envelope check to compare at its own heights.
    """
    q, d = _unit_lines(motion)
    frames = PoseFrames.of(q)
    h, k = plane_matrix(q), plane_matrix(q, d)
    coeffs = [characteristic_coefficients(h, k, cyl.radius, lower) for lower in (False, True)]
    z = np.asarray(z, dtype=float)
    cand, phi = _characteristic_candidates(frames, coeffs, cyl, z)
    degenerate, r_pts, r_valid = stationary_rulings(frames, q, d, cyl, z)
    if np.any(degenerate):  # the two stationary rulings, in the first two candidate slots
        rp = np.moveaxis(np.where(r_valid[..., None], r_pts, np.nan), 1, 2)  # (m, L, 2, 3)
        cand[degenerate] = np.nan
        phi[degenerate] = np.nan
        cand[degenerate, :, :2] = rp[degenerate]
        loc = frames.to_local(rp.reshape(q.shape[0], -1, 3)).reshape(rp.shape)
        phi[degenerate, :, :2] = np.mod(np.arctan2(loc[..., 1], loc[..., 0]), 2 * np.pi)[degenerate]
    return cand, phi


def stationary_rulings(frames: PoseFrames, q: np.ndarray, d: np.ndarray, cyl: Cylinder, z: np.ndarray,
                       tol: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The degenerate case of Eq. 2.42: positions whose characteristic curve is two whole rulings.

    In the cutter frame N . V = alpha(phi) + z beta(phi) with alpha = V0_x cos(phi) + V0_y sin(phi) (V0 the
    velocity of the bottom centre) and beta = omega_y cos(phi) - omega_x sin(phi).  When the motion does not
    tilt the axis (beta = 0: translation across the axis, rotation about a parallel axis; the everyday
    three-axis case) each tangent plane is stationary along the ruling where alpha = 0, the moving plane's
    ruling coincides with the cylinder's, and the wedge product of Eq. 2.42 vanishes there.  The
    characteristic curve is then the two rulings alpha(phi) = 0, phi = atan2(V0_x, -V0_y) and phi + pi.

    z: heights (m, L).  Returns (degenerate (m,) bool, points (m, 2, L, 3) world, valid (m, 2, L)); ``tol``
    bounds H |omega_perp| relative to |V0_perp| + H |omega_perp|.
    """
    omega, _, dt = line_velocity(q, d)
    om = np.einsum("mji,mj->mi", frames.rot, omega)
    v0 = np.einsum("mji,mj->mi", frames.rot, dt)
    tilt = cyl.height * np.hypot(om[:, 0], om[:, 1])
    across = np.hypot(v0[:, 0], v0[:, 1])
    degenerate = tilt <= tol * (across + tilt)
    phi0 = np.arctan2(v0[:, 0], -v0[:, 1])
    z = np.asarray(z, dtype=float)
    phi = phi0[:, None] + np.array([0.0, np.pi])[None, :]
    p = np.stack(np.broadcast_arrays(cyl.radius * np.cos(phi)[..., None], cyl.radius * np.sin(phi)[..., None],
                                     z[:, None, :]), axis=-1)  # (m, 2, L, 3)
    m = q.shape[0]
    world = frames.to_world(p.reshape(m, -1, 3)).reshape(p.shape)
    valid = np.broadcast_to((degenerate & (across > 0))[:, None, None], p.shape[:3])
    return degenerate, world, valid


def sweep_cylinder(motion: DiscreteMotion, cyl: Cylinder, n_z: int = 41, n_chord: int = 25,
                   n_edge: int = 360) -> SweptSurface:
    """Swept surface of ``cyl`` under ``motion``: characteristic curves, face rulings and edge grazing points."""
    if n_z < 2 or n_chord < 2 or n_edge < 8:
        raise MotionError(f"sample counts must be n_z >= 2, n_chord >= 2, n_edge >= 8 (got {n_z}, {n_chord}, {n_edge})")
    q, d = _unit_lines(motion)
    frames = PoseFrames.of(q)
    h = plane_matrix(q)
    k = plane_matrix(q, d)
    surf = SweptSurface(motion=motion, cylinder=cyl)
    pts, valid, _ = face_characteristic(frames, h, k, cyl, n_z)
    n_branch = pts.shape[2]
    degenerate, r_pts, r_valid = stationary_rulings(
        frames, q, d, cyl, np.broadcast_to(np.linspace(0, cyl.height, n_branch), (q.shape[0], n_branch)))
    pts = np.where(degenerate[:, None, None, None], r_pts, pts)
    valid = np.where(degenerate[:, None, None], r_valid, valid)
    m = q.shape[0]
    surf.features["cylinder"] = Feature("cylinder", pts.reshape(m, -1, 3), valid.reshape(m, -1), closed=False,
                                        strips=2)
    for name, (p, v) in disc_rulings(frames, k, cyl, n_chord).items():
        surf.features[name] = Feature(name, p, v, closed=False)
    for name, (p, v, joins) in edge_grazing(frames, q, d, cyl, n_edge).items():
        surf.features[name] = Feature(name, p, v, closed=False, strips=2, joins=joins)
    return surf


def cylinder_keys(tip_mm: np.ndarray, quat: np.ndarray, cyl: Cylinder, tool_axis_local=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Key dual quaternions (n, 8) of the cylinder frame from key poses (pose point, orientation)."""
    keys = dq_from_pose(np.asarray(quat, float), np.asarray(tip_mm, float))
    return dq_mul(keys, cyl.frame_dq(tool_axis_local)[None, :])
