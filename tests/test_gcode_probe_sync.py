"""Probing G38.2-G38.5 (gcode.probe), spindle-synchronized G33 (gcode.spindle_sync) and the cutter-compensation
cases of LinuxCNC's shipped useful-subroutines.ngc (a compensated arc of zero radius, a tool change just after
G40): known answers by hand, and (where LinuxCNC's rs274 is installed) the same motion as ``rs274 -g``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cncmotion.gcode import ToolTable, parse_text

from gcode_helpers import RS274, assert_error_at, assert_reads_as_rs274, run_rs274

PROBE_OFFSETS = """G21 F100
G10 L2 P2 X10 Y20 Z30
G55
G92 X1
G1 X5 Y5 Z5
G38.2 Z-5 X6
G91 G1 X1
G90 G38.3 Z0
Z1
G1 X[#5061 + 1] Y[#5421] Z[#5063 + #5070]
M2
"""

PROBE_INCH_ROTARY = """G20 F10
G1 X1 Y1 Z1
G38.4 Z0 A5
G91 G1 X1
G90 G38.5 Z0.5
G38.2 X1 Y1 Z0.5
M2
"""

THREAD = """G20 S400 M3
F20
G0 X0.3 Z0.8
G1 X0.118
G33 Z0.1 K0.05
G33 X0.218 Z0 K[SQRT[2] * 0.05]
G1 X0.3 Z0.8
G21 S500
G33 Z-10 K1.5
G1 X0
M2
"""

COMP_EXACT_RADIUS = """G20 G17 G90
T1 M6
F60
G0 X0.0625 Y0.0625 Z0.01
G41 G0 X0 Y0.0625
G3 X0 Y0.0625 I0 J-0.0625 Z-0.05
G3 X0 Y0.0625 I0 J-0.0625
G0 Z0.01
G40
T1 M6
G0 Z0.02
G0 X1
G41 G0 X1.0625 Y0.0625
G1 X2
G40
G0 Z0.03
M2
"""

PROGRAMS = {"probe_offsets": PROBE_OFFSETS, "probe_inch_rotary": PROBE_INCH_ROTARY, "thread": THREAD,
            "comp_exact_radius": COMP_EXACT_RADIUS}


def _tools():
    from test_gcode_linuxcnc_set import RS274_MM_PER_TOOL_UNIT, RS274_TOOL_TABLE
    if RS274_TOOL_TABLE.exists():
        return ToolTable.read(RS274_TOOL_TABLE, mm_per_unit=RS274_MM_PER_TOOL_UNIT)
    return ToolTable({1: {"z": 0.511 * 25.4, "d": 0.125 * RS274_MM_PER_TOOL_UNIT}})


def _program(text):
    return parse_text(text, "t.ngc", tool_table=_tools())


@pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")
@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_same_motion_as_rs274(name, tmp_path):
    assert_reads_as_rs274(PROGRAMS[name], tmp_path / f"{name}.ngc", tool_table=_tools())


def _program_xyz(p):
    off = p.extra.get("work_offset")
    return p.end[:, :3] - (off[:, :3] if off is not None else 0.0)


def test_probe_moves_to_the_point_then_backs_off_towards_the_start():
    p = _program(PROBE_OFFSETS)
    probe = p.extra["probe"]
    xyz = _program_xyz(p)
    first = int(np.flatnonzero(probe == 1)[0])
    assert probe[first + 1] == 2 and p.motion[first] == 1 and p.motion[first + 1] == 1
    np.testing.assert_allclose(xyz[first], [6, 5, -5])  # the full move: the trip is unknown offline
    back = xyz[first + 1] - xyz[first]
    start = xyz[first - 1]
    assert np.linalg.norm(back) == pytest.approx(0.254)
    np.testing.assert_allclose(back / 0.254, (start - xyz[first]) / np.linalg.norm(start - xyz[first]))
    assert p.feed[first] == p.feed[first + 1] == 100
    # the incremental move after it starts at the backed-off point
    np.testing.assert_allclose(xyz[first + 2], xyz[first + 1] + [1, 0, 0])


def test_probe_parameters_read_the_programmed_point_and_not_tripped():
    p = _program(PROBE_OFFSETS)
    xyz = _program_xyz(p)
    last = xyz[p.motion >= 0][-1]
    # G1 X[#5061 + 1] Y[#5421] Z[#5063 + #5070] after G38.3 Z0 and a modal probe Z1 from Z ~0.25
    assert last[0] == pytest.approx(xyz[p.extra["probe"] == 1][-1][0] + 1)
    assert last[1] == pytest.approx(5.0)
    assert last[2] == pytest.approx(1.0)  # #5063 = 1 (the last probe's point), #5070 = 0


def test_probe_back_off_is_a_hundredth_inch_under_g20_and_not_after_a_zero_length_probe():
    p = _program(PROBE_INCH_ROTARY)
    probe = p.extra["probe"]
    xyz = p.end[:, :3]
    first = int(np.flatnonzero(probe == 1)[0])
    assert np.linalg.norm(xyz[first + 1] - xyz[first]) == pytest.approx(0.254)
    assert p.end[first, 3] == 5  # A moves with the probe
    assert (probe == 1).sum() == 3 and (probe == 2).sum() == 3


def test_g33_feed_is_spindle_speed_times_pitch_and_f_comes_back():
    p = _program(THREAD)
    pitch = p.extra["spindle_pitch_mm"]
    synced = np.flatnonzero(pitch > 0)
    assert len(synced) == 3
    np.testing.assert_allclose(pitch[synced], [0.05 * 25.4, math.sqrt(2) * 0.05 * 25.4, 1.5])
    np.testing.assert_allclose(p.feed[synced], [400 * 0.05 * 25.4, 400 * math.sqrt(2) * 0.05 * 25.4, 500 * 1.5])
    feeds = p.feed[(p.motion == 1) & (pitch == 0)]
    # F20 in effect again, read in the units of the move (inch/min, then mm/min after G21, as rs274)
    np.testing.assert_allclose(feeds, [20 * 25.4, 20 * 25.4, 20])
    assert (p.motion[synced] == 1).all()


def test_zero_radius_compensated_arc_is_a_straight_plunge_and_m6_after_g40_keeps_the_tool_where_it_is():
    p = _program(COMP_EXACT_RADIUS)
    moving = p.motion >= 0
    xyz = p.end[moving, :3] / 25.4
    kinds = p.motion[moving].tolist()
    # the helical arcs about (0, 0) with the tool's own radius: plunges straight down Z at the centre
    assert kinds[2:4] == [1, 1]
    np.testing.assert_allclose(xyz[2], [0, 0, -0.05], atol=1e-12)
    np.testing.assert_allclose(xyz[3], [0, 0, -0.05], atol=1e-12)
    # G40, then T1 M6, then G0 Z0.02: LinuxCNC reads back the compensated point (0, 0), not (0, 0.0625)
    np.testing.assert_allclose(xyz[5], [0, 0, 0.02], atol=1e-12)
    # G40 and no tool change: the next Z move goes back to the programmed point (as LinuxCNC)
    np.testing.assert_allclose(xyz[-1], [2, 0.0625, 0.03], atol=1e-12)


@pytest.mark.parametrize("text, line, col, fragment", [
    ("G21\nG38.2 Z-5\n", 2, 1, "G38.2 with a zero feed rate"),
    ("G21 F100\nG38.3\n", 2, 1, "G38.3 without an axis word"),
    ("G21 G93\nG38.2 Z-5 F100\n", 2, 1, "G38.2 in inverse time feed mode"),
    ("G21 F100\nG41.1 D1\nG0 X5\nG38.4 Z-5\n", 4, 1, "G38.4 with cutter radius compensation on"),
    ("G21 S100 M3\nG33 Z-5\n", 2, 1, "G33 without a K word"),
    ("G21 S100 M3\nG33 Z-5 K1\nZ-6\n", 3, 1, "G33 without a K word"),
    ("G21 S100 M3\nG33 Z-5 K1 F10\n", 2, 12, "F word in a G33 block"),
    ("G21 S100\nG33 Z-5 K1\n", 2, 1, "G33 with the spindle not turning"),
    ("G21 S100 M3\nG33 Z-5 K0\n", 2, 9, "G33 with K0"),
    ("G21 S100 M3\nG33\n", 2, 1, "G33 without an axis word"),
])
def test_bad_probe_and_g33_blocks_name_file_line_column(text, line, col, fragment):
    assert_error_at(text, line, col, fragment)


@pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")
@pytest.mark.parametrize("text", [
    "G21\nG38.2 Z-5\nM2\n", "G21 F100\nG38.3\nM2\n", "G21 G93\nG38.2 Z-5 F100\nM2\n",
    "G21 S100 M3\nG33 Z-5\nM2\n", "G21 S100 M3\nG33 Z-5 K1 F10\nM2\n", "G21 S100\nG33 Z-5 K1\nM2\n",
])
def test_rs274_refuses_them_too(text, tmp_path):
    path = tmp_path / "bad.ngc"
    path.write_text(text)
    calls, other = run_rs274(path)
    assert not any(n == "PROGRAM_END" for n, _ in calls) and other.strip(), other


@pytest.mark.parametrize("text, axes", [
    ("G21 G17 F100\nG5.1 X1 Y1 I1 J0\nM2\n", ["x", "y"]),
    ("G21 F100\nG0 Z5\nG38.2 Z-5\nG0 Z5\nM2\n", ["z"]),
    ("G21 S100 M3\nG33 Z-5 K1\nM2\n", ["z"]),
])
def test_expanded_moves_name_only_the_axes_the_program_moves(text, axes):
    # (a B word on a machine without B is refused by convert: the moves cncmotion writes must not add one)
    assert sorted(parse_text(text, "t.ngc").axis_first) == axes
