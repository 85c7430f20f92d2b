"""Independent check of a swept surface: dense sampling of the cutter's boundary and the envelope condition.

At every position the cylinder's boundary is sampled densely in its own frame and the points where the
envelope condition N . V = 0 (Eq. 4.1) holds are located, with V the velocity of the subdivided motion
itself (the dual velocity of the limit curve at the position, Appendix A) -- not the planes, wedge
products or polynomial roots of ``cylinder.py``:

* cylindrical face: N . V on a grid of angles x heights (heights other than those of the swept surface),
  sign changes along each circle refined by bisection on N . V;
* top and bottom faces: V_z on circles about the face centre, sign changes refined by bisection (a chord
  closer to the rim than the outermost circle, ``resolution``, is not seen);
* circular edges: Eq. 2.43 tested on n_phi angles of each edge (the swept surface finds the arcs' ends in
  closed form instead).

``envelope_check`` then measures the distance of every check point to the swept surface's samples of the
same feature at the same position (to its polylines for the characteristic curve and the face chords), and
counts positions where one method finds a contribution and the other does not.

The velocity: ``cncmotion.geometry.dualvel`` (Appendix A, by the subdivision-interpolator engineer) when it
provides ``dual_velocity(q, dq)``; otherwise the same quantity from ``planes.line_velocity`` on the limit
tangent of Eq. 4.5 recomputed here from the positions (``velocity_source`` in the report says which).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import fourpoint
from .cylinder import characteristic_at_heights
from .model import Feature, PoseFrames, SweptSurface
from .motion import DiscreteMotion
from .planes import line_velocity


@dataclass
class CheckReport:
    """Distances (mm, workpiece frame) from check points to the swept surface, per feature.

    max_distance / mean_distance: over all check points of the feature; n_points: check points found;
    mismatched_positions: positions where exactly one of the two methods has points of the feature;
    resolution: edges: the chord error of the swept surface's arc polylines, which bounds their distance;
    faces: the rim band the check does not sample.
    """

    max_distance: dict = field(default_factory=dict)
    mean_distance: dict = field(default_factory=dict)
    n_points: dict = field(default_factory=dict)
    mismatched_positions: dict = field(default_factory=dict)
    resolution: dict = field(default_factory=dict)
    velocity_source: str = ""

    def worst(self) -> float:
        vals = [v for v in self.max_distance.values() if np.isfinite(v)]
        return max(vals) if vals else 0.0

    def lines(self) -> list[str]:
        out = [f"envelope check (velocity: {self.velocity_source})"]
        for name in self.max_distance:
            out.append(f"  {name:12s} points {self.n_points[name]:7d}  max distance {self.max_distance[name]:.3e}"
                       f"  mean {self.mean_distance[name]:.3e}  mismatched positions {self.mismatched_positions[name]}"
                       + (f"  (sampling {self.resolution[name]:.3e})" if name in self.resolution else ""))
        return out


def motion_velocity(q: np.ndarray, rounds: int, w: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(omega, t, dt, source) at each position of the subdivided motion q (m, 8), per unit key-index parameter."""
    dq = fourpoint.limit_tangent(q, rounds, w)
    try:
        from ..geometry import dualvel  # noqa: F401  (Appendix A module, another engineer's)

        fn = getattr(dualvel, "dual_velocity", None)
    except ImportError:
        fn = None
    if fn is not None:
        omega, lin = fn(q, dq)  # angular velocity, velocity of the point at the origin (Eq. A.7 at p = 0)
        _, t, _ = line_velocity(q, dq)
        dt = np.asarray(lin) + np.cross(omega, t)
        return np.asarray(omega), t, dt, "geometry.dualvel.dual_velocity (Appendix A)"
    omega, t, dt = line_velocity(q, dq)
    return omega, t, dt, "planes.line_velocity on the Eq. 4.5 limit tangent (geometry.dualvel not available)"


def _local_field(frames: PoseFrames, omega, dt):
    om_l = np.einsum("mji,mj->mi", frames.rot, omega)
    dt_l = np.einsum("mji,mj->mi", frames.rot, dt)
    return om_l, dt_l


