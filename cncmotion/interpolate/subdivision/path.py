"""The subdivision motion: its pose and derivatives (analytic, from the dual velocity), its dual velocity
(Appendix A) and what the time law asks of it (``base.Path``).
"""

from __future__ import annotations

import numpy as np

from ...geometry.quat import make_signs_consistent
from ...kinematics.rates import inverse_by_option, joint_jets_of_pose
from ..base import (MEASURE_ROTARY, MEASURE_XYZ, KeyPoses, Path, PathPoint, flat_parameters, in_increasing_order,
                    jets_per_local_parameter)
from .curve import HermiteCurve, _check_order, _tip_dq
from .eval_kernels import _dual_velocity_kernel, _piece_kernel, _pose_kernel, _tip_speed_kernel
from .refine import _shift_frame


class SubdivisionPath(Path):
    """The limit motion of the 4-point (C1) or 6-point (C2) scheme, evaluated C2 within the certified tolerance.

    ``levels`` (n-1,) refinement rounds of each key interval, ``bound_mm`` / ``bound_deg`` (n-1,) the
    certified distances to the limit motion (module docstring), ``options`` the validated options,
    ``curve`` the component ``HermiteCurve`` (dual quaternions in each interval's frame, or tip and
    quaternion).  ``path(u, order)`` for order 0, 1, 2; ``path.dual_velocity(u)``;
    ``path.homogeneous(u, order)`` the world-frame homogeneous dual-quaternion curve (screw) or
    (R, (1/2) tip R) (separate).
    """

    def __init__(self, keys: KeyPoses, options: dict, spans: list, frames: np.ndarray | None,
                 knots: np.ndarray | None = None):
        self.knots = np.ascontiguousarray(np.arange(keys.n) if knots is None else knots, dtype=float)
        self.options = options
        self.position = options["position"]
        self.ik = options["ik"]
        self.curve = HermiteCurve(spans)
        self.levels = self.curve.levels
        self.bound_mm = self.curve.bounds[:, 0]
        self.bound_deg = self.curve.bounds[:, 1]
        self._screw = self.position == "screw"
        # screw: the frame each span's dual quaternions were refined in (``_shift_frame``); none otherwise
        self._frame_rows = np.ascontiguousarray(frames if self._screw else np.zeros((0, 3)), dtype=float)
        self._key_tip = np.ascontiguousarray(keys.tip_mm, dtype=float)
        self._key_quat = np.ascontiguousarray(make_signs_consistent(np.asarray(keys.quat, dtype=float)))
        self.tcp = bool(keys.tcp)
        self.kinematics = keys.kinematics
        self.key_joints = np.asarray(keys.joints, dtype=float)[np.round(self.knots).astype(np.int64)] \
            if self.kinematics is not None else None

    @property
    def n_points(self) -> int:
        """Number of refined points stored (the sum over key intervals of 2^level + 1)."""
        return int(self.curve.values.shape[0])

    def joints(self, u, kinematics, seed_joints: np.ndarray) -> np.ndarray:
        """Joints at increasing u by the inverse kinematics the ``ik`` option names (``Path.joints``)."""
        tip, quat = self._pose_jets(flat_parameters(u), 0)
        return inverse_by_option(self.ik, kinematics, tip[0], quat[0], seed_joints, "subdivision")

    def refined_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(u (N,), dq (N, 8)) of every refined point, keys included once, world frame, homogeneous.

        The discrete motion of the subdivision itself (exact points of the limit motion), e.g. for a
        swept-surface computation at the positions the scheme generated.
        """
        us, dqs = [], []
        for i, level in enumerate(self.levels.tolist()):
            pts = self.curve.level_points(i)
            last = i == len(self.levels) - 1
            pts = pts if last else pts[:-1]
            us.append(i + np.arange(pts.shape[0]) / float(1 << level))
            if self._screw:
                dqs.append(_shift_frame(pts, self._frame_rows[i]))
            else:
                dqs.append(_tip_dq(pts[None], 0))
        return np.concatenate(us), np.concatenate(dqs, axis=0)

    def homogeneous(self, u, order: int = 0) -> np.ndarray:
        """World-frame homogeneous dual quaternion (..., 8) of the motion at u, or its derivative."""
        _check_order(order, 2)
        _, span, q = self.curve.pieces(u, order)
        if self._screw:
            return _shift_frame(q[order], self._frame_rows[span])
        return _tip_dq(np.stack(q), order)

    @property
    def provides_dual_velocity(self) -> bool:
        return True

    def dual_velocity(self, u) -> tuple[np.ndarray, np.ndarray]:
        """(omega (..., 3) rad/u, v0 (..., 3) mm/u) at u, world frame (Appendix A; ``geometry.dualvel``).

        v0 is the velocity of the body point at the workpiece origin; the tool tip moves at
        v0 + omega x tip (= ``path(u, 1).tip_mm``).  One compiled pass (``_dual_velocity_kernel``).
        """
        u = np.asarray(u, dtype=float)
        flat = flat_parameters(u)
        omega, v0 = np.empty((flat.size, 3)), np.empty((flat.size, 3))
        c = self.curve
        c._check(flat, _dual_velocity_kernel(c.levels, c._offset, c._pairs, self._screw,
                                             self._frame_rows, flat, omega, v0))
        return omega.reshape(u.shape + (3,)), v0.reshape(u.shape + (3,))

    def __call__(self, u, order: int = 0) -> PathPoint:
        _check_order(order, 2)
        u = np.asarray(u, dtype=float)
        tip, quat = self._pose_jets(flat_parameters(u), order)
        return PathPoint(tip_mm=tip[order].reshape(u.shape + (3,)), quat=quat[order].reshape(u.shape + (4,)))

    def _pose_jets(self, u: np.ndarray, max_order: int) -> tuple[np.ndarray, np.ndarray]:
        """Tip (max_order + 1, m, 3) and unit quaternion (max_order + 1, m, 4) and their u-derivatives at flat u,
        world frame, in one compiled pass (``_pose_kernel``); at a graded key (integer u) the order-0 pose is the
        key's exactly."""
        tip, quat = np.empty((max_order + 1, u.size, 3)), np.empty((max_order + 1, u.size, 4))
        c = self.curve
        c._check(u, _pose_kernel(c.levels, c._offset, c._pairs, self._screw, self._frame_rows,
                                 self._key_tip, self._key_quat, u, tip, quat))
        return tip, quat

    def quadrature_breaks(self) -> np.ndarray:
        """Parameters inside the key intervals where the evaluation changes quintic span (the refined points,
        and the points grading put between keys): the motion is C2 there but its third derivative jumps,
        so the feed measure's quadrature is split there (``timelaw.measure.PathMeasure``)."""
        counts = 1 << self.levels.astype(np.int64)
        interval = np.repeat(np.arange(self.levels.size), counts)
        j = np.arange(interval.size) - np.repeat(np.cumsum(counts) - counts, counts)
        u = interval + j / counts[interval]
        keep = (u > self.knots[0]) & (u < self.knots[-1]) & ~np.isin(u, self.knots)
        return u[keep]

    # -- native feed measure and joint jets (the time law's route when the keys carry the kinematics) --------
    @property
    def native_rates(self) -> bool:
        """Analytic feed speed and joint jets instead of central differences through the inverse kinematics;
        only with the machine's kinematics (``base`` module docstring)."""
        return self.kinematics is not None

    def _piece_u(self, piece, w):
        """(piece, u, k) of local w on key intervals ``piece``: u = knot + w k clipped onto the path, k = next
        knot - knot, in one compiled pass (``_piece_kernel``); an interval the path does not have is an
        ``IndexError``."""
        piece = np.ascontiguousarray(np.asarray(piece).reshape(-1), dtype=np.int64)
        w = flat_parameters(w)
        if piece.size != w.size:
            piece, w = (np.ascontiguousarray(a) for a in np.broadcast_arrays(piece, w))
        u, k = np.empty(w.size), np.empty(w.size)
        self._check_piece(piece, _piece_kernel(self.knots, piece, w, u, k))
        return piece, u, k

    def _check_piece(self, piece, bad: int) -> None:
        if bad >= 0:
            raise IndexError(f"key interval {piece[bad]} of a subdivision path with {self.knots.size - 1} intervals")

    def feed_speed(self, piece, w, measure) -> np.ndarray:
        """|d(feed measure)/dw| on key interval ``piece`` at local w in [0, 1] (u = knot + w (next knot - knot)).

        X Y Z measure with TCP: |d tip/du| of the path, analytic (``separate``: the curve's first three
        components, one compiled pass from (piece, w), ``_tip_speed_kernel``).  Otherwise (the linear joints'
        X Y Z length, or the rotary joints in deg): the first joint rates of ``joint_jets``.
        """
        piece = np.ascontiguousarray(np.asarray(piece).reshape(-1), dtype=np.int64)
        w = flat_parameters(w)
        if piece.size != w.size:
            piece, w = (np.ascontiguousarray(a) for a in np.broadcast_arrays(piece, w))
        measure = np.broadcast_to(np.asarray(measure).reshape(-1), w.shape)
        tip = (measure == MEASURE_XYZ) & self.tcp
        if not self._screw and tip.all():
            speed = np.empty(w.size)
            c = self.curve
            if _tip_speed_kernel(c.levels, c._offset, c._pairs, self.knots, piece, w, speed) < 0:
                return speed
            # a bad interval or parameter: the general route below names it
        piece, u, k = self._piece_u(piece, w)
        speed = np.empty(u.shape)
        tip_rows = np.flatnonzero(tip)
        if tip_rows.size:
            tip1 = self._pose_jets(u[tip_rows], 1)[0][1]
            speed[tip_rows] = np.linalg.norm(tip1, axis=-1)
        other = np.flatnonzero(~tip)
        if other.size:
            kin = self.kinematics
            _, d1, _ = self.joint_jets(u[other], self.key_joints[piece[other[0]]], second=False)
            rot = measure[other] == MEASURE_ROTARY
            speed[other] = np.where(rot, np.linalg.norm(d1[:, kin.rotary_index], axis=-1) * np.degrees(1.0),
                                    np.linalg.norm(d1[:, kin.linear_index], axis=-1))
        return speed * k

    def piece_jets(self, piece, w):
        """Joints J and dJ/dw, d2J/dw2 (each (m, nj)) on key intervals ``piece`` at local w (see joint_jets)."""
        piece, u, k = self._piece_u(piece, w)
        return jets_per_local_parameter(self.joint_jets, self.key_joints, piece, u, k)

    def joint_jets(self, u, seed_joints, second: bool = True):
        """Joints (m, nj) at u and their first and second u-derivatives, without differences through IK.

        The joints are ``joints(u)`` (the ``ik`` option's inverse kinematics, u taken in increasing order and
        continuous from ``seed_joints``); their rates are ``kinematics.rates.joint_jets_of_pose`` of the pose and its
        derivatives, which come from one pass of ``_pose_kernel``.  Without ``second`` the second derivatives are
        NaN.
        """
        kin = self.kinematics

        def evaluate(us):
            tip, q = self._pose_jets(us, 2 if second else 1)
            tip2, q2 = (tip[2], q[2]) if second else (np.zeros_like(tip[0]), np.zeros_like(q[0]))
            joints = inverse_by_option(self.ik, kin, tip[0], q[0], seed_joints, "subdivision")
            return (joints,) + joint_jets_of_pose(kin, self.ik, joints, q[0], q[1], q2, tip[0], tip[1], tip2, second)

        return in_increasing_order(flat_parameters(u), evaluate)
