"""Tokenizer: program bytes -> columnar words (letter, value, line, column), strictly.

Two paths that accept exactly the same language:

* the **fast path** reads chunks of whole lines (CHUNK_BYTES) with numpy.  It handles every line made
  only of letters, digits, ``. + -``, blanks and CR (the bulk of any CAM program), and lines whose
  ``( )`` / ``;`` comments can be blanked without changing a word.  Like LinuxCNC's rs274 it removes
  blanks first, so ``X 1 0.5`` is ``X10.5``.  Every non-digit byte is a token; the grammar
  ``[A-Z][+-]?(digits[.digits] | .digits)`` is checked on consecutive token pairs (one lookup-table
  code per pair).  A number's value is the integer of its digits (read eight at a time from the
  digit-only text) divided by a power of ten, which is correctly rounded (the same double as
  ``strtod``) for up to 15 digits; longer numbers are converted by ``float``.
* the **strict slow path** (:func:`lex_line`) reads one line character by character.  It takes every
  line the fast path does not (comments that cannot be blanked, ``%``, ``/``, ``O`` names) and
  re-reads the lines of a chunk the fast path found wrong, to raise a
  :class:`~cncmotion.errors.GCodeError` that names the line, the column and what was expected.

Working memory beyond the program text and the word arrays is bounded by the chunk size (and by
SCAN_BYTES for the whole-program scans); no Python object is made per fast line.
"""

from __future__ import annotations

import bisect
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
    "D": "D words (cutter compensation diameter) are not supported",
    "E": "E words are not supported",
    "L": "L words (G10, canned-cycle repeats) are not supported",
    "O": "an O word must start its line (a program name O1234 or O<name>)",
}
_EXPECTED_WORD = "a word letter A B C F G H I J K M N P Q R S T X Y Z, a comment or the end of the line"

_SIEMENS = re.compile(
    r"\b(DEF|TRAORI|TRAFOOF|TRANS|ATRANS|AROT|AROTS|ROT|CYCLE\d+|MSG|SUPA|GOTOF|GOTOB|GOTO|"
    r"FNORM|SOFT|BRISK|ORIWKS|ORIAXES|ORIVECT|CFTCP|CFC|DIAMOF|DIAMON|WHEN|ENDIF|ENDWHILE|PROC|RET)\b"
    r"|[A-Z_][A-Z0-9_]*\s*=", re.IGNORECASE)
_OWORD_KEYWORDS = ("sub", "endsub", "call", "do", "while", "endwhile", "if", "elseif", "else", "endif",
                   "repeat", "endrepeat", "break", "continue", "return")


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
    """Columnar words in source order: ``letter`` (uint8, 0 = 'A'), ``value`` (float64), and
    ``count`` (int32 per source line: how many words it holds).  ``line`` (0-based, per word) and
    columns are derived on demand."""

    __slots__ = ("letter", "_value", "count", "source", "_line", "letter_order", "_grouped")

    def __init__(self, letter, value, count, source, letter_order=None):
        """``value`` may be None when ``letter_order`` is given: it is then rebuilt from the
        letter-grouped values if asked for (the interpreter reads those; the source-order array is
        let go before the Program's arrays are made)."""
        self.letter = letter
        self._value = value
        self._grouped = None if value is not None else (letter_order[0], letter_order[2])
        self.count = count
        self.source = source
        self._line = None
        self.letter_order = letter_order
        """None, or (bounds, block int32, value float64): the block (index among the lines with
        words) and value of each word, the words sorted by letter (stable), those of letter L in
        [bounds[L]:bounds[L + 1]] (the lexer builds it chunk by chunk, in cache)."""

    def __len__(self):
        return len(self.letter)

    @property
    def value(self):
        """float64 per word, in source order."""
        if self._value is None and self._grouped is not None:
            value = np.empty(len(self.letter))
            value[np.argsort(self.letter, kind="stable")] = self._grouped[1]
            self._value = value
        return self._value

    @value.setter
    def value(self, value):
        self._value = value
        if value is None:
            self._grouped = None

    @property
    def line(self):
        if self._line is None:
            self._line = np.repeat(np.arange(len(self.count), dtype=np.int32), self.count)
        return self._line

    def select(self, keep):
        """Words where ``keep`` (bool per word) is True."""
        count = np.bincount(self.line[keep], minlength=len(self.count)).astype(np.int32)
        return Words(self.letter[keep], self.value[keep], count, self.source)

    def col(self, k: int) -> int:
        """1-based column of word ``k``."""
        line = int(self.line[k])
        first = int(np.searchsorted(self.line, line))
        cols = self.source.columns(line)
        j = k - first
        return int(cols[j]) if j < len(cols) else 1


