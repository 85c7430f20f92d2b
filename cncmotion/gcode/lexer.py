"""Tokenizer: program bytes -> columnar words (letter, value, line, column), strictly.

Two paths that accept exactly the same language:

* the **fast path** reads chunks of whole lines (CHUNK_BYTES) with numpy.  It handles every line made
  only of letters, digits, ``. + -``, blanks and CR (the bulk of any CAM program), and lines whose
  ``( )`` / ``;`` comments can be dropped without changing a word.  Like LinuxCNC's rs274 it removes
  blanks first, so ``X 1 0.5`` is ``X10.5``.  Every non-digit byte is a token; the grammar
  ``[A-Z][+-]?(digits[.digits] | .digits)`` is checked on consecutive token pairs (one lookup-table
  code per pair; any byte outside the grammar fails it).  A number's value is the integer of its
  digits (read eight at a time from the digit-only text) divided by a power of ten, which is
  correctly rounded (the same double as ``strtod``) for up to 15 digits; longer numbers are converted
  by ``float``.
* a chunk the fast path does not take whole (a line it does not read, a non-ASCII byte, a fault) is
  read **carefully**: the lines holding other bytes are found, their comments blanked where that
  reads the same, and the rest (comments that cannot be blanked, ``%``, ``/``, ``O`` names) go to
  the **strict slow path** (:func:`lex_line`), which reads one line character by character.  If the
  chunk still fails, its lines are re-read strictly to raise a :class:`~cncmotion.errors.GCodeError`
  that names the first wrong line, the column and what was expected.

Working memory beyond the program text and the word arrays is bounded by the chunk size (and by
SCAN_BYTES for the line table); no Python object is made per fast line.

This module drives the two paths and holds the word columns (:class:`Words`); the strict reader, with the
language's limits and word letters, is ``strict``; the fast path's byte kernels and tables are ``fastlex``.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import GCodeError
from .fastlex import _PAD, _UPPER, _blank_comments, _drop_comments, _fast_chunk, _special_lines
from .strict import _EXPECTED_WORD, MAX_LINE_BYTES, LineFlags, NeedsExecution, lex_line

__all__ = ["CHUNK_BYTES", "MAX_LINE_BYTES", "LineFlags", "NeedsExecution", "Source", "Words", "lex", "lex_line"]

CHUNK_BYTES = 1 << 18
"""Bytes of whole lines the fast path reads at a time (its temporaries are a few times this)."""


class Source:
    """The program bytes and line table, kept to find columns when an error is reported."""

    def __init__(self, filename, data, starts, ends):
        self.filename = filename
        self.data = data
        self.starts = starts
        self.ends = ends
        self.slow_cols: dict = {}

    def columns(self, line: int) -> list:
        """1-based columns of the words of a 0-based line, by re-reading it strictly."""
        if line in self.slow_cols:
            return self.slow_cols[line]
        words: list = []
        _slow(self.data, self.starts, self.ends, line, self.filename, words, LineFlags())
        return [w[3] for w in words]


class Words:
    """Columnar words: ``letter`` (uint8 per word in source order, 0 = 'A'), ``count`` (int32 per
    source line: how many words it holds) and, from the lexer, ``groups``: per letter (0-25) None or
    (block int32, value float64) of its words in source order, ``block`` being the index of the word's
    line among the lines with words.  ``value`` (float64 per word, source order) and ``line``
    (0-based, per word) are derived on demand, the columns by re-reading a line strictly."""

    __slots__ = ("letter", "_value", "count", "source", "_line", "groups", "_origin")

    def __init__(self, letter, value, count, source, groups=None):
        """``value`` may be None when ``groups`` is given: it is then rebuilt from the grouped values if
        asked for (the interpreter reads those; no source-order value array is made on the fast
        path)."""
        self.letter = letter
        self._value = value
        self.count = count
        self.source = source
        self._line = None
        self.groups = groups
        self._origin = None  # (keep, the words selected from) after select

    def __len__(self):
        return len(self.letter)

    @property
    def value(self):
        """float64 per word, in source order."""
        if self._value is None and self.groups is not None:
            value = np.empty(len(self.letter))
            order = np.argsort(self.letter, kind="stable")
            at = 0
            for group in self.groups:
                if group is not None:
                    value[order[at:at + len(group[1])]] = group[1]
                    at += len(group[1])
            self._value = value
        return self._value

    @value.setter
    def value(self, value):
        """Setting None lets the values (and the groups) go."""
        self._value = value
        if value is None:
            self.groups = None

    @property
    def line(self):
        if self._line is None:
            self._line = np.repeat(np.arange(len(self.count), dtype=np.int32), self.count)
        return self._line

    def select(self, keep):
        """Words where ``keep`` (bool per word) is True (their columns are still found: each word
        knows its place among the words the lexer read on its line)."""
        count = np.bincount(self.line[keep], minlength=len(self.count)).astype(np.int32)
        return self._kept(keep, self.value[keep], count, None)

    def without_letter(self, letter, keep, lines):
        """These words but those of ``letter`` (``keep`` False for them), which are on ``lines``, one
        a line.  If every such line keeps a word, no block goes, so the groups stay valid and are
        kept (no source-order values made); else as :meth:`select`."""
        if self.groups is None or not (self.count[lines] > 1).all():
            return self.select(keep)
        count = self.count.copy()
        count[lines] -= 1
        groups = list(self.groups)
        groups[letter] = None
        return self._kept(keep, None, count, groups)

    def _kept(self, keep, value, count, groups):
        out = Words(self.letter[keep], value, count, self.source, groups)
        parent = Words(self.letter, None, self.count, self.source)  # (no values kept)
        parent._origin = self._origin
        out._origin = (keep, parent)
        return out

    def _place_in_line(self, k):
        """Index of word ``k`` among the words the lexer read on its line."""
        if self._origin is not None:
            keep, parent = self._origin
            return parent._place_in_line(int(np.flatnonzero(keep)[k]))
        return k - int(np.searchsorted(self.line, self.line[k]))

    def col(self, k: int) -> int:
        """1-based column of word ``k``."""
        cols = self.source.columns(int(self.line[k]))
        j = self._place_in_line(int(k))
        return int(cols[j]) if j < len(cols) else 1


SCAN_BYTES = 1 << 22
"""Bytes per step of the whole-buffer scans (newlines, special characters): bounds their temporaries."""


def _line_table(buf):
    """0-based (start, end) byte offsets (int32: programs are < 2 GiB) of every line (end excludes
    the newline), scanned in steps of SCAN_BYTES so no byte-sized temporary spans the program."""
    parts = [np.flatnonzero(buf[off:off + SCAN_BYTES] == 10).astype(np.int32) + np.int32(off)
             for off in range(0, len(buf), SCAN_BYTES)]
    nl = np.concatenate(parts) if parts else np.empty(0, np.int32)
    starts = np.empty(len(nl) + 1, dtype=np.int32)
    starts[0] = 0
    starts[1:] = nl + 1
    ends = np.empty(len(nl) + 1, dtype=np.int32)
    ends[:-1] = nl
    ends[-1] = len(buf)
    if len(buf) and buf[-1] == 10:  # a final newline does not start another line
        starts, ends = starts[:-1], ends[:-1]
    return starts, ends


BLANK_COMMENTS = True
"""Lines whose only special characters are comments go the fast path with the comments blanked
(tests turn this off to compare with the strict path)."""


def _fast_text(raw):
    """The compact text ``_fast_chunk`` reads for the whole lines ``raw`` (bytes-like, without the last
    newline): upper case, blanks removed, comments dropped; None if ``raw`` is not UTF-8 (the careful
    path finds the line).  A non-ASCII character left outside a comment fails the fast path."""
    t = b"".join((_PAD, raw, b"\n")).translate(_UPPER, b" \t\r")
    if not t.isascii():
        try:
            str(raw, "utf-8")
        except UnicodeDecodeError:
            return None
    if BLANK_COMMENTS and (b"(" in t or b";" in t):
        return _drop_comments(t)
    return t


def lex(data: bytes, filename: str):
    """Tokenize a whole program.  Returns (Words, LineFlags, n_lines, end_line) where ``end_line`` is the
    0-based line of a closing ``%`` (text after it is not read) or None."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    buf = np.frombuffer(data, dtype=np.uint8)
    starts, ends = _line_table(buf)
    del buf
    n_lines = len(starts)
    lengths = ends - starts
    too_long = np.flatnonzero(lengths > MAX_LINE_BYTES)
    if len(too_long):
        k = int(too_long[0])
        raise GCodeError(filename, k + 1, MAX_LINE_BYTES + 1,
                         f"line is {int(lengths[k])} bytes long", f"at most {MAX_LINE_BYTES} bytes a line")
    del lengths
    # A program that opens with '%' ends at the next '%' line (LinuxCNC): find where to stop.
    opening, end_line = _tape_marks(data, starts, ends, filename)
    if end_line is not None:
        starts, ends = starts[:end_line + 1], ends[:end_line + 1]
    n_read = len(starts)
    flags = LineFlags()
    careful = _CarefulReader(data, starts, ends, filename, flags, {opening, end_line})

    # chunks of whole lines: the fast path, else (a line it does not read, or a fault) the careful one
    out = _WordBuffer(n_read, int(ends[-1]) + 1 if n_read else 0)
    counting = np.arange(8, min(len(data), CHUNK_BYTES + MAX_LINE_BYTES) + 16)  # (_fast_chunk's)
    view = memoryview(data)
    lo = 0
    while lo < n_read:
        hi = int(starts.searchsorted(starts[lo] + np.int32(CHUNK_BYTES)))  # int32 key: no copy of starts
        hi = min(max(hi, lo + 1), n_read)
        b = int(ends[hi - 1])
        text = _fast_text(view[int(starts[lo]):b])
        res = _fast_chunk(text, counting) if text is not None else None
        if not isinstance(res, tuple):
            res = careful.chunk(lo, hi)
        out.add(lo, hi, b + 1, *res)
        lo = hi
    del view
    source = Source(filename, data, starts, ends)
    source.slow_cols = careful.slow_cols
    return out.words(source), flags, n_lines, end_line


