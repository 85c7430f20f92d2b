"""Spindle-synchronized motion G33 as LinuxCNC runs it: a straight move whose progress follows the spindle.

``G33 X.. Z.. K<pitch>`` moves in a straight line from the current point, K program units along the move
per spindle revolution (``rs274 -g`` prints ``START_SPEED_FEED_SYNC(K, 0)``, the ``STRAIGHT_FEED`` and
``STOP_SPEED_FEED_SYNCH``).  cncmotion cannot see the spindle: it writes the move as a straight feed at
feed = S x K (program units per minute, the spindle assumed at its programmed speed S), which is the path
speed LinuxCNC's planner holds while the spindle turns at S; the controller's wait for the spindle's index
pulse before the move is not modelled.  The F in effect is not changed: a block of its own after the move
(same source line, no motion) restores it.  ``Program.extra['spindle_pitch_mm']`` holds K in mm per revolution on the G33 blocks, 0 elsewhere.

Refused as rs274 refuses them, with the line: a G33 block without K, an F word in it, the spindle not
turning (M3 / M4 with S > 0).  Refused by cncmotion with the feature: K <= 0, G93 inverse time, cutter
compensation on.
"""

from __future__ import annotations

G33 = 330


class SpindleSyncMoves:
    """The executor's G33 block (a part of ``execute.Executor``)."""

    def _spindle_sync(self, src, k, ln, w, other_words, axis_words, col, fail):
        """The G33 move to ``self.end`` (its ``axis_words``) as a straight feed at S x K (module docstring)."""
        if "k" not in w:
            raise fail("g", "G33 without a K word (the distance per spindle revolution)",
                       "G33 ... K<pitch> in every G33 block (as LinuxCNC)")
        if "f" in w:
            raise fail("f", "F word in a G33 block (its feed is the spindle's speed times K)",
                       "G33 without F (as LinuxCNC)")
        if not self.spindle_on or self.rpm <= 0.0:
            raise fail("g", "G33 with the spindle not turning", "M3 or M4 with S > 0 before G33 (as LinuxCNC)")
        pitch = w["k"][0]
        if pitch <= 0.0:
            raise fail("k", f"G33 with K{pitch:g}: cncmotion times the move by S x K", "K > 0")
        if self.feed_mode == 930:
            raise fail("g", "G33 in inverse time feed mode (G93) is not supported", "G94 with G33")
        if self.comp.side:
            raise fail("g", "G33 with cutter radius compensation on is not supported", "G40 before G33")
        synced = self.rpm * pitch
        words = [x for x in other_words if x[0] != "k"]
        self.sync_blocks.append((len(self.b_count), pitch * self._mm()))
        self._emit(src, k, ln, words + [("g", 1.0, col), ("f", synced, col)] + axis_words)
        if synced != self.feed:  # the F in effect again for the blocks after (G33 leaves it)
            self._emit(src, k, ln, [("f", self.feed, col)])