def _error(filename, line, col, what, expected=None, text=None):
    if text is not None and _SIEMENS.search(text):
        what += " (this looks like Siemens Sinumerik 840D language, not RS274NGC / ISO 6983 G-code)"
        expected = "an RS274NGC / ISO 6983 program, e.g. posted for LinuxCNC"
    return GCodeError(filename, line, col, what, expected)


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
    if digits == 0 and i < n and text[i] == "#":
        raise _error(filename, lineno, i + 1, f"parameters ('#') are not supported (after {letter} at column "
                     f"{letter_col})", "plain numbers after each word letter (expand parameters in the CAM post)")
    if digits == 0 and i < n and text[i] == "[":
        raise _error(filename, lineno, i + 1, f"expressions ('[ ]') are not supported (after {letter} at column "
                     f"{letter_col})", "plain numbers after each word letter")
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
        while j < n:
            ch = text[j]
            if ch in " \t\r":
                j += 1
            elif ch == "(":
                j = comment_end(j)
            else:
                break
        return j

    def comment_end(j):
        k = j + 1
        while k < n and text[k] != ")":
            if text[k] == "(":
                raise _error(filename, lineno, k + 1, "nested comment: '(' inside a comment opened at column "
                             f"{j + 1}", "')' to close the comment first")
            k += 1
        if k >= n:
            raise _error(filename, lineno, j + 1, "comment opened with '(' is not closed on this line",
                         "')' before the end of the line")
        return k + 1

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
        if ch == "#":
            raise _error(filename, lineno, col, "parameters ('#') are not supported",
                         "plain numbers after each word letter (expand parameters in the CAM post)")
        if ch == "[":
            raise _error(filename, lineno, col, "expressions ('[ ]') are not supported",
                         "plain numbers after each word letter")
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
    if keyword and keyword.group(0).lower() in _OWORD_KEYWORDS:
        col = j + (len(rest) - len(stripped)) + 1
        raise GCodeError(filename, lineno, i + 1,
                         f"o-word subroutines and control flow ('{m.group(0).strip()} {keyword.group(0)}') "
                         "are not supported", "a flat program (expand subroutines and loops in the CAM post)"
                         if col else None)
    # anything after the name must be a comment
    k = j
    while k < n:
        ch = text[k]
        if ch in " \t\r":
            k += 1
        elif ch == "(":
            close = text.find(")", k + 1)
            if close < 0:
                raise _error(filename, lineno, k + 1, "comment opened with '(' is not closed on this line",
                             "')' before the end of the line")
            if "(" in text[k + 1:close]:
                raise _error(filename, lineno, text.index("(", k + 1) + 1, "nested comment",
                             "')' to close the comment first")
            k = close + 1
        elif ch == ";":
            break
        else:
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


def _special_lines(data, starts):
    """0-based indices of the lines holding a byte the fast path does not read, in steps of about
    SCAN_BYTES of whole lines (one translate per byte, plus a per-line maximum where any is found)."""
    found = []
    n = len(starts)
    lo = 0
    while lo < n:
        hi = int(starts.searchsorted(starts[lo] + np.int32(SCAN_BYTES), side="right"))  # int32 key: no copy
        hi = max(hi, lo + 1)
        a = int(starts[lo])
        b = int(starts[hi]) if hi < n else len(data)
        marks = data[a:b].translate(_SPECIAL_LUT)  # (a translate without deletion is the fast one)
        if 1 in marks:
            marks = np.frombuffer(marks, np.uint8)
            found.append(np.flatnonzero(np.maximum.reduceat(marks, starts[lo:hi] - np.int32(a))) + lo)
        lo = hi
    return np.concatenate(found) if found else np.empty(0, np.int64)


