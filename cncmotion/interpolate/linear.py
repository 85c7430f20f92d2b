"""The classic controller's motion, the baseline every other interpolator is compared with.

Each programmed block is interpolated on its own in *program axis space*, as LinuxCNC does:

* G0 / G1: a straight line from the block's start to its end in all program axes at once.
* G2 / G3: a circular (helical) arc in the selected plane (G17 XY, G18 ZX, G19 YZ), counter-clockwise (G3)
  or clockwise (G2) seen from the plane normal's positive side, ``P`` full turns, the axis along the plane
  normal and every rotary axis linear along it.  A start and end radius that differ (rounding in the
  program) are blended linearly, so the end point is met exactly.

Program axis space means joint space without tool-centre-point control (TCP) and "tool tip X Y Z plus the
rotary joint angles" with TCP (the rotary joints move linearly, the linear joints keep the tip on the
programmed line).  ``LinearPath.joints`` evaluates exactly that map; no inverse-kinematics branch is ever
guessed.  Block i is the piece u in [i, i + 1] (knots 0, 1, ..., n_blocks); the path is only C0 at the knots,
except where the key poses' path tolerance (G64) lets a corner between two straight feed blocks be blended:
there a G2 quintic in all program axes replaces the corner's neighbourhood (``linear_blend``), split at the
knot, and the block ends lie on the blend, within the tolerance, instead of on the programmed points.

The tool axis under TCP (``great_circle``): the path tolerance measures the tool axis against the great-circle
arc between the block's end axes, and axis-linear rotary motion (LinuxCNC's, on every block that moves A/B/C)
leaves that arc where a block turns far (1.9 deg on the impeller's 50.8 deg C turns at A = -70 deg).  A G1 block
with a tool-axis tolerance above 0 whose axis-linear axis leaves its great circle by more than
``GREAT_CIRCLE_SHARE`` of that tolerance moves its tool axis along the great circle instead, in step with the tip
on its chord (the rotary joints from the inverse kinematics of the axis at the same fraction, on the branch
nearest the axis-linear joints; the block ends are the programmed points); it is not corner-blended.  A great
circle past the pole, which would swing the outer joint round, stays axis-linear (``_regular_great_circle``).
Every other blend gets the axis tolerance less the axis-linear departure of its two blocks, so that it stays
within the tolerance of the great circle too.  So the product departs from LinuxCNC's joint-linear rotaries
only where the tolerance asks, and never under G61 or tolerance 0 (the exact path keeps LinuxCNC's motion).

The program data comes in ``KeyPoses.program`` (``base.ProgramAxes``, filled by the motion-block stage) and
the joints' map in ``KeyPoses.kinematics``.  Without them ``build_linear`` builds the pose-space polyline:
straight tip lines and slerp of the orientation between the keys (used by tests and by callers that only have
poses).
"""

from __future__ import annotations

import numpy as np

from ..errors import MotionError
from ..units import RAD_PER_DEG
from .base import MEASURE_ROTARY, KeyPoses, Path, PathPoint, ProgramAxes, checked_options
from .great_circle import DEPARTURE_SAMPLES, axis_linear_departure, rotary_on_great_circle, slerp_axis
from .linear_blend import apply_blends, blend_lengths, merged_lengths, no_blends, transition_parameters
from .linear_blend_fit import corner_blends
from .linear_kernels import blend_axes_kernel, blend_powers, feed_norms, line_axes_kernel
from .pose_polyline import FD_STEP, PosePolyline, fd_pose

# plane code -> (first in-plane axis, second in-plane axis, normal axis) as program columns x=0 y=1 z=2
PLANE_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}

# A G1 block under TCP whose axis-linear tool axis leaves the great circle by more than this share of its axis
# tolerance moves its tool axis along the great circle instead (module docstring); the corner blends next to the
# others get the rest of the tolerance.
GREAT_CIRCLE_SHARE = 0.5
GC_STEP_FACTOR = 4.0     # a great-circle block's joint step between samples at most this times the axis-linear one's
GC_LENGTH_NODES = 16     # Gauss-Legendre nodes of a great-circle block's rotary length (deg)

