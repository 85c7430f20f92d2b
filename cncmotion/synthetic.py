"""Synthetic part programs for robustness sweeps and tests: short G1 blocks as a CAM post writes for finishing.

``short_block_program(machine, seed, tcp=..., feed=...)`` gives ``n_blocks`` moves of 0.3-3 mm in X with small
Y and Z steps, tilt steps of +-2 deg and turns of -1..4 deg, starting 30 deg away from the pole (on the side
the tilt's limits leave room for), with the machine's own TCP switch around them when ``tcp``.  The same seed
gives the same program.  ``tiny_block_text`` gives only sub-grid blocks (issue 11); ``cam_block_text`` mm blocks
with sub-0.01 mm ones between them along a smooth curve, as CAM finishing output (issue 13); ``printer_text`` a
3-D printer's layers of XY perimeters and infill (issue 11's 2159-line program).
"""

from __future__ import annotations

import numpy as np

from .gcode import parse_text


def short_block_program(machine, seed: int, *, tcp: bool, feed: float, n_blocks: int = 20):
    """A parsed ``Program`` of short random blocks for ``machine`` (a loaded ``Machine``)."""
    tilt_axis, turn_axis, tilt, lines, tail = _frame(machine, tcp, feed, "short_block_program")
    rng = np.random.default_rng(seed)
    p = np.array([0, 0, 20.0, tilt, 0.0])
    for _ in range(n_blocks):
        p = p + [rng.uniform(0.3, 3), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-2, 2), rng.uniform(-1, 4)]
        lines.append("X%.4f Y%.4f Z%.4f %s%.4f %s%.4f" % (p[0], p[1], p[2], tilt_axis, p[3], turn_axis, p[4]))
    lines += tail
    name = f"{machine.name}-{seed}-{'tcp' if tcp else 'joints'}-F{feed:g}.ngc"
    return parse_text("\n".join(lines) + "\n", name)


