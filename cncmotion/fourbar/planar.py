"""Planar quaternions (dissertation Eqs. 6.1-6.7) on arrays of shape (..., 4) = (Z1, Z2, Z3, Z4).

A planar displacement "rotate by alpha about the fixed origin, then translate by d = (d1, d2)" is

    Z1 =  (d1/2) cos(alpha/2) + (d2/2) sin(alpha/2)
    Z2 = -(d1/2) sin(alpha/2) + (d2/2) cos(alpha/2)                    (Eq. 6.1)
    Z3 = sin(alpha/2),  Z4 = cos(alpha/2)

(the dual quaternion Z1 eps i + Z2 eps j + Z3 k + Z4).  Z and any non-zero multiple of it are the same
displacement (Eq. 6.7: Z3^2 + Z4^2 = w^2), so every function here accepts homogeneous (non-unit)
planar quaternions; Z and -Z are also the same displacement.  Composition GH = [G+] H = [H-] G
(Eqs. 6.3-6.5) is "first H, then G": ``pq_to_matrix(pq_mul(G, H)) == pq_to_matrix(G) @ pq_to_matrix(H)``.
Lengths carry the caller's unit (mm here); Z1, Z2 are half-lengths, Z3, Z4 dimensionless.
"""

from __future__ import annotations

import numpy as np

