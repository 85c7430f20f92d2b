"""Streaming conversion: the pipeline a window of blocks at a time, written as it goes, in memory bounded by the
window rather than by the program.

    for each window of about ``window_blocks`` blocks (whole paths, ``pipeline.path_spans``):
        paths, time law of the window (pipeline.build_measures, timelaw.plan_time_law)
        cut at the last rest in it where nothing couples the two sides (below); write the samples before it
        the next window starts at the cut, from the joints written last

Why a cut at a rest gives the whole program's samples, byte for byte.  The time law plans *chains*, motion
from rest to rest (``timelaw.grid._chains``: the program's rests, the corners that must be stopped at, a
change of feed measure).  A chain's profile, FIR length, samples and the joints of its samples depend on its
own grid points only (``sampling.planned_speed_changed`` relies on the same fact), with three exceptions,
each handled here:

* the inverse kinematics of a path's first sample is seeded by the joints of the sample before it (the
  branch of the motion so far): the window's first path is seeded by the last joints written;
* the measured check (finite differences of the joints) at the first samples of a chain reaches 3 samples
  back into the chain before it: the window's check is given the last 3 joints written
  (``plan_time_law(lead_in=...)``);
* a re-planning slow-down (``plan._slow_down``) lowers the speed within a distance of each violation that may
  reach past its chain into a neighbour (chains lie one unit of s apart in ``s_key``): the planner reports
  every slow-down window's first and last chain (``plan_time_law(spill=...)``), a cut is taken only where no
  window crossed it, and a window whose first chain's slow-down reached back before its start (into samples
  already written) makes the previous window be planned again without that cut (the spool is rewound).

Cuts are only taken at a chain start that is also the start of a path (a block range ``path_spans`` makes),
so both sides build the same paths as the whole program does.  The re-planning rounds are numbered per window
from 0, as in the whole program every chain's are: a chain's slow-downs depend on its own violations only.

Not bounded: a stretch without any rest (a G64 raster whose corners are all blended and passed at speed) is
one chain, and its window grows until it holds the whole stretch (doubling, ``window_blocks`` at a time).  The
time law cannot start a chain at a moving state (its passes and its FIR filter start from rest), so that
stretch's memory is that of the whole-program plan of the stretch.

The program itself is not held whole either: it comes in chunks of rows (``gcode.ProgramChunks``, or a parsed
``Program`` sliced), and ``pipeline.RollingMotion`` holds the motion blocks and paths of a buffer from the last
rest before the third last window's start (``KEEP_WINDOWS``: a window planned again reaches back at most that
far, else the conversion is refused naming a larger ``--window-blocks``) to the blocks the next windows need.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from .errors import KinematicsError, OutputError
from .timelaw.limits import ResourceLimits

CHUNKED_WRITERS = ("halstreamer", "csv", "npy", "npz")   # shipped writers: they read row slices (shape, [a:b])
DEFAULT_WINDOW_BLOCKS = 20_000      # motion blocks planned at a time (a window grows where it holds no cut)
LEAD_SAMPLES = 3                    # the measured check's differences reach this many samples back


@dataclass
class StreamSummary:
    """What a streamed conversion planned: samples written, the motion's duration, the time law's warnings
    (each once) and figures of the windows."""

    n_samples: int
    period_s: float
    warnings: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return float(np.float64(self.n_samples - 1) * self.period_s) if self.n_samples else 0.0


class MemorySink:
    """Joints (internal units) and program rows of every sample, kept in memory (tests, small programs)."""

    def __init__(self):
        self.joints = []
        self.rows = []

    def mark(self):
        return len(self.joints)

    def rewind(self, mark) -> None:
        del self.joints[mark:], self.rows[mark:]

    def write(self, joints, rows) -> None:
        self.joints.append(np.array(joints))
        self.rows.append(np.array(rows))

    def result(self):
        return np.concatenate(self.joints), np.concatenate(self.rows)


def stream_motion(program, machine, interpolator: str, sink, options: dict | None = None, progress=None,
                  corner_deg: float | None = None, limits: ResourceLimits | None = None,
                  window_blocks: int = DEFAULT_WINDOW_BLOCKS, chunk_rows: int | None = None) -> StreamSummary:
    """Plan ``program`` as ``pipeline.plan_motion`` does and hand its samples to ``sink`` a window at a time
    (module docstring): ``sink.write(joints, rows)`` with joints (k, nj) in internal units and each sample's
    program row, ``sink.mark()`` / ``sink.rewind(mark)`` to take back what a window wrote.  The samples are
    plan_motion's, byte for byte.  A sink whose ``wants_path_poses`` is true is also given ``quat=`` (k, 4),
    the paths' orientation at the samples (``Trajectory.quat``), and ``block_feed=(first block, feeds)``, the
    time law's planned feed of the blocks written (``Trajectory.block_feed``).  A sink with a ``window`` method
    is called ``window(law, begin, n)`` before each write: the window's time law (its ``u``, ``path`` and
    ``measures``) and the range [begin, n) of its samples written.  ``limits``: the samples and hours are
    counted over the whole program (each window may use what the windows before left), the grid points per
    window.

    ``program``: a parsed ``Program`` (handed on ``chunk_rows`` rows at a time, default
    ``pipeline.DEFAULT_CHUNK_ROWS``), or a program read a chunk at a time (``gcode.ProgramChunks``: its
    ``filename`` and ``chunks()``), whose rows are then never held whole (``pipeline.RollingMotion``)."""
    if isinstance(window_blocks, bool) or not isinstance(window_blocks, (int, np.integer)) or window_blocks < 1:
        raise ValueError(f"window_blocks must be a positive integer (got {window_blocks!r})")
    from .pipeline import located_in, program_chunks
    chunks = program_chunks(program, chunk_rows)
    with located_in(program.filename):
        return _Streamer(chunks, program.filename, machine, interpolator, sink, options, progress, corner_deg,
                         limits, int(window_blocks)).run()


@dataclass
class _Written:
    """Where the stream stands before a window: the block it starts at, the sink's mark, the samples and
    chains written, the last joints (the window's seed and lead-in) and the running sums' origin there."""

    block: int
    mark: object
    samples: int
    lead: np.ndarray | None
    chains: int
    origin: object = None


KEEP_WINDOWS = 3        # windows kept planned-again-able: the blocks from the third last window's start are held


class _Streamer:
    def __init__(self, chunks, filename, machine, interpolator, sink, options, progress, corner_deg, limits,
                 window_blocks):
        from .pipeline import RollingMotion
        self.filename, self.machine, self.sink, self.progress = filename, machine, sink, progress
        self.src = RollingMotion(chunks, filename, machine, interpolator, options, corner_deg, limits)
        self.window_blocks = window_blocks
        self.forbidden = set()          # blocks a cut may not be taken before (a later window reached back past it)
        self.warnings = {}
        self.stats = {"windows": 0, "windows_planned_again": 0, "chains": 0, "replans": 0,
                      "window_blocks_max": 0, "blocks_planned": 0,
                      # the time law's per-chain figures over every chain (``plan_time_law``'s stats)
                      "fir_taps_max": 0, "fir_fallback": False, "limits_spread": True}
        self._budget_points = [0.0, 0]  # grid points planned with the whole jerk budget, grid points planned

    def _span_first(self):
        src = self.src
        return np.array([f for f, _ in src.spans] + [src.spans[-1][1]], dtype=np.int64)

    def _may_begin(self, a: int, b: int) -> np.ndarray:
        """Where a window may begin, blocks [a, b) (a > the buffer's base): a path's start, or a block inside a
        linear path whose start key no corner blend can reach (``linear_blend_fit.corner_blends`` blends only a key
        between two G1 blocks with a path tolerance > 0 there: so a key after or before a rapid or an arc, a rest,
        G61, G61.1...); the rest of the path is then the same path (``OffsetLinearPath``); and only where a
        chain begins (``_cut``)."""
        from .blocks.segment import blendable_junctions
        src = self.src
        starts = np.zeros(b - a, dtype=bool)
        if b <= a:
            return starts
        inside_linear = np.zeros(b - a, dtype=bool)
        for (f, s), name in zip(src.spans, src.span_names):
            if s <= a or f >= b:
                continue
            if a <= f:
                starts[f - a] = True
            if name == "linear":
                inside_linear[max(f + 1, a) - a:min(s, b) - a] = True
        blocks = src.window(a - 1, b)
        return starts | (inside_linear & ~blendable_junctions(blocks, 0, blocks.n))

    def _at_end(self, block: int) -> bool:
        self.src.extend_to(block + 1)
        return self.src.n is not None and block >= self.src.n

    def run(self) -> StreamSummary:
        done = [_Written(block=0, mark=self.sink.mark(), samples=0, lead=None, chains=0)]   # where windows began
        while not self._at_end(done[-1].block):
            state = done[-1]
            if state.block < self.src.base:
                raise OutputError(f"a window reached back past the {KEEP_WINDOWS} windows held (block "
                                  f"{state.block}): convert with a larger --window-blocks")
            law, cut = self._plan_window(state)
            if state.block > 0 and _reaches_back(law):
                # the window's first chain slowed down samples of the window before: plan that one again
                # without this cut
                done.pop()
                self.sink.rewind(done[-1].mark)
                self.forbidden.add(state.block)
                self.stats["windows_planned_again"] += 1
                continue
            done.append(self._write(state, law, cut))
            self.src.release(done[max(len(done) - KEEP_WINDOWS, 0)].block)
            if self.progress:
                self.progress("windows", cut, self.src.n or self.src.top)
        final = done[-1]
        self.stats.update(windows=len(done) - 1, chains=final.chains, **self.src.stats)
        # over every window's whole plan (a window plans past its cut, which the next one plans again)
        whole, planned = self._budget_points
        self.stats["budget_whole_share"] = whole / planned if planned else 0.0
        replans = self.stats["replans"]
        warnings = ([f"time law re-planned {replans} time(s) where the measured stream exceeded a limit"]
                    if replans else []) + [w for w in self.warnings if not w.startswith("time law re-planned ")]
        return StreamSummary(n_samples=final.samples, period_s=float(self.machine.period_s), warnings=warnings,
                             stats=dict(self.stats))

    def _plan_window(self, state: _Written):
        """The time law of the window from block ``state.block`` and the block its samples are cut before (the
        program's end where the window reaches it); a window without a clean cut is planned again twice as
        long."""
        length = self.window_blocks
        while True:
            end = self._window_end(state.block, length)
            law = self._time_law(state, end)
            if end == self.src.n:
                return law, end
            cut = self._cut(state.block, end, law)
            if cut is not None:
                return law, cut
            length *= 2

    def _window_end(self, b0: int, length: int) -> int:
        """The block a window from ``b0`` of about ``length`` blocks ends before: at a path's end, or inside a
        linear path (whose blocks do not depend on the ones after them; the window's end is not written)."""
        src = self.src
        src.extend_to(b0 + length)
        nb = src.n if src.n is not None else src.final
        end = min(b0 + length, nb)
        span_first = self._span_first()
        j = int(np.searchsorted(span_first, end, side="right")) - 1
        if end < nb and span_first[j] != end and src.span_names[j] != "linear":
            end = int(span_first[j + 1])
        return end

    def _time_law(self, state: _Written, end: int):
        from . import pipeline
        src = self.src
        b0 = state.block
        blocks = src.window(b0, end)
        span_first = self._span_first()
        first = int(np.searchsorted(span_first, b0, side="right")) - 1
        last = int(np.searchsorted(span_first, end, side="left"))
        spans = [(max(f, b0) - b0, min(s, end) - b0) for f, s in src.spans[first:last]]
        names = src.span_names[first:last]
        inside = b0 > src.spans[first][0]
        if inside:        # the rest of a linear path whose first blocks a window before planned
            measures, _ = pipeline.build_measures(blocks, spans[1:], names[1:], self.machine, src.build, src.opts,
                                                  None)
            measures.insert(0, _offset_linear_measure(blocks, spans[0], self.machine, b0 - src.spans[first][0]))
        else:
            measures, _ = pipeline.build_measures(blocks, spans, names, self.machine, src.build, src.opts, None)
        if state.lead is not None:
            measures[0].seed = state.lead[-1].copy()
        spill = []
        limits = _left_over(src.limits, state.samples, float(self.machine.period_s))
        law = pipeline.plan_time_law(measures, spans, blocks, self.machine, None, limits=limits,
                                     filename=self.filename, lead_in=state.lead, spill=spill,
                                     origin=state.origin)
        self.stats["blocks_planned"] += end - b0
        self.stats["window_blocks_max"] = max(self.stats["window_blocks_max"], end - b0)
        law.spill = np.concatenate(spill) if spill else np.zeros((0, 3), dtype=np.int64)
        law.first_block = b0
        law.measures = measures
        return law

    def _cut(self, b0: int, end: int, law):
        """The last block in (b0, end) where a window may begin (``_may_begin``), a chain begins, no cut was
        forbidden and that no slow-down window crossed; else None."""
        chain_of_block = np.cumsum(law.chain_start) - 1
        spill = law.spill
        candidates = b0 + 1 + np.flatnonzero(self._may_begin(b0 + 1, end) & law.chain_start[1:end - b0])
        for b in candidates[::-1].tolist():
            if b in self.forbidden:
                continue
            c = chain_of_block[b - b0]
            if not np.any((spill[:, 0] < c) & (spill[:, 1] >= c)):
                return b
        return None

    def _write(self, state: _Written, law, cut: int) -> _Written:
        """Hand the window's samples before block ``cut`` to the sink (the first, the pose the window before
        ended on, only in the first window) and return where the next window begins."""
        b0 = law.first_block
        end_block = cut - b0
        n = int(np.searchsorted(law.block, end_block, side="left"))
        begin = 0 if state.block == 0 else 1
        joints = law.joints[begin:n]
        blocks_of = law.block[begin:n] + b0
        self._check_positions(joints, blocks_of, state.samples)
        rows = self.src.column("row", blocks_of).astype(np.int32)
        if hasattr(self.sink, "window"):        # convert --report: the tool velocity of the window's paths
            self.sink.window(law, begin, n)
        if getattr(self.sink, "wants_path_poses", False):       # compare: the interpolated orientations too
            feed = None if law.block_feed is None else (b0, law.block_feed[:end_block])
            self.sink.write(joints, rows, quat=_path_quat(law, begin, n), block_feed=feed)
        else:
            self.sink.write(joints, rows)
        # (a copy: a view would keep the window's joints alive in every _Written kept)
        lead = (joints[-LEAD_SAMPLES:] if state.lead is None else np.vstack((state.lead, joints))[-LEAD_SAMPLES:]).copy()
        self.stats["replans"] = max(self.stats["replans"], int(law.stats.get("replans", 0)))
        self.stats["fir_taps_max"] = max(self.stats["fir_taps_max"], int(law.stats.get("fir_taps_max", 0)))
        self.stats["fir_fallback"] = self.stats["fir_fallback"] or bool(law.stats.get("fir_fallback", False))
        self.stats["limits_spread"] = self.stats["limits_spread"] and bool(law.stats.get("limits_spread", True))
        points = int(law.stats.get("grid_points", 0))
        self._budget_points[0] += float(law.stats.get("budget_whole_share", 0.0)) * points
        self._budget_points[1] += points
        for w in law.warnings:
            self.warnings.setdefault(w, None)
        origin = (law.chains.origin_at(end_block, inside_path=not _is_span_start(self._span_first(), cut))
                  if cut != self.src.n else None)
        return _Written(block=cut, mark=self.sink.mark(), samples=state.samples + joints.shape[0], lead=lead,
                        chains=state.chains + int(np.count_nonzero(law.chain_start[:end_block])), origin=origin)

    def _check_positions(self, joints, blocks_of, before: int):
        try:
            self.machine.check_limits(joints)
        except KinematicsError as exc:
            b = int(blocks_of[exc.sample])
            raise KinematicsError(str(exc), sample=before + exc.sample, line=int(self.src.column("line", b)),
                                  expected=exc.expected) from None


def _path_quat(law, a: int, b: int) -> np.ndarray:
    """The paths' orientation (k, 4) at the window's samples [a, b) (``Trajectory.quat``'s, path by path)."""
    from .timelaw.measure import call_chunked
    u, index = law.u[a:b], law.path[a:b]
    quat = np.empty((u.shape[0], 4))
    for p in np.unique(index).tolist():
        sel = np.flatnonzero(index == p)
        quat[sel] = call_chunked(law.measures[p].path, u[sel])[1]
    return quat


def _is_span_start(span_first, block: int) -> bool:
    k = int(np.searchsorted(span_first, block, side="left"))
    return k < span_first.shape[0] and int(span_first[k]) == block


def _offset_linear_measure(blocks, span, machine, offset: int):
    """The PathMeasure of blocks [span) of the window as the rest of a linear path that began ``offset`` blocks
    before (``OffsetLinearPath``)."""
    from .blocks.segment import run_keys
    from .timelaw.measure import PathMeasure
    f, s = span
    keys = run_keys(blocks, machine, f, s)
    path = OffsetLinearPath(keys, offset)
    return PathMeasure(path, blocks.measure[f:s], machine.kinematics, keys.joints[0], keys.tcp)


def _reaches_back(law) -> bool:
    """Whether a slow-down of the window's first chain reached before the window's start."""
    spill = law.spill
    return bool(np.any(spill[:, 2] != 0))


def _left_over(limits: ResourceLimits, written: int, period_s: float) -> ResourceLimits:
    """The limits a window may use: the samples and hours the windows before left, the grid points whole."""
    return ResourceLimits(max_samples=max(limits.max_samples - written, 0.5),
                          max_motion_hours=max(limits.max_motion_hours - written * period_s / 3600.0, 1e-12),
                          max_grid_points=limits.max_grid_points)


def _offset_linear_path_class():
    from .interpolate.linear import LinearPath
    from .interpolate.linear_blend import transition_parameters

    class OffsetLinearPath(LinearPath):
        """A ``LinearPath`` of the blocks of a longer one from its block ``offset`` on, in the longer path's
        parameter: its knots are offset, u is the longer path's and every piece's local w = u - floor(u) is
        the same double, so the grid, the samples and their joints round as in the longer path.  (Block i of
        a linear path is the piece u in [i, i + 1]; the blocks are independent of each other except through
        the corner blends, and a window begins at a rest, where the key is exact and nothing is blended.)"""

        def __init__(self, keys, offset: int):
            super().__init__(keys)
            self.offset = int(offset)
            self.knots = self.knots + self.offset

        def piece_of(self, u):
            u = np.asarray(u, dtype=float)
            piece = np.clip(np.floor(u).astype(np.int64) - self.offset, 0, len(self.motion) - 1)
            return piece, u - (piece + self.offset)

        def quadrature_breaks(self):
            return transition_parameters(self.blends, self.offset)

    return OffsetLinearPath


def OffsetLinearPath(keys, offset: int):
    """``_offset_linear_path_class``'s path (the class is made on first use: importing this module stays
    light)."""
    global _OFFSET_LINEAR
    if _OFFSET_LINEAR is None:
        _OFFSET_LINEAR = _offset_linear_path_class()
    return _OFFSET_LINEAR(keys, offset)


_OFFSET_LINEAR = None


# -- the stream file: samples spooled to an unlinked temporary, written in the format at the end ---------------

class SpooledStream:
    """A sink that keeps the samples (output units, float64) in an anonymous temporary file, so that the stream
    file, whose header names the sample count, is written once every window is planned (``write_to``),
    through the format's own writer a chunk at a time (a format registered beside the shipped ones,
    ``CHUNKED_WRITERS``, is given the samples as whole arrays)."""

    def __init__(self, machine, directory: str | None = None):
        self.machine = machine
        self.nj = machine.n_joints
        self.file = tempfile.TemporaryFile(prefix=".cncmotion-spool-", dir=directory)
        self.rows = 0

    def mark(self):
        return self.rows

    def rewind(self, mark) -> None:
        self.rows = int(mark)
        self.file.truncate(self.rows * self.nj * 8)

    def write(self, joints, rows) -> None:
        values = np.ascontiguousarray(self.machine.joints_to_output(joints), dtype="<f8")
        bad = ~np.isfinite(values)
        if bad.any():
            k, j = (int(v) for v in np.argwhere(bad)[0])
            period_s = float(self.machine.period_s)
            raise OutputError(f"joint value {values[k, j]!r} at sample {self.rows + k} (t = "
                              f"{(self.rows + k) * period_s:.9g} s), joint {self.machine.joint_names[j]}: every "
                              "value must be finite; nothing was written")
        os.pwrite(self.file.fileno(), values.tobytes(), self.rows * self.nj * 8)
        self.rows += values.shape[0]

    def rows_view(self) -> "_SpooledRows":
        """The samples spooled so far (output units) as row slices read from the file on demand."""
        return _SpooledRows(self.file.fileno(), self.rows, self.nj)

    def write_to(self, path, fmt: str, meta, progress=None) -> None:
        from .emit import DEFAULT_CHUNK_LINES, value_format
        from .emit.formats import stream_format
        write = stream_format(fmt).write
        if fmt in CHUNKED_WRITERS:
            values = _SpooledRows(self.file.fileno(), self.rows, self.nj)
            t_s = _SampleTimes(self.rows, float(meta.period_s))
        else:               # a registered format's writer may take the arrays as arrays: it gets them whole
            values = _SpooledRows(self.file.fileno(), self.rows, self.nj)[0:self.rows]
            t_s = np.arange(self.rows) * float(meta.period_s)
        write(path, t_s, values, meta, value_format(None), DEFAULT_CHUNK_LINES, progress)

    def close(self) -> None:
        self.file.close()


class _SpooledRows:
    """The spooled samples as the writers read them: ``shape`` and row slices, read from the file on demand."""

    def __init__(self, fd: int, rows: int, nj: int):
        self.fd, self.shape = fd, (rows, nj)

    def __getitem__(self, index):
        start, stop, step = index.indices(self.shape[0])
        if step != 1:
            raise IndexError("spooled rows are read in consecutive slices")
        n = max(stop - start, 0)
        row_bytes = self.shape[1] * 8
        data = os.pread(self.fd, n * row_bytes, start * row_bytes)
        return np.frombuffer(data, dtype="<f8").reshape(n, self.shape[1]).copy()


class _SampleTimes:
    """t = k T of samples k, as ``np.arange(m) * T`` gives them, a slice at a time."""

    def __init__(self, rows: int, period_s: float):
        self.shape, self.period_s = (rows,), period_s

    def __getitem__(self, index):
        start, stop, _ = index.indices(self.shape[0])
        return np.arange(start, max(stop, start)) * self.period_s


__all__ = ["DEFAULT_WINDOW_BLOCKS", "MemorySink", "SpooledStream", "StreamSummary", "stream_motion"]
