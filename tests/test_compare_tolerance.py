"""Deviations from the programmed path against the tolerance in effect: compare's table and convert --report."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import cli

from cncmotion.compare import EXACT_PATH_FLOOR, format_table, tolerance_ratios, trajectory_path_deviation
from cncmotion.gcode import parse_text
from cncmotion.blocks.segment import motion_blocks
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion



def run(args):
    return CliRunner().invoke(cli, args, catch_exceptions=False)

CORNERS = """G21 G90 G94 G64 P0.05 F600
M428
G0 X0 Y0 Z5 A0 C0
G1 Z0
G1 X10 Y0
G1 X20 Y2
G1 X30 Y3 C5
G1 X40 Y5 C10
G1 X50 Y5.5 C12 A-2
M429
M2
"""


def test_ratios_take_each_samples_block_tolerance_and_name_the_line():
    tip = np.array([0.001, 0.004, 0.002, 0.0])
    axis = np.array([0.0, 0.01, 0.05, 0.0])
    block = np.array([0, 1, 2, 2])
    out = tolerance_ratios(tip, axis, block, tolerance_mm=np.array([0.01, 0.002, 0.01]),
                           tolerance_deg=np.array([0.1, 0.1, 0.0]), line=np.array([7, 8, 9]))
    assert out["tip_tolerance_ratio"] == pytest.approx(2.0) and out["tip_worst_line"] == 8
    assert out["tip_tolerance_mm"] == 0.002
    # a 0 tolerance (G61) is the reference's resolution: a real departure shows as a huge ratio
    assert out["axis_tolerance_ratio"] == pytest.approx(0.05 / EXACT_PATH_FLOOR) and out["axis_worst_line"] == 9


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def test_blended_linear_motion_keeps_the_tip_within_the_tolerance(machine):
    """Under G64 P0.05 the corners are blended: the tip leaves the programmed polyline, by at most the tolerance;
    under G61 it stays on it to rounding."""
    program = parse_text(CORNERS)
    blocks = motion_blocks(program, machine)
    traj = plan_motion(program, machine, "linear")
    dev = trajectory_path_deviation(blocks, machine, traj.joints, traj.block)
    assert 0.1 < dev["tip_tolerance_ratio"] <= 1.0
    assert dev["tip_dev_max_mm"] <= 0.05
    assert dev["tip_worst_line"] in {4, 5, 6, 7, 8}
    exact = parse_text(CORNERS.replace("G64 P0.05", "G61"))
    traj = plan_motion(exact, machine, "linear")
    dev = trajectory_path_deviation(motion_blocks(exact, machine), machine, traj.joints, traj.block)
    assert dev["tip_dev_max_mm"] < 1e-6 and dev["tip_tolerance_ratio"] < 1.0
    # axis-linear motion leaves the great circle by itself where A and C both turn (the last block)
    assert dev["axis_dev_max_deg"] >= 0.0 and np.isfinite(dev["axis_tolerance_ratio"])


def test_compare_and_convert_report_the_ratios(tmp_path):
    program = tmp_path / "corners.ngc"
    program.write_text(CORNERS)
    report = tmp_path / "cmp.json"
    r = run(["compare", str(program), "-m", "xyzac-trt", "-i", "linear", "--json", str(report)])
    assert r.exit_code == 0, r.output
    assert "tip deviation/tolerance max" in r.output and "tool-axis deviation/tolerance max" in r.output
    column = json.loads(report.read_text())["columns"]["linear"]
    assert 0.1 < column["tip_tolerance_ratio"] <= 1.0 and column["tip_worst_line"] in {4, 5, 6, 7, 8}
    rep = tmp_path / "conv.json"
    r = run(["convert", str(program), "-m", "xyzac-trt", "-o", str(tmp_path / "s.txt"), "--report", str(rep), "-q"])
    assert r.exit_code == 0, r.output
    dev = json.loads(rep.read_text())["path_deviation"]
    assert dev["tip_tolerance_ratio"] == pytest.approx(column["tip_tolerance_ratio"], rel=1e-9)
    assert dev["axis_worst_line"] == column["axis_worst_line"]
    text = format_table({"linear": column}, ["x"], ["mm"])
    assert "  at line" in text
