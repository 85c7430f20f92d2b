"""The per-block time account: each motion block's programmed time against the time its samples take.

The programmed time is the block's feed-measure length / F (``block_feed_lengths``: the X Y Z path, arcs as
arcs, or the rotary length of a rotary-only block), 1 / F minutes under G93, plus its dwell; rapids have none.
``block_time_account`` sets it beside the planned time (samples times the period) and the time lost,
``slowest_blocks`` picks the blocks that lose the most.  ``BlockAccount`` keeps the columns of a long program in
temporary files (``SpooledColumn``), a chunk of blocks at a time, with totals equal to the whole arrays' sums.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np


def block_feed_lengths(blocks) -> np.ndarray:
    """(nb,) each motion block's length in its feed measure: the X Y Z path (arcs and helices as such, full
    turns included: the linear interpolator's exact lengths), or the rotary length in deg of a rotary-only
    block."""
    from .interpolate.base import MEASURE_ROTARY
    from .blocks.segment import blocks_program_path

    if blocks.n == 0:
        return np.zeros(0)
    path, piece = blocks_program_path(blocks)
    xyz, rot = path.measure_lengths()
    return np.where(blocks.measure == MEASURE_ROTARY, rot[piece], xyz[piece])


def programmed_block_time_s(blocks) -> np.ndarray:
    """Programmed time (nb,) s of every motion block: its feed-measure length / F (``block_feed_lengths``),
    1 / F minutes under G93, plus the dwell programmed before it (and after the last); NaN for rapids (G0 has
    no programmed feed)."""
    if blocks.n == 0:
        return np.zeros(0)
    length = block_feed_lengths(blocks)
    minutes = np.where(blocks.feed_mode == 93, 1.0 / blocks.feed, length / blocks.feed)
    seconds = np.where(blocks.motion == 0, np.nan, 60.0 * minutes) + blocks.dwell_before_s
    seconds[-1] += blocks.dwell_after_s
    return seconds


def block_time_account(programmed_s: np.ndarray, block: np.ndarray, period_s: float, line: np.ndarray) -> dict:
    """Per motion block (columns, one list each): source line, programmed time, planned time (the samples
    that carry the block times the period) and the time lost (planned - programmed; NaN for rapids), with
    the totals over the feed blocks.  ``block`` (m,): motion block of each sample."""
    programmed_s = np.asarray(programmed_s, dtype=float)
    counts = np.bincount(np.asarray(block, dtype=np.int64), minlength=programmed_s.size)[:programmed_s.size]
    account = block_time_of_counts(programmed_s, counts, period_s, line)
    for key in ("programmed_s", "lost_s"):
        account[key] = _json_list(account[key])
    account["line"], account["planned_s"] = account["line"].tolist(), account["planned_s"].tolist()
    return account


def block_time_of_counts(programmed_s: np.ndarray, counts: np.ndarray, period_s: float, line: np.ndarray) -> dict:
    """``block_time_account`` from the samples of each block (nb,), its columns numpy arrays (NaN, not None,
    for rapids; ``stream_measures.dump_json`` writes them as the lists, a slice at a time)."""
    programmed_s = np.asarray(programmed_s, dtype=float)
    planned = np.asarray(counts)[:programmed_s.size] * float(period_s)
    lost = planned - programmed_s
    feed = np.isfinite(programmed_s)
    return {
        "line": np.asarray(line, dtype=np.int64),
        "programmed_s": programmed_s,
        "planned_s": planned,
        "lost_s": lost,
        "programmed_total_s": float(np.sum(programmed_s[feed])),
        "planned_total_s": float(np.sum(planned[feed])),
        "lost_total_s": float(np.sum(lost[feed])),
    }


def trajectory_block_time(blocks, rows: np.ndarray, period_s: float, programmed_s: np.ndarray | None = None) -> dict:
    """``block_time_account`` of a cncmotion trajectory whose samples carry program rows ``rows`` (its
    ``block``); ``programmed_s`` defaults to ``programmed_block_time_s(blocks)``.  (``compare`` and ``convert
    --report`` count a spool's samples per block a chunk at a time, ``block_time_of_counts``.)"""
    if programmed_s is None:
        programmed_s = programmed_block_time_s(blocks)
    block = np.clip(np.searchsorted(blocks.row, rows), 0, max(blocks.n - 1, 0))
    return block_time_account(programmed_s, block, period_s, blocks.line)


def _json_list(x: np.ndarray) -> list:
    """x as a list with None for NaN (JSON has no NaN)."""
    return [None if not np.isfinite(v) else v for v in np.asarray(x, dtype=float).tolist()]


SLICE_BLOCKS = 1 << 20     # blocks of a spooled account read at a time


def slowest_blocks(account: dict, n: int = 10) -> list[tuple[int, float, float, float]]:
    """The n feed blocks that lose the most time: (line, programmed s, planned s, lost s), worst first (equal
    losses in block order).  The columns (lists, arrays or ``SpooledColumn``) are read a slice at a time."""
    best = []                   # (-lost, block, line, programmed, planned) of the worst so far
    size = len(account["lost_s"])
    for a in range(0, size, SLICE_BLOCKS):
        lost = np.array(account["lost_s"][a:a + SLICE_BLOCKS], dtype=float)
        feed = np.flatnonzero(np.isfinite(lost))
        pick = feed[np.argsort(-lost[feed], kind="stable")[:n]]
        if not pick.size:
            continue
        cols = [np.asarray(account[k][a:a + SLICE_BLOCKS]) for k in ("line", "programmed_s", "planned_s")]
        best += [(-float(lost[i]), a + int(i), int(cols[0][i]), float(cols[1][i]), float(cols[2][i])) for i in pick]
        best = sorted(best)[:n]
    return [(line, programmed, planned, -neg) for neg, _, line, programmed, planned in best]


class SpooledColumn:
    """A per-block column kept in an unlinked temporary file: ``len``, slices (numpy arrays) and ``tolist()``;
    ``stream_measures.dump_json`` writes it as the list (NaN as null), a slice at a time."""

    ndim = 1

    def __init__(self, dtype):
        self.dtype = np.dtype(dtype).newbyteorder("<")
        self.file = tempfile.TemporaryFile(prefix=".cncmotion-account-")
        self.size = 0

    def append(self, values) -> None:
        data = np.ascontiguousarray(values, dtype=self.dtype)
        os.pwrite(self.file.fileno(), data.tobytes(), self.size * self.dtype.itemsize)
        self.size += data.size

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, key):
        if not isinstance(key, slice):
            return self[key:key + 1][0] if key >= 0 else self[self.size + key]
        a, b, step = key.indices(self.size)
        n = max(b - a, 0)
        out = np.frombuffer(os.pread(self.file.fileno(), n * self.dtype.itemsize, a * self.dtype.itemsize),
                            dtype=self.dtype)
        return out[::step] if step != 1 else out

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self[:], dtype=dtype)

    def tolist(self) -> list:
        return self[:].tolist()

    def total(self) -> float:
        """``np.sum`` of the column, exactly: numpy's pairwise summation replayed on slices."""
        def pairwise(a, b):
            if b - a <= SLICE_BLOCKS:
                return np.sum(self[a:b])
            half = (b - a) // 2
            half -= half % 8
            return pairwise(a, a + half) + pairwise(a + half, b)
        return float(pairwise(0, self.size)) if self.size else 0.0


