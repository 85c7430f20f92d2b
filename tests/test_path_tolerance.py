"""The path tolerance held by the motion itself (issue 13): the tool axis within ``tolerance_deg`` of the
programmed orientations' great circle where a block turns far (``interpolate.great_circle``, ``linear``), the
smooth curves' tool tip within ``tolerance_mm`` of the programmed polyline between their keys, not only at them
(``interpolate.reduce``); under G61 the motion of before (axis-linear, the interpolating curve)."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.compare import trajectory_path_deviation
from cncmotion.gcode import parse_text
from cncmotion.interpolate.great_circle import axis_linear_departure, rotary_on_great_circle, slerp_axis
from cncmotion.blocks.segment import motion_blocks
from cncmotion.kinematics.rates import outer_inner
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion

# a block that turns C by 51 deg at A = -71 deg between two short ones, as the impeller's line 2914 (TCP on)
FAR_TURN = """%
G21 G90 G94 G17 G64 P0.01
M428
G0 X-12 Y-5 Z28 A-70 C-290
G1 X-12.1 Y-5.1 Z27.85 A-69.2 C-293.8 F159
G1 X-5.1 Y-12.1 Z27.74 A-71.8 C-344.5 F636
G1 X-5.7 Y-12.7 Z26.2 A-71.3 C-341.5 F159
M429
M2
%
"""

# a long block beside short ones on a bend: an interpolating curve through the keys bulges in the long block
LONG_BESIDE_SHORT = """%
G21 G90 G94 G17 G64 P0.01
M428
G0 X0 Y0 Z10 A-20 C0
G1 X0.4 Y0.05 F1200
G1 X0.8 Y0.15
G1 X1.2 Y0.3
G1 X9 Y4 A-21 C3
G1 X9.3 Y4.25
G1 X9.6 Y4.55
G1 X9.9 Y4.9
M429
M2
%
"""


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def deviation(text: str, machine, interpolator: str) -> dict:
    program = parse_text(text, filename="t.ngc")
    traj = plan_motion(program, machine, interpolator)
    return trajectory_path_deviation(motion_blocks(program, machine), machine, traj.joints, traj.block)


def test_great_circle_axis_is_on_the_arc_and_meets_the_ends(machine):
    kin = machine.kinematics
    rot0, rot1 = np.radians([[-69.2, -293.8]]), np.radians([[-71.8, -344.5]])
    o, i = outer_inner(kin)                 # rotary joint order A, C; the table's C is the outer joint
    axis = lambda r: kin.tool_axis(kin.orientation(r[:, o], r[:, i]))
    a0, a1 = axis(rot0), axis(rot1)
    w = np.linspace(0.0, 1.0, 11)
    line = rot0 + w[:, None] * (rot1 - rot0)
    rot = rotary_on_great_circle(kin, slerp_axis(np.repeat(a0, 11, 0), np.repeat(a1, 11, 0), w), line)
    np.testing.assert_allclose(rot[[0, -1]], np.vstack((rot0, rot1)), atol=1e-9)
    normal = np.cross(a0[0], a1[0])
    assert np.max(np.abs(axis(rot) @ normal)) < 1e-9 * np.linalg.norm(normal)
    # and the axis-linear motion leaves that arc by about 1.9 deg (the impeller's figure)
    assert 1.5 < np.degrees(axis_linear_departure(kin, rot0, rot1)[0]) < 2.5


@pytest.mark.parametrize("interpolator", ["linear", "biarc", "subdivision"])
def test_a_far_turning_block_keeps_the_axis_within_the_tolerance(machine, interpolator):
    dev = deviation(FAR_TURN, machine, interpolator)
    assert dev["axis_tolerance_deg"] == pytest.approx(0.1)
    assert dev["axis_tolerance_ratio"] <= 1.0, dev
    assert dev["tip_tolerance_ratio"] <= 1.0, dev


def test_under_g61_the_far_turning_block_stays_axis_linear(machine):
    """The exact path is LinuxCNC's motion: joint-linear rotaries, which leave the great circle by 1.9 deg."""
    dev = deviation(FAR_TURN.replace("G64 P0.01", "G61"), machine, "linear")
    assert dev["axis_dev_max_deg"] > 1.5


@pytest.mark.parametrize("interpolator", ["biarc", "subdivision"])
def test_a_long_block_beside_short_ones_stays_within_the_tolerance(machine, interpolator):
    dev = deviation(LONG_BESIDE_SHORT, machine, interpolator)
    assert dev["tip_tolerance_ratio"] <= 1.0, dev
    assert dev["axis_tolerance_ratio"] <= 1.0, dev


@pytest.mark.parametrize("interpolator", ["biarc", "subdivision"])
def test_the_interpolating_curve_bulges_there_under_g61(machine, interpolator):
    """The same program under G61: the curve through every key leaves the polyline by more than 0.01 mm (so the
    test above could fail)."""
    dev = deviation(LONG_BESIDE_SHORT.replace("G64 P0.01", "G61"), machine, interpolator)
    assert dev["tip_dev_max_mm"] > 0.01


def test_a_run_the_rounds_cannot_hold_takes_its_linear_motion(machine, monkeypatch):
    """No round allowed: the smooth run whose curve bulges is the last resort, its linear motion (one piece per
    block, within the tolerance by construction)."""
    from cncmotion.interpolate import reduce
    from cncmotion.interpolate.linear import LinearPath
    monkeypatch.setattr(reduce, "MAX_ROUNDS", 0)
    program = parse_text(LONG_BESIDE_SHORT, filename="t.ngc")
    traj = plan_motion(program, machine, "biarc")
    assert any(isinstance(p, LinearPath) and getattr(p, "report", {}).get("last_resort") == "linear"
               for p in traj.paths)
    dev = trajectory_path_deviation(motion_blocks(program, machine), machine, traj.joints, traj.block)
    assert dev["tip_tolerance_ratio"] <= 1.0 and dev["axis_tolerance_ratio"] <= 1.0, dev
