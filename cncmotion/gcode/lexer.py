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
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..errors import GCodeError

MAX_LINE_BYTES = 4096
"""Longest accepted line, in bytes without the newline.  LinuxCNC's rs274 refuses lines longer than
255 characters ("Command too long"); we allow more for long CAM comments but bound hostile input."""

MAX_DIGITS = 15
"""Digits in a number that the fast path converts exactly; longer numbers go to the slow path."""

CHUNK_BYTES = 1 << 18
"""Bytes of whole lines the fast path reads at a time (its temporaries are a few times this)."""

# letters that may start a word in a block; everything else is refused with a reason
WORD_LETTERS = frozenset("ABCFGHIJKMNPQRSTXYZ")
_LETTER_HELP = {
    "U": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "V": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "W": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "E": "E words are not supported",
    "O": "an O word must start its line (a program name O1234 or O<name>)",
}
_EXPECTED_WORD = "a word letter A B C F G H I J K M N P Q R S T X Y Z, a comment or the end of the line"

_SIEMENS = re.compile(
    r"\b(DEF|TRAORI|TRAFOOF|TRANS|ATRANS|AROT|AROTS|ROT|CYCLE\d+|MSG|SUPA|GOTOF|GOTOB|GOTO|"
    r"FNORM|SOFT|BRISK|ORIWKS|ORIAXES|ORIVECT|CFTCP|CFC|DIAMOF|DIAMON|WHEN|ENDIF|ENDWHILE|PROC|RET)\b"
    r"|[A-Z_][A-Z0-9_]*\s*=", re.IGNORECASE)
_OWORD_KEYWORDS = ("sub", "endsub", "call", "do", "while", "endwhile", "if", "elseif", "else", "endif",
                   "repeat", "endrepeat", "break", "continue", "return")


class NeedsExecution(GCodeError):
    """The vectorized reader met what only the executing interpreter (``execute``) reads: a parameter,
    an expression, an o-word, or a code whose geometry depends on controller state.  ``parse_text``
    catches it and runs the program through ``execute``; it never reaches a user."""

    def __init__(self, filename, line, col, what):
        super().__init__(filename, line, col, f"{what} needs the executing interpreter")


class LineFlags:
    """Per-line facts the slow path found (the fast path never sets any): sparse dicts keyed by
    0-based line index."""

    def __init__(self):
        self.block_delete: list[int] = []
        self.program_names: list[tuple[int, str]] = []
        self.percent: list[int] = []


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


def _error(filename, line, col, what, expected=None, text=None):
    if text is not None and _SIEMENS.search(text):
        what += " (this looks like Siemens Sinumerik 840D language, not RS274NGC / ISO 6983 G-code)"
        expected = "an RS274NGC / ISO 6983 program, e.g. posted for LinuxCNC"
    return GCodeError(filename, line, col, what, expected)


def comment_end(text, j, filename, lineno):
    """Index just past the comment that opens with '(' at ``text[j]`` (one line, ``lineno`` 1-based): a '('
    inside it, or no ')' on the line, is an error.  The one comment scanner of both readers (``lex_line``
    and the executing interpreter's ``lines.compact_line``, through :func:`skip_blanks_and_comments`)."""
    close = text.find(")", j + 1)
    inner = text.find("(", j + 1)
    if inner >= 0 and (close < 0 or inner < close):
        raise _error(filename, lineno, inner + 1, f"nested comment: '(' inside a comment opened at column {j + 1}",
                     "')' to close the comment first")
    if close < 0:
        raise _error(filename, lineno, j + 1, "comment opened with '(' is not closed on this line",
                     "')' before the end of the line")
    return close + 1


def skip_blanks_and_comments(text, j, filename, lineno, comments=None):
    """Index of the first character at or after ``j`` that is neither a blank nor inside a comment; each comment
    passed is appended to ``comments`` as (1-based column, text) when a list is given."""
    n = len(text)
    while j < n:
        ch = text[j]
        if ch in " \t\r":
            j += 1
        elif ch == "(":
            end = comment_end(text, j, filename, lineno)
            if comments is not None:
                comments.append((j + 1, text[j + 1:end - 1]))
            j = end
        else:
            break
    return j


