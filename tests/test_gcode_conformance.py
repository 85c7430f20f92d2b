"""Conformance with LinuxCNC's own interpreter: ``rs274 -g`` on the same programs must print the same
sequence of STRAIGHT_TRAVERSE / STRAIGHT_FEED / ARC_FEED end points and feeds (SET_FEED_RATE, feed
mode) that cncmotion reads, to rs274's printed precision.

rs274 here has no remap configuration, so M428/M429 (LinuxCNC's kinematics-switch remaps) are replaced
by a comment in a temporary copy; they do not move the machine.  Programs that rs274 refuses (a tool
not in its table, U V W axes, a HAL pin) are checked for the line and column of cncmotion's refusal.
"""

from __future__ import annotations

import re

import pytest

from cncmotion.errors import GCodeError
from cncmotion.gcode import parse_file

from gcode_helpers import NCFILES, PROGRAMS, RS274, assert_same_motions, program_motions, rs274_motions, run_rs274

pytestmark = pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")

_REMAPS = re.compile(r"(?im)^\s*M42[89]\b.*$")

LINUXCNC_READABLE = ["linuxcnc_impeller-7bl-xyzac.ngc", "linuxcnc_tp-abc_tangent.ngc",
                     "linuxcnc_xyzac_switchkins_test_1.ngc", "linuxcnc_xyzac_switchkins_test_2.ngc",
                     "linuxcnc_xyzac_switchkins_test_3.ngc"]

# program, line, column, words of the message: where cncmotion refuses a program rs274 refuses too
LINUXCNC_REFUSED = [
    ("linuxcnc_bridgemill-5axisgui.ngc", 16, 13, "tool 100 is not in the tool table"),
    ("linuxcnc_cone-bc.ngc", 34, 8, "U V W axes are not supported"),
    ("linuxcnc_motion-logger-g1.ngc", 2, 22, "U V W axes are not supported"),
    ("linuxcnc_xyzab-tdr-demo.ngc", 10, 15, "#<_hal[xyzab_tdr_kins.x-rot-point]> is not defined"),
]


def _compare(path, tmp_path):
    copy = tmp_path / path.name
    copy.write_text(_REMAPS.sub("(M428/M429 remap removed for rs274)", path.read_text()))
    calls, messages = run_rs274(copy)
    theirs = rs274_motions(calls)
    assert theirs, f"rs274 printed no motion for {path.name}: {messages}"
    assert any(name == "PROGRAM_END" for name, _ in calls), f"rs274 stopped early: {messages}"
    ours = program_motions(parse_file(path))
    assert_same_motions(ours, theirs)
    return ours


@pytest.mark.parametrize("name", LINUXCNC_READABLE)
def test_linuxcnc_programs_match_rs274(name, tmp_path):
    path = NCFILES / name
    if not path.exists():
        pytest.skip("../shared/ncfiles is absent")
    ours = _compare(path, tmp_path)
    if name.startswith("linuxcnc_impeller"):
        assert len(ours) > 4000 and all(m[3] for m in ours if m[0] != "T")  # G93 throughout


@pytest.mark.parametrize("path", sorted(PROGRAMS.glob("*.ngc")), ids=lambda p: p.name)
def test_project_programs_match_rs274(path, tmp_path):
    ours = _compare(path, tmp_path)
    if path.name == "square-ac.ngc":
        assert {m[0] for m in ours} == {"T", "F", "A"}


def test_arcs_units_and_modes_match_rs274(tmp_path):
    """A program made to cover what the real ones do not: G18/G19 arcs, R both signs, P turns, G20,
    G91, G90.1, inverse time on arcs, modal blocks without a G word."""
    text = """G21 G90 G17
G0 X10 Y0 Z5 A10 C-400
G93 G1 X20 F2
G94 F300
G2 X0 Y10 I-10 J5 P2
G3 X-10 Y0 R10
G2 X0 Y10 R-10
G18 G2 X0 Z15 I0 K5
G19 G3 Y0 Z10 J-5 K-2.5
G17 G91 G1 X1 Y1 C-10
X1 A5
G90 G90.1 G3 X-2 Y1 I0 J1
G91.1 G20 G0 X1 Y1 Z1
G1 X2 F10
G93 G2 X2 Y2 I0 J.5 F5
G94 G21 G0 X0 Y0 Z0 A0 C0
M30
"""
    (tmp_path / "src").mkdir()
    path = tmp_path / "src" / "cover.ngc"
    path.write_text(text)
    ours = _compare(path, tmp_path)
    kinds = [m[0] for m in ours]
    assert (kinds.count("A"), kinds.count("F"), kinds.count("T")) == (7, 4, 3)


@pytest.mark.parametrize("name, line, col, fragment", LINUXCNC_REFUSED)
def test_programs_rs274_refuses_are_refused_at_the_right_place(name, line, col, fragment):
    path = NCFILES / name
    if not path.exists():
        pytest.skip("../shared/ncfiles is absent")
    with pytest.raises(GCodeError) as info:
        parse_file(path)
    e = info.value
    assert (e.line, e.col) == (line, col), str(e)
    assert fragment in str(e)
    # the refused text really is at that place in the file
    text = path.read_text().splitlines()[line - 1]
    assert text[col - 1] in "#gGuUwW", text
