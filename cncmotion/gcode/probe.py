"""Straight probing G38.2 / G38.3 / G38.4 / G38.5 as LinuxCNC's standalone interpreter (``rs274 -g``) runs it.

Where the probe trips cannot be known offline: a controller stops the move at the trip and the interpreter
reads the position back before the next block.  cncmotion does what ``rs274`` standalone does (its canon,
``saicanon.cc`` ``STRAIGHT_PROBE``): the probe move is the full straight feed to the programmed point at the
feed in effect (``rs274 -g`` prints it as ``STRAIGHT_PROBE``), and afterwards the position is that point
backed off 0.254 mm (0.01 inch under G20) towards the start of the move (unless the move has no X Y Z
length); that back-off is written as one more straight feed, so the motion stays continuous.  Afterwards
``#5061``-``#5066`` read the programmed point (program coordinates X Y Z A B C), ``#5067``-``#5069`` (U V W)
read 0 and ``#5070`` reads 0: standalone rs274's probe never trips.  G38.2-G38.5 are motion modes (a
later block of axis words alone probes again), as in LinuxCNC.

``Program.extra['probe']`` marks the blocks: 1 the probe move, 2 the back-off after it, 0 elsewhere.

Refused as rs274 refuses them, with the line: no axis word, a zero feed rate, G93 inverse time, cutter
compensation on.
"""

from __future__ import annotations

import math

PROBES = {382: "G38.2", 383: "G38.3", 384: "G38.4", 385: "G38.5"}
"""The probing codes (ten times the number)."""
BACKOFF = {True: 0.254, False: 0.01}
"""Standalone rs274's back-off after a probe move, in program units (metric: mm, else inch)."""
PROBE_MOVE, PROBE_BACKOFF = 1, 2


class ProbeMoves:
    """The executor's G38.x block (a part of ``execute.Executor``)."""

    def _probe(self, src, k, ln, other_words, axis_words, start, col, fail):
        """The probe move from ``start`` to ``self.end`` (its ``axis_words``) and standalone rs274's back-off
        (module docstring)."""
        name = PROBES[self.motion]
        if self.feed_mode == 930:
            raise fail("g", f"{name} in inverse time feed mode (G93)", f"G94 with {name} (as LinuxCNC)")
        if self.comp.side:
            raise fail("g", f"{name} with cutter radius compensation on", f"G40 before {name} (as LinuxCNC)")
        if self.feed == 0.0:
            raise fail("gf", f"{name} with a zero feed rate", f"an F word > 0 before {name} (as LinuxCNC)")
        end = list(self.end)
        self.probe_blocks.append((len(self.b_count), PROBE_MOVE))
        self._emit(src, k, ln, other_words + [("g", 1.0, col)] + axis_words)
        for a in range(6):  # #5061-#5066: the probed point, program coordinates
            self.params[5061 + a] = end[a] - self._offset(a)
        for p in (5067, 5068, 5069, 5070):  # U V W, and "tripped"
            self.params[p] = 0.0
        d = [start[a] - end[a] for a in range(3)]
        distance = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if distance == 0.0:
            return
        backoff = BACKOFF[self.metric]
        for a in range(3):
            self.end[a] = end[a] + backoff * (d[a] / distance)
        self.probe_blocks.append((len(self.b_count), PROBE_BACKOFF))
        self._emit(src, k, ln, [("g", 1.0, col)] + [(ch, self.end[a], col) for a, ch in enumerate("xyz")
                                                     if self.end[a] != end[a]])
