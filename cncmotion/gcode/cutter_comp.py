"""Cutter radius compensation G41 / G42 / G41.1 / G42.1 / G40, as LinuxCNC 2.9's interpreter does it.

The tool centre is kept one tool radius to the left (G41) or right (G42) of the programmed path in the
G17 (X Y) or G18 (Z X) plane.  The rules are those of ``interp_convert.cc`` (``convert_straight_comp1``
/ ``comp2``, ``convert_arc_comp1`` / ``comp2``, ``convert_cutter_compensation_on`` / ``off``) and
``interp_queue.cc`` (the one-move look-ahead), read as plane coordinates ``(first, second, third)`` =
(X, Y, Z) under G17 and (Z, X, Y) under G18:

* entry (the first move after G41/G42): a straight move ends one radius from its programmed end point,
  perpendicular to the move (it must be longer than the radius); an arc ends on the arc one radius
  in or out and gets the centre that keeps it an arc from the current point;
* every later move ends one radius from its programmed end, perpendicular to its direction there;
  at a convex corner (the turn between the moves more than TOLERANCE_CONCAVE_CORNER) an arc about the
  programmed corner joins the two offset moves (under G0 a straight traverse instead); at a concave
  corner the previous offset move is cut back to where the tool meets the next one (line-line,
  arc-line, line-arc, arc-arc intersections), which needs the previous move held back until the next
  is known: the queue of moves (and the blocks between them) written only when they are final;
* G40 writes what is held; the next move starts from the compensated point and must be straight; a tool
  change (M6) before that move makes the compensated point the interpreter's current point (LinuxCNC
  reads the position back after M6);
* an arc whose compensated radius vanishes (the tool radius equal to the arc's, which rs274 passes because
  it reads the radius a little smaller, ``tool.tbl`` units over 0.03937007874016 per mm) is written as the
  straight feed along its axis, where rs274 prints an ``ARC_FEED`` of zero radius.

Refused as rs274 refuses them, with the line: an entry move not longer than the radius, an arc the
tool does not fit in, a concave corner the tool cannot reach without gouging.  What LinuxCNC allows but
cncmotion does not reproduce is refused with the line and the feature: changing units, plane, offsets,
tool length or tool, G53, G28/G30, canned cycles, G93, G7 or multi-turn arcs while compensation is on,
and lathe tool orientations.

Units: program units (the executor's frame: program + work offsets).  Nothing here holds a Python object
per executed block beyond the one-move queue.
"""

from __future__ import annotations

import math

from .expr import ExprError

LEFT, RIGHT = 1, 2
TOLERANCE_CONCAVE_CORNER = 0.05  # rad (rs274ngc_interp.hh)
TOLERANCE_EQUAL = 0.0001
ZERO_RADIUS_INCH = 0.00005  # below it an arc has no radius (LinuxCNC's arc tolerance, rs274ngc_interp.hh)
PLANE_AXES = {170: (0, 1, 2), 180: (2, 0, 1)}  # (first, second, third) axis indices of the plane
_CENTRE_LETTERS = "ijk"  # the arc-centre letter of axis 0, 1, 2


def find_turn(x1, y1, cx, cy, turn, x2, y2):
    """Signed sweep (rad, CCW positive) from (x1, y1) to (x2, y2) about (cx, cy) (LinuxCNC's find_turn)."""
    if turn == 0:
        return 0.0
    alpha = math.atan2(y1 - cy, x1 - cx)
    beta = math.atan2(y2 - cy, x2 - cx)
    if turn > 0:
        if beta <= alpha:
            beta += 2 * math.pi
        return beta - alpha + (turn - 1) * 2 * math.pi
    if alpha <= beta:
        alpha += 2 * math.pi
    return beta - alpha + (turn + 1) * 2 * math.pi


class _Held:
    """One held item of the queue: a block's other words and, for a move, its kind and end."""

    __slots__ = ("src", "k", "ln", "words", "kind", "end", "direction", "centre", "turn", "sweep", "arc_absolute")

    def __init__(self, src, k, ln, words, kind=None, end=None, direction=(0.0, 0.0), centre=None, turn=0,
                 sweep=0.0, arc_absolute=False):
        self.src, self.k, self.ln, self.words = src, k, ln, words
        self.kind = kind          # None (no motion), 0 traverse, 10 feed, 20 / 30 arc
        self.end = end            # six axis values (executor frame)
        self.direction = direction  # plane direction of the programmed move (the gouge test of a cut-back)
        self.centre = centre      # (first, second) of an arc
        self.turn = turn
        self.sweep = sweep        # the arc's sweep when queued (0: never checked)
        self.arc_absolute = arc_absolute


