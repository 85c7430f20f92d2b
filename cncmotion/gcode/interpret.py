"""Words -> blocks: modal state, units, distance modes and arc centres, vectorized over blocks.

The rules are LinuxCNC's rs274 (checked against ``rs274 -g``): the program starts at all zeros in G17
G21 G90 G91.1 G94 G80 with no feed; a G93 or G94 word resets the feed (an F in the same block is
applied after it); under G93 every G1/G2/G3 needs its own F; an F number is read in the units active
at the move; arc centre and radius tolerances are those of LinuxCNC 2.9 (``interp_arc.cc``).

``interpret`` checks the words (N first in a block, no letter twice, G and M codes known, supported and one per
modal group, the program cut at the first M2 / M30); ``_build`` turns the modal groups into the ``Program``'s
columns.  Beside it: ``word_blocks`` (the words grouped into blocks, located errors), ``carry`` (modal values and
end points carried forward), ``arcs`` (G2 / G3 centres and checks).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..units import MM_PER_INCH
from . import codes as C
from .arcs import _arcs
from .carry import _carry, _resolve_ends
from .lexer import NeedsExecution, Words
from .program import AXES, STOP_CODES, TCP_CODES, Program
from .word_blocks import _AXIS_LETTERS, _G, _L, _M, _N, _Blocks, _check_unique, _letter_name


@dataclass
class ModalState:
    """The modal state a block starts in: the program's start (the defaults) or where the blocks before left it
    (``after``: a program read a chunk of lines at a time, ``gcode.chunks``).  Codes are ten times the G
    number; ``feed_number`` is the F number in effect as written (in the units at the move); ``ended``: an M2 /
    M30 was read (nothing after it runs)."""

    units: int = 210
    distance: int = 900
    arc_distance: int = 911
    plane: int = 170
    feed_mode: int = 940
    motion: int = 800
    feed_number: float = np.nan
    path_mode: int = 640
    path_tolerance_mm: float = np.nan
    path_naive_tolerance_mm: float = np.nan
    spindle_dir: int = 0
    spindle_rpm: float = np.nan
    tool: int = -1
    end: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ended: bool = False
    after: "ModalState | None" = field(default=None, repr=False)


def interpret(words: Words, filename: str, n_lines: int, block_delete_lines, program_names,
              block_delete: bool, state: ModalState | None = None) -> Program:
    """The Program of the lexer's ``words`` from the modal ``state`` (default: the program's start); the state
    after the last block is left in ``state.after`` where a state was given."""
    # block delete switch on: drop the '/' lines
    if block_delete and len(block_delete_lines):
        words = words.select(~np.isin(words.line, np.asarray(block_delete_lines, dtype=np.int32)))
    # N: only first in the block, a non-negative integer; then dropped
    bl = _Blocks(words, filename)
    if bl.n_words_of(_N):
        nk = bl.words_of(_N)
        n_rows, v = bl.blocks_and_values(_N)
        bad = np.flatnonzero(nk != bl.start[n_rows])
        if len(bad):
            bl.fail_word(nk[bad[0]], "N word (line number) not at the start of the block",
                         "N only as the first word of a block")
        bad = np.flatnonzero((v < 0) | (v != np.rint(v)))
        if len(bad):
            bl.fail_word(nk[bad[0]], f"N{v[bad[0]]:g} is not a whole number", "N followed by digits")
        bl.check()  # (so one N a block, its first word)
        keep = np.ones(len(words), dtype=bool)
        keep[nk] = False
        words = words.without_letter(_N, keep, bl.line[n_rows] - 1)
        bl = _Blocks(words, filename)
    w = words

    # a letter twice in a block (G and M words are checked by modal group below)
    for lt in range(26):
        if lt in (_G, _M):
            continue
        if bl.n_words_of(lt) > 1:
            b = bl.blocks_and_values(lt)[0]
            dup = np.flatnonzero(b[1:] == b[:-1])
            if len(dup):
                idx = bl.words_of(lt)
                k0, k = int(idx[dup[0]]), int(idx[dup[0] + 1])
                bl.fail_word(k, f"{_letter_name(bl, k)} word appears twice in the block (first at column "
                             f"{w.col(k0)})", f"one {_letter_name(bl, k)} word per block")

    # G codes: known, accepted, one per modal group (the words' indices are found only for an error)
    gblk, gv = bl.blocks_and_values(_G)
    g10 = np.rint(gv * 10.0)
    g_bad = (np.abs(gv * 10.0 - g10) > 1e-6) | (g10 < 0) | (g10 >= C.G_MAX10)
    g10 = np.where(g_bad, 0, g10).astype(np.int64)
    g_group = np.where(g_bad, 0, C.G_GROUP_LUT.take(g10))
    executed = np.flatnonzero(g_group == -2)
    if len(executed):
        k = int(bl.words_of(_G)[executed[0]])
        raise NeedsExecution(filename, int(bl.line[bl.blk[k]]), 1, C.g_name(int(g10[executed[0]])))
    bad = np.flatnonzero(g_group <= 0)
    if len(bad):
        k = bl.words_of(_G)[bad[0]]
        code = int(g10[bad[0]])
        if g_group[bad[0]] < 0:
            bl.fail_word(k, f"{C.g_name(code)} is not supported: {C.G_REFUSED[code]}",
                         "a program without it")
        else:
            bl.fail_word(k, f"unknown G code G{float(w.value[k]):g}", "a G code of RS274NGC / ISO 6983")
    known = g_group > 0  # unknown codes were refused above
    _check_unique(bl, lambda: bl.words_of(_G)[known], gblk[known], g_group[known].astype(np.int64),
                  lambda k0, k: (
                      f"G{float(w.value[k]):g} and G{float(w.value[k0]):g} are both in modal group "
                      f"{C.G_GROUP_NAMES[int(g_group[np.searchsorted(bl.words_of(_G), k)])]}",
                      "at most one G code of each modal group per block"))

    # M codes: whole, known, one per group
    mblk, mv = bl.blocks_and_values(_M)
    m_bad = (mv != np.rint(mv)) | (mv < 0) | (mv >= C.M_MAX)
    bad = np.flatnonzero(m_bad)
    if len(bad):
        bl.fail_word(bl.words_of(_M)[bad[0]], f"M{mv[bad[0]]:g} is not a known M code",
                     "M followed by a whole number")
    mcode = np.where(m_bad, 0, mv).astype(np.int64)
    m_group = C.M_GROUP_LUT[mcode]
    executed = np.flatnonzero(m_group == -2)
    if len(executed):
        raise NeedsExecution(filename, int(bl.line[mblk[executed[0]]]), 1, f"M{int(mcode[executed[0]])}")
    bad = np.flatnonzero(m_group <= 0)
    if len(bad):
        code = int(mcode[bad[0]])
        if m_group[bad[0]] < 0:
            bl.fail_word(bl.words_of(_M)[bad[0]], f"M{code} is not supported: {C.M_REFUSED[code]}",
                         "a program without it")
        else:
            bl.fail_word(bl.words_of(_M)[bad[0]], f"unknown M code M{code}", "an M code of RS274NGC / LinuxCNC")
    known = m_group > 0
    _check_unique(bl, lambda: bl.words_of(_M)[known], mblk[known], m_group[known].astype(np.int64),
                  lambda k0, k: (
                      f"M{float(w.value[k]):g} and M{float(w.value[k0]):g} are both in modal group "
                      f"{C.M_GROUP_NAMES[int(m_group[np.searchsorted(bl.words_of(_M), k)])]}",
                      "at most one M code of each group per block"))
    bl.check()

    # the program ends at the first M2 / M30 (LinuxCNC reads no further)
    state = state if state is not None else ModalState()
    ends = np.flatnonzero(np.isin(mcode, (2, 30)))
    if len(ends):
        last_block = int(mblk[ends[0]])
        cut = bl.start[last_block + 1] if last_block + 1 < bl.n else len(w)
        if cut < len(w):
            w = w.select(np.arange(len(w)) < cut)
            bl = _Blocks(w, filename)
            sel = gblk <= last_block  # (the blocks before the cut keep their numbers)
            gblk, g10, g_group = gblk[sel], g10[sel], g_group[sel]
            sel = mblk <= last_block
            mblk, mcode, m_group = mblk[sel], mcode[sel], m_group[sel]
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        program = _build(bl, gblk, g10, g_group, mblk, mcode, m_group, n_lines, program_names, state,
                         ended=bool(len(ends)))
    # block delete switch off (rs274's default): the '/' blocks are kept and marked
    if not block_delete and len(block_delete_lines) and program.n_blocks:
        program.block_delete[:] = np.isin(program.line - 1, np.asarray(block_delete_lines, dtype=np.int32))
    return program


class _GroupCodes(dict):
    """Per-block code (ten times the G number, int16; -1 = none) of each modal group, built when first
    asked for; groups absent from the program share one read-only array."""

    def __init__(self, bl, gblk, g10, g_group):
        super().__init__()
        self.args = (bl, gblk, g10, g_group)
        self.none = np.full(bl.n, -1, dtype=np.int16)
        self.none.flags.writeable = False

    def __missing__(self, group):
        bl, gblk, g10, g_group = self.args
        sel = np.flatnonzero(g_group == group)
        if len(sel) == 0:
            out = self.none
        else:
            out = np.full(bl.n, -1, dtype=np.int16)
            out[gblk.take(sel)] = g10.take(sel)
        self[group] = out
        return out

    def modal(self, group, initial):
        """The code of ``group`` in effect in each block (``initial`` before the first), carried from
        the group's G words (no per-block codes made)."""
        bl, gblk, g10, g_group = self.args
        sel = np.flatnonzero(g_group == group)
        return _carry(gblk.take(sel), g10.take(sel).astype(np.int16), bl.n, initial)


