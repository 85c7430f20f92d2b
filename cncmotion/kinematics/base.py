"""The one interface of every machine kinematics, and the two-rotary-axis orientation solver they share.

Frames and conventions (stated once here and in ``machines/README.md``):

* Workpiece frame: the frame the part program's X Y Z are written in under tool-centre-point control (TCP).
  Machine frame: the frame of the linear joints; at zero rotary angles the two coincide.
* The tool tip is the point the program's X Y Z name under TCP.  The tool direction is the unit vector from
  the tool tip towards the spindle (the CAM tool vector I J K); ``tool_direction`` is that vector in the
  tool frame, so ``tool_axis(quat) = quat (tool_direction) quat*``.
* ``forward`` returns the tool pose relative to the workpiece: tip (mm) in the workpiece frame and the unit
  quaternion (x, y, z, w, scalar last) of the tool frame relative to the workpiece frame.
* Every kinematics here has three linear joints (program letters x, y, z) and two rotary joints.  The
  tool axis in the workpiece frame is

      t = R(u, theta_outer) R(v, theta_inner) e                                    (1)

  where ``u`` is the axis next to the workpiece frame in the chain workpiece -> tool (C on a table machine
  whose C table carries the part, C on a head whose C carries the A fork), ``v`` the other axis as seen at
  theta_outer = 0, and ``e`` the tool direction at zero angles.  Given t, Eq. (1) has two solutions
  (Paden-Kahan subproblem 2): (theta_outer, theta_inner) and, for the usual perpendicular axes,
  (theta_outer + pi, -theta_inner).  The pole is t parallel to u: theta_outer is then free.

Inverse kinematics is exact for the tool axis.  The spin of the tool about its own axis is not
controllable on a five-axis machine and is free for a round cutter: ``inverse`` ignores it, so
``forward(inverse(tip, q))`` reproduces the tip and the tool axis of q, not q itself.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from ..errors import KinematicsError
from ..geometry.quat import qfrom_axis_angle, qrotate

TWO_PI = 2.0 * np.pi

# A seed within this joint distance (rad, per rotary joint) of a branch counts as "the previous sample":
# the branch is then continuous with it, and no other branch may be taken at the first sample.
CONTINUITY_RAD = 0.1

# The two solutions of Eq. (1) are continuous functions of the tool axis wherever the discriminant r of
# ``axis_solutions`` is positive, so their labels can only trade places between samples near r = 0 (the pole, or
# the edge of the reachable cone).  Labels are compared between neighbouring samples only where r is below this.
_SWAP_CHECK_R = 0.25

# Tolerance on the reachability discriminant of Eq. (1): values this far below zero are rounding.
_REACH_TOL = 1e-9


@dataclass(frozen=True)
class JointSpec:
    """What a kinematics needs to know about the machine's joints (built by the machine loader).

    names:       joint names in stream order.
    program_axes: program letter of each joint (x y z a b c).
    rotary:      (nj,) bool.
    pos_min, pos_max: (nj,) position limits in internal units (mm, rad); +-inf where unlimited.
    """

    filename: str
    names: tuple[str, ...]
    program_axes: tuple[str, ...]
    rotary: np.ndarray
    pos_min: np.ndarray
    pos_max: np.ndarray


@dataclass(frozen=True)
class InverseInfo:
    """Diagnostics of one ``inverse`` call, one entry per sample.

    near_pole:      the tool axis was within ``pole_rad`` of the outer (C) axis; the outer angle there is
                    interpolated between its neighbours instead of solved, and the inner angle is the best
                    one for it.
    axis_error_rad: angle between the requested tool axis and the tool axis of the returned joints
                    (zero to rounding outside the pole zone, at most about ``pole_rad`` inside).
    branch:         which solution of ``axis_solutions`` (0 or 1) each sample took; -1 in the pole zone.
    """

    near_pole: np.ndarray
    axis_error_rad: np.ndarray
    branch: np.ndarray


def vector_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between vectors (..., 3), accurate near 0 and pi (atan2 of |a x b| and a . b)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Angle difference mapped into [-pi, pi] (the nearest equivalent of x to 0)."""
    x = np.asarray(x, dtype=float)
    return x - TWO_PI * np.rint(x / TWO_PI)