# --- fast path tables -------------------------------------------------------------------------------
_FAST_LETTERS = "".join(sorted(WORD_LETTERS - {"O"}))  # O (program names, o-words) goes the slow way
_FAST_CHARS = (_FAST_LETTERS + _FAST_LETTERS.lower() + "0123456789.+- \t\r\n").encode("ascii")
_SPECIAL_LUT = bytes(0 if c in _FAST_CHARS else 1 for c in range(256))
_UPPER = bytes.maketrans(b"abcdefghijklmnopqrstuvwxyz", b"ABCDEFGHIJKLMNOPQRSTUVWXYZ")
_DIGITS = b"0123456789"
_NON_DIGITS = bytes(c for c in range(256) if not 48 <= c <= 57)
_NON_DIGIT_FLAG = bytes(0 if 48 <= c <= 57 else 1 for c in range(256))  # bytes -> bool: is a token
_U64 = np.uint64
_M1, _M2, _M3 = _U64(0x0F0F0F0F0F0F0F0F), _U64(0x00FF00FF00FF00FF), _U64(0x0000FFFF0000FFFF)
_PAD = b"00000000\n"
"""Each compact chunk starts with eight zero digits (so the 8-byte digit window of its first word
stays inside the buffer) and a newline (so its first line starts like every other)."""

# token classes: letter 0, newline 1, sign 2, point 3; a pair code is 8 * class + 2 * next class +
# (no digits between the two tokens)
_LETTER_T, _NEWLINE_T, _SIGN_T, _POINT_T = range(4)
_CLASS = [_SIGN_T if c in b"+-" else _POINT_T if c == 46 else _NEWLINE_T if c == 10 else _LETTER_T
          for c in range(256)]
_CLASS8 = bytes(8 * k for k in _CLASS)
_CLASS2 = bytes(2 * k for k in _CLASS)


def _pair_fault(cur, nxt, bare):
    """The grammar of a compact line ``([A-Z][+-]?(d+[.d*] | .d+))*`` on consecutive tokens."""
    return ((cur == _LETTER_T and bare and nxt in (_LETTER_T, _NEWLINE_T))  # letter without a number
            or (cur == _SIGN_T and bare and nxt != _POINT_T)               # sign without digits
            or (nxt == _SIGN_T and not (cur == _LETTER_T and bare))        # sign not right after its letter
            or (cur == _NEWLINE_T and not bare)                            # digits at the start of a line
            or (cur in (_NEWLINE_T, _POINT_T) and nxt == _POINT_T))        # point at line start; two points


_PAIR_OK = bytes(8 * c + 2 * n + b for c in range(4) for n in range(4) for b in (0, 1)
                 if not _pair_fault(c, n, b))
_PAIR_FAULT = np.ones(32, dtype=bool)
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
    """Integer value of 8 ASCII digits packed little-endian in a uint64 (zero bytes count as 0)."""
    v = ((v & _M1) * _U64(2561)) >> _U64(8)
    v = ((v & _M2) * _U64(6553601)) >> _U64(16)
    return ((v & _M3) * _U64(42949672960001)) >> _U64(32)


