"""Modal values carried forward: each block takes the value of the last block at or before it that gives one.

``_carry`` / ``_carry_plan`` / ``_carry_into`` carry per-block values (as slices where the giving blocks form
few runs, else by ``np.repeat``); ``_resolve_ends`` carries the axis words into absolute end points (inch to mm,
G91 increments summed one by one as the interpreter does, ``_accumulate_incremental``).
"""

from __future__ import annotations

import numpy as np

from .word_blocks import _AXIS_LETTERS, _L


def _carry(rows, values, n, initial):
    """Per block (``n``): ``values[j]`` from block ``rows[j]`` (strictly ascending) until the next row
    given, ``initial`` before the first; the dtype of ``values``."""
    out = np.empty(n, dtype=values.dtype)
    _carry_into(out, _carry_plan(rows, n), values, initial)
    return out



def _resolve_ends(bl, present, incremental, scale=None, start=(0.0,) * 6):
    """Absolute end points (n, 6) and has_axis (bool (n,), the block has an axis word): each axis
    carried forward from ``start`` (0 at the program's start) from the blocks that give it; X Y Z times ``scale`` (mm per program unit)
    if given; G91 words add to the previous value.  Axes given in the same blocks (the usual 5-axis
    line) share one plan of the carry."""
    n = bl.n
    end = np.empty((n, 6))
    has_axis = np.zeros(n, dtype=bool)
    any_incremental = bool(incremental.any())
    rows_before = plan = None
    for a, ch in enumerate(_AXIS_LETTERS):
        if _L[ch] not in present:
            end[:, a] = start[a]
            continue
        rows, values = bl.blocks_and_values(_L[ch])
        if rows_before is None or not np.array_equal(rows, rows_before):
            has_axis[rows] = True
            rows_before, plan = rows, _carry_plan(rows, n)
        if scale is not None and a < 3:
            values = values * scale[rows]
        if any_incremental:
            inc = incremental[rows]
            if inc.any():
                values = _accumulate_incremental(values, inc, start=start[a])
        _carry_into(end[:, a], plan, values, start[a])
    return end, has_axis


_FEW_RUNS = 64


def _carry_plan(rows, n):
    """How :func:`_carry_into` carries values given in the blocks ``rows`` (strictly ascending) over
    ``n`` blocks: as slices if the rows form few runs of consecutive blocks, else by np.repeat."""
    if not len(rows):
        return []
    breaks = np.flatnonzero(rows[1:] - rows[:-1] != 1) + 1
    if len(breaks) >= _FEW_RUNS:
        return np.diff(rows, prepend=0, append=n)
    lo = [0] + breaks.tolist()
    hi = breaks.tolist() + [len(rows)]
    first = rows[lo].tolist()
    last = (rows[np.array(hi) - 1] + 1).tolist()
    return list(zip(lo, hi, first, last, first[1:] + [n]))  # (words j0:j1 give blocks r0:r1, held to r_next)


def _carry_into(out, plan, values, initial):
    """``out[b]`` = the value given in the last of the plan's rows <= b (``initial`` before the first)."""
    if isinstance(plan, np.ndarray):
        out[:] = _carry_runs(plan, values, initial)
        return
    if not plan:
        out[:] = initial
        return
    out[:plan[0][2]] = initial
    for j0, j1, r0, r1, r_next in plan:
        out[r0:r1] = values[j0:j1]
        out[r1:r_next] = values[j1 - 1]


def _carry_runs(runs, values, initial):
    return np.repeat(np.concatenate((np.array([initial], dtype=values.dtype), values)), runs)


def _accumulate_incremental(values, inc, long_run=32, start=0.0):
    """``cur = cur + v if inc else v`` over the words of one axis from ``cur = start``, summed one by one
    as the interpreter does (so sums round the same way), vectorized: a run from an absolute word (or
    the start) to the next is either summed by np.add.accumulate (sequential) or, if short, in
    lockstep with the other short runs (one numpy step per word of the longest short run)."""
    out = values.copy()
    if inc[0]:
        out[0] = start + out[0]  # (from 0: turns -0.0 into 0.0, as the interpreter's 0.0 + v)
    starts = np.flatnonzero(~inc)
    if inc[0]:
        starts = np.concatenate(([0], starts))
    length = np.diff(starts, append=len(out))
    long = length > long_run
    for lo, hi in zip(starts[long].tolist(), (starts + length)[long].tolist()):
        np.add.accumulate(out[lo:hi], out=out[lo:hi])
    pos, length = starts[~long], length[~long]
    for _ in range(1, int(length.max()) if len(length) else 0):
        keep = length > 1
        pos, length = pos[keep] + 1, length[keep] - 1
        out[pos] += out[pos - 1]
    return out