PQ_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def pq_from_pose(angle: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Unit planar quaternion of rotation ``angle`` (rad, (...)) and translation ``d`` ((..., 2)), Eq. 6.1."""
    angle = np.asarray(angle, dtype=float)
    d = np.asarray(d, dtype=float)
    s = np.sin(0.5 * angle)
    c = np.cos(0.5 * angle)
    d1 = 0.5 * d[..., 0]
    d2 = 0.5 * d[..., 1]
    return np.stack(np.broadcast_arrays(d1 * c + d2 * s, -d1 * s + d2 * c, s, c), axis=-1)


def pq_rotation(angle: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` about the origin: (0, 0, sin(angle/2), cos(angle/2))."""
    angle = np.asarray(angle, dtype=float)
    z = np.zeros_like(angle)
    return np.stack((z, z, np.sin(0.5 * angle), np.cos(0.5 * angle)), axis=-1)


def pq_translation(d: np.ndarray) -> np.ndarray:
    """Translation by ``d`` ((..., 2)): (d1/2, d2/2, 0, 1)."""
    d = np.asarray(d, dtype=float)
    z = np.zeros(d.shape[:-1])
    return np.stack((0.5 * d[..., 0], 0.5 * d[..., 1], z, z + 1.0), axis=-1)


def pq_scale(z: np.ndarray) -> np.ndarray:
    """The homogeneous weight w = sqrt(Z3^2 + Z4^2) of Eq. 6.7 (1 for a unit planar quaternion)."""
    z = np.asarray(z, dtype=float)
    return np.hypot(z[..., 2], z[..., 3])


def pq_normalize(z: np.ndarray) -> np.ndarray:
    """Scale Z so that Z3^2 + Z4^2 = 1 (Eq. 6.2); the displacement is unchanged."""
    z = np.asarray(z, dtype=float)
    return z / pq_scale(z)[..., None]


def pq_plus_matrix(g: np.ndarray) -> np.ndarray:
    """[G+] of Eq. 6.4, shape (..., 4, 4): G H = [G+] H."""
    g = np.asarray(g, dtype=float)
    g1, g2, g3, g4 = np.moveaxis(g, -1, 0)
    zero = np.zeros_like(g1)
    return np.stack((np.stack((g4, -g3, g2, g1), axis=-1),
                     np.stack((g3, g4, -g1, g2), axis=-1),
                     np.stack((zero, zero, g4, g3), axis=-1),
                     np.stack((zero, zero, -g3, g4), axis=-1)), axis=-2)


def pq_minus_matrix(h: np.ndarray) -> np.ndarray:
    """[H-] of Eq. 6.5, shape (..., 4, 4): G H = [H-] G."""
    h = np.asarray(h, dtype=float)
    h1, h2, h3, h4 = np.moveaxis(h, -1, 0)
    zero = np.zeros_like(h1)
    return np.stack((np.stack((h4, h3, -h2, h1), axis=-1),
                     np.stack((-h3, h4, h1, h2), axis=-1),
                     np.stack((zero, zero, h4, h3), axis=-1),
                     np.stack((zero, zero, -h3, h4), axis=-1)), axis=-2)


def pq_mul(g: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Product G H (first H, then G), Eq. 6.3 written out; broadcasts over leading axes."""
    g = np.asarray(g, dtype=float)
    h = np.asarray(h, dtype=float)
    g1, g2, g3, g4 = np.moveaxis(g, -1, 0)
    h1, h2, h3, h4 = np.moveaxis(h, -1, 0)
    return np.stack((g4 * h1 - g3 * h2 + g2 * h3 + g1 * h4,
                     g3 * h1 + g4 * h2 - g1 * h3 + g2 * h4,
                     g4 * h3 + g3 * h4,
                     g4 * h4 - g3 * h3), axis=-1)


def pq_conj(z: np.ndarray) -> np.ndarray:
    """Conjugate (-Z1, -Z2, -Z3, Z4): Z Z* = Z3^2 + Z4^2, so Z* is the inverse displacement of Z."""
    z = np.asarray(z, dtype=float)
    return z * np.array([-1.0, -1.0, -1.0, 1.0])


def pq_to_matrix(z: np.ndarray) -> np.ndarray:
    """Homogeneous 3x3 matrix [A] of Eq. 6.6, shape (..., 3, 3); unchanged by scaling Z."""
    z = np.asarray(z, dtype=float)
    z1, z2, z3, z4 = np.moveaxis(z, -1, 0)
    inv = 1.0 / (z3 * z3 + z4 * z4)
    c = (z4 * z4 - z3 * z3) * inv
    s = 2.0 * z3 * z4 * inv
    tx = 2.0 * (z1 * z4 - z3 * z2) * inv
    ty = 2.0 * (z1 * z3 + z4 * z2) * inv
    zero = np.zeros_like(c)
    one = zero + 1.0
    return np.stack((np.stack((c, -s, tx), axis=-1),
                     np.stack((s, c, ty), axis=-1),
                     np.stack((zero, zero, one), axis=-1)), axis=-2)


def pq_to_pose(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(angle in (-pi, pi], translation (..., 2)) of a planar quaternion, the inverse of ``pq_from_pose``."""
    z = np.asarray(z, dtype=float)
    z1, z2, z3, z4 = np.moveaxis(z, -1, 0)
    inv = 1.0 / (z3 * z3 + z4 * z4)
    angle = 2.0 * np.arctan2(z3, z4)
    angle = np.where(angle > np.pi, angle - 2.0 * np.pi, angle)
    angle = np.where(angle <= -np.pi, angle + 2.0 * np.pi, angle)
    d = np.stack((2.0 * (z1 * z4 - z3 * z2) * inv, 2.0 * (z1 * z3 + z4 * z2) * inv), axis=-1)
    return angle, d


def pq_transform_points(z: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map points ((..., 2), moving frame) to the fixed frame by Z; broadcasts Z against points."""
    z = np.asarray(z, dtype=float)
    p = np.asarray(points, dtype=float)
    z1, z2, z3, z4 = (z[..., i] for i in range(4))
    inv = 1.0 / (z3 * z3 + z4 * z4)
    c = (z4 * z4 - z3 * z3) * inv
    s = 2.0 * z3 * z4 * inv
    tx = 2.0 * (z1 * z4 - z3 * z2) * inv
    ty = 2.0 * (z1 * z3 + z4 * z2) * inv
    x = p[..., 0]
    y = p[..., 1]
    return np.stack((c * x - s * y + tx, s * x + c * y + ty), axis=-1)


def pq_make_signs_consistent(z: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 so consecutive planar quaternions have a non-negative dot product."""
    z = np.array(z, dtype=float, copy=True)
    if z.shape[0] < 2:
        return z
    dots = np.einsum("i...j,i...j->i...", z[1:], z[:-1])
    flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
    z[1:] *= flips[..., None]
    return z
