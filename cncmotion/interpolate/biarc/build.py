"""Building a biarc path from the key poses of one run: knots, weights, tangents, the two splines."""

from __future__ import annotations

import numpy as np

from ...errors import MotionError
from ...geometry.quat import make_signs_consistent, qangle_between, qnormalize
from ..base import KeyPoses, checked_options
from .blend import blend_path
from .options import _segment_weights, validate_options
from .path import BiarcPath
from .spline import biarc_spline
from .tangents import angular_velocity_tangents, joint_tangents, local_tangents

def biarc_knots(points_mm: np.ndarray, quat: np.ndarray, parameterization: str, angle_scale_mm: float) -> np.ndarray:
    """Knots u_i of the keys: chord length in the combined metric, or 2 per key interval (uniform)."""
    n = points_mm.shape[0]
    dp = np.linalg.norm(np.diff(points_mm, axis=0), axis=1)
    theta = qangle_between(quat[:-1], quat[1:])
    combined = np.hypot(dp, angle_scale_mm * theta)
    scale = max(float(np.max(np.abs(points_mm))), angle_scale_mm, 1.0)
    same = np.flatnonzero(combined <= 1e-12 * scale)
    if same.size:
        i = int(same[0])
        raise MotionError(f"biarc keys {i} and {i + 1} are the same pose (a zero-length block); "
                          "such blocks must be dropped before interpolation")
    if parameterization == "uniform":
        return 2.0 * np.arange(n, dtype=float)
    return np.concatenate(([0.0], np.cumsum(combined)))


def build_biarc(keys: KeyPoses, options: dict) -> BiarcPath:
    """Quaternion-biarc path through the key poses of one run (see the module docstring for options)."""
    opts = checked_options(options, "biarc", validate_options)
    n = keys.n
    if n < 2:
        raise MotionError(f"a biarc needs at least 2 key poses (got {n})")
    kinematics = keys.kinematics
    key_joints = np.asarray(keys.joints, dtype=float)
    if keys.tcp or kinematics is None:
        # tool tip in the workpiece frame (without kinematics: the pose-space path of the keys)
        points = np.asarray(keys.tip_mm, dtype=float).reshape(n, 3)
    else:
        # joint program: the linear joints (program X Y Z) follow the position curve
        points = key_joints[:, kinematics.linear_index]
    quat = make_signs_consistent(qnormalize(np.asarray(keys.quat, dtype=float).reshape(n, 4)))
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(quat))):
        raise MotionError("biarc key poses must be finite")
    knots = biarc_knots(points, quat, opts["parameterization"], opts["angle_scale_mm"])
    weights = _segment_weights(opts, n - 1)
    wsum = weights.sum(axis=1)

    omega = opts["angular_velocity_rad_s"]
    if opts["tangent"] == "angular_velocity":
        omega_arr = np.asarray(omega, dtype=float)
        if omega_arr.ndim == 2 and omega_arr.shape != (n, 3):
            raise MotionError(f"biarc option angular_velocity_rad_s must be a number or {n} vectors "
                              f"[wx, wy, wz] (got shape {omega_arr.shape})")
        if omega_arr.ndim not in (0, 2) or not np.all(np.isfinite(omega_arr)):
            raise MotionError("biarc option angular_velocity_rad_s must be a number or one vector per key")
        qt = angular_velocity_tangents(quat, knots, opts["tangent_magnitude"], opts["tangent_scale"],
                                       omega_arr, wsum)
    elif opts["tangent"] == "joints":
        if kinematics is None:
            raise MotionError("biarc option tangent: joints needs the machine kinematics (KeyPoses.kinematics)")
        qt = joint_tangents(quat, key_joints, knots, kinematics, opts["tangent_magnitude"], opts["tangent_scale"],
                            0.5 * float(omega) if np.ndim(omega) == 0 else None, wsum)
    else:
        if np.ndim(omega) != 0:
            raise MotionError("biarc option angular_velocity_rad_s must be a number with tangent: local")
        qt = local_tangents(quat, knots, opts["tangent_magnitude"], opts["tangent_scale"], 0.5 * omega, wsum)
    orientation = biarc_spline(quat, qt, knots, weights[:, 0], weights[:, 1])

    pw = np.full(n - 1, opts["position_weight"])
    tt = local_tangents(points, knots, "chord", 1.0, 0.0, 2.0 * pw)
    position = biarc_spline(points, tt, knots, pw, pw)
    path = BiarcPath(knots, orientation, position, quat, points, qt, tt, weights, opts, tcp=keys.tcp,
                     kinematics=kinematics, key_joints=key_joints)
    if opts["c2"] == "blend":
        path = blend_path(path, keys.tolerance_mm, keys.tolerance_deg, opts["c2_share"])
    return path
