"""The TOPP-RA wrapper of benchmarks/bench_optimality.py on cases with a known answer (skipped without toppra).

* one straight block from rest to rest: the trapezoid (or, too short to reach the speed, the triangle) of
  vmax, amax and the feed;
* two collinear blocks of different feeds, planned by the pipeline (one chain: cncmotion passes the tangent
  junction): accelerate to F1, slow to F2 before the junction, go on at F2, stop;
* the feed limit holds at every gridpoint and is reached where it binds; a corner that cncmotion stops at is
  a rest of TOPP-RA's too;
* the jerk-scaled machine and the generated CAM program.

Times are motion times of the planned motion, never wall time.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("toppra")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_optimality as bo  # noqa: E402

from cncmotion.gcode import parse_text  # noqa: E402
from cncmotion.blocks.segment import motion_blocks  # noqa: E402
from cncmotion.machine import load_machine  # noqa: E402
from cncmotion.pipeline import plan_motion  # noqa: E402

DISCRETIZATION = 1e-4       # TOPP-RA's own error (constant path acceleration per interval) on these grids


def line_chain(length, direction, n=2001):
    """A straight chain of ``length`` along the joint-space ``direction`` per unit of s."""
    s = np.linspace(0.0, length, n)
    direction = np.asarray(direction, dtype=float)
    return s, s[:, None] * direction, np.tile(direction, (n, 1)), np.zeros((n, direction.size))


def trapezoid_time(length, v, a):
    """Rest-to-rest time over ``length`` at speed at most v and acceleration at most a."""
    if length >= v * v / a:
        return length / v + v / a
    return 2.0 * np.sqrt(length / a)


@pytest.mark.parametrize("length, feed, expected", [
    (10.0, 10.0, trapezoid_time(10.0, 10.0, 300.0)),      # feed-limited cruise
    (10.0, 50.0, trapezoid_time(10.0, 20.0, 300.0)),      # the joint's vmax below the feed
    (0.2, 50.0, trapezoid_time(0.2, 20.0, 300.0)),        # too short to reach either: a triangle
])
def test_one_straight_block_is_the_trapezoid(length, feed, expected):
    s, q, js, jss = line_chain(length, [1.0, 0.0])
    vlim = np.tile([20.0, 20.0], (s.size, 1))
    out = bo.toppra_chain(s, q, js, jss, vlim, np.full(s.size, feed), np.array([300.0, 300.0]))
    assert out.time_s == pytest.approx(expected, rel=DISCRETIZATION)
    assert out.sd[0] == 0.0 and out.sd[-1] == pytest.approx(0.0, abs=1e-6)


def test_diagonal_block_limited_by_the_slower_joint():
    """Along (1, 2) per mm of s the second joint reaches its vmax (20) at s' = 10 and its amax (300) at 150."""
    s, q, js, jss = line_chain(10.0, [1.0, 2.0])
    vlim = np.tile([20.0, 20.0], (s.size, 1))
    out = bo.toppra_chain(s, q, js, jss, vlim, np.full(s.size, np.inf), np.array([300.0, 300.0]))
    assert out.time_s == pytest.approx(trapezoid_time(10.0, 10.0, 150.0), rel=DISCRETIZATION)


def test_feed_limit_holds_at_every_gridpoint_and_binds():
    s, q, js, jss = line_chain(10.0, [1.0, 0.0])
    feed = np.where(s < 5.0, 15.0, 4.0)
    vlim = np.tile([20.0, 20.0], (s.size, 1))
    out = bo.toppra_chain(s, q, js, jss, vlim, feed, np.array([300.0, 300.0]))
    assert np.all(out.sd <= feed * (1 + 1e-9))
    assert out.sd[s < 5.0].max() == pytest.approx(15.0, rel=1e-6)     # reached: without the limit, 20
    assert out.sd[s >= 5.0].max() == pytest.approx(4.0, rel=1e-6)
    assert np.all(np.abs(out.sd[:, None] * js) <= 20.0 * (1 + 1e-9))


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def plan(machine, text, name="t.ngc"):
    program = parse_text(text, name)
    traj = plan_motion(program, machine, "linear")
    blocks = motion_blocks(program, machine)
    return traj, blocks


