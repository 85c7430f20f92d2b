"""O-word control flow: program files (``Source``: their lines, read lazily, and the partner of every o-word),
the call frames, and the executor's o-word steps: sub/endsub/return/call (arguments to #1-#30, saved and
restored around the call), if/elseif/else/endif, while/endwhile, do/while, repeat/endrepeat, break/continue;
a sub the program does not define is read from ``name.ngc`` on the subroutine path."""

from __future__ import annotations

import math
import os
import re

from ..errors import GCodeError
from .lines import oname, read_line

MAX_CALL_DEPTH = 10
"""Deepest nesting of subroutine calls (LinuxCNC's INTERP_SUB_ROUTINE_LEVELS)."""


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


class OWordFlow:
    """The executor's o-word steps (a part of ``execute.Executor``): each returns the next line to run."""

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
