"""Measures that hold one joint stream against another, as pure functions on arrays (figures: ``plots``).

Every stream is sampled at a fixed period: ``t_s`` (m,), ``joints`` (m, nj) in internal units (mm, rad).
Derivatives are backward differences at the period, exactly what a controller that consumes one sample
per servo tick sees: v_k = (x_k - x_{k-1}) / T, a = dv / T, j = da / T.  Figures and the table are in
output units (mm, deg) and seconds.

The measures (``stream_metrics``):

* ``cycle_time_s``: motion time, from the last sample still at the start pose to the first sample already at
  the final pose (a recorded stream's rest ticks at either end do not count).
* per joint: max |v|, |a|, |j| and their ratios to the machine's limits.
* junction jumps: per joint, the largest difference between the one-sided linear extrapolations of the
  sampled velocity (and acceleration) to a block change (``junction_jumps``).  A smooth motion has
  velocity jumps of the order jmax T^2; a corner passed without stopping, one of the order of the velocity.
* tool-tip deviation (mm, max and RMS over the samples of feed moves): distance of the realized tool tip
  from the programmed path (nearest point of the whole path; a spooled cncmotion run, measured a chunk at a
  time, of the path within ``reference_path.NEAR_BLOCKS`` blocks either side of the chunk's, at least: the
  whole path of a shorter program, ``stream_measures.measure_spool``): straight blocks are the chords between their
  end points, arcs (G2 / G3) the programmed arc cut into pieces within ``ARC_SAGITTA_MM`` of it
  (``reference_path``; the deviation so carries up to that much of the reference's own error).
* tool-axis deviation (deg, max over the samples of feed moves): angle of the realized tool axis from
  the programmed orientations' great-circle path (the arcs between consecutive key tool axes, along an arc
  block those at its pieces' ends; nearest point of the whole path).  Rapids (G0) do not cut and are left
  out of both.  Axis-linear motion (the linear interpolator, LinuxCNC) departs from the great circle by
  itself: its rotary axes move linearly, its tool axis does not follow the great-circle arc.
* both against the path tolerance in effect (``tolerance_ratios``): the largest deviation / tolerance of
  the sample's block (G64 P, the machine's default, 0 under G61), and the source line where it is.
* (``cncmotion compare`` adds, for its own streams, the largest angle between the interpolated
  orientation's tool axis and the one the joints realize: ``realized_axis_deviation_deg``.)
* feed: the program-axis speed (X Y Z path, or rotary deg/s for rotary-only blocks, LinuxCNC's feed rule)
  against the programmed F of the block being executed: max and mean of speed / F over the samples with a
  programmed feed.  Under G93 (inverse time) the block's feed is its length times F per minute: the length
  the time law gave the block on cncmotion's own (possibly smoothed) path, the chord's for a recorded stream.

Beside them, in modules of their own: the nearest-point searches the deviations are measured with
(``nearest_path``), the programmed path they are measured against (``reference_path``), and the per-block time
account (``block_time``): each motion block's programmed time (length / F, 1 / F under G93) against the time
its samples take, and the time lost.
"""

from __future__ import annotations

import numpy as np

from .differences import backward_differences
from .errors import CncMotionError
from .nearest_path import _angle, nearest_path_distance
from .reference_path import ARC_SAGITTA_MM, reference_path
from .units import DEG_PER_RAD


# A joint counts as moving when it changes by more than this (internal units) between samples.
REST_TOL = 1e-9


# ------------------------------------------------------------------------------------------------
# Joint-stream measures
# ------------------------------------------------------------------------------------------------

def motion_time_s(values: np.ndarray, period_s: float, tol: float = REST_TOL) -> float:
    """Time from the last sample at the start pose to the first sample at the final pose."""
    values = np.asarray(values, dtype=float)
    if values.shape[0] < 2:
        return 0.0
    off_start = np.flatnonzero(np.any(np.abs(values - values[0]) > tol, axis=1))
    off_end = np.flatnonzero(np.any(np.abs(values - values[-1]) > tol, axis=1))
    if not off_start.size:
        return 0.0
    k0 = off_start[0] - 1
    k1 = off_end[-1] + 1
    return float((k1 - k0) * period_s)


def _abs_max(x: np.ndarray, nj: int) -> np.ndarray:
    return np.max(np.abs(x), axis=0) if x.shape[0] else np.zeros(nj)


