"""Cutter radius compensation G40-G42 (gcode.cutter_comp): known answers by hand, and (where LinuxCNC's
rs274 is installed) the same motion as ``rs274 -g`` on entry moves, convex and concave corners between
lines and arcs, G0 under compensation, Z-only moves, both planes, and rs274's refusals at its line."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.errors import GCodeError
from cncmotion.gcode import ToolTable, parse_text
from cncmotion.gcode.cutter_comp import find_turn

from gcode_helpers import RS274, assert_reads_as_rs274, run_rs274

SQUARE_INSIDE = """G21 G17 G90
G0 X-10 Y-10 Z5
F300
G41.1 D4
G1 X0 Y0
G1 Z-1
G1 X20 Y0
G1 X20 Y20
G1 X0 Y20
G1 X0 Y0
G40
G0 X-10 Y-10
M2
"""

PROGRAMS = {
    "square_inside": SQUARE_INSIDE,
    "square_outside_g0_corner": """G21 G17 G90
G0 X-10 Y-10 Z5
F300
G42.1 D4
G1 X0 Y0
G1 Z-1
G1 X20 Y0 F400
G1 X20 Y20
G0 X0 Y20
G1 X0 Y0
G40
G0 X-10 Y-10
M2
""",
    "lines_and_arcs": """G21 G17 G90
G0 X-10 Y0 Z5
F300
G41.1 D2
G1 X0 Y0
G1 X10 Y0
G3 X20 Y10 R10
G2 X30 Y20 R10
G1 X30 Y30
G3 X20 Y40 I-10 J0
G1 X0 Y40
G2 X-10 Y30 I0 J-10
G1 X-10 Y10
G3 X0 Y20 I10 J0
G1 X10 Y20
G1 X5 Y10
G2 X15 Y10 I5 J0
G40
G0 X-20 Y-20
M2
""",
    "concave_arcs": """G21 G17 G90
G0 X0 Y-10 Z0
F300
G42.1 D3
G1 X0 Y0
G2 X20 Y0 R10
G1 X20 Y-20
G2 X40 Y-20 I10 J0
G3 X60 Y-20 I10 J0
G1 X60 Y10
G3 X80 Y10 R10
G1 X80 Y-30
G40
G1 X100 Y-40
M2
""",
    "held_blocks_and_end": """G21 G17 G90
G0 X0 Y-10 Z0
F300
G41.1 D3
G1 X0 Y0
G1 X10 Y0
G4 P1
M3 S1000
G1 X10 Y10 F100
M2
""",
    "arc_entry_inch_tool_table": """G20 G17 G90
G0 X1 Y0 Z0
F30
G41 D2
G3 X0 Y1 I-1 J0
G1 X-1 Y1
G2 X-2 Y2 R1
G1 Z-.1
G1 X-2 Y3
G40
G0 X0 Y0
M2
""",
    "full_circle_helix": """G21 G17 G90
G0 X50 Y50 Z0
F250
G41 D1
G3 X70 Y50 Z-1 I10 J0
F2000
G3 I-20
G3 X50 Y50 Z1 I-10 J0
G40
M2
""",
    "xz_plane": """G21 G18 G90
