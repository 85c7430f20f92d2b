"""The executor's output: the blocks it executed, written to compact ``array`` columns (letter, value, column per
word; words, source line, file and block delete per block; offset and tool-length changes as events), and
what turns them into a Program: ``interpret`` reading them vectorized, then the rows placed back on their
source lines and the per-block extras (work offsets, tool lengths, splines, probe moves,
spindle-synchronized moves, source files) filled in."""

from __future__ import annotations

from array import array

import numpy as np

from ..errors import GCodeError

_AXES = "xyzabc"

class BlockWriter:
    """Writing executed blocks (a part of ``execute.Executor``; its columns are made by :meth:`_new_columns`)."""

    def _new_columns(self):
        self.w_letter = array("B")
        self.w_value = array("d")
        self.w_col = array("i")
        self.b_count = array("i")
        self.b_line = array("i")
        self.b_file = array("h")
        self.b_delete = array("b")
        self.offset_events = []   # (block, offsets tuple in mm) when they change
        self.tool_events = []     # (block, tool length in mm)
        self._offset_in_blocks = (0.0,) * 6
        self._offset_version_seen = 0
        self._tool_in_blocks = 0.0

    def _emit(self, src, k, ln, words, hold=True):
        """Write one block of (letter, value, column) words; while cutter compensation holds moves back
        (``self._held``, its queue), the block is held after them unless ``hold`` is False (their writing)."""
        if hold and self._held:
            self.comp.hold(src, k, ln, words)
            return
        for ch, v, col in words:
            if ch in _AXES:
                self.emitted[_AXES.index(ch)] = v
            self.w_letter.append(ord(ch) - 97)
            self.w_value.append(v)
            self.w_col.append(col)
        self._close_block(src, k, ln, len(words))

    def _close_block(self, src, k, ln, count):
        b = len(self.b_count)
        if self.off_version != self._offset_version_seen:
            self._offset_version_seen = self.off_version
            offsets = tuple(self.off[a] * (self._mm() if a < 3 else 1.0) for a in range(6))
            if offsets != self._offset_in_blocks:
                self.offset_events.append((b, offsets))
                self._offset_in_blocks = offsets
        tool = self.tool_length * self._mm()
        if tool != self._tool_in_blocks:
            self.tool_events.append((b, tool))
            self._tool_in_blocks = tool
        self.b_count.append(count)
        self.b_line.append(k + 1)
        self.b_file.append(self._file_index(src))
        self.b_delete.append(1 if ln.delete else 0)

    def _file_index(self, src):
        for j, s in enumerate(self.sources):
            if s is src:
                return j
        return 0  # pragma: no cover


class _BlockColumns:
    """What ``lexer.Source`` gives ``Words``: the columns of the words of one executed block."""

    def __init__(self, cols, starts):
        self.cols, self.starts = cols, starts

    def columns(self, block):
        return self.cols[int(self.starts[block]):int(self.starts[block + 1])].tolist()


def to_program(ex, filename, n_lines, stopped):
    """The Program of the blocks ``ex`` executed: ``interpret`` reads their columns; a fault it finds in a block
    executed before ``stopped`` (the error that ended the run, or None) is reported first, at its source line."""
    import dataclasses

    from .interpret import interpret
    from .lexer import Words

    count = np.frombuffer(ex.b_count, dtype=np.int32).copy() if len(ex.b_count) else np.zeros(0, np.int32)
    starts = np.concatenate(([0], np.cumsum(count, dtype=np.int64)))
    cols = np.frombuffer(ex.w_col, dtype=np.int32).copy() if len(ex.w_col) else np.zeros(0, np.int32)
    letter = np.frombuffer(ex.w_letter, dtype=np.uint8).copy() if len(ex.w_letter) else np.zeros(0, np.uint8)
    value = np.frombuffer(ex.w_value, dtype=np.float64).copy() if len(ex.w_value) else np.zeros(0)
    b_line = np.frombuffer(ex.b_line, dtype=np.int32).copy() if len(ex.b_line) else np.zeros(0, np.int32)
    b_file = np.frombuffer(ex.b_file, dtype=np.int16).copy() if len(ex.b_file) else np.zeros(0, np.int16)
    words = Words(letter, value, count, _BlockColumns(cols, starts))
    try:
        program = interpret(words, filename, len(count), [], ex.program_names, False)
    except GCodeError as exc:
        b = exc.line - 1
        if 0 <= b < len(b_line):
            raise GCodeError(ex.sources[int(b_file[b])].filename, int(b_line[b]), exc.col, exc.what,
                             exc.expected) from None
        raise  # pragma: no cover
    if stopped is not None:
        raise stopped
    rows = program.line - 1  # the executed block of each row
    extra = dict(program.extra)
    if ex.offset_events:
        at = np.array([b for b, _ in ex.offset_events], dtype=np.int64)
        table = np.vstack([np.zeros(6), np.array([o for _, o in ex.offset_events])])
        extra["work_offset"] = table[np.searchsorted(at, rows, side="right")]
    if ex.tool_events:
        at = np.array([b for b, _ in ex.tool_events], dtype=np.int64)
        table = np.concatenate(([0.0], [t for _, t in ex.tool_events]))
        extra["tool_length_mm"] = table[np.searchsorted(at, rows, side="right")]
    if ex.spline_blocks:  # the blocks of each G5 / G5.1 (rs274 -g prints each as one NURBS_FEED)
        spline = np.zeros(len(count), dtype=np.int32)
        order = np.zeros(len(count), dtype=np.int8)
        for s, (b0, b1, k) in enumerate(ex.spline_blocks, 1):
            spline[b0:b1], order[b0:b1] = s, k
        extra["spline"], extra["spline_order"] = spline[rows], order[rows]
    if ex.probe_blocks:  # G38.x: 1 the probe move (rs274 -g prints STRAIGHT_PROBE), 2 the back-off after it
        probe = np.zeros(len(count), dtype=np.int8)
        for b, kind in ex.probe_blocks:
            probe[b] = kind
        extra["probe"] = probe[rows]
    if ex.sync_blocks:  # G33: the pitch K in mm per spindle revolution
        pitch = np.zeros(len(count))
        for b, k in ex.sync_blocks:
            pitch[b] = k
        extra["spindle_pitch_mm"] = pitch[rows]
    if len(ex.sources) > 1:
        extra["source_file"] = b_file[rows]
        extra["source_files"] = tuple(s.filename for s in ex.sources)
    delete = np.frombuffer(ex.b_delete, dtype=np.int8)[rows].astype(bool) if len(ex.b_delete) else \
        np.zeros(0, bool)
    axis_first = {ax: (int(b_line[ln - 1]), col) for ax, (ln, col) in program.axis_first.items()}
    return dataclasses.replace(program, line=b_line[rows] if len(rows) else b_line, block_delete=delete,
                               n_lines=n_lines, extra=extra, axis_first=axis_first)