def _read_number(text, i, filename, lineno, letter, letter_col):
    """Read ``[+-]?(d+[.d*] | .d+)`` from ``text[i:]``, skipping blanks as rs274 does.

    Returns (value, next index)."""
    n = len(text)
    start = i
    chars = []

    def skip(j):
        while j < n and text[j] in " \t\r":
            j += 1
        return j

    i = skip(i)
    if i < n and text[i] in "+-":
        chars.append(text[i])
        i = skip(i + 1)
    digits = 0
    dots = 0
    while i < n and (text[i].isascii() and (text[i].isdigit() or text[i] == ".")):
        if text[i] == ".":
            dots += 1
            if dots > 1:
                raise _error(filename, lineno, i + 1, f"second decimal point in the number of {letter} word",
                             "one number per word", text)
        else:
            digits += 1
        chars.append(text[i])
        i = skip(i + 1)
    if digits == 0 and i < n and text[i] in "#[":
        raise NeedsExecution(filename, lineno, i + 1, "a parameter or expression")
    if digits == 0:
        got = repr(text[i]) if i < n else "end of line"
        col = (i if i < n else n) + 1
        raise _error(filename, lineno, col if i < n else max(col, start + 1),
                     f"{letter} word at column {letter_col} has no number (found {got})",
                     f"a number after {letter}, like {letter}1, {letter}-2.5 or {letter}.5", text)
    value = float("".join(chars))
    if not math.isfinite(value):
        raise _error(filename, lineno, letter_col, f"number of {letter} word is too large",
                     "a finite number", text)
    return value, i


def lex_line(text: str, lineno: int, filename: str, words: list, flags: LineFlags, index: int):
    """Strictly read one line (``text`` without its newline; ``lineno`` 1-based) into ``words``
    (list of (letter, value, line index, column)).  Raises GCodeError at the first fault."""
    n = len(text)
    i = 0

    def skip_blank_and_comments(j):
        return skip_blanks_and_comments(text, j, filename, lineno)

    i = skip_blank_and_comments(0)
    if i < n and text[i] == "%":
        j = skip_blank_and_comments(i + 1)
        if j < n and text[j] != ";":
            raise _error(filename, lineno, j + 1, "text after '%' on a tape-mark line",
                         "'%' alone on its line", text)
        flags.percent.append(index)
        return
    if i < n and text[i] == "/":
        flags.block_delete.append(index)
        i += 1
    first_word = True
    while True:
        i = skip_blank_and_comments(i)
        if i >= n or text[i] == ";":
            return
        ch = text[i]
        col = i + 1
        up = ch.upper() if ch.isascii() else ch
        if up == "O" and first_word:
            _program_name(text, i, lineno, filename, flags, index)
            return
        if up in WORD_LETTERS:
            value, i = _read_number(text, i + 1, filename, lineno, up, col)
            words.append((ord(up) - 65, value, index, col))
            first_word = False
            continue
        if ch in "#[@^" or up == "L":
            raise NeedsExecution(filename, lineno, col, "a parameter, an expression or an L word")
        if up == "D":  # cutter compensation's tool or diameter: the executing interpreter's
            if text[i + 1:i + 2] in tuple("0123456789.+-#[ \t"):
                raise NeedsExecution(filename, lineno, col, "a D word")
            raise _error(filename, lineno, col, "D word without a number", "D<tool> or D<diameter>", text)
        if ch == "%":
            raise _error(filename, lineno, col, "'%' inside a line", "'%' alone on its line", text)
        if ch == "/":
            raise _error(filename, lineno, col, "block delete '/' not at the start of the line",
                         "'/' only as the first character of a block")
        if ch == ")":
            raise _error(filename, lineno, col, "')' without an opening '('", "a comment in '( )'")
        if up in _LETTER_HELP:
            raise _error(filename, lineno, col, f"unsupported word letter {up!r}: {_LETTER_HELP[up]}",
                         _EXPECTED_WORD, text)
        if up.isascii() and up.isalpha():
            raise _error(filename, lineno, col, f"unknown word letter {up!r}", _EXPECTED_WORD, text)
        if ch in "0123456789.+-":
            raise _error(filename, lineno, col, f"number {ch!r} without a word letter before it",
                         _EXPECTED_WORD, text)
        if ch.isascii() and ch.isprintable():
            raise _error(filename, lineno, col, f"unexpected character {ch!r}", _EXPECTED_WORD, text)
        raise _error(filename, lineno, col, f"unexpected character {ch!r} (U+{ord(ch):04X}) outside a comment",
                     _EXPECTED_WORD, text)


