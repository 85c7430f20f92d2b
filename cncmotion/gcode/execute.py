"""The executing interpreter: RS274NGC with parameters, expressions, o-words, offsets and canned cycles.

Programs that need it (a ``#``, a ``[``, an o-word, or a code whose geometry depends on controller
state: G10, G28/G30, G43/G43.1/G43.2, G53, G54-G59.3, G92, canned cycles) are run here line by line, as
LinuxCNC's ``rs274`` runs them; every other program takes the vectorized path of ``lexer`` and
``interpret`` unchanged.  What this module *executes* it turns into plain blocks (absolute axis words,
an explicit G0-G3 on every moving block, the other words as written) that ``interpret`` then reads
vectorized, so the two paths share every rule of arcs, feeds, units and modal groups.

Each source line is read once (``lines``: ``compact_line`` then a ``Line``) and its values compiled to
closures (``expr``); a loop re-runs the compiled line.  The blocks executed are written to compact
``array`` columns (letter, value, column per word; words, source line and file per block), never a
Python object per block, so a loop that runs a million times makes a million rows.

The rooms: ``lines`` (one source line read), ``params`` (parameters and messages), ``oflow`` (program files,
o-word control flow, calls), ``offsets`` (coordinate systems, stored positions, tool lengths, units),
``cycles`` (canned cycles), ``cutter_comp`` (G40-G42), ``splines`` (G5, G5.1), ``probe`` (G38.x),
``spindle_sync`` (G33), ``sidefiles`` (tool table, parameter file), ``executed`` (the block columns and the
Program made of them); this module holds the :class:`Executor` they make up, its run loop and the semantics
of one block in LinuxCNC's order.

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
  blocks marked per spline in ``Program.extra['spline']`` (1, 2, ...; 0 elsewhere) and ``['spline_order']``;
* probing G38.2-G38.5 (``probe``): the full straight feed to the programmed point and standalone rs274's
  back-off after it, ``#5061``-``#5070`` as rs274 standalone sets them, the blocks marked in
  ``Program.extra['probe']``;
* spindle-synchronized G33 (``spindle_sync``): a straight feed at S x K, ``Program.extra['spindle_pitch_mm']``.
"""

from __future__ import annotations

import os

from ..errors import GCodeError
from . import codes as C
from .comp_codes import CompBlocks
from .cutter_comp import CutterComp
from .cycles import CYCLES, CannedCycles
from .executed import BlockWriter, to_program
from .expr import ExprError
from .modal import ModalCodes
from .offsets import Offsets
from .oflow import OWordFlow, Source, _Frame, oname, split_lines
from .params import N_PARAMETERS, Parameters, _index
from .probe import PROBES, ProbeMoves
from .sidefiles import ToolTable, read_var_file
from .spindle_sync import G33, SpindleSyncMoves
from .splines import SPLINES, SplineMoves

__all__ = ["MAX_EXECUTED_LINES", "Executor", "ToolTable", "execute_program", "read_var_file"]

MAX_EXECUTED_LINES = 10_000_000
"""Default bound on the lines a program may execute (loops included): past it the program is refused
at the line it reached (about a minute of work here), never left to run on."""

_AXES = "xyzabc"
_AXIS_INDEX = {ch: a for a, ch in enumerate(_AXES)}
# G codes this module executes itself (ten times the number); the rest pass to ``interpret``
REFUSED_HERE = {
    **{k: "lathe roughing and finishing cycles (G70, G71, G72) are not implemented" for k in (700, 710, 711, 720, 721)},
    740: "left-hand tapping G74 is not implemented", 840: "tapping G84 is not implemented",
    860: "boring cycle G86 (spindle stop in the cycle) is not implemented",
    870: "back boring G87 is not implemented", 880: "boring cycle G88 (manual retract) is not implemented",
    760: "threading cycle G76 is not implemented", 520: "G52 local offsets are not supported",
}
COMP_CODES = {400, 410, 411, 420, 421}
_NOT_FAST = frozenset(CYCLES | set(SPLINES) | set(PROBES) | {G33})  # modal motions a plain move block does not take the fast path in
_OWN_MOVES = frozenset(set(PROBES) | {G33})  # motions that need an axis word (rs274: "all axes missing")
EXECUTED_G = {*COMP_CODES, *SPLINES, *_OWN_MOVES, 70, 80, 100, 280, 281, 300, 301, 430, 431, 432, 490, 530, 540, 550, 560, 570, 580, 590, 591, 592, 593,
              920, 921, 922, 923, 980, 990, *CYCLES}


class Executor(Parameters, OWordFlow, ModalCodes, Offsets, CannedCycles, CompBlocks, SplineMoves, ProbeMoves,
               SpindleSyncMoves, BlockWriter):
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
        self._new_columns()
        self.program_names = []
        self.comp = CutterComp(self)  # G40-G42: holds moves back one move while it offsets them
        self._held = self.comp.queue
        self.spline_ij = (0.0, 0.0)   # G5's I J when left out: the last G5's -P -Q
        self.spline_blocks = []       # (first block, end block, order) of each G5 / G5.1 move
        self.probe_blocks = []        # (block, probe.PROBE_MOVE or PROBE_BACKOFF) of each G38.x
        self.sync_blocks = []         # (block, pitch in mm per revolution) of each G33
        self._apply_offsets()  # G54 and the start offsets are in effect from the first block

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
        if self.diameter_mode or self.arc_absolute or self.motion in _NOT_FAST or self.comp.engaged:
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
        m_codes, restore = self._modal_codes(g, m, w, codes, fail)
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
            elif code == 431:  # its Z word is the tool length, not a move (as LinuxCNC)
                consumed_axes = True
            elif code in (281, 301):
                base = 5161 if code == 281 else 5181
                for a in range(6):
                    self.params[base + a] = self.end[a] + (self.tool_length if a == 2 else 0.0)
        motion_codes = [c for c, _ in g if c in (0, 10, 20, 30, 800) or c in CYCLES or c in SPLINES or c in _OWN_MOVES]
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
        if not has_axes and motion_codes and motion_codes[-1] in _OWN_MOVES:
            raise fail("g", f"{C.g_name(motion_codes[-1])} without an axis word", "X, Y, Z, A, B or C words (as LinuxCNC)")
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
            if self.motion in PROBES:
                self._probe(src, k, ln, [x for x in out if x not in explicit], axis_words, before, wcol, fail)
            elif self.motion == G33:
                self._spindle_sync(src, k, ln, w, [x for x in out if x not in explicit], axis_words, wcol, fail)
            elif self.motion in SPLINES:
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


def execute_program(data: bytes, filename: str, *, tool_table=None, subroutine_path=(),
                    max_executed_lines=MAX_EXECUTED_LINES, block_delete=False, work_offsets=None, parameters=None):
    """Run the program ``data`` and read the blocks it executed into a Program (see the module docstring).

    Errors come in the order of execution: a fault ``interpret`` finds in a block executed before the
    one where execution stopped is reported first."""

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
    return to_program(ex, filename, len(lines), stopped)
