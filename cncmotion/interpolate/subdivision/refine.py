"""Certified refinement: every key interval refined on a window of its own to the least level whose error
bound is within the tolerances (``subdivision`` module docstring, "Error bound").
"""

from __future__ import annotations

import numpy as np

from ...errors import MotionError
from ...geometry.quat import qmul
from .refine_kernels import _candidate_kernel
from .schemes import SIX_ACCEL, SIX_TANGENT, Scheme


_BATCH_FLOATS = 4_000_000  # window floats refined at once (about 32 MB)


def _refine_windows(win: np.ndarray, margin: int, level: int, start: np.ndarray, n: int, double: bool,
                    scheme: Scheme):
    """One round on a batch of windows (m, length, C); returns (windows, margin) at level + 1.

    Window r covers key interval start[r] plus ``margin`` level points beyond each end.  A round keeps
    the old points; new points computed from a window's outermost points are wrong (the window does not
    hold their neighbours), so the correct part shrinks by ``scheme.reach - 1`` old steps per side; it is cut
    to at most ``scheme.margin`` points beyond the interval (4-point: 3, Eq. 4.5 and the second differences of
    the bound need two; 6-point: 4, its derivative stencils and the bound's second differences need four).
    With ``double`` ends (4-point only), points beyond a true end are reset to the end point (the ghost of that
    round).
    """
    new = np.swapaxes(scheme.refine_open(np.swapaxes(win, 0, 1)), 0, 1)
    valid = 2 * margin - 2 * (scheme.reach - 1)
    keep = min(valid, scheme.margin)
    cut = 2 * margin - keep
    if cut:
        new = new[:, cut:new.shape[1] - cut]
    level += 1
    if double:
        _reset_double_ghosts(new, keep, level, start, n)
    return new, keep


def _reset_double_ghosts(win: np.ndarray, margin: int, level: int, start: np.ndarray, n: int) -> None:
    """Set window points beyond position 0 / n-1 to the end point (``double`` ends), in place."""
    steps = 1 << level
    length = win.shape[1]
    # index of position 0 and of position n-1 in each window
    zero = margin - start * steps
    last = margin + (n - 1 - start) * steps
    for r in np.nonzero(zero > 0)[0]:
        z = int(zero[r])
        win[r, :z] = win[r, z]
    for r in np.nonzero(last < length - 1)[0]:
        e = int(last[r])
        win[r, e + 1:] = win[r, e]


def _candidate(win, margin, level, start, n, double, scheme, key_accels, parts):
    """Level (level - 2) points with limit tangents and second derivatives, and the bounds of their Hermite curve.

    Returns (values, tangents, accels, bounds, key_accels): values (m, 2^k + 1, C) of the level-k points of
    each window's key interval (k = level - 2), tangents h m_j and accels h^2 a_j at them, bounds (m, parts, 3)
    the (e, rho, sigma) of each component part, key_accels (m, 2, C).  Tangents are Eq. 4.5 at the finer level,
    where every level-k vertex but a ``double`` end (tangent 0) is regular; second derivatives are the finer
    level's second differences (one-sided at a ``double`` end, where the limit's is unbounded).  At level 2 the
    second derivatives d2P/du^2 at the two keys are recorded (``key_accels``: the level-2 second differences /
    h^2), the same data for both intervals of a key, and every later level uses them, so the curve is C2 at
    the keys.  The 6-point scheme's tangents and second derivatives are its exact limit derivatives
    (``schemes.SIX_TANGENT``, ``SIX_ACCEL``) at the finer level.  One compiled pass over the windows
    (``_candidate_kernel``).
    """
    win = np.ascontiguousarray(win, dtype=float)
    m, _, dim = win.shape
    points = (1 << (level - 2)) + 1
    values, tangents, accels = (np.empty((m, points, dim)) for _ in range(3))
    first = key_accels is None
    key_accels = np.empty((m, 2, dim)) if first else np.ascontiguousarray(key_accels)
    bounds = np.empty((m, len(parts), 3))
    lo = np.array([sl.start for sl in parts], dtype=np.int64)
    hi = np.array([sl.stop for sl in parts], dtype=np.int64)
    _candidate_kernel(win, margin, level, scheme.w, double, np.ascontiguousarray(start, dtype=np.int64), n, first,
                      key_accels, lo, hi, values, tangents, accels, bounds, scheme.six, SIX_TANGENT, SIX_ACCEL,
                      scheme.bound_factor, scheme.d_reach)
    return values, tangents, accels, bounds, key_accels