def rotation_quat(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) of rotations by ``angle`` (...) about one fixed unit ``axis`` (3,)."""
    angle = np.asarray(angle, dtype=float)
    return qfrom_axis_angle(np.asarray(axis, float), angle)


def angle_about(axis: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle of the rotation about unit ``axis`` that takes the projection of ``a`` onto b's (subproblem 1).

    ``a`` and ``b`` are (..., 3); the components along the axis are removed first.  Where either
    projection vanishes the angle is 0 (the caller handles that case).
    """
    axis = np.asarray(axis, dtype=float)
    a_p = a - np.sum(a * axis, axis=-1, keepdims=True) * axis
    b_p = b - np.sum(b * axis, axis=-1, keepdims=True) * axis
    sin_part = np.sum(axis * np.cross(a_p, b_p), axis=-1)
    cos_part = np.sum(a_p * b_p, axis=-1)
    return np.arctan2(sin_part, cos_part)


class Kinematics(abc.ABC):
    """Five-axis kinematics: three linear joints x y z and two rotary joints (outer, inner of Eq. 1).

    Subclasses set, in ``__init__``, the joint indices ``outer_joint`` and ``inner_joint``, the unit vectors
    ``axis_outer`` (u), ``axis_inner`` (v) and ``tool_zero`` (e) of Eq. (1), ``tool_direction`` (tool frame),
    ``pole_rad``, and implement the three vectorized maps below.  Angles of the maps are in rad.
    """

    type_name: str = ""

    def __init__(self, spec: JointSpec, outer_joint: int, inner_joint: int, axis_outer, axis_inner, tool_zero,
                 tool_direction, pole_rad: float):
        self.spec = spec
        self.joint_names = spec.names
        self.n_joints = len(spec.names)
        self.rotary = np.asarray(spec.rotary, dtype=bool)
        self.linear_index = np.array([spec.program_axes.index(ax) for ax in "xyz"], dtype=int)
        self.rotary_index = np.flatnonzero(self.rotary)
        self.outer_joint = int(outer_joint)
        self.inner_joint = int(inner_joint)
        self.axis_outer = np.asarray(axis_outer, dtype=float)
        self.axis_inner = np.asarray(axis_inner, dtype=float)
        self.tool_zero = np.asarray(tool_zero, dtype=float)
        self.tool_direction = np.asarray(tool_direction, dtype=float)
        self.pole_rad = float(pole_rad)
        k = float(self.axis_outer @ self.axis_inner)
        if abs(k) > 1.0 - 1e-9:
            raise KinematicsError("the two rotary axes are parallel: the tool axis cannot be oriented")
        self._k = k
        w = np.cross(self.axis_outer, self.axis_inner)
        self._wn = float(np.linalg.norm(w))
        w_unit = w / self._wn
        self._frame = np.stack((self.axis_outer, w_unit, np.cross(self.axis_outer, w_unit)))
        self._ve = float(self.axis_inner @ self.tool_zero)
        # inner angle of an intersection point c (rotation of e into c about v): sin = c . (v x e),
        # cos = c . (e - v (v . e)); with c = alpha u + beta v +- r (u x v) these are linear in alpha and r
        v_x_e = np.cross(self.axis_inner, self.tool_zero)
        e_perp = self.tool_zero - self._ve * self.axis_inner
        self._inner_coeffs = (float(self.axis_outer @ v_x_e), float(w @ v_x_e),
                              float(self.axis_outer @ e_perp), float(w @ e_perp))
        lim_lo = spec.pos_min[[self.outer_joint, self.inner_joint]]
        lim_hi = spec.pos_max[[self.outer_joint, self.inner_joint]]
        self._rot_lo, self._rot_hi = lim_lo, lim_hi

    # -- maps each kinematics implements ------------------------------------------------------------
    @abc.abstractmethod
    def orientation(self, theta_outer: np.ndarray, theta_inner: np.ndarray) -> np.ndarray:
        """Unit quaternion (..., 4) of the tool frame relative to the workpiece at the given angles."""

    @abc.abstractmethod
    def tip_from_joints(self, linear: np.ndarray, theta_outer: np.ndarray, theta_inner: np.ndarray) -> np.ndarray:
        """Tool tip (..., 3) in the workpiece frame from linear joints (..., 3) in x y z order."""

    @abc.abstractmethod
    def linear_from_tip(self, tip: np.ndarray, theta_outer: np.ndarray, theta_inner: np.ndarray) -> np.ndarray:
        """Linear joints (..., 3) in x y z order that put the tool tip at ``tip`` (workpiece frame)."""

    # -- the interface of CONTRACTS.md ---------------------------------------------------------------
    def forward(self, joints) -> tuple[np.ndarray, np.ndarray]:
        """Tool tip (..., 3) mm and tool orientation (..., 4) in the workpiece frame from joints (..., nj)."""
        joints = self._joints_array(joints)
        th_o = joints[..., self.outer_joint]
        th_i = joints[..., self.inner_joint]
        tip = self.tip_from_joints(joints[..., self.linear_index], th_o, th_i)
        return tip, self.orientation(th_o, th_i)

    def tool_axis(self, quat) -> np.ndarray:
        """Unit tool direction (..., 3) in the workpiece frame of orientations quat (..., 4), any scale."""
        return qrotate(np.asarray(quat, dtype=float), self.tool_direction)

    def inverse_tcp(self, tip_mm, rotary) -> np.ndarray:
        """Joints (..., nj) for tool tips (..., 3) at given rotary angles (..., 2) in rad, rotary joint order.

        The rotary joints are copied; the linear joints place the tool tip (TCP linear motion).
        """
        tip_mm = np.asarray(tip_mm, dtype=float)
        rotary = np.asarray(rotary, dtype=float)
        if tip_mm.shape[-1] != 3 or rotary.shape[-1] != len(self.rotary_index):
            raise KinematicsError(f"inverse_tcp needs tips (..., 3) and rotary angles (..., {len(self.rotary_index)}); "
                                  f"got {tip_mm.shape} and {rotary.shape}")
        shape = np.broadcast_shapes(tip_mm.shape[:-1], rotary.shape[:-1])
        joints = np.empty(shape + (self.n_joints,))
        joints[..., self.rotary_index] = np.broadcast_to(rotary, shape + rotary.shape[-1:])
        th_o = joints[..., self.outer_joint]
        th_i = joints[..., self.inner_joint]
        joints[..., self.linear_index] = self.linear_from_tip(np.broadcast_to(tip_mm, shape + (3,)), th_o, th_i)
        return joints

    def inverse(self, tip_mm, quat, seed, *, end_joints=None, return_info: bool = False):
        """Joints (n, nj) for tool tips (n, 3) and orientations (n, 4): exact tool axis, continuous branch.

        ``seed`` (nj,) is the joint vector of the sample before the first (rad for rotary joints).  The
        branch of Eq. (1) is the one continuous with the seed (preferring one that stays within the position
        limits where the seed is not a neighbour of either), then continuous from sample to sample; rotary
        angles are unwrapped from the seed (C may run far past 360 deg).  Within ``pole_rad`` of the pole the
        outer angle is interpolated between the neighbouring samples (never a jump) and the inner angle is the
        best for it.  ``end_joints`` (nj,), if given, are the joints the batch must arrive at (e.g. the programmed
        key at its end): where the last samples lie in the pole zone the outer angle is interpolated to
        ``end_joints``' value (used as given) instead of held.  With ``return_info`` also returns an
        ``InverseInfo``.
        """
        tip_mm = np.asarray(tip_mm, dtype=float)
        quat = np.asarray(quat, dtype=float)
        single = tip_mm.ndim == 1
        tip_mm = np.atleast_2d(tip_mm)
        quat = np.atleast_2d(quat)
        seed = np.asarray(seed, dtype=float).reshape(-1)
        if tip_mm.shape[-1] != 3 or quat.shape[-1] != 4 or tip_mm.shape[0] != quat.shape[0] or tip_mm.ndim != 2:
            raise KinematicsError(f"inverse needs tips (n, 3) and quaternions (n, 4); got {tip_mm.shape}, {quat.shape}")
        if seed.shape != (self.n_joints,):
            raise KinematicsError(f"inverse needs a seed of {self.n_joints} joint values; got shape {seed.shape}")
        norm2 = np.sum(quat * quat, axis=-1)
        bad = np.flatnonzero(~(np.isfinite(norm2) & (norm2 > 1e-300)) | ~np.all(np.isfinite(tip_mm), axis=-1))
        if bad.size:
            i = int(bad[0])
            raise KinematicsError(f"sample {i}: tip {tip_mm[i].tolist()} / orientation {quat[i].tolist()} is not a pose "
                                  f"(zero or non-finite values)")
        axis = self.tool_axis(quat)
        end_outer = None
        if end_joints is not None:
            end_joints = np.asarray(end_joints, dtype=float).reshape(-1)
            if end_joints.shape != (self.n_joints,):
                raise KinematicsError(f"end_joints must hold {self.n_joints} joint values; got shape {end_joints.shape}")
            end_outer = end_joints[self.outer_joint]
        th_o, th_i, info = self.rotary_from_axis(axis, seed[self.outer_joint], seed[self.inner_joint], end_outer,
                                                 want_error=return_info)
        rotary = np.empty((tip_mm.shape[0], len(self.rotary_index)))
        pos = {j: i for i, j in enumerate(self.rotary_index)}
        rotary[:, pos[self.outer_joint]] = th_o
        rotary[:, pos[self.inner_joint]] = th_i
        joints = self.inverse_tcp(tip_mm, rotary)
        if single:
            joints = joints[0]
        return (joints, info) if return_info else joints

    # -- the orientation solver ------------------------------------------------------------------------
    def axis_solutions(self, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both solutions of Eq. (1) for unit tool axes (n, 3): (n, 2 solutions, 2 = outer, inner) wrapped
        angles, and sin of the angle between the tool axis and the outer axis (n,) (0 at the pole).

        Raises ``KinematicsError`` naming the first sample whose tool axis this machine cannot reach.
        """
        out, sin_pole, _ = self._solutions(axis)
        return out, sin_pole

    def _solutions(self, axis: np.ndarray):
        """``axis_solutions`` and the discriminant r (n,) (the two solutions coincide where r = 0)."""
        t = np.asarray(axis, dtype=float)
        t = t / np.linalg.norm(t, axis=-1, keepdims=True)
        # t in the orthonormal frame (u, w', x'), w' = u x v / |u x v|, x' = u x w'; then v = k u - |u x v| x'
        ut, tw, tx = (t @ self._frame.T).T
        k = self._k
        one_k2 = 1.0 - k * k
        alpha = (ut - k * self._ve) / one_k2
        beta = (self._ve - k * ut) / one_k2
        # 1 - alpha^2 - beta^2 - 2 alpha beta k, with 1 = ut^2 + tw^2 + tx^2 so that no 1 - ut^2 cancels near the pole
        sin2 = tw * tw + tx * tx
        r2 = ((ut * ut - alpha * alpha - beta * beta - 2.0 * alpha * beta * k) + sin2) / one_k2
        bad = np.flatnonzero(~(r2 >= -_REACH_TOL))
        if bad.size:
            i = int(bad[0])
            raise KinematicsError(f"sample {i}: tool axis ({t[i, 0]:.6g}, {t[i, 1]:.6g}, {t[i, 2]:.6g}) cannot be "
                                  f"reached by the rotary axes of this machine")
        r = np.sqrt(np.maximum(r2, 0.0))
        # the two intersection points c = alpha u + beta v +- r (u x v) of the cones about u (through t) and
        # about v (through e); every angle below is a dot product of c with fixed vectors or with t
        # outer angle: rotation of c into t about u, from their components (w', x') across u:
        # t -> (tw, tx), c -> |u x v| (+-r, -beta)
        a1, a2, b1, b2 = self._inner_coeffs
        out = np.empty((t.shape[0], 2, 2))
        for s, sign in enumerate((1.0, -1.0)):
            sr = sign * r
            out[:, s, 1] = np.arctan2(alpha * a1 + sr * a2, alpha * b1 + sr * b2)
            out[:, s, 0] = np.arctan2(beta * tw + sr * tx, sr * tw - beta * tx)
        return out, np.sqrt(sin2), r

    def best_inner(self, axis: np.ndarray, theta_outer: np.ndarray) -> np.ndarray:
        """Inner angle (n,) bringing the tool axis closest to ``axis`` (n, 3) for given outer angles (n,)."""
        back = qrotate(rotation_quat(self.axis_outer, -theta_outer), axis)
        return angle_about(self.axis_inner, self.tool_zero, back)

    def rotary_from_axis(self, axis: np.ndarray, seed_outer: float, seed_inner: float, end_outer: float | None = None,
                         want_error: bool = True):
        """Outer and inner angles (n,), (n,) and an ``InverseInfo`` for tool axes (n, 3), by the branch rules of
        ``inverse``.  Without ``want_error`` the info's ``axis_error_rad`` is NaN outside the pole zone."""
        axis = np.asarray(axis, dtype=float)
        axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
        n = axis.shape[0]
        if n == 0:
            empty = np.zeros(0)
            return empty, empty.copy(), InverseInfo(near_pole=np.zeros(0, bool), axis_error_rad=empty.copy(),
                                                    branch=np.zeros(0, np.int8))
        cand, sin_pole, r = self._solutions(axis)
        near_pole = sin_pole < np.sin(self.pole_rad)
        valid = np.flatnonzero(~near_pole)
        seed = np.array([seed_outer, seed_inner])
        branch = np.full(n, -1, dtype=np.int8)
        # anchors of the interpolation over pole samples: the seed stands before sample 0
        idx, outer, inner = [np.array([-1])], [np.array([seed_outer])], [np.array([seed_inner])]
        if valid.size:
            c = cand[valid]                                            # (m, 2, 2)
            # continuous labels: swap the two solutions wherever that is closer to the previous sample
            rv = r[valid]
            check = np.flatnonzero(np.minimum(rv[1:], rv[:-1]) < _SWAP_CHECK_R)
            swap = np.zeros(c.shape[0] - 1, dtype=bool)
            if check.size:
                d = wrap_angle(c[check + 1, :, None, :] - c[check, None, :, :])    # (., new, old, angle)
                cost = np.sum(d * d, axis=-1)
                swap[check] = cost[:, 0, 1] + cost[:, 1, 0] < cost[:, 0, 0] + cost[:, 1, 1]
            parity = np.concatenate(([0], np.cumsum(swap) % 2)).astype(int)
            if swap.any():
                rows = np.arange(c.shape[0])
                curves = np.stack((c[rows, parity], c[rows, 1 - parity]), axis=1)   # (m, branch, angle)
            else:
                curves = c
            # unwrap each branch, anchored at the seed
            first = seed + wrap_angle(curves[0] - seed)                # (branch, angle)
            steps = wrap_angle(np.diff(curves, axis=0))
            unwrapped = first[None] + np.concatenate((np.zeros((1, 2, 2)), np.cumsum(steps, axis=0)), axis=0)
            b = self._choose_branch(unwrapped, seed)
            chosen = unwrapped[:, b]
            branch[valid] = np.where(parity == 0, b, 1 - b)
            idx.append(valid)
            outer.append(chosen[:, 0])
            inner.append(chosen[:, 1])
        if end_outer is not None and near_pole[-1]:
            idx.append(np.array([n - 1]))
            outer.append(np.array([float(end_outer)]))
            inner.append(inner[-1][-1:])
        idx, outer, inner = np.concatenate(idx), np.concatenate(outer), np.concatenate(inner)
        th_o = np.interp(np.arange(n), idx, outer)
        inner_ref = np.interp(np.arange(n), idx, inner)
        th_i = inner_ref.copy()
        if valid.size:
            th_i[valid] = chosen[:, 1]
        if near_pole.any():
            p = np.flatnonzero(near_pole)
            best = self.best_inner(axis[p], th_o[p])
            th_i[p] = inner_ref[p] + wrap_angle(best - inner_ref[p])
        rows = np.arange(n) if want_error else np.flatnonzero(near_pole)
        err = np.full(n, np.nan)
        if rows.size:
            achieved = qrotate(self.orientation(th_o[rows], th_i[rows]), self.tool_direction)
            err[rows] = vector_angle(achieved, axis[rows])
        return th_o, th_i, InverseInfo(near_pole=near_pole, axis_error_rad=err, branch=branch)

    def _choose_branch(self, unwrapped: np.ndarray, seed: np.ndarray) -> int:
        """Branch continuous with the seed; where the seed neighbours neither, one within limits, then nearest."""
        dist = np.max(np.abs(unwrapped[0] - seed[None]), axis=-1)          # (branch,)
        continuous = dist <= CONTINUITY_RAD
        within = np.all((unwrapped >= self._rot_lo - 1e-12) & (unwrapped <= self._rot_hi + 1e-12), axis=(0, 2))
        cost = np.sum((unwrapped[0] - seed[None]) ** 2, axis=-1)
        if continuous.any() and not continuous.all():
            keys = [(not continuous[b], cost[b]) for b in range(2)]
        else:
            # both neighbour the seed (near the pole) or neither does (a fresh start): limits, then distance
            keys = [(not within[b], cost[b]) for b in range(2)]
        return int(min(range(2), key=lambda b: keys[b]))

    # -- rates -----------------------------------------------------------------------------------------
    def tool_axis_jacobian(self, theta_outer, theta_inner):
        """The tool axis of Eq. (1), t = R(u, theta_outer) R(v, theta_inner) e, and its partial derivatives in
        closed form: (q_o = R(u, theta_outer) as a quaternion, w = R(v, theta_inner) e, t, dt/dtheta_outer =
        u x t, dt/dtheta_inner = R_o (v x w)), each (..., 4) or (..., 3)."""
        q_o = rotation_quat(self.axis_outer, theta_outer)
        w = qrotate(rotation_quat(self.axis_inner, theta_inner), self.tool_zero)
        t = qrotate(q_o, w)
        return q_o, w, t, np.cross(self.axis_outer, t), qrotate(q_o, np.cross(self.axis_inner, w))

    def joint_velocity(self, joints, tip_rate, axis_rate) -> np.ndarray:
        """Joint rates (n, nj) that move the tool tip at ``tip_rate`` (n, 3) and its axis at ``axis_rate`` (n, 3).

        Rates are per unit of whatever the caller differentiates by (per second for velocities, per unit of
        the path parameter for d/du).  ``axis_rate`` is the derivative of the unit tool axis; its component
        along the axis is ignored.  The rotary rates solve J r = axis_rate in the least-squares sense, with
        J = [u x t, R(u, theta_outer) (v x R(v, theta_inner) e)]; the outer rate grows as 1/sin(angle to the
        pole) near it, which is what a path through the pole zone would demand of C without the zone.
        """
        joints = np.atleast_2d(self._joints_array(joints))
        tip_rate = np.atleast_2d(np.asarray(tip_rate, dtype=float))
        axis_rate = np.atleast_2d(np.asarray(axis_rate, dtype=float))
        th_o = joints[:, self.outer_joint]
        th_i = joints[:, self.inner_joint]
        _, _, t, col_o, col_i = self.tool_axis_jacobian(th_o, th_i)
        jac = np.stack((col_o, col_i), axis=-1)                                         # (n, 3, 2)
        jtj = np.einsum("nki,nkj->nij", jac, jac)
        jtr = np.einsum("nki,nk->ni", jac, axis_rate)
        det = jtj[:, 0, 0] * jtj[:, 1, 1] - jtj[:, 0, 1] * jtj[:, 1, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            r_o = (jtj[:, 1, 1] * jtr[:, 0] - jtj[:, 0, 1] * jtr[:, 1]) / det
            r_i = (jtj[:, 0, 0] * jtr[:, 1] - jtj[:, 1, 0] * jtr[:, 0]) / det
        out = np.zeros(joints.shape)
        out[:, self.outer_joint] = r_o
        out[:, self.inner_joint] = r_i
        # linear joints: linear_from_tip is affine in the tip; its angle derivatives by central differences
        tip = self.tip_from_joints(joints[:, self.linear_index], th_o, th_i)
        base = self.linear_from_tip(tip, th_o, th_i)
        lin = self.linear_from_tip(tip + tip_rate, th_o, th_i) - base
        h = 1e-6
        for rate, d_o, d_i in ((r_o, h, 0.0), (r_i, 0.0, h)):
            plus = self.linear_from_tip(tip, th_o + d_o, th_i + d_i)
            minus = self.linear_from_tip(tip, th_o - d_o, th_i - d_i)
            lin += (plus - minus) / (2 * h) * np.nan_to_num(rate, posinf=0.0, neginf=0.0)[:, None]
        out[:, self.linear_index] = lin
        out[~np.isfinite(det) | (np.abs(det) < 1e-300)] = np.nan
        return out

    # -- helpers -------------------------------------------------------------------------------------
    def pole_angle(self, quat) -> np.ndarray:
        """Angle (rad, in [0, pi/2]) between the tool axis of orientations (..., 4) and the outer (C) axis line:
        0 is the singular orientation."""
        t = self.tool_axis(quat)
        return np.arctan2(np.linalg.norm(np.cross(t, self.axis_outer), axis=-1), np.abs(t @ self.axis_outer))

    def tool_axis_deviation(self, quat, joints) -> np.ndarray:
        """Angle (rad) between the tool axis of ``quat`` (..., 4) and that of ``forward(joints)`` (..., nj)."""
        _, q_joints = self.forward(joints)
        a = self.tool_axis(quat)
        b = self.tool_axis(q_joints)
        return vector_angle(a, b)

    def _joints_array(self, joints) -> np.ndarray:
        joints = np.asarray(joints, dtype=float)
        if joints.shape[-1:] != (self.n_joints,):
            raise KinematicsError(f"expected joint vectors of {self.n_joints} values "
                                  f"({' '.join(self.joint_names)}); got shape {joints.shape}")
        return joints