def _program_name(text, i, lineno, filename, flags, index):
    """``O1234`` or ``O<name>`` alone on a line is a program name; o-word control flow is refused."""
    n = len(text)
    m = re.compile(r"[Oo]\s*(\d+|<[^<>()]*>)").match(text, i)
    if not m:
        raise _error(filename, lineno, i + 1, "O word without a program number or <name>",
                     "a program name like O1234 or O<name>", text)
    j = m.end()
    rest = text[j:]
    stripped = rest.lstrip(" \t\r")
    keyword = re.match(r"[A-Za-z]+", stripped)
    if keyword and keyword.group(0).lower().startswith(_OWORD_KEYWORDS):
        raise NeedsExecution(filename, lineno, i + 1, "an o-word")
    # anything after the name must be a comment
    k = skip_blanks_and_comments(text, j, filename, lineno)
    if k < n and text[k] != ";":
        raise _error(filename, lineno, k + 1, f"text after the program name {m.group(0).strip()!r}",
                     "a program name alone on its line (and comments)", text)
    flags.program_names.append((index, m.group(1)))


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


def _special_lines(data, starts, ends, lo, hi):
    """0-based indices of the lines ``lo``..``hi - 1`` that hold a byte the fast path does not read (one
    translate, plus a per-line maximum where any is found)."""
    a = int(starts[lo])
    marks = data[a:int(ends[hi - 1])].translate(_SPECIAL_LUT)  # (a translate without deletion is the fast one)
    if 1 not in marks:
        return []
    marks = np.frombuffer(marks + b"\0", np.uint8)  # (the zero: an empty last line starts at the end)
    return (np.flatnonzero(np.maximum.reduceat(marks, starts[lo:hi] - np.int32(a))) + lo).tolist()


# --- fast path tables -------------------------------------------------------------------------------
_FAST_LETTERS = "".join(sorted(WORD_LETTERS - {"O"}))  # O (program names, o-words) goes the slow way
_FAST_CHARS = (_FAST_LETTERS + _FAST_LETTERS.lower() + "0123456789.+- \t\r\n").encode("ascii")
_SPECIAL_LUT = bytes(0 if c in _FAST_CHARS else 1 for c in range(256))
_UPPER = bytes.maketrans(b"abcdefghijklmnopqrstuvwxyz", b"ABCDEFGHIJKLMNOPQRSTUVWXYZ")
_NON_DIGITS = bytes(c for c in range(256) if not 48 <= c <= 57)
_DIGIT_VALUE = bytes(c - 48 if 48 <= c <= 57 else 0 for c in range(256))  # (the digits kept: 0-9)
_U64 = np.uint64
_M2, _M3 = _U64(0x00FF00FF00FF00FF), _U64(0x0000FFFF0000FFFF)
_PAD = b"00000000\n"
"""Each compact chunk starts with eight zero digits (so the 8-byte digit window of its first word
stays inside the buffer) and a newline (so its first line starts like every other)."""

# token classes: letter 0, newline 1, sign 2, point 3, any other non-digit byte 4 (a byte the fast path
# does not read: '(' of a comment it could not drop, '%', '/', 'O' or another letter that starts no word, ...);
# a pair code is 16 * class + 2 * next class + (no digits between the two tokens)
_LETTER_T, _NEWLINE_T, _SIGN_T, _POINT_T, _OTHER_T = range(5)
_CLASS = [_SIGN_T if c in b"+-" else _POINT_T if c == 46 else _NEWLINE_T if c == 10 else
          _LETTER_T if chr(c) in _FAST_LETTERS else _OTHER_T for c in range(256)]
_CLASS16 = bytes(16 * k for k in _CLASS)


def _pair_fault(cur, nxt, bare):
    """The grammar of a compact line ``([A-Z][+-]?(d+[.d*] | .d+))*`` on consecutive tokens."""
    return (_OTHER_T in (cur, nxt)                                         # a byte outside the grammar
            or (cur == _LETTER_T and bare and nxt in (_LETTER_T, _NEWLINE_T))  # letter without a number
            or (cur == _SIGN_T and bare and nxt != _POINT_T)               # sign without digits
            or (nxt == _SIGN_T and not (cur == _LETTER_T and bare))        # sign not right after its letter
            or (cur == _NEWLINE_T and not bare)                            # digits at the start of a line
            or (cur in (_NEWLINE_T, _POINT_T) and nxt == _POINT_T))        # point at line start; two points


_PAIR_OK = bytes(16 * c + 2 * n + b for c in range(5) for n in range(5) for b in (0, 1)
                 if not _pair_fault(c, n, b))
_PAIR_FAULT = np.ones(256, dtype=bool)
_PAIR_FAULT[np.frombuffer(_PAIR_OK, np.uint8)] = False

