"""Per-joint velocity, acceleration and jerk of a sampled stream, by finite differences at the period.

What a controller sees of a stream is its samples x_k at t_k = k T; the stencils are backward
differences ending at sample k (the value at index k uses samples k-3..k only, so a report can name
the sample where a limit is broken)::

    v_k = (x_k - x_{k-1}) / T                                   k >= 1
    a_k = ((x_k - x_{k-1}) - (x_{k-1} - x_{k-2})) / T^2         k >= 2   (= x_k - 2 x_{k-1} + x_{k-2})
    j_k = (d2_k - d2_{k-1}) / T^3                               k >= 3   (= x_k - 3 x_{k-1} + 3 x_{k-2} - x_{k-3})

with d2 the second difference; they are evaluated as nested first differences (``np.diff``, by
``differences.nested_differences``, scaled here by T^order), the same
operations in the same order whether the stream comes whole or in chunks, so chunked results are
bit-identical.  v_k, a_k, j_k approximate the derivatives at t_k - T/2, t_k - T and t_k - 3T/2: for
a smooth motion a_k and j_k differ from the exact derivatives by O(T) (a cubic x = c t^3 gives
a_k = 6 c (t_k - T) and j_k = 6 c exactly).

A sample is over a limit when |value| > limit * (1 + rtol); ``rtol`` (default 1e-3) absorbs the rounding
of the time law's own limits.  Limits are in the stream's output units (mm, deg and /s, /s^2, /s^3); a
limit that is None, inf or <= 0 is not checked (ratio and count None).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..differences import nested_differences
from ..errors import OutputError

_ORDERS = (("v", 1), ("a", 2), ("j", 3))


class JointStatsAccumulator:
    """``joint_stats`` over a stream given in consecutive chunks (the last 3 samples carry over).

    ``update(chunk)`` with chunks of shape (k, n_joints), any k >= 0; ``result()`` at any time gives
    the statistics of everything seen so far, identical to ``joint_stats`` on the concatenation.
    """

    def __init__(self, period_s: float, vmax=None, amax=None, jmax=None, *, rtol: float = 1e-3,
                 joint_names: Sequence[str] | None = None, n_joints: int | None = None):
        if not (np.isfinite(period_s) and period_s > 0):
            raise OutputError(f"period_s must be > 0 and finite (got {period_s!r})")
        if not (np.isfinite(rtol) and rtol >= 0):
            raise OutputError(f"rtol must be >= 0 (got {rtol!r})")
        self.period_s = float(period_s)
        self.rtol = float(rtol)
        self._raw_limits = {"v": vmax, "a": amax, "j": jmax}
        self._names = tuple(joint_names) if joint_names is not None else None
        self._nj = n_joints if n_joints is not None else (len(self._names) if self._names is not None else None)
        self._carry = None          # last <= 3 samples, (c, nj)
        self._count = 0             # samples seen
        self._ready = False
        if self._nj is not None:
            self._setup(self._nj)

    def _setup(self, nj: int) -> None:
        if self._names is not None and len(self._names) != nj:
            raise OutputError(f"{len(self._names)} joint names for {nj} joint columns")
        self._nj = nj
        self._limits = {q: _limit_array(lim, nj, q) for q, lim in self._raw_limits.items()}
        self._max = {q: np.full(nj, -1.0) for q, _ in _ORDERS}      # -1: no stencil seen yet
        self._argmax = {q: np.full(nj, -1, dtype=np.int64) for q, _ in _ORDERS}
        self._over = {q: np.zeros(nj, dtype=np.int64) for q, _ in _ORDERS}
        self._pos_min = np.full(nj, np.inf)
        self._pos_max = np.full(nj, -np.inf)
        self._argpos_min = np.full(nj, -1, dtype=np.int64)
        self._argpos_max = np.full(nj, -1, dtype=np.int64)
        self._carry = np.zeros((0, nj))
        self._ready = True

    def update(self, chunk) -> None:
        chunk = np.asarray(chunk, dtype=np.float64)
        if chunk.ndim != 2:
            raise OutputError(f"joint values must be 2-D (samples, joints); got shape {chunk.shape}")
        if not self._ready:
            self._setup(chunk.shape[1])
        if chunk.shape[1] != self._nj:
            named = f" ({len(self._names)} joint names)" if self._names is not None else ""
            raise OutputError(f"joint values have {chunk.shape[1]} columns; expected {self._nj}{named}")
        if chunk.shape[0] == 0:
            return
        if not np.isfinite(chunk).all():
            k, j = np.argwhere(~np.isfinite(chunk))[0]
            raise OutputError(f"joint value {chunk[k, j]!r} at sample {self._count + k} is not finite")
        ext = np.concatenate((self._carry, chunk)).T.copy()   # (nj, samples): reductions run contiguous
        self._update_positions(ext[:, self._carry.shape[0]:])
        first_global = self._count - self._carry.shape[0]     # global index of ext[:, 0]
        new_from = self._carry.shape[0]                        # ext index of the first new sample
        rows = np.arange(self._nj)
        for (q, _), (order, diff) in zip(_ORDERS, nested_differences(ext, axis=1)):
            # diff[:, i] ends at ext index i + order
            # Differences ending at a new sample: ext index >= new_from, i.e. i >= new_from - order.
            start = max(0, new_from - order)
            deriv = np.abs(diff[:, start:] / self.period_s ** order)
            if deriv.shape[1] == 0:
                continue
            local = np.argmax(deriv, axis=1)
            peak = deriv[rows, local]
            better = peak > self._max[q]
            self._max[q] = np.where(better, peak, self._max[q])
            self._argmax[q] = np.where(better, first_global + start + local + order, self._argmax[q])
            limit = self._limits[q]
            checked = np.isfinite(limit)
            if checked.any():
                over = deriv > np.where(checked, limit * (1.0 + self.rtol), np.inf)[:, None]
                self._over[q] += np.count_nonzero(over, axis=1)
        self._count += chunk.shape[0]
        self._carry = ext[:, -3:].T.copy()

    def _update_positions(self, new: np.ndarray) -> None:
        """Extremes of the new samples (nj, k) and the index of their first occurrence."""
        rows = np.arange(self._nj)
        low, high = np.argmin(new, axis=1), np.argmax(new, axis=1)
        low_value, high_value = new[rows, low], new[rows, high]
        lower, higher = low_value < self._pos_min, high_value > self._pos_max
        self._argpos_min = np.where(lower, self._count + low, self._argpos_min)
        self._argpos_max = np.where(higher, self._count + high, self._argpos_max)
        self._pos_min = np.where(lower, low_value, self._pos_min)
        self._pos_max = np.where(higher, high_value, self._pos_max)

    def result(self) -> dict:
        """{joint name: {...}} with, for q in v, a, j: ``max_q`` (max |q|), ``argmax_q`` (sample index of
        its first occurrence, None if the stream is too short), ``limit_q``, ``ratio_q`` = max/limit and
        ``over_q`` (samples over limit * (1 + rtol)); plus ``pos_min``, ``pos_max`` and the sample indices of their
        first occurrence ``argpos_min``, ``argpos_max``, ``samples``, ``rtol``.
        Plain Python numbers (JSON-serializable); limits not checked give None."""
        if not self._ready:
            raise OutputError("no joint values given: the number of joints is unknown")
        names = self._names if self._names is not None else tuple(f"j{i}" for i in range(self._nj))
        out = {}
        for i, name in enumerate(names):
            d = {"samples": int(self._count), "rtol": self.rtol,
                 "pos_min": float(self._pos_min[i]) if self._count else None,
                 "pos_max": float(self._pos_max[i]) if self._count else None,
                 "argpos_min": int(self._argpos_min[i]) if self._count else None,
                 "argpos_max": int(self._argpos_max[i]) if self._count else None}
            for q, _ in _ORDERS:
                limit = self._limits[q][i]
                index = int(self._argmax[q][i])
                d[f"max_{q}"] = max(0.0, float(self._max[q][i]))
                d[f"argmax_{q}"] = index if index >= 0 else None
                d[f"limit_{q}"] = float(limit) if np.isfinite(limit) else None
                d[f"ratio_{q}"] = d[f"max_{q}"] / float(limit) if np.isfinite(limit) else None
                d[f"over_{q}"] = int(self._over[q][i]) if np.isfinite(limit) else None
            out[name] = d
        return out


def joint_stats(values, period_s: float, vmax=None, amax=None, jmax=None, *, rtol: float = 1e-3,
                joint_names: Sequence[str] | None = None) -> dict:
    """Finite-difference statistics of ``values`` (samples, joints) at ``period_s`` (see the module doc).

    ``vmax``, ``amax``, ``jmax``: per-joint limits (n_joints,) or one number for all, in the output
    units of ``values``; None skips a check.  Keys of the result are ``joint_names`` (default
    ``j0``, ``j1``, ...).
    """
    values = np.asarray(values, dtype=np.float64)
    acc = JointStatsAccumulator(period_s, vmax, amax, jmax, rtol=rtol, joint_names=joint_names)
    acc.update(values)
    return acc.result()


def _limit_array(limit, nj: int, what: str) -> np.ndarray:
    """Limits as (nj,) floats, inf where not checked (None, inf, or <= 0)."""
    if limit is None:
        return np.full(nj, np.inf)
    arr = np.array(limit, dtype=np.float64, ndmin=1)
    if arr.shape == (1,):
        arr = np.full(nj, arr[0])
    if arr.shape != (nj,):
        raise OutputError(f"{what} limits have shape {arr.shape}; expected ({nj},) or one number")
    if np.isnan(arr).any():
        raise OutputError(f"{what} limits must not be NaN")
    return np.where(arr > 0, arr, np.inf)
