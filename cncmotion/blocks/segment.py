"""From a parsed program to motion blocks and runs: what moves, where the machine must rest, what is smoothed.

``motion_blocks`` keeps the blocks that move (a G0-G3 whose end differs from its start, or a full-circle
arc) as columnar arrays: start and end in program axes, the joints there, the feed measure of LinuxCNC's rule
(X Y Z path length when any of X Y Z moves, else rotary degrees), and the events that force the machine to
rest before the block: program start, dwell G4 (its seconds), stops M0 M1 M2 M30 M60 (after their block's
motion), tool change M6, any other M-code, and a TCP switch.  After a TCP switch the block starts where the
joints physically are, expressed in the new coordinates (what LinuxCNC's M428/M429 remaps do).

``split_runs`` cuts the motion blocks into runs (one interpolated motion each) at those rests and at G0/feed
changes, TCP switches, G93/G94 changes and corners sharper than ``corner_deg`` between the X Y Z tangents
(program axis space).  With a smoothing interpolator, rapids and arcs stay with the linear interpolator:
a rapid must stay the straight move its programmer checked for collisions, and an arc is already exact.
So does a run of one tool-tip (TCP) line block that moves X Y Z, with a path tolerance (tip and axis above 0; the
blocks the smooth interpolators reduce, ``interpolate.reduce``, and linear blends): a smooth curve through its
two keys moves the tip along their chord as the linear path does, and as a path of its own it rests at both ends,
where the linear path it joins (the linear runs beside it are one path, ``pipeline.path_spans``) blends the
corners within the tolerance as the linear interpolator does. On the impeller (xyzac-trt, 0.01 mm / 0.1 deg) the
one-block retract at line 3398 (F318 between a G1 F159 cut and the G0s) cost biarc and subdivision 16 + 11
samples (ms) over linear's at lines 3398-3399; as linear they take linear's time. Joint programs, rotary-only
blocks and G61 / tolerance 0 (the exact path; the seeds' examples, Tables 3.1 and 4.1) keep the smoothing
interpolator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MotionError
from ..interpolate.base import MEASURE_ROTARY, MEASURE_XYZ, KeyPoses
from ..interpolate.linear import LinearPath, program_axes

# corner_deg (machine YAML interpolation.corner_deg, --corner-deg) must satisfy low < corner_deg <= high:
# at 0 every junction that turns at all would be a stop.  The machine loader checks the same range, and
# both it and the pipeline (a machine built without the loader) take the default from here.
CORNER_DEG_RANGE = (0.0, 180.0)
DEFAULT_CORNER_DEG = 30.0

# The path tolerance: how far the motion may leave the programmed path, tool tip in mm and tool axis in deg.
# G64 P<mm> sets the tip's in the program; G64 without P, and the program start (LinuxCNC starts in G64), take
# the machine YAML's interpolation.tolerance_mm; the axis's is always the YAML's interpolation.tolerance_deg
# (G64 has no angle).  G61 and G61.1 mean the exact path: both are 0 there.
DEFAULT_TOLERANCE_MM = 0.01
DEFAULT_TOLERANCE_DEG = 0.1
TOLERANCE_MM_MAX = 10.0
TOLERANCE_DEG_MAX = 10.0

STOP_M_CODES = (0, 1, 2, 30, 60)
ZERO_MOVE = 1e-9          # mm / deg: a block whose end is this close to its start does not move


@dataclass(frozen=True, eq=False)
class MotionBlocks:
    """The blocks of a program that move, columnar (length nb), in program order."""

    row: np.ndarray            # int64 program row (Program index) of each block
    line: np.ndarray           # int32 source line
    motion: np.ndarray         # int8 0..3
    start: np.ndarray          # (nb, 6) program axes x y z mm a b c deg at the block start
    end: np.ndarray            # (nb, 6) at the block end
    arc_center: np.ndarray     # (nb, 3)
    plane: np.ndarray          # int16
    arc_turns: np.ndarray      # int32
    tcp: np.ndarray            # bool
    feed: np.ndarray           # F as programmed (mm/min, deg/min or 1/min under G93)
    feed_mode: np.ndarray      # int8 93 / 94
    measure: np.ndarray        # int8 MEASURE_XYZ / MEASURE_ROTARY
    rest_before: np.ndarray    # bool: the machine rests before this block's motion
    dwell_before_s: np.ndarray  # seconds held at rest before this block's motion
    start_joints: np.ndarray   # (nb, nj) internal units
    end_joints: np.ndarray     # (nb, nj)
    dwell_after_s: float       # dwell after the last motion
    initial_joints: np.ndarray  # (nj,) joints where the program starts
    tolerance_mm: np.ndarray   # path tolerance of the tool tip in effect for each block, mm (0: exact path)
    tolerance_deg: np.ndarray  # of the tool axis, deg (0: exact path)
    naive_tolerance_mm: np.ndarray  # G64 Q, LinuxCNC's naive-cam tolerance (tolerance_mm where no Q), mm

    @property
    def n(self) -> int:
        return int(self.row.shape[0])

    def window(self, b0: int, b1: int) -> "MotionBlocks":
        """Blocks [b0, b1) as MotionBlocks of their own, starting where block b0 starts (the dwell after the
        program's last motion only where the window ends the program)."""
        from dataclasses import fields, replace
        sliced = {f.name: getattr(self, f.name)[b0:b1] for f in fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray) and f.name != "initial_joints"}
        return replace(self, **sliced, initial_joints=self.start_joints[b0].copy(),
                       dwell_after_s=self.dwell_after_s if b1 == self.n else 0.0)