def _bisect(f, lo, hi, iters=48):
    flo = f(lo)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        left = np.sign(fm) == np.sign(flo)
        lo = np.where(left, mid, lo)
        flo = np.where(left, fm, flo)
        hi = np.where(left, hi, mid)
    return 0.5 * (lo + hi)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p (m, c, 3) to the nearest segment a-b (m, s, 3); NaN segments ignored."""
    ab = b - a
    ap = p[:, :, None, :] - a[:, None, :, :]
    den = np.sum(ab * ab, axis=-1)[:, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.sum(ap * ab[:, None], axis=-1) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    d = np.linalg.norm(ap - t[..., None] * ab[:, None], axis=-1)
    d = np.where(np.isfinite(d), d, np.inf)
    return np.min(d, axis=-1) if d.shape[-1] else np.full(p.shape[:2], np.inf)


def _polyline_segments(points: np.ndarray, strips: int) -> tuple[np.ndarray, np.ndarray]:
    m, n, _ = points.shape
    per = n // strips
    a, b = [], []
    for k in range(strips):
        seg = points[:, k * per:(k + 1) * per]
        a.append(seg[:, :-1])
        b.append(seg[:, 1:])
    return np.concatenate(a, axis=1), np.concatenate(b, axis=1)


def envelope_check(surface: SweptSurface, n_phi: int = 720, n_z: int = 37, n_lines: int = 40,
                   n_line_samples: int = 720, chunk: int = 256) -> CheckReport:
    """Check ``surface`` against the envelope condition on a dense sampling of the cylinder (module docstring).

    Positions are checked ``chunk`` at a time (bounded memory on long programs).
    """
    motion = surface.motion
    # the tangent of the subdivided (homogeneous) positions themselves: normalizing them first would change
    # the sequence Eq. 4.5 differentiates
    omega, _, dt, source = motion_velocity(motion.q, motion.rounds, motion.w)
    rep = CheckReport(velocity_source=source)
    acc: dict = {}
    for a in range(0, motion.q.shape[0], chunk):
        b = min(a + chunk, motion.q.shape[0])
        sub_motion = DiscreteMotion(q=motion.q[a:b], d=motion.d[a:b], u=motion.u[a:b], rounds=motion.rounds,
                                    w=motion.w, line=motion.line)
        sub = SweptSurface(motion=sub_motion, cylinder=surface.cylinder, features={
            name: Feature(f.name, f.points[a:b], f.valid[a:b], f.closed, f.strips)
            for name, f in surface.features.items()})
        _check_chunk(sub, omega[a:b], dt[a:b], acc, rep, n_phi, n_z, n_lines, n_line_samples)
    for name, (dists, mism) in acc.items():
        dist = np.concatenate(dists) if dists else np.zeros(0)
        rep.max_distance[name] = float(np.max(dist)) if dist.size else 0.0
        rep.mean_distance[name] = float(np.mean(dist)) if dist.size else 0.0
        rep.n_points[name] = int(dist.size)
        rep.mismatched_positions[name] = int(mism)
    return rep


def _check_chunk(surface: SweptSurface, omega, dt, acc: dict, rep: CheckReport, n_phi: int, n_z: int,
                 n_lines: int, n_line_samples: int) -> None:
    motion, cyl = surface.motion, surface.cylinder
    frames = PoseFrames.of(motion.q)
    om_l, dt_l = _local_field(frames, omega, dt)
    m = motion.q.shape[0]
    r, height = cyl.radius, cyl.height

    def _store(_rep, name, dist, check_has, surf_has):
        dists, mism = acc.setdefault(name, ([], 0))
        dists.append(dist)
        acc[name] = (dists, mism + int(np.count_nonzero(check_has != surf_has)))

    def vel(p):  # p (m, ..., 3) local -> local velocity
        shape = (m,) + (1,) * (p.ndim - 2) + (3,)
        return dt_l.reshape(shape) + np.cross(om_l.reshape(shape), p)

    # --- cylindrical face
    zc = (np.arange(n_z) + 0.5) / n_z * height
    phi = np.linspace(0.0, 2.0 * np.pi, n_phi + 1)

    def face_f(ph, z):
        nrm = np.stack((np.cos(ph), np.sin(ph), np.zeros_like(ph)), axis=-1)
        p = r * nrm + np.stack((np.zeros_like(z), np.zeros_like(z), z), axis=-1)
        return np.sum(nrm * vel(p), axis=-1)

    ph_grid = np.broadcast_to(phi[None, None, :], (m, n_z, phi.size))
    z_grid = np.broadcast_to(zc[None, :, None], ph_grid.shape)
    f = face_f(ph_grid, z_grid)
    change = np.signbit(f[..., :-1]) != np.signbit(f[..., 1:])
    mi, zi, pi = np.nonzero(change)
    lo, hi = phi[pi], phi[pi + 1]

    def f_sel(ph):
        nrm = np.stack((np.cos(ph), np.sin(ph), np.zeros_like(ph)), axis=-1)
        p = r * nrm
        p[:, 2] = zc[zi]
        v = dt_l[mi] + np.cross(om_l[mi], p)
        return np.sum(nrm * v, axis=-1)

    root = _bisect(f_sel, lo.copy(), hi.copy())
    p_loc = np.stack((r * np.cos(root), r * np.sin(root), zc[zi]), axis=-1)
    p_w = np.einsum("cij,cj->ci", frames.rot[mi], p_loc) + frames.t[mi]
    # exact: the wedge-product curve solved at the check's own heights, nearest of its points
    z_req = np.full((m, max(1, int(np.max(np.bincount(mi, minlength=m))) if mi.size else 1)), 0.5 * height)
    slot = np.zeros(mi.size, dtype=int)
    order = np.argsort(mi, kind="stable")
    counts = np.bincount(mi, minlength=m)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    slot[order] = np.arange(mi.size) - np.repeat(starts, counts)
    z_req[mi, slot] = zc[zi]
    cand, _ = characteristic_at_heights(motion, cyl, z_req)
    diff = np.linalg.norm(cand[mi, slot] - p_w[:, None, :], axis=-1)
    exact = np.min(np.where(np.isfinite(diff), diff, np.inf), axis=-1)
    _store(rep, "cylinder", exact, counts > 0, surface.features["cylinder"].valid.any(axis=1))
    # sampled: distance to the polylines of the swept surface's samples (bounded by their chord error)
    feat = surface.features["cylinder"]
    a, b = _polyline_segments(feat.points, feat.strips)
    dist = np.empty(mi.size)
    for j in np.unique(mi):
        sel = mi == j
        dist[sel] = _segment_distance(p_w[sel][None], a[j:j + 1], b[j:j + 1])[0]
    _store(rep, "cylinder_mesh", dist, counts > 0, feat.valid.any(axis=1))

    # --- top and bottom faces: V_z = 0 on circles about the face centre (denser towards the rim, where
    # short chords are), sign changes along each circle refined by bisection
    rho = r * (1.0 - ((np.arange(n_lines) + 0.5) / n_lines) ** 2)
    ang = np.linspace(0.0, 2.0 * np.pi, n_line_samples + 1)
    for name, z_face in (("top", height), ("bottom", 0.0)):
        pg = np.stack((rho[:, None] * np.cos(ang), rho[:, None] * np.sin(ang),
                       np.full((rho.size, ang.size), z_face)), axis=-1)
        vz = vel(np.broadcast_to(pg, (m,) + pg.shape))[..., 2]
        change = np.signbit(vz[..., :-1]) != np.signbit(vz[..., 1:])
        mi, li, si = np.nonzero(change)

        def vz_sel(a):
            p = np.stack((rho[li] * np.cos(a), rho[li] * np.sin(a), np.full(a.shape, z_face)), axis=-1)
            return (dt_l[mi] + np.cross(om_l[mi], p))[:, 2]

        root = _bisect(vz_sel, ang[si].copy(), ang[si + 1].copy())
        p_loc = np.stack((rho[li] * np.cos(root), rho[li] * np.sin(root), np.full(root.shape, z_face)), axis=-1)
        p_w = np.einsum("cij,cj->ci", frames.rot[mi], p_loc) + frames.t[mi]
        feat = surface.features[name]
        a, b = feat.points[:, :1], feat.points[:, -1:]
        dist = np.empty(mi.size)
        for j in np.unique(mi):
            sel = mi == j
            dist[sel] = _segment_distance(p_w[sel][None], a[j:j + 1], b[j:j + 1])[0]
        _store(rep, name, dist, np.bincount(mi, minlength=m) > 0, feat.valid.any(axis=1))
        rep.resolution[name] = r - rho[0]

    # --- circular edges: Eq. 2.43 tested on n_phi angles; distance to the swept surface's arc polylines
    for name, z_e, n0z in (("top_edge", height, 1.0), ("bottom_edge", 0.0, -1.0)):
        feat = surface.features[name]
        ph = (np.arange(n_phi) + 0.5) / n_phi * 2 * np.pi
        n1 = np.stack((np.cos(ph), np.sin(ph), np.zeros_like(ph)), axis=-1)
        p_loc = r * n1 + np.array([0.0, 0.0, z_e])
        v = vel(np.broadcast_to(p_loc, (m,) + p_loc.shape))
        graze = (n0z * v[..., 2]) * np.sum(v * n1, axis=-1) <= 0.0
        mi, ei = np.nonzero(graze)
        p_w = np.einsum("cij,cj->ci", frames.rot[mi], p_loc[ei]) + frames.t[mi]
        a, b = _polyline_segments(feat.points, feat.strips)
        dist = np.empty(mi.size)
        for j in np.unique(mi):
            sel = mi == j
            dist[sel] = _segment_distance(p_w[sel][None], a[j:j + 1], b[j:j + 1])[0]
        _store(rep, name, dist, np.bincount(mi, minlength=m) > 0, feat.valid.any(axis=1))
        # bound: chord error of the arc polylines, r (1 - cos(pi / samples per arc))
        per_arc = feat.points.shape[1] // feat.strips
        rep.resolution[name] = r * (1.0 - np.cos(np.pi / max(per_arc - 1, 1)))
