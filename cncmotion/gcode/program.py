"""The parsed part program: one row per block, columnar numpy arrays (no Python object per block)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

AXES = ("x", "y", "z", "a", "b", "c")
"""Columns of ``Program.end``: X Y Z in mm, A B C in degrees."""

TCP_CODES = ("", "G43.4", "G43.5", "G49", "M428", "M429")
"""``Program.tcp_code`` indexes this tuple; 0 = no TCP switch in the block."""

STOP_CODES = (0, 1, 2, 30, 60)


@dataclass(frozen=True, eq=False)
class Program:
    """A part program as read, one row per block that carries at least one word.

    Per block (length ``n_blocks``):

    * ``line`` int32: 1-based source line.
    * ``motion`` int8: -1 none, 0/1/2/3 = G0/G1/G2/G3 executed by the block.  A block with axis words
      and no G word runs the modal motion; a block with an explicit G0-G3 and no axis words is a
      zero-length move (G2/G3: a full circle), exactly as LinuxCNC's interpreter runs it.
    * ``end`` float64 (n, 6): absolute end point after the block, x y z (mm) a b c (deg), G20 converted,
      G91 resolved, carried where unchanged; the program starts at all zeros (as rs274).  Rotary values
      are kept as written (past +-360 too).  The frame is the machine's axes less the tool length:
      program coordinates plus the G5x / G92 work offsets in effect (``extra['work_offset']``; all zero
      in a program without offsets), so it does not jump where an offset changes.
    * ``feed`` float64: under G94 the F in effect in mm/min (NaN before any F; any G93/G94 word resets it,
      as LinuxCNC does); under G93 the block's own F in 1/min (NaN in blocks without F).
    * ``feed_mode`` int8: 94 or 93.  ``plane`` int8: 17, 18 or 19.
    * ``arc_center`` float64 (n, 3): absolute x y z centre of G2/G3 blocks in mm (R form resolved; the
      coordinate along the plane normal is the start point's), NaN elsewhere.
    * ``arc_turns`` int32: P of G2/G3 (default 1), 0 in other blocks.
    * ``dwell_s`` float64: G4 P in seconds, 0 elsewhere.
    * ``stop`` bool: M0 M1 M2 M30 M60.  ``tool_change`` bool: M6.
    * ``tcp_code`` int8: index into ``TCP_CODES``.
    * ``spindle_rpm`` float64: S in effect (NaN before any S).  ``spindle_dir`` int8: +1 after M3, -1
      after M4, 0 at the start and after M5.  ``tool`` int32: T selected (-1 before any T).
    * ``path_mode`` int16: the path-control mode in effect, ten times its G number: 640 (G64, blending;
      LinuxCNC's mode at the start), 610 (G61, exact path), 611 (G61.1, exact stop).
    * ``path_tolerance_mm`` float64: G64 P in mm in effect (NaN under G61/G61.1, at the start and after
      G64 without P, which LinuxCNC reads as "blend with no tolerance bound").
    * ``path_naive_tolerance_mm`` float64: G64 Q in mm in effect, LinuxCNC's naive-cam tolerance (P where
      the G64 has no Q; NaN where ``path_tolerance_mm`` is).
    * ``block_delete`` bool: the block starts with ``/`` (kept: rs274's default block-delete switch is
      off; ``parse_text(..., block_delete=True)`` drops those blocks instead).

    M-code events (length = number of M words, source order): ``m_block`` int32 row index, ``m_code``
    int16 the M number.

    Program-level: ``filename``, ``axes_used`` (lower-case letters of the axis words present, in order
    x y z a b c), ``axis_first`` ({axis: (line, column)} of each axis's first word, for
    :meth:`check_axes`), ``program_names`` (the O numbers / <names> read), ``n_lines`` (lines in the file),
    ``extra``: per-block arrays of rarely used words, present only when the program has them:
    ``tcp_h`` (H of G43.4/G43.5, NaN elsewhere); from the executing interpreter (``execute``):
    ``work_offset`` (n, 6) G5x + G92 offsets in effect (mm, deg; program coordinates are ``end`` minus
    them), ``tool_length_mm`` (the G43 length in effect), ``source_file`` / ``source_files`` (the file
    of each block's ``line`` where subroutine files were called).
    """

    filename: str
    line: np.ndarray
    motion: np.ndarray
    end: np.ndarray
    feed: np.ndarray
    feed_mode: np.ndarray
    plane: np.ndarray
    arc_center: np.ndarray
    arc_turns: np.ndarray
    dwell_s: np.ndarray
    stop: np.ndarray
    tool_change: np.ndarray
    tcp_code: np.ndarray
    spindle_rpm: np.ndarray
    spindle_dir: np.ndarray
    tool: np.ndarray
    path_mode: np.ndarray
    path_tolerance_mm: np.ndarray
    path_naive_tolerance_mm: np.ndarray
    block_delete: np.ndarray
    m_block: np.ndarray
    m_code: np.ndarray
    axes_used: tuple = ()
    axis_first: dict = field(default_factory=dict)
    program_names: tuple = ()
    n_lines: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def n_blocks(self) -> int:
        return len(self.line)

    def tcp_state(self, on_codes=("G43.4", "G43.5", "M428"), off_codes=("G49", "M429"),
                  initial: bool = False) -> np.ndarray:
        """bool (n,): tool-tip coordinates (TCP) in effect for each block, the switch of a block applying
        to that block's own motion.  Codes are names from ``TCP_CODES``; a code in neither list leaves
        the state unchanged."""
        unknown = [c for c in (*on_codes, *off_codes) if c not in TCP_CODES[1:]]
        if unknown:
            raise ValueError(f"unknown TCP code(s) {unknown}; allowed: {TCP_CODES[1:]}")
        lut = np.full(len(TCP_CODES), -1, dtype=np.int8)
        for c in on_codes:
            lut[TCP_CODES.index(c)] = 1
        for c in off_codes:
            lut[TCP_CODES.index(c)] = 0
        event = lut[self.tcp_code]
        where = np.where(event >= 0, np.arange(self.n_blocks), -1)
        np.maximum.accumulate(where, out=where)
        state = np.where(where >= 0, event[np.maximum(where, 0)] == 1, bool(initial))
        return state

    def check_axes(self, machine_axes, machine_name="the machine"):
        """Refuse a program that names an axis ``machine_axes`` (letters) lacks, at the first such word."""
        from ..errors import GCodeError
        missing = [ax for ax in self.axes_used if ax not in machine_axes]
        if missing:
            ax = min(missing, key=lambda a: self.axis_first.get(a, (0, 0)))
            line, col = self.axis_first.get(ax, (0, 0))
            if col == 0 and line > 0:
                col = _column_of_letter(self.filename, line, ax)
            have = " ".join(a.upper() for a in AXES if a in machine_axes)
            raise GCodeError(self.filename, line, col, f"{ax.upper()} word for an axis {machine_name} does not have",
                             f"words of its axes {have}")

    def m_codes_of_block(self, row: int) -> np.ndarray:
        """The M numbers of one block (for reports; the arrays are the interface)."""
        lo, hi = np.searchsorted(self.m_block, [row, row + 1])
        return self.m_code[lo:hi]

    def rows(self, first: int, stop: int) -> "Program":
        """Rows [first, stop) as a Program of their own (the columns are absolute, so the rows keep their values;
        the M-code events are renumbered, per-block ``extra`` arrays sliced): a program handed on a chunk of rows
        at a time (``cncmotion.streaming``)."""
        from dataclasses import fields, replace
        n = self.n_blocks
        per_block = {f.name: getattr(self, f.name)[first:stop] for f in fields(self)
                     if isinstance(getattr(self, f.name), np.ndarray) and f.name not in ("m_block", "m_code")}
        lo, hi = np.searchsorted(self.m_block, [first, stop])
        extra = {k: (v[first:stop] if isinstance(v, np.ndarray) and v.shape[:1] == (n,) else v)
                 for k, v in self.extra.items()}
        return replace(self, **per_block, m_block=(self.m_block[lo:hi] - first).astype(self.m_block.dtype),
                       m_code=self.m_code[lo:hi], extra=extra)

    def __repr__(self):
        return (f"Program({self.filename!r}, {self.n_blocks} blocks, axes {''.join(self.axes_used)}, "
                f"{self.n_lines} lines)")


def _column_of_letter(filename, line, letter):
    """1-based column of the first word ``letter`` on ``line`` of the file (outside comments), 1 if unknown."""
    try:
        with open(filename, "rb") as f:
            for k, raw in enumerate(f, 1):
                if k == line:
                    text = raw.decode("utf-8", "replace")
                    break
            else:
                return 1
    except OSError:
        return 1
    depth = 0
    for i, ch in enumerate(text):
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif ch == ";" and depth == 0:
            break
        elif depth == 0 and ch.lower() == letter:
            return i + 1
    return 1
