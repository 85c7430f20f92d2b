"""Dual-quaternion kernels on arrays of shape (..., 8): (real x y z w, dual x y z w), scalar last.

A rigid displacement "rotate by unit q, then translate by t" is Q = q + eps (1/2) t q  (t as the pure
quaternion (t, 0)), the dissertation's (Q, Q0) of ch. 2 with the same component order as ``quat``.
Points transform as x' = q x q* + t.  Non-unit (homogeneous) dual quaternions are accepted wherever a
displacement is meant: a real non-zero multiple is the same displacement; ``dq_normalize`` maps a
dual quaternion with non-zero real part to the unit one (real part unit, real . dual = 0).
"""

from __future__ import annotations

import numpy as np

from .quat import qconj, qmul, qrotate, make_signs_consistent

DQ_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])


def _pure(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return np.concatenate((v, np.zeros(v.shape[:-1] + (1,))), axis=-1)


def dq_from_pose(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Unit dual quaternion of rotation q (unit, (..., 4)) followed by translation t ((..., 3))."""
    q = np.asarray(q, dtype=float)
    t = np.asarray(t, dtype=float)
    q, tq = np.broadcast_arrays(q, _pure(t))
    dual = 0.5 * qmul(tq, q)
    return np.concatenate((q, dual), axis=-1)


def dq_real(d: np.ndarray) -> np.ndarray:
    return np.asarray(d, dtype=float)[..., :4]


def dq_dual(d: np.ndarray) -> np.ndarray:
    return np.asarray(d, dtype=float)[..., 4:]


def dq_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dual-quaternion product a b = (ar br, ar bd + ad br): apply b first, then a."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ar, ad = a[..., :4], a[..., 4:]
    br, bd = b[..., :4], b[..., 4:]
    return np.concatenate((qmul(ar, br), qmul(ar, bd) + qmul(ad, br)), axis=-1)


def dq_conj(d: np.ndarray) -> np.ndarray:
    """Quaternion conjugate of both parts (the inverse of a unit dual quaternion)."""
    d = np.asarray(d, dtype=float)
    return np.concatenate((qconj(d[..., :4]), qconj(d[..., 4:])), axis=-1)


def dq_normalize(d: np.ndarray) -> np.ndarray:
    """Unit dual quaternion of the same displacement as the homogeneous d (real part non-zero).

    Divides by |real| and removes the component of the dual part along the real part, so that
    real . dual = 0 (the Study condition) holds exactly.
    """
    d = np.asarray(d, dtype=float)
    r = d[..., :4]
    s = d[..., 4:]
    n = np.linalg.norm(r, axis=-1, keepdims=True)
    r_u = r / n
    s_u = s / n
    s_u = s_u - np.sum(r_u * s_u, axis=-1, keepdims=True) * r_u
    return np.concatenate((r_u, s_u), axis=-1)


def dq_to_pose(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit rotation quaternion, translation) of a (possibly non-unit) dual quaternion.

    For homogeneous d = (R, S): translation t = 2 S R* / |R|^2 after the Study projection; the
    rotation is R / |R|.
    """
    u = dq_normalize(d)
    r = u[..., :4]
    t = 2.0 * qmul(u[..., 4:], qconj(r))[..., :3]
    return r, t


def dq_transform_points(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Apply the displacement d to points p (..., 3): q p q* + t (d homogeneous is fine)."""
    q, t = dq_to_pose(d)
    return qrotate(q, p) + t


def dq_to_matrix(d: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform (..., 4, 4) of d."""
    from .quat import qto_matrix

    q, t = dq_to_pose(d)
    m = np.zeros(np.shape(q)[:-1] + (4, 4))
    m[..., :3, :3] = qto_matrix(q)
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def dq_make_signs_consistent(d: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 so that consecutive real parts agree (dot >= 0); see ``make_signs_consistent``."""
    d = np.array(d, dtype=float, copy=True)
    if d.shape[0] < 2:
        return d
    dots = np.sum(d[1:, :4] * d[:-1, :4], axis=-1)
    flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0))
    d[1:] *= flips.reshape((-1,) + (1,) * (d.ndim - 1))
    return d


__all__ = [
    "DQ_IDENTITY", "dq_from_pose", "dq_real", "dq_dual", "dq_mul", "dq_conj", "dq_normalize", "dq_to_pose",
    "dq_transform_points", "dq_to_matrix", "dq_make_signs_consistent", "make_signs_consistent",
]
