"""The executing interpreter: RS274NGC with parameters, expressions, o-words, offsets and canned cycles.

Programs that need it (a ``#``, a ``[``, an o-word, or a code whose geometry depends on controller
state: G10, G28/G30, G43/G43.1/G43.2, G53, G54-G59.3, G92, canned cycles) are run here line by line, as
LinuxCNC's ``rs274`` runs them; every other program takes the vectorized path of ``lexer`` and
``interpret`` unchanged.  What this module *executes* it turns into plain blocks (absolute axis words,
an explicit G0-G3 on every moving block, the other words as written) that ``interpret`` then reads
vectorized, so the two paths share every rule of arcs, feeds, units and modal groups.

Each source line is read once (``compact_line`` then a :class:`Line`) and its values compiled to
closures (``expr``); a loop re-runs the compiled line.  The blocks executed are written to compact
``array`` columns (letter, value, column per word; words, source line and file per block), never a
Python object per block, so a loop that runs a million times makes a million rows.

Semantics (LinuxCNC 2.9):

* numbered parameters ``#1``-``#5602`` (``#1``-``#30`` are the arguments and locals of a call, saved
  and restored around it), named ``#<local>`` (per call level) and ``#<_global>`` (names lower case,
  blanks removed); an undefined named parameter is an error, a numbered one reads 0; the assignments
  of a line take effect after the whole line is read;
* predefined: ``#5161``-``#5166`` (G28 position), ``#5181``-``#5186`` (G30), ``#5210``-``#5216`` (G92),
  ``#5220`` (coordinate system 1-9), ``#5221``-``#5230`` + 20 k (G54-G59.3), ``#5400`` tool,
  ``#5401``-``#5409`` its offsets, ``#5410`` diameter, ``#5420``-``#5428`` position; ``#<_x>`` ... ``#<_c>``,
  ``#<_metric>``, ``#<_imperial>``, ``#<_absolute>``, ``#<_incremental>``, ``#<_feed>``, ``#<_rpm>``,
  ``#<_current_tool>``, ``#<_selected_tool>``, ``#<_coord_system>``, ``#<_motion_mode>``, ``#<_plane>``,
  ``#<_call_level>``, ``#<_line>``, ``#<_value>``, ``#<_value_returned>``;
* o-words ``sub/endsub/return/call`` (arguments to ``#1``-``#30``, ``endsub [v]`` / ``return [v]`` set
  ``#<_value>``), ``if/elseif/else/endif``, ``while/endwhile``, ``do/while``, ``repeat/endrepeat``,
  ``break/continue``, numbered or named; ``o<name> call`` of a sub not defined in the program reads
  ``name.ngc`` from the subroutine path; calls nest at most MAX_CALL_DEPTH deep, and a program that
  executes more than ``max_executed_lines`` lines is refused at the line it reached;
* ``(MSG, ...)``, ``(DEBUG, ...)`` and ``(PRINT, ...)`` go to the ``cncmotion.gcode`` log (parameters
  substituted in DEBUG and PRINT, as rs274 prints them);
* coordinates: the end points written are in the frame of the machine's axes less the tool length,
  ``program + G5x + G92 offsets`` (continuous where an offset changes; ``Program.extra['work_offset']``
  holds the offsets per block, so program coordinates as rs274 prints them are ``end - work_offset``);
  G53 moves to machine coordinates; G28/G30 go through the intermediate point to the stored position;
* tool length: G43 [H], G43.1 Z, G43.2 H, G49 with a LinuxCNC tool table; the length in effect per block
  is ``Program.extra['tool_length_mm']`` (the controlled point is ``end`` + that length along Z);
* canned cycles G73 G81 G82 G83 G85 G89 in the XY plane with G98/G99 and L repeats, expanded into the
  traverses, feeds and dwells rs274 makes; G80 cancels.  G74/G84/G86/G87/G88/G76, lathe cycles G70-G72 and
  cycles outside G17 are refused with the line;
* cutter radius compensation G40/G41/G42/G41.1/G42.1 in G17 and G18 (``cutter_comp``: rs274's offset moves,
  corner arcs and concave cut-backs, which hold each move back until the next is known); D is a tool number
  of the tool table (its diameter) under G41/G42, a diameter under G41.1/G42.1;
* splines G5 / G5.1 in XY (``splines``): the biarcs LinuxCNC's controller moves along, one block each, their
  blocks marked per spline in ``Program.extra['spline']`` (1, 2, ...; 0 elsewhere) and ``['spline_order']``.
"""

from __future__ import annotations

import logging
import math
import os
import re
from array import array

import numpy as np

from ..errors import GCodeError
from . import codes as C
from .cutter_comp import LEFT, RIGHT, CutterComp
from .expr import ExprError, Reader
from .splines import BiarcFailure, spline_pieces

log = logging.getLogger("cncmotion.gcode")

MAX_EXECUTED_LINES = 10_000_000
"""Default bound on the lines a program may execute (loops included): past it the program is refused
at the line it reached (about a minute of work here), never left to run on."""

MAX_CALL_DEPTH = 10
"""Deepest nesting of subroutine calls (LinuxCNC's INTERP_SUB_ROUTINE_LEVELS)."""

N_PARAMETERS = 5603  # #0 .. #5602

_AXES = "xyzabc"
_WORD_LETTERS = set("abcdfghijklmnpqrstxyz@^")  # @ ^: polar radius and angle in the XY plane
_O_KEYWORDS = ("endsub", "endwhile", "endif", "endrepeat", "elseif", "else", "sub", "call", "do", "while",
               "if", "repeat", "break", "continue", "return")
_LETTER_HELP = {
    "u": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "v": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "w": "U V W axes are not supported (cncmotion reads X Y Z A B C)",
    "e": "E words are not supported",
}
# G codes this module executes itself (ten times the number); the rest pass to ``interpret``
CYCLES = {730, 810, 820, 830, 850, 890}
REFUSED_HERE = {
    **{k: "lathe roughing and finishing cycles (G70, G71, G72) are not implemented" for k in (700, 710, 711, 720, 721)},
    740: "left-hand tapping G74 is not implemented", 840: "tapping G84 is not implemented",
    860: "boring cycle G86 (spindle stop in the cycle) is not implemented",
    870: "back boring G87 is not implemented", 880: "boring cycle G88 (manual retract) is not implemented",
    760: "threading cycle G76 is not implemented", 520: "G52 local offsets are not supported",
}
COMP_CODES = {400, 410, 411, 420, 421}
SPLINES = {50: 4, 51: 3}  # G5, G5.1 -> the order of the NURBS they make
EXECUTED_G = {*COMP_CODES, *SPLINES, 70, 80, 100, 280, 281, 300, 301, 430, 431, 432, 490, 530, 540, 550, 560, 570, 580, 590, 591, 592, 593,
              920, 921, 922, 923, 980, 990, *CYCLES}
MM_PER_INCH = 25.4
G83_RAPID_DELTA = {21: 0.254, 20: 0.010}  # LinuxCNC's G83/G73 clearance above the last peck


class ToolTable:
    """LinuxCNC ``tool.tbl`` rows: ``T<n> P<pocket> [X.. Y.. Z.. A.. B.. C.. U.. V.. W..] [D<diameter>]
    [I.. J.. Q..] [;comment]``, lengths in mm (the file's numbers times ``mm_per_unit``)."""

    def __init__(self, tools=None, filename="<tool table>"):
        self._tools = dict(tools or {})  # tool number -> {"z": mm, "x": mm, "d": mm}
        self.filename = filename
        self._path = None

    @classmethod
    def on_demand(cls, path, mm_per_unit=1.0):
        """A table read from ``path`` when a program first asks for a tool (a missing file is an error then)."""
        table = cls({}, os.fspath(path))
        table._path = (os.fspath(path), mm_per_unit)
        return table

    @property
    def tools(self):
        if self._path is not None:
            path, mm_per_unit = self._path
            self._path = None
            self._tools = ToolTable.read(path, mm_per_unit)._tools
        return self._tools

    @classmethod
    def read(cls, path, mm_per_unit=1.0):
        name = os.fspath(path)
        lines = _read_lines(name, "the tool table", "a readable LinuxCNC tool.tbl")
        tools = {}
        for k, raw in enumerate(lines, 1):
            text = raw.split(";", 1)[0]
            if not text.strip():
                continue
            row = {}
            tool = None
            for m in re.finditer(r"\S+", text):
                word = m.group(0)
                letter, value = word[0].upper(), word[1:]
                try:
                    v = float(value)
                except ValueError:
                    raise GCodeError(name, k, m.start() + 1, f"cannot read {word!r} in the tool table",
                                     "words like T1 P1 Z12.5 D6") from None
                if letter == "T":
                    tool = int(v)
                elif letter in "XYZABCUVWDIJQ":
                    row[letter.lower()] = v * mm_per_unit if letter in "XYZUVWD" else v
                elif letter != "P":
                    raise GCodeError(name, k, m.start() + 1, f"unknown tool-table word {word!r}",
                                     "T P X Y Z A B C U V W D I J Q")
            if tool is None:
                raise GCodeError(name, k, 1, "tool-table row without a T word", "T<number> first")
            tools[tool] = row
        return cls(tools, name)