def _program_to_joints(machine, pts: np.ndarray, tcp: np.ndarray) -> np.ndarray:
    return machine.program_to_joints(pts, tcp)


def _joints_to_program(machine, joints: np.ndarray, tcp: bool, like: np.ndarray) -> np.ndarray:
    """Program axes (6,) naming the joint vector ``joints`` in TCP or joint coordinates; unused axes from ``like``."""
    pts = np.array(like, dtype=float, copy=True)
    cols = machine.program_columns
    pts[cols] = joints * machine.output_scale
    if tcp:
        tip, _ = machine.kinematics.forward(joints[None])
        pts[:3] = tip[0]
    return pts


def _controlled_points(program, machine, tcp_all):
    """End points and arc centres of the point the machine's axes move: the program's (tool tip) points,
    raised along Z by the G43 tool length in effect where TCP is off (``Program.extra['tool_length_mm']``,
    as LinuxCNC's trivial kinematics take it).  Under TCP the kinematics' own ``tool_length_mm`` places the
    tip, so a different G43 length there is refused."""
    tool = program.extra.get("tool_length_mm")
    if tool is None or not np.any(tool):
        return program.end, program.arc_center
    clash = np.flatnonzero(tcp_all & (np.abs(tool - machine.kinematics.tool_length_mm) > 1e-9)
                           & (program.motion >= 0)) if hasattr(machine.kinematics, "tool_length_mm") else \
        np.flatnonzero(tcp_all & (tool != 0) & (program.motion >= 0))
    if clash.size:
        b = int(clash[0])
        raise MotionError(f"{program.filename}:{int(program.line[b])}: the G43 tool length {tool[b]:g} mm is in effect "
                          "under TCP, where the machine's kinematics place the tool tip with their own "
                          "tool_length_mm; expected G49 before TCP, or the machine YAML's kinematics.tool_length_mm "
                          "set to the tool's length")
    shift = np.where(tcp_all, 0.0, tool)
    points = program.end.copy()
    points[:, 2] += shift
    centers = program.arc_center.copy()
    centers[:, 2] += shift
    return points, centers


