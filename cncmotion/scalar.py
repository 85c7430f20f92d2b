"""Scalar formulas for the per-sample loops of compiled kernels (``cncmotion.jit``), in one place.

Each is one element of a numpy array operation, written for numba's ``inline="always"`` so that a kernel
calling it costs no call: ``min_nan`` / ``max_nan`` / ``clip_nan`` are ``np.minimum`` / ``np.maximum`` /
``np.clip`` of two floats (NaN when an operand is, as numpy), ``widen`` the running (min, max) of
``np.min`` / ``np.max``; ``cross3`` the cross product of two 3-vectors and ``vec_mul_conj1`` the vector part of
the quaternion product a b* (``geometry.dualvel.vec_mul_conj`` of one pair).  Results are term for term
those of the array forms (IEEE arithmetic, no fastmath), which the kernels' tests rely on.
"""

from __future__ import annotations

from .jit import inline_kernel


@inline_kernel
def min_nan(a, b):
    """np.minimum of two floats (nan if either is)."""
    return a if (a < b or a != a) else b


@inline_kernel
def max_nan(a, b):
    """np.maximum of two floats (nan if either is)."""
    return a if (a > b or a != a) else b


@inline_kernel
def clip_nan(x, lo, hi):
    """np.clip(x, lo, hi) for one value (nan stays nan)."""
    if x != x:
        return x
    x = x if x >= lo else lo
    return x if x <= hi else hi


@inline_kernel
def widen(x, u_min, u_max):
    """(u_min, u_max) widened to x, as np.min and np.max (nan once any value is nan)."""
    return (x if x < u_min or x != x else u_min), (x if x > u_max or x != x else u_max)


@inline_kernel
def cross3(a0, a1, a2, b0, b1, b2):
    """a x b of two 3-vectors given as components."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@inline_kernel
def vec_mul_conj1(ax, ay, az, aw, bx, by, bz, bw):
    """``dualvel.vec_mul_conj`` of one pair: the vector part of a b*, b_w a_v - a_w b_v - a_v x b_v."""
    cx, cy, cz = cross3(ax, ay, az, bx, by, bz)
    return bw * ax - aw * bx - cx, bw * ay - aw * by - cy, bw * az - aw * bz - cz
