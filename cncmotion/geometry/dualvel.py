"""Dual velocity of a homogeneous dual-quaternion motion (dissertation Appendix A, Eqs. A.1-A.7).

A motion Q(u) = (R(u), S(u)) (real part R, dual part S, both scalar-last quaternions, ``dualquat``
layout (..., 8)) need not be unit: Q and any non-zero real multiple are the same displacement, and
the curves the 4-point scheme or a Bezier construction produce are not unit between their points.
Its *dual velocity* with respect to the parameter u is the dual vector

    V = omega + eps v0 = 2 q' q*            (A.4, q = Q / w the unit dual quaternion, Eq. A.1)

where ``omega`` (3,) is the angular velocity of the moving body and ``v0`` (3,) the velocity of the
body point that momentarily coincides with the fixed origin (the dual part of V; Appendix A calls
it the translational velocity with respect to the screw axis once V is written as in Eq. A.6).
Both are per unit of u (rad/u, mm/u); with u = time they are the physical velocities.  The velocity
of any body point currently at p (fixed frame) is then

    V_p = v0 + omega x p                    (the general form of Eq. A.7).

Eliminating the normalization (A.1-A.3: w = (Q Q*)^(1/2) = |R| + eps (R . S)/|R|, a dual number)
from A.4 gives A.5, which simplifies, because Q Q* is a dual scalar and Q Q'* = (Q' Q*)*, to

    V = (Q' Q* - Q Q'*) / (Q Q*) = 2 vec(Q' Q*) / (Q Q*)

a dual vector divided by the dual number Q Q* = |R|^2 + eps 2 R . S.  This is what ``dual_velocity``
evaluates; it needs only the homogeneous curve and its derivative.  Differentiating once more,

    V' = (2 vec(Q'' Q*) - V (Q Q*)') / (Q Q*),   (Q Q*)' = 2 scal(Q' Q*)

(the Q' Q'* terms cancel), which ``dual_velocity_derivative`` evaluates; it gives accelerations.

Eq. A.6 writes V = (v + eps v^0)(l + eps l^0) with l a unit direction and l^0 its moment: the
instantaneous screw axis, the angular speed v and the sliding speed v^0 along the axis
(``screw_axis``); Eq. A.7 then reads V_p = v^0 l + v l x (p - l x l^0) (``point_velocity_screw``),
equal to ``point_velocity``.  Note the dissertation's typesetting: in A.6 the bold 1 is the unit
axis l, and in A.3 the second term is Q Q'* (conjugate of the derivative).

Conventions as in ``dualquat``: Q = q + eps (1/2) t q for "rotate by q, then translate by t", points
move as x' = q x q* + t, products are Hamilton's, scalar last.  Batches are leading axes.
"""

from __future__ import annotations

import numpy as np

from .dualquat import dq_transform_points
from .quat import qmul

__all__ = [
    "dual_velocity", "dual_velocity_derivative", "point_velocity", "body_point_velocity",
    "screw_axis", "point_velocity_screw", "dq_derivative_from_dual_velocity", "vec_mul_conj",
]


def _dual_divide(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a + eps b) / (c + eps d) for dual vectors a + eps b ((..., 3)) and dual numbers c + eps d ((...,))."""
    c = c[..., None]
    d = d[..., None]
    real = a / c
    return real, b / c - real * (d / c)


def vec_mul_conj(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vector part of the quaternion product a b* (..., 3): b_w a_v - a_w b_v - a_v x b_v.

    Its scalar part is the dot product a . b; together they are ``qmul(a, qconj(b))`` at a third of the cost.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return b[..., 3:4] * a[..., :3] - a[..., 3:4] * b[..., :3] - np.cross(a[..., :3], b[..., :3])


def _vec_dq_mul_conj(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vector parts (real, dual) of the dual-quaternion product p q* (conjugate of both parts)."""
    return vec_mul_conj(p[..., :4], q[..., :4]), vec_mul_conj(p[..., :4], q[..., 4:]) + vec_mul_conj(p[..., 4:], q[..., :4])