_LEADING_BLANKS = re.compile(rb"\s*")


def _tape_marks(data, starts, ends, filename):
    """(opening, closing): 0-based lines of the '%' that opens the program (its first non-blank line)
    and of the next '%' line, which ends it; (None, None) if the program does not open with '%'."""
    first = _LEADING_BLANKS.match(data).end()  # (the blanks of bytes.strip)
    if first >= len(data) or data[first] != ord("%"):
        return None, None

    def line_of(offset):
        return int(starts.searchsorted(np.int32(offset), side="right")) - 1

    opening = line_of(first)
    at = int(ends[opening])
    while True:
        at = data.find(b"%", at)
        if at < 0:
            raise GCodeError(filename, len(starts), 1, f"the program opens with '%' on line {opening + 1} "
                             "but has no closing '%' (the file may be truncated)",
                             "a '%' line at the end of the program")
        k = line_of(at)
        if _is_percent_line(data, int(starts[k]), int(ends[k])):
            return opening, k
        at = int(ends[k])


def _is_percent_line(data, a, b):
    return data[a:b].strip()[:1] == b"%"


def _slow(data, starts, ends, k, filename, words, flags):
    raw = data[starts[k]:ends[k]]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        col = len(raw[:exc.start].decode("utf-8")) + 1
        raise GCodeError(filename, k + 1, col, f"byte 0x{raw[exc.start]:02x} is not UTF-8",
                         "UTF-8 (or ASCII) text") from None
    lex_line(text, k + 1, filename, words, flags, k)