def _read_lines(name: str, what: str, expected: str) -> list[str]:
    """The lines of a side file a program reads (tool table, parameter file); GCodeError at line 0 if unreadable."""
    try:
        with open(name, encoding="utf-8") as f:
            return f.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise GCodeError(name, 0, 0, f"cannot read {what}: {exc}", expected) from None


def oname(label):
    """An o-word label as written: o100, o<name>."""
    return f"o{label}" if label.isdigit() else f"o<{label}>"


def read_var_file(path):
    """{parameter: value} of a LinuxCNC parameter file (``linuxcnc.var``: ``5221 10.000000`` per line), the
    offsets and stored positions a controller keeps between runs."""
    name = os.fspath(path)
    lines = _read_lines(name, "the parameter file", "a readable LinuxCNC .var file")
    params = {}
    for k, raw in enumerate(lines, 1):
        parts = raw.split()
        if not parts:
            continue
        try:
            index, value = int(parts[0]), float(parts[1])
        except (ValueError, IndexError):
            raise GCodeError(name, k, 1, f"cannot read {raw.strip()!r}", "'<parameter number> <value>' lines") from None
        if not 0 < index < N_PARAMETERS or not math.isfinite(value):
            raise GCodeError(name, k, 1, f"parameter {index} = {value} is out of range",
                             f"a parameter 1 to {N_PARAMETERS - 1} and a finite value")
        params[index] = value
    return params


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
        if ch in " \t\r":
            i += 1
        elif ch == "(":
            close = text.find(")", i + 1)
            inner = text.find("(", i + 1)
            if close < 0:
                raise GCodeError(filename, lineno, i + 1, "comment opened with '(' is not closed on this line",
                                 "')' before the end of the line")
            if 0 <= inner < close:
                raise GCodeError(filename, lineno, inner + 1, f"nested comment: '(' inside a comment opened at "
                                 f"column {i + 1}", "')' to close the comment first")
            comments.append((i + 1, text[i + 1:close]))
            i = close + 1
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
        from .lexer import _error
        raise _error(filename, lineno, e.col, e.what, e.expected, text) from None
    line.simple = bool(line.words) and all(ch in _SIMPLE_LETTERS for ch, _, _ in line.words)
    return line


_SIMPLE_LETTERS = frozenset("xyzabcfgijkrs")
_AXIS_INDEX = {ch: a for a, ch in enumerate("xyzabc")}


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


class Source:
    """One program file: its lines, their reading (lazily), and its control structure."""

    def __init__(self, filename, lines, first, last):
        self.filename = filename
        self.lines = lines          # str per line
        self.first, self.last = first, last  # 0-based lines executed: [first, last)
        self.read = [None] * len(lines)
        self.subs = {}              # label -> 0-based line of 'sub'
        self.jump = {}              # 0-based line -> target line (see _structure)
        self.branch = {}            # if/elseif -> next elseif/else/endif
        self.loop_of = {}           # break/continue -> loop head
        self.loop_end = {}          # loop head -> its end line
        self._structure()

    def line(self, k):
        r = self.read[k]
        if r is None:
            r = self.read[k] = read_line(self.lines[k], k + 1, self.filename)
        return r

    def error(self, k, col, what, expected=None):
        return GCodeError(self.filename, k + 1, col, what, expected)

    def _structure(self):
        """Find every o-word's partner; an o-word without one is refused at its line."""
        stack = []  # (keyword, label, line, branches)
        for k in range(self.first, self.last):
            text = self.lines[k]
            if "o" not in text and "O" not in text:
                continue
            head = text.lstrip(" \t\r/").lower()
            if head.startswith("n"):
                head = re.sub(r"^n[\s\d.]*", "", head)
            if not head.startswith("o"):
                continue
            ln = self.line(k)
            kw, label = ln.okeyword, ln.olabel
            if kw is None:
                continue

            def top(*kinds):
                if stack and stack[-1][0] in kinds and stack[-1][1] == label:
                    return stack[-1]
                opened = f" ({oname(stack[-1][1])} {stack[-1][0]} on line {stack[-1][2] + 1} is still open)" if stack else ""
                raise self.error(k, ln.ocol, f"{oname(label)} {kw} without a matching {oname(label)} {kinds[0]}{opened}",
                                 f"{oname(label)} {kinds[0]} before {oname(label)} {kw}")
            if kw in ("sub", "if", "while", "do", "repeat"):
                if kw == "while" and stack and stack[-1][0] == "do" and stack[-1][1] == label:
                    _, _, head_k, _ = stack.pop()
                    self.loop_end[head_k] = k
                    self.jump[k] = head_k
                    continue
                if kw == "sub":
                    if stack:
                        raise self.error(k, ln.ocol, f"{oname(label)} sub inside {oname(stack[-1][1])} {stack[-1][0]} "
                                         f"(line {stack[-1][2] + 1})", "subroutines defined at the top level")
                    self.subs.setdefault(label, k)
                stack.append((kw, label, k, []))
            elif kw == "endsub":
                _, _, head_k, _ = top("sub")
                stack.pop()
                self.loop_end[head_k] = k
            elif kw in ("elseif", "else"):
                entry = top("if")
                if entry[3] and self.lines and self.line(entry[3][-1]).okeyword == "else":
                    raise self.error(k, ln.ocol, f"{oname(label)} {kw} after {oname(label)} else", f"{oname(label)} endif")
                entry[3].append(k)
            elif kw == "endif":
                _, _, head_k, branches = top("if")
                stack.pop()
                chain = [head_k, *branches, k]
                for a, b in zip(chain, chain[1:]):
                    self.branch[a] = b
                for b in branches:
                    self.jump[b] = k  # reached from a branch taken: go past endif
            elif kw in ("endwhile", "endrepeat"):
                opener = "while" if kw == "endwhile" else "repeat"
                _, _, head_k, _ = top(opener)
                stack.pop()
                self.loop_end[head_k] = k
                self.jump[k] = head_k
            elif kw in ("break", "continue"):
                loop = next((e for e in reversed(stack) if e[1] == label and e[0] in ("while", "do", "repeat")), None)
                if loop is None:
                    raise self.error(k, ln.ocol, f"{oname(label)} {kw} outside a loop {oname(label)}",
                                     f"{oname(label)} {kw} inside {oname(label)} while, do or repeat")
                self.loop_of[k] = loop[2]
            elif kw == "return":
                if not any(e[0] == "sub" for e in stack):
                    raise self.error(k, ln.ocol, f"{oname(label)} return outside a subroutine",
                                     "return between o... sub and o... endsub")
        if stack:
            kw, label, k, _ = stack[-1]
            closer = {"sub": "endsub", "if": "endif", "while": "endwhile", "do": "while", "repeat": "endrepeat"}[kw]
            raise self.error(k, self.line(k).ocol, f"{oname(label)} {kw} is never closed",
                             f"{oname(label)} {closer} before the end of the program")


def split_lines(data: bytes, filename):
    """Decoded lines of ``data`` (UTF-8; a byte-order mark dropped), and the [first, last) lines a
    program opening with '%' runs (up to its closing '%')."""
    from .lexer import MAX_LINE_BYTES
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    raw = data.split(b"\n")
    if raw and raw[-1] == b"":
        raw.pop()
    lines = []
    for k, b in enumerate(raw):
        if len(b) > MAX_LINE_BYTES:
            raise GCodeError(filename, k + 1, MAX_LINE_BYTES + 1, f"line is {len(b)} bytes long",
                             f"at most {MAX_LINE_BYTES} bytes a line")
        try:
            lines.append(b.decode("utf-8"))
        except UnicodeDecodeError as exc:
            col = len(b[:exc.start].decode("utf-8", "replace")) + 1
            raise GCodeError(filename, k + 1, col, f"byte 0x{b[exc.start]:02x} is not UTF-8",
                             "UTF-8 (or ASCII) text") from None
    first, last = 0, len(lines)
    opening = next((k for k, s in enumerate(lines) if s.strip()), None)
    if opening is not None and lines[opening].strip().startswith("%"):
        close = next((k for k in range(opening + 1, len(lines)) if lines[k].strip().startswith("%")), None)
        if close is None:
            raise GCodeError(filename, len(lines), 1, f"the program opens with '%' on line {opening + 1} but has no "
                             "closing '%' (the file may be truncated)", "a '%' line at the end of the program")
        first, last = opening + 1, close
    return lines, first, last


