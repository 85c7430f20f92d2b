"""Planes, points and velocities displaced by homogeneous dual quaternions (dissertation Eqs. 2.14-2.15, 4.9-4.16).

A plane is the 4-vector M = (m1, m2, m3, m4) of m . x + m4 = 0 (m the normal, m4 minus the distance from
the origin along m); a point is X = (x1, x2, x3, x4) with cartesian x = X[:3] / X[3]; a point lies on a
plane when M . X = 0.  A dual quaternion (..., 8) = (Q, Q0) moves a plane by Eq. 2.15

    M~ = Q M Q* + Q0 m Q* - Q m (Q0)*          (m = (m1, m2, m3, 0), the normal as a pure quaternion)

which is quadratic in (Q, Q0).  ``plane_matrix(A, B)`` is the 4x4 matrix of its symmetric bilinear (polar)
form, built literally from Eqs. 4.12-4.16: [H+] = left product by Q_f (Eq. 4.13), [H-] = right product by
Q_g* (Eq. 4.14), [H*0+], [H*0-] the same for Q0 with the last column zeroed (Eqs. 4.15, 4.16):

    plane_matrix(A, B) = 1/2 (term(A, B) + term(B, A)),
    term(F, G) = [H_F+][H_G-] + [H_G-][H_F*0+] - [H_F+][H_G*0-].

So plane_matrix(Q, Q) = [H(Q)] moves planes by Q (the [H_2*] of Eq. 4.12) and, along the image-space line
L(t) = (1 - t) S + t Q of Eq. 4.7, the moving plane is the quadratic Bezier curve with control matrices
[H_0*] = plane_matrix(S, S), [H_1*] = plane_matrix(S, Q), [H_2*] = plane_matrix(Q, Q) (Eqs. 4.8-4.11).
A real or dual multiple of (Q, Q0), and a dual part that breaks the Study condition, move planes the same
way up to a scale factor (the extra terms cancel in Eq. 2.15): no normalization is needed.
"""

from __future__ import annotations

import numpy as np

from ..geometry.quat import qconj, qmul

_E4 = np.eye(4)
_DROP_SCALAR = np.diag([1.0, 1.0, 1.0, 0.0])


def left_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4, 4) matrix L with L p = q p (Hamilton product, scalar last): [H+] of Eq. 4.13."""
    q = np.asarray(q, dtype=float)
    cols = qmul(q[..., None, :], _E4)  # [..., k, :] = q e_k
    return np.swapaxes(cols, -1, -2)


def right_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4, 4) matrix R with R p = p q.  ``right_matrix(qconj(Q))`` is [H-] of Eq. 4.14."""
    q = np.asarray(q, dtype=float)
    cols = qmul(_E4, q[..., None, :])
    return np.swapaxes(cols, -1, -2)


def _term(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    hf_plus = left_matrix(f[..., :4])
    hg_minus = right_matrix(qconj(g[..., :4]))
    hf_0plus = left_matrix(f[..., 4:]) @ _DROP_SCALAR
    hg_0minus = right_matrix(qconj(g[..., 4:])) @ _DROP_SCALAR
    return hf_plus @ hg_minus + hg_minus @ hf_0plus - hf_plus @ hg_0minus


def plane_matrix(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    """4x4 matrices (..., 4, 4) of the polar form of Eq. 2.15 (see the module docstring).

    ``plane_matrix(Q)`` = ``plane_matrix(Q, Q)`` moves planes by the dual quaternion Q.
    """
    a = np.asarray(a, dtype=float)
    if b is None:
        return _term(a, a)
    b = np.asarray(b, dtype=float)
    return 0.5 * (_term(a, b) + _term(b, a))


def transform_planes(matrix: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Apply plane matrices (..., 4, 4) to planes (..., 4) (broadcasting)."""
    return np.einsum("...ij,...j->...i", matrix, planes)


def point_transform(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Homogeneous points (..., 4) moved by the homogeneous dual quaternion d (Eq. 2.14).

    X~ = Q X Q* + X4 (Q0 Q* - Q (Q0)*), X as a quaternion with the homogenizing coordinate as scalar.
    """
    d = np.asarray(d, dtype=float)
    p = np.asarray(p, dtype=float)
    q, q0 = d[..., :4], d[..., 4:]
    moved = qmul(qmul(q, p), qconj(q))
    return moved + p[..., 3:4] * (qmul(q0, qconj(q)) - qmul(q, qconj(q0)))


def wedge_point(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Homogeneous point (..., 4) common to three planes: their wedge product (Eq. 2.42).

    Computed as the signed 3x3 minors (the same as ``geometry.quat.wedge3``) with explicit products,
    which is several times faster than batched determinants on the large batches used here.
    """
    a, b, c = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(c, float))

    def det3(i, j, k):
        return (a[..., i] * (b[..., j] * c[..., k] - b[..., k] * c[..., j])
                - a[..., j] * (b[..., i] * c[..., k] - b[..., k] * c[..., i])
                + a[..., k] * (b[..., i] * c[..., j] - b[..., j] * c[..., i]))

    return np.stack((-det3(1, 2, 3), det3(0, 2, 3), -det3(0, 1, 3), det3(0, 1, 2)), axis=-1)


def line_velocity(q: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity of the motion L(tau) = q + tau d at tau = 0 (q, d homogeneous dual quaternions (..., 8)).

    Returns (omega, t, dt): angular velocity (..., 3), the translation t of q and its rate dt (..., 3), per
    unit of tau, so that a point at world position x moves with  V = dt + omega x (x - t).
    From q(tau) = lambda(tau) u(tau) with u unit: omega = 2 vec(Qd' Q*) / |Q|^2 (Eq. 2.13 / 4.6 solved for
    the angular part) and t = 2 vec(Q0 Q*) / |Q|^2 (Eq. 2.9) differentiated.  This is Appendix A's dual
    velocity written in (omega, t, dt) form; it is independent of the scale of q and of the dual weight.
    """
    q = np.asarray(q, dtype=float)
    d = np.asarray(d, dtype=float)
    qr, q0 = q[..., :4], q[..., 4:]
    dr, d0 = d[..., :4], d[..., 4:]
    n = np.sum(qr * qr, axis=-1, keepdims=True)
    qr_conj = qconj(qr)
    omega = 2.0 * qmul(dr, qr_conj)[..., :3] / n
    t = 2.0 * qmul(q0, qr_conj)[..., :3] / n
    dn = 2.0 * np.sum(qr * dr, axis=-1, keepdims=True)
    dt = 2.0 * (qmul(d0, qr_conj) + qmul(q0, qconj(dr)))[..., :3] / n - t * dn / n
    return omega, t, dt