class _CarefulReader:
    """Chunks the fast path did not take whole: each line holding a byte it does not read has its
    comments blanked where that reads the same (:func:`_blank_comments`), else is blanked and read by
    the strict path, whose words are put in at their place; a chunk that still fails is read line by
    line strictly, to raise the error of its first wrong line."""

    def __init__(self, data, starts, ends, filename, flags, tape_marks):
        self.data, self.starts, self.ends, self.filename = data, starts, ends, filename
        self.flags = flags
        self.tape_marks = tape_marks
        self.slow_cols: dict = {}

    def chunk(self, lo, hi):
        """(letters, values, words per line) of the lines ``lo``..``hi - 1``, as ``_fast_chunk``."""
        data, starts, ends = self.data, self.starts, self.ends
        a = int(starts[lo])
        piece = bytearray(_PAD)
        piece += data[a:int(ends[hi - 1])]
        piece += b"\n"
        slow_lines = []
        for k in _special_lines(data, starts, ends, lo, hi):
            s, e = int(starts[k]), int(ends[k])
            text = _blank_comments(data[s:e]) if BLANK_COMMENTS else None
            if text is None:
                text = b" " * (e - s)
                slow_lines.append(k)
            s += len(_PAD) - a
            piece[s:s + len(text)] = text
        t = bytes(piece.translate(_UPPER, b" \t\r"))
        res = _fast_chunk(t)
        if isinstance(res, int):
            self._raise_first_error(lo, hi, set(slow_lines), lo + t.count(b"\n", len(_PAD), res))
        words: list = []
        for k in slow_lines:
            self._strict(k, words, self.flags)
        return self._put_in(res, words, lo) if words else res

    def _strict(self, k, words, flags):
        _slow(self.data, self.starts, self.ends, k, self.filename, words, flags)
        if flags.percent and flags.percent[-1] == k and k not in self.tape_marks:
            col = self.data[self.starts[k]:self.ends[k]].index(b"%") + 1
            # (a '%' after text: rs274 refuses it if it gets there, which an M2 before it prevents)
            raise NeedsExecution(self.filename, k + 1, col, "a '%' line after the first lines")

    def _raise_first_error(self, lo, hi, slow_lines, fault_line):
        for k in range(lo, hi):
            if k in slow_lines:
                self._strict(k, [], LineFlags())
            else:
                _slow(self.data, self.starts, self.ends, k, self.filename, [], LineFlags())
        raise GCodeError(self.filename, fault_line + 1, 1, "line cannot be read", _EXPECTED_WORD)  # pragma: no cover

    def _put_in(self, res, words, lo):
        """The strict path's ``words`` (letter, value, line, column) put into the chunk's arrays."""
        letter, value, count = res
        line = np.array([w[2] for w in words], dtype=np.int64) - lo
        at = np.concatenate(([0], np.cumsum(count, dtype=np.int64)))[line]
        letter = np.insert(letter, at, np.array([w[0] for w in words], dtype=np.uint8))
        value = np.insert(value, at, np.array([w[1] for w in words], dtype=np.float64))
        count = count.copy()
        np.add.at(count, line, 1)
        for w in words:
            self.slow_cols.setdefault(w[2], []).append(w[3])
        return letter, value, count