class _Frame:
    __slots__ = ("source", "return_to", "saved", "named", "repeat", "label", "restore", "state")

    def __init__(self, source, return_to, saved, label, state=None):
        self.source, self.return_to, self.saved, self.label = source, return_to, saved, label
        self.restore = False  # M73 ran in this call: the caller's state comes back at the return
        self.state = state
        self.named = {}
        self.repeat = {}


class Executor:
    """Runs a program (see the module docstring); :meth:`run` fills the block columns."""

    def __init__(self, source, *, tool_table=None, subroutine_path=(), max_executed_lines=MAX_EXECUTED_LINES,
                 block_delete=False, work_offsets=None, parameters=None):
        self.main = source
        self.sources = [source]
        self.tool_table = tool_table
        self.subroutine_path = [os.fspath(p) for p in subroutine_path]
        self.max_lines = int(max_executed_lines)
        self.block_delete = block_delete
        self.params = [0.0] * N_PARAMETERS
        self.params[5220] = 1.0
        for index, value in (parameters or {}).items():  # (a var file: offsets, stored positions, system)
            self.params[int(index)] = float(value)
        if not 1 <= self.params[5220] <= 9 or self.params[5220] != int(self.params[5220]):
            self.params[5220] = 1.0
        for system, row in (work_offsets or {}).items():
            for a, v in enumerate(row):
                self.params[5221 + 20 * (system - 1) + a] = float(v)
        self.globals = {}
        self.frames = [_Frame(source, None, None, None)]
        # modal state (program units)
        self.metric = True
        self.incremental = False
        self.arc_absolute = False
        self.motion = 800        # ten times the G number; 800 = none
        self.diameter_mode = False  # G7: X words are diameters
        self.plane = 170
        self.retract_r = False    # G99
        self.cycle_clear = None   # Z the cycle retracts to under G98 (the Z before the first cycle)
        self.sticky = {}          # canned-cycle words that carry: r q p l
        self.feed = 0.0
        self.rpm = 0.0
        self.feed_mode = 940
        self.spindle_code = 5
        self.saved_state = None   # M70 / M73
        self.spindle_on = False
        self.selected_tool = 0
        self.current_tool = 0
        self.tool_length = 0.0
        self.g5x_offset = [0.0] * 6
        self.g92_offset = [0.0] * 6
        self.off = [0.0] * 6      # g5x + g92, program units (kept by _refresh_offsets)
        self.off_version = 0
        self.end = [0.0] * 6     # program + work offsets (the frame of Program.end)
        self.emitted = [0.0] * 6  # the end point ``interpret`` carries (the last axis words written)
        self.line_no = 0
        # output columns
        self.w_letter = array("B")
        self.w_value = array("d")
        self.w_col = array("i")
        self.b_count = array("i")
        self.b_line = array("i")
        self.b_file = array("h")
        self.b_delete = array("b")
        self.offset_events = []   # (block, offsets tuple in mm) when they change
        self.tool_events = []     # (block, tool length in mm)
        self._offset_in_blocks = (0.0,) * 6
        self._offset_version_seen = 0
        self._tool_in_blocks = 0.0
        self.program_names = []
        self.comp = CutterComp(self)  # G40-G42: holds moves back one move while it offsets them
        self.spline_ij = (0.0, 0.0)   # G5's I J when left out: the last G5's -P -Q
        self.spline_blocks = []       # (first block, end block, order) of each G5 / G5.1 move
        self._apply_offsets()  # G54 and the start offsets are in effect from the first block

    # --- parameters -----------------------------------------------------------------------------------
    def numbered(self, k, col):
        if not 0 < k < N_PARAMETERS:
            raise ExprError(col, f"parameter #{k} does not exist", f"a parameter #1 to #{N_PARAMETERS - 1}")
        if 5400 <= k <= 5428:
            return self._predefined_number(k)
        return self.params[k]

    def _predefined_number(self, k):
        if 5420 <= k <= 5425:
            return self.end[k - 5420] - self._offset(k - 5420)
        if 5426 <= k <= 5428:
            return 0.0
        if k == 5400:
            return float(self.current_tool)
        if k == 5403:
            return self.tool_length
        if k == 5410:
            row = self.tool_table.tools.get(self.current_tool, {}) if self.tool_table else {}
            return row.get("d", 0.0) / self._mm()
        return 0.0 if k <= 5409 else self.params[k]

    def named(self, name, col):
        if name.startswith("_"):
            if name in self.globals:
                return self.globals[name]
            value = self._predefined_name(name)
            if value is None:
                raise ExprError(col, f"named parameter #<{name}> is not defined", "a parameter set before it is read")
            return value
        named = self.frames[-1].named
        if name not in named:
            raise ExprError(col, f"named parameter #<{name}> is not defined", "a parameter set before it is read")
        return named[name]

    def exists(self, name):
        if name.startswith("_"):
            return name in self.globals or self._predefined_name(name) is not None
        return name in self.frames[-1].named

    def _predefined_name(self, name):
        if len(name) == 2 and name[1] in _AXES:
            a = _AXES.index(name[1])
            return self.end[a] - self._offset(a)
        table = {
            "_metric": lambda: float(self.metric), "_imperial": lambda: float(not self.metric),
            "_absolute": lambda: float(not self.incremental), "_incremental": lambda: float(self.incremental),
            "_feed": lambda: self.feed, "_rpm": lambda: self.rpm,
            "_current_tool": lambda: float(self.current_tool), "_selected_tool": lambda: float(self.selected_tool),
            "_coord_system": lambda: float({1: 540, 2: 550, 3: 560, 4: 570, 5: 580, 6: 590, 7: 591, 8: 592,
                                            9: 593}[int(self.params[5220])]),
            "_motion_mode": lambda: float(self.motion), "_plane": lambda: float(self.plane),
            "_call_level": lambda: float(len(self.frames) - 1), "_line": lambda: float(self.line_no),
            "_value": lambda: 0.0, "_value_returned": lambda: 0.0,
            "_spindle_on": lambda: float(self.spindle_on),
            "_metric_machine": lambda: 1.0,
            "_retract_r_plane": lambda: float(self.retract_r), "_retract_old_z": lambda: float(not self.retract_r),
        }
        f = table.get(name)
        return f() if f is not None else None

    def _offset(self, a):
        return self.off[a]

    def _refresh_offsets(self):
        self.off = [g + h for g, h in zip(self.g5x_offset, self.g92_offset)]
        self.off_version += 1

    def _mm(self):
        return 1.0 if self.metric else MM_PER_INCH

    # --- running --------------------------------------------------------------------------------------
    def run(self):
        executed = 0
        src = self.main
        k = src.first
        frames = self.frames
        while True:
            if k >= src.last:
                if len(frames) > 1:
                    raise src.error(k - 1, 1, f"the subroutine {oname(frames[-1].label)} runs past the end of its file",
                                    f"{oname(frames[-1].label)} endsub")
                return
            executed += 1
            if executed > self.max_lines:
                raise src.error(k, 1, f"the program executed more than {self.max_lines} lines (an endless loop?)",
                                "a program that ends (raise the bound with max_executed_lines where it is meant)")
            ln = src.read[k]
            if ln is None:
                text = src.lines[k]
                if not text or text.isspace():
                    k += 1
                    continue
                if text.lstrip().startswith("%"):
                    opening = next(j for j, s in enumerate(src.lines) if s.strip())
                    raise src.error(k, text.index("%") + 1, f"text before the first '%' line (line {opening + 1} "
                                    "is not '%'), or a '%' in the middle of the program",
                                    "a program that opens with '%' on its first line and ends at the next, or none")
                ln = src.line(k)
            self.line_no = k + 1
            try:
                if ln.okeyword is not None:
                    k = self._oword(src, k, ln)
                    src = self.frames[-1].source
                    continue
                if ln.name is not None:
                    self.program_names.append(ln.name)
                    k += 1
                    continue
                if ln.delete and self.block_delete:
                    k += 1
                    continue
                ended = self._block(src, k, ln)
            except ExprError as e:
                raise src.error(k, e.col, e.what, e.expected) from None
            if ended:
                return
            k += 1

    def _eval(self, v):
        return v if isinstance(v, float) else v(self)

    def _oword(self, src, k, ln):
        kw, label = ln.okeyword, ln.olabel
        frame = self.frames[-1]
        if kw == "sub":
            return src.loop_end[k] + 1
        if kw in ("endsub", "return"):
            if len(self.frames) == 1:
                raise src.error(k, ln.ocol, f"{oname(label)} {kw} outside a call", f"{oname(label)} call")
            value = self._eval(ln.ovalues[0]) if ln.ovalues else None
            done = self.frames.pop()
            self.params[1:31] = done.saved
            if done.restore and done.state is not None:
                self._restore(src, k, ln, done.state, ln.ocol)
            if value is not None:
                self.globals["_value"] = value
                self.globals["_value_returned"] = 1.0
            else:
                self.globals["_value"] = 0.0
                self.globals["_value_returned"] = 0.0
            _, k_back = done.return_to  # (the caller's file is the frame's now on top)
            return k_back + 1
        if kw == "call":
            args = [self._eval(v) for v in ln.ovalues]
            if len(args) > 30:
                raise src.error(k, ln.ocol, f"{oname(label)} call with {len(args)} arguments", "at most 30 arguments")
            target, at = self._find_sub(src, k, ln)
            if len(self.frames) > MAX_CALL_DEPTH:
                raise src.error(k, ln.ocol, f"{oname(label)} call nests more than {MAX_CALL_DEPTH} calls deep "
                                "(recursion without end?)", f"at most {MAX_CALL_DEPTH} nested calls")
            saved = self.params[1:31]
            new = _Frame(target, (src, k), saved, label, self._modal_state())
            self.params[1:31] = [0.0] * 30
            for j, v in enumerate(args):
                self.params[1 + j] = v
            self.frames.append(new)
            return at + 1
        if kw == "if":
            if self._eval(ln.ovalues[0]) != 0.0:
                return k + 1
            return self._next_branch(src, src.branch[k])
        if kw in ("elseif", "else"):
            return src.jump[k] + 1  # the branch before was taken
        if kw == "endif":
            return k + 1
        if kw == "while":
            if k in src.jump:  # the end of a do ... while
                if self._eval(ln.ovalues[0]) != 0.0:
                    return src.jump[k] + 1
                return k + 1
            if self._eval(ln.ovalues[0]) != 0.0:
                return k + 1
            return src.loop_end[k] + 1
        if kw == "endwhile":
            return src.jump[k]
        if kw == "do":
            return k + 1
        if kw == "repeat":
            count = self._eval(ln.ovalues[0])
            n = int(math.floor(count + 0.5)) if count > 0 else 0
            if n <= 0:
                return src.loop_end[k] + 1
            frame.repeat[k] = n
            return k + 1
        if kw == "endrepeat":
            head = src.jump[k]
            left = frame.repeat.get(head, 1) - 1
            if left > 0:
                frame.repeat[head] = left
                return head + 1
            frame.repeat.pop(head, None)
            return k + 1
        if kw == "break":
            head = src.loop_of[k]
            frame.repeat.pop(head, None)
            return src.loop_end[head] + 1
        if kw == "continue":
            head = src.loop_of[k]
            head_kw = src.line(head).okeyword
            if head_kw == "while":
                return head
            return src.loop_end[head]  # the closing while of a do, or endrepeat
        raise src.error(k, ln.ocol, f"unknown o-word {kw}")  # pragma: no cover

    def _next_branch(self, src, k):
        while True:
            ln = src.line(k)
            if ln.okeyword == "elseif":
                if self._eval(ln.ovalues[0]) != 0.0:
                    return k + 1
                k = src.branch[k]
                continue
            return k + 1  # else or endif

    def _find_sub(self, src, k, ln):
        label = ln.olabel
        for s in (src, *self.sources):
            if label in s.subs:
                return s, s.subs[label]
        for d in self.subroutine_path:
            path = os.path.join(d, label + ".ngc")
            if os.path.isfile(path):
                with open(path, "rb") as f:
                    data = f.read()
                lines, first, last = split_lines(data, path)
                s = Source(path, lines, first, last)
                if label not in s.subs:
                    raise GCodeError(path, 1, 1, f"{path} does not define o<{label}> sub",
                                     f"o<{label}> sub ... o<{label}> endsub in {label}.ngc")
                self.sources.append(s)
                return s, s.subs[label]
        where = (" or as " + label + ".ngc on the subroutine path " + os.pathsep.join(self.subroutine_path)
                 if self.subroutine_path else " (no subroutine path is set: --subroutine-path or the machine YAML's "
                 "gcode.subroutine_path)")
        raise src.error(k, ln.ocol, f"call of {oname(label)}, which is not defined in the program{where}",
                        f"{oname(label)} sub ... {oname(label)} endsub before the call, or {label}.ngc on the subroutine path")

    # --- blocks --------------------------------------------------------------------------------------
    def _block(self, src, k, ln):
        """Execute one block; True when it ends the program (M2, M30)."""
        for kind, text in ln.messages:
            self._message(src, k, kind, text)
        words = [(ch, v if v.__class__ is float else v(self), col) for ch, v, col in ln.words]
        assigned = [(key if isinstance(key, str) else _index(self, key, col), self._eval(v), col)
                    for key, v, col in ln.assign] if ln.assign else ()
        ended = False
        if words:
            if not (ln.simple and self._fast_move(src, k, ln, words)):
                ended = self._semantics(src, k, ln, words)
        for key, value, col in assigned:
            if isinstance(key, str):
                (self.globals if key.startswith("_") else self.frames[-1].named)[key] = value
            else:
                if not 0 < key < N_PARAMETERS:
                    raise ExprError(col, f"parameter #{key} does not exist", f"a parameter #1 to #{N_PARAMETERS - 1}")
                self.params[key] = value
        return ended

    def _fast_move(self, src, k, ln, words):
        """A block of G0-G3, axis, F, S and arc words in the simple modes (no cycle, G7, G90.1): emitted
        without the general path; False (nothing done) when the block is not one."""
        if self.diameter_mode or self.arc_absolute or self.motion in CYCLES or self.motion in SPLINES \
                or self.comp.side or self.comp.arc_not_allowed:
            return False
        motion = None
        for ch, v, col in words:
            if ch == "g":
                code = int(round(v * 10))
                if code not in (0, 10, 20, 30):
                    return False
                motion = code
        if motion is None and self.motion == 800:
            return False
        if motion is not None and motion != self.motion:
            self.sticky = {}
            self.motion = motion
            self.cycle_clear = None
        end, off, inc = self.end, self.off, self.incremental
        out = []
        axis = []
        for ch, v, col in words:
            a = _AXIS_INDEX.get(ch)
            if a is not None:
                e = end[a] + v if inc else v + off[a]
                end[a] = e
                axis.append((ch, e, col))
            else:
                if ch == "f":
                    self.feed = v
                elif ch == "s":
                    self.rpm = v
                out.append((ch, v, col))
        if axis:
            emitted = self.emitted
            named = {x[0] for x in axis}
            for a, ch in enumerate(_AXES):
                if end[a] != emitted[a] and ch not in named:
                    axis.append((ch, end[a], axis[0][2]))
            if motion is None:
                out.insert(0, ("g", self.motion / 10, axis[0][2]))
        if out or axis:
            self._emit(src, k, ln, out + axis)
        return True

    def _message(self, src, k, kind, text):
        if kind in ("debug", "print"):
            text = re.sub(r"#<([^>]*)>|#(\d+)", lambda m: self._format_param(m), text)
        log.info("%s:%d: %s,%s", src.filename, k + 1, kind.upper(), text)

    def _format_param(self, m):
        try:
            if m.group(1) is not None:
                name = re.sub(r"\s", "", m.group(1)).lower()
                return f"{self.named(name, 0):.6f}"
            return f"{self.numbered(int(m.group(2)), 0):.6f}"
        except ExprError:
            return "######"

    def _emit(self, src, k, ln, words):
        """Write one block of (letter, value, column) words, or hold it after the moves cutter
        compensation holds back."""
        if self.comp.queue:
            self.comp.hold(src, k, ln, words)
        else:
            self._write(src, k, ln, words)

    def _write(self, src, k, ln, words):
        """Write one block of (letter, value, column) words."""
        for ch, v, col in words:
            if ch in _AXES:
                self.emitted[_AXES.index(ch)] = v
            self.w_letter.append(ord(ch) - 97)
            self.w_value.append(v)
            self.w_col.append(col)
        self._close_block(src, k, ln, len(words))

    def _close_block(self, src, k, ln, count):
        b = len(self.b_count)
        if self.off_version != self._offset_version_seen:
            self._offset_version_seen = self.off_version
            offsets = tuple(self.off[a] * (self._mm() if a < 3 else 1.0) for a in range(6))
            if offsets != self._offset_in_blocks:
                self.offset_events.append((b, offsets))
                self._offset_in_blocks = offsets
        tool = self.tool_length * self._mm()
        if tool != self._tool_in_blocks:
            self.tool_events.append((b, tool))
            self._tool_in_blocks = tool
        self.b_count.append(count)
        self.b_line.append(k + 1)
        self.b_file.append(self._file_index(src))
        self.b_delete.append(1 if ln.delete else 0)

    def _file_index(self, src):
        for j, s in enumerate(self.sources):
            if s is src:
                return j
        return 0  # pragma: no cover

    def _semantics(self, src, k, ln, words):
        g = []
        m = []
        w = {}
        for ch, v, col in words:
            if ch == "g":
                code = int(round(v * 10))
                g.append((code, col))
            elif ch == "m":
                m.append((v, col))
            w.setdefault(ch, (v, col))
        codes = {c for c, _ in g}

        def fail(letters, what, expected=None):
            col = next((c for ch, _, c in words if ch in letters), words[0][2])
            return ExprError(col, what, expected)

        if self.comp.side:
            self._refuse_under_comp(codes, {int(v) for v, _ in m if v == int(v)}, fail)

        for code, col in g:  # (refused at once: a loop waiting on a probe result would run on)
            why = REFUSED_HERE.get(code) or C.G_REFUSED.get(code)
            if why:
                raise ExprError(col, f"{C.g_name(code)} is not supported: {why}", "a program without it")
        for v, col in m:
            why = C.M_REFUSED.get(int(v)) if v == int(v) else None
            if why:
                raise ExprError(col, f"M{int(v)} is not supported: {why}", "a program without it")
        # the order of execution of LinuxCNC's manual
        if "f" in w:
            self.feed = w["f"][0]
        if "s" in w:
            self.rpm = w["s"][0]
        if "t" in w:
            t = w["t"][0]
            if t == int(t) and t >= 0 and self.tool_table is not None and int(t) not in self.tool_table.tools \
                    and int(t) != 0:
                raise fail("t", f"tool T{int(t)} is not in the tool table {self.tool_table.filename}",
                           "a tool of the table")
            self.selected_tool = int(t) if t == int(t) else self.selected_tool
        m_codes = [int(v) for v, _ in m if v == int(v)]
        if 6 in m_codes:
            self.current_tool = self.selected_tool
        if 61 in m_codes:
            q = w.get("q")
            if q is None:
                raise fail("m", "M61 without a Q word", "M61 Q<tool>")
            self.current_tool = int(q[0])
        if 3 in m_codes or 4 in m_codes:
            self.spindle_on = True
        if 5 in m_codes:
            self.spindle_on = False
        for c in (3, 4, 5):
            if c in m_codes:
                self.spindle_code = c
        if 930 in codes or 940 in codes:
            self.feed_mode = 930 if 930 in codes else 940
            if "f" not in w:
                self.feed = 0.0
        if 70 in m_codes or 73 in m_codes:
            self.saved_state = self._modal_state()
            if 73 in m_codes:
                self.frames[-1].restore = True
        if 71 in m_codes:
            if self.saved_state is None:
                raise fail("m", "M71 without a state saved by M70", "M70 before M71")
            self.saved_state = None
        restore = None
        if 72 in m_codes:
            if self.saved_state is None:
                raise fail("m", "M72 without a state saved by M70 or M73", "M70 before M72")
            restore = self.saved_state
        if 170 in codes or 180 in codes or 190 in codes:
            self.plane = next(c for c in codes if c in (170, 180, 190))
        if 200 in codes and self.metric:
            self._switch_units(False)
        elif 210 in codes and not self.metric:
            self._switch_units(True)
        self._cutter_comp(codes, w, fail)
        # tool length
        tl_codes = codes & {430, 431, 432, 490}
        if len(tl_codes) > 1:
            raise fail("g", "two tool length codes in one block", "one of G43 G43.1 G43.2 G49")
        if 430 in codes:
            h = w.get("h")
            tool = int(h[0]) if h is not None else self.current_tool
            self._set_tool_length(self._tool_z(tool, fail))
        elif 431 in codes:
            z = w.get("z")
            if z is None:
                raise fail("g", "G43.1 without a Z word", "G43.1 Z<tool length>")
            self._set_tool_length(z[0])
        elif 432 in codes:
            h = w.get("h")
            if h is None:
                raise fail("g", "G43.2 without an H word", "G43.2 H<tool>")
            self._set_tool_length(self.tool_length + self._tool_z(int(h[0]), fail))
        elif 490 in codes:
            self._set_tool_length(0.0)
        # coordinate system
        for code, col in g:
            if code in (540, 550, 560, 570, 580, 590, 591, 592, 593):
                system = (540, 550, 560, 570, 580, 590, 591, 592, 593).index(code) + 1
                self.params[5220] = float(system)
                self._apply_offsets()
        if 70 in codes or 80 in codes:
            self.diameter_mode = 70 in codes
        if 900 in codes:
            self.incremental = False
        if 910 in codes:
            self.incremental = True
        if 901 in codes:
            self.arc_absolute = True
        if 911 in codes:
            self.arc_absolute = False
        if 980 in codes:
            self.retract_r = False
        if 990 in codes:
            self.retract_r = True
        consumed_axes = False
        moves = []  # extra blocks this block makes (G28/G30 and cycles)
        for code, col in g:
            if code == 100:
                self._g10(w, fail)
                consumed_axes = True
            elif code in (920, 921, 922, 923):
                self._g92(code, w)
                consumed_axes = code == 920
            elif code in (280, 300):
                moves += self._home(code, w)
                consumed_axes = True
            elif code in (281, 301):
                base = 5161 if code == 281 else 5181
                for a in range(6):
                    self.params[base + a] = self.end[a] + (self.tool_length if a == 2 else 0.0)
        motion_codes = [c for c, _ in g if c in (0, 10, 20, 30, 800) or c in CYCLES or c in SPLINES]
        if motion_codes:
            if motion_codes[-1] != self.motion:
                self.sticky = {}  # a new cycle needs its R and Z again (as rs274)
            self.motion = motion_codes[-1]
            if self.motion not in CYCLES:
                self.cycle_clear = None
        polar = "@" in w or "^" in w
        if polar:
            if "x" in w or "y" in w:
                raise fail("@^", "polar words @ ^ and X / Y in one block", "either @ and ^ or X and Y")
            if self.plane != 170:
                raise fail("@^", "polar words @ ^ outside the XY plane", "G17 with @ and ^")
            if self.motion not in CYCLES:
                px, py = self._polar(w)
                w["x"], w["y"] = (px, w.get("@", w.get("^"))[1]), (py, w.get("@", w.get("^"))[1])
        has_axes = any(ch in w for ch in _AXES)
        out = []
        consume_pr = self.motion in CYCLES or 100 in codes
        for ch, v, col in words:
            if ch in "xyzabc@^" or ch in "hlqd":
                continue
            if ch == "g":
                code = int(round(v * 10))
                if code in EXECUTED_G or code in CYCLES:
                    if code == 490:
                        out.append((ch, v, col))
                    continue
                if code in (900, 910):
                    continue
                out.append((ch, v, col))
            elif ch == "m" and v in (61.0, 70.0, 71.0, 72.0, 73.0):
                continue
            elif ch in "rp" and consume_pr:
                continue
            elif ch in "ijk" and self.arc_absolute:
                a = "ijk".index(ch)
                out.append((ch, v + self._offset(a), col))
            else:
                out.append((ch, v, col))
        if "h" in w and (434 in codes or 435 in codes):
            out.append(("h", w["h"][0], w["h"][1]))
        if "q" in w and 640 in codes:
            out.append(("q", w["q"][0], w["q"][1]))
        if "l" in w and self.motion not in CYCLES and 100 not in codes:
            raise fail("l", "L word with no G10 or canned cycle to use it", "L only with G10 or G73, G81-G89")
        if "h" in w and not codes & {430, 432, 434, 435}:
            raise fail("h", "H word with no G43, G43.2, G43.4 or G43.5 to use it", "the word only in a block that uses it")
        if "q" in w and self.motion not in CYCLES and self.motion != 50 and 640 not in codes and 61 not in m_codes:
            raise fail("q", "Q word with no G64, G73, G83 or M61 to use it", "the word only in a block that uses it")
        if (has_axes or polar) and not consumed_axes and self.motion in CYCLES:
            if out:
                self._emit(src, k, ln, out)
            self._cycle(src, k, ln, w, fail)
        elif (has_axes or self._comp_full_circle(w)) and not consumed_axes:
            if 40 in codes:  # the dwell comes before the motion (LinuxCNC's order of execution)
                dwell = [(ch, v, col) for ch, v, col in out if (ch == "g" and v == 4.0) or ch == "p"]
                self._emit(src, k, ln, dwell)
                out = [x for x in out if x not in dwell]
            g53 = 530 in codes
            if g53 and self.motion not in (0, 10):
                raise fail("g", "G53 with a motion other than G0 or G1", "G0 or G1 with G53")
            if g53 and self.incremental:
                raise fail("g", "G53 in incremental distance mode (G91)", "G90 with G53")
            if g53 and self.comp.side:
                raise fail("g", "G53 with cutter radius compensation on", "G40 before G53 (as LinuxCNC)")
            if self.motion in (20, 30) and self.comp.arc_not_allowed:
                raise fail("g", f"G{self.motion // 10} arc as the move just after G40",
                           "a straight move after G40 (as LinuxCNC)")
            if self.motion in (0, 10):
                self.comp.arc_not_allowed = False
            before = list(self.end)
            axis_words = []
            for a, ch in enumerate(_AXES):
                if ch in w:
                    v, col = w[ch]
                    if a == 0 and self.diameter_mode:
                        v /= 2.0
                    if polar and a < 2:
                        e = v + self._offset(a)  # (the polar words give the program X Y)
                    elif g53:
                        e = v - (self.tool_length if a == 2 else 0.0)
                    elif self.incremental:
                        e = self.end[a] + v
                    else:
                        e = v + self._offset(a)
                    self.end[a] = e
                    axis_words.append((ch, e, col))
            wcol = axis_words[0][2] if axis_words else words[0][2]
            for a, ch in enumerate(_AXES):  # a G43 / G49 since the last move moved the frame: say where we are
                if ch not in w and self.end[a] != self.emitted[a]:
                    axis_words.append((ch, self.end[a], wcol))
            explicit = [(ch, v, col) for ch, v, col in out if ch == "g" and int(round(v * 10)) in (0, 10, 20, 30, 800)]
            if self.motion in SPLINES:
                self._spline(src, k, ln, w, [x for x in out if x[0] not in "ijpq"], before, wcol, fail)
            elif self.comp.active and self.motion in (0, 10, 20, 30):
                arc_letters = "ijkrp" if self.motion in (20, 30) and 640 not in codes else ""
                arc_words = {ch: v for ch, v, _ in out if ch in arc_letters}
                rest = [x for x in out if x[0] not in arc_letters and x not in explicit]
                self.comp.move(src, k, ln, rest, self.motion, before, self.end, arc_words, wcol)
            else:
                if not explicit and self.motion != 800:
                    gcol = axis_words[0][2]
                    out.insert(0, ("g", self.motion / 10, gcol))
                self._emit(src, k, ln, out + axis_words)
        else:
            if self.motion in CYCLES and any(c in CYCLES for c, _ in g):
                if out:
                    self._emit(src, k, ln, out)
                self._cycle(src, k, ln, w, fail)
            elif out:
                self._emit(src, k, ln, out)
        for block in moves:
            self._emit(src, k, ln, block)
        if restore is not None:
            self._restore(src, k, ln, restore, words[0][2])
        if 2 in m_codes or 30 in m_codes:
            self.comp.finish()
            return True
        return False

    def _spline(self, src, k, ln, w, other_words, start, col, fail):
        """G5 / G5.1 from ``start`` to ``self.end``: the biarcs LinuxCNC's canon moves along (``splines``)."""
        name = "G5" if self.motion == 50 else "G5.1"
        if self.plane != 170:
            raise fail("g", f"{name} outside the XY plane", f"G17 with {name} (as LinuxCNC)")
        if self.comp.side:
            raise fail("g", f"{name} with cutter radius compensation on", f"G40 before {name} (as LinuxCNC)")
        if self.feed_mode == 930:
            raise fail("g", f"{name} under G93 inverse time is not supported", f"G94 with {name}")
        if self.feed == 0.0:
            raise fail("gf", f"{name} with a zero feed rate", "an F word > 0 before the spline")
        if any(ch in w for ch in "zabc"):
            raise fail("zabc", f"{name} with Z, A, B or C words: splines move in X and Y only", f"{name} X Y ...")
        x0, y0, x1, y1 = start[0], start[1], self.end[0], self.end[1]
        if self.motion == 51:
            if "i" not in w or "j" not in w:
                raise fail("g", "G5.1 without both I and J", "G5.1 X Y I J")
            points = [(x0, y0), (x0 + w["i"][0], y0 + w["j"][0]), (x1, y1)]
        else:
            if ("i" in w) != ("j" in w):
                raise fail("ij", "G5 with only one of I and J", "both I and J, or neither (the last G5's -P -Q)")
            i, j = (w["i"][0], w["j"][0]) if "i" in w else self.spline_ij
            if "p" not in w or "q" not in w:
                raise fail("g", "G5 without both P and Q", "G5 X Y [I J] P Q")
            p, q = w["p"][0], w["q"][0]
            points = [(x0, y0), (x0 + i, y0 + j), (x1 + p, y1 + q), (x1, y1)]
            self.spline_ij = (-p, -q)
        try:
            pieces = spline_pieces(points, SPLINES[self.motion])
        except BiarcFailure as exc:
            raise fail("g", f"{name}: LinuxCNC's biarc fit of this spline fails on one of its steps ({exc}), "
                       "where it leaves the step out and goes on with arcs that do not meet: not reproduced",
                       "a spline LinuxCNC moves along continuously") from None
        first = len(self.b_count)
        words = other_words
        for piece in pieces:
            end = piece[1]
            if piece[0] == "arc":
                c1, c2 = piece[2]
                if not self.arc_absolute:
                    c1, c2 = c1 - self.emitted[0], c2 - self.emitted[1]
                move = [("g", 3.0 if piece[3] > 0 else 2.0, col), ("i", c1, col), ("j", c2, col)]
            else:
                move = [("g", 1.0, col)]
            axes = [("x", end[0], col), ("y", end[1], col)] + [(ch, self.end[a], col) for a, ch in
                                                                 enumerate(_AXES) if a >= 2]
            self._emit(src, k, ln, words + move + axes)
            words = []
        self.end[0], self.end[1] = x1, y1
        self.spline_blocks.append((first, len(self.b_count), SPLINES[self.motion]))

    def _comp_full_circle(self, w):
        """A G2 / G3 block without axis words (a full circle) while compensation offsets moves."""
        return self.comp.active and self.motion in (20, 30) and any(ch in w for ch in "ijk")

    def _cutter_comp(self, codes, w, fail):
        """G40 / G41 / G42 / G41.1 / G42.1 of this block (``cutter_comp``), and the D word's use."""
        comp = codes & {400, 410, 411, 420, 421}
        if len(comp) > 1:
            raise fail("g", "two cutter compensation codes in one block", "one of G40 G41 G42 G41.1 G42.1")
        if not comp:
            if "d" in w:
                raise fail("d", "D word with no G41, G42, G41.1 or G42.1 to use it", "D only with G41 / G42")
            return
        code = comp.pop()
        col = fail("g", "").col
        if code == 400:
            self.comp.off(col)
            return
        name = C.g_name(code)
        if "l" in w:
            raise fail("l", f"{name} L (a lathe tool orientation) is not supported", f"{name} without L")
        d = w.get("d")
        if code in (411, 421):
            if d is None:
                raise fail("g", f"{name} with no D word", f"{name} D<tool diameter>")
            radius = d[0] / 2.0
        else:
            tool = self.current_tool
            if d is not None:
                tool = int(d[0] + 0.5)
                if abs(tool - d[0]) >= 0.0001 or d[0] < 0:
                    raise fail("d", f"{name} D{d[0]:g}: D must be a tool number (a whole number >= 0)",
                               f"{name} D<tool number>")
            row = {}
            if tool:
                if self.tool_table is None or tool not in self.tool_table.tools:
                    where = f"the tool table {self.tool_table.filename}" if self.tool_table else \
                        "the tool table (none given: --tool-table or the machine YAML's gcode.tool_table)"
                    raise fail("d" if d is not None else "g", f"tool {tool} for {name} is not in {where}",
                               "a tool of the table")
                row = self.tool_table.tools[tool]
            if row.get("q", 0) not in (0, 9):
                raise fail("g", f"{name} with a lathe tool (orientation Q{row['q']:g}) is not supported",
                           "a mill tool (orientation 0 or 9) for cutter compensation")
            radius = row.get("d", 0.0) / self._mm() / 2.0
        self.comp.on(LEFT if code in (410, 411) else RIGHT, radius, self.plane, col)

    def _refuse_under_comp(self, codes, m_codes, fail):
        """What LinuxCNC refuses, or does in a way cncmotion does not reproduce, while G41 / G42 is on."""
        if 400 in codes:
            return
        refused = [(codes & {170, 180, 190, 200, 210}, "a plane or units change"),
                   (codes & {100, 920, 921, 922, 923, 540, 550, 560, 570, 580, 590, 591, 592, 593},
                    "a change of offsets or coordinate system"),
                   (codes & {430, 431, 432, 490}, "a tool length change"), (codes & {280, 300}, "G28 / G30"),
                   (codes & CYCLES, "a canned cycle"), (codes & {930, 70}, "G93 inverse time or G7 diameter mode"),
                   (m_codes & {6, 61, 72}, "a tool change or a restored modal state")]
        for hit, what in refused:
            if hit:
                letters = "m" if what.startswith("a tool change") else "g"
                raise fail(letters, f"{what} while cutter radius compensation is on",
                           "G40 first (LinuxCNC refuses most of these under G41 / G42; cncmotion all of them)")

    def _modal_state(self):
        return dict(metric=self.metric, incremental=self.incremental, arc_absolute=self.arc_absolute,
                    plane=self.plane, feed_mode=self.feed_mode, feed=self.feed, rpm=self.rpm,
                    spindle_code=self.spindle_code, system=int(self.params[5220]), retract_r=self.retract_r)

    def _restore(self, src, k, ln, state, col):
        """M72 (or the return from a sub that ran M73): the modal state saved, written as the words that set it."""
        if state["metric"] != self.metric:
            self._switch_units(state["metric"])
        self.incremental, self.arc_absolute = state["incremental"], state["arc_absolute"]
        self.plane, self.feed_mode, self.feed, self.rpm = state["plane"], state["feed_mode"], state["feed"], state["rpm"]
        self.spindle_code, self.retract_r = state["spindle_code"], state["retract_r"]
        self.spindle_on = self.spindle_code != 5
        self.params[5220] = float(state["system"])
        self._apply_offsets()
        words = [("g", 21.0 if self.metric else 20.0, col), ("g", self.plane / 10, col),
                 ("g", 90.1 if self.arc_absolute else 91.1, col), ("g", self.feed_mode / 10, col)]
        if self.feed_mode == 940 and self.feed > 0:
            words.append(("f", self.feed, col))
        if self.rpm:
            words.append(("s", self.rpm, col))
        words.append(("m", float(self.spindle_code), col))
        self._emit(src, k, ln, words)

    def _polar(self, w):
        """Program X Y of polar words: @ radius and ^ angle (deg) about the origin, each defaulting to the
        current point's; under G91 they add to the current point's radius and angle (as rs274)."""
        x, y = self.end[0] - self._offset(0), self.end[1] - self._offset(1)
        r, a = math.hypot(x, y), math.degrees(math.atan2(y, x))
        if self.incremental:
            r += w["@"][0] if "@" in w else 0.0
            a += w["^"][0] if "^" in w else 0.0
        else:
            r = w["@"][0] if "@" in w else r
            a = w["^"][0] if "^" in w else a
        return r * math.cos(math.radians(a)), r * math.sin(math.radians(a))

    def _tool_z(self, tool, fail):
        if tool == 0:
            return 0.0
        if self.tool_table is None or tool not in self.tool_table.tools:
            where = f"the tool table {self.tool_table.filename}" if self.tool_table else \
                "the tool table (none given: --tool-table or the machine YAML's gcode.tool_table)"
            raise fail("gh", f"tool {tool} is not in {where}", "a tool of the table")
        return self.tool_table.tools[tool].get("z", 0.0) / self._mm()

    def _set_tool_length(self, length):
        # the controlled point stays: end + tool length is the machine's Z
        self.end[2] += self.tool_length - length
        self.tool_length = length

    def _switch_units(self, metric):
        f = MM_PER_INCH if metric else 1.0 / MM_PER_INCH
        for a in range(3):
            self.end[a] *= f
            self.g5x_offset[a] *= f
            self.g92_offset[a] *= f
        for base in [5161, 5181, 5211] + [5221 + 20 * j for j in range(9)]:
            for a in range(3):
                self.params[base + a] *= f
        self.tool_length *= f
        self.metric = metric
        self._refresh_offsets()

    def _apply_offsets(self):
        """The offsets from their parameters; the machine stays, so the end frame moves."""
        system = int(self.params[5220])
        base = 5221 + 20 * (system - 1)
        on = self.params[5210] != 0.0
        for a in range(6):
            self.g5x_offset[a] = self.params[base + a]
            self.g92_offset[a] = self.params[5211 + a] if on else 0.0
        self._refresh_offsets()

    def _g10(self, w, fail):
        lw = w.get("l")
        pw = w.get("p")
        if lw is None:
            raise fail("g", "G10 without an L word", "G10 L1, L2, L10 or L20")
        L = int(lw[0])
        if L in (2, 20):
            if pw is None:
                raise fail("g", f"G10 L{L} without a P word", f"G10 L{L} P<coordinate system 0-9>")
            p = int(pw[0])
            if not 0 <= p <= 9 or p != pw[0]:
                raise fail("p", f"G10 L{L} P{pw[0]:g}: no such coordinate system", "P0 (the current one) to P9")
            system = p or int(self.params[5220])
            if "r" in w and w["r"][0] != 0.0:
                raise fail("r", "G10 rotation R of the XY plane is not supported", "R0 or no R")
            base = 5221 + 20 * (system - 1)
            for a, ch in enumerate(_AXES):
                if ch in w:
                    v = w[ch][0]
                    if L == 2:
                        self.params[base + a] = v
                    else:  # L20: the current point gets the coordinate v
                        g92 = self.params[5211 + a] if self.params[5210] else 0.0
                        self.params[base + a] = self.end[a] - g92 - v if system == int(self.params[5220]) else \
                            self.end[a] - self._offset(a) + self.g5x_offset[a] - g92 - v
            if system == int(self.params[5220]):
                self._apply_offsets()
        elif L in (1, 10):
            if pw is None:
                raise fail("g", f"G10 L{L} without a P word", f"G10 L{L} P<tool>")
            tool = int(pw[0])
            if self.tool_table is None:
                self.tool_table = ToolTable({}, "<G10 L1 tool data>")
            row = dict(self.tool_table.tools.get(tool, {}))
            mm = self._mm()
            if "z" in w:
                if L == 1:
                    row["z"] = w["z"][0] * mm
                else:  # the current Z gets the value: the tool's length makes it so
                    row["z"] = (self.end[2] + self.tool_length - self._offset(2) - w["z"][0]) * mm
            if "r" in w:
                row["d"] = 2 * w["r"][0] * mm
            self.tool_table.tools[tool] = row
        else:
            raise fail("l", f"G10 L{L} is not supported", "G10 L1, L2, L10 or L20")

    def _g92(self, code, w):
        if code == 920:
            for a, ch in enumerate(_AXES):
                if ch in w:
                    self.params[5211 + a] = self.end[a] - self.g5x_offset[a] - w[ch][0]
                elif not self.params[5210]:
                    self.params[5211 + a] = 0.0
            self.params[5210] = 1.0
        elif code == 921:
            for a in range(6):
                self.params[5211 + a] = 0.0
            self.params[5210] = 0.0
        elif code == 922:
            self.params[5210] = 0.0
        else:
            self.params[5210] = 1.0
        self._apply_offsets()

    def _home(self, code, w):
        """G28 / G30: blocks to the intermediate point (the axes given) and to the stored position."""
        base = 5161 if code == 280 else 5181
        given = [a for a, ch in enumerate(_AXES) if ch in w]
        blocks = []
        if given:
            mid = []
            for a in given:
                v, col = w[_AXES[a]]
                e = self.end[a] + v if self.incremental else v + self._offset(a)
                self.end[a] = e
                mid.append((_AXES[a], e, col))
            blocks.append([("g", 0.0, mid[0][2])] + mid)
        else:  # rs274 goes to the current point as the intermediate one
            blocks.append([("g", 0.0, 1)] + [(ch, self.end[a], 1) for a, ch in enumerate(_AXES)])
        axes = given or range(6)
        col = (w[_AXES[given[0]]][1] if given else 1)
        home = []
        for a in axes:
            e = self.params[base + a] - (self.tool_length if a == 2 else 0.0)
            self.end[a] = e
            home.append((_AXES[a], e, col))
        blocks.append([("g", 0.0, col)] + home)
        return blocks  # (the modal motion stays: every emitted moving block names its motion)

    # --- canned cycles --------------------------------------------------------------------------------
    def _cycle(self, src, k, ln, w, fail):
        if self.plane != 170:
            raise fail("g", "canned cycles outside the XY plane (G18, G19) are not implemented", "G17")
        for ch in "rlqp":
            if ch in w:
                self.sticky[ch] = w[ch][0]
        if "z" in w:
            self.sticky["z"] = w["z"][0]
        motion = self.motion
        if "z" not in self.sticky:
            raise fail("g", f"G{motion / 10:g} canned cycle without a Z word", "Z<bottom of the hole>")
        if "r" not in self.sticky:
            raise fail("g", f"G{motion / 10:g} canned cycle without an R word", "R<retract plane>")
        if motion in (730, 830) and not self.sticky.get("q", 0) > 0:
            raise fail("g", f"G{motion / 10:g} without a Q word > 0", "Q<peck depth>")
        if motion in (820, 890) and "p" not in self.sticky:
            self.sticky["p"] = 0.0
        repeats = int(w["l"][0]) if "l" in w else 1
        cur_z = self.end[2]
        oz = self._offset(2)
        if self.cycle_clear is None:  # the initial level: Z where the cycles began
            self.cycle_clear = cur_z
        if self.incremental:  # R from the initial level, Z from R (as rs274)
            r = self.cycle_clear + self.sticky["r"]
            bottom = r + self.sticky["z"]
        else:
            r = self.sticky["r"] + oz
            bottom = self.sticky["z"] + oz
        clear = r if self.retract_r else max(r, self.cycle_clear)
        col = next((w[ch][1] for ch in "xyzg" if ch in w), 1)
        blocks = []

        def traverse(x, y, z):
            blocks.append([("g", 0.0, col), ("x", x, col), ("y", y, col), ("z", z, col)])

        def feed(x, y, z):
            blocks.append([("g", 1.0, col), ("x", x, col), ("y", y, col), ("z", z, col)])

        x, y = self.end[0], self.end[1]
        dx = w["x"][0] if "x" in w else 0.0
        dy = w["y"][0] if "y" in w else 0.0
        z_now = cur_z
        if z_now <= r:  # below (or at) R: under G98 rs274 first rises to R, under G99 it goes there with XY
            if not self.retract_r:
                traverse(x, y, r)
            z_now = r
        polar = "@" in w or "^" in w
        for rep in range(max(repeats, 0)):
            if polar:
                self.end[0], self.end[1] = x, y
                px, py = self._polar(w)
                x, y = px + self._offset(0), py + self._offset(1)
            elif self.incremental:
                x, y = x + dx, y + dy
            else:
                x = dx + self._offset(0) if "x" in w else x
                y = dy + self._offset(1) if "y" in w else y
            traverse(x, y, z_now)
            if z_now != r:
                traverse(x, y, r)
            if motion in (810, 820, 850, 890):
                feed(x, y, bottom)
                if motion in (820, 890):
                    blocks.append([("g", 4.0, col), ("p", self.sticky["p"], col)])
                if motion == 850:
                    feed(x, y, r)
                    traverse(x, y, clear)
                elif motion == 890:
                    feed(x, y, clear)
                else:
                    traverse(x, y, clear)
            else:  # G73, G83 pecks
                delta = self.sticky["q"]
                rapid = G83_RAPID_DELTA[21 if self.metric else 20]
                depth = r - delta
                while depth > bottom:
                    feed(x, y, depth)
                    if motion == 830:
                        traverse(x, y, r)
                    traverse(x, y, depth + rapid)
                    depth -= delta
                feed(x, y, bottom)
                traverse(x, y, clear)
            z_now = clear
        self.end[0], self.end[1], self.end[2] = x, y, z_now
        for block in blocks:
            self._emit(src, k, ln, block)


