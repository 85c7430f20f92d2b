"""The strict line reader: one line of plain RS274NGC read character by character into words, every fault a
GCodeError at its column (with a hint where the text is Siemens 840D), and what only the executing interpreter
reads (a parameter, an expression, an o-word, an L or D word) signalled by :class:`NeedsExecution`.  The
language's limits (line length, digits) and its word letters are defined here; the comment rules
(:func:`comment_end`) are the one scanner both readers use."""

from __future__ import annotations

import math
import re

from ..errors import GCodeError

MAX_LINE_BYTES = 4096
"""Longest accepted line, in bytes without the newline.  LinuxCNC's rs274 refuses lines longer than
255 characters ("Command too long"); we allow more for long CAM comments but bound hostile input."""

MAX_DIGITS = 15
"""Digits in a number that the fast path converts exactly; longer numbers go to the slow path."""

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