def _common_pattern(letter, per_block):
    """The letters (a list) that every block holds in the same order, each once, if the words
    ``letter`` of the blocks with ``per_block`` words are so (the usual 5-axis CAM line); else None."""
    if not len(per_block):
        return None
    width = int(per_block[0])
    if not (per_block == width).all():
        return None
    pattern = letter[:width].tolist()
    if len(set(pattern)) < width or not (letter.reshape(-1, width) == letter[:width]).all():
        return None
    return pattern


def _grown(a, n, size):
    """A new array of ``size`` elements of ``a``'s dtype starting with ``a[:n]``."""
    out = np.empty(size, dtype=a.dtype)
    out[:n] = a[:n]
    return out


class _WordBuffer:
    """The words, written chunk after chunk: the letters in source order, and each letter's blocks and
    values (the chunk's words sorted by letter in cache, then copied to the end of their letter's
    arrays), in arrays sized from the words per byte seen so far (one allocation per array for the
    program, not one per chunk plus a concatenation: fewer fresh pages to fault in)."""

    def __init__(self, n_lines, n_bytes):
        self.n_bytes = n_bytes
        self.letter = np.empty(0, np.uint8)
        self.count = np.zeros(n_lines, np.int32)
        self.n = 0
        self.n_blocks = 0
        self.block = [np.empty(0, np.int32) for _ in range(26)]
        self.value = [np.empty(0) for _ in range(26)]
        self.filled = [0] * 26

    def _size(self, now, needed, bytes_done):
        return max(needed, int(now * 1.25), int(needed * 1.05 * self.n_bytes / max(bytes_done, 1)) + 4096)

    def add(self, line_lo, line_hi, bytes_done, letter, value, count):
        m = self.n + len(letter)
        if m > len(self.letter):
            self.letter = _grown(self.letter, self.n, self._size(len(self.letter), m, bytes_done))
        self.letter[self.n:m] = letter
        self.n = m
        self.count[line_lo:line_hi] = count
        per_block = count[count > 0]
        first_block = self.n_blocks
        self.n_blocks += len(per_block)
        pattern = _common_pattern(letter, per_block)
        if pattern is not None:  # every block of the chunk has these letters, in this order
            blocks = np.arange(first_block, self.n_blocks, dtype=np.int32)
            for j, lt in enumerate(pattern):
                self._append(lt, blocks, value[j::len(pattern)], bytes_done)
            return
        order = np.argsort(letter, kind="stable")
        block = np.repeat(np.arange(first_block, self.n_blocks, dtype=np.int32), per_block).take(order)
        value = value.take(order)
        first = 0
        for lt, k in enumerate(np.bincount(letter, minlength=26).tolist()):
            if k:
                self._append(lt, block[first:first + k], value[first:first + k], bytes_done)
                first += k

    def _append(self, lt, block, value, bytes_done):
        at = self.filled[lt]
        k = len(block)
        if at + k > len(self.block[lt]):
            size = self._size(len(self.block[lt]), at + k, bytes_done)
            self.block[lt] = _grown(self.block[lt], at, size)
            self.value[lt] = _grown(self.value[lt], at, size)
        self.block[lt][at:at + k] = block
        self.value[lt][at:at + k] = value
        self.filled[lt] = at + k

    def words(self, source):
        groups = [(b[:k], v[:k]) if k else None for b, v, k in zip(self.block, self.value, self.filled)]
        return Words(self.letter[:self.n], None, self.count, source, groups)