# the top n digit bytes of a little-endian 8-byte window (all of them for n >= 8), for n = digit count
_MASK_TOP = np.array([0] + [(~((1 << (8 * (8 - n))) - 1)) & (2**64 - 1) for n in range(1, 8)] +
                     [2**64 - 1] * (MAX_LINE_BYTES + 1 - 8), dtype=np.uint64)
_POW10 = 10.0 ** np.arange(23)
# divisor by (digits after the point) + (MAX_LINE_BYTES + 1) * negative: the sign goes with the
# power of ten (x / -p == -(x / p) exactly); beyond 22 digits the value is re-read by float()
_SIGNED_POW10 = np.ones(2 * (MAX_LINE_BYTES + 1))
_SIGNED_POW10[:23] = _POW10
_SIGNED_POW10[MAX_LINE_BYTES + 1:] = -_SIGNED_POW10[:MAX_LINE_BYTES + 1]
_IS_SIGN = np.zeros(256, dtype=np.int64)
_IS_SIGN[[ord('+'), ord('-')]] = 1
_NEG_OFFSET = np.zeros(256, dtype=np.int64)
_NEG_OFFSET[ord('-')] = MAX_LINE_BYTES + 1  # by the token after the letter


def _eight_digits(v):
    """Integer value of 8 digit values (0-9) packed little-endian in a uint64, the first digit in the
    lowest byte, computed in place."""
    v *= _U64(2561)
    v >>= _U64(8)
    v &= _M2
    v *= _U64(6553601)
    v >>= _U64(16)
    v &= _M3
    v *= _U64(42949672960001)
    v >>= _U64(32)
    return v


def _fast_chunk(t, counting=None):
    """Words of ``t``: ``_PAD`` then the upper-cased text of whole fast lines with blanks removed, each
    ending in a newline.

    Returns (letters uint8, values float64, words per line int32) or the offset in ``t`` of the first
    fault (an int; the strict path then says what is wrong).  ``counting``: ``np.arange(8, m)`` for
    some m (kept between chunks), if it is long enough.  Every non-digit character is a token
    (letter, sign, point, newline, or a byte outside the grammar); the grammar is checked on
    consecutive token pairs and the digits between them, the digits of each word are counted from
    the token positions and read eight at a time from the digit-only text."""
    # digits before each token, minus 8 (the pad): the index just past the token's digits, counted
    # in the digit-only text, is that of the 8-byte window ending at its last digit
    text = np.frombuffer(t, np.uint8)
    before = np.flatnonzero((text - np.uint8(48)) > np.uint8(9))  # (bytes below '0' wrap around)
    n_tok = len(before)
    kind = text.take(before, mode="clip")  # the tokens (cheaper than deleting the digits)
    if counting is None or len(counting) < n_tok:
        counting = np.arange(8, n_tok + 8)
    before -= counting[:n_tok]
    code = np.frombuffer(kind.tobytes().translate(_CLASS16), np.uint8)
    code = code[:-1] + (code[1:] >> np.uint8(3))  # 16 * class + 2 * next class
    code += before[1:] == before[:-1]
    if code.tobytes().translate(None, _PAIR_OK):
        bad = int(np.flatnonzero(_PAIR_FAULT[code])[0])
        return int(before[bad]) + bad + 8
    is_letter = kind >= 65
    let_tok = np.flatnonzero(is_letter)
    after = kind.take(let_tok + 1, mode="clip")  # (take, clip: the fastest gathers; indices valid by construction)
    point_tok = _IS_SIGN.take(after, mode="clip")
    point_tok += let_tok
    point_tok += 1
    has_point = kind.take(point_tok, mode="clip") == 46
    end_tok = point_tok + has_point                 # the next letter or newline
    d_end = before.take(end_tok, mode="clip")
    n_dig = d_end - before.take(let_tok, mode="clip")
    if not n_dig.all():                             # "X." or "X-.": a point but no digit
        w = int(np.flatnonzero(n_dig == 0)[0])
        return int(before[let_tok[w]]) + int(let_tok[w]) + 8
    frac = before.take(point_tok, mode="clip")
    np.subtract(d_end, frac, out=frac)              # 0 without a point (point_tok is then end_tok)
    frac += _NEG_OFFSET.take(after, mode="clip")
    counts = np.add.reduceat(is_letter, np.flatnonzero(kind == 10)[:-1], dtype=np.int32)
    digits = t.translate(_DIGIT_VALUE, _NON_DIGITS)
    window = np.ndarray((len(digits) - 7,), dtype="<u8", buffer=digits, strides=(1,))
    mant = window.take(d_end, mode="clip")
    mant &= _MASK_TOP.take(n_dig, mode="clip")
    mant = _eight_digits(mant).astype(np.float64)
    most_digits = int(n_dig.max()) if len(n_dig) else 0
    long = np.flatnonzero(n_dig > 8) if most_digits > 8 else ()
    if len(long):
        high = window[d_end[long] - 8] & _MASK_TOP[n_dig[long] - 8]
        mant[long] += _eight_digits(high).astype(np.float64) * 1e8
    value = np.divide(mant, _SIGNED_POW10.take(frac, mode="clip"), out=mant)
    # (these include any number with more than 22 digits after the point)
    very_long = np.flatnonzero(n_dig > MAX_DIGITS) if most_digits > MAX_DIGITS else ()
    for w in very_long:  # beyond exact integer arithmetic: take strtod's answer for those few words
        first = int(before[let_tok[w]]) + int(let_tok[w]) + 9
        k = int(end_tok[w])
        end = int(before[k]) + k + 8
        value[w] = float(t[first:end].decode("ascii"))
        if not math.isfinite(value[w]):
            return first - 1
    letter = kind.take(let_tok, mode="clip")
    letter -= np.uint8(65)
    return letter, value, counts


