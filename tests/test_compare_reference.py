"""compare's reference: arcs measured against the programmed arc, junction jumps by one-sided
extrapolation, and the per-block account of time lost against the programmed time."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cncmotion.commands.compare import ProgramReference, compare_program
from cncmotion.block_time import block_time_account, programmed_block_time_s, slowest_blocks
from cncmotion.compare import junction_jumps
from cncmotion.gcode import parse_text
from cncmotion.blocks.segment import motion_blocks
from cncmotion.machine import load_machine
from cncmotion.nearest_path import nearest_path_distance
from cncmotion.reference_path import ARC_SAGITTA_MM

T = 1e-3
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BOAT = ("/usr/share/doc/linuxcnc/examples/sample-configs/sim/axis/vismach/5axis/table-rotary-tilting/demos/"
        "boat-xyzac.ngc")

# ------------------------------------------------------------------------------------------------
# junction jumps
# ------------------------------------------------------------------------------------------------


def test_a_velocity_jump_between_samples_shows_in_full():
    # x has slope 2 before t_J and slope 5 after, t_J a third of the way between two samples
    t = np.arange(400) * T
    t_j = 0.2 + T / 3
    x = np.where(t < t_j, 2 * t, 2 * t_j + 5 * (t - t_j))
    block = (t >= t_j).astype(int)
    jv, _ = junction_jumps(x[:, None], T, block)
    assert jv[0] == pytest.approx(3.0, rel=1e-9)


def test_an_acceleration_step_shows_in_full_and_barely_in_the_velocity():
    t = np.arange(400) * T
    t_j = 0.2 + 0.4 * T
    x = np.where(t < t_j, t, t + 20 * (t - t_j) ** 2)            # a: 0 -> 40 at t_J, v continuous
    jv, ja = junction_jumps(x[:, None], T, (t >= t_j).astype(int))
    assert ja[0] == pytest.approx(40.0, rel=1e-6)
    assert jv[0] <= 40 * T / 2 * (1 + 1e-9)                      # the bound the docstring gives


def test_a_smooth_ramp_through_a_junction_has_no_jump():
    # the boat's lines 162/163: two collinear G1 moves, v ramping at 88 mm/s^2 through the junction.
    # The old measure (spread over +-2 samples) gave 4 T a = 0.35 mm/s here.
    t = np.arange(400) * T
    x = 6.89 * t + 0.5 * 88.0 * t ** 2
    block = (t >= 0.2 + T / 2).astype(int)
    jv, ja = junction_jumps(x[:, None], T, block)
    assert jv[0] < 1e-9 and ja[0] < 1e-6
    # jerk-limited: constant jerk 3000 mm/s^3 through the junction stays within 2 jmax T^2 and 6 jmax T
    jerk = 3000.0
    y = 6.89 * t + 0.5 * 88.0 * t ** 2 + jerk * (t - 0.1) ** 3 / 6
    jv, ja = junction_jumps(y[:, None], T, block)
    assert jv[0] <= 2 * jerk * T ** 2 and ja[0] <= 6 * jerk * T
    assert jv[0] < 0.01 * 4 * T * 88.0


def test_junctions_too_near_the_ends_are_left_out_and_no_change_is_no_jump():
    x = np.cumsum(np.arange(20.0))[:, None]
    assert junction_jumps(x, T, np.r_[0, np.ones(19)])[0][0] == 0.0
    assert junction_jumps(x, T, np.zeros(20))[0][0] == 0.0


# ------------------------------------------------------------------------------------------------
# arcs in the reference
# ------------------------------------------------------------------------------------------------

ARC_TCP = ("G21 G90 G94 G17\nM428\nG0 X0 Y-5 Z0 A10 C0\nG1 X5 Y-5 F600\n"
           "G3 X10 Y0 I0 J5 A14 C20\nG2 X15 Y5 Z2 I5 J0\nG1 X20 Y5\nM429\nM2\n")
ARC_JOINT = "G21 G90 G94 G17\nG0 X0 Y-5 Z0 A10 C0\nG1 X5 Y-5 F600\nG3 X10 Y0 I0 J5 A14 C20\nG1 X20 Y0\nM2\n"


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


@pytest.mark.parametrize("text", [ARC_TCP, ARC_JOINT], ids=["tcp", "joint"])
def test_the_linear_arc_lies_on_the_reference_and_segments_map_to_blocks(machine, text):
    program = parse_text(text, "arc.ngc")
    ref = ProgramReference(program, machine)
    blocks = ref.blocks
    arcs = np.flatnonzero(np.isin(blocks.motion, (2, 3)))
    # every arc cut into many pieces, lines one; the segments of a block are contiguous and in order
    counts = np.bincount(ref.segment_block, minlength=blocks.n)
    assert np.all(counts[arcs] > 50) and np.all(np.delete(counts, arcs) == 1)
    assert np.all(np.diff(ref.segment_block) >= 0)
    assert ref.key_tip_mm.shape[0] == ref.segment_block.size + 1 == ref.key_axis.shape[0]
    assert ref.sagitta_mm == ARC_SAGITTA_MM
    report, _ = compare_program(program, machine, ["linear"])
    col = report["columns"]["linear"]
    # the linear interpolator runs on the programmed arc: deviation is the reference's own sagitta at most
    assert col["tip_dev_max_mm"] <= 2 * ARC_SAGITTA_MM
    assert col["axis_dev_max_deg"] < 1e-3
    # the chord polyline of the block end points (the old reference) is off by the arc's sagitta (0.73 mm
    # for the quarter circle of radius 5 in the XY plane)
    ends = np.r_[0, np.flatnonzero(np.diff(ref.segment_block)) + 1, ref.segment_block.size]
    chord = nearest_path_distance(ref.key_tip_mm, ref.key_tip_mm[ends])
    assert np.max(chord) > 0.5


def test_a_recorded_stream_takes_its_block_from_the_dense_segments(machine):
    program = parse_text(ARC_JOINT, "arc.ngc")
    ref = ProgramReference(program, machine)
    report, streams = compare_program(program, machine, ["linear"])
    traj = streams["linear"]
    with_blocks = report["columns"]["linear"]
    without = ref.metrics(traj.joints, traj.period_s, None)
    assert without["tip_dev_max_mm"] == pytest.approx(with_blocks["tip_dev_max_mm"])
    # the nearest segment's block is the block: the arc's many segments do not make junctions of their own
    assert max(without["junction_v_jump"]) < 1.0


# ------------------------------------------------------------------------------------------------
# time account
# ------------------------------------------------------------------------------------------------

def test_programmed_time_per_block(machine):
    text = ("G21 G90 G94 G17\nG0 X1 Y0\nG1 X7 F360\nG3 X17 Y0 I5 J0\nG4 P0.5\nG1 C90 F1800\n"
            "G93 G1 X21 F30\nM2\n")
    blocks = motion_blocks(parse_text(text, "t.ngc"), machine)
    got = programmed_block_time_s(blocks)
    assert np.isnan(got[0])                                   # the rapid has no programmed feed
    assert got[1] == pytest.approx(1.0)                       # 6 mm at 6 mm/s
    assert got[2] == pytest.approx(5 * np.pi / 6)             # the half circle's length, not its chord
    assert got[3] == pytest.approx(90 / 30 + 0.5)             # rotary-only: 90 deg at 30 deg/s, the dwell before
    assert got[4] == pytest.approx(2.0)                       # G93 F30: 1/30 min


def test_time_account_and_slowest_blocks():
    programmed = np.array([np.nan, 1.0, 0.5, 0.2])
    block = np.repeat(np.arange(4), [3, 1000, 900, 700])
    acc = block_time_account(programmed, block, T, np.array([10, 11, 12, 13]))
    assert acc["planned_s"] == pytest.approx([0.003, 1.0, 0.9, 0.7])
    assert acc["lost_s"][0] is None and acc["lost_s"][1:] == pytest.approx([0.0, 0.4, 0.5])
    assert acc["lost_total_s"] == pytest.approx(0.9) and acc["programmed_total_s"] == pytest.approx(1.7)
    assert [row[0] for row in slowest_blocks(acc, 2)] == [13, 12]
    json.dumps(acc, allow_nan=False)


def _cli(*args, cwd):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-m", "cncmotion", *args], capture_output=True, text=True, env=env,
                          cwd=cwd)


def test_convert_report_and_compare_json_hold_the_account(tmp_path):
    prog = tmp_path / "p.ngc"
    prog.write_text(ARC_JOINT)
    r = _cli("convert", str(prog), "-m", "xyzac-trt", "-f", "csv", "-o", "o.csv", "--report", "r.json", "-q",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "r.json").read_text())["block_time"]
    assert rep["line"] == [2, 3, 4, 5]
    assert rep["planned_total_s"] >= rep["programmed_total_s"] > 0
    r = _cli("compare", str(prog), "-m", "xyzac-trt", "-i", "linear", "--json", "c.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "slowest blocks (linear)" in r.stdout
    col = json.loads((tmp_path / "c.json").read_text())["columns"]["linear"]["block_time"]
    assert col["planned_s"] == pytest.approx(rep["planned_s"])
    assert len(col["lost_s"]) == 4


@pytest.mark.skipif(not os.path.exists(BOAT), reason="LinuxCNC's boat demo is not installed")
def test_boat_arc_reference_is_within_its_sagitta(machine):
    from cncmotion.gcode import parse_file
    program = parse_file(BOAT)
    ref = ProgramReference(program, machine)
    arcs = np.flatnonzero(np.isin(ref.blocks.motion, (2, 3)))
    assert arcs.size and np.all(np.bincount(ref.segment_block)[arcs] > 100)


def test_the_tree_search_finds_the_segment_past_a_cluster_of_tiny_blocks(monkeypatch):
    # samples on a long segment whose nearest dense points all belong to a cluster of tiny segments 0.01 mm
    # away (the boat's 0.007 mm G93 blocks next to a pass over them)
    import cncmotion.nearest_path as nearest
    monkeypatch.setattr(nearest, "DENSE_POINTS", 450)
    zig = np.stack((5.025 + 0.0005 * np.cos(np.arange(100)), 0.01 + 0.0005 * np.sin(np.arange(100)),
                    np.zeros(100)), axis=1)
    vertices = np.vstack(([[0, 0, 0], [10, 0, 0], [10, 1, 0], [5.025, 1, 0], [5.025, 0.0105, 0]], zig))
    samples = np.stack((np.linspace(4.9, 5.15, 251), np.zeros(251), np.zeros(251)), axis=1)
    d, s = nearest.nearest_path_distance(samples, vertices, return_segment=True)
    assert np.max(d) < 1e-12 and np.all(s == 0)


def test_the_arc_point_budget_raises_the_stated_tolerance(machine, monkeypatch):
    import cncmotion.reference_path as reference
    blocks = motion_blocks(parse_text(ARC_TCP, "arc.ngc"), machine)
    monkeypatch.setattr(reference, "ARC_POINTS_MAX", 40)
    tip, _, segment_block, sagitta = reference.reference_path(blocks, machine)
    assert sagitta > ARC_SAGITTA_MM and segment_block.size < 60
    # the quarter circle G3 X10 Y0 I0 J5 from (5, -5): centre (5, 0), radius 5; its pieces' middles lie within
    # the tolerance stated
    ends = tip[np.r_[segment_block == 2, False] | np.r_[False, segment_block == 2]]
    mid = 0.5 * (ends[:-1] + ends[1:])
    assert np.allclose(np.hypot(ends[:, 0] - 5, ends[:, 1]), 5, atol=1e-9)
    assert np.max(5 - np.hypot(mid[:, 0] - 5, mid[:, 1])) <= sagitta * (1 + 1e-9)