OPTIONS: dict = {}                 # the classic controller has no options (interpolate.Option schema)
ALLOWED_OPTIONS = tuple(OPTIONS)


def validate_options(options: dict | None) -> dict:
    """The linear interpolator takes no options: any key is a ``MotionError``."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise MotionError(f"linear interpolator: unknown option(s) {', '.join(unknown)}; it takes none")
    return options


def program_axes(program_pts, motion, arc_center, plane, arc_turns, joint_columns, rotary) -> ProgramAxes:
    """The ``KeyPoses.program`` that ``build_linear`` reads (``base.ProgramAxes``), as arrays.

    program_pts (n, 6) x y z mm, a b c deg: the run's start and every block end.  motion, arc_center (n-1, 3),
    plane, arc_turns: of the n-1 blocks.  joint_columns (nj,): program column of each joint; rotary (nj,) bool.
    """
    return ProgramAxes.of(program_pts, motion, arc_center, plane, arc_turns, joint_columns, rotary)


def build_linear(keys: KeyPoses, options: dict | None = None) -> Path:
    """The classic controller's path through one run's key poses (see the module docstring)."""
    checked_options(options, "linear", validate_options)
    if keys.n < 2:
        raise MotionError("linear interpolator: a run needs at least two key poses")
    if keys.program is not None:
        return LinearPath(keys)
    return PosePolyline(keys)


class LinearPath(Path):
    """Blocks as straight lines and arcs in program axis space; see the module docstring."""

    def __init__(self, keys: KeyPoses):
        ex = keys.program
        self.keys = keys
        self.tcp = bool(keys.tcp)
        self.points = ex.program_pts
        n = self.points.shape[0]
        self.knots = np.arange(n, dtype=float)
        self.motion = ex.motion
        self.kinematics = keys.kinematics
        self.columns = ex.joint_columns
        self.rotary = ex.rotary
        self.scale = np.where(self.rotary, RAD_PER_DEG, 1.0)
        if self.motion.shape != (n - 1,):
            raise MotionError(f"linear interpolator: {n} key poses need {n - 1} motion codes")
        self._setup_arcs(ex.arc_center, ex.plane, ex.arc_turns)
        delta = np.diff(self.points, axis=0)
        xyz_len = np.linalg.norm(delta[:, :3], axis=1)
        xyz_len = np.where(self.is_arc, self.arc_length_xyz, xyz_len)
        self.xyz_length = xyz_len
        self.rotary_length_deg = np.linalg.norm(delta[:, 3:], axis=1)
        if self.tcp:
            self.rot_columns = self.columns[self.kinematics.rotary_index]
        departure = self._setup_great_circle(keys)
        self.blends = no_blends(n - 1)
        if keys.tolerance_mm is not None and keys.tolerance_deg is not None and self.kinematics is not None:
            # a blend keeps the tool axis within its tolerance of the unblended motion's; where that motion is
            # axis-linear and leaves the great circle by D, the blend gets the tolerance less D, so that its axis
            # stays within the tolerance of the great circle.  A great-circle block is not blended (its rotary
            # joints are not straight in program axes): its corners are passed as before the blends.
            tol_deg = np.asarray(keys.tolerance_deg, dtype=float).copy()
            tol_deg[1:-1] = np.maximum(0.0, tol_deg[1:-1] - np.maximum(departure[:-1], departure[1:]))
            motion = np.where(self.great_circle, -1, self.motion)
            self.blends = corner_blends(self.points, motion, np.asarray(keys.tolerance_mm, dtype=float),
                                        tol_deg, self._tip_and_axis, self.tcp, feed_rate=keys.block_feed_rate)
        self._blended = (self.blends.head > 0) | (self.blends.tail > 0) | (self.blends.whole_blend >= 0)
        # blocks that ``_program_axes_numpy`` evaluates: arcs, great circles and blocks on a merged blend (the
        # compiled passes know the ordinary corner blends only)
        self._curved = self.is_arc | self.great_circle | self._on_merged_blend()
        self._lengths = self._measure_lengths()

    def _on_merged_blend(self) -> np.ndarray:
        """(nb,) bool: the blocks a merged blend (over tiny inner blocks, ``linear_blend_fit``) covers in part or
        whole."""
        bl = self.blends
        if not bl.n or not np.any(bl.share_in):
            return np.zeros(self.motion.shape[0], dtype=bool)
        merged = bl.share_in > 0
        return ((bl.whole_blend >= 0) | ((bl.head_blend >= 0) & merged[np.maximum(bl.head_blend, 0)])
                | ((bl.tail_blend >= 0) & merged[np.maximum(bl.tail_blend, 0)]))

    def _setup_great_circle(self, keys: KeyPoses) -> np.ndarray:
        """Choose the blocks whose tool axis follows the great circle (module docstring, ``great_circle``) and
        return every block's axis-linear departure (deg) that is left (0 where the great circle is taken)."""
        nb = self.motion.shape[0]
        self.great_circle = np.zeros(nb, dtype=bool)
        departure = np.zeros(nb)
        tol = keys.block_tolerance_deg
        if not self.tcp or tol is None or not hasattr(self.kinematics, "axis_solutions"):
            return departure
        tol = np.asarray(tol, dtype=float)
        idx = np.flatnonzero((self.motion == 1) & (tol > 0) & (self.rotary_length_deg > 0))
        if not idx.size:
            return departure
        rot = self.points[:, self.rot_columns] * RAD_PER_DEG
        departure[idx] = np.degrees(axis_linear_departure(self.kinematics, rot[idx], rot[idx + 1]))
        gc = idx[departure[idx] > GREAT_CIRCLE_SHARE * tol[idx]]
        if not gc.size:
            return departure
        self._gc_axes = (self._tool_axis_of(rot[gc]), self._tool_axis_of(rot[gc + 1]))
        self._gc_index = np.full(nb, -1, dtype=np.int64)
        self._gc_index[gc] = np.arange(gc.size)
        self.great_circle[gc] = True
        regular = self._regular_great_circle(gc)
        self.great_circle[gc[~regular]] = False
        departure[gc[regular]] = 0.0
        gl, gw = np.polynomial.legendre.leggauss(GC_LENGTH_NODES)
        use = gc[regular]
        if use.size:
            b = np.repeat(use, gl.size)
            w = np.tile(0.5 * (gl + 1.0), use.size)
            speed = np.linalg.norm(self._great_circle_rotary(b, w, 1), axis=1).reshape(use.size, gl.size)
            self.rotary_length_deg = self.rotary_length_deg.copy()
            self.rotary_length_deg[use] = 0.5 * speed @ gw
        return departure

    def _tool_axis_of(self, rot: np.ndarray) -> np.ndarray:
        """Unit tool axes (m, 3) of rotary joints rot (m, 2) (rad, rotary joint order)."""
        from ..kinematics.rates import outer_inner
        o, i = outer_inner(self.kinematics)
        return self.kinematics.tool_axis(self.kinematics.orientation(rot[:, o], rot[:, i]))

    def _regular_great_circle(self, gc: np.ndarray) -> np.ndarray:
        """(k,) bool per great-circle block: its rotary joints move smoothly (no step between
        ``DEPARTURE_SAMPLES`` points of the block larger than ``GC_STEP_FACTOR`` times the axis-linear one's plus
        a degree: a great circle past the pole would swing the outer joint round).  An irregular one stays
        axis-linear."""
        k = gc.size
        w = np.linspace(0.0, 1.0, DEPARTURE_SAMPLES + 1)
        rot = self._great_circle_rotary(np.repeat(gc, w.size), np.tile(w, k)).reshape(k, w.size, 2)
        step = np.max(np.abs(np.diff(rot, axis=1)), axis=(1, 2))
        linear = np.max(np.abs(self.points[gc + 1][:, self.rot_columns] - self.points[gc][:, self.rot_columns]),
                        axis=1) / DEPARTURE_SAMPLES
        return step <= GC_STEP_FACTOR * linear + 1.0

    def _great_circle_rotary(self, piece: np.ndarray, w: np.ndarray, order: int = 0) -> np.ndarray:
        """Program rotary coordinates (m, 2) deg (columns ``rot_columns``) of great-circle blocks ``piece`` at w,
        or their d/dw, d2/dw2 by central differences of step ``FD_STEP`` (one-sided at the block ends)."""
        if order:
            h = FD_STEP
            c = np.clip(w, h, 1.0 - h)
            f = [self._great_circle_rotary(piece, c + k * h) for k in (-1, 0, 1)]
            d1 = (f[2] - f[0]) / (2 * h)
            d2 = (f[2] - 2 * f[1] + f[0]) / (h * h)
            return d1 + ((w - c))[:, None] * d2 if order == 1 else d2
        g = self._gc_index[piece]
        a0, a1 = self._gc_axes[0][g], self._gc_axes[1][g]
        start, end = self.points[piece][:, self.rot_columns], self.points[piece + 1][:, self.rot_columns]
        near = (start + w[:, None] * (end - start)) * RAD_PER_DEG
        rot = rotary_on_great_circle(self.kinematics, slerp_axis(a0, a1, w), near) / RAD_PER_DEG
        return np.where((w == 0.0)[:, None], start, np.where((w == 1.0)[:, None], end, rot))

    def _tip_and_axis(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool tips (m, 3) and unit tool axes (m, 3) of program axes p (m, 6) (the blends' deviations)."""
        tip, quat = self.kinematics.forward(self._joints_from_program(p))
        return (p[:, :3] if self.tcp else tip), self.kinematics.tool_axis(quat)

    def _measure_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """Per block (X Y Z mm, rotary deg): the programmed line's or arc's, or, where blends cut a line, its
        straight rest plus the blends' parts (``linear_blend.blend_lengths``; a block on a merged blend from end
        to end, its part of it: ``linear_blend.merged_lengths``)."""
        if not self.blends.n:
            return self.xyz_length, self.rotary_length_deg
        bl = self.blends
        keep = 1.0 - bl.head - bl.tail
        xyz, rot = self.xyz_length * keep, self.rotary_length_deg * keep
        if not np.any(bl.share_in):
            xyz_before, rot_before, xyz_after, rot_after = blend_lengths(bl)
            xyz[bl.key - 1] += xyz_before
            rot[bl.key - 1] += rot_before
            xyz[bl.key] += xyz_after
            rot[bl.key] += rot_after
            return xyz, rot
        corner = np.flatnonzero(bl.share_in == 0)
        if corner.size:
            xyz_before, rot_before, xyz_after, rot_after = blend_lengths(bl)
            xyz[bl.key[corner] - 1] += xyz_before[corner]
            rot[bl.key[corner] - 1] += rot_before[corner]
            xyz[bl.key[corner]] += xyz_after[corner]
            rot[bl.key[corner]] += rot_after[corner]
        which = np.flatnonzero(bl.share_in > 0)
        share_in, share_out = bl.share_in[which], bl.share_out[which]
        t_out = share_in + (1.0 - share_in - share_out)
        first, count = bl.key[which], bl.inner[which]
        for lo, hi, block in ((np.zeros(which.size), share_in, first - 1), (t_out, np.ones(which.size), first + count)):
            x, r = merged_lengths(bl, which, lo, hi)
            xyz[block] += x
            rot[block] += r
        for j in range(int(count.max(initial=0))):
            has = count > j
            tau = (t_out - share_in)[has] / count[has]
            lo = share_in[has] + tau * j
            xyz[first[has] + j], rot[first[has] + j] = merged_lengths(bl, which[has], lo, lo + tau)
        return xyz, rot

    # -- geometry in program axis space ----------------------------------------------------------------
    def _setup_arcs(self, center, plane, turns):
        self.is_arc = np.isin(self.motion, (2, 3))
        nb = self.motion.shape[0]
        self.arc_i1 = np.zeros(nb, dtype=int)
        self.arc_i2 = np.ones(nb, dtype=int)
        self.arc_c = np.zeros((nb, 2))
        self.arc_r0 = np.zeros(nb)
        self.arc_dr = np.zeros(nb)
        self.arc_th0 = np.zeros(nb)
        self.arc_sweep = np.zeros(nb)
        self.arc_length_xyz = np.zeros(nb)
        idx = np.flatnonzero(self.is_arc)
        if not idx.size:
            return
        pl = plane[idx]
        bad = ~np.isin(pl, (17, 18, 19))
        if bad.any():
            raise MotionError(f"linear interpolator: arc block {int(idx[bad][0])} has no plane G17/G18/G19")
        axes = np.array([PLANE_AXES[int(p)] for p in pl])
        i1, i2, nrm = axes[:, 0], axes[:, 1], axes[:, 2]
        rows = np.arange(idx.size)
        start, end = self.points[idx], self.points[idx + 1]
        c = center[idx]
        c1, c2 = c[rows, i1], c[rows, i2]
        s1, s2 = start[rows, i1] - c1, start[rows, i2] - c2
        e1, e2 = end[rows, i1] - c1, end[rows, i2] - c2
        r0, r1 = np.hypot(s1, s2), np.hypot(e1, e2)
        if not (np.all(np.isfinite(c1)) and np.all(np.isfinite(c2))):
            raise MotionError(f"linear interpolator: arc block {int(idx[0])} has no centre")
        if np.any(r0 < 1e-9) or np.any(r1 < 1e-9):
            raise MotionError("linear interpolator: an arc starts or ends at its centre (zero radius)")
        th0, th1 = np.arctan2(s2, s1), np.arctan2(e2, e1)
        ccw = self.motion[idx] == 3
        extra_turns = 2.0 * np.pi * np.maximum(turns[idx] - 1, 0)
        d_ccw = np.mod(th1 - th0, 2.0 * np.pi)
        d_ccw = np.where(d_ccw < 1e-12, 2.0 * np.pi, d_ccw) + extra_turns
        d_cw = np.mod(th0 - th1, 2.0 * np.pi)
        d_cw = np.where(d_cw < 1e-12, 2.0 * np.pi, d_cw) + extra_turns
        sweep = np.where(ccw, d_ccw, -d_cw)
        self.arc_i1[idx], self.arc_i2[idx] = i1, i2
        self.arc_c[idx] = np.stack((c1, c2), axis=1)
        self.arc_r0[idx], self.arc_dr[idx] = r0, r1 - r0
        self.arc_th0[idx], self.arc_sweep[idx] = th0, sweep
        # XYZ length of the helix; with a radius blend it is the integral below (Gauss-Legendre, 8 nodes)
        dn = end[rows, nrm] - start[rows, nrm]
        gx, gw = np.polynomial.legendre.leggauss(8)
        w = 0.5 * (gx + 1.0)
        r = r0[:, None] + (r1 - r0)[:, None] * w[None]
        speed = np.sqrt((r1 - r0)[:, None] ** 2 + (r * sweep[:, None]) ** 2 + dn[:, None] ** 2)
        self.arc_length_xyz[idx] = 0.5 * speed @ gw

    def piece_of(self, u) -> tuple[np.ndarray, np.ndarray]:
        """Block index and local parameter w in [0, 1] of parameters u (a knot belongs to the next block)."""
        u = np.asarray(u, dtype=float)
        piece = np.clip(np.floor(u).astype(np.int64), 0, len(self.motion) - 1)
        return piece, u - piece

    def program_axes(self, piece, w, order: int = 0) -> np.ndarray:
        """Program coordinates (m, 6) (x y z mm, a b c deg) or their d^order/du^order on block ``piece``.

        Straight blocks and their corner blends in one compiled pass (``linear_kernels``: the numbers of the
        numpy formulas, ``_program_axes_numpy``), arcs, great-circle blocks and the blocks of merged blends
        through those formulas."""
        if order not in (0, 1, 2):
            raise ValueError("order must be 0, 1 or 2")
        piece = np.asarray(piece, dtype=np.int64).reshape(-1)
        w = np.ascontiguousarray(np.asarray(w, dtype=float).reshape(-1))
        bl = self.blends
        out, rows, which, t = line_axes_kernel(piece, w, order, self.points, bl.head, bl.tail, bl.head_blend,
                                               bl.tail_blend, bl.before, bl.after)
        if rows.size:
            blend_axes_kernel(out, rows, which, t, *blend_powers(t, 5 - order), order, bl.before, bl.after,
                              bl.differenced_control[order])
        curved = np.flatnonzero(self._curved[piece])
        if curved.size:
            out[curved] = self._program_axes_numpy(piece[curved], w[curved], order)
        return out

    def _program_axes_numpy(self, piece, w, order: int = 0) -> np.ndarray:
        """``program_axes`` by numpy formulas (the arcs' and great circles' own, and the lines' and blends' as the
        kernels repeat them)."""
        piece = np.asarray(piece, dtype=np.int64).reshape(-1)
        w = np.asarray(w, dtype=float).reshape(-1)
        start = self.points[piece]
        delta = self.points[piece + 1] - start
        if order == 0:
            out = start + w[:, None] * delta
        elif order == 1:
            out = delta.copy()
        elif order == 2:
            out = np.zeros_like(delta)
        else:
            raise ValueError("order must be 0, 1 or 2")
        arc = np.flatnonzero(self.is_arc[piece])
        if arc.size:
            b = piece[arc]
            wa = w[arc]
            th = self.arc_th0[b] + wa * self.arc_sweep[b]
            d = self.arc_sweep[b]
            r = self.arc_r0[b] + wa * self.arc_dr[b]
            dr = self.arc_dr[b]
            cos, sin = np.cos(th), np.sin(th)
            if order == 0:
                v1 = self.arc_c[b, 0] + r * cos
                v2 = self.arc_c[b, 1] + r * sin
            elif order == 1:
                v1 = dr * cos - r * d * sin
                v2 = dr * sin + r * d * cos
            else:
                v1 = -2.0 * dr * d * sin - r * d * d * cos
                v2 = 2.0 * dr * d * cos - r * d * d * sin
            out[arc, self.arc_i1[b]] = v1
            out[arc, self.arc_i2[b]] = v2
        if order == 0:
            # the programmed points themselves at the block ends, not their rounded reconstructions
            out = np.where((w == 1.0)[:, None], self.points[piece + 1], np.where((w == 0.0)[:, None], start, out))
        gc = np.flatnonzero(self.great_circle[piece])
        if gc.size:
            out[np.ix_(gc, self.rot_columns)] = self._great_circle_rotary(piece[gc], w[gc], order)
        return apply_blends(self.blends, out, piece, w, order)

    # -- program axes -> joints ----------------------------------------------------------------------
    def _joints_from_program(self, p: np.ndarray) -> np.ndarray:
        if self.tcp:
            return self.kinematics.inverse_tcp(p[:, :3], p[:, self.rot_columns] * RAD_PER_DEG)
        return p[:, self.columns] * self.scale

    def piece_joints(self, piece, w) -> np.ndarray:
        return self._joints_from_program(self.program_axes(piece, w))

    def joints(self, u, kinematics=None, seed_joints=None) -> np.ndarray:
        """Joints (m, nj) of the program-axis interpolation at u (no inverse kinematics involved)."""
        piece, w = self.piece_of(u)
        return self.piece_joints(piece, w)

    @property
    def native_rates(self) -> bool:
        """The program-axis map gives the feed speed and the joint jets exactly (``base`` module docstring)."""
        return True

    def joint_jets(self, u, seed_joints=None, second: bool = True):
        """``piece_jets`` at the parameters u (a block is one unit of u, so d/dw = d/du)."""
        j0, j1, j2 = self.piece_jets(*self.piece_of(_flat(u)))
        return j0, j1, (j2 if second else np.full_like(j2, np.nan))

    def piece_jets(self, piece, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joints J and dJ/du, d2J/du2 (each (m, nj)) on block ``piece`` at local w, one-sided at the ends.

        Without TCP the joint map is linear, so the jets are exact; with TCP they are central differences
        of step ``FD_STEP`` inside the block (one-sided within FD_STEP of its ends).
        """
        piece = np.asarray(piece, dtype=np.int64).reshape(-1)
        w = np.asarray(w, dtype=float).reshape(-1)
        if not self.tcp:
            return tuple(self.program_axes(piece, w, k)[:, self.columns] * self.scale for k in range(3))
        h = FD_STEP
        centre = np.clip(w, h, 1.0 - h)
        offset = (w - centre) / h                        # -1 at w = 0, +1 at w = 1, 0 inside
        f = [self.piece_joints(piece, centre + k * h) for k in (-1, 0, 1)]
        d1 = (f[2] - f[0]) / (2 * h)
        d2 = (f[2] - 2 * f[1] + f[0]) / (h * h)
        # Taylor step from the stencil centre to w (|w - centre| <= h): J(w) exact, J' to O(h^2); inside the
        # block the centre is w itself and J(w) the stencil's middle (the joints are row by row)
        j0 = f[1]
        end = np.flatnonzero(centre != w)
        if end.size:
            j0[end] = self.piece_joints(piece[end], w[end])
        d1 = d1 + (offset * h)[:, None] * d2
        return j0, d1, d2

    def feed_speed(self, piece, w, measure) -> np.ndarray:
        """|d(feed measure)/du| on block ``piece`` at w: X Y Z mm per unit u, or rotary deg per unit u."""
        piece = np.asarray(piece, dtype=np.int64).reshape(-1)
        rotary = np.broadcast_to(np.asarray(measure).reshape(-1) == MEASURE_ROTARY, piece.shape)
        return feed_norms(self.program_axes(piece, w, 1), np.ascontiguousarray(rotary))

    def constant_speed_pieces(self, measure) -> tuple[np.ndarray, np.ndarray]:
        """(nb,) mask of the blocks whose feed-measure speed is constant in u (straight lines) and that speed."""
        line = ~self.is_arc & ~self._blended & ~(self.great_circle & (np.asarray(measure) == MEASURE_ROTARY))
        speed = np.where(np.asarray(measure) == MEASURE_ROTARY, self.rotary_length_deg, self.xyz_length)
        return line, np.where(line, speed, 0.0)

    def measure_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """Per block: X Y Z path length (mm) and rotary motion length (deg), exact for lines and arcs (and to
        rounding for the corner blends' parts)."""
        return self._lengths

    def quadrature_breaks(self) -> np.ndarray:
        """Where a corner blend meets its line (``linear_blend``): C2 there, the third derivative jumps."""
        return transition_parameters(self.blends)

    # -- poses ---------------------------------------------------------------------------------------
    def _pose(self, u) -> tuple[np.ndarray, np.ndarray]:
        piece, w = self.piece_of(u)
        p = self.program_axes(piece, w)
        tip, quat = self.kinematics.forward(self._joints_from_program(p))
        if self.tcp:
            tip = p[:, :3]
        return tip, quat

    def __call__(self, u, order: int = 0) -> PathPoint:
        u = np.asarray(u, dtype=float)
        shape = u.shape
        flat = u.reshape(-1)
        if order == 0:
            tip, quat = self._pose(flat)
        else:
            tip, quat = fd_pose(self._pose, flat, order, self.knots)
        return PathPoint(tip.reshape(shape + (3,)), quat.reshape(shape + (4,)))


def _flat(u) -> np.ndarray:
    return np.asarray(u, dtype=float).reshape(-1)