def _fast_chunk(t):
    """Words of ``t``: ``_PAD`` then the upper-cased text of whole fast lines with blanks removed, each
    ending in a newline.

    Returns (letters uint8, values float64, words per line int32) or the offset in ``t`` of the first
    fault (an int; the strict path then says what is wrong).  Every non-digit character is a token
    (letter, sign, point, newline); the grammar is checked on consecutive token pairs and the digits
    between them, the digits of each word are counted from the token positions and read eight at a
    time from the digit-only text."""
    # digits before each token, minus 8 (the pad): the index just past the token's digits, counted
    # in the digit-only text, is that of the 8-byte window ending at its last digit
    before = np.flatnonzero(np.frombuffer(t.translate(_NON_DIGIT_FLAG), np.bool_))
    n_tok = len(before)
    kind = np.frombuffer(t, np.uint8).take(before, mode="clip")  # the tokens (cheaper than deleting the digits)
    tokens = kind.tobytes()
    np.subtract(before, np.arange(8, n_tok + 8), out=before)
    code = np.frombuffer(tokens.translate(_CLASS8), np.uint8)[:-1] + \
        np.frombuffer(tokens.translate(_CLASS2), np.uint8)[1:]
    code += before[1:] == before[:-1]
    if code.tobytes().translate(None, _PAIR_OK):
        bad = int(np.flatnonzero(_PAIR_FAULT[code])[0])
        return int(before[bad]) + bad + 8
    let_tok = np.flatnonzero(kind >= 65)
    after = kind.take(let_tok + 1, mode="clip")  # (take, clip: the fastest gathers; indices valid by construction)
    point_tok = let_tok + 1
    point_tok += _IS_SIGN.take(after, mode="clip")
    has_point = kind.take(point_tok, mode="clip") == 46
    end_tok = point_tok + has_point                 # the next letter or newline
    d_end = before.take(end_tok, mode="clip")
    n_dig = d_end - before.take(let_tok, mode="clip")
    if not n_dig.all():                             # "X." or "X-.": a point but no digit
        w = int(np.flatnonzero(n_dig == 0)[0])
        return int(before[let_tok[w]]) + int(let_tok[w]) + 8
    frac = d_end - before.take(point_tok, mode="clip")                # 0 without a point (point_tok is then end_tok)
    newlines = np.flatnonzero(kind == 10)
    counts = np.diff(np.searchsorted(let_tok, newlines)).astype(np.int32)
    digits = t.translate(None, _NON_DIGITS)
    window = np.ndarray((len(digits) - 7,), dtype="<u8", buffer=digits, strides=(1,))
    mant = _eight_digits(window.take(d_end, mode="clip") & _MASK_TOP.take(n_dig, mode="clip")).astype(np.float64)
    long = np.flatnonzero(n_dig > 8)
    if len(long):
        high = window[d_end[long] - 8] & _MASK_TOP[n_dig[long] - 8]
        mant[long] += _eight_digits(high).astype(np.float64) * 1e8
    frac += _NEG_OFFSET.take(after, mode="clip")
    value = np.divide(mant, _SIGNED_POW10.take(frac, mode="clip"), out=mant)
    very_long = np.flatnonzero(n_dig > MAX_DIGITS)  # (then also any with more than 22 after the point)
    for w in very_long:  # beyond exact integer arithmetic: take strtod's answer for those few words
        first = int(before[let_tok[w]]) + int(let_tok[w]) + 9
        k = int(end_tok[w])
        end = int(before[k]) + k + 8
        value[w] = float(t[first:end].decode("ascii"))
        if not math.isfinite(value[w]):
            return first - 1
    return kind.take(let_tok, mode="clip") - np.uint8(65), value, counts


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


