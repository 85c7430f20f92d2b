"""Grading (option ``grade``): long blocks beside short ones split into equal parts of the programmed
straight block before the scheme is given them (``subdivision`` module docstring, "Uneven blocks").
"""

from __future__ import annotations

import numpy as np

from ...geometry.quat import make_signs_consistent
from ..base import KeyPoses


GRADE_MM_PER_RAD = 10.0   # orientation angle counted as tip length in grading (a 10 mm lever)
MAX_PARTS = 256           # most parts one block is split into by grading


def grade_counts(keys: KeyPoses, grade: float) -> np.ndarray:
    """(n-1,) parts per block so that neighbouring parts differ in length by at most ``grade`` (module docstring)."""
    n = keys.n
    counts = np.ones(n - 1, dtype=np.int64)
    if grade == 0.0 or n < 3:
        return counts
    length = interval_lengths(keys)
    scale = max(float(length.max()), 1e-300)
    real = length > 1e-9 * scale          # blocks that do not move at all impose nothing on their neighbours
    for _ in range(4 * MAX_PARTS):
        part = np.where(real, length / counts, np.inf)
        neighbour = np.minimum(np.append(np.inf, part[:-1]), np.append(part[1:], np.inf))
        need = np.where(real & np.isfinite(neighbour), np.ceil(length / (grade * neighbour) - 1e-9), 1.0)
        new = np.clip(np.maximum(counts, need.astype(np.int64)), 1, MAX_PARTS)
        if np.array_equal(new, counts):
            break
        counts = new
    return counts


def interval_lengths(keys: KeyPoses) -> np.ndarray:
    """(n-1,) length of each key interval as grading measures it: the tip chord, or ``GRADE_MM_PER_RAD`` times
    the orientation angle where that is longer (mm)."""
    tip = np.asarray(keys.tip_mm, dtype=float)
    quat = make_signs_consistent(np.asarray(keys.quat, dtype=float))
    chord = np.linalg.norm(np.diff(tip, axis=0), axis=1)
    dot = np.clip(np.abs(np.sum(quat[1:] * quat[:-1], axis=1)), 0.0, 1.0)
    return np.maximum(chord, GRADE_MM_PER_RAD * 2.0 * np.arccos(dot))


def graded_keys(keys: KeyPoses, counts: np.ndarray) -> KeyPoses:
    """The key poses with each block i split into counts[i] equal parts of the programmed straight block."""
    n = keys.n
    blk = np.repeat(np.arange(n - 1), counts)
    t = (np.arange(blk.size) - np.repeat(np.cumsum(counts) - counts, counts)) / np.repeat(counts, counts)
    tip0 = np.asarray(keys.tip_mm, dtype=float)
    quat0 = make_signs_consistent(np.asarray(keys.quat, dtype=float))
    tip = tip0[blk] + t[:, None] * (tip0[blk + 1] - tip0[blk])
    joints0 = np.asarray(keys.joints, dtype=float)
    kin = keys.kinematics
    if kin is not None and joints0.shape[0] == n:
        joints = joints0[blk] + t[:, None] * (joints0[blk + 1] - joints0[blk])
        ftip, quat = kin.forward(joints)
        if not keys.tcp:
            tip = ftip
        quat = np.where(np.sum(quat * quat0[blk], axis=1, keepdims=True) < 0, -quat, quat)
    else:
        joints = np.zeros((blk.size,) + joints0.shape[1:])
        quat = _slerp(quat0[blk], quat0[blk + 1], t)
    tip = np.vstack((tip, tip0[-1:]))
    quat = np.vstack((quat, quat0[-1:]))
    joints = np.vstack((joints, joints0[-1:] if joints0.shape[0] == n else np.zeros((1,) + joints.shape[1:])))
    first = np.concatenate(([0], np.cumsum(counts)))
    tip[first], quat[first] = tip0, quat0      # the keys themselves exactly
    return KeyPoses(tip, quat, joints, keys.tcp, kinematics=keys.kinematics, program=None)


def _slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    dot = np.clip(np.sum(q0 * q1, axis=1), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-9
    sin = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / sin)
    b = np.where(small, t, np.sin(t * theta) / sin)
    q = a[:, None] * q0 + b[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)
