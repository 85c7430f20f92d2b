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

Compiled form (``cncmotion.jit``; the kernels of Eq. (1) are ``eq1_kernels.py``).  ``inverse`` is two
sequential compiled loops over the samples:

* ``_rotary_kernel``, one for every kinematics (each reduces to Eq. (1) with its own u, v, e): per sample the
  tool axis q e q* (``geometry.quat.qrotate1``), Eq. (1)'s terms (``_eq1_setup``) and its solutions
  (``_eq1_solution``), the label swap test against the previous non-pole sample where r is small, and the
  running sums of wrapped steps that unwrap the branches from the seed.  Where the first non-pole sample
  decides the branch (exactly one branch is continuous with the seed: the usual case, a batch seeded by the
  sample before it) only that branch is unwrapped and written at once, and a sample's other solution is
  computed only where the swap test needs it; otherwise both branches are kept and ``_choose_branch`` picks
  one after the pass (limits over the whole batch, then distance).  Pole-zone samples, if any, are filled
  after that (``_fill_pole_zone``: the outer angle interpolated between the samples around the zone exactly
  as ``np.interp`` does, the inner angle the best for it by ``_best_inner``); the axis error where asked.
* the linear joints and the copy of the rotary ones (``inverse_tcp``), one small kernel per machine family
  (``trt``: the tip carried back through both tables; ``head``: the pivot point above the tip), called by
  ``Kinematics._tcp_into``.

``near_pole`` is the pole-zone test of ``_rotary_kernel`` alone (``_near_pole_kernel``), for a caller that
computes a path's joints in batches: it keeps each zone inside one batch (``timelaw.measure.joints_chunked``),
since the outer angle there is interpolated between the samples around the zone.

Kernels take C-contiguous float64 rows (``_rows``) and the constants of Eq. (1) as one vector
(``Kinematics._eq1``).  The formulas are term for term those of the whole-array numpy code they replaced (kept
in ``tests/test_jit_kinematics.py`` as the oracle): same branch, unwrapping, pole zone and errors, values equal
to rounding (measured on the impeller and the shipped machines: 2e-15 rad, 1.3e-13 mm).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from ..errors import KinematicsError
from ..geometry.quat import qfrom_axis_angle, qrotate
from .eq1_kernels import (_ERR_ALL, _ERR_NONE, _ERR_POLE, _NO_TIP, _POSE_ERROR, _REACH_ERROR, CONTINUITY_RAD, TWO_PI,
                          _near_pole_kernel, _rotary_kernel, _solutions_kernel, _tool_axis_jacobian_kernel)

__all__ = ["CONTINUITY_RAD", "TWO_PI", "InverseInfo", "JointSpec", "Kinematics", "rotation_quat", "vector_angle",
           "wrap_angle"]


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


def _rows(a: np.ndarray, shape) -> np.ndarray:
    """``a`` (..., k) broadcast to ``shape + (k,)`` (``shape`` None: as it is) as C-contiguous, writeable float64
    rows (m, k): what the kernels take (one compiled specialization), copied only where it is not already."""
    if shape is not None and a.shape[:-1] != shape:
        a = np.broadcast_to(a, shape + a.shape[-1:])
    a = np.ascontiguousarray(a, dtype=np.float64)
    if not a.flags.writeable:
        a = a.copy()
    return a.reshape(-1, a.shape[-1])


def _unreachable(axis, sample: int) -> KinematicsError:
    """The error for a tool axis (3,) that Eq. (1) cannot reach (printed normalized)."""
    t = axis / np.linalg.norm(axis)
    return KinematicsError(f"sample {sample}: tool axis ({t[0]:.6g}, {t[1]:.6g}, {t[2]:.6g}) cannot be reached by "
                           f"the rotary axes of this machine")


