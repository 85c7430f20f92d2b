"""The programmed path every stream is measured against: block end points, arcs cut within a sagitta.

``reference_path`` gives the tool tip and tool axis polyline of the motion blocks (a straight block one
segment, an arc block the linear interpolator's own arc in as many pieces as keep each within
``ARC_SAGITTA_MM`` of it) and the block of each segment.
"""

from __future__ import annotations

import numpy as np


def _program_pose(path, piece, blocks, machine, block, w) -> tuple[np.ndarray, np.ndarray]:
    """Programmed tool tip (m, 3) mm and tool axis (m, 3) of motion blocks ``block`` (m,) at fractions w (m,).

    The program axes of the linear interpolator (``blocks_program_path``): with TCP X Y Z are the tip, else
    the joints, whose forward kinematics give the tip.  The rotary axes move linearly in w, so the tool axis is
    the one the programmed (axis-linear) motion has at that fraction."""
    p = path.program_axes(piece[block], w)
    tcp = blocks.tcp[block]
    tip, quat = machine.kinematics.forward(machine.program_to_joints(p, tcp))
    return np.where(tcp[:, None], p[:, :3], tip), machine.kinematics.tool_axis(quat)


def _segment_sagitta(path, piece, blocks, machine, which: np.ndarray, pieces: np.ndarray) -> np.ndarray:
    """Per block of ``which`` cut into ``pieces`` (each (k,)), the largest distance of the programmed tip at a
    piece's middle from that piece's chord."""
    i = np.repeat(np.arange(which.size), pieces)
    b = which[i]
    start = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    k = np.arange(b.size) - start[i]
    w0, w1 = k / pieces[i], (k + 1) / pieces[i]
    p0, _ = _program_pose(path, piece, blocks, machine, b, w0)
    p1, _ = _program_pose(path, piece, blocks, machine, b, w1)
    pm, _ = _program_pose(path, piece, blocks, machine, b, 0.5 * (w0 + w1))
    chord = p1 - p0
    den = np.einsum("ij,ij->i", chord, chord)
    t = np.clip(np.einsum("ij,ij->i", pm - p0, chord) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    dev = np.linalg.norm(pm - p0 - t[:, None] * chord, axis=1)
    worst = np.zeros(which.size)
    np.maximum.at(worst, i, dev)
    return worst


# Arc blocks are measured against a polyline within this distance of the programmed arc (mm)...
ARC_SAGITTA_MM = 1e-6
# ... unless that takes more than this many points, then the tolerance is raised to fit (and reported).
ARC_POINTS_MAX = 2_000_000
# Refinement rounds of the arcs' pieces (one is enough for circles, FK-curved arcs may take a second).
ARC_ROUNDS = 6


def reference_path(blocks, machine, sagitta_mm: float = ARC_SAGITTA_MM):
    """The programmed path every stream is measured against, as vertices and the block of each segment.

    Returns (tip (n, 3) mm, tool axis (n, 3) unit, segment_block (n - 1,), sagitta_mm).  A straight block
    (G0 / G1) is one segment between its end points (its tool axis the great-circle arc between their
    axes).  An arc block (G2 / G3, helical too) is cut into pieces of equal fraction w of the programmed
    arc in program axes (the linear interpolator's own arc, ``blocks_program_path``), as many as keep every
    piece's middle within ``sagitta_mm`` of its chord (the tip path is the arc with TCP, the forward
    kinematics of the joint-space arc without); the tool axes are those at the same fractions.  When the
    arcs would need more than ``ARC_POINTS_MAX`` points the tolerance returned is raised to fit.
    """
    from .blocks.segment import blocks_program_path

    nb = blocks.n
    path, piece = blocks_program_path(blocks)
    arcs = np.flatnonzero(np.isin(blocks.motion, (2, 3)))
    pieces = np.ones(nb, dtype=np.int64)
    tol = float(sagitta_mm)
    if arcs.size:
        p = piece[arcs]
        radius = np.maximum(np.abs(path.arc_r0[p]), np.abs(path.arc_r0[p] + path.arc_dr[p]))
        # a circle's sagitta r (1 - cos(dth / 2)) <= tol first, then refined where the tip path bends more
        # (forward kinematics of a joint-space arc, rotary motion along it)
        step = 2.0 * np.arccos(np.clip(1.0 - tol / np.maximum(radius, tol), -1.0, 1.0))
        n = np.maximum(1, np.ceil(np.abs(path.arc_sweep[p]) / step)).astype(np.int64)
        for _ in range(ARC_ROUNDS):
            if n.sum() > ARC_POINTS_MAX:
                scale = n.sum() / ARC_POINTS_MAX
                n = np.maximum(1, np.ceil(n / scale)).astype(np.int64)
                tol *= scale * scale                     # the sagitta goes with 1 / pieces^2
            worst = _segment_sagitta(path, piece, blocks, machine, arcs, n)
            over = worst > tol
            if not over.any():
                break
            n[over] = np.ceil(n[over] * 1.1 * np.sqrt(worst[over] / tol)).astype(np.int64)
        else:
            tol = max(tol, float(np.max(_segment_sagitta(path, piece, blocks, machine, arcs, n))))
        pieces[arcs] = n
    b = np.repeat(np.arange(nb), pieces)
    start = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    w = (np.arange(b.size) - start[b] + 1) / pieces[b]
    b = np.concatenate(([0], b))
    w = np.concatenate(([0.0], w))
    tip, axis = _program_pose(path, piece, blocks, machine, b, w)
    return tip, axis, b[1:].astype(np.int64), tol


# -- the reference a chunk of the program at a time, and a window of it -----------------------------------------

# The motion blocks' columns the measures and figures read (``commands.compare.ReferenceBlocks``).
REFERENCE_COLUMNS = ("row", "line", "motion", "tcp", "tolerance_mm", "tolerance_deg", "feed_mode", "feed",
                     "dwell_before_s")

# A spooled run's deviations are measured against the programmed path of at least this many motion blocks
# either side of the blocks of the samples measured (``ReferenceWindow``): the whole path of a shorter program.
NEAR_BLOCKS = 32768


def reference_part(blocks, machine, first: bool, offset: int) -> dict:
    """One chunk's motion blocks (``segment.motion_blocks_chunk``) as the reference reads them: their per-block
    columns (``REFERENCE_COLUMNS``, the programmed time, the feed-measure width and chord, rotary-only) and
    their stretch of the programmed path (``reference_path``; its first vertex, the end of the chunk before,
    only in the first chunk; ``segment_block`` numbered from ``offset``)."""
    from .interpolate.base import MEASURE_ROTARY
    from .block_time import block_feed_lengths, programmed_block_time_s

    tip, axis, segment_block, sagitta = reference_path(blocks, machine)
    drop = 0 if first else 1
    rotary_only = blocks.measure == MEASURE_ROTARY
    delta = blocks.end - blocks.start
    chord = np.where(rotary_only, np.linalg.norm(delta[:, 3:], axis=1), np.linalg.norm(delta[:, :3], axis=1))
    key_joints = np.vstack((blocks.start_joints[:1], blocks.end_joints)) if first else blocks.end_joints
    return {"n": blocks.n, "sagitta": sagitta, **{name: getattr(blocks, name) for name in REFERENCE_COLUMNS},
            "tip": tip[drop:], "axis": axis[drop:], "segment_block": segment_block + offset,
            "programmed_s": programmed_block_time_s(blocks), "width": block_feed_lengths(blocks),
            "rotary_only": rotary_only, "chord": chord, "key_joints": key_joints}


def feed_reference(motion, feed_mode, feed, chord) -> tuple[np.ndarray, np.ndarray]:
    """(feed per block mm/s or deg/s, NaN for rapids and G93 arcs; G93 feed blocks).  G94: F per minute along
    LinuxCNC's feed measure.  G93 (inverse time): the block takes 1/F minutes whatever path runs it, so its feed
    is the length that path gives the block times F per minute: the chord's for a recorded stream, the
    smoothed path's own for cncmotion's (the planned feed, ``ReferenceView``); G93 arcs are left out of the
    chord reference (their length is not the chord's)."""
    inverse_time = (feed_mode == 93) & (motion != 0)
    per_min = np.where(inverse_time, chord * feed, feed)
    return np.where((motion == 0) | (inverse_time & (motion >= 2)), np.nan, per_min / 60.0), inverse_time


class ReferenceView:
    """The reference of motion blocks [lo, hi) as ``stream_measures.StreamMeasures`` reads it, indexed from lo:
    per-block ``row``, ``line``, ``motion``, ``tcp``, ``tolerance_mm``, ``tolerance_deg``, ``rotary_only``,
    ``feed`` (``feed_reference``, the planned feed of G93 blocks where given), the path's vertices
    ``key_tip_mm`` and ``key_axis`` and each segment's block ``segment_block``."""

    def __init__(self, machine, lo: int, columns: dict, planned_feed=None):
        self.machine, self.lo = machine, int(lo)
        for name in ("row", "line", "motion", "tcp", "tolerance_mm", "tolerance_deg", "rotary_only", "key_tip_mm",
                     "key_axis", "segment_block"):
            setattr(self, name, columns[name])
        feed, inverse_time = feed_reference(columns["motion"], columns["feed_mode"], columns["feed"], columns["chord"])
        if planned_feed is not None and inverse_time.any():
            feed = np.where(inverse_time & np.isfinite(planned_feed), planned_feed, feed)
        self.feed = feed
        self.n = int(self.row.shape[0])
        self.hi = self.lo + self.n

    def block_of_rows(self, rows: np.ndarray) -> np.ndarray:
        """Motion block (from lo) of program rows: the first block at or after the row, the last one past it."""
        return np.clip(np.searchsorted(self.row, rows), 0, self.n - 1)


class ReferenceWindow:
    """The reference of a program read a chunk of rows at a time (``reference_part``), holding the chunks
    that a window of blocks needs: ``cover(rows)`` reads on and lets go until the chunks held hold every block
    of ``rows`` (program rows, in program order from one call to the next) and ``NEAR_BLOCKS`` blocks either
    side (or the program's ends), and gives their ``ReferenceView`` (made again only when the chunks held
    change) and the block of each row in it.  A chunk let go of is handed to ``account`` (its ``line``,
    ``programmed_s`` and the samples ``count`` gave each of its blocks); ``finish()`` reads the rest of the
    program (``sagitta_mm``: the largest of every chunk's arcs).  ``planned_feed(a, b)``: the time law's
    feed of blocks [a, b) (G93's reference), or None."""

    def __init__(self, program, machine, account, planned_feed=None):
        from .blocks.segment import MotionContext
        from .pipeline import program_chunks

        self.machine, self.account, self.planned_feed = machine, account, planned_feed
        self._chunks = iter(program_chunks(program))
        self.context = MotionContext.at_start(machine)
        self.parts = []                 # (first block, part dict, samples per block) of the chunks held
        self.top = 0                    # blocks read
        self.done = False
        self.sagitta_mm = 0.0
        self.edge = None                # the last vertex (tip, axis) of the chunks let go of
        self.edge_row = None            # and the last row of their blocks
        self.view = None

    def _read(self) -> bool:
        from .blocks.segment import motion_blocks_chunk
        from .pipeline import no_motion_error
        for chunk in self._chunks:
            blocks, self.context = motion_blocks_chunk(chunk, self.machine, self.context)
            if blocks.n:
                part = reference_part(blocks, self.machine, first=self.top == 0, offset=self.top)
                self.sagitta_mm = max(self.sagitta_mm, part["sagitta"])
                self.parts.append((self.top, part, np.zeros(blocks.n, dtype=np.int64)))
                self.top += blocks.n
                self.view = None
                return True
        if not self.done:
            self.done = True
            if not self.top:
                raise no_motion_error()
        return False

    def _let_go(self) -> None:
        _, part, counts = self.parts.pop(0)
        self.edge, self.edge_row = (part["tip"][-1:], part["axis"][-1:]), part["row"][-1]
        self.account.add(part["line"], part["programmed_s"], counts)
        self.view = None

    def _block_of_row(self, r) -> int:
        """The global block of program row r (the first at or after it) among the chunks held; ``top`` past them."""
        for first, part, _ in self.parts:
            if part["row"][-1] >= r:
                return first + int(np.searchsorted(part["row"], r))
        return self.top

    def cover(self, rows: np.ndarray) -> tuple[ReferenceView, np.ndarray]:
        r0, r1 = int(np.min(rows)), int(np.max(rows))
        while not self.done and (not self.parts or self.parts[-1][1]["row"][-1] < r1):
            self._read()
        while not self.done and self.top <= self._block_of_row(r1) + NEAR_BLOCKS:
            self._read()
        if self.edge_row is not None and r0 <= self.edge_row:
            raise RuntimeError("samples measured out of program order")      # a chunk let go of is needed again
        b0 = self._block_of_row(r0)
        while len(self.parts) > 1 and self.parts[1][0] <= b0 - NEAR_BLOCKS:
            self._let_go()
        if self.view is None:
            from .nearest_path import forget_trees
            forget_trees()              # the trees of the stretch before (a tip path's, an axis path's)
            self.view = self._make_view()
        return self.view, self.view.block_of_rows(rows)

    def _make_view(self) -> ReferenceView:
        lo = self.parts[0][0]
        parts = [p for _, p, _ in self.parts]
        cols = {k: np.concatenate([p[k] for p in parts]) for k in REFERENCE_COLUMNS + ("rotary_only", "chord")}
        edge = [] if self.edge is None else [self.edge]
        cols["key_tip_mm"] = np.concatenate([e[0] for e in edge] + [p["tip"] for p in parts])
        cols["key_axis"] = np.concatenate([e[1] for e in edge] + [p["axis"] for p in parts])
        cols["segment_block"] = np.concatenate([p["segment_block"] for p in parts]) - lo
        planned = None if self.planned_feed is None else self.planned_feed(lo, self.top)
        return ReferenceView(self.machine, lo, cols, planned)

    def count(self, view: ReferenceView, block: np.ndarray) -> None:
        """Add the samples of ``block`` (motion blocks of ``view``) to their blocks' counts."""
        counts = np.bincount(block, minlength=view.n)
        for first, _, part_counts in self.parts:
            a = first - view.lo
            if 0 <= a < view.n:
                part_counts += counts[a:a + part_counts.size]

    def finish(self) -> None:
        """Read the rest of the program and hand every chunk to ``account`` (the last block's programmed time
        with the dwell after the last motion)."""
        while self._read():
            while len(self.parts) > 1:
                self._let_go()
        if self.parts:
            self.parts[-1][1]["programmed_s"][-1] += self.context.dwell_after_s
        while self.parts:
            self._let_go()
