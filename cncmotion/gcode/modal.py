"""The modes of a block, set in the order of execution of LinuxCNC's manual (feed, spindle, tool, M codes, plane,
units, cutter compensation, tool length, coordinate system, distance and retract modes), and the modal state
M70 saves and M72 (or the return from a sub that ran M73) restores."""

from __future__ import annotations

# distance, arc-distance and retract modes: (code, executor attribute, value), in the order they apply
_MODE_SWITCHES = ((900, "incremental", False), (910, "incremental", True), (901, "arc_absolute", True),
                  (911, "arc_absolute", False), (980, "retract_r", False), (990, "retract_r", True))

class ModalCodes:
    """The modal codes of one block, and the saved modal state (a part of ``execute.Executor``)."""

    def _modal_codes(self, g, m, w, codes, fail):
        """The codes of one block that set modes, in the order of execution of LinuxCNC's manual (feed,
        spindle, tool, M codes, plane, units, cutter compensation, tool length, coordinate system, distance
        and retract modes): the block's whole M codes, and the modal state M72 restores (or None)."""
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
            self.comp.tool_changed()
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
            if any(ch in w for ch in "xyabc"):
                raise fail("xyabc", "G43.1 with an offset other than Z is not supported", "G43.1 Z<tool length>")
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
        for code, mode, value in _MODE_SWITCHES:
            if code in codes:
                setattr(self, mode, value)
        return m_codes, restore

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
