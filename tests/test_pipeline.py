"""plan_motion end to end: limits measured by finite differences, rests, block ends, G93, dwell, determinism."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cncmotion.errors import CncMotionError, KinematicsError, MotionError
from cncmotion.gcode import parse_text
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw.plan import TOLERANCE, ratio_components

NCFILES = Path(__file__).resolve().parents[2] / "shared" / "ncfiles"
IMPELLER = NCFILES / "linuxcnc_impeller-7bl-xyzac.ngc"


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def assert_within_limits(traj, machine):
    v, a, j = ratio_components(traj.joints, traj.period_s, machine.vmax, machine.amax, machine.jmax)
    assert v.max() <= 1 + TOLERANCE, v
    assert a.max() <= 1 + TOLERANCE, a
    assert j.max() <= 1 + TOLERANCE, j


def assert_rest_at_ends(traj):
    # from and to rest: the first and last steps are those of a jerk-limited start (j T^3 / 6, ~1e-6 mm)
    d = np.abs(np.diff(traj.joints, axis=0))
    assert d[0].max() < 1e-5 and d[-1].max() < 1e-5
    assert d[:3].max() < 1e-4 and d[-3:].max() < 1e-4


def plan(text, machine, **kw):
    return plan_motion(parse_text(text, "test.ngc"), machine, **kw)


SQUARE = """G21 G90 G94
G0 X10 Y5 Z2
G1 X40 Y5 F600
G1 X40 Y25 A10 C30
G2 X30 Y35 I-10 J0
G1 X10 C-20 F900
G1 Z-5 F300
G0 Z10
M2
"""


def test_square_program_limits_rest_and_final_pose(machine):
    traj = plan(SQUARE, machine)
    assert_within_limits(traj, machine)
    assert_rest_at_ends(traj)
    final = machine.program_to_joints(np.array([[10, 35, 10, 10, 0, -20]], float), False)[0]
    np.testing.assert_array_equal(traj.joints[-1], final)
    np.testing.assert_array_equal(traj.t_s, np.arange(traj.n_samples) * traj.period_s)


def test_every_block_end_is_hit_by_a_sample_at_rest(machine):
    # linear blocks meet at C0 corners: every end is an exact stop, a sample lies on it
    traj = plan(SQUARE, machine)
    prog = parse_text(SQUARE)
    ends = machine.program_to_joints(prog.end[prog.motion >= 0], False)
    for e in ends:
        dist = np.abs(traj.joints - e).max(axis=1)
        k = int(np.argmin(dist))
        assert dist[k] < 1e-9
        assert np.abs(traj.joints[min(k + 1, traj.n_samples - 1)] - traj.joints[k]).max() < 1e-5


def test_collinear_blocks_are_passed_at_the_feed(machine):
    text = "G21 G94 G1 X10 F1080\nX20\nX30\nX40\nM2\n"     # 18 mm/s
    traj = plan(text, machine)
    assert_within_limits(traj, machine)
    x = traj.joints[:, 0]
    v = np.diff(x) / traj.period_s
    for end in (10.0, 20.0, 30.0):                      # passed at full feed: samples bracket the end
        k = int(np.searchsorted(x, end))
        assert x[k - 1] < end <= x[k]
        np.testing.assert_allclose(v[k - 1], 18.0, rtol=1e-9)
    assert v.max() <= 18.0 * (1 + 1e-9)                 # no feed overshoot
    # the commanded feed is met exactly while cruising (interpolation equation, no Taylor drift)
    cruise = v[(x[1:] > 12) & (x[1:] < 28)]
    np.testing.assert_allclose(cruise, 18.0, rtol=1e-9)


def test_feed_never_exceeds_f_along_the_tip_path_and_arcs_stay_on_the_circle(machine):
    text = "G21 G94 G0 X10 Y0\nG3 X-10 Y0 I-10 J0 F300\nG3 X10 Y0 I10 J0\nM2\n"
    traj = plan(text, machine)
    assert_within_limits(traj, machine)
    xy = traj.joints[:, :2]
    moving = traj.block >= 2
    np.testing.assert_allclose(np.hypot(xy[moving, 0], xy[moving, 1]), 10.0, atol=1e-9)
    rate = np.linalg.norm(np.diff(xy[moving], axis=0), axis=1) / traj.period_s
    assert rate.max() <= 5.0 * (1 + 1e-6)
    assert rate.max() > 5.0 * (1 - 1e-3)


def test_dwell_is_held_samples(machine):
    traj = plan("G21 G94 G1 X5 F600\nG4 P0.5\nG1 X10\nM2\n", machine)
    x = traj.joints[:, 0]
    at5 = np.flatnonzero(np.abs(x - 5.0) < 1e-12)
    assert at5.size >= 500 and at5.size <= 503
    assert np.all(np.diff(at5) == 1)
    ref = plan("G21 G94 G1 X5 F600\nM1\nG1 X10\nM2\n", machine)     # the same rest, no dwell
    assert traj.n_samples - ref.n_samples == 500


def test_g93_block_takes_its_inverse_time_when_long_enough(machine):
    # 40 mm in 1/30 min = 2 s (20 mm/s would be the cap; 40/2 = 20 mm/s is exactly the X limit): use 1/15 min
    traj = plan("G21 G93 G1 X40 F15\nM2\n", machine)
    assert_within_limits(traj, machine)
    v = np.diff(traj.joints[:, 0]) / traj.period_s
    assert v.max() <= 10.0 * (1 + 1e-9)
    np.testing.assert_allclose(v[v.size // 2], 10.0, rtol=1e-9)
    # ramps make it a little longer than 4 s, never shorter
    assert 4.0 <= traj.duration_s <= 4.0 + 0.6
    short = plan("G21 G93 G1 X0.05 F6000\nM2\n", machine)
    assert any("G93" in w for w in short.warnings)


def test_rotary_only_block_feed_is_deg_per_min(machine):
    traj = plan("G21 G94 G1 C90 F600\nM2\n", machine)      # 10 deg/s
    c = np.degrees(traj.joints[:, 4])
    rate = np.diff(c) / traj.period_s
    np.testing.assert_allclose(rate.max(), 10.0, rtol=1e-6)
    assert c[-1] == 90.0


def test_rapids_use_the_rapid_joint_velocities(machine):
    traj = plan("G21 G0 X100 C90\nM2\n", machine)
    v = np.abs(np.diff(traj.joints, axis=0)) / traj.period_s
    assert np.all(v.max(axis=0) <= np.minimum(machine.rapid_vmax, machine.vmax) * (1 + 1e-9))
    assert v[:, 0].max() > 0.99 * 20.0


def test_deterministic(machine):
    a = plan(SQUARE, machine)
    b = plan(SQUARE, machine)
    assert a.joints.tobytes() == b.joints.tobytes()


def test_limits_error_names_the_line(machine):
    with pytest.raises(KinematicsError, match=r"test.ngc:2:.*joint a"):
        plan("G21 G94 F100\nG1 A80\nM2\n", machine)


def test_feed_move_without_feed_is_an_error(machine):
    with pytest.raises(CncMotionError, match=r"test.ngc:1:.*no feed rate"):
        plan("G1 X10\n", machine)


def test_tcp_switch_keeps_joints_continuous(machine):
    text = "G21 G94 G1 X5 A-20 C30 F600\nM428\nG1 X10 Y2\nM429\nG1 X0\nM2\n"
    traj = plan(text, machine)
    assert_within_limits(traj, machine)
    assert np.abs(np.diff(traj.joints, axis=0)).max() < 1.0


def final_joints(prog, machine):
    """Joints at the end of the last moving block, in the coordinates (TCP or not) of that block."""
    last = int(np.flatnonzero(prog.motion >= 0)[-1])
    return machine.program_to_joints(prog.end[last:last + 1], machine.tcp_state(prog)[last:last + 1])[0]


def _impeller_slice(n_lines):
    if not IMPELLER.exists():
        pytest.skip("../shared/ncfiles is not beside this checkout")
    lines = IMPELLER.read_text().splitlines()[:n_lines]
    return parse_text("\n".join(lines) + "\nM429\nM2\n", str(IMPELLER))


def test_impeller_slice_in_tcp_within_limits(machine):
    prog = _impeller_slice(120)
    traj = plan_motion(prog, machine)
    assert_within_limits(traj, machine)
    assert_rest_at_ends(traj)
    np.testing.assert_array_equal(traj.joints[-1], final_joints(prog, machine))
    # TCP: the tool tip of every sample lies on its programmed straight line (tip from the joints by FK)
    tip, _ = machine.kinematics.forward(traj.joints)
    np.testing.assert_allclose(tip, traj.tip_mm, atol=1e-9)
    assert any("G93" in w for w in traj.warnings)


@pytest.mark.parametrize("name", ["biarc", "subdivision"])
def test_smooth_interpolators_share_the_time_law(machine, name):
    try:
        from cncmotion.interpolate import get_interpolator
        get_interpolator(name)
    except MotionError:
        pytest.skip(f"{name} not available")
    prog = _impeller_slice(40)
    traj = plan_motion(prog, machine, interpolator=name)
    assert_within_limits(traj, machine)
    assert_rest_at_ends(traj)
    np.testing.assert_allclose(traj.joints[-1], final_joints(prog, machine), atol=1e-9)


@pytest.mark.parametrize("name", ["linear", "biarc", "subdivision"])
def test_a_program_beyond_the_tilt_range_is_refused_for_the_range(machine, name):
    """LinuxCNC's abc_tangent diagnostic turns A to 400 deg; xyzac-trt tilts A to 50 deg at most.  Every
    interpolator refuses it for A's range at line 7 (not for the inverse kinematics' wrap far beyond it), before
    anything is planned: line 7's programmed end A100 is already outside."""
    path = NCFILES / "linuxcnc_tp-abc_tangent.ngc"
    if not path.exists():
        pytest.skip("../shared/ncfiles is not beside this checkout")
    from cncmotion.errors import KinematicsError
    from cncmotion.gcode import parse_file

    with pytest.raises(KinematicsError, match=r"ngc:7:1: error: the block ends outside machine xyzac-trt's "
                                              r"range: joint a would be 100 deg, above its maximum 50 deg"):
        plan_motion(parse_file(path), machine, interpolator=name)
