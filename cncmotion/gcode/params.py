"""Parameters: numbered ``#1``-``#5602`` (``#1``-``#30`` the arguments of a call; an unset one reads 0), named
``#<local>`` (per call level) and ``#<_global>`` (an unset one is an error), the predefined ones a program
reads (current position, offsets, tool, modes), and the messages whose text substitutes them."""

from __future__ import annotations

import logging
import re

from .expr import ExprError

log = logging.getLogger("cncmotion.gcode")

N_PARAMETERS = 5603  # #0 .. #5602
_AXES = "xyzabc"


class Parameters:
    """Reading parameters, and the messages of a line (a part of ``execute.Executor``)."""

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


def _index(ex, key, col):
    from .expr import _whole_index
    return _whole_index(ex._eval(key), col)
