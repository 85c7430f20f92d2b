"""G40 / G41 / G42 / G41.1 / G42.1 in a block: the tool radius (a tool of the tool table under G41 / G42, D the
diameter under G41.1 / G42.1), and what the executor refuses while compensation is on (``cutter_comp`` does
the offsetting)."""

from __future__ import annotations

from . import codes as C
from .cutter_comp import LEFT, RIGHT
from .cycles import CYCLES


class CompBlocks:
    """The executor's G40-G42 codes and what it refuses while they are on (a part of ``execute.Executor``)."""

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