def joint_peaks(values: np.ndarray, period_s: float, vmax, amax, jmax) -> dict:
    """Per joint max |v|, |a|, |j| (units of ``values`` per s, s^2, s^3) and their ratios to the limits."""
    values = np.asarray(values, dtype=float)
    nj = values.shape[1]
    v, a, j = backward_differences(values, period_s)
    out = {}
    for name, d, limit in (("v", v, vmax), ("a", a, amax), ("j", j, jmax)):
        peak = _abs_max(d, nj)
        limit = np.broadcast_to(np.asarray(limit, dtype=float), (nj,))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(limit > 0, peak / limit, np.nan)
        out[f"{name}_max"] = peak
        out[f"{name}_ratio"] = ratio
    return out


def junction_samples(block: np.ndarray) -> np.ndarray:
    """Sample indices k where block[k] differs from block[k - 1] (the first sample of a new block)."""
    block = np.asarray(block)
    return np.flatnonzero(block[1:] != block[:-1]) + 1


def junction_jumps(values: np.ndarray, period_s: float, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest velocity and acceleration jumps (per joint) at block changes.

    The junction lies between samples k - 1 and k (``junction_samples``); its jump is measured at the middle
    of that interval, t* = t_k - T/2, as the difference of two one-sided linear extrapolations to t*: from
    the two last sampled values wholly before the junction and from the two first wholly after it (the
    backward differences that straddle the junction are left out).  The slope of each side is so removed:

    * a discontinuity shows in full wherever it falls between the samples;
    * velocity: where the acceleration is continuous and the jerk bounded by J, the jump measured is at most
      2 J T^2 (each side's extrapolation error is a second difference, J T^2); an acceleration step da at
      the junction adds at most |da| T / 2;
    * acceleration: where the jerk is bounded by J it is at most 6 J T (each side extrapolates 1.5 T from
      values 1 T apart: 3 J T), 0 where the jerk is constant on both sides.

    Junctions without both stencils inside the stream (within 3 samples of its ends, or 4 for the
    acceleration) are left out.  Blocks shorter than the stencil put neighbouring junctions in it; the
    measure then still says how far the motion is from smooth over those few samples.
    """
    values = np.asarray(values, dtype=float)
    nj = values.shape[1]
    v, a, _ = backward_differences(values, period_s)
    ks = junction_samples(block)
    # v[i] is centred at t_i + T/2: before the junction v[k-3] (t* - 2T), v[k-2] (t* - T); after v[k] (t* + T),
    # v[k+1] (t* + 2T).  a[i] is centred at t_{i+1}: a[k-4] (t* - 2.5T), a[k-3] (t* - 1.5T); a[k] (t* + 1.5T),
    # a[k+1] (t* + 2.5T).
    out = []
    for d, (b2, b1, f1, f2), reach in ((v, (-3, -2, 0, 1), 1.0), (a, (-4, -3, 0, 1), 1.5)):
        k = ks[(ks + b2 >= 0) & (ks + f2 < d.shape[0])]
        if not k.size:
            out.append(np.zeros(nj))
            continue
        before = d[k + b1] + reach * (d[k + b1] - d[k + b2])
        after = d[k + f1] - reach * (d[k + f2] - d[k + f1])
        out.append(np.max(np.abs(after - before), axis=0))
    return out[0], out[1]


# ------------------------------------------------------------------------------------------------
# Geometric deviations (the searches: nearest_path; the programmed path: reference_path)
# ------------------------------------------------------------------------------------------------

def tool_axis_deviation_deg(axis_a: np.ndarray, axis_b: np.ndarray) -> np.ndarray:
    """Angle (deg) between two tool axes sample by sample (any non-zero lengths)."""
    a = np.asarray(axis_a, dtype=float)
    b = np.asarray(axis_b, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return _angle(a, b) * DEG_PER_RAD


def realized_axis_deviation_deg(path_quat: np.ndarray, joints: np.ndarray, kinematics) -> np.ndarray:
    """Angle (deg) between the interpolated orientation's tool axis and the one the joints realize.

    Zero to rounding for an exact-axis inverse kinematics; for the dissertation's projection (Eqs.
    3.12-3.13) the interpolated quaternion is off the head's constraint manifold (DESIGN.md trap 4).
    """
    return np.degrees(kinematics.tool_axis_deviation(np.asarray(path_quat, dtype=float),
                                                     np.asarray(joints, dtype=float)))


def feed_ratio(speed: np.ndarray, feed_ref: np.ndarray) -> tuple[float, float]:
    """Max and mean of speed / F over the samples with a programmed F (finite, > 0); NaN if none."""
    speed = np.asarray(speed, dtype=float)
    feed_ref = np.asarray(feed_ref, dtype=float)
    ok = np.isfinite(feed_ref) & (feed_ref > 0)
    if not np.any(ok):
        return float("nan"), float("nan")
    r = speed[ok] / feed_ref[ok]
    return float(np.max(r)), float(np.mean(r))


def program_axis_speed(program_xyz: np.ndarray, rotary_deg: np.ndarray, period_s: float,
                       rotary_only: np.ndarray) -> np.ndarray:
    """Speed (m,) between samples k-1 and k, padded at k = 0: X Y Z mm/s, or rotary deg/s where
    ``rotary_only`` (m,) (LinuxCNC's feed rule: F is along X Y Z if they move, else in deg/min)."""
    xyz = np.linalg.norm(np.diff(program_xyz, axis=0), axis=1) / period_s
    rot = np.linalg.norm(np.diff(rotary_deg, axis=0), axis=1) / period_s
    speed = np.where(np.asarray(rotary_only)[1:], rot, xyz)
    return np.concatenate((speed[:1], speed)) if speed.size else np.zeros(program_xyz.shape[0])


def trajectory_path_deviation(blocks, machine, joints: np.ndarray, rows: np.ndarray) -> dict:
    """A trajectory's deviations from the programmed path (``reference_path``) over its feed samples, and against
    the tolerance in effect (``tolerance_ratios``): the same measures as the ``compare`` table's, of whole arrays.
    ``convert --report`` takes them from its spool a chunk of samples at a time against a window of the path
    (``stream_measures.measure_spool``), equal to these (tests/test_compare_windows.py).
    joints (m, nj) internal units; rows (m,): the program row of each sample."""
    tip_ref, axis_ref, _, sagitta = reference_path(blocks, machine)
    block = np.clip(np.searchsorted(blocks.row, rows), 0, max(blocks.n - 1, 0))
    feed = blocks.motion[block] != 0
    tip, quat = machine.kinematics.forward(np.asarray(joints, dtype=float)[feed])
    tip_dev, axis_dev, _ = path_deviations(tip, machine.kinematics.tool_axis(quat), tip_ref, axis_ref)
    return {"tip_dev_max_mm": float(np.max(tip_dev, initial=0.0)),
            "axis_dev_max_deg": float(np.max(axis_dev, initial=0.0)),
            **tolerance_ratios(tip_dev, axis_dev, block[feed], blocks.tolerance_mm, blocks.tolerance_deg, blocks.line),
            "reference_sagitta_mm": sagitta}


def stream_metrics(joints: np.ndarray, period_s: float, *, rotary, vmax, amax, jmax,
                   tip_mm: np.ndarray, tool_axis: np.ndarray, key_tip_mm: np.ndarray, key_axis: np.ndarray,
                   block: np.ndarray | None = None, feed_speed: np.ndarray | None = None,
                   feed_ref: np.ndarray | None = None, feed_move: np.ndarray | None = None,
                   segment_block: np.ndarray | None = None, tolerance: tuple | None = None) -> dict:
    """All measures of one sampled stream (see the module docstring), values in output units (mm, deg), of whole
    arrays.  ``compare`` measures its runs a chunk of samples at a time (``stream_measures.StreamMeasures``),
    which gives this dict, maxima exactly and sums to rounding (tests/test_compare_windows.py holds the two).

    joints (m, nj) internal units; rotary (nj,) bool; vmax/amax/jmax (nj,) internal units.  tip_mm and
    tool_axis (m, 3) as the joints realize them (forward kinematics); key_tip_mm, key_axis (n, 3): the
    programmed polyline and tool axes.  block (m,): block index per sample (junction jumps; None: the
    nearest polyline segment stands in).  feed_speed, feed_ref (m,): program-axis speed and programmed F
    in the same unit (mm/s or deg/s), NaN where no feed applies.  feed_move (m,) bool: the samples the
    deviations are taken over (feed moves; rapids do not cut), default all.  segment_block (n - 1,): the
    block of each segment of the key path (``reference_path``; default: segment i is block i).  tolerance:
    (tolerance_mm, tolerance_deg, line), each (nb,) per motion block (``block`` then indexes them): adds the
    deviations against the tolerance in effect (``tolerance_ratios``).
    """
    rotary = np.asarray(rotary, dtype=bool)
    scale = np.where(rotary, DEG_PER_RAD, 1.0)
    out_values = np.asarray(joints, dtype=float) * scale
    peaks = joint_peaks(out_values, period_s, np.asarray(vmax) * scale, np.asarray(amax) * scale,
                        np.asarray(jmax) * scale)
    tip_dev, axis_dev, segment = path_deviations(tip_mm, tool_axis, key_tip_mm, key_axis)
    if block is None:
        block = segment if segment_block is None else np.asarray(segment_block)[segment]
    block = np.asarray(block)
    measured = np.ones(tip_dev.shape[0], dtype=bool)
    if feed_move is not None and np.any(feed_move):
        measured = np.asarray(feed_move, dtype=bool)
        tip_dev, axis_dev = tip_dev[measured], axis_dev[measured]
    jump_v, jump_a = junction_jumps(out_values, period_s, block)
    metrics = {
        "samples": int(out_values.shape[0]),
        "cycle_time_s": motion_time_s(out_values, period_s),
        **{k: v.tolist() for k, v in peaks.items()},
        "junction_v_jump": jump_v.tolist(),
        "junction_a_jump": jump_a.tolist(),
        "tip_dev_max_mm": float(np.max(tip_dev)) if tip_dev.size else 0.0,
        "tip_dev_rms_mm": float(np.sqrt(np.mean(tip_dev ** 2))) if tip_dev.size else 0.0,
        "axis_dev_max_deg": float(np.max(axis_dev)) if axis_dev.size else 0.0,
    }
    if tolerance is not None:
        metrics.update(tolerance_ratios(tip_dev, axis_dev, block[measured], *tolerance))
    if feed_speed is not None and feed_ref is not None:
        fmax, fmean = feed_ratio(feed_speed, feed_ref)
        metrics["feed_max_ratio"] = fmax
        metrics["feed_mean_ratio"] = fmean
    return metrics


def path_deviations(tip_mm, tool_axis, key_tip_mm, key_axis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: the tool tip's distance (mm) from the programmed path, the tool axis's angle (deg) from the
    programmed orientations' great-circle path (nearest points of the whole paths, module docstring), and the
    segment of the key path nearest the tip."""
    tip_dev, segment = nearest_path_distance(tip_mm, key_tip_mm, return_segment=True)
    axis_dev = nearest_path_distance(_unit(tool_axis), _unit(key_axis), spherical=True) * DEG_PER_RAD
    return tip_dev, axis_dev, segment


# A tolerance of 0 (G61, G61.1: the exact path) is taken as the reference path's own resolution
# (ARC_SAGITTA_MM, and as many degrees), so that rounding shows as a small ratio, a real departure as a large one.
EXACT_PATH_FLOOR = ARC_SAGITTA_MM


def tolerance_ratios(tip_dev, axis_dev, block, tolerance_mm, tolerance_deg, line) -> dict:
    """The deviations against the path tolerance in effect: for the tip and for the tool axis, the largest of
    deviation / tolerance over the samples (``block`` (m,): each sample's motion block, indexing the per-block
    ``tolerance_mm``, ``tolerance_deg`` and source ``line``), the source line of that sample and the tolerance
    there (a 0 tolerance is taken as ``EXACT_PATH_FLOOR``).  A ratio above 1 is a motion that left the band."""
    block = np.asarray(block, dtype=np.int64)
    out = {}
    for name, dev, tol, unit in (("tip", tip_dev, tolerance_mm, "mm"), ("axis", axis_dev, tolerance_deg, "deg")):
        dev = np.asarray(dev, dtype=float)
        if not dev.size:
            out.update({f"{name}_tolerance_ratio": 0.0, f"{name}_worst_line": None, f"{name}_tolerance_{unit}": None})
            continue
        band = np.maximum(np.asarray(tol, dtype=float)[block], EXACT_PATH_FLOOR)
        ratio = dev / band
        k = int(np.argmax(ratio))
        out.update({f"{name}_tolerance_ratio": float(ratio[k]), f"{name}_worst_line": int(np.asarray(line)[block[k]]),
                    f"{name}_tolerance_{unit}": float(np.asarray(tol, dtype=float)[block[k]])})
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ------------------------------------------------------------------------------------------------
# The table
# ------------------------------------------------------------------------------------------------

def _fmt(x) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))                      # a source line
    x = float(x)
    if x == 0:
        return "0"
    if abs(x) >= 1e5 or abs(x) < 1e-3:
        return f"{x:.3e}"
    return f"{x:.4g}"


def metric_rows(joint_names, units) -> list[tuple[str, str, int | None]]:
    """(label, metric key, joint index or None) of every table row, in order."""
    rows = [("cycle time [s]", "cycle_time_s", None)]
    for i, (name, unit) in enumerate(zip(joint_names, units)):
        rows += [
            (f"{name} max|v| [{unit}/s]", "v_max", i), (f"{name} v/vmax", "v_ratio", i),
            (f"{name} max|a| [{unit}/s^2]", "a_max", i), (f"{name} a/amax", "a_ratio", i),
            (f"{name} max|j| [{unit}/s^3]", "j_max", i), (f"{name} j/jmax", "j_ratio", i),
            (f"{name} junction dv [{unit}/s]", "junction_v_jump", i),
            (f"{name} junction da [{unit}/s^2]", "junction_a_jump", i),
        ]
    rows += [
        ("tip deviation max [mm]", "tip_dev_max_mm", None),
        ("tip deviation RMS [mm]", "tip_dev_rms_mm", None),
        ("tool-axis deviation max [deg]", "axis_dev_max_deg", None),
        ("tip deviation/tolerance max", "tip_tolerance_ratio", None),
        ("  at line", "tip_worst_line", None),
        ("tool-axis deviation/tolerance max", "axis_tolerance_ratio", None),
        ("  at line", "axis_worst_line", None),
        ("IK tool-axis vs path max [deg]", "ik_axis_dev_max_deg", None),
        ("feed max speed/F", "feed_max_ratio", None),
        ("feed mean speed/F", "feed_mean_ratio", None),
    ]
    return rows


def format_table(columns: dict[str, dict], joint_names, units) -> str:
    """The comparison table: one row per measure, one column per stream (name -> ``stream_metrics``, or
    ``{"refused": message}`` for an interpolator that could not plan the program)."""
    rows = metric_rows(joint_names, units)
    names = list(columns)
    cells = []
    for row, (label, key, idx) in enumerate(rows):
        line = [label]
        for name in names:
            if columns[name].get("refused"):
                line.append("refused" if row == 0 else "-")     # the reason follows the table
                continue
            value = columns[name].get(key)
            if idx is not None and value is not None:
                value = value[idx]
            line.append(_fmt(value))
        cells.append(line)
    header = ["measure"] + names
    widths = [max(len(r[c]) for r in cells + [header]) for c in range(len(header))]
    lines = ["  ".join(h.ljust(w) if c == 0 else h.rjust(w) for c, (h, w) in enumerate(zip(header, widths)))]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append("  ".join(x.ljust(w) if c == 0 else x.rjust(w) for c, (x, w) in enumerate(zip(r, widths))))
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------
# Recorded streams (--against)
# ------------------------------------------------------------------------------------------------

def read_joint_stream(path: str, n_joints: int, period_s: float,
                      joint_names=None, units=None) -> tuple[np.ndarray, np.ndarray]:
    """Times (m,) s from 0 and joint values (m, n_joints) in output units (mm, deg) of a recorded stream.

    Read by ``cncmotion.emit.readers`` (any format cncmotion writes, LinuxCNC's recordings, halsampler text,
    CSV with or without header, NPY / NPZ); ``period_s`` is the period of a file that gives none (no
    metadata, no time column).  A stream whose metadata names other joints or units than ``joint_names`` /
    ``units`` is refused.
    """
    from .emit.readers import read_joint_stream as read_any

    values, layout, _ = read_any(path, n_joints=n_joints, joint_names=joint_names, default_period_s=period_s)
    layout.require_joints(joint_names, units)
    if values.shape[0] < 2:
        raise CncMotionError(f"{path}: a joint stream needs at least 2 samples (has {values.shape[0]})")
    return np.arange(values.shape[0]) * layout.period_s, values


def resample(t_s: np.ndarray, values: np.ndarray, period_s: float) -> np.ndarray:
    """Values linearly resampled at k * period_s from t_s[0] (for a stream recorded at another period)."""
    t_s = np.asarray(t_s, dtype=float)
    grid = t_s[0] + np.arange(int(np.floor((t_s[-1] - t_s[0]) / period_s + 1e-9)) + 1) * period_s
    return np.stack([np.interp(grid, t_s, values[:, i]) for i in range(values.shape[1])], axis=1)