BLANK_COMMENTS = True
"""Lines whose only special characters are comments go the fast path with the comments blanked
(tests turn this off to compare with the strict path)."""


def _blank_comments(raw: bytes):
    """``raw`` with its ``( )`` and ``;`` comments replaced by blanks, if what remains is fast-path text
    and no comment sits inside a number (``X1(c)0``); else None (the strict path reads the line)."""
    if b"(" not in raw and b";" not in raw:
        return None
    n = len(raw)
    stripped = raw.strip(b" \t\r")
    if stripped[:1] == b"(" and stripped[-1:] == b")" and stripped.count(b"(") == 1 and \
            stripped.count(b")") == 1:  # a comment alone on its line: the common case
        if not raw.isascii():
            try:
                raw.decode("utf-8")
            except UnicodeDecodeError:
                return None
        return b" " * n
    out = bytearray(raw)
    i = 0
    while True:
        p = raw.find(b"(", i)
        semi = raw.find(b";", i)
        if semi >= 0 and (p < 0 or semi < p):
            out[semi:] = b" " * (n - semi)
            break
        if p < 0:
            break
        q = raw.find(b")", p + 1)
        if q < 0 or raw.find(b"(", p + 1, q) >= 0:
            return None
        out[p:q + 1] = b" " * (q + 1 - p)
        j = q + 1
        while j < n and raw[j] in b" \t\r":
            j += 1
        if j < n and raw[j] in b"0123456789.+-":
            return None
        i = q + 1
    if bytes(out).translate(None, _FAST_CHARS):
        return None
    if not raw.isascii():
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError:
            return None
    return bytes(out)


_NUMBER_BYTES = frozenset(b"0123456789.+-")


def _drop_comments(t: bytes):
    """``t`` (compact fast-path text: blanks removed, upper case, UTF-8) without its ``( )`` and ``;``
    comments, or None (the chunk is then read carefully) where a comment is not closed on its line,
    is nested, or is followed by a number (``X1(c)0`` must not become ``X10``).  This is
    :func:`_blank_comments` on the compact text (the blanks it would leave are removed anyway); a
    ``)`` or another byte left over fails the fast path, and the chunk is read carefully too."""
    n = len(t)
    parts = []
    i = 0  # text before i is done
    p = t.find(b"(")
    semi = t.find(b";")
    while p >= 0 or semi >= 0:
        if semi >= 0 and (p < 0 or semi < p):  # the rest of the line is a comment
            e = t.find(b"\n", semi)
            parts.append(t[i:semi])
            i = e if e >= 0 else n
            if 0 <= p < i:
                p = t.find(b"(", i)
            semi = t.find(b";", i)
            continue
        q = t.find(b")", p + 1)
        if q < 0 or 0 <= t.find(b"\n", p + 1, q) or 0 <= t.find(b"(", p + 1, q):
            return None
        if q + 1 < n and t[q + 1] in _NUMBER_BYTES:
            return None
        parts.append(t[i:p])
        i = q + 1
        p = t.find(b"(", i)
        if 0 <= semi < i:
            semi = t.find(b";", i)
    parts.append(t[i:])
    return b"".join(parts)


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