def lex(data: bytes, filename: str):
    """Tokenize a whole program.  Returns (Words, LineFlags, n_lines, end_line) where ``end_line`` is the
    0-based line of a closing ``%`` (text after it is not read) or None."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    buf = np.frombuffer(data, dtype=np.uint8)
    starts, ends = _line_table(buf)
    n_lines = len(starts)
    lengths = ends - starts
    too_long = np.flatnonzero(lengths > MAX_LINE_BYTES)
    if len(too_long):
        k = int(too_long[0])
        raise GCodeError(filename, k + 1, MAX_LINE_BYTES + 1,
                         f"line is {int(lengths[k])} bytes long", f"at most {MAX_LINE_BYTES} bytes a line")
    del lengths
    special = _special_lines(data, starts)
    flags = LineFlags()

    # A program that opens with '%' ends at the next '%' line (LinuxCNC): find where to stop.
    end_line = None
    opening = None
    if len(special):
        first = _first_nonblank_line(buf, starts, ends)
        if first is not None and _is_percent_line(buf, starts[first], ends[first]):
            opening = first
            pct = [k for k in special if k > opening and _is_percent_line(buf, starts[k], ends[k])]
            if not pct:
                raise GCodeError(filename, n_lines, 1, f"the program opens with '%' on line {opening + 1} "
                                 "but has no closing '%' (the file may be truncated)",
                                 "a '%' line at the end of the program")
            end_line = int(pct[0])
            special = special[special <= end_line]
            starts, ends = starts[:end_line + 1], ends[:end_line + 1]
    tape_marks = {opening, end_line}
    n_read = len(starts)

    # special lines: comments blanked for the fast path where that reads the same, else the whole
    # line is blanked and read by the strict path
    special_at = special.tolist()
    special_start = starts[special].tolist()
    cleaned = []  # the fast-path text of each special line
    slow_lines = []
    for k, a, b in zip(special_at, special_start, ends[special].tolist()):
        text = _blank_comments(data[a:b]) if BLANK_COMMENTS else None
        if text is None:
            text = b" " * (b - a)
            slow_lines.append(k)
        cleaned.append(text)
    special = np.asarray(slow_lines, dtype=np.int64)

    # fast path over chunks of whole lines
    out = _WordBuffer(n_read, int(ends[-1]) + 1 if n_read else 0)
    fast_bad = None
    view = memoryview(data)
    lo = 0
    s_next = 0  # next entry of special_at
    while lo < n_read:
        hi = int(starts.searchsorted(starts[lo] + np.int32(CHUNK_BYTES)))  # int32 key: no copy of starts
        hi = min(max(hi, lo + 1), n_read)
        a, b = int(starts[lo]), int(ends[hi - 1])
        piece = bytearray(_PAD)
        piece += view[a:b]
        piece += b"\n"
        s_end = bisect.bisect_left(special_at, hi, s_next)
        for at, text in zip(special_start[s_next:s_end], cleaned[s_next:s_end]):
            at += len(_PAD) - a
            piece[at:at + len(text)] = text
        s_next = s_end
        res = _fast_chunk(piece.translate(_UPPER, b" \t\r"))
        if isinstance(res, int):
            # the strict path decides which line of this chunk is the first wrong one
            compact = piece.translate(_UPPER, b" \t\r")
            fast_bad = lo + compact.count(b"\n", len(_PAD), res)
            slow_set = set(slow_lines)
            for k in range(lo, hi):
                if k in slow_set:
                    continue
                try:
                    _slow(data, starts, ends, k, filename, [], LineFlags())
                except GCodeError:
                    fast_bad = k
                    break
            break
        out.add(lo, hi, b + 1, *res)
        lo = hi
    del cleaned, view
    # slow path: special lines before the first fast fault, then the faulty line itself
    slow_words: list = []
    for k in special:
        k = int(k)
        if fast_bad is not None and k > fast_bad:
            break
        _slow(data, starts, ends, k, filename, slow_words, flags)
        if flags.percent and flags.percent[-1] == k and k not in tape_marks:
            col = bytes(buf[starts[k]:ends[k]]).index(b"%") + 1
            raise GCodeError(filename, k + 1, col, "'%' tape mark in the middle of the program",
                             "'%' only on the first line and on the line that ends the program")
    if fast_bad is not None:
        _slow(data, starts, ends, fast_bad, filename, [], flags)
        raise GCodeError(filename, fast_bad + 1, 1, "line cannot be read", _EXPECTED_WORD)  # pragma: no cover
    source = Source(filename, data, starts, ends)
    return _merge(out, slow_words, source), flags, n_lines, end_line


def _first_nonblank_line(buf, starts, ends):
    for k in range(len(starts)):
        seg = bytes(buf[starts[k]:ends[k]]).strip()
        if seg:
            return k
    return None


def _is_percent_line(buf, a, b):
    seg = bytes(buf[a:b]).strip()
    return seg[:1] == b"%"


def _slow(data, starts, ends, k, filename, words, flags):
    raw = data[starts[k]:ends[k]]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        col = len(raw[:exc.start].decode("utf-8")) + 1
        raise GCodeError(filename, k + 1, col, f"byte 0x{raw[exc.start]:02x} is not UTF-8",
                         "UTF-8 (or ASCII) text") from None
    lex_line(text, k + 1, filename, words, flags, k)


class _WordBuffer:
    """The fast path's words, written chunk after chunk into arrays sized from the words per byte
    seen so far (one allocation for the program, not one per chunk plus a concatenation: fewer
    fresh pages to fault in)."""

    def __init__(self, n_lines, n_bytes):
        self.n_bytes = n_bytes
        self.letter = np.empty(0, np.uint8)
        self.value = np.empty(0)
        self.count = np.zeros(n_lines, np.int32)
        self.n = 0
        self.chunk_starts = [0]
        self.chunk_lines = [0]

    def add(self, line_lo, line_hi, bytes_done, letter, value, count):
        m = self.n + len(letter)
        if m > len(self.letter):
            size = max(m, int(len(self.letter) * 1.25),
                       int(m * 1.05 * self.n_bytes / max(bytes_done, 1)) + 4096)
            self.letter = np.concatenate((self.letter[:self.n], np.empty(size - self.n, np.uint8)))
            self.value = np.concatenate((self.value[:self.n], np.empty(size - self.n)))
        self.letter[self.n:m] = letter
        self.value[self.n:m] = value
        self.count[line_lo:line_hi] = count
        self.n = m
        self.chunk_starts.append(m)
        self.chunk_lines.append(line_hi)

    def letter_order(self):
        """(bounds, block int32, value float64): the block (0-based index among the lines holding
        words) and value of each word, the words sorted by letter (stable), those of letter L in
        [bounds[L]:bounds[L + 1]].  Sorted and gathered chunk by
        chunk (small sorts and gathers, in cache), so the interpreter reads each letter's blocks and
        values sequentially instead of gathering them across the whole program."""
        letter, value = self.letter[:self.n], self.value[:self.n]
        bounds = np.concatenate(([0], np.cumsum(np.bincount(letter, minlength=26))))
        block = np.empty(self.n, dtype=np.int32)
        sorted_value = np.empty(self.n)
        at = bounds[:-1].tolist()
        first_block = 0
        chunks = zip(self.chunk_starts[:-1], self.chunk_starts[1:], self.chunk_lines[:-1], self.chunk_lines[1:])
        for lo, hi, line_lo, line_hi in chunks:
            chunk = letter[lo:hi]
            chunk_order = np.argsort(chunk, kind="stable").astype(np.int32)
            per_line = self.count[line_lo:line_hi]
            per_block = per_line[per_line > 0]
            chunk_block = np.repeat(np.arange(first_block, first_block + len(per_block), dtype=np.int32),
                                    per_block).take(chunk_order)
            first_block += len(per_block)
            chunk_value = value[lo:hi].take(chunk_order)
            chunk_counts = np.bincount(chunk, minlength=26).tolist()
            first = 0
            for lt in np.flatnonzero(chunk_counts).tolist():
                k = chunk_counts[lt]
                block[at[lt]:at[lt] + k] = chunk_block[first:first + k]
                sorted_value[at[lt]:at[lt] + k] = chunk_value[first:first + k]
                at[lt] += k
                first += k
        return bounds, block, sorted_value


def _merge(out, slow_words, source):
    letter, value, count = out.letter[:out.n], out.value[:out.n], out.count
    letter_order = out.letter_order() if not slow_words else None
    if slow_words:
        sl = np.array([w[2] for w in slow_words], dtype=np.int64)
        first = np.concatenate([[0], np.cumsum(count, dtype=np.int64)])
        at = first[sl]
        letter = np.insert(letter, at, np.array([w[0] for w in slow_words], dtype=np.uint8))
        value = np.insert(value, at, np.array([w[1] for w in slow_words], dtype=np.float64))
        np.add.at(count, sl, 1)
        source.slow_cols = {}
        for w in slow_words:
            source.slow_cols.setdefault(w[2], []).append(w[3])
    return Words(letter, None if letter_order is not None else value, count, source, letter_order)
