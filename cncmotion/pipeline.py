"""The whole conversion: part program + machine -> joint samples at the controller period.

    blocks = motion_blocks(program, machine)                 # what moves, where it must rest (segment)
    runs = split_runs(blocks, corner_deg, interpolator)      # stretches interpolated as one motion
    paths = [build(run_keys(blocks, machine, run)) ...]      # linear | biarc | subdivision -> Path
    law = plan_time_law(paths, blocks, machine)              # feed, limits, jerk, samples, measured check
    joints -> Machine.check_limits, Trajectory               # rotary joints unwrapped, in range

``plan_motion`` is that flow; everything else here is bookkeeping, and ``RollingMotion``: the blocks, checks and
paths of ``prepare_motion`` for a program handed in chunks of rows, a buffer at a time (``cncmotion.streaming``).  Consecutive runs given to the linear
interpolator are built as one ``LinearPath`` (it is block-local, so that is the same motion).  A smooth G93 run's
block ends are moved to the linear path's (``interpolate.g93_split``).
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import dataclass, field

import numpy as np

from .errors import KinematicsError, MotionError, PlanningError, located
from .parallel import ordered_map
from .interpolate import get_interpolator, validate_interpolator_options
from .interpolate.base import MEASURE_XYZ
from .interpolate.g93_split import linear_split_knots
from .interpolate.reduce import REDUCED_INTERPOLATORS, reduce_and_build
from .blocks.corners import reduced_runs
from .blocks.segment import (DEFAULT_CORNER_DEG, linear_path_cuts, motion_blocks, run_keys, split_long_linear,
                             split_runs, unconditional_cuts)
from .timelaw.limits import ResourceLimits, check_duration_bound
from .timelaw.measure import PathMeasure, call_chunked
from .timelaw.plan import plan_time_law


@contextlib.contextmanager
def located_in(filename: str):
    """A planner error raised inside names ``filename`` and its line: ``FILE:LINE:COL: error: WHAT``."""
    try:
        yield
    except PlanningError as exc:
        exc.locate(filename)
        raise


def _located(plan):
    @functools.wraps(plan)
    def plan_located(program, *args, **kwargs):
        with located_in(program.filename):
            return plan(program, *args, **kwargs)
    return plan_located


def no_motion_error() -> MotionError:
    return MotionError("the program has no motion", line=1, expected="a block that moves an axis (G0 G1 G2 G3)")


@_located
def plan_motion(program, machine, interpolator: str = "linear", options: dict | None = None, progress=None,
                corner_deg: float | None = None, limits: ResourceLimits | None = None) -> "Trajectory":
    """Trajectory of ``program`` on ``machine`` with the named interpolator (see the module docstring).

    ``options``: the interpolator's option dict (merged over the machine YAML's ``interpolation.<name>``).
    ``corner_deg``: run-splitting corner angle (default: the YAML's ``interpolation.corner_deg``, else 30).
    ``progress``: optional callable ``progress(stage: str, done: int, total: int)``.
    A refusal whose line is known is a PlanningError located in the program (``FILE:LINE:COL: error: WHAT``).
    ``limits``: the resource limits (``cncmotion.timelaw.limits``; default ``ResourceLimits()``).  Before anything is
    built, every block's programmed end must lie in the joints' ranges and the motion's duration bound within
    the limits; the grid and the samples are checked again before they are allocated.
    ``cncmotion.streaming`` plans the same motion a window at a time.
    """
    prepared = prepare_motion(program, machine, interpolator, options, corner_deg, limits)
    blocks = prepared.blocks
    measures, spans = build_measures(blocks, prepared.spans, prepared.span_names, machine, prepared.build,
                                     prepared.opts, progress)
    law = plan_time_law(measures, spans, blocks, machine, progress, limits=prepared.limits, filename=program.filename)
    _check_positions(law.joints, law.block, blocks, machine, program)
    return _trajectory(law, measures, blocks, machine, program, interpolator)


@dataclass
class PreparedMotion:
    """What ``plan_motion`` knows before any path is built: the interpolator and its validated options, the
    motion blocks (refused early where their ends leave the joints' ranges, a feed is too slow to follow or
    the duration bound passes the limits), and the paths to build as block ranges ``spans`` (``path_spans``)."""

    build: object
    opts: dict
    limits: ResourceLimits
    blocks: object
    spans: list
    span_names: list


def prepare_motion(program, machine, interpolator: str, options: dict | None, corner_deg: float | None,
                   limits: ResourceLimits | None) -> PreparedMotion:
    build, opts, limits, corner = prepare_options(machine, interpolator, options, corner_deg, limits)
    blocks = motion_blocks(program, machine)
    if blocks.n == 0:
        raise no_motion_error()
    _check_key_positions(blocks, machine, program)
    _check_feed_floor(blocks, program)
    check_duration_bound(program, blocks, machine, limits)
    runs = (reduced_runs(blocks, machine, corner, interpolator) if interpolator in REDUCED_INTERPOLATORS
            else split_runs(blocks, corner, interpolator))
    spans, names = path_spans(blocks, runs)
    return PreparedMotion(build=build, opts=opts, limits=limits, blocks=blocks, spans=spans, span_names=names)


def path_spans(blocks, runs, split_long: bool = True):
    """The block ranges [first, stop) of the paths to build and their interpolators: one per run, consecutive
    linear runs of one TCP state merged (the linear path is block-local, so that is the same motion), a very
    long linear path cut where its pieces are independent (``segment.split_long_linear``; ``split_long``
    False: not cut, as ``RollingMotion`` does it after joining the path before its buffer)."""
    spans = []
    names = []
    for f, s, name in zip(runs.first.tolist(), runs.stop.tolist(), runs.interpolator):
        if (spans and name == "linear" and names[-1] == "linear" and spans[-1][1] == f
                and blocks.tcp[f] == blocks.tcp[spans[-1][0]] and not _tcp_switch(blocks, f)):
            spans[-1] = (spans[-1][0], s)
        else:
            spans.append((f, s))
            names.append(name)
    return split_long_linear(spans, names, linear_path_cuts(blocks)) if split_long else (spans, names)


def build_measures(blocks, spans, names, machine, build, opts, progress):
    """One Path per span (``path_spans``), with its feed measures; returns (measures, spans).

    The spans are independent (every builder works on its own copy of the options: ``base.checked_options``),
    so they are built on ``parallel.workers()`` threads, the measures in the spans' order."""
    from .interpolate.linear import build_linear

    def one(i):
        (f, s), name = spans[i], names[i]
        keys = run_keys(blocks, machine, f, s)
        if name == "linear":
            path = build_linear(keys, {})
        elif name in REDUCED_INTERPOLATORS:        # CAM output within the path tolerance: interpolate/reduce.py
            path = reduce_and_build(build, keys, opts)
            path = linear_split_knots(path, keys, bool(np.all(blocks.feed_mode[f:s] == 93)))
        else:
            path = build(keys, opts)
        if len(path.knots) != s - f + 1:
            raise MotionError(f"interpolator {name!r} returned a path with {len(path.knots)} knots for "
                              f"{s - f + 1} key poses")
        return PathMeasure(path, blocks.measure[f:s], machine.kinematics, keys.joints[0], keys.tcp)

    measures = ordered_map(one, range(len(spans)))
    if progress:
        for i in range(len(spans)):
            if i % 256 == 0 or i == len(spans) - 1:
                progress("interpolate", i + 1, len(spans))
    return measures, spans


def _tcp_switch(blocks, b) -> bool:
    return b > 0 and bool(blocks.tcp[b] != blocks.tcp[b - 1])


def _check_key_positions(blocks, machine, program):
    """Refuse the first block whose programmed end puts a joint outside its range, before it is planned (a
    mistyped ``C599999`` or ``X1e8`` costs nothing)."""
    bad = machine.limit_violations(blocks.end_joints)
    if not bad.any():
        return
    b, j = (int(v) for v in np.argwhere(bad)[0])
    scale, unit = machine.output_scale[j], machine.output_units[j]
    value = blocks.end_joints[b, j] * scale
    if not np.isfinite(value):
        what = f"joint {machine.joint_names[j]} would be {value}"
    else:
        side, limit = (("below its minimum", machine.pos_min[j]) if value < machine.pos_min[j] * scale
                       else ("above its maximum", machine.pos_max[j]))
        what = f"joint {machine.joint_names[j]} would be {value:.6g} {unit}, {side} {limit * scale:.6g} {unit}"
    name = machine.joint_names[j]
    raise KinematicsError(located(program.filename, int(blocks.line[b]), f"the block ends outside machine "
                                  f"{machine.name}'s range: {what}", f"{name} within [{machine.pos_min[j] * scale:.6g}, "
                                  f"{machine.pos_max[j] * scale:.6g}] {unit}"))


def _check_feed_floor(blocks, program):
    """Refuse a feed move slower than the time law can follow: its profile never plans a speed below
    sqrt(profile.X_FLOOR) (1e-5 mm/s or deg/s: an interior standstill would take forever), so a feed below
    ten times that (``MIN_FEED_PER_S``, 0.006 mm/min) would be exceeded by the plan itself.  G93 moves are
    judged by their chord (straight G1 only: an arc's chord says nothing of its length)."""
    from .timelaw.profile import X_FLOOR
    least = 10.0 * np.sqrt(X_FLOOR)
    feed = blocks.feed / 60.0
    g93 = blocks.feed_mode == 93
    chord = np.where(blocks.measure == MEASURE_XYZ, np.linalg.norm(blocks.end[:, :3] - blocks.start[:, :3], axis=1),
                     np.linalg.norm(blocks.end[:, 3:] - blocks.start[:, 3:], axis=1))
    slow = (blocks.motion != 0) & np.where(g93, (blocks.motion == 1) & (chord * feed < least), feed < least)
    if slow.any():
        b = int(np.flatnonzero(slow)[0])
        unit = "mm" if blocks.measure[b] == MEASURE_XYZ else "deg"
        what = (f"G93 F{blocks.feed[b]:g} moves this block's {chord[b]:.6g} {unit} at {chord[b] * feed[b] * 60:.3g} "
                f"{unit}/min" if g93[b] else f"feed F{blocks.feed[b]:g} {unit}/min")
        raise MotionError(located(program.filename, int(blocks.line[b]), f"{what}, slower than the time law can "
                                  f"follow", f"a feed of at least {60 * least:g} {unit}/min"))


def _check_positions(joints, block, blocks, machine, program):
    try:
        machine.check_limits(joints)
    except KinematicsError as exc:
        b = int(block[exc.sample])
        line = int(blocks.line[b]) if b >= 0 else 0
        raise KinematicsError(str(exc), sample=exc.sample, line=line, expected=exc.expected) from None


@dataclass
class Trajectory:
    """Joint samples at the period and what they came from (docs/architecture.md, the output of the pipeline)."""

    period_s: float
    t_s: np.ndarray
    joints: np.ndarray
    block: np.ndarray            # program row (Program index) executed at each sample
    key_tip_mm: np.ndarray
    key_quat: np.ndarray
    key_joints: np.ndarray
    machine: object
    warnings: list = field(default_factory=list)
    u: np.ndarray | None = None           # path parameter of each sample
    path_index: np.ndarray | None = None  # which path (run) each sample is on
    paths: list = field(default_factory=list)
    line: np.ndarray | None = None        # source line of each sample's block
    interpolator: str = "linear"
    stats: dict = field(default_factory=dict)
    block_feed: np.ndarray | None = None  # feed the time law planned per motion block (mm/s or deg/s; under G93
                                          # the block's own path length times F per minute)
    _poses: tuple | None = field(default=None, repr=False)

    @property
    def tip_mm(self) -> np.ndarray:
        """The path's tool tip (m, 3) at each sample (mm, workpiece frame); evaluated on first use."""
        return self._path_poses()[0]

    @property
    def quat(self) -> np.ndarray:
        """The path's orientation (m, 4) at each sample (the interpolated one; the joints realize it exactly
        up to ``compare``'s 'IK tool-axis vs path'); evaluated on first use."""
        return self._path_poses()[1]

    def _path_poses(self):
        if self._poses is None:
            m = self.u.shape[0]
            tip = np.empty((m, 3))
            quat = np.empty((m, 4))
            for p in np.unique(self.path_index).tolist():
                sel = np.flatnonzero(self.path_index == p)
                tip[sel], quat[sel] = call_chunked(self.paths[p], self.u[sel])
            self._poses = (tip, quat)
        return self._poses

    def joints_out(self) -> np.ndarray:
        """Joints (m, nj) in output units (mm, deg)."""
        return self.machine.joints_to_output(self.joints)

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1]) if self.t_s.size else 0.0