def _pose_bounds(bounds, position):
    """Certified (tip mm, orientation deg) from the component bounds (module docstring)."""
    if position == "screw":
        (e_r, rho, _), (e_s, _, sigma) = bounds
    else:
        (e_p, _, _), (e_r, rho, _) = bounds
    ok = rho > e_r
    safe_rho = np.where(ok, rho, 1.0)
    deg = np.where(ok, np.degrees(2.0 * np.arcsin(np.minimum(e_r / safe_rho, 1.0))), np.inf)
    if position == "screw":
        gap = np.where(ok, rho - e_r, 1.0)
        mm = np.where(ok, 2.0 * (e_s / gap + sigma * e_r / (gap * safe_rho)), np.inf)
    else:
        mm = e_p
    return mm, deg


def _refine_spans(ext: np.ndarray, n: int, scheme: Scheme, double: bool, max_level: int, frames, parts, accept,
                  units=("",)):
    """Refine every key interval to its own level; returns per interval (level, values, tangents, bounds).

    ``ext`` holds the points with ``scheme.margin`` more beyond each end (``polygon.extended_polygon``).

    ``parts`` are the component slices bounded separately, ``accept(bounds)`` maps their
    (e, rho, sigma) triples to (done mask, error figures tuple) for a batch of intervals; ``units``
    label the figures in the error raised when ``max_level`` is not enough.
    """
    idx = np.arange(n - 1)
    margin = scheme.margin
    windows = np.stack([ext[i:i + 2 * margin + 2] for i in idx])      # positions i-margin .. i+1+margin
    if frames is not None:
        windows = _shift_frame(windows, -frames[:, None, :])
    result = {}
    stack = [(idx, windows, margin, 0, None)]
    while stack:
        spans, win, margin, level, key_acc = stack.pop()
        if level >= 2:
            values, tangents, accels, bounds, key_acc = _candidate(win, margin, level, spans, n, double, scheme,
                                                                   key_acc, parts)
            done, figures = accept([tuple(bounds[:, k, i] for i in range(3)) for k in range(len(parts))])
            for r in np.nonzero(done)[0]:
                result[int(spans[r])] = (level - 2, values[r].copy(), tangents[r].copy(),
                                         tuple(float(f[r]) for f in figures), accels[r].copy())
            todo = np.nonzero(~done)[0]
            if todo.size == 0:
                continue
            if level - 2 >= max_level:
                r = int(todo[0])
                shown = ", ".join(f"{f[r]:.3g}{unit}" for f, unit in zip(figures, units))
                raise MotionError(f"subdivision: key interval {int(spans[r])}..{int(spans[r]) + 1} is not within the "
                                  f"tolerance after max_level={max_level} rounds (bound {shown}); "
                                  "raise max_level or the tolerances")
            spans, win, key_acc = spans[todo], win[todo], key_acc[todo]
        per_batch = max(1, _BATCH_FLOATS // (2 * win.shape[1] * win.shape[2]))
        for lo in range(0, spans.size, per_batch):
            part, part_margin = _refine_windows(win[lo:lo + per_batch], margin, level, spans[lo:lo + per_batch],
                                                n, double, scheme)
            stack.append((spans[lo:lo + per_batch], part, part_margin, level + 1,
                          None if key_acc is None else key_acc[lo:lo + per_batch]))
    return [result[i] for i in range(n - 1)]


def _shift_frame(points: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Left-multiply homogeneous dual quaternions (..., 8) by the translation by ``offset`` (..., 3)."""
    offset = np.asarray(offset, dtype=float)
    pure = np.concatenate((offset, np.zeros(offset.shape[:-1] + (1,))), axis=-1)
    out = np.array(points, dtype=float, copy=True)
    out[..., 4:] = points[..., 4:] + 0.5 * qmul(pure, points[..., :4])
    return out
