"""Tokenizer: program bytes -> columnar words (letter, value, line, column), strictly.

Two paths that accept exactly the same language:

* the **fast path** works on the whole byte buffer at once with numpy, in chunks of whole lines.  It
  handles every line made only of letters, digits, ``. + -``, blanks and CR (the bulk of any CAM
  program).  Like LinuxCNC's rs274 it removes blanks first, so ``X 1 0.5`` is ``X10.5``.  A number is
  ``[+-]?(digits[.digits] | .digits)``; its value is the integer of its digits divided by a power of
  ten, which is correctly rounded (the same double as ``strtod``) for up to 15 digits.
* the **strict slow path** (:func:`lex_line`) reads one line character by character.  It takes every
  line the fast path does not (comments, ``%``, ``/``, ``O`` names, non-ASCII text in comments, numbers
  with more than 15 digits) and re-reads any line the fast path found wrong, to raise a
  :class:`~cncmotion.errors.GCodeError` that names the line, the column and what was expected.

Memory is bounded by the chunk size (about 1 MiB of text at a time) plus the word arrays; no Python
object is made per fast line.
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

CHUNK_BYTES = 1 << 20

# character classes of the fast path
_NL, _LETTER, _DIGIT, _DOT, _SIGN, _BLANK, _OTHER = range(7)
_CLASS = np.full(256, _OTHER, dtype=np.uint8)
_CLASS[ord("\n")] = _NL
for _c in b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz":
    _CLASS[_c] = _LETTER
for _c in b"0123456789":
    _CLASS[_c] = _DIGIT
_CLASS[ord(".")] = _DOT
_CLASS[ord("+")] = _SIGN
_CLASS[ord("-")] = _SIGN
for _c in b" \t\r":
    _CLASS[_c] = _BLANK
_CLASS[ord("O")] = _CLASS[ord("o")] = _OTHER  # program names and o-words: slow path
_POW10 = 10.0 ** np.arange(23)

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
_VALID_LETTER = np.zeros(256, dtype=bool)
for _c in WORD_LETTERS:
    _VALID_LETTER[ord(_c)] = _VALID_LETTER[ord(_c.lower())] = True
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


class Words:
    """Columnar words in source order: ``letter`` (uint8, 0 = 'A'), ``value`` (float64), ``line``
    (int32, 0-based), ``col`` (int32, 1-based character column of the letter)."""

    __slots__ = ("letter", "value", "line", "col")

    def __init__(self, letter, value, line, col):
        self.letter = letter
        self.value = value
        self.line = line
        self.col = col

    def __len__(self):
        return len(self.letter)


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


def _line_table(buf):
    """0-based (start, end) byte offsets of every line (end excludes the newline)."""
    nl = np.flatnonzero(buf == 10)
    starts = np.empty(len(nl) + 1, dtype=np.int64)
    starts[0] = 0
    starts[1:] = nl + 1
    ends = np.empty(len(nl) + 1, dtype=np.int64)
    ends[:-1] = nl
    ends[-1] = len(buf)
    if len(buf) and buf[-1] == 10:  # a final newline does not start another line
        starts, ends = starts[:-1], ends[:-1]
    return starts, ends


def _fast_chunk(buf, starts, ends, line0):
    """Fast-path words of lines ``line0 ..`` whose bytes are ``buf[starts[0]:ends[-1]]`` (no special
    lines inside: those were blanked).  Returns (letter, value, line, col, bad_line, long_words)."""
    base = starts[0]
    chunk = buf[base:ends[-1]]
    cls = _CLASS[chunk]
    keep = np.flatnonzero(cls != _BLANK)
    c = cls[keep]
    empty = np.empty(0, np.int64)
    if len(c) == 0:
        return (np.empty(0, np.uint8), np.empty(0), empty, empty, None, empty)
    # faults: the position (in ``keep``) of every character that breaks the grammar
    is_letter = c == _LETTER
    num = (c == _DIGIT) | (c == _DOT)
    prev = np.empty_like(c)
    prev[0] = _NL
    prev[1:] = c[:-1]
    nxt = np.empty_like(c)
    nxt[-1] = _NL
    nxt[:-1] = c[1:]
    fault = (c == _OTHER)
    fault |= is_letter & ~_VALID_LETTER[chunk[keep]]
    fault |= is_letter & ~((nxt == _DIGIT) | (nxt == _DOT) | (nxt == _SIGN))
    fault |= (c == _SIGN) & ((prev != _LETTER) | ~((nxt == _DIGIT) | (nxt == _DOT)))
    fault |= num & (prev == _NL)
    wid = np.cumsum(is_letter) - 1  # word of each character (-1 before the first letter)
    n_words = int(is_letter.sum())
    digit = c == _DIGIT
    dot = c == _DOT
    dwid = wid[digit]
    ndig = np.bincount(dwid, minlength=n_words)
    ndot = np.bincount(wid[dot], minlength=n_words)
    letter_k = np.flatnonzero(is_letter)
    bad_word = (ndig == 0) | (ndot > 1)
    if fault.any() or bad_word.any():
        first = len(c)
        if fault.any():
            first = int(np.argmax(fault))
        if bad_word.any():
            first = min(first, int(letter_k[np.argmax(bad_word)]))
        pos = base + keep[first]
        bad_line = int(np.searchsorted(starts, pos, side="right") - 1) + line0
        return None, None, None, None, bad_line, None
    # values: integer of the digits (exact below 2**53) / 10**(digits after the point)
    ddig = (chunk[keep[digit]] - 48).astype(np.float64)
    first_digit = np.cumsum(ndig) - ndig
    rank = np.arange(len(dwid)) - first_digit[dwid]
    power = ndig[dwid] - 1 - rank
    long_words = np.flatnonzero(ndig > MAX_DIGITS)
    power = np.minimum(power, 22)
    mant = np.bincount(dwid, weights=ddig * _POW10[power], minlength=n_words)
    dot_k = np.full(n_words, len(c), dtype=np.int64)
    dot_k[wid[dot]] = np.flatnonzero(dot)
    after = np.flatnonzero(digit) > dot_k[dwid]
    frac = np.bincount(dwid, weights=after, minlength=n_words).astype(np.int64)
    value = mant / _POW10[np.minimum(frac, 22)]
    neg = chunk[keep[letter_k + 1]] == ord("-")
    value[neg] = -value[neg]
    letter_pos = base + keep[letter_k]
    letter = (chunk[keep[letter_k]] & 0xDF) - 65
    line_local = np.searchsorted(starts, letter_pos, side="right") - 1
    col = letter_pos - starts[line_local] + 1
    if len(long_words):
        # exactness beyond 15 digits: take strtod's answer for those few words
        for w in long_words:
            k = letter_k[w] + 1
            end = letter_k[w + 1] if w + 1 < n_words else len(c)
            while end > k and c[end - 1] == _NL:
                end -= 1
            text = bytes(chunk[keep[k:end]]).decode("ascii")
            v = float(text)
            if not math.isfinite(v):
                return None, None, None, None, int(line_local[w]) + line0, None
            value[w] = v
    return letter.astype(np.uint8), value, line_local + line0, col, None, long_words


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
    special_mask = _CLASS[buf] == _OTHER
    special_pos = np.flatnonzero(special_mask)
    del special_mask
    special = np.unique(np.searchsorted(starts, special_pos, side="right") - 1) if len(special_pos) else \
        np.empty(0, np.int64)
    del special_pos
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
            n_lines_read = end_line + 1
            special = special[special < n_lines_read]
            starts, ends = starts[:n_lines_read], ends[:n_lines_read]
    tape_marks = {opening, end_line}

    # fast path over chunks of whole lines, special lines blanked out
    work = buf.copy() if len(special) else buf
    for k in special:
        work[starts[k]:ends[k]] = 32
    parts = []
    slow_words: list = []
    fast_bad = None
    n_read = len(starts)
    bounds = np.searchsorted(starts, np.arange(0, len(buf) + CHUNK_BYTES, CHUNK_BYTES))
    bounds = np.unique(np.concatenate([bounds, [n_read]]))
    bounds = bounds[bounds <= n_read]
    for a, b in zip(bounds[:-1], bounds[1:]):
        if a == b:
            continue
        res = _fast_chunk(work, starts[a:b], ends[a:b], int(a))
        if res[4] is not None:
            fast_bad = res[4]
            break
        parts.append(res[:4])
    # slow path: special lines before the first fast fault, then the faulty line itself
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
    return _merge(parts, slow_words), flags, n_lines, end_line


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


def _merge(parts, slow_words):
    letters = [p[0] for p in parts]
    values = [p[1] for p in parts]
    lines = [p[2] for p in parts]
    cols = [p[3] for p in parts]
    if slow_words:
        sw = np.array([w[0] for w in slow_words], dtype=np.uint8)
        letters.append(sw)
        values.append(np.array([w[1] for w in slow_words], dtype=np.float64))
        lines.append(np.array([w[2] for w in slow_words], dtype=np.int64))
        cols.append(np.array([w[3] for w in slow_words], dtype=np.int64))
    if not letters:
        e = np.empty(0, np.int32)
        return Words(np.empty(0, np.uint8), np.empty(0), e, e.copy())
    letter = np.concatenate(letters)
    value = np.concatenate(values)
    line = np.concatenate(lines).astype(np.int32)
    col = np.concatenate(cols).astype(np.int32)
    if slow_words:
        order = np.lexsort((col, line))
        letter, value, line, col = letter[order], value[order], line[order], col[order]
    return Words(letter, value, line, col)