def dual_velocity(dq: np.ndarray, ddq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dual velocity (omega, v0) of the homogeneous motion dq (..., 8) with derivative ddq (..., 8).

    Eqs. A.1-A.5 in the closed form V = 2 vec(Q' Q*) / (Q Q*) (module docstring).  Returns
    omega (..., 3), the angular velocity, and v0 (..., 3), the velocity of the body point at the
    fixed origin, both per unit of the curve parameter.  The real part of dq must not vanish.
    """
    dq = np.asarray(dq, dtype=float)
    ddq = np.asarray(ddq, dtype=float)
    r = dq[..., :4]
    norm2 = np.sum(r * r, axis=-1)                   # real part of Q Q*
    norm2_dual = 2.0 * np.sum(r * dq[..., 4:], axis=-1)  # dual part of Q Q*
    vec_real, vec_dual = _vec_dq_mul_conj(ddq, dq)   # vec(Q' Q*)
    return _dual_divide(2.0 * vec_real, 2.0 * vec_dual, norm2, norm2_dual)


def dual_velocity_derivative(dq: np.ndarray, ddq: np.ndarray, dddq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Derivative (omega', v0') of the dual velocity of dq, given its first and second derivatives.

    V' = (2 vec(Q'' Q*) - V (Q Q*)') / (Q Q*), (Q Q*)' = 2 scal(Q' Q*); shapes as ``dual_velocity``.
    """
    dq = np.asarray(dq, dtype=float)
    ddq = np.asarray(ddq, dtype=float)
    dddq = np.asarray(dddq, dtype=float)
    r, s = dq[..., :4], dq[..., 4:]
    dr, ds = ddq[..., :4], ddq[..., 4:]
    norm2 = np.sum(r * r, axis=-1)
    norm2_dual = 2.0 * np.sum(r * s, axis=-1)
    omega, v0 = _dual_divide(*(2.0 * v for v in _vec_dq_mul_conj(ddq, dq)), norm2, norm2_dual)
    # (Q Q*)' = 2 scal(Q' Q*): real and dual parts
    dn_real = 2.0 * np.sum(dr * r, axis=-1, keepdims=True)
    dn_dual = 2.0 * (np.sum(dr * s, axis=-1, keepdims=True) + np.sum(ds * r, axis=-1, keepdims=True))
    vec_real, vec_dual = _vec_dq_mul_conj(dddq, dq)  # vec(Q'' Q*)
    num_real = 2.0 * vec_real - omega * dn_real
    num_dual = 2.0 * vec_dual - (v0 * dn_real + omega * dn_dual)
    return _dual_divide(num_real, num_dual, norm2, norm2_dual)


def point_velocity(omega: np.ndarray, v0: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Velocity v0 + omega x p of the body points currently at ``points`` (..., 3), fixed frame."""
    omega = np.asarray(omega, dtype=float)
    return np.asarray(v0, dtype=float) + np.cross(omega, np.asarray(points, dtype=float))


def body_point_velocity(dq: np.ndarray, ddq: np.ndarray, body_points: np.ndarray) -> np.ndarray:
    """Velocity (fixed frame) of points given in the moving frame, under the homogeneous motion dq.

    ``body_points`` (..., 3) broadcasts against the leading axes of dq; the points are first moved
    to their current place by dq (Eq. 2.14), then ``point_velocity`` applies.
    """
    omega, v0 = dual_velocity(dq, ddq)
    dq = np.asarray(dq, dtype=float)
    body_points = np.asarray(body_points, dtype=float)
    where = dq_transform_points(dq, body_points)
    return point_velocity(omega, v0, where)


def screw_axis(omega: np.ndarray, v0: np.ndarray, eps: float = 1e-12):
    """Instantaneous screw axis and dual magnitude of V = omega + eps v0 (Eq. A.6).

    Returns (l, l0, speed, slide): unit axis direction l (..., 3), its moment l0 (..., 3) with
    l . l0 = 0, angular speed |omega| (...,) and sliding speed l . v0 (...,) along the axis, so that
    omega = speed l and v0 = speed l0 + slide l.  Where |omega| <= eps (a pure translation, axis at
    infinity) l is the direction of v0 (or x if v0 = 0), l0 = 0, speed 0 and slide |v0|.
    """
    omega = np.asarray(omega, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    omega, v0 = np.broadcast_arrays(omega, v0)
    speed = np.linalg.norm(omega, axis=-1)
    rotating = speed > eps
    safe = np.where(rotating, speed, 1.0)[..., None]
    l_rot = omega / safe
    slide_rot = np.sum(l_rot * v0, axis=-1)
    l0_rot = (v0 - slide_rot[..., None] * l_rot) / safe
    v0_len = np.linalg.norm(v0, axis=-1)
    l_tr = np.where((v0_len > 0.0)[..., None], v0 / np.where(v0_len > 0.0, v0_len, 1.0)[..., None],
                    np.array([1.0, 0.0, 0.0]))
    l = np.where(rotating[..., None], l_rot, l_tr)
    l0 = np.where(rotating[..., None], l0_rot, 0.0)
    slide = np.where(rotating, slide_rot, v0_len)
    return l, l0, np.where(rotating, speed, 0.0), slide


def point_velocity_screw(l: np.ndarray, l0: np.ndarray, speed: np.ndarray, slide: np.ndarray,
                         points: np.ndarray) -> np.ndarray:
    """Eq. A.7: V_p = slide l + speed l x (p - l x l0), from the screw-axis form of ``screw_axis``.

    l x l0 is the point of the axis nearest the origin.  Equal to ``point_velocity`` (omega, v0).
    """
    l = np.asarray(l, dtype=float)
    l0 = np.asarray(l0, dtype=float)
    speed = np.asarray(speed, dtype=float)[..., None]
    slide = np.asarray(slide, dtype=float)[..., None]
    foot = np.cross(l, l0)
    return slide * l + speed * np.cross(l, np.asarray(points, dtype=float) - foot)


def dq_derivative_from_dual_velocity(dq: np.ndarray, omega: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """Derivative Q' = (1/2) V Q of Eqs. 2.13 / 4.6 for the dual velocity V = omega + eps v0.

    For a non-unit dq this is the derivative that keeps Q Q* constant (V is a pure dual vector), so
    ``dual_velocity(dq, result)`` returns (omega, v0) again for any homogeneous dq.
    """
    dq = np.asarray(dq, dtype=float)
    omega = np.asarray(omega, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    zeros = np.zeros(np.broadcast_shapes(omega.shape, v0.shape)[:-1] + (1,))
    w_real = np.concatenate((np.broadcast_to(omega, zeros.shape[:-1] + (3,)), zeros), axis=-1)
    w_dual = np.concatenate((np.broadcast_to(v0, zeros.shape[:-1] + (3,)), zeros), axis=-1)
    real = 0.5 * qmul(w_real, dq[..., :4])
    dual = 0.5 * (qmul(w_real, dq[..., 4:]) + qmul(w_dual, dq[..., :4]))
    return np.concatenate((real, dual), axis=-1)
