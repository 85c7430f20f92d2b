"""Side files a program reads: LinuxCNC's tool table (``tool.tbl``) and its parameter file (``linuxcnc.var``)."""

from __future__ import annotations

import math
import os
import re

from ..errors import GCodeError
from .params import N_PARAMETERS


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
