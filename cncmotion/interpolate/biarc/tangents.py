"""Key tangents of a biarc: Fig. 3.3's chord estimate, Eq. 3.4's angular velocity, or the machine's manifold.

``limit_tangents`` makes any of them loop-free: |T_i| <= (w1 + w3) c / h on both adjacent intervals and T_i = 0
where it points backwards along a chord, so the control points of every biarc project monotonically onto its
chord and, by the variation-diminishing property, so does the curve.
"""

from __future__ import annotations

import numpy as np

from ...geometry.quat import qconj, qlog, qmul


def chord_directions(points: np.ndarray) -> np.ndarray:
    """Fig. 3.3: p_{i+1} - p_{i-1} inside, the end chords at the two ends (not normalized), (n, dim)."""
    d = np.empty_like(points)
    d[1:-1] = points[2:] - points[:-2]
    d[0] = points[1] - points[0]
    d[-1] = points[-1] - points[-2]
    return d


def _spans(knots: np.ndarray) -> np.ndarray:
    """Parameter span u_{i+1} - u_{i-1} of each chord direction of ``chord_directions``."""
    return chord_directions(knots[:, None])[:, 0]


def limit_tangents(tangents: np.ndarray, points: np.ndarray, knots: np.ndarray,
                   weight_sum: np.ndarray) -> np.ndarray:
    """Loop-free tangents: |T_i| <= (w1 + w3) c / h on both adjacent intervals, 0 if pointing backwards.

    Then alpha (|T_i| + |T_{i+1}|) <= c and T . chord >= 0 at both ends of every interval, so the
    control points Q0..Q4 of each biarc project monotonically onto its chord (and so does the curve).
    """
    chords = np.diff(points, axis=0)
    c = np.linalg.norm(chords, axis=1)
    h = np.diff(knots)
    bound_seg = weight_sum * c / h
    bound = np.empty(points.shape[0])
    bound[0], bound[-1] = bound_seg[0], bound_seg[-1]
    bound[1:-1] = np.minimum(bound_seg[:-1], bound_seg[1:])
    mag = np.linalg.norm(tangents, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(mag > bound, bound / np.where(mag > 0, mag, 1.0), 1.0)
    out = tangents * factor[:, None]
    backwards = np.zeros(points.shape[0], dtype=bool)
    backwards[:-1] |= np.einsum("ij,ij->i", out[:-1], chords) < 0.0
    backwards[1:] |= np.einsum("ij,ij->i", out[1:], chords) < 0.0
    out[backwards] = 0.0
    return out


def local_tangents(points: np.ndarray, knots: np.ndarray, magnitude: str, scale: float,
                   constant: float, weight_sum: np.ndarray) -> np.ndarray:
    """Fig. 3.3 tangents of ``points`` (n, dim): chord-estimated and limited, or of constant length."""
    d = chord_directions(points)
    if magnitude == "constant":
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        return np.where(norm > 0, d / np.where(norm > 0, norm, 1.0), 0.0) * constant
    t = d / _spans(knots)[:, None] * scale
    return limit_tangents(t, points, knots, weight_sum)


def angular_velocity_tangents(quat: np.ndarray, knots: np.ndarray, magnitude: str, scale: float,
                              omega, weight_sum: np.ndarray) -> np.ndarray:
    """Eq. 3.4 tangents T_i = omega_i q_i / 2 (omega_i a pure quaternion in the workpiece frame).

    ``omega`` is a number (|omega| for ``constant``; ignored for ``chord``, where |omega_i| is the
    angle from q_{i-1} to q_{i+1} over their parameter span times ``scale``) with the axis of
    q_{i+1} q_{i-1}^* (ends: the end chords), or an (n, 3) array of given angular velocities.
    """
    n = quat.shape[0]
    omega_arr = np.asarray(omega, dtype=float)
    if omega_arr.ndim == 2:
        w = omega_arr
    else:
        before = np.concatenate(([0], np.arange(n - 2), [n - 2]))
        after = np.concatenate(([1], np.arange(2, n), [n - 1]))
        rotvec = qlog(qmul(quat[after], qconj(quat[before])))
        angle = np.linalg.norm(rotvec, axis=1, keepdims=True)
        axis = np.where(angle > 0, rotvec / np.where(angle > 0, angle, 1.0), 0.0)
        if magnitude == "constant":
            w = axis * float(omega_arr)
        else:
            w = rotvec / _spans(knots)[:, None] * scale
    pure = np.concatenate((w, np.zeros((n, 1))), axis=1)
    t = 0.5 * qmul(pure, quat)
    if magnitude == "constant" or omega_arr.ndim == 2:
        return t
    return limit_tangents(t, quat, knots, weight_sum)


def joint_tangents(quat: np.ndarray, joints: np.ndarray, knots: np.ndarray, kinematics, magnitude: str,
                   scale: float, constant: float | None, weight_sum: np.ndarray) -> np.ndarray:
    """Tangents on the machine's orientation manifold: T_i = dq/dtheta theta'_i.

    theta'_i is the Fig. 3.3 estimate of the rotary joints' rate, (theta_{i+1} - theta_{i-1}) /
    (u_{i+1} - u_{i-1}) (ends: end chords); dq/dtheta theta'_i is the directional derivative of the forward
    kinematics' orientation (central differences), signed like the key quaternion.  The biarc is then
    tangent to the constraint manifold (Eq. 3.8 for the thesis head) at every key, and leaves a key at
    the pole (tool along the C axis) along the programmed C.  ``constant``: scaled to that length.
    """
    ri = np.asarray(kinematics.rotary_index)
    rate = chord_directions(joints[:, ri]) / _spans(knots)[:, None]
    step = 1e-6 / np.maximum(np.linalg.norm(rate, axis=1, keepdims=True), 1e-300)
    plus, minus = joints.copy(), joints.copy()
    plus[:, ri] += step * rate
    minus[:, ri] -= step * rate
    q_plus = kinematics.forward(plus)[1]
    q_minus = kinematics.forward(minus)[1]
    sign = np.where(np.sum(kinematics.forward(joints)[1] * quat, axis=1, keepdims=True) < 0, -1.0, 1.0)
    t = sign * (q_plus - q_minus) / (2.0 * step)
    t = np.where(np.linalg.norm(rate, axis=1, keepdims=True) > 0, t, 0.0)
    if magnitude == "constant":
        norm = np.linalg.norm(t, axis=1, keepdims=True)
        return np.where(norm > 0, t / np.where(norm > 0, norm, 1.0), 0.0) * constant
    return limit_tangents(t * scale, quat, knots, weight_sum)