def test_two_blocks_of_different_feeds_through_the_pipeline(machine):
    """X 10 mm at F1200 (20 mm/s, X's vmax) then 10 mm at F300 (5 mm/s), amax 300: one chain."""
    traj, blocks = plan(machine, "G90 G94 G0 X0 Y0 Z0 A0 C0\nG1 X10 F1200\nX20 F300\nM2\n")
    grid = bo.block_grid(traj, blocks, machine)
    rest = bo.stream_rests(traj, blocks, machine)
    assert rest.tolist() == [True, False]              # cncmotion passes the tangent junction
    assert grid.jet_mismatch()[0] < 1e-9                  # straight: J_s is the joints' difference quotient
    np.testing.assert_allclose(grid.feed, [20.0, 5.0])
    f1, f2, a = 20.0, 5.0, 300.0
    expected = (f1 / a + (10.0 - f1 ** 2 / (2 * a) - (f1 ** 2 - f2 ** 2) / (2 * a)) / f1 + (f1 - f2) / a
                + (10.0 - f2 ** 2 / (2 * a)) / f2 + f2 / a)
    kept = []
    result = bo.toppra_time(grid, rest, blocks, machine, keep=lambda c, sol: kept.append(sol))
    assert result.chains == 1 and not result.failed
    assert result.time_s == pytest.approx(expected, rel=DISCRETIZATION)
    second = kept[0].s >= 10.0                        # the junction and after: the lower feed
    assert np.all(kept[0].sd[second] <= 5.0 * (1 + 1e-9))
    assert traj.duration_s > result.time_s             # cncmotion's jerk-limited plan takes longer


def test_a_corner_cncmotion_stops_at_is_a_rest(machine):
    """A 90 degree corner of a linear path: two rest-to-rest problems, each a trapezoid at the feed."""
    traj, blocks = plan(machine, "G90 G94 G0 X0 Y0 Z0 A0 C0\nG1 X10 F600\nY10\nM2\n")
    rest = bo.stream_rests(traj, blocks, machine)
    assert rest.tolist() == [True, True]
    result = bo.toppra_time(bo.block_grid(traj, blocks, machine), rest, blocks, machine)
    assert result.chains == 2
    assert result.time_s == pytest.approx(2 * trapezoid_time(10.0, 10.0, 300.0), rel=DISCRETIZATION)


def test_jets_agree_with_the_joints_on_a_tcp_path(machine):
    """Under TCP the joints curve: J_s from the path's jets against the joints' differences over s (second
    order in the grid spacing), and the mismatch falls about fourfold when the grid is halved."""
    traj, blocks = plan(machine, "G90 G94 G0 X0 Y0 Z20 A0 C0\nM428\nG1 X20 Y5 A-30 C60 F300\nM429\nM2\n")
    coarse = bo.block_grid(traj, blocks, machine, 0.02).jet_mismatch()[0]
    fine = bo.block_grid(traj, blocks, machine, 0.01).jet_mismatch()[0]
    assert 0 < fine < 1e-3
    assert fine < 0.4 * coarse


def test_points_within_rounding_of_each_other_are_one():
    """Two pieces of length 1: a point 1e-17 past the one before goes; before a piece's end, the one before the
    end goes instead, and each piece keeps its first and last point."""
    piece = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    ds = np.array([0.0, 0.5, 1e-17, 0.5, 0.0, 0.5, 0.5, 1e-17])
    keep = bo._distinct_points(piece, ds, np.array([1.0, 1.0]))
    assert keep.tolist() == [True, True, False, True, True, True, False, True]


def test_jerk_scaled_machine(tmp_path):
    base = load_machine(str(bo.MACHINE))
    scaled, path = bo.scaled_machine(bo.MACHINE, jerk_scale=100.0, directory=str(tmp_path))
    assert Path(path).parent == tmp_path
    np.testing.assert_allclose(scaled.jmax, 100.0 * base.jmax)
    np.testing.assert_allclose(scaled.amax, base.amax)
    np.testing.assert_allclose(scaled.vmax, base.vmax)
    assert Path(scaled.notes["gcode"]["tool_table_path"]).is_file()


def test_cam_program_has_short_blocks_between_mm_blocks(machine):
    text = bo.cam_blocks_program(seed=5, n_points=60)
    assert text == bo.cam_blocks_program(seed=5, n_points=60)
    assert text != bo.cam_blocks_program(seed=6, n_points=60)
    blocks = motion_blocks(parse_text(text, "cam.ngc"), machine)
    feed = blocks.motion == 1
    length = np.linalg.norm(blocks.end[feed, :3] - blocks.start[feed, :3], axis=1)[1:]   # after the plunge
    tiny = length < 0.05
    assert 10 <= tiny.sum() <= 40
    assert np.all((length[tiny] > 0.004) & (length[tiny] < 0.0101))
    assert np.all((length[~tiny] > 0.99) & (length[~tiny] < 4.01))
    assert not machine.limit_violations(blocks.end_joints).any()