class BlockAccount:
    """``block_time_of_counts`` of a program whose blocks are given a chunk at a time (``add``: their source
    lines, programmed times and samples, in program order), its columns ``SpooledColumn`` s (``result``)."""

    def __init__(self):
        self.line, self.programmed = SpooledColumn(np.int64), SpooledColumn(np.float64)
        self.counts = SpooledColumn(np.int64)

    def add(self, line, programmed_s, counts) -> None:
        self.line.append(line)
        self.programmed.append(programmed_s)
        self.counts.append(counts)

    def result(self, period_s: float) -> dict:
        planned, lost = SpooledColumn(np.float64), SpooledColumn(np.float64)
        feed_cols = [SpooledColumn(np.float64) for _ in range(3)]       # the feed blocks' values, for the totals
        for a in range(0, self.line.size, SLICE_BLOCKS):
            programmed = self.programmed[a:a + SLICE_BLOCKS]
            p = self.counts[a:a + SLICE_BLOCKS] * float(period_s)
            planned.append(p)
            lost.append(p - programmed)
            feed = np.isfinite(programmed)
            for col, values in zip(feed_cols, (programmed, p, p - programmed)):
                col.append(values[feed])
        out = {"line": self.line, "programmed_s": self.programmed, "planned_s": planned, "lost_s": lost}
        for key, col in zip(("programmed_total_s", "planned_total_s", "lost_total_s"), feed_cols):
            out[key] = col.total()
            col.file.close()
        return out
