"""Compiled loop of the key reduction (``reduce.kept_keys``): Douglas-Peucker in the synchronized metric.

The numpy formulas of ``reduce.synchronized_excess`` (``arc_coordinates`` then ``segment_distance`` in R^5)
and ``reduce._pair_excess`` evaluated key by key in one compiled pass instead of a few dozen numpy calls per
stretch: the impeller's runs made 12,000 such calls per interpolator.  The arithmetic is the formulas' own,
written out per key (sums left to right, as numpy sums three or five terms); ``tests/test_jit_reduce.py`` holds
the kept keys against the numpy loop this replaced.  What numpy's ``nan_to_num(e, nan=inf)`` does is kept too:
a NaN distance is +inf, an infinite one the largest double, so a NaN wins the arg-max over an inf.
"""

from __future__ import annotations

import numpy as np

from ..jit import inline_kernel, kernel

_BIG = np.finfo(np.float64).max


@inline_kernel
def _as_excess(value):
    """``np.nan_to_num(value, nan=np.inf)``: NaN -> inf, +-inf -> +-largest double."""
    if value != value:
        return np.inf
    if value == np.inf:
        return _BIG
    if value == -np.inf:
        return -_BIG
    return value


@inline_kernel
def _excess(tip, ori, inv_mm, inv_rad, k, a, b):
    """``synchronized_excess`` of key k from the straight motion from key a to key b, as ``nan_to_num``'d."""
    d = ori.shape[1]
    ab = 0.0
    for c in range(d):
        ab += ori[a, c] * ori[b, c]
    ab = min(max(ab, -1.0), 1.0)
    n2 = 0.0
    for c in range(d):
        e = ori[b, c] - ab * ori[a, c]
        n2 += e * e
    n2 = np.sqrt(n2)
    x1 = 0.0
    for c in range(d):
        x1 += ori[k, c] * ori[a, c]
    if n2 <= 1e-15:
        along = 0.0
        r = 0.0
        for c in range(d):
            e = ori[k, c] - x1 * ori[a, c]
            r += e * e
        off = np.arctan2(np.sqrt(r), x1)
        theta = 0.0
    else:
        x2 = 0.0
        for c in range(d):
            x2 += ori[k, c] * ((ori[b, c] - ab * ori[a, c]) / n2)
        onto = np.hypot(x1, x2)
        along = np.arctan2(x2, x1)
        off = np.arctan2(np.sqrt(max(0.0, 1.0 - onto * onto)), onto)
        theta = np.arctan2(n2, ab)
    s_mm, s_rad = inv_mm[k], inv_rad[k]
    # R^5: y = (tip_k, along, off), start = (tip_a, 0, 0), end = (tip_b, theta, 0), tips times s_mm, angles s_rad
    y = np.empty(5)
    start = np.empty(5)
    dv = np.empty(5)
    for c in range(3):
        y[c] = tip[k, c] * s_mm
        start[c] = tip[a, c] * s_mm
        dv[c] = tip[b, c] * s_mm - start[c]
    y[3], y[4] = along * s_rad, off * s_rad
    start[3] = start[4] = 0.0
    dv[3], dv[4] = theta * s_rad - 0.0, 0.0 - 0.0
    dd = 0.0
    dot = 0.0
    for c in range(5):
        dd += dv[c] * dv[c]
    for c in range(5):
        dot += (y[c] - start[c]) * dv[c]
    t = min(max(dot / (dd if dd > 0 else 1.0), 0.0), 1.0)
    r = 0.0
    for c in range(5):
        e = y[c] - (start[c] + t * dv[c])
        r += e * e
    return _as_excess(np.sqrt(r))


@inline_kernel
def _worst(tip, ori, inv_mm, inv_rad, a, b):
    """(index, excess) of the key of a+1 .. b-1 farthest from the motion a-b (the first of equal ones)."""
    worst = a + 1
    most = -np.inf
    for k in range(a + 1, b):
        e = _excess(tip, ori, inv_mm, inv_rad, k, a, b)
        if e > most:
            most = e
            worst = k
    return worst, most


@inline_kernel
def _pair_excess(tip, ori, inv_mm, inv_rad, k, other):
    """``reduce._pair_excess``: key k's distance from key ``other`` over its share of the tolerance."""
    r = 0.0
    for c in range(3):
        e = tip[k, c] - tip[other, c]
        r += e * e
    d_tip = np.sqrt(r) * inv_mm[k]
    d = ori.shape[1]
    dot = 0.0
    for c in range(d):
        dot += ori[k, c] * ori[other, c]
    r = 0.0
    for c in range(d):
        e = ori[k, c] - dot * ori[other, c]
        r += e * e
    d_ori = np.arctan2(np.sqrt(r), dot) * inv_rad[k]
    return _as_excess(d_ori if d_ori > d_tip else d_tip)


@kernel
def kept_keys_kernel(tip, ori, inv_mm, inv_rad, free):
    """(n,) bool: ``reduce.kept_keys``' two steps on keys ``tip`` (n, 3), unit ``ori`` (n, d), the inverse
    tolerance shares and the droppable keys ``free`` (n,) bool (module docstring)."""
    n = tip.shape[0]
    kept = np.zeros(n, dtype=np.bool_)
    stack_a = np.empty(n + 1, dtype=np.int64)
    stack_b = np.empty(n + 1, dtype=np.int64)
    i = -1
    for j in range(n):
        if free[j]:
            continue
        if i >= 0:
            kept[i] = kept[j] = True
            top = 0
            stack_a[0], stack_b[0] = i, j
            top = 1
            while top > 0:
                top -= 1
                a, b = stack_a[top], stack_b[top]
                if b - a < 2:
                    continue
                m, most = _worst(tip, ori, inv_mm, inv_rad, a, b)
                if most > 1.0:
                    kept[m] = True
                    stack_a[top], stack_b[top] = m, b
                    stack_a[top + 1], stack_b[top + 1] = a, m
                    top += 2
        i = j
    # a kept key within the share of a kept neighbour: left out where the stretch around it passes
    idx = np.flatnonzero(kept)
    count = idx.shape[0]
    pos = 1
    while pos < count - 1:
        prev, k, nxt = idx[pos - 1], idx[pos], idx[pos + 1]
        close = min(_pair_excess(tip, ori, inv_mm, inv_rad, k, prev), _pair_excess(tip, ori, inv_mm, inv_rad, k, nxt))
        passes = free[k] and close <= 1.0
        if passes:
            for q in range(prev + 1, nxt):
                if not _excess(tip, ori, inv_mm, inv_rad, q, prev, nxt) <= 1.0:
                    passes = False
                    break
        if passes:
            kept[k] = False
            idx[pos:count - 1] = idx[pos + 1:count]
            count -= 1
        else:
            pos += 1
    return kept