G0 X20 Z5 Y0
F100
G42.1 D2
G1 X10 Z0
G1 X10 Z-20
G2 X20 Z-30 R10
G1 X20 Z-40
G1 X30 Z-40
G40
G0 X40 Z10
M2
""",
}

# rs274's refusals: (program, line, fragment of ours)
REFUSED = {
    "entry_too_short": ("G21 G17\nG0 X0 Y0 Z0\nF300\nG41.1 D10\nG1 X3 Y0\nG40\nM2\n", 5,
                        "entry move is not longer than the tool radius"),
    "gouging_corner": ("G21 G17\nG0 X0 Y-10 Z0\nF300\nG41.1 D10\nG1 X0 Y0\nG1 X10 Y0\nG1 X10 Y2\nG1 X0 Y2\nG40\nM2\n", 8,
                       "concave corner cannot be reached by the tool without gouging"),
    "tool_larger_than_arc": ("G21 G17\nG0 X0 Y-10 Z0\nF300\nG41.1 D10\nG1 X0 Y0\nG3 X0 Y0 I3 J0\nG40\nM2\n", 6,
                             "is not less than the arc radius"),
}

TOOLS = ToolTable({1: {"d": 0.125 * 25.4, "z": 0.511 * 25.4}, 2: {"d": 0.0625 * 25.4, "z": 0.1 * 25.4}})


def test_inside_square_by_hand():
    """Left of a CCW square with r = 2: the entry line ends one radius left of (0, 0) across its own direction
    (-1.4142, 1.4142), so the first corner is convex: an arc about (0, 0) to (0, 2); the other corners are
    concave, the offset edges cut back to the inner square (18, 2), (18, 18), (2, 18); the last edge ends at (2, 0)."""
    p = parse_text(SQUARE_INSIDE, "t.ngc")
    r2 = np.sqrt(2.0)
    np.testing.assert_allclose(p.end[p.motion == 1][:, :3], [[-r2, r2, 5], [-r2, r2, -1], [18, 2, -1], [18, 18, -1],
                                                             [2, 18, -1], [2, 0, -1]], atol=1e-9)
    arc = np.flatnonzero(p.motion == 2)
    assert len(arc) == 1
    np.testing.assert_allclose(p.end[arc[0], :2], [0, 2], atol=1e-9)
    np.testing.assert_allclose(p.arc_center[arc[0], :2], [0, 0], atol=1e-9)


def test_outside_corners_are_arcs_about_the_programmed_corners():
    """Right of a CCW square (outside) with r = 2: G3 arcs of radius 2 about (20, 0) and (0, 20); the corner at
    (20, 20) is entered by a G0, which has no arc traverse: a straight traverse replaces the arc (as rs274)."""
    p = parse_text(PROGRAMS["square_outside_g0_corner"], "t.ngc")
    arcs = np.flatnonzero(p.motion == 3)
    np.testing.assert_allclose(p.arc_center[arcs][:, :2], [[20, 0], [0, 20]], atol=1e-9)
    for b in arcs:
        start, end, centre = p.end[b - 1, :2], p.end[b, :2], p.arc_center[b, :2]
        assert np.hypot(*(start - centre)) == pytest.approx(2.0) and np.hypot(*(end - centre)) == pytest.approx(2.0)


def test_find_turn_signs_and_full_turns():
    assert find_turn(1, 0, 0, 0, 1, 0, 1) == pytest.approx(np.pi / 2)
    assert find_turn(1, 0, 0, 0, -1, 0, 1) == pytest.approx(-3 * np.pi / 2)
    assert find_turn(1, 0, 0, 0, 1, 1, 0) == pytest.approx(2 * np.pi)
    assert find_turn(1, 0, 0, 0, 2, 0, 1) == pytest.approx(np.pi / 2 + 2 * np.pi)


def test_radius_zero_tool_moves_on_the_programmed_path():
    text = "G21 G17\nG0 X0 Y0\nF100\nG41\nG1 X10 Y0\nG1 X10 Y10\nG40\nM2\n"
    p = parse_text(text, "t.ngc")
    np.testing.assert_allclose(p.end[p.motion == 1][:, :2], [[10, 0], [10, 10]])


@pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")
@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_same_motion_as_rs274(name, tmp_path):
    assert_reads_as_rs274(PROGRAMS[name], tmp_path / f"{name}.ngc", tool_table=_sample_tools())


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_refused_where_rs274_refuses(name, tmp_path):
    text, line, fragment = REFUSED[name]
    with pytest.raises(GCodeError) as info:
        parse_text(text, "t.ngc")
    assert info.value.line == line and fragment in str(info.value), str(info.value)
    if RS274 is not None:
        path = tmp_path / f"{name}.ngc"
        path.write_text(text)
        calls, other = run_rs274(path)
        assert not any(n == "PROGRAM_END" for n, _ in calls) and other.strip(), other
        assert f"\n{text.splitlines()[line - 1]}" in "\n" + other or str(line) in other, other


def _sample_tools():
    from test_gcode_linuxcnc_set import RS274_MM_PER_TOOL_UNIT, RS274_TOOL_TABLE
    if RS274_TOOL_TABLE.exists():
        return ToolTable.read(RS274_TOOL_TABLE, mm_per_unit=RS274_MM_PER_TOOL_UNIT)
    return TOOLS