class CutterComp:
    """The compensation state of one run and its queue; the executor hands it every move while it is on."""

    def __init__(self, executor):
        self.ex = executor
        self.side = 0             # 0 off, LEFT, RIGHT
        self.radius = 0.0         # program units, >= 0
        self.first = True         # the next move is the entry move
        self.arc_not_allowed = False
        self.queue = []           # (one list for the run: the executor looks at it before writing a block)
        self.endpoint = None      # plane start point of the held moves (None: not valid)
        self.current = [0.0, 0.0, 0.0]     # plane coordinates of the tool centre
        self.left_at = None       # the (first, second) plane point where G40 left the tool
        self.programmed = [0.0, 0.0, 0.0]  # plane coordinates of the programmed point
        self.axes = PLANE_AXES[170]

    @property
    def arc_not_allowed(self):
        """The move just after G40 must be straight (as LinuxCNC)."""
        return self._arc_not_allowed

    @arc_not_allowed.setter
    def arc_not_allowed(self, value):
        self._arc_not_allowed = value
        self.engaged = bool(self.side) or value

    @property
    def active(self):
        """Moves are offset (compensation on with a radius > 0)."""
        return bool(self.side) and self.radius > 0.0

    # --- G40 / G41 / G42 ----------------------------------------------------------------------------
    def on(self, side, radius, plane, col):
        if plane not in PLANE_AXES:
            raise ExprError(col, "cutter radius compensation outside the XY and XZ planes",
                            "G17 or G18 before G41 / G42")
        if self.side:
            raise ExprError(col, "cutter radius compensation turned on when it is already on",
                            "G40 before another G41 / G42")
        if radius < 0.0:  # LinuxCNC: a negative radius offsets to the other side
            radius = -radius
            side = LEFT if side == RIGHT else RIGHT
        self.side, self.radius, self.axes = side, radius, PLANE_AXES[plane]
        self.first = True
        self.engaged = True

    def off(self, col):
        if self.side and self.radius > 0.0 and not self.first:
            self._move_endpoint_and_flush(self.current[0], self.current[1], col)
            self.arc_not_allowed = True
            self.left_at = (self.current[0], self.current[1])
        self.side = 0
        self.first = True
        self.engaged = self._arc_not_allowed

    def tool_changed(self):
        """M6: LinuxCNC reads the machine's position back after a tool change.  Between G40 and the next move
        the tool stands at the compensated point while the interpreter holds the programmed one, so there the
        tool change moves the interpreter's plane position to the compensated point (``rs274`` standalone
        does the same: it reads back the last point it printed)."""
        if self.left_at is None:
            return
        a1, a2, _ = self.axes
        ex = self.ex
        if (ex.emitted[a1], ex.emitted[a2]) == self.left_at:  # (no move since G40)
            ex.end[a1], ex.end[a2] = self.left_at
        self.left_at = None

    def finish(self):
        """The program ended: write what is held."""
        self._dequeue()

    # --- the queue -----------------------------------------------------------------------------------
    def hold(self, src, k, ln, words):
        """A block without a move while moves are held: it is written after them, in order."""
        self.queue.append(_Held(src, k, ln, words))

    def _enqueue(self, src, k, ln, words, kind, plane_end, other_end, direction=(0.0, 0.0), centre=None,
                 turn=0, sweep=0.0):
        end = list(other_end)
        for a, v in zip(self.axes, plane_end):
            end[a] = v
        self.queue.append(_Held(src, k, ln, words, kind, end, direction, centre, turn, sweep,
                                self.ex.arc_absolute))

    def _dequeue(self):
        self.endpoint = None
        held = list(self.queue)
        self.queue.clear()
        ex = self.ex
        for h in held:
            if h.kind is None:
                ex._emit(h.src, h.k, h.ln, h.words, hold=False)
                continue
            col = h.words[0][2] if h.words else 1
            words = list(h.words)
            kind = h.kind
            if kind in (20, 30) and self._vanishing_arc(h):
                kind = 10
            words.append(("g", kind / 10, col))
            if kind in (20, 30):
                a1, a2, _ = self.axes
                start = ex.emitted
                for a, c in ((a1, h.centre[0]), (a2, h.centre[1])):
                    words.append((_CENTRE_LETTERS[a], c if h.arc_absolute else c - start[a], col))
            words.extend((ch, h.end[a], col) for a, ch in enumerate("xyzabc"))
            ex._emit(h.src, h.k, h.ln, words, hold=False)

    def _vanishing_arc(self, h):
        """The compensated arc has no radius (the tool's equals the programmed arc's: rs274 lets it pass, its
        radius rounded a little smaller, and prints an ARC_FEED of zero radius): it is the straight feed along
        its axis.  Zero is LinuxCNC's zero-radius tolerance, 0.00005 inch."""
        a1, a2, _ = self.axes
        c1, c2 = h.centre
        start = self.ex.emitted
        tol = ZERO_RADIUS_INCH * (25.4 if self.ex.metric else 1.0)
        return max(math.hypot(start[a1] - c1, start[a2] - c2), math.hypot(h.end[a1] - c1, h.end[a2] - c2)) < tol

    def _move_endpoint_and_flush(self, x, y, col):
        """Move the plane end point of every held move to (x, y) (a concave corner's cut-back), then write."""
        a1, a2, _ = self.axes
        for h in self.queue:
            if h.kind is None:
                continue
            if h.kind in (20, 30):
                c1, c2 = h.centre
                r1 = math.hypot(h.end[a1] - c1, h.end[a2] - c2)
                r2 = math.hypot(x - c1, y - c2)
                if abs(r1 - r2) > 0.01:  # pragma: no cover (LinuxCNC's own consistency check)
                    raise ExprError(col, f"cutter compensation made an arc with mismatched radii {r1:.4f} and "
                                    f"{r2:.4f}", "a path LinuxCNC's compensation handles")
                if h.sweep and self.endpoint is not None:
                    new = find_turn(self.endpoint[0], self.endpoint[1], c1, c2, h.turn, x, y)
                    if abs(new) > abs(h.sweep) + 0.001:
                        raise ExprError(col, "arc move in a concave corner cannot be reached by the tool without "
                                        "gouging (cutter compensation)", "a tool radius that fits the corner")
            elif self.endpoint is not None:
                dx, dy = h.direction
                if dx * (x - self.endpoint[0]) + dy * (y - self.endpoint[1]) < 0:
                    what = "straight traverse" if h.kind == 0 else "straight feed"
                    raise ExprError(col, f"{what} in a concave corner cannot be reached by the tool without "
                                    "gouging (cutter compensation)", "a tool radius that fits the corner")
            h.end[a1], h.end[a2] = x, y
        self._dequeue()
        self.endpoint = (x, y)

    # --- moves ---------------------------------------------------------------------------------------
    def move(self, src, k, ln, words, motion, start, end, arc_words, col):
        """One programmed move (``start`` and ``end``: six axis values in the executor's frame) with the
        block's other ``words``; ``arc_words`` holds its i j k r p values."""
        a1, a2, a3 = self.axes
        p = (end[a1], end[a2], end[a3])
        if motion in (0, 10):
            self.arc_not_allowed = False
            if self.first:
                self.current = [start[a1], start[a2], start[a3]]
                self._straight_entry(src, k, ln, words, motion, p, end, col)
            else:
                self._straight(src, k, ln, words, motion, p, end, col)
            return
        if self.arc_not_allowed:
            raise ExprError(col, "the move just after G40 is an arc", "a straight move after G40 (as LinuxCNC)")
        if "p" in arc_words and arc_words["p"] != 1.0:
            raise ExprError(col, "a multi-turn arc (P) with cutter compensation is not supported",
                            "P1 or no P while G41 / G42 is on")
        turn = 1 if motion == 30 else -1
        if self.first:
            self.current = [start[a1], start[a2], start[a3]]
            self._arc_entry(src, k, ln, words, motion, turn, p, end, arc_words, col)
        else:
            self._arc(src, k, ln, words, motion, turn, p, end, arc_words, col)

    def _inside(self, turn):
        return (self.side == LEFT and turn > 0) or (self.side == RIGHT and turn < 0)

    def _straight_entry(self, src, k, ln, words, motion, p, end, col):
        cx, cy, _ = self.current
        r = self.radius
        if math.hypot(p[0] - cx, p[1] - cy) <= r:
            raise ExprError(col, f"cutter compensation entry move is not longer than the tool radius {r:g}",
                            "an entry move longer than the tool radius (as LinuxCNC)")
        alpha = math.atan2(p[1] - cy, p[0] - cx) + (math.pi / 2 if self.side == LEFT else -math.pi / 2)
        ex_, ey_ = p[0] + r * math.cos(alpha), p[1] + r * math.sin(alpha)
        self.endpoint = (cx, cy)
        self._enqueue(src, k, ln, words, motion, (ex_, ey_, p[2]), end, (math.cos(alpha), math.sin(alpha)))
        self.first = False
        self.current = [ex_, ey_, p[2]]
        self.programmed = list(p)

    def _straight(self, src, k, ln, words, motion, p, end, col):
        cx, cy, cz = self.current
        opx, opy, _ = self.programmed
        r = self.radius
        px, py, pz = p
        if px == opx and py == opy:  # no motion in the plane
            self._enqueue(src, k, ln, words, motion, (cx, cy, pz), end)
            self.current = [cx, cy, pz]
            self.programmed = list(p)
            return
        small = TOLERANCE_CONCAVE_CORNER
        theta = math.atan2(cy - opy, cx - opx)
        alpha = math.atan2(py - opy, px - opx)
        if self.side == LEFT:
            if theta < alpha:
                theta += 2 * math.pi
            beta = theta - alpha - math.pi / 2
            gamma = math.pi / 2
        else:
            if alpha < theta:
                alpha += 2 * math.pi
            beta = alpha - theta - math.pi / 2
            gamma = -math.pi / 2
        end_x, end_y = px + r * math.cos(alpha + gamma), py + r * math.sin(alpha + gamma)
        mid_x, mid_y = opx + r * math.cos(alpha + gamma), opy + r * math.sin(alpha + gamma)
        front = next((h for h in self.queue if h.kind is not None), None)
        front_arc = front is not None and front.kind in (20, 30)
        concave = beta < -small or beta > math.pi + small or (
            beta > math.pi - small and front_arc
            and ((self.side == RIGHT and front.turn > 0) or (self.side == LEFT and front.turn < 0)))
        if not concave and beta > small:  # convex: an arc about the corner (a traverse under G0)
            self._move_endpoint_and_flush(cx, cy, col)
            if motion == 10:
                self._enqueue(src, k, ln, words, 20 if self.side == LEFT else 30, (mid_x, mid_y, cz), end,
                              centre=(opx, opy), turn=-1 if self.side == LEFT else 1)
            else:
                self._enqueue(src, k, ln, words, 0, (mid_x, mid_y, cz), end)
            words = []
            self._dequeue()
            self.endpoint = (mid_x, mid_y)
        elif concave:
            if not front_arc:  # line -> line: back along the previous offset line
                halfcorner = (beta + math.pi) / 2
                if halfcorner == 0.0:
                    raise ExprError(col, "a zero-degree inside corner with cutter compensation",
                                    "a corner the tool can enter")
                retreat = r / math.tan(halfcorner)
                mx, my = cx + retreat * math.cos(theta + gamma), cy + retreat * math.sin(theta + gamma)
            else:  # arc -> line: where the previous (compensated) arc meets the offset line
                c1, c2 = front.centre
                oldrad = math.hypot(c2 - front.end[self.axes[1]], c1 - front.end[self.axes[0]])
                base = math.atan2(py - opy, px - opx)
                th = base + math.pi / 2 if front.turn > 0 else base - math.pi / 2
                phi = math.atan2(c2 - opy, c1 - opx)
                inside = self._inside(front.turn)
                uncomp = oldrad + r if inside else oldrad - r
                d = uncomp * math.cos(th - phi)
                ell = (d - r if inside else d + r) / oldrad
                if ell > 1.0 or ell < -1.0:
                    raise ExprError(col, "arc to straight motion makes a corner the compensated tool cannot "
                                    "fit in without gouging", "a tool radius that fits the corner")
                if inside:
                    ang = (-math.acos(ell) if front.turn > 0 else math.acos(ell)) + th + math.pi
                else:
                    ang = (math.acos(ell) if front.turn > 0 else -math.acos(ell)) + th + math.pi
                mx, my = c1 + oldrad * math.cos(ang), c2 + oldrad * math.sin(ang)
            self._move_endpoint_and_flush(mx, my, col)
        else:  # collinear, or a tangent arc -> line
            self._dequeue()
            self.endpoint = (cx, cy)
        self._enqueue(src, k, ln, words, motion, (end_x, end_y, pz), end, (px - opx, py - opy))
        self.current = [end_x, end_y, pz]
        self.programmed = list(p)

    def _centre(self, motion, start, p, arc_words, col):
        """Centre of the programmed arc from ``start`` to ``p`` (plane coordinates): I J K or R."""
        a1, a2, _ = self.axes
        ex = self.ex
        if "r" in arc_words:
            radius = arc_words["r"]
            if p[0] == start[0] and p[1] == start[1]:
                raise ExprError(col, "R-form arc whose end point is its start point", "I J K for a full circle")
            abs_r = abs(radius)
            mx, my = (p[0] + start[0]) / 2, (p[1] + start[1]) / 2
            half = math.hypot(mx - p[0], my - p[1])
            tol = 0.00005 * (1.0 if not ex.metric else 25.4)
            if half - abs_r > tol:
                raise ExprError(col, f"arc radius R{radius:g} is too small to reach the end point",
                                f"|R| >= {half:.4f}")
            if half / abs_r > 1 - 1e-12:
                half = abs_r
            sign = -1.0 if (motion == 20) == (radius > 0) else 1.0
            theta = math.atan2(p[1] - start[1], p[0] - start[0]) + sign * math.pi / 2
            offset = abs_r * math.cos(math.asin(half / abs_r))
            return mx + offset * math.cos(theta), my + offset * math.sin(theta)
        o1 = arc_words.get(_CENTRE_LETTERS[a1], 0.0)
        o2 = arc_words.get(_CENTRE_LETTERS[a2], 0.0)
        if ex.arc_absolute:
            return o1, o2
        return start[0] + o1, start[1] + o2

    def _check_fits(self, turn, arc_radius, col):
        if arc_radius <= self.radius and self._inside(turn):
            raise ExprError(col, f"tool radius {self.radius:g} is not less than the arc radius {arc_radius:.4f} "
                            "with cutter compensation", "a tool that fits inside the arc")

    def _arc_entry(self, src, k, ln, words, motion, turn, p, end, arc_words, col):
        cx, cy, _ = self.current
        r = self.radius
        if math.hypot(p[0] - cx, p[1] - cy) <= r:
            raise ExprError(col, f"the radius of the cutter compensation entry arc is not greater than the "
                            f"tool radius {r:g}", "an entry arc longer than the tool radius")
        if "r" in arc_words:
            self._check_fits(turn, abs(arc_words["r"]), col)
        centre_x, centre_y = self._centre(motion, (cx, cy), p, arc_words, col)
        if "r" not in arc_words:
            self._check_fits(turn, math.hypot(centre_x - cx, centre_y - cy), col)
        if self._inside(turn):
            gamma = math.atan2(centre_y - p[1], centre_x - p[0])
        else:
            gamma = math.atan2(p[1] - centre_y, p[0] - centre_x)
        self.first = False
        self.programmed = list(p)
        end_x, end_y = p[0] + r * math.cos(gamma), p[1] + r * math.sin(gamma)
        b_len = math.hypot(cy - end_y, cx - end_x) / 2.0
        ab_ang = math.atan2(centre_y - end_y, centre_x - end_x)
        a_ang = math.atan2(cy - end_y, cx - end_x) - ab_ang
        if abs(math.cos(a_ang)) < TOLERANCE_EQUAL:
            raise ExprError(col, "tool radius not less than the arc radius with cutter compensation",
                            "a tool that fits the entry arc")
        c_len = b_len / math.cos(a_ang)
        centre_x, centre_y = end_x + c_len * math.cos(ab_ang), end_y + c_len * math.sin(ab_ang)
        sweep = find_turn(cx, cy, centre_x, centre_y, turn, end_x, end_y)
        self._enqueue(src, k, ln, words, motion, (end_x, end_y, p[2]), end, centre=(centre_x, centre_y),
                      turn=turn, sweep=sweep)
        self.current = [end_x, end_y, p[2]]

    def _arc(self, src, k, ln, words, motion, turn, p, end, arc_words, col):
        cx, cy, cz = self.current
        opx, opy, _ = self.programmed
        r = self.radius
        small = TOLERANCE_CONCAVE_CORNER
        centre_x, centre_y = self._centre(motion, (opx, opy), p, arc_words, col)
        arc_radius = math.hypot(centre_x - p[0], centre_y - p[1])
        theta = math.atan2(cy - opy, cx - opx)
        theta = theta - math.pi / 2 if self.side == LEFT else theta + math.pi / 2
        delta = math.atan2(centre_y - opy, centre_x - opx)
        alpha = delta - math.pi / 2 if motion == 30 else delta + math.pi / 2
        beta = theta - alpha if self.side == LEFT else alpha - theta
        if beta > 1.5 * math.pi:
            beta -= 2 * math.pi
        elif beta < -math.pi / 2:
            beta += 2 * math.pi
        inside = self._inside(turn)
        if inside:
            gamma = math.atan2(centre_y - p[1], centre_x - p[0])
            self._check_fits(turn, arc_radius, col)
        else:
            gamma = math.atan2(p[1] - centre_y, p[0] - centre_x)
            delta += math.pi
        new_x, new_y = p[0] + r * math.cos(gamma), p[1] + r * math.sin(gamma)
        sweep = find_turn(opx, opy, centre_x, centre_y, turn, p[0], p[1])
        if beta < -small or beta > math.pi + small or (abs(beta - math.pi) < small and not inside):  # concave
            front = next((h for h in self.queue if h.kind is not None), None)
            if front is None or front.kind not in (20, 30):  # line -> arc
                cyy = arc_radius * math.sin(beta - math.pi / 2)
                if inside:
                    dist = arc_radius - r
                    ell = (cyy + r) / dist
                    self._gouge_check(ell, col)
                    ang = theta + math.asin(ell) if turn > 0 else theta - math.asin(ell)
                else:
                    dist = arc_radius + r
                    ell = (cyy - r) / dist
                    self._gouge_check(ell, col)
                    ang = theta + math.pi - math.asin(ell) if turn > 0 else theta + math.pi + math.asin(ell)
                mx, my = centre_x + dist * math.cos(ang), centre_y + dist * math.sin(ang)
            else:  # arc -> arc
                p1, p2 = front.centre
                oldrad = math.hypot(p2 - front.end[self.axes[1]], p1 - front.end[self.axes[0]])
                newrad = arc_radius - r if inside else arc_radius + r
                arc_cc = math.hypot(p2 - centre_y, p1 - centre_x)
                if oldrad == 0 or arc_cc == 0:
                    raise ExprError(col, "arc to arc motion with cutter compensation where the arcs have the same "
                                    "centre", "arcs LinuxCNC's compensation can join")
                a = (oldrad ** 2 + arc_cc ** 2 - newrad ** 2) / (2 * oldrad * arc_cc)
                if a > 1.0 or a < -1.0:
                    raise ExprError(col, "arc to arc motion makes a corner the compensated tool cannot fit in "
                                    "without gouging", "a tool radius that fits the corner")
                pullback = math.acos(a)
                cc_dir = math.atan2(centre_y - p2, centre_x - p1)
                if self._inside(front.turn):
                    d = cc_dir + pullback if turn > 0 else cc_dir - pullback
                else:
                    d = cc_dir - pullback if turn > 0 else cc_dir + pullback
                mx, my = p1 + oldrad * math.cos(d), p2 + oldrad * math.sin(d)
            self._move_endpoint_and_flush(mx, my, col)
        elif beta > small:  # convex: an arc about the corner first
            mid_x, mid_y = opx + r * math.cos(delta), opy + r * math.sin(delta)
            self._dequeue()
            corner = 20 if self.side == LEFT else 30
            self._enqueue(src, k, ln, words, corner, (mid_x, mid_y, cz), end, centre=(opx, opy),
                          turn=-1 if self.side == LEFT else 1)
            words = []
            self._dequeue()
            self.endpoint = (mid_x, mid_y)
        else:  # tangent
            self._dequeue()
            self.endpoint = (cx, cy)
        self._enqueue(src, k, ln, words, motion, (new_x, new_y, p[2]), end, centre=(centre_x, centre_y),
                      turn=turn, sweep=sweep)
        self.programmed = list(p)
        self.current = [new_x, new_y, p[2]]

    @staticmethod
    def _gouge_check(ell, col):
        if ell > 1.0 or ell < -1.0:
            raise ExprError(col, "arc move in a concave corner cannot be reached by the tool without gouging "
                            "(cutter compensation)", "a tool radius that fits the corner")
