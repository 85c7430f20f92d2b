"""Words -> blocks: modal state, units, distance modes and arc centres, vectorized over blocks.

The rules are LinuxCNC's rs274 (checked against ``rs274 -g``): the program starts at all zeros in G17
G21 G90 G91.1 G94 G80 with no feed; a G93 or G94 word resets the feed (an F in the same block is
applied after it); under G93 every G1/G2/G3 needs its own F; an F number is read in the units active
at the move; arc centre and radius tolerances are those of LinuxCNC 2.9 (``interp_arc.cc``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GCodeError
from . import codes as C
from .lexer import NeedsExecution, Words
from .program import AXES, STOP_CODES, TCP_CODES, Program

MM_PER_INCH = 25.4
# LinuxCNC 2.9 arc tolerances (rs274ngc_interp.hh), in program units
RADIUS_TOLERANCE = {21: 0.00005 * MM_PER_INCH, 20: 0.00005}
SPIRAL_ABS_TOLERANCE = {21: 2 * 0.01 * math.sqrt(2), 20: 2 * 0.001 * math.sqrt(2)}
SPIRAL_REL_TOLERANCE = 0.001
TINY = 1e-12

_L = {ch: ord(ch) - 65 for ch in "ABCFGHIJKMNPQRSTXYZ"}
_AXIS_LETTERS = "XYZABC"
_G, _M, _N = _L["G"], _L["M"], _L["N"]


class _Blocks:
    """Word arrays grouped into blocks (words of one source line), with error location helpers."""

    def __init__(self, words: Words, filename: str):
        self.w = words
        self.filename = filename
        self.faults: list[GCodeError] = []
        self.line = np.flatnonzero(words.count > 0).astype(np.int32)
        self.line += 1
        self.n = len(self.line)
        self._start = None
        self._blk = None
        self._order = None
        self._bounds = None
        self._groups = None

    @property
    def start(self):
        """int64 per block: the index of its first word (built when first asked for)."""
        if self._start is None:
            per_block = self.w.count[self.line - 1].astype(np.int64)
            self._start = np.cumsum(per_block) - per_block
        return self._start

    @property
    def blk(self):
        """int32 per word: its block (built when first asked for: the lexer's letter-sorted arrays
        already give the blocks of each letter's words)."""
        if self._blk is None:
            per_block = np.diff(self.start, append=len(self.w))
            self._blk = np.repeat(np.arange(self.n, dtype=np.int32), per_block)
        return self._blk

    def fail_word(self, k, what, expected=None):
        self.faults.append(self.error_at_word(k, what, expected))

    def fail(self, b, letters, what, expected=None):
        self.faults.append(self.error(b, letters, what, expected))

    def check(self):
        """Raise the earliest (line, column) fault found so far: vectorized checks run over the whole
        program, so the first one to fire need not be the first in the file."""
        if self.faults:
            raise min(self.faults, key=lambda e: (e.line, e.col))

    def error_at_word(self, k, what, expected=None):
        k = int(k)
        return GCodeError(self.filename, int(self.line[self.blk[k]]), self.w.col(k), what, expected)

    def col_of(self, b, letters):
        """Column of the first word of block ``b`` whose letter is in ``letters`` (else the first word)."""
        lo = int(self.start[b])
        hi = int(self.start[b + 1]) if b + 1 < self.n else len(self.w)
        want = {ord(ch) - 65 for ch in letters}
        for k in range(lo, hi):
            if int(self.w.letter[k]) in want:
                return self.w.col(k)
        return self.w.col(lo)

    def error(self, b, letters, what, expected=None):
        return GCodeError(self.filename, int(self.line[b]), self.col_of(b, letters), what, expected)

    def _sort(self):
        """The words grouped by letter: the lexer's per-letter blocks and values (then the word indices
        of a letter are found when asked for), else one stable radix sort of all letters."""
        if self._bounds is None:
            if self.w.groups is not None:
                self._groups = self.w.groups
                sizes = [0 if g is None else len(g[1]) for g in self._groups]
                self._bounds = np.concatenate(([0], np.cumsum(sizes)))
                self._order = {}
            else:
                self._order = np.argsort(self.w.letter, kind="stable").astype(np.int32)
                self._bounds = np.concatenate(([0], np.cumsum(np.bincount(self.w.letter, minlength=26))))

    def n_words_of(self, letter):
        """How many words have ``letter``."""
        self._sort()
        return int(self._bounds[letter + 1] - self._bounds[letter])

    def words_of(self, letter):
        """Indices (ascending) of the words with ``letter``."""
        self._sort()
        if isinstance(self._order, dict):
            if letter not in self._order:
                self._order[letter] = np.flatnonzero(self.w.letter == letter)
            return self._order[letter]
        return self._order[self._bounds[letter]:self._bounds[letter + 1]]

    def blocks_and_values(self, letter):
        """(block int32, value float64) of the words with ``letter``, in ascending word order: the
        lexer's arrays where it made them, else gathered."""
        self._sort()
        if self._groups is not None:
            group = self._groups[letter]
            return group if group is not None else (np.empty(0, np.int32), np.empty(0))
        k = self.words_of(letter)
        return self.blk.take(k), self.w.value.take(k)  # (take: faster than [] gathers)

    def release_words(self):
        """Let the word values, the block of each word and the letter order go (errors found later
        still name columns: they need only the letters and the source)."""
        self.w.value = self._blk = self._order = self._bounds = self._groups = None

    def letters_present(self):
        """The set of letter numbers (0 = 'A') of the words."""
        self._sort()
        return set(np.flatnonzero(np.diff(self._bounds)).tolist())

    def per_block(self, letter, fill=np.nan):
        """Value of ``letter`` in each block (``fill`` where absent); duplicates were refused before."""
        out = np.full(self.n, fill, dtype=np.float64)
        rows, values = self.blocks_and_values(letter)
        out[rows] = values
        return out


def _carry(rows, values, n, initial):
    """Per block (``n``): ``values[j]`` from block ``rows[j]`` (strictly ascending) until the next row
    given, ``initial`` before the first; the dtype of ``values``."""
    out = np.empty(n, dtype=values.dtype)
    _carry_into(out, _carry_plan(rows, n), values, initial)
    return out


_BIT = (np.uint32(1) << np.arange(32, dtype=np.uint32)).astype(np.uint32)


def _check_unique(bl: _Blocks, items_of, blk, key, what_of):
    """Refuse a block where two words (in blocks ``blk``, ascending) share ``key`` (< 32, per word).
    ``items_of()`` gives the words' indices (found only for an error); ``what_of(k0, k)`` describes the
    clash of words k0 and k."""
    multi = np.flatnonzero(blk[1:] == blk[:-1])  # only blocks with two or more of these words can clash
    if not len(multi):
        return
    keep = np.zeros(len(blk), dtype=bool)
    keep[multi] = True
    keep[multi + 1] = True
    blk, key = blk[keep], key[keep]
    seg = np.flatnonzero(np.concatenate(([True], blk[1:] != blk[:-1])))
    bits = _BIT[key]
    total = np.add.reduceat(bits, seg)
    union = np.bitwise_or.reduceat(bits, seg)
    bad = np.flatnonzero(total != union)
    if len(bad):
        items = items_of()[keep]
        lo = seg[bad[0]]
        hi = seg[bad[0] + 1] if bad[0] + 1 < len(seg) else len(items)
        seen = {}
        for j in range(lo, hi):
            kk = int(key[j])
            if kk in seen:
                what, expected = what_of(int(items[seen[kk]]), int(items[j]))
                bl.fail_word(int(items[j]), what, expected)
                return
            seen[kk] = j


def _letter_name(bl, k):
    return chr(int(bl.w.letter[k]) + 65)


def _word_text(bl, k):
    v = float(bl.w.value[k])
    return f"{_letter_name(bl, k)}{v:g}"


def interpret(words: Words, filename: str, n_lines: int, block_delete_lines, program_names,
              block_delete: bool) -> Program:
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
        return _build(bl, gblk, g10, g_group, mblk, mcode, m_group, n_lines, program_names)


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


def _build(bl: _Blocks, gblk, g10, g_group, mblk, mcode, m_group, n_lines, program_names) -> Program:
    """The Program from the blocks, the G words' blocks ``gblk``, codes ``g10`` (ten times the
    number) and groups, and the M words' blocks ``mblk``, codes and groups (in source order)."""
    n = bl.n
    gc = _GroupCodes(bl, gblk, g10, g_group)
    present = bl.letters_present()
    absent = np.full(n, np.nan)
    absent.flags.writeable = False

    # everything taken from the words first (the end points, the largest, first of all), then the
    # word arrays are let go (peak memory)
    units = gc.modal(C.G_UNITS, 210) // 10
    scale = np.where(units == 20, MM_PER_INCH, 1.0)
    distance = gc.modal(C.G_DISTANCE, 900)
    end, has_axis = _resolve_ends(bl, present, distance == 910, scale if (units == 20).any() else None)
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

    arc_absolute = gc.modal(C.G_ARC_DISTANCE, 911) == 901
    plane = (gc.modal(C.G_PLANE, 170) // 10).astype(np.int8)
    feed_mode = (gc.modal(C.G_FEED_MODE, 940) // 10).astype(np.int8)

    # motion
    explicit = gc[C.G_MOTION]
    modal_motion = gc.modal(C.G_MOTION, 800)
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
    feed_number = _carry(feed_rows, f[feed_rows], n, np.nan)
    feed = np.where(feed_mode == 93, f, feed_number * scale)
    del feed_number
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
        _arcs(bl, ia, motion, plane, end, scale, units, arc_absolute, vals, arc_center, arc_turns)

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
    path_mode = _carry(rows, code, n, np.int16(640))
    path_tol = _carry(rows, np.where(code == 640, p_at * scale_at, np.nan), n, np.nan)
    path_naive = _carry(rows, np.where(code == 640, np.where(np.isnan(q_at), p_at, q_at) * scale_at, np.nan), n,
                        np.nan)

    # M codes
    stop = np.zeros(n, dtype=bool)
    stop[mblk[np.isin(mcode, STOP_CODES)]] = True
    tool_change = np.zeros(n, dtype=bool)
    tool_change[mblk[mcode == 6]] = True
    sp = np.full(n, -2, dtype=np.int8)
    for code, d in ((3, 1), (4, -1), (5, 0)):
        sp[mblk[mcode == code]] = d
    rows = np.flatnonzero(sp > -2)
    spindle_dir = _carry(rows, sp[rows], n, 0).astype(np.int8)
    rows = np.flatnonzero(~np.isnan(s)) if _L["S"] in present else ()
    spindle_rpm = _carry(rows, s[rows], n, np.nan) if len(rows) else np.full(n, np.nan)
    rows = np.flatnonzero(~np.isnan(t)) if _L["T"] in present else ()
    tool = _carry(rows, t[rows], n, -1.0).astype(np.int32) if len(rows) else np.full(n, -1, dtype=np.int32)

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
    return Program(
        filename=bl.filename, line=bl.line, motion=motion, end=end, feed=feed, feed_mode=feed_mode,
        plane=plane, arc_center=arc_center, arc_turns=arc_turns, dwell_s=dwell_s, stop=stop,
        tool_change=tool_change, tcp_code=tcp_code, spindle_rpm=spindle_rpm, spindle_dir=spindle_dir,
        tool=tool, path_mode=path_mode, path_tolerance_mm=path_tol, path_naive_tolerance_mm=path_naive,
        block_delete=block_delete, m_block=mblk,
        m_code=mcode.astype(np.int16), axes_used=axes_used, axis_first=axis_first, program_names=tuple(program_names),
        n_lines=n_lines, extra=extra)


def _resolve_ends(bl, present, incremental, scale=None):
    """Absolute end points (n, 6) and has_axis (bool (n,), the block has an axis word): each axis
    carried forward from 0 from the blocks that give it; X Y Z times ``scale`` (mm per program unit)
    if given; G91 words add to the previous value.  Axes given in the same blocks (the usual 5-axis
    line) share one plan of the carry."""
    n = bl.n
    end = np.empty((n, 6))
    has_axis = np.zeros(n, dtype=bool)
    any_incremental = bool(incremental.any())
    rows_before = plan = None
    for a, ch in enumerate(_AXIS_LETTERS):
        if _L[ch] not in present:
            end[:, a] = 0.0
            continue
        rows, values = bl.blocks_and_values(_L[ch])
        if rows_before is None or not np.array_equal(rows, rows_before):
            has_axis[rows] = True
            rows_before, plan = rows, _carry_plan(rows, n)
        if scale is not None and a < 3:
            values = values * scale[rows]
        if any_incremental:
            inc = incremental[rows]
            if inc.any():
                values = _accumulate_incremental(values, inc)
        _carry_into(end[:, a], plan, values, 0.0)
    return end, has_axis


_FEW_RUNS = 64


def _carry_plan(rows, n):
    """How :func:`_carry_into` carries values given in the blocks ``rows`` (strictly ascending) over
    ``n`` blocks: as slices if the rows form few runs of consecutive blocks, else by np.repeat."""
    if not len(rows):
        return []
    breaks = np.flatnonzero(rows[1:] - rows[:-1] != 1) + 1
    if len(breaks) >= _FEW_RUNS:
        return np.diff(rows, prepend=0, append=n)
    lo = [0] + breaks.tolist()
    hi = breaks.tolist() + [len(rows)]
    first = rows[lo].tolist()
    last = (rows[np.array(hi) - 1] + 1).tolist()
    return list(zip(lo, hi, first, last, first[1:] + [n]))  # (words j0:j1 give blocks r0:r1, held to r_next)


def _carry_into(out, plan, values, initial):
    """``out[b]`` = the value given in the last of the plan's rows <= b (``initial`` before the first)."""
    if isinstance(plan, np.ndarray):
        out[:] = _carry_runs(plan, values, initial)
        return
    if not plan:
        out[:] = initial
        return
    out[:plan[0][2]] = initial
    for j0, j1, r0, r1, r_next in plan:
        out[r0:r1] = values[j0:j1]
        out[r1:r_next] = values[j1 - 1]


def _carry_runs(runs, values, initial):
    return np.repeat(np.concatenate((np.array([initial], dtype=values.dtype), values)), runs)


def _accumulate_incremental(values, inc, long_run=32):
    """``cur = cur + v if inc else v`` over the words of one axis from ``cur = 0``, summed one by one
    as the interpreter does (so sums round the same way), vectorized: a run from an absolute word (or
    the start) to the next is either summed by np.add.accumulate (sequential) or, if short, in
    lockstep with the other short runs (one numpy step per word of the longest short run)."""
    out = values.copy()
    if inc[0]:
        out[0] = 0.0 + out[0]  # (turns -0.0 into 0.0, as the interpreter's 0.0 + v)
    starts = np.flatnonzero(~inc)
    if inc[0]:
        starts = np.concatenate(([0], starts))
    length = np.diff(starts, append=len(out))
    long = length > long_run
    for lo, hi in zip(starts[long].tolist(), (starts + length)[long].tolist()):
        np.add.accumulate(out[lo:hi], out=out[lo:hi])
    pos, length = starts[~long], length[~long]
    for _ in range(1, int(length.max()) if len(length) else 0):
        keep = length > 1
        pos, length = pos[keep] + 1, length[keep] - 1
        out[pos] += out[pos - 1]
    return out


_PLANE_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
_OFFSET_LETTER = "IJK"


def _arcs(bl, ia, motion, plane, end, scale, units, arc_absolute, vals, arc_center, arc_turns):
    """Centre, radius checks and turns of the G2/G3 blocks ``ia`` (LinuxCNC's arc_data_ijk / arc_data_r)."""
    start = np.zeros((len(ia), 6))
    prev = ia - 1
    start[prev >= 0] = end[prev[prev >= 0]]
    stop = end[ia]
    pl = plane[ia]
    axes = np.array([_PLANE_AXES[int(p)] for p in (17, 18, 19)])
    sel = axes[(pl.astype(np.int64) - 17)]
    a1, a2, an = sel[:, 0], sel[:, 1], sel[:, 2]
    rows = np.arange(len(ia))
    ijk = np.stack([vals["I"][ia], vals["J"][ia], vals["K"][ia]], axis=1)
    r_word = vals["R"][ia]
    off1, off2, offn = ijk[rows, a1], ijk[rows, a2], ijk[rows, an]
    bad = np.flatnonzero(~np.isnan(offn))
    if len(bad):
        j = int(bad[0])
        ch = _OFFSET_LETTER[an[j]]
        bl.fail(int(ia[j]), ch, f"{ch} word given for an arc in the G{int(pl[j])} plane",
                       f"{_OFFSET_LETTER[a1[j]]} and {_OFFSET_LETTER[a2[j]]} (or R) for a G{int(pl[j])} arc")
    has_off = ~np.isnan(off1) | ~np.isnan(off2)
    has_r = ~np.isnan(r_word)
    bad = np.flatnonzero(has_off & has_r)
    if len(bad):
        bl.fail(int(ia[bad[0]]), "R", "arc with both R and I J K", "either R or I J K, not both")
    bad = np.flatnonzero(~has_off & ~has_r)
    if len(bad):
        j = int(bad[0])
        bl.fail(int(ia[j]), "G" + _AXIS_LETTERS, "G2/G3 arc without centre (I J K) or radius (R)",
                       f"{_OFFSET_LETTER[a1[j]]}/{_OFFSET_LETTER[a2[j]]} offsets or R")
    p = vals["P"][ia]
    turns = np.where(np.isnan(p), 1.0, p)
    bad = np.flatnonzero((turns != np.rint(turns)) | (turns < 1) | (turns > 1e6))
    if len(bad):
        bl.fail(int(ia[bad[0]]), "P", f"arc turns P{turns[bad[0]]:g} "
                + ("are more than a million turns" if turns[bad[0]] > 1e6 else "is not a whole number >= 1"),
                "P1, P2, ... up to P1000000 (full turns of the arc)")
    sc = scale[ia]
    u = units[ia]
    rtol = np.where(u == 20, RADIUS_TOLERANCE[20] * MM_PER_INCH, RADIUS_TOLERANCE[21])
    s1, s2 = start[rows, a1], start[rows, a2]
    e1, e2 = stop[rows, a1], stop[rows, a2]
    c1 = np.empty(len(ia))
    c2 = np.empty(len(ia))
    # I J K form
    k = np.flatnonzero(has_off)
    if len(k):
        o1 = np.nan_to_num(off1[k]) * sc[k]
        o2 = np.nan_to_num(off2[k]) * sc[k]
        absolute = arc_absolute[ia[k]]
        c1[k] = np.where(absolute, o1, s1[k] + o1)
        c2[k] = np.where(absolute, o2, s2[k] + o2)
        r1 = np.hypot(c1[k] - s1[k], c2[k] - s2[k])
        r2 = np.hypot(c1[k] - e1[k], c2[k] - e2[k])
        bad = np.flatnonzero((r1 < rtol[k]) | (r2 < rtol[k]))
        if len(bad):
            bl.fail(int(ia[k[bad[0]]]), "IJK", "zero-radius arc (centre on the start or end point)",
                           "a centre away from the start and end points")
        spiral = np.where(u[k] == 20, SPIRAL_ABS_TOLERANCE[20] * MM_PER_INCH, SPIRAL_ABS_TOLERANCE[21])
        abs_err = np.abs(r1 - r2)
        rel_err = abs_err / np.maximum(r1, r2)
        bad = np.flatnonzero((abs_err > spiral * 100) | ((rel_err > SPIRAL_REL_TOLERANCE) & (abs_err > spiral)))
        if len(bad):
            j = bad[0]
            bl.fail(int(ia[k[j]]), "IJK", f"radius to the end of the arc {r2[j]:.4f} mm differs from the "
                           f"radius to the start {r1[j]:.4f} mm by {abs_err[j]:.4g} mm",
                           f"equal radii (within {spiral[j]:.4g} mm or {SPIRAL_REL_TOLERANCE:.1%}, LinuxCNC's "
                           "tolerance)")
    # R form
    k = np.flatnonzero(has_r)
    if len(k):
        radius = r_word[k] * sc[k]
        same = (e1[k] == s1[k]) & (e2[k] == s2[k])
        bad = np.flatnonzero(same)
        if len(bad):
            bl.fail(int(ia[k[bad[0]]]), "R", "R-form arc whose end point is its start point",
                           "I J K to program a full circle")
        abs_r = np.abs(radius)
        mid1 = (e1[k] + s1[k]) / 2
        mid2 = (e2[k] + s2[k]) / 2
        half = np.hypot(mid1 - e1[k], mid2 - e2[k])
        bad = np.flatnonzero((half - abs_r) > rtol[k])
        if len(bad):
            j = bad[0]
            bl.fail(int(ia[k[j]]), "R", f"arc radius R{r_word[k[j]]:g} is too small to reach the end "
                           f"point ({2 * half[j]:.4f} mm away)", f"|R| >= {half[j]:.4f} mm")
        with np.errstate(divide="ignore", invalid="ignore"):
            half = np.where(half / abs_r > 1 - TINY, abs_r, half)
        cw = motion[ia[k]] == 2
        sign = np.where(cw == (radius > 0), -1.0, 1.0)
        theta = np.arctan2(e2[k] - s2[k], e1[k] - s1[k]) + sign * (math.pi / 2)
        offset = abs_r * np.cos(np.arcsin(half / abs_r))
        c1[k] = mid1 + offset * np.cos(theta)
        c2[k] = mid2 + offset * np.sin(theta)
    center = np.empty((len(ia), 3))
    center[rows, a1] = c1
    center[rows, a2] = c2
    center[rows, an] = start[rows, an]
    arc_center[ia] = center
    arc_turns[ia] = turns.astype(np.int32)
