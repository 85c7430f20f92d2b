"""Canned cycles G73 G81 G82 G83 G85 G89 in the XY plane with G98/G99 and L repeats, expanded into the traverses,
feeds and dwells rs274 makes (``interp_cycles.cc``)."""

from __future__ import annotations

CYCLES = {730, 810, 820, 830, 850, 890}
G83_RAPID_DELTA = {21: 0.254, 20: 0.010}  # LinuxCNC's G83/G73 clearance above the last peck


class CannedCycles:
    """The expansion of one cycle block (a part of ``execute.Executor``)."""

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