def tiny_block_text(machine, seed: int, *, n_blocks: int, feed: float, tcp: bool = False, shape: str = "random",
                    step_mm: tuple[float, float] = (0.001, 0.05), rotary_step_deg: float = 0.02,
                    lines: tuple[int, int] | None = None) -> str:
    """Program text of ``n_blocks`` G1 blocks of random X Y Z length in ``step_mm`` (what a CAM post writes on
    a finishing pass, at the scale that stresses a planner: every block shorter than the planning grid), from a
    start 30 deg away from the pole, with the machine's TCP switch around them when ``tcp``.

    ``shape``: ``random``: each block in a random direction with rotary steps of at most ``rotary_step_deg``,
    so nearly every junction is a corner and every block a stop; ``line``: the blocks follow one straight line
    of the joint space back and forth over 10 mm (the rotary joints turning 0.2 and 0.5 deg per mm with it),
    so they are passed at speed and the machine stops only where the line turns back.  Both stay within 5 mm
    (and 5 deg) of the start.

    ``lines`` (first, last), without TCP: only the blocks at those source lines of the full program, after the
    header with its G0 going to where the block before the first ends instead: a few blocks that move as the
    full program does there (the blocks keep their lines' text; their own line numbers start after the header)."""
    tilt_axis, turn_axis, tilt, head, tail = _frame(machine, tcp, feed, "tiny_block_text")
    rng = np.random.default_rng(seed)
    length = rng.uniform(step_mm[0], step_mm[1], size=n_blocks)
    fold = lambda w, half: np.abs(np.mod(w - half, 4 * half) - 2 * half) - half   # a triangle wave in +-half
    if shape == "line":
        w = fold(np.cumsum(length), 5.0)
        xyz = w[:, None] * (np.array([1.0, 0.5, 0.2]) / np.linalg.norm([1.0, 0.5, 0.2]))
        rot = w[:, None] * np.array([0.2, 0.5])
    elif shape == "random":
        direction = rng.normal(size=(n_blocks, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        # the free random walk folded into +-5 mm: steps keep their length except where one crosses a fold
        xyz = fold(np.cumsum(direction * length[:, None], axis=0), 5.0)
        rot = fold(np.cumsum(rng.uniform(-rotary_step_deg, rotary_step_deg, size=(n_blocks, 2)), axis=0), 5.0)
    else:
        raise ValueError(f"shape must be 'random' or 'line' (got {shape!r})")
    table = np.column_stack((xyz + [0.0, 0.0, 20.0], rot + [tilt, 0.0]))
    # the line's blocks with 9 decimals: rounded to 4, a 0.001 mm block's direction would be off by up to 10 %,
    # a corner the linear interpolator must stop at
    d = 9 if shape == "line" else 4
    words = lambda row: (f"X{row[0]:.{d}f} Y{row[1]:.{d}f} Z{row[2]:.{d}f} "     # noqa: E731
                         f"{tilt_axis}{row[3]:.{d}f} {turn_axis}{row[4]:.{d}f}")
    if lines is not None:
        first = int(lines[0]) - len(head) - 1             # block index of source line lines[0]
        last = int(lines[1]) - len(head) - 1
        if tcp or not (1 <= first <= last < n_blocks):
            raise ValueError(f"lines must name blocks 2..{n_blocks} of a program without TCP, first <= last "
                             f"(got {lines}, tcp={tcp})")
        head = [head[0], "G0 " + words(table[first - 1])] + head[2:]
        table = table[first:last + 1]
    return "\n".join(head + [words(row) for row in table.tolist()] + tail) + "\n"


def cam_block_text(machine, seed: int, *, n_blocks: int = 400, feed: float = 600.0, tcp: bool = True,
                   long_mm: tuple[float, float] = (2.0, 4.0), tiny_mm: tuple[float, float] = (0.002, 0.009),
                   decimals: int = 3) -> str:
    """Program text of ``n_blocks`` G1 blocks as a CAM post writes a finishing pass (LinuxCNC's boat demo,
    Hermle output): steps of ``long_mm`` along a smooth space curve, each followed by 0-3 steps of ``tiny_mm``
    (what the post leaves where it splits a move), coordinates rounded to ``decimals`` like the post's, so the
    tiny blocks' directions are mostly rounding.  The curve is a helix-like loop of radius 40 mm at arc length
    s mm (x = 40 sin(s/40), y = 40 (1 - cos(s/40)), z = 20 + 3 sin(s/40)), the tilt swinging 5 deg about the
    start and the turn 0.3 deg per mm; TCP on around the blocks when ``tcp``.  The same seed gives the same
    program; a block whose X Y Z rounding makes those of the one before is left out (it would be a
    rotary-only move, fed in deg/min)."""
    tilt_axis, turn_axis, tilt, head, tail = _frame(machine, tcp, feed, "cam_block_text")
    rng = np.random.default_rng(seed)
    steps = []
    while len(steps) < n_blocks:
        steps.append(rng.uniform(*long_mm))
        steps.extend(rng.uniform(*tiny_mm, size=int(rng.integers(0, 4))))
    s = np.cumsum(steps[:n_blocks])
    table = np.column_stack((40.0 * np.sin(s / 40.0), 40.0 * (1.0 - np.cos(s / 40.0)), 20.0 + 3.0 * np.sin(s / 40.0),
                             tilt + 5.0 * np.sin(s / 80.0), 0.3 * s))
    lines, last = [], None
    for x, y, z, a, c in np.round(table, decimals).tolist():
        xyz = f"X{x:.{decimals}f} Y{y:.{decimals}f} Z{z:.{decimals}f}"
        if xyz != last:
            lines.append(f"{xyz} {tilt_axis}{a:.{decimals}f} {turn_axis}{c:.{decimals}f}")
        last = xyz
    return "\n".join(head + lines + tail) + "\n"


def printer_text(seed: int = 1, *, n_lines: int = 2159, half_width_mm: float = 10.0, corner_mm: float = 3.0,
                 layer_mm: float = 0.2, infill_spacing_mm: float = 1.2, step_mm: tuple[float, float] = (0.05, 2.0),
                 feeds: tuple[float, float, float] = (1800.0, 2400.0, 3600.0)) -> str:
    """Program text of exactly ``n_lines`` lines as a slicer writes a 3-D print (no TCP, no rotary words, the
    extruder left out: cncmotion has no E axis): per layer a comment, a G0 layer step in Z (``layer_mm``), then two
    perimeters of a rounded square (half width ``half_width_mm``, corner radius ``corner_mm``; the outer at
    ``feeds[0]``, the inner 0.45 mm in at ``feeds[1]`` mm/min) and a zigzag infill at +-45 deg alternating per layer
    (lines ``infill_spacing_mm`` apart, ``feeds[2]``), G0 travel between them.  Every G1 is a block of ``step_mm``
    (0.05-2 mm; at most 0.6 mm on the corner arcs, so a perimeter turns by at most about 11 deg a block, except
    where the zigzag turns back); coordinates with 3 decimals, a block whose rounding repeats the point before is
    left out.  The last layer ends where the lines run out, then M2.  The same seed gives the same program."""
    rng = np.random.default_rng(seed)
    lo, hi = step_mm
    head = ["(3-D print: perimeters and infill, generated by cncmotion.synthetic.printer_text)", "G21 G90 G94 G17",
            f"G0 X0 Y0 Z{5 * layer_mm + 1:.3f}"]
    body: list[str] = []
    budget = n_lines - len(head) - 1
    last = [None]

    def blocks(points, feed):
        first = True
        for x, y in np.round(points, 3).tolist():
            xy = f"X{x:.3f} Y{y:.3f}"
            if xy == last[0]:
                continue
            body.append(f"G1 {xy} F{feed:g}" if first else xy)
            first, last[0] = False, xy

    def travel(x, y):
        xy = f"X{x:.3f} Y{y:.3f}"
        body.append(f"G0 {xy}")
        last[0] = xy

    layer = 0
    while len(body) < budget:
        layer += 1
        z = layer * layer_mm
        body += [f"(layer {layer}, z = {z:.3f})", f"G0 Z{z:.3f}"]
        for inset, feed in ((0.0, feeds[0]), (0.45, feeds[1])):
            loop = _rounded_square_walk(half_width_mm - inset, max(corner_mm - inset, 0.5), rng, lo, hi)
            travel(*loop[0])
            blocks(loop[1:], feed)
        zigzag = _zigzag_walk(half_width_mm - 0.9 - corner_mm * (1 - np.sqrt(0.5)), infill_spacing_mm,
                              45.0 if layer % 2 else -45.0, rng, lo, hi)
        travel(*zigzag[0])
        blocks(zigzag[1:], feeds[2])
    return "\n".join(head + body[:budget] + ["M2"]) + "\n"


def _steps(length: float, rng, lo: float, hi: float) -> np.ndarray:
    """Fractions (k,) in (0, 1] of a stretch of ``length`` cut into random steps of lo..hi (the last one fitted)."""
    cuts = np.cumsum(rng.uniform(lo, hi, size=int(length / lo) + 2))
    cuts = cuts[cuts < length - lo]
    return np.append(cuts, length) / length


def _rounded_square_walk(half: float, radius: float, rng, lo: float, hi: float) -> np.ndarray:
    """(k, 2) points of a closed walk around a square of half width ``half`` with corners of ``radius``,
    counter-clockwise from the middle of its right side: sides in steps of lo..hi, arcs of lo..min(hi, 0.6)."""
    straight = half - radius
    points = [np.array([[half, 0.0]])]
    for quarter in range(4):
        angle = quarter * np.pi / 2
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        # the side from (half, 0) or (half, -straight) up to (half, straight), then the arc about (straight, straight)
        side_start = 0.0 if quarter == 0 else -straight
        f = _steps(straight - side_start, rng, lo, hi)
        side = np.column_stack((np.full(f.size, half), side_start + f * (straight - side_start)))
        f = _steps(radius * np.pi / 2, rng, lo, min(hi, 0.6))
        phi = f * np.pi / 2
        arc = np.column_stack((straight + radius * np.cos(phi), straight + radius * np.sin(phi)))
        points += [side @ rot.T, arc @ rot.T]
    f = _steps(straight, rng, lo, hi)                     # back to the start along the right side
    points.append(np.column_stack((np.full(f.size, half), -straight + f * straight)))
    return np.vstack(points)


def _zigzag_walk(half: float, spacing: float, angle_deg: float, rng, lo: float, hi: float) -> np.ndarray:
    """(k, 2) points of an infill zigzag over the square of half width ``half``: lines at ``angle_deg`` (to X),
    ``spacing`` apart, each cut into steps of lo..hi, joined end to end by a straight connecting block."""
    d = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    normal = np.array([-d[1], d[0]])
    reach = half * (abs(normal[0]) + abs(normal[1]))
    points = []
    for k, offset in enumerate(np.arange(-reach + spacing / 2, reach, spacing)):
        # the line offset * normal + t d inside |x|, |y| <= half (slab intersection)
        base = offset * normal
        with np.errstate(divide="ignore"):
            t0 = np.max(np.minimum((-half - base) / d, (half - base) / d))
            t1 = np.min(np.maximum((-half - base) / d, (half - base) / d))
        if t1 - t0 < 2 * lo:
            continue
        f = _steps(t1 - t0, rng, lo, hi)
        t = t0 + np.concatenate(([0.0], f)) * (t1 - t0)
        line = base + t[:, None] * d
        points.append(line if k % 2 == 0 else line[::-1])
    return np.vstack(points)


def _frame(machine, tcp: bool, feed: float, caller: str):
    """(tilt axis letter, turn axis letter, start tilt deg, head lines, tail lines) of a synthetic program: a
    start 30 deg from the pole (on the side the tilt's limits leave room for), the machine's TCP switch around
    the blocks when ``tcp``, and the feed."""
    rotary = [name.upper() for name, is_rotary in zip(machine.joint_names, machine.rotary) if is_rotary]
    if len(rotary) != 2:
        raise ValueError(f"machine {machine.name} has {len(rotary)} rotary joints; {caller} needs 2")
    tilt_axis, turn_axis = rotary
    tilt_index = [i for i, r in enumerate(machine.rotary) if r][0]
    tilt = -30.0 if np.degrees(machine.pos_max[tilt_index]) < 60.0 else 30.0
    on = machine.tcp_on_codes[0] + (" H0" if machine.tcp_on_codes[0].startswith("G43") else "")
    head = ["G21 G90 G94 G17", f"G0 X0 Y0 Z20 {tilt_axis}{tilt:g} {turn_axis}0"] + ([on] if tcp else [])
    head.append(f"G1 F{feed:g}")
    return tilt_axis, turn_axis, tilt, head, ([machine.tcp_off_codes[0]] if tcp else []) + ["M2"]