class Kinematics(abc.ABC):
    """Five-axis kinematics: three linear joints x y z and two rotary joints (outer, inner of Eq. 1).

    Subclasses set, in ``__init__``, the joint indices ``outer_joint`` and ``inner_joint``, the unit vectors
    ``axis_outer`` (u), ``axis_inner`` (v) and ``tool_zero`` (e) of Eq. (1), ``tool_direction`` (tool frame),
    ``pole_rad``, and implement the two vectorized maps below (``orientation``, ``tip_from_joints``) and
    ``_tcp_into`` (the compiled linear joints of a tip, behind ``inverse_tcp`` and ``linear_from_tip``).  Angles
    of the maps are in rad.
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
        w = np.cross(self.axis_outer, self.axis_inner)
        w_unit = w / float(np.linalg.norm(w))
        frame = np.stack((self.axis_outer, w_unit, np.cross(self.axis_outer, w_unit)))
        ve = float(self.axis_inner @ self.tool_zero)
        # inner angle of an intersection point c (rotation of e into c about v): sin = c . (v x e),
        # cos = c . (e - v (v . e)); with c = alpha u + beta v +- r (u x v) these are linear in alpha and r
        v_x_e = np.cross(self.axis_inner, self.tool_zero)
        e_perp = self.tool_zero - ve * self.axis_inner
        inner_coeffs = (float(self.axis_outer @ v_x_e), float(w @ v_x_e),
                        float(self.axis_outer @ e_perp), float(w @ e_perp))
        lim_lo = spec.pos_min[[self.outer_joint, self.inner_joint]]
        lim_hi = spec.pos_max[[self.outer_joint, self.inner_joint]]
        # what the compiled kernels read: rotary_index / linear_index as int64, the columns of the outer and
        # inner angles among the rotary joints, and every constant of Eq. (1) in one vector (layout _G_*)
        self._ri = np.asarray(self.rotary_index, dtype=np.int64)
        self._li = np.asarray(self.linear_index, dtype=np.int64)
        self._po = int(np.flatnonzero(self.rotary_index == self.outer_joint)[0])
        self._pi = int(np.flatnonzero(self.rotary_index == self.inner_joint)[0])
        self._eq1 = np.concatenate((frame.reshape(-1), self.axis_outer, self.axis_inner, self.tool_zero,
                                    self.tool_direction, [k, ve], inner_coeffs,
                                    [np.sin(self.pole_rad)], lim_lo - 1e-12, lim_hi + 1e-12))

    # -- maps each kinematics implements ------------------------------------------------------------
    @abc.abstractmethod
    def orientation(self, theta_outer: np.ndarray, theta_inner: np.ndarray) -> np.ndarray:
        """Unit quaternion (..., 4) of the tool frame relative to the workpiece at the given angles."""

    @abc.abstractmethod
    def tip_from_joints(self, linear: np.ndarray, theta_outer: np.ndarray, theta_inner: np.ndarray) -> np.ndarray:
        """Tool tip (..., 3) in the workpiece frame from linear joints (..., 3) in x y z order."""

    @abc.abstractmethod
    def _tcp_into(self, tip: np.ndarray, rotary: np.ndarray, joints: np.ndarray) -> None:
        """Fill ``joints`` (m, nj) from tool tips (m, 3) and rotary angles (m, 2) in rotary joint order, all
        C-contiguous float64: the rotary joints copied, the linear joints placing the tool tip (a compiled
        kernel of the machine family; ``inverse_tcp`` and ``linear_from_tip`` validate and broadcast)."""

    def linear_from_tip(self, tip, theta_outer, theta_inner) -> np.ndarray:
        """Linear joints (..., 3) in x y z order that put the tool tip at ``tip`` (workpiece frame)."""
        theta_outer = np.asarray(theta_outer, dtype=float)
        theta_inner = np.asarray(theta_inner, dtype=float)
        rotary = np.empty(np.broadcast_shapes(theta_outer.shape, theta_inner.shape) + (2,))
        rotary[..., self._po] = theta_outer
        rotary[..., self._pi] = theta_inner
        return self.inverse_tcp(tip, rotary)[..., self.linear_index]

    # -- the interface every kinematics type implements (docs/architecture.md) ----------------------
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
        if tip_mm.shape[-1:] != (3,) or rotary.shape[-1:] != (len(self.rotary_index),):
            raise KinematicsError(f"inverse_tcp needs tips (..., 3) and rotary angles (..., {len(self.rotary_index)}); "
                                  f"got {tip_mm.shape} and {rotary.shape}")
        shape = np.broadcast_shapes(tip_mm.shape[:-1], rotary.shape[:-1])
        joints = np.empty(shape + (self.n_joints,))
        self._tcp_into(_rows(tip_mm, shape), _rows(rotary, shape), joints.reshape(-1, self.n_joints))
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
        end_outer = None
        if end_joints is not None:
            end_joints = np.asarray(end_joints, dtype=float).reshape(-1)
            if end_joints.shape != (self.n_joints,):
                raise KinematicsError(f"end_joints must hold {self.n_joints} joint values; got shape {end_joints.shape}")
            end_outer = end_joints[self.outer_joint]
        tip_mm = _rows(tip_mm, None)
        rotary, info = self._rotary(_rows(quat, None), tip_mm, seed[self.outer_joint], seed[self.inner_joint],
                                    end_outer, _ERR_ALL if return_info else _ERR_NONE)
        joints = np.empty((tip_mm.shape[0], self.n_joints))
        self._tcp_into(tip_mm, rotary, joints)
        if single:
            joints = joints[0]
        return (joints, info) if return_info else joints

    # -- the orientation solver ------------------------------------------------------------------------
    def axis_solutions(self, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both solutions of Eq. (1) for unit tool axes (n, 3): (n, 2 solutions, 2 = outer, inner) wrapped
        angles, and sin of the angle between the tool axis and the outer axis (n,) (0 at the pole).

        Raises ``KinematicsError`` naming the first sample whose tool axis this machine cannot reach.
        """
        axis = _rows(np.atleast_2d(np.asarray(axis, dtype=float)), None)
        out = np.empty((axis.shape[0], 2, 2))
        sin_pole = np.empty(axis.shape[0])
        bad = _solutions_kernel(axis, self._eq1, out, sin_pole)
        if bad >= 0:
            raise _unreachable(axis[bad], bad)
        return out, sin_pole

    def rotary_from_axis(self, axis: np.ndarray, seed_outer: float, seed_inner: float, end_outer: float | None = None,
                         want_error: bool = True):
        """Outer and inner angles (n,), (n,) and an ``InverseInfo`` for tool axes (n, 3), by the branch rules of
        ``inverse``.  Without ``want_error`` the info's ``axis_error_rad`` is NaN outside the pole zone."""
        axis = _rows(np.atleast_2d(np.asarray(axis, dtype=float)), None)
        rotary, info = self._rotary(axis, _NO_TIP, seed_outer, seed_inner, end_outer,
                                    _ERR_ALL if want_error else _ERR_POLE)
        return rotary[:, self._po].copy(), rotary[:, self._pi].copy(), info

    def _rotary(self, source, tip, seed_outer, seed_inner, end_outer, err_mode):
        """Rotary joints (n, 2) in rotary joint order and the ``InverseInfo`` (None for ``_ERR_NONE``) from
        quaternions (n, 4) (with tips (n, 3) checked as poses) or tool axes (n, 3) (tips ``_NO_TIP``), by
        ``_rotary_kernel``; every array C-contiguous float64."""
        n = source.shape[0]
        rotary = np.empty((n, 2))
        near_pole = np.zeros(n, dtype=bool)
        branch = np.full(n, -1, dtype=np.int8)
        err = np.full(n if err_mode != _ERR_NONE else 0, np.nan)
        has_end = end_outer is not None
        status, i = _rotary_kernel(source, tip, self._eq1, float(seed_outer), float(seed_inner),
                                   float(end_outer) if has_end else 0.0, has_end, err_mode,
                                   rotary, self._po, self._pi, near_pole, branch, err)
        if status == _POSE_ERROR:
            raise KinematicsError(f"sample {i}: tip {tip[i].tolist()} / orientation {source[i].tolist()} is not a "
                                  f"pose (zero or non-finite values)")
        if status == _REACH_ERROR:
            axis = source[i] if source.shape[1] == 3 else self.tool_axis(source[i])
            raise _unreachable(axis / np.linalg.norm(axis), i)
        if err_mode == _ERR_NONE:
            return rotary, None
        return rotary, InverseInfo(near_pole=near_pole, axis_error_rad=err, branch=branch)

    # -- rates -----------------------------------------------------------------------------------------
    def tool_axis_jacobian(self, theta_outer, theta_inner):
        """The tool axis of Eq. (1), t = R(u, theta_outer) R(v, theta_inner) e, and its partial derivatives in
        closed form: (q_o = R(u, theta_outer) as a quaternion, w = R(v, theta_inner) e, t, dt/dtheta_outer =
        u x t, dt/dtheta_inner = R_o (v x w)), each (..., 4) or (..., 3)."""
        th_o, th_i = np.broadcast_arrays(np.asarray(theta_outer, dtype=float), np.asarray(theta_inner, dtype=float))
        shape = th_o.shape
        out = np.empty((th_o.size, 16))
        _tool_axis_jacobian_kernel(np.ascontiguousarray(th_o).reshape(-1), np.ascontiguousarray(th_i).reshape(-1),
                                   self.axis_outer, self.axis_inner, self.tool_zero, out)
        cols = [out[:, a:b].reshape(shape + (b - a,)) for a, b in ((0, 4), (4, 7), (7, 10), (10, 13), (13, 16))]
        return tuple(cols)

    def joint_velocity(self, joints, tip_rate, axis_rate) -> np.ndarray:
        """Joint rates (n, nj) that move the tool tip at ``tip_rate`` (n, 3) and its axis at ``axis_rate`` (n, 3).

        Rates are per unit of whatever the caller differentiates by (per second for velocities, per unit of
        the path parameter for d/du).  ``axis_rate`` is the derivative of the unit tool axis; its component
        along the axis is ignored.  The system is the one the paths' joint jets solve (``kinematics.rates``):
        J r = axis_rate in the least-squares sense with J = [u x t, R(u, theta_outer) (v x R(v, theta_inner) e)];
        the outer rate grows as 1/sin(angle to the pole) near it, which is what a path through the pole zone
        would demand of C without the zone.
        """
        from .rates import joint_velocity
        return joint_velocity(self, self._joints_array(joints), tip_rate, axis_rate)

    # -- helpers -------------------------------------------------------------------------------------
    def near_pole(self, quat) -> np.ndarray:
        """(n,) bool: the orientations (n, 4) (or unit tool axes (n, 3)) that ``inverse`` treats as in the pole
        zone (its ``InverseInfo.near_pole``, by the same test), so that a caller splitting a path into batches
        can keep a zone in one batch: its outer angle is interpolated between the samples around it."""
        source = _rows(np.atleast_2d(np.asarray(quat, dtype=float)), None)
        out = np.zeros(source.shape[0], dtype=bool)
        _near_pole_kernel(source, self._eq1, out)
        return out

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