def _build(bl: _Blocks, gblk, g10, g_group, mblk, mcode, m_group, n_lines, program_names, state: ModalState,
           ended: bool) -> Program:
    """The Program from the blocks, the G words' blocks ``gblk``, codes ``g10`` (ten times the
    number) and groups, and the M words' blocks ``mblk``, codes and groups (in source order)."""
    n = bl.n
    gc = _GroupCodes(bl, gblk, g10, g_group)
    present = bl.letters_present()
    absent = np.full(n, np.nan)
    absent.flags.writeable = False

    # everything taken from the words first (the end points, the largest, first of all), then the
    # word arrays are let go (peak memory)
    units10 = gc.modal(C.G_UNITS, state.units)
    units = units10 // 10
    scale = np.where(units == 20, MM_PER_INCH, 1.0)
    distance = gc.modal(C.G_DISTANCE, state.distance)
    end, has_axis = _resolve_ends(bl, present, distance == 910, scale if (units == 20).any() else None, state.end)
    words_of_block = {ch: bl.per_block(_L[ch]) if _L[ch] in present else absent for ch in "FSTIJKRPQH"}
    axis_first = {}
    for ax, ch in zip(AXES, _AXIS_LETTERS):  # where each axis is first named (a machine without it refuses there)
        if _L[ch] in present:
            if bl.w.groups is not None:  # the fast path: the line only (no per-word arrays); the column when asked
                axis_first[ax] = (int(bl.line[bl.w.groups[_L[ch]][0][0]]), 0)
            else:
                k = int(np.argmax(bl.w.letter == _L[ch]))
                axis_first[ax] = (int(bl.line[bl.blk[k]]), bl.w.col(k))
    mblk = mblk.astype(np.int32)
    bl.release_words()

    def col(ch):
        return words_of_block[ch]

    arc_distance = gc.modal(C.G_ARC_DISTANCE, state.arc_distance)
    arc_absolute = arc_distance == 901
    plane10 = gc.modal(C.G_PLANE, state.plane)
    plane = (plane10 // 10).astype(np.int8)
    feed_mode10 = gc.modal(C.G_FEED_MODE, state.feed_mode)
    feed_mode = (feed_mode10 // 10).astype(np.int8)

    # motion
    explicit = gc[C.G_MOTION]
    modal_motion = gc.modal(C.G_MOTION, state.motion)
    motion = np.where((explicit >= 0) & (explicit <= 30), explicit,
                      np.where(has_axis, modal_motion, -1))
    bad = np.flatnonzero(has_axis & (motion == 800))
    if len(bad):
        b = int(bad[0])
        if explicit[b] == 800:
            bl.fail(b, "G", "axis words with G80 (G80 cancels the motion mode)",
                           "G0, G1, G2 or G3 with axis words")
        bl.fail(b, _AXIS_LETTERS, "axis words without a motion mode in effect",
                       "G0, G1, G2 or G3 before (or in) the first block with axis words")
    motion = np.where(motion == 800, -1, motion // 10).astype(np.int8)

    # words that need a G code to use them
    dwell_block = gc[C.G_NONMODAL] == 40
    g64_block = gc[C.G_PATH] == 640
    is_arc = motion >= 2
    tcp_g = gc[C.G_TOOL_LENGTH]
    rule = {"I": (is_arc, "I word with no G2 or G3 to use it"), "J": (is_arc, "J word with no G2 or G3 to use it"),
            "K": (is_arc, "K word with no G2 or G3 to use it"), "R": (is_arc, "R word with no G2 or G3 to use it"),
            "P": (is_arc | dwell_block | g64_block, "P word with no G2, G3, G4 or G64 to use it"),
            "Q": (g64_block, "Q word with no G64 to use it"),
            "H": ((tcp_g == 434) | (tcp_g == 435), "H word with no G43.4 or G43.5 to use it")}
    vals = {}
    for ch, (allowed, what) in rule.items():
        v = col(ch)
        bad = np.flatnonzero(~np.isnan(v) & ~allowed) if _L[ch] in present else ()
        if len(bad):
            bl.fail(int(bad[0]), ch, what, "the word only in a block that uses it")
        vals[ch] = v

    # F S T
    f = col("F")
    bad = np.flatnonzero(f < 0)
    if len(bad):
        bl.fail(int(bad[0]), "F", f"negative feed F{f[bad[0]]:g}", "F >= 0")
    s = col("S")
    bad = np.flatnonzero(s < 0) if _L["S"] in present else ()
    if len(bad):
        bl.fail(int(bad[0]), "S", f"negative spindle speed S{s[bad[0]]:g}", "S >= 0")
    t = col("T")
    bad = np.flatnonzero(~np.isnan(t) & ((t < 0) | (t != np.rint(t)) | (t > 2**31 - 1))) if _L["T"] in present else ()
    if len(bad):
        bl.fail(int(bad[0]), "T", f"T{t[bad[0]]:g} is not a tool number", "T followed by a whole number >= 0")

    bl.check()  # a bad F/S/T is reported before what it causes
    has_f = ~np.isnan(f)
    mode_word = gc[C.G_FEED_MODE] >= 0
    feed_rows = np.flatnonzero(has_f | mode_word)  # the F in effect is the last F; a G93/G94 word resets it
    feed_number = _carry(feed_rows, f[feed_rows], n, state.feed_number)
    feed = np.where(feed_mode == 93, f, feed_number * scale)
    feeding = (motion >= 1)
    bad = np.flatnonzero(feeding & (feed_mode == 93) & ~has_f)
    if len(bad):
        bl.fail(int(bad[0]), "G" + _AXIS_LETTERS, "G93 inverse-time feed motion without an F word",
                       "an F word in every G1, G2, G3 block under G93")
    bad = np.flatnonzero(feeding & ~(feed > 0))
    if len(bad):
        b = int(bad[0])
        what = "feed motion with zero feed rate F0" if feed[b] == 0 else "feed motion with no feed rate"
        j = int(np.searchsorted(feed_rows, b, side="right")) - 1
        last = int(feed_rows[j]) if j >= 0 else -1
        if feed_mode[b] == 94 and np.isnan(feed[b]) and last >= 0 and mode_word[last]:
            what += f" (the G93/G94 word on line {int(bl.line[last])} reset it)"
        bl.fail(b, "G" + _AXIS_LETTERS, what, "an F word > 0 before or in this block")

    # end points

    # arcs
    arc_center = np.full((n, 3), np.nan)
    arc_turns = np.zeros(n, dtype=np.int32)
    ia = np.flatnonzero(is_arc)
    if len(ia):
        _arcs(bl, ia, motion, plane, end, scale, units, arc_absolute, vals, arc_center, arc_turns, state.end)

    # dwell
    dwell_s = np.zeros(n)
    idw = np.flatnonzero(dwell_block)
    if len(idw):
        p = vals["P"][idw]
        bad = np.flatnonzero(np.isnan(p) | (p < 0))
        if len(bad):
            b = int(idw[bad[0]])
            bl.fail(b, "GP", "G4 dwell without a P word" if np.isnan(p[bad[0]]) else
                           f"negative dwell P{p[bad[0]]:g}", "G4 P<seconds >= 0>")
        bad = np.flatnonzero(motion[idw] >= 0)
        if len(bad):
            bl.fail(int(idw[bad[0]]), "G", "G4 dwell and a motion in one block",
                           "G4 in a block of its own (LinuxCNC would dwell before the move)")
        dwell_s[idw] = p

    # path control: G61 / G61.1 / G64 P Q (mm); Q defaults to P, as LinuxCNC's naive-cam tolerance
    path = gc[C.G_PATH]
    rows = np.flatnonzero(path >= 0)
    code, p_at, q_at, scale_at = path[rows], vals["P"][rows], vals["Q"][rows], scale[rows]
    path_mode = _carry(rows, code, n, np.int16(state.path_mode))
    path_tol = _carry(rows, np.where(code == 640, p_at * scale_at, np.nan), n, state.path_tolerance_mm)
    path_naive = _carry(rows, np.where(code == 640, np.where(np.isnan(q_at), p_at, q_at) * scale_at, np.nan), n,
                        state.path_naive_tolerance_mm)

    # M codes
    stop = np.zeros(n, dtype=bool)
    stop[mblk[np.isin(mcode, STOP_CODES)]] = True
    tool_change = np.zeros(n, dtype=bool)
    tool_change[mblk[mcode == 6]] = True
    sp = np.full(n, -2, dtype=np.int8)
    for code, d in ((3, 1), (4, -1), (5, 0)):
        sp[mblk[mcode == code]] = d
    rows = np.flatnonzero(sp > -2)
    spindle_dir = _carry(rows, sp[rows], n, state.spindle_dir).astype(np.int8)
    rows = np.flatnonzero(~np.isnan(s)) if _L["S"] in present else ()
    spindle_rpm = _carry(rows, s[rows], n, state.spindle_rpm) if len(rows) else np.full(n, state.spindle_rpm)
    rows = np.flatnonzero(~np.isnan(t)) if _L["T"] in present else ()
    tool = (_carry(rows, t[rows], n, float(state.tool)).astype(np.int32) if len(rows)
            else np.full(n, state.tool, dtype=np.int32))

    # TCP switches
    tcp_code = np.zeros(n, dtype=np.int8)
    for code10, name in ((434, "G43.4"), (435, "G43.5"), (490, "G49")):
        tcp_code[tcp_g == code10] = TCP_CODES.index(name)
    for code, name in ((428, "M428"), (429, "M429")):
        rows = mblk[mcode == code]
        clash = rows[tcp_code[rows] != 0]
        if len(clash):
            bl.fail(int(clash[0]), "M", f"two TCP switches in one block ({TCP_CODES[tcp_code[clash[0]]]} "
                           f"and {name})", "one TCP switch per block")
        tcp_code[rows] = TCP_CODES.index(name)

    bl.check()
    axes_used = tuple(ax for ax, ch in zip(AXES, _AXIS_LETTERS) if _L[ch] in present)
    block_delete = np.zeros(n, dtype=bool)
    extra = {}
    if _L["H"] in present:
        extra["tcp_h"] = vals["H"]
    if n:
        state.after = replace(state, units=int(units10[-1]), distance=int(distance[-1]),
                              arc_distance=int(arc_distance[-1]), plane=int(plane10[-1]),
                              feed_mode=int(feed_mode10[-1]), motion=int(modal_motion[-1]),
                              feed_number=float(feed_number[-1]), path_mode=int(path_mode[-1]),
                              path_tolerance_mm=float(path_tol[-1]), path_naive_tolerance_mm=float(path_naive[-1]),
                              spindle_dir=int(spindle_dir[-1]), spindle_rpm=float(spindle_rpm[-1]),
                              tool=int(tool[-1]), end=tuple(float(v) for v in end[-1]), ended=ended, after=None)
    else:
        state.after = replace(state, ended=ended, after=None)
    return Program(
        filename=bl.filename, line=bl.line, motion=motion, end=end, feed=feed, feed_mode=feed_mode,
        plane=plane, arc_center=arc_center, arc_turns=arc_turns, dwell_s=dwell_s, stop=stop,
        tool_change=tool_change, tcp_code=tcp_code, spindle_rpm=spindle_rpm, spindle_dir=spindle_dir,
        tool=tool, path_mode=path_mode, path_tolerance_mm=path_tol, path_naive_tolerance_mm=path_naive,
        block_delete=block_delete, m_block=mblk,
        m_code=mcode.astype(np.int16), axes_used=axes_used, axis_first=axis_first, program_names=tuple(program_names),
        n_lines=n_lines, extra=extra)