def _trajectory(law, measures, blocks, machine, program, interpolator) -> Trajectory:
    m = law.u.shape[0]
    key_joints = np.vstack((blocks.start_joints[:1], blocks.end_joints))
    key_tip, key_quat = machine.kinematics.forward(key_joints)
    tcp_keys = np.concatenate((blocks.tcp[:1], blocks.tcp))
    key_pts = np.vstack((blocks.start[:1], blocks.end))
    key_tip = np.where(tcp_keys[:, None], key_pts[:, :3], key_tip)
    rows = blocks.row[law.block].astype(np.int32)
    return Trajectory(period_s=float(machine.period_s), t_s=np.arange(m) * float(machine.period_s),
                      joints=law.joints, block=rows, key_tip_mm=key_tip, key_quat=key_quat,
                      key_joints=key_joints, machine=machine, warnings=list(law.warnings), u=law.u,
                      path_index=law.path, paths=[pm.path for pm in measures], line=blocks.line[law.block],
                      interpolator=interpolator, stats=dict(law.stats), block_feed=law.block_feed)


# -- the program a chunk of rows at a time: motion blocks, checks and paths to build over a buffer of blocks -------

DEFAULT_CHUNK_ROWS = 32_768         # rows of a parsed Program handed to ``RollingMotion`` at a time


