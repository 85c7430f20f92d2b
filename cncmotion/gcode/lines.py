"""One source line as the executing interpreter reads it: block delete, an o-word (label, keyword, values), or
words and parameter assignments whose values are compiled expressions (``expr``), and the comments that carry
messages ``(MSG, ...)``, ``(DEBUG, ...)``, ``(PRINT, ...)``.  Comments are scanned by the lexer's
``skip_blanks_and_comments``: one set of comment rules for both readers."""

from __future__ import annotations

import re

from .expr import ExprError, Reader
from .strict import _error, skip_blanks_and_comments

_WORD_LETTERS = set("abcdfghijklmnpqrstxyz@^")  # @ ^: polar radius and angle in the XY plane
_O_KEYWORDS = ("endsub", "endwhile", "endif", "endrepeat", "elseif", "else", "sub", "call", "do", "while",
               "if", "repeat", "break", "continue", "return")
_LETTER_HELP = {
    "u": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "v": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "w": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "e": "E words are not supported",
}
_SIMPLE_LETTERS = frozenset("xyzabcfgijkrs")


def oname(label):
    """An o-word label as written: o100, o<name>."""
    return f"o{label}" if label.isdigit() else f"o<{label}>"


class Line:
    """One source line read: block delete, o-word (label, keyword, values, column) or words
    [(letter, value, column)] and assignments [(index or name, value, column)], and comments."""

    __slots__ = ("delete", "olabel", "okeyword", "ovalues", "ocol", "words", "assign", "messages", "name", "simple")

    def __init__(self):
        self.simple = False  # words of a plain move only (see Executor._fast_move)
        self.delete = False
        self.olabel = None
        self.okeyword = None
        self.ovalues = ()
        self.ocol = 1
        self.words = []
        self.assign = []
        self.messages = []
        self.name = None  # a program name O1234 / O<name> alone on its line


def compact_line(text, lineno, filename):
    """(compact, cols, comments): ``text`` outside comments in lower case without blanks, the 1-based
    column of each of its characters, and the comments [(column, text)]."""
    out = []
    cols = []
    comments = []
    n = len(text)
    i = 0
    while i < n:
        ch = text[i]
        if ch in " \t\r(":
            i = skip_blanks_and_comments(text, i, filename, lineno, comments)
        elif ch == ";":
            break
        else:
            out.append(ch.lower() if ch.isascii() else ch)
            cols.append(i + 1)
            i += 1
    return "".join(out), cols, comments


_MESSAGE = re.compile(r"\s*(msg|debug|print)\s*,(.*)$", re.IGNORECASE | re.DOTALL)


def read_line(text, lineno, filename):
    """A :class:`Line` from the source text of one line (without its newline)."""
    t, cols, comments = compact_line(text, lineno, filename)
    line = Line()
    for col, body in comments:
        m = _MESSAGE.match(body)
        if m:
            line.messages.append((m.group(1).lower(), m.group(2)))
    reader = Reader(t, cols)
    try:
        _read_items(line, t, cols, reader, lineno, filename, text)
    except ExprError as e:
        raise _error(filename, lineno, e.col, e.what, e.expected, text) from None
    line.simple = bool(line.words) and all(ch in _SIMPLE_LETTERS for ch, _, _ in line.words)
    return line


def _read_items(line, t, cols, reader, lineno, filename, text):
    n = len(t)
    i = 0
    if i < n and t[i] == "/":
        line.delete = True
        i += 1
    if i < n and t[i] == "n":
        j = i + 1
        while j < n and (t[j].isdigit() or t[j] == "."):
            j += 1
        if j == i + 1:
            reader.fail(i, "N word without a number", "N followed by digits")
        i = j
    if i < n and t[i] == "o":
        _read_oword(line, t, i, reader, text)
        return
    while i < n:
        ch = t[i]
        col = cols[i]
        if ch == "#":
            index, j, name = reader.read_index(i + 1)
            if j >= n or t[j] != "=":
                reader.fail(j if j < n else i, "parameter reference where a word was expected",
                            "'#<parameter>=<value>' (an assignment) or a word letter")
            value, j = reader.read_value(j + 1)
            line.assign.append((name if name is not None else index, value, col))
            i = j
            continue
        if ch in _WORD_LETTERS:
            value, i = reader.read_value(i + 1)
            line.words.append((ch, value, col))
            continue
        if ch in _LETTER_HELP:
            reader.fail(i, f"unsupported word letter {ch.upper()!r}: {_LETTER_HELP[ch]}",
                        "a word letter A B C F G H I J K L M N P Q R S T X Y Z @ ^, a comment or the end of the line")
        if ch == "o":
            reader.fail(i, "an O word must start its line", "o-words (o100 if ...) alone on their line")
        if ch == "%":
            reader.fail(i, "'%' inside a line", "'%' alone on its line")
        if ch == ")":
            reader.fail(i, "')' without an opening '('", "a comment in '( )'")
        if ch == "/":
            reader.fail(i, "block delete '/' not at the start of the line", "'/' only as the first character of a block")
        if ch.isalpha() and ch.isascii():
            reader.fail(i, f"unknown word letter {ch.upper()!r}", "a word letter, a comment or the end of the line")
        if ch in "0123456789.+-":
            reader.fail(i, f"number {ch!r} without a word letter before it", "a word letter before every number")
        reader.fail(i, f"unexpected character {ch!r}", "a word letter, a comment or the end of the line")


def _read_oword(line, t, i, reader, text):
    n = len(t)
    j = i + 1
    if j < n and t[j] == "<":
        end = t.find(">", j + 1)
        if end < 0:
            reader.fail(j, "o-word name '<' without '>'", "o<name>")
        label = t[j + 1:end]
        j = end + 1
    else:
        k = j
        while k < n and t[k].isdigit():
            k += 1
        if k == j:
            reader.fail(i, "O word without a number or <name>", "o100 ... or o<name> ...")
        label = str(int(t[j:k]))
        j = k
    line.ocol = reader.col(i)
    if j >= n:
        line.name = label
        return
    kw = next((k for k in _O_KEYWORDS if t.startswith(k, j)), None)
    if kw is None:
        reader.fail(j, f"unknown o-word keyword {t[j:j + 8]!r}",
                    "sub, endsub, return, call, if, elseif, else, endif, while, endwhile, do, repeat, "
                    "endrepeat, break or continue")
    line.olabel, line.okeyword = label, kw
    j += len(kw)
    values = []
    while j < n and t[j] == "[":
        v, j = reader.read_bracket(j)
        values.append(v)
    if j < n:
        reader.fail(j, f"text after {oname(label)} {kw}: {t[j:j + 12]!r}", f"{oname(label)} {kw} [expression] ... alone on its line")
    need = {"if": 1, "elseif": 1, "while": 1, "repeat": 1}
    if kw in need and len(values) != 1:
        reader.fail(j if j < n else i, f"{oname(label)} {kw} without its [condition]", f"{oname(label)} {kw} [expression]")
    if kw in ("endsub", "return", "sub", "else", "endif", "endwhile", "do", "endrepeat", "break", "continue") \
            and len(values) > (1 if kw in ("endsub", "return") else 0):
        reader.fail(i, f"{oname(label)} {kw} with more than {1 if kw in ('endsub', 'return') else 'no'} value",
                    f"{oname(label)} {kw}")
    line.ovalues = tuple(values)