def _index(ex, key, col):
    from .expr import _whole_index
    return _whole_index(ex._eval(key), col)


class _BlockColumns:
    """What ``lexer.Source`` gives ``Words``: the columns of the words of one executed block."""

    def __init__(self, cols, starts):
        self.cols, self.starts = cols, starts

    def columns(self, block):
        return self.cols[int(self.starts[block]):int(self.starts[block + 1])].tolist()


def execute_program(data: bytes, filename: str, *, tool_table=None, subroutine_path=(),
                    max_executed_lines=MAX_EXECUTED_LINES, block_delete=False, work_offsets=None, parameters=None):
    """Run the program ``data`` and read the blocks it executed into a Program (see the module docstring).

    Errors come in the order of execution: a fault ``interpret`` finds in a block executed before the
    one where execution stopped is reported first."""
    from .interpret import interpret
    from .lexer import Words

    lines, first, last = split_lines(data, filename)
    source = Source(filename, lines, first, last)
    ex = Executor(source, tool_table=tool_table, subroutine_path=subroutine_path,
                  max_executed_lines=max_executed_lines, block_delete=block_delete, work_offsets=work_offsets,
                  parameters=parameters)
    stopped = None
    try:
        ex.run()
        ex.comp.finish()  # (the moves cutter compensation still holds at the end of the file)
    except GCodeError as exc:
        stopped = exc
    count = np.frombuffer(ex.b_count, dtype=np.int32).copy() if len(ex.b_count) else np.zeros(0, np.int32)
    starts = np.concatenate(([0], np.cumsum(count, dtype=np.int64)))
    cols = np.frombuffer(ex.w_col, dtype=np.int32).copy() if len(ex.w_col) else np.zeros(0, np.int32)
    letter = np.frombuffer(ex.w_letter, dtype=np.uint8).copy() if len(ex.w_letter) else np.zeros(0, np.uint8)
    value = np.frombuffer(ex.w_value, dtype=np.float64).copy() if len(ex.w_value) else np.zeros(0)
    b_line = np.frombuffer(ex.b_line, dtype=np.int32).copy() if len(ex.b_line) else np.zeros(0, np.int32)
    b_file = np.frombuffer(ex.b_file, dtype=np.int16).copy() if len(ex.b_file) else np.zeros(0, np.int16)
    words = Words(letter, value, count, _BlockColumns(cols, starts))
    try:
        program = interpret(words, filename, len(count), [], ex.program_names, False)
    except GCodeError as exc:
        b = exc.line - 1
        if 0 <= b < len(b_line):
            raise GCodeError(ex.sources[int(b_file[b])].filename, int(b_line[b]), exc.col, exc.what,
                             exc.expected) from None
        raise  # pragma: no cover
    if stopped is not None:
        raise stopped
    rows = program.line - 1  # the executed block of each row
    extra = dict(program.extra)
    if ex.offset_events:
        at = np.array([b for b, _ in ex.offset_events], dtype=np.int64)
        table = np.vstack([np.zeros(6), np.array([o for _, o in ex.offset_events])])
        extra["work_offset"] = table[np.searchsorted(at, rows, side="right")]
    if ex.tool_events:
        at = np.array([b for b, _ in ex.tool_events], dtype=np.int64)
        table = np.concatenate(([0.0], [t for _, t in ex.tool_events]))
        extra["tool_length_mm"] = table[np.searchsorted(at, rows, side="right")]
    if ex.spline_blocks:  # the blocks of each G5 / G5.1 (rs274 -g prints each as one NURBS_FEED)
        spline = np.zeros(len(count), dtype=np.int32)
        order = np.zeros(len(count), dtype=np.int8)
        for s, (b0, b1, k) in enumerate(ex.spline_blocks, 1):
            spline[b0:b1], order[b0:b1] = s, k
        extra["spline"], extra["spline_order"] = spline[rows], order[rows]
    if len(ex.sources) > 1:
        extra["source_file"] = b_file[rows]
        extra["source_files"] = tuple(s.filename for s in ex.sources)
    delete = np.frombuffer(ex.b_delete, dtype=np.int8)[rows].astype(bool) if len(ex.b_delete) else \
        np.zeros(0, bool)
    import dataclasses
    axis_first = {ax: (int(b_line[ln - 1]), col) for ax, (ln, col) in program.axis_first.items()}
    return dataclasses.replace(program, line=b_line[rows] if len(rows) else b_line, block_delete=delete,
                               n_lines=len(lines), extra=extra, axis_first=axis_first)
