"""Coordinate systems and tool lengths: G54-G59.3 with G10 L2/L20, G92/G92.1/G92.2/G92.3, G28/G30 with their
stored positions, G43/G43.1/G43.2/G49 from the tool table, tool data by G10 L1/L10, units (G20/G21 rescale every
stored length) and polar words.  The end point the executor keeps is program + G5x + G92 offsets; a change of
offset or tool length keeps the machine where it is and moves that frame."""

from __future__ import annotations

import math

from .sidefiles import ToolTable

MM_PER_INCH = 25.4
_AXES = "xyzabc"


class Offsets:
    """Offsets, stored positions and tool lengths (a part of ``execute.Executor``)."""

    def _offset(self, a):
        return self.off[a]

    def _refresh_offsets(self):
        self.off = [g + h for g, h in zip(self.g5x_offset, self.g92_offset)]
        self.off_version += 1

    def _mm(self):
        return 1.0 if self.metric else MM_PER_INCH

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