def path_tolerances(program, machine, rows: np.ndarray, tolerance_mm: float | None = None,
                    tolerance_deg: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The path tolerances (tip mm, axis deg, naive-cam mm) in effect for the program rows ``rows``.

    G64 P / Q where the program gives them, else ``tolerance_mm`` / ``tolerance_deg`` (default: the machine
    YAML's ``interpolation.tolerance_mm`` / ``tolerance_deg``, else DEFAULT_TOLERANCE_MM / _DEG); 0 under G61
    and G61.1."""
    interp = getattr(machine, "interpolation", None) or {}
    tol_mm = float(tolerance_mm if tolerance_mm is not None else interp.get("tolerance_mm", DEFAULT_TOLERANCE_MM))
    tol_deg = float(tolerance_deg if tolerance_deg is not None else interp.get("tolerance_deg", DEFAULT_TOLERANCE_DEG))
    for value, name, high in ((tol_mm, "tolerance_mm", TOLERANCE_MM_MAX), (tol_deg, "tolerance_deg", TOLERANCE_DEG_MAX)):
        if not (0.0 <= value <= high):
            raise MotionError(f"path {name} must be in [0, {high:g}]; got {value:g}")
    blending = np.asarray(program.path_mode)[rows] == 640
    p = np.asarray(program.path_tolerance_mm, dtype=float)[rows]
    q = np.asarray(program.path_naive_tolerance_mm, dtype=float)[rows]
    tip = np.where(blending, np.where(np.isfinite(p), p, tol_mm), 0.0)
    naive = np.where(blending, np.where(np.isfinite(q), q, tip), 0.0)
    axis = np.where(blending, tol_deg, 0.0)
    return tip, axis, naive


@dataclass
class MotionContext:
    """What ``motion_blocks`` of a program's rows needs of the rows before them (``motion_blocks_chunk``): the
    point the last row left, the TCP state in effect, the running totals of the events and dwells over the rows
    before (``pre``, ``post``, ``dwell``) and their values at the last motion block (``*_mark``, as the whole
    program's differences of running totals take them), that block's end joints and TCP state, and the rows
    read so far (``row0``, where the next rows' numbers begin)."""

    prev_point: np.ndarray
    tcp: bool
    row0: int = 0
    pre: int = 0
    post: int = 0
    dwell: float = 0.0
    pre_mark: int = 0
    post_mark: int = 0
    dwell_mark: float = 0.0
    last_end_joints: np.ndarray | None = None
    last_tcp: bool = False

    @classmethod
    def at_start(cls, machine) -> "MotionContext":
        return cls(prev_point=np.zeros(6), tcp=bool(machine.tcp_default))

    @property
    def dwell_after_s(self) -> float:
        """The dwell after the last motion block so far (the program's, once its last rows are read)."""
        return float(self.dwell - self.dwell_mark)


def motion_blocks(program, machine, tolerance_mm: float | None = None,
                  tolerance_deg: float | None = None) -> MotionBlocks:
    """The moving blocks of ``program`` on ``machine`` with their rests, feed measures and path tolerances
    (module docstring; ``path_tolerances`` for the two overrides of the machine's default tolerances)."""
    context = MotionContext.at_start(machine)
    blocks, context = motion_blocks_chunk(program, machine, context, tolerance_mm, tolerance_deg)
    return replace_dwell_after(blocks, context.dwell_after_s)


def replace_dwell_after(blocks: MotionBlocks, dwell_after_s: float) -> MotionBlocks:
    from dataclasses import replace
    return replace(blocks, dwell_after_s=float(dwell_after_s))


def motion_blocks_chunk(program, machine, context: MotionContext, tolerance_mm: float | None = None,
                        tolerance_deg: float | None = None) -> tuple[MotionBlocks, MotionContext]:
    """``motion_blocks`` of the rows of ``program`` that follow the rows ``context`` describes (a program read a
    chunk of rows at a time): the blocks, their ``row`` numbered from ``context.row0``, and the context after
    them.  The blocks of consecutive chunks are the whole program's, value for value; ``dwell_after_s`` is 0
    (the program's is ``context.dwell_after_s`` after its last chunk)."""
    n = program.n_blocks
    first_ever = context.last_end_joints is None
    tcp_all = program.tcp_state(on_codes=machine.tcp_on_codes, off_codes=machine.tcp_off_codes,
                                initial=context.tcp)
    moving_code = program.motion >= 0
    points, arc_center = _controlled_points(program, machine, tcp_all)
    prev_end = np.vstack((np.asarray(context.prev_point, dtype=float)[None], points[:-1])) if n else np.zeros((0, 6))
    moved = np.any(np.abs(points - prev_end) > ZERO_MOVE, axis=1)
    is_arc = np.isin(program.motion, (2, 3))
    rows = np.flatnonzero(moving_code & (moved | is_arc))
    # events per program row: before the row's motion (dwell, M6, M-codes other than stops, TCP switch)
    # and after it (stops); running totals from the rows before (cum_x[i]: the total before row i)
    m_rows = np.asarray(program.m_block, dtype=np.int64)
    m_codes = np.asarray(program.m_code)
    pre = (program.dwell_s > 0) | program.tool_change | (program.tcp_code != 0)
    post = program.stop.copy()
    if m_rows.size:
        is_stop = np.isin(m_codes, STOP_M_CODES)
        pre[m_rows[~is_stop]] = True
        post[m_rows[is_stop]] = True
    cum_pre = context.pre + np.concatenate(([0], np.cumsum(pre)))
    cum_post = context.post + np.concatenate(([0], np.cumsum(post)))
    cum_dwell = np.cumsum(np.concatenate(([float(context.dwell)], program.dwell_s)))
    prev = np.concatenate(([-1], rows[:-1]))
    before = prev >= 0
    pre_mark = np.where(before, cum_pre[prev + 1], context.pre_mark)
    post_mark = np.where(before, cum_post[np.maximum(prev, 0)], context.post_mark)
    dwell_mark = np.where(before, cum_dwell[prev + 1], context.dwell_mark)
    events_pre = cum_pre[rows + 1] - pre_mark            # rows prev+1 .. r
    events_post = cum_post[rows] - post_mark             # rows prev .. r-1
    dwell_before = cum_dwell[rows + 1] - dwell_mark
    tcp = tcp_all[rows]
    tcp_changed = np.concatenate(([False if first_ever else bool(context.last_tcp) != bool(tcp[0])],
                                  tcp[1:] != tcp[:-1])) if rows.size else np.zeros(0, dtype=bool)
    rest_before = (events_pre > 0) | (events_post > 0) | tcp_changed
    if rows.size and first_ever:
        rest_before[0] = True

    end = points[rows]
    start = prev_end[rows].copy()
    end_joints = _program_to_joints(machine, end, tcp) if rows.size else np.zeros((0, machine.n_joints))
    if first_ever:
        initial_tcp = bool(tcp[0]) if rows.size else bool(machine.tcp_default)
        initial_pts = start[:1] if rows.size else np.zeros((1, 6))
        initial_joints = _program_to_joints(machine, initial_pts, np.array([initial_tcp]))[0]
    else:
        initial_joints = np.array(context.last_end_joints, dtype=float)
    start_joints = np.vstack((initial_joints[None], end_joints[:-1])) if rows.size else end_joints.copy()
    # a TCP switch keeps the joints where they are: re-express the start in the new coordinates
    for b in np.flatnonzero(tcp_changed):
        start[b] = _joints_to_program(machine, start_joints[b], bool(tcp[b]), start[b])

    xyz_moves = np.any(np.abs(end[:, :3] - start[:, :3]) > ZERO_MOVE, axis=1) | np.isin(program.motion[rows], (2, 3))
    measure = np.where(xyz_moves, MEASURE_XYZ, MEASURE_ROTARY).astype(np.int8)
    feed = program.feed[rows].astype(float)
    motion = program.motion[rows].astype(np.int8)
    bad_feed = (motion != 0) & ~(np.isfinite(feed) & (feed > 0))
    if bad_feed.any():
        b = int(np.flatnonzero(bad_feed)[0])
        what = "no feed rate F in effect" if not np.isfinite(feed[b]) else f"feed rate F{feed[b]:g} is not positive"
        mode = "an F word in this block (G93 inverse time)" if program.feed_mode[rows[b]] == 93 else "F > 0 before it"
        raise MotionError(f"{program.filename}:{int(program.line[rows[b]])}: {what} for this feed move; expected {mode}")
    tol_mm, tol_deg, naive_mm = path_tolerances(program, machine, rows, tolerance_mm, tolerance_deg)
    after = _context_after(context, program, points, tcp_all, cum_pre, cum_post, cum_dwell, rows, end_joints, tcp)
    return MotionBlocks(
        row=rows + context.row0, line=program.line[rows].astype(np.int32), motion=motion, start=start, end=end,
        arc_center=arc_center[rows], plane=program.plane[rows].astype(np.int16),
        arc_turns=program.arc_turns[rows].astype(np.int32), tcp=tcp, feed=feed,
        feed_mode=program.feed_mode[rows].astype(np.int8), measure=measure, rest_before=rest_before,
        dwell_before_s=dwell_before, start_joints=start_joints, end_joints=end_joints, dwell_after_s=0.0,
        initial_joints=initial_joints, tolerance_mm=tol_mm, tolerance_deg=tol_deg,
        naive_tolerance_mm=naive_mm), after


def _context_after(context, program, points, tcp_all, cum_pre, cum_post, cum_dwell, rows, end_joints, tcp):
    n = program.n_blocks
    after = MotionContext(prev_point=points[-1].copy() if n else np.array(context.prev_point, dtype=float),
                          tcp=bool(tcp_all[-1]) if n else context.tcp, row0=context.row0 + n,
                          pre=int(cum_pre[-1]), post=int(cum_post[-1]), dwell=float(cum_dwell[-1]),
                          pre_mark=context.pre_mark, post_mark=context.post_mark, dwell_mark=context.dwell_mark,
                          last_end_joints=context.last_end_joints, last_tcp=context.last_tcp)
    if rows.size:
        r = int(rows[-1])
        after.pre_mark, after.post_mark = int(cum_pre[r + 1]), int(cum_post[r])
        after.dwell_mark = float(cum_dwell[r + 1])
        after.last_end_joints, after.last_tcp = end_joints[-1].copy(), bool(tcp[-1])
    return after


def key_tolerances(blocks: MotionBlocks, first: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
    """Tolerances (tip mm, axis deg) at the key poses of blocks [first, stop): at an inner key the smaller of
    its two blocks', 0 at the run's ends (the motion starts and ends there exactly) and at an inner key where
    the machine rests or the feed changes its meaning (a rest before the next block, a G93/G94 change, a feed
    measure change, a TCP switch: what ends a run, within the consecutive runs the linear path joins)."""
    n = stop - first + 1
    tip = np.zeros(n)
    axis = np.zeros(n)
    if n > 2:
        a, b = slice(first, stop - 1), slice(first + 1, stop)
        exact = (blocks.rest_before[b] | (blocks.feed_mode[a] != blocks.feed_mode[b])
                 | (blocks.measure[a] != blocks.measure[b]) | (blocks.tcp[a] != blocks.tcp[b]))
        tip[1:-1] = np.where(exact, 0.0, np.minimum(blocks.tolerance_mm[a], blocks.tolerance_mm[b]))
        axis[1:-1] = np.where(exact, 0.0, np.minimum(blocks.tolerance_deg[a], blocks.tolerance_deg[b]))
    return tip, axis


def blocks_program_path(blocks: MotionBlocks):
    """The blocks' program-axis motion as one ``LinearPath`` and the piece of each block (nb,).

    Straight connectors join consecutive blocks (they matter only where a TCP switch re-expresses a start):
    pieces 0, 2, 4, ... are the blocks, so ``path.program_axes(piece[b], w)`` is block b at fraction w.
    """
    nb = blocks.n
    pts = np.empty((2 * nb, 6))
    pts[0::2], pts[1::2] = blocks.start, blocks.end
    motion = np.ones(2 * nb - 1, dtype=np.int8)
    motion[0::2] = blocks.motion
    center = np.full((2 * nb - 1, 3), np.nan)
    center[0::2] = blocks.arc_center
    plane = np.full(2 * nb - 1, 17, dtype=np.int16)
    plane[0::2] = blocks.plane
    turns = np.ones(2 * nb - 1, dtype=np.int32)
    turns[0::2] = blocks.arc_turns
    program = program_axes(pts, motion, center, plane, turns, np.arange(6), np.zeros(6, bool))
    path = LinearPath(KeyPoses(pts[:, :3], np.tile([0.0, 0.0, 0.0, 1.0], (2 * nb, 1)), pts, False, program=program))
    piece = np.arange(nb) * 2
    return path, piece


TANGENT_CHUNK_BLOCKS = 65536      # blocks whose tangents are found at a time (the program path is 2 pieces a block)


def block_tangents(blocks: MotionBlocks, chunk: int = TANGENT_CHUNK_BLOCKS) -> tuple[np.ndarray, np.ndarray]:
    """Unit X Y Z (or, for rotary-only blocks, A B C) tangents (nb, 3) at the start and end of every block,
    ``chunk`` blocks at a time (each block's are its own: the temporary program path stays small)."""
    nb = blocks.n
    if nb == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    if nb > chunk:
        parts = [block_tangents(blocks.window(a, min(a + chunk, nb)), chunk) for a in range(0, nb, chunk)]
        return np.concatenate([t0 for t0, _ in parts]), np.concatenate([t1 for _, t1 in parts])
    path, piece = blocks_program_path(blocks)
    d0 = path.program_axes(piece, np.zeros(nb), 1)
    d1 = path.program_axes(piece, np.ones(nb), 1)
    rot = blocks.measure == MEASURE_ROTARY
    t0 = np.where(rot[:, None], d0[:, 3:], d0[:, :3])
    t1 = np.where(rot[:, None], d1[:, 3:], d1[:, :3])
    with np.errstate(invalid="ignore", divide="ignore"):
        t0 = t0 / np.linalg.norm(t0, axis=1, keepdims=True)
        t1 = t1 / np.linalg.norm(t1, axis=1, keepdims=True)
    return np.nan_to_num(t0), np.nan_to_num(t1)


@dataclass(frozen=True)
class Runs:
    """Runs as half-open block ranges [first[i], stop[i]) and the interpolator each is given to."""

    first: np.ndarray
    stop: np.ndarray
    interpolator: tuple[str, ...]

    @property
    def n(self) -> int:
        return int(self.first.shape[0])


LINEAR_PATH_BLOCKS = 65_536   # a linear path is cut at the first junction it may be cut at after this many blocks


def blendable_junctions(blocks: MotionBlocks, first: int, stop: int) -> np.ndarray:
    """(stop - first - 1,) bool: the junctions between blocks [first, stop) that a corner blend may pass
    (``linear_blend_fit.corner_blends`` blends only a key between two G1 blocks with a path tolerance > 0)."""
    tip, _ = key_tolerances(blocks, first, stop)
    feed_line = blocks.motion[first:stop] == 1
    return feed_line[:-1] & feed_line[1:] & (tip[1:-1] > 0)


def linear_path_cuts(blocks: MotionBlocks) -> np.ndarray:
    """(n,) bool: the junctions before each block where a linear path may be cut into two paths with the same
    motion: no corner blend passes them (``blendable_junctions``), so the pieces on either side are
    independent.  The first entry (no junction in ``blocks``) is False."""
    cut = np.zeros(blocks.n, dtype=bool)
    cut[1:] = ~blendable_junctions(blocks, 0, blocks.n)
    return cut


def split_long_linear(spans: list, names: list, cuts: np.ndarray, base: int = 0) -> tuple[list, list]:
    """``spans`` (global block ranges) with every linear one cut at the first junction of ``cuts`` (flags of
    blocks base, base + 1, ...) at least LINEAR_PATH_BLOCKS after the start of the path it is in.

    A linear path's parameter u is its block number plus the place in the block, so on a path of millions of
    blocks the place keeps only the bits that the block number leaves of a double: at block 2^22 (4 M) a
    sample's position is rounded to about 1e-10 of a block, enough for the measured jerk near a rest to exceed
    its limit (measured: a raster row planned as the rest of a path 2^22 blocks long, 3.4 % slower for the
    re-planning round it needs, and in a streamed conversion no window cut after it).  Cut where the pieces
    are independent anyway, the paths keep u below about LINEAR_PATH_BLOCKS plus a stretch without such a
    junction, and the motion is the same up to rounding; programs shorter than that are unchanged.  The rule
    runs from each path's start, so a streamed buffer (``RollingMotion``, whose first path may begin before
    ``base``) cuts where the whole program does."""
    out_spans, out_names = [], []
    at = np.flatnonzero(cuts) + base
    for (f, s), name in zip(spans, names):
        if name == "linear" and s - f > LINEAR_PATH_BLOCKS:
            p = f
            while True:
                k = int(np.searchsorted(at, max(p + LINEAR_PATH_BLOCKS, f + 1), side="left"))
                if k >= at.size or at[k] >= s:
                    break
                out_spans.append((p, int(at[k])))
                out_names.append(name)
                p = int(at[k])
            f = p
        out_spans.append((f, s))
        out_names.append(name)
    return out_spans, out_names


def unconditional_cuts(blocks: MotionBlocks, interpolator: str, lo: int = 1, hi: int | None = None) -> np.ndarray:
    """(hi - lo,) bool: the junctions before blocks lo .. hi - 1 (default: every inner one) where ``split_runs``
    cuts whatever the blocks turn: a rest, G0 against feed, a TCP switch, G93/G94, a feed-measure change and,
    for a smoothing interpolator, an arc against a line."""
    hi = blocks.n if hi is None else hi
    rapid = blocks.motion[lo - 1:hi] == 0
    cut = (blocks.rest_before[lo:hi] | (rapid[1:] != rapid[:-1]) | (blocks.tcp[lo:hi] != blocks.tcp[lo - 1:hi - 1])
           | (blocks.feed_mode[lo:hi] != blocks.feed_mode[lo - 1:hi - 1])
           | (blocks.measure[lo:hi] != blocks.measure[lo - 1:hi - 1]))
    if interpolator != "linear":
        arc = np.isin(blocks.motion[lo - 1:hi], (2, 3))
        cut |= arc[1:] != arc[:-1]
    return cut


def split_runs(blocks: MotionBlocks, corner_deg: float, interpolator: str, passable: np.ndarray | None = None) -> Runs:
    """Cut the motion blocks into runs (module docstring); ``interpolator`` is the one chosen by the user.
    ``passable`` (nb,) bool: junctions before each block that are no corner whatever the blocks' own tangents
    (``corners.passable_corners``: the turn is one of tiny blocks within the path tolerance)."""
    low, high = CORNER_DEG_RANGE
    if not (low < corner_deg <= high):
        raise MotionError(f"corner angle must be in ({low:g}, {high:g}] degrees; got {corner_deg:g}")
    nb = blocks.n
    if nb == 0:
        return Runs(np.zeros(0, np.int64), np.zeros(0, np.int64), ())
    rapid = blocks.motion == 0
    arc = np.isin(blocks.motion, (2, 3))
    t0, t1 = block_tangents(blocks)
    cos_turn = np.sum(t1[:-1] * t0[1:], axis=1)
    corner = cos_turn < np.cos(np.radians(corner_deg)) - 1e-12
    if passable is not None:
        corner &= ~np.asarray(passable, dtype=bool)[1:]
    cut = np.zeros(nb, dtype=bool)
    cut[0] = True
    cut[1:] = unconditional_cuts(blocks, interpolator) | corner
    smoothing = interpolator != "linear"
    first = np.flatnonzero(cut)
    stop = np.append(first[1:], nb)
    lone = ((stop - first == 1) & blocks.tcp[first] & (blocks.measure[first] == MEASURE_XYZ)
            & (blocks.tolerance_mm[first] > 0) & (blocks.tolerance_deg[first] > 0))
    names = tuple("linear" if (not smoothing or rapid[f] or arc[f] or one) else interpolator
                  for f, one in zip(first.tolist(), lone.tolist()))
    return Runs(first.astype(np.int64), stop.astype(np.int64), names)


def run_keys(blocks: MotionBlocks, machine, first: int, stop: int) -> KeyPoses:
    """Key poses of blocks [first, stop): the start pose and every block end, with the program data."""
    b = np.arange(first, stop)
    pts = np.vstack((blocks.start[first][None], blocks.end[b]))
    joints = np.vstack((blocks.start_joints[first][None], blocks.end_joints[b]))
    tcp = bool(blocks.tcp[first])
    tip, quat = machine.kinematics.forward(joints)
    if tcp:
        tip = pts[:, :3].copy()
    from ..geometry.quat import make_signs_consistent
    program = program_axes(pts, blocks.motion[b], blocks.arc_center[b], blocks.plane[b], blocks.arc_turns[b],
                           machine.program_columns, machine.rotary)
    tol_mm, tol_deg = key_tolerances(blocks, first, stop)
    return KeyPoses(tip, make_signs_consistent(quat), joints, tcp, kinematics=machine.kinematics, program=program,
                    tolerance_mm=tol_mm, tolerance_deg=tol_deg, block_tolerance_mm=blocks.tolerance_mm[b],
                    block_tolerance_deg=blocks.tolerance_deg[b], block_feed_rate=programmed_feed_rate(blocks, b))


def programmed_feed_rate(blocks: MotionBlocks, b: np.ndarray) -> np.ndarray:
    """The programmed feed of blocks ``b`` in their feed measure per second: F / 60, or under G93 the chord (X Y Z
    mm, or rotary deg for a rotary-only block) times F / 60; inf for rapids (no F)."""
    from ..interpolate.base import MEASURE_ROTARY
    delta = blocks.end[b] - blocks.start[b]
    chord = np.where(blocks.measure[b] == MEASURE_ROTARY, np.linalg.norm(delta[:, 3:], axis=1),
                     np.linalg.norm(delta[:, :3], axis=1))
    per_s = blocks.feed[b] / 60.0
    return np.where(blocks.motion[b] == 0, np.inf, np.where(blocks.feed_mode[b] == 93, chord * per_s, per_s))


__all__ = ["MotionBlocks", "MotionContext", "Runs", "motion_blocks", "motion_blocks_chunk", "split_runs", "unconditional_cuts", "run_keys", "block_tangents", "blocks_program_path",
           "programmed_feed_rate",
           "path_tolerances", "key_tolerances", "DEFAULT_TOLERANCE_MM", "DEFAULT_TOLERANCE_DEG"]
