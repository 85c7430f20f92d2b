"""Quaternion kernels on arrays of shape (..., 4), scalar LAST: q = (x, y, z, w).

This is the dissertation's order (q1, q2, q3, q4) of Eq. 2.1 / 3.1, with q4 = cos(theta/2), and
scipy's Rotation order.  Products are Hamilton's (i^2 = j^2 = k^2 = ijk = -1, Eq. 3.2); rotating a
vector is p' = q p q* (Eq. 3.3).  Functions accept non-unit (homogeneous) quaternions where the
rotation is meant (a quaternion and any non-zero multiple are the same rotation, Eq. 2.4) and say so.
Batches broadcast over leading axes.

``qmul1``, ``qrotate1`` and ``qaxis_angle1`` are the same formulas for ONE quaternion given as four floats
(vectors as three), for the per-sample loops of compiled kernels (``cncmotion.jit``); they return tuples.
They compute term for term what ``qmul``, ``qrotate`` and ``qfrom_axis_angle`` compute per element, so a
kernel built on them agrees with the array form to rounding of the sine and cosine only.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import kernel

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


@kernel
def qmul1(px, py, pz, pw, qx, qy, qz, qw):
    """``qmul`` of one pair: the Hamilton product p q as (x, y, z, w)."""
    return (pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz)


@kernel
def qrotate1(x, y, z, w, vx, vy, vz):
    """``qrotate`` of one vector by one (not necessarily unit) quaternion: (x', y', z')."""
    uu = x * x + y * y + z * z
    inv = 1.0 / (uu + w * w)
    a = (w * w - uu) * inv
    uv2 = 2.0 * (x * vx + y * vy + z * vz) * inv
    w2 = 2.0 * w * inv
    return (a * vx + uv2 * x + w2 * (y * vz - z * vy),
            a * vy + uv2 * y + w2 * (z * vx - x * vz),
            a * vz + uv2 * z + w2 * (x * vy - y * vx))


@kernel
def qaxis_angle1(ax, ay, az, angle):
    """``qfrom_axis_angle`` of one angle (rad) about the unit vector (ax, ay, az): (x, y, z, w)."""
    half = 0.5 * angle
    s = math.sin(half)
    return ax * s, ay * s, az * s, math.cos(half)


def qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p q (apply q first, then p, when used as rotations)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack(
        (
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ),
        axis=-1,
    )


def qconj(q: np.ndarray) -> np.ndarray:
    """Conjugate q* = (-x, -y, -z, w)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def qnorm(q: np.ndarray) -> np.ndarray:
    """Euclidean norm |q| over the last axis."""
    return np.linalg.norm(q, axis=-1)


def qnormalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternion q / |q|."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def qinv(q: np.ndarray) -> np.ndarray:
    """Inverse q* / |q|^2 (valid for non-unit q)."""
    q = np.asarray(q, dtype=float)
    return qconj(q) / np.sum(q * q, axis=-1, keepdims=True)


def qrotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by q (..., 4): q v q^-1.  q need not be unit (homogeneous)."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    x, y, z, w = np.moveaxis(q, -1, 0)
    vx, vy, vz = np.moveaxis(v, -1, 0)
    # (v (w^2 - |u|^2) + 2 u (u . v) + 2 w (u x v)) / |q|^2, u = (x, y, z), component by component
    uu = x * x + y * y + z * z
    inv = 1.0 / (uu + w * w)
    a = (w * w - uu) * inv
    uv2 = 2.0 * (x * vx + y * vy + z * vz) * inv
    w2 = 2.0 * w * inv
    out = np.empty(np.broadcast_shapes(x.shape, vx.shape) + (3,))
    out[..., 0] = a * vx + uv2 * x + w2 * (y * vz - z * vy)
    out[..., 1] = a * vy + uv2 * y + w2 * (z * vx - x * vz)
    out[..., 2] = a * vz + uv2 * z + w2 * (x * vy - y * vx)
    return out


def qfrom_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` (rad) about the unit vector ``axis`` (Eq. 3.1)."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    half = 0.5 * angle
    out = np.empty(np.broadcast_shapes(axis.shape[:-1], angle.shape) + (4,))
    out[..., :3] = axis * np.sin(half)[..., None]
    out[..., 3] = np.cos(half)
    return out


def qto_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of q; q need not be unit (the homogeneous form of Eq. 2.4 / |q|^2)."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = np.moveaxis(q, -1, 0)
    n2 = x * x + y * y + z * z + w * w
    m = np.stack(
        (
            w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z,
        ),
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3)) / n2[..., None, None]


def qfrom_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of rotation matrices (..., 3, 3); numerically stable branch choice."""
    m = np.asarray(m, dtype=float)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    tr = np.trace(m, axis1=1, axis2=2)
    diag = np.diagonal(m, axis1=1, axis2=2)
    choice = np.argmax(np.concatenate((diag, tr[:, None]), axis=1), axis=1)
    q = np.empty((m.shape[0], 4))
    for c in range(4):
        sel = choice == c
        if not np.any(sel):
            continue
        mm = m[sel]
        if c == 3:
            q[sel, 3] = 1.0 + tr[sel]
            q[sel, 0] = mm[:, 2, 1] - mm[:, 1, 2]
            q[sel, 1] = mm[:, 0, 2] - mm[:, 2, 0]
            q[sel, 2] = mm[:, 1, 0] - mm[:, 0, 1]
        else:
            i, j, k = c, (c + 1) % 3, (c + 2) % 3
            q[sel, i] = 1.0 + 2.0 * mm[:, i, i] - tr[sel]
            q[sel, j] = mm[:, j, i] + mm[:, i, j]
            q[sel, k] = mm[:, k, i] + mm[:, i, k]
            q[sel, 3] = mm[:, k, j] - mm[:, j, k]
    q = qnormalize(q)
    q = np.where(q[:, 3:4] < 0, -q, q)
    return q.reshape(shape + (4,))


def qlog(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad) of q, angle in [0, pi] after choosing w >= 0."""
    q = qnormalize(q)
    q = np.where(q[..., 3:4] < 0, -q, q)
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(s > 1e-12, angle / np.where(s > 0, s, 1.0), 2.0)
    return v * scale[..., None]


def qexp(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation vector (axis * angle, rad)."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1)
    half = 0.5 * angle
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 0, angle, 1.0), 0.5)
    return np.concatenate((rotvec * k[..., None], np.cos(half)[..., None]), axis=-1)


def qangle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of p^-1 q; sign and scale of p, q do not matter."""
    p = qnormalize(p)
    q = qnormalize(q)
    d = np.abs(np.sum(p * q, axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def make_signs_consistent(q: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 so that consecutive quaternions agree (dot >= 0).

    q and -q are the same rotation; interpolating between q_i and a q_{i+1} of the other sign goes the
    long way round.  The first quaternion keeps its sign.
    """
    q = np.array(q, dtype=float, copy=True)
    if q.shape[0] < 2:
        return q
    d = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(d < 0.0, -1.0, 1.0))
    q[1:] *= flips.reshape((-1,) + (1,) * (q.ndim - 1))
    return q


def wedge3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Wedge product of three 4-vectors: the vector of signed 3x3 minors, orthogonal to a, b and c.

    As in Eqs. 3.6 and 3.16 (Flanders): the result n satisfies n . x = det[a; b; c; x] for every x,
    so n . a = n . b = n . c = 0.
    """
    a, b, c = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(c, float))
    m = np.stack((a, b, c), axis=-2)  # (..., 3, 4)
    cols = [(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)]
    out = []
    for i, idx in enumerate(cols):
        minor = np.linalg.det(m[..., :, idx])
        # cofactor expansion of det[a; b; c; x] along its last row: sign (-1)^(3 + i)
        out.append(minor * (-1.0) ** (3 + i))
    return np.stack(out, axis=-1)