def program_chunks(program, rows: int | None = None):
    """The chunks of rows of a program read a chunk at a time (``gcode.ProgramChunks``: its ``chunks()``), or of
    a parsed ``Program`` (``program_row_chunks``)."""
    return program.chunks() if hasattr(program, "chunks") else program_row_chunks(program, rows)


def program_row_chunks(program, rows: int | None = None):
    """A parsed ``Program`` handed on ``rows`` rows at a time (``Program.rows``; default DEFAULT_CHUNK_ROWS,
    read at the call)."""
    rows = int(rows or DEFAULT_CHUNK_ROWS)
    n = program.n_blocks
    for a in range(0, max(n, 1), rows):
        yield program.rows(a, min(a + rows, n))


class RollingMotion:
    """``prepare_motion`` over a program handed in consecutive chunks of rows (``chunks``, Programs), holding the
    motion blocks of a buffer [base, top) only: ``extend_to(b)`` reads chunks until the paths to build
    (``spans``, global block numbers) are final up to block b (a linear path's blocks, all of any other
    path's) or the program ends; ``release(b)`` lets go of
    the blocks before the last rest at or before b.  The blocks, checks and paths are ``prepare_motion``'s:

    * the motion blocks of each chunk follow from the rows before it (``segment.MotionContext``);
    * the programmed ends, feed floor and duration bound are checked a chunk at a time (the duration bound on
      the running total), so a refusal comes when its chunk is read, and where two refusals of different kinds
      lie in different chunks the earlier chunk's is given (``prepare_motion`` gives them by kind);
    * runs are found over the buffer from its base, which is always a block every round of ``split_runs`` /
      ``reduced_runs`` cuts at (a rest, a G0/feed, TCP, G93/G94, measure or, smoothing, arc change); a path is
      final once its end lies before the junctions the next chunk could still change: the buffer's last block,
      and for ``reduced_runs`` the junctions within ``passable_corners``' band of it.  The band's polyline
      lengths are summed from the buffer's base, not from the program's start: a junction on the edge of its
      band could round the other way (not seen in the tests).

    Not bounded: a stretch without any such cut (see ``streaming``) is held whole."""

    def __init__(self, chunks, filename, machine, interpolator, options, corner_deg, limits):
        from .blocks.segment import MotionContext
        p = prepare_options(machine, interpolator, options, corner_deg, limits)
        self.build, self.opts, self.limits, self.corner = p
        self.interpolator, self.machine, self.filename = interpolator, machine, filename
        self.chunks = iter(chunks)
        self.context = MotionContext.at_start(machine)
        self.duration_s = 0.0
        self.exhausted = False
        self.base = 0                   # global number of the buffer's first block
        self.blocks = None              # their concatenation
        self.spans, self.span_names = [], []      # global; the first may begin before base (a linear path)
        self.seed = None                # (first, name, tcp at first, tcp of block base - 1) of the path before base
        self.base_cut = False           # a linear path may be cut at the junction before block base
        self.final = 0                  # paths are final up to this block
        self.stats = {"chunks": 0, "buffer_blocks_max": 0}

    @property
    def top(self) -> int:
        return self.base + (self.blocks.n if self.blocks is not None else 0)

    @property
    def n(self) -> int | None:
        """The program's motion blocks, once every chunk is read (else None)."""
        return self.top if self.exhausted else None

    def extend_to(self, block: int) -> None:
        while not self.exhausted and self.final < block:
            self._read_chunk()

    def _read_chunk(self) -> None:
        from .blocks.segment import motion_blocks_chunk
        chunk = next(self.chunks, None)
        if chunk is None:
            self.exhausted = True
            if self.top == 0:
                raise no_motion_error()
            self._concatenate([])
            self._find_spans()
            return
        first_row = self.context.row0
        blocks, self.context = motion_blocks_chunk(chunk, self.machine, self.context)
        self.stats["chunks"] += 1
        if blocks.n:
            _check_key_positions(blocks, self.machine, chunk)
            _check_feed_floor(blocks, chunk)
        self.duration_s = check_duration_bound(chunk, blocks, self.machine, self.limits, first_row, self.duration_s)
        if blocks.n:
            self._concatenate([blocks])
            self._find_spans()

    def _concatenate(self, more) -> None:
        from dataclasses import fields, replace
        parts = ([self.blocks] if self.blocks is not None else []) + more
        first = parts[0]
        whole = {f.name: np.concatenate([getattr(b, f.name) for b in parts]) for f in fields(first)
                 if isinstance(getattr(first, f.name), np.ndarray) and f.name != "initial_joints"}
        self.blocks = replace(first, **whole, dwell_after_s=self.context.dwell_after_s if self.exhausted else 0.0)
        self.stats["buffer_blocks_max"] = max(self.stats["buffer_blocks_max"], self.blocks.n)

    def _find_spans(self) -> None:
        blocks = self.blocks
        runs = (reduced_runs(blocks, self.machine, self.corner, self.interpolator)
                if self.interpolator in REDUCED_INTERPOLATORS else split_runs(blocks, self.corner, self.interpolator))
        spans, names = path_spans(blocks, runs, split_long=False)
        spans = [(f + self.base, s + self.base) for f, s in spans]
        if self.seed is not None:
            f0, name0, tcp0, tcp_before = self.seed
            if (names[0] == "linear" and name0 == "linear" and bool(blocks.tcp[0]) == tcp0
                    and bool(blocks.tcp[0]) == tcp_before):
                spans[0] = (f0, spans[0][1])
            else:
                spans.insert(0, (f0, self.base))
                names.insert(0, name0)
        cuts = linear_path_cuts(blocks)
        cuts[0] = self.base_cut         # the junction at base: known while the block before it was held
        spans, names = split_long_linear(spans, names, cuts, self.base)
        self.spans, self.span_names = spans, list(names)
        if self.exhausted:
            self.final = self.top
            return
        limit = self.top - 1            # junctions from here on may change with the next chunk
        if self.interpolator in REDUCED_INTERPOLATORS:
            limit = min(limit, self._band_limit())
        # the paths' partition of [base, limit) is final; a window may end inside a linear path (it is
        # block-local) but must hold the whole of any other
        k = max(int(np.searchsorted([f for f, _ in spans], limit, side="right")) - 1, 0)
        self.final = max(limit if names[k] == "linear" else spans[k][0], self.base)

    def _band_limit(self) -> int:
        """The first junction within ``passable_corners``' widest band of the buffer's end (its keys' polyline)."""
        from .interpolate.reduce import BAND_FACTOR
        b = self.blocks
        step = np.linalg.norm(b.end[:, :3] - b.start[:, :3], axis=1)
        band = BAND_FACTOR * float(np.max(b.tolerance_mm)) if b.n else 0.0
        from_end = np.cumsum(step[::-1])[::-1]            # polyline length from each block's start to the end
        inside = np.flatnonzero(from_end <= 2.0 * band + 1e-9)
        return self.base + (int(inside[0]) - 1 if inside.size else b.n - 1)

    def release(self, block: int) -> None:
        """Let go of the blocks before the last block at or before ``block`` where every round of the runs cuts
        (``segment.unconditional_cuts``)."""
        if self.blocks is None or block <= self.base:
            return
        b = self.blocks
        lo, hi = 1, min(block, self.top) - self.base + 1
        if hi <= lo:
            return
        at = np.flatnonzero(unconditional_cuts(b, self.interpolator, lo, hi))
        if not at.size:
            return
        cut = lo + int(at[-1])          # buffer index of the new base
        new_base = self.base + cut
        k = int(np.searchsorted([s for _, s in self.spans], new_base, side="left"))   # the path of block new_base - 1
        f0, _ = self.spans[k]
        self.seed = (f0, self.span_names[k], bool(self.tcp_at(f0)), bool(b.tcp[cut - 1]))
        self.base_cut = bool(linear_path_cuts(b.window(cut - 1, cut + 1))[1])
        self.blocks = b.window(cut, b.n)
        self.base = new_base
        self._find_spans()

    def tcp_at(self, block: int) -> bool:
        if block >= self.base:
            return bool(self.blocks.tcp[block - self.base])
        return self.seed[2]

    def window(self, b0: int, b1: int):
        """Blocks [b0, b1) (global numbers) as MotionBlocks of their own (``MotionBlocks.window``)."""
        return self.blocks.window(b0 - self.base, b1 - self.base)

    def column(self, name: str, blocks):
        """A MotionBlocks column at global block numbers ``blocks``."""
        return getattr(self.blocks, name)[np.asarray(blocks) - self.base]


def prepare_options(machine, interpolator: str, options: dict | None, corner_deg: float | None,
                    limits: ResourceLimits | None):
    """The interpolator's builder and validated options, the resource limits and the corner angle of a run."""
    build = get_interpolator(interpolator)
    opts = validate_interpolator_options(interpolator, {**dict(machine.interpolation.get(interpolator) or {}),
                                                        **dict(options or {})})     # once per program
    corner = float(corner_deg if corner_deg is not None else machine.interpolation.get("corner_deg", DEFAULT_CORNER_DEG))
    return build, opts, limits or ResourceLimits(), corner
