"""Joint derivatives of a sampled stream by backward finite differences at the period, and their limit ratios.

What a controller sees of a stream is its samples x_k at t_k = k T; the differences ending at sample k use
samples k-3..k only (so a report can name the sample where a limit is broken)::

    v_k = (x_k - x_{k-1}) / T       a_k = (v_k - v_{k-1}) / T       j_k = (a_k - a_{k-1}) / T

evaluated as nested first differences (``np.diff``).  One module for every reader of a stream's derivatives:
the time law's measured check (``sample_limit_ratios``, chunked), the tests' and benchmarks' peak ratios
(``peak_limit_ratios``), the emitters' statistics (``emit.stats``, which scales ``nested_differences`` by
T^order in its own chunks), compare's peaks and figures (``backward_differences``) and the machine's demanded
rates (``velocity``).  Each keeps the order of its floating-point operations, so results are bit-identical to
the copies this module replaced.
"""

from __future__ import annotations

import numpy as np

CHECK_CHUNK = 65536         # stream samples ``sample_limit_ratios`` measures at once (the differences stay in cache)


def nested_differences(values: np.ndarray, axis: int = 0):
    """Yield (order, difference) for order 1, 2, 3: each the first difference of the one before along
    ``axis``, unscaled; stops early where a difference would be empty."""
    diff = values
    for order in (1, 2, 3):
        diff = np.diff(diff, axis=axis)
        if not diff.shape[axis]:
            return
        yield order, diff


def velocity(values: np.ndarray, period_s: float) -> np.ndarray:
    """Velocity (m-1, nj) of a sampled stream: v_k = (x_k - x_{k-1}) / T."""
    return np.diff(values, axis=0) / period_s


def backward_differences(values: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity (m-1, nj), acceleration (m-2, nj) and jerk (m-3, nj) of a sampled stream."""
    values = np.asarray(values, dtype=float)
    v = velocity(values, period_s)
    a = np.diff(v, axis=0) / period_s
    j = np.diff(a, axis=0) / period_s
    return v, a, j


def peak_limit_ratios(joints: np.ndarray, period_s: float, vmax, amax, jmax):
    """Max |v|/vmax, |a|/amax, |j|/jmax over the stream, each (nj,) (zeros where the stream is too short)."""
    v, a, j = backward_differences(joints, period_s)
    peak = lambda d, lim: (np.max(np.abs(d), axis=0) / lim) if d.shape[0] else np.zeros(joints.shape[1])
    return peak(v, vmax), peak(a, amax), peak(j, jmax)


def sample_limit_ratios(joints: np.ndarray, period_s: float, vmax, amax, jmax) -> np.ndarray:
    """Per sample the worst ratio of |v|, |a|, |j| (finite differences at the period) to the limits.

    Returns (m,) ratios; the entry of sample k covers the differences that end at k.  Measured in chunks of
    ``CHECK_CHUNK`` samples, joint by joint (a difference times 1 / (limit T^order)).
    """
    m = joints.shape[0]
    out = np.zeros(m)
    if m < 2:
        return out
    period_s = float(period_s)
    scales = [1.0 / (np.asarray(lim, dtype=float) * period_s ** order)
              for order, lim in ((1, vmax), (2, amax), (3, jmax))]
    nj = joints.shape[1]
    for a in range(0, m, CHECK_CHUNK):
        lo = max(a - 3, 0)
        cols = np.ascontiguousarray(joints[lo:a + CHECK_CHUNK].T)        # (nj, n): differences in cache
        for order, d in nested_differences(cols, axis=1):
            worst = np.abs(d[0]) * scales[order - 1][0]
            for j in range(1, nj):
                np.maximum(worst, np.abs(d[j]) * scales[order - 1][j], out=worst)
            first = lo + order                         # stream index of worst[0]
            skip = max(a - first, 0) if a else 0       # rows before a were written by the chunk before
            seg = out[first + skip:first + worst.shape[0]]
            np.maximum(seg, worst[skip:], out=seg)
    return out
