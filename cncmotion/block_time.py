"""The per-block time account: each motion block's programmed time against the time its samples take.

The programmed time is the block's feed-measure length / F (``block_feed_lengths``: the X Y Z path, arcs as
arcs, or the rotary length of a rotary-only block), 1 / F minutes under G93, plus its dwell; rapids have none.
``block_time_account`` sets it beside the planned time (samples times the period) and the time lost,
``slowest_blocks`` picks the blocks that lose the most.
"""

from __future__ import annotations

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


def slowest_blocks(account: dict, n: int = 10) -> list[tuple[int, float, float, float]]:
    """The n feed blocks that lose the most time: (line, programmed s, planned s, lost s), worst first."""
    programmed, planned, lost = (np.array(account[k], dtype=float) for k in ("programmed_s", "planned_s", "lost_s"))
    feed = np.flatnonzero(np.isfinite(lost))
    order = feed[np.argsort(-lost[feed], kind="stable")[:n]]
    cols = (programmed, planned)
    return [(int(account["line"][i]), float(cols[0][i]), float(cols[1][i]), float(lost[i])) for i in order]
