"""Distances of poses from the programmed path: tool tips from straight chords, tool axes (or orientations) from
great-circle arcs; shared by the key reduction (``reduce``), its check of the curve (``curve_check``) and the
great-circle orientation (``great_circle``).  Tool-axis angles use the machine's tool axis
(``kinematics.tool_axis``); without kinematics the whole rotation angle between orientations (an upper bound of the
tool axis's angle)."""

from __future__ import annotations

import numpy as np

from .base import KeyPoses


def orientation_points(keys: KeyPoses, quat: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit points whose great-circle angles measure orientation distances, and the factor to the angle in rad:
    the tool axes (factor 1) with kinematics, else the quaternions themselves (factor 2: their rotation angle)."""
    quat = np.asarray(quat, dtype=float)
    tool_axis = getattr(keys.kinematics, "tool_axis", None)
    if tool_axis is not None:
        return tool_axis(quat), 1.0
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    return q, 2.0


def segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (..., ) of points x from the straight segments a-b (broadcast, last axis the coordinates)."""
    d = b - a
    dd = np.sum(d * d, axis=-1)
    t = np.clip(np.sum((x - a) * d, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(x - (a + t[..., None] * d), axis=-1)


def arc_angle(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) of unit points x from the shorter great-circle arcs a-b of the unit sphere (broadcast)."""
    x, a, b = np.broadcast_arrays(x, a, b)
    ab = np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)
    e2 = b - ab[..., None] * a
    n2 = np.linalg.norm(e2, axis=-1)
    e2 = e2 / np.where(n2 > 0, n2, 1.0)[..., None]
    theta = np.arctan2(n2, ab)
    x1, x2 = np.sum(x * a, axis=-1), np.sum(x * e2, axis=-1)
    phi = np.arctan2(x2, x1)
    to_a = np.arctan2(np.linalg.norm(x - np.sum(x * a, axis=-1)[..., None] * a, axis=-1), np.sum(x * a, axis=-1))
    to_b = np.arctan2(np.linalg.norm(x - np.sum(x * b, axis=-1)[..., None] * b, axis=-1), np.sum(x * b, axis=-1))
    onto = np.hypot(x1, x2)
    off_plane = np.arctan2(np.sqrt(np.maximum(0.0, 1.0 - onto * onto)), onto)
    inside = (n2 > 1e-15) & (phi >= 0.0) & (phi <= theta)
    return np.where(inside, off_plane, np.minimum(to_a, to_b))


def arc_coordinates(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Unit points x (k, d) in the frame of the great circle from a to b: (angle along it from a, angle off its
    plane, both rad (k,)) and the arc's own angle theta; a degenerate arc (a = b) has every point along 0."""
    ab = float(np.clip(a @ b, -1.0, 1.0))
    e2 = b - ab * a
    n2 = float(np.linalg.norm(e2))
    x1 = x @ a
    if n2 <= 1e-15:
        return np.zeros(x.shape[0]), np.arctan2(np.linalg.norm(x - x1[:, None] * a, axis=1), x1), 0.0
    e2 = e2 / n2
    x2 = x @ e2
    onto = np.hypot(x1, x2)
    return np.arctan2(x2, x1), np.arctan2(np.sqrt(np.maximum(0.0, 1.0 - onto * onto)), onto), float(np.arctan2(n2, ab))


def _angle(x, y) -> np.ndarray:
    dot = np.sum(x * y, axis=-1)
    return np.arctan2(np.linalg.norm(x - dot[..., None] * y, axis=-1), dot)


def orientation_point_rates(keys: KeyPoses, quat: np.ndarray, quat_rate: np.ndarray) -> np.ndarray:
    """d/du of ``orientation_points`` along a curve of unit orientations ``quat`` with derivative ``quat_rate``:
    the tool axis turns at omega x axis (omega = 2 vec(q' q*), world frame); without kinematics the unit
    quaternion's own derivative."""
    if getattr(keys.kinematics, "tool_axis", None) is None:
        return np.asarray(quat_rate, dtype=float)
    from ..geometry.quat import qconj, qmul
    omega = 2.0 * qmul(quat_rate, qconj(quat))[..., :3]
    return np.cross(omega, keys.kinematics.tool_axis(quat))


__all__ = ["arc_angle", "arc_coordinates", "orientation_point_rates", "orientation_points", "segment_distance"]
