"""The exact inverse kinematics along sampled paths near the pole: a branch is followed from path to path and
across the chunks and restarts of the time law, never re-chosen between two samples.

Where the interpolated tool axis passes near the pole of C, outside the pole zone, the branch of Eq. (1)
that stays continuous turns C by about 180 deg and arrives at the next keys with (C + 180, -A) instead of
the programmed (C, A) on an A/C head.  The next run (after a corner) must go on from there: it used to be
seeded by its programmed key joints and jumped back (Table 4.1: 'joint a jumps by -56.809 deg').  And a
pole zone, whose outer angle is interpolated between the samples around it, must not be cut by a batch.
"""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.biarc import build_biarc
from cncmotion.machine import load_machine, shipped_machines
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw import measure
from cncmotion.timelaw.plan import TOLERANCE, ratio_components

# A joint program on the thesis head: a rapid to A = 20 (linear, no IK), then a feed move through A = 0 with
# C almost still (the smooth orientation passes about 1.6 deg from the pole, outside its 0.02 deg zone: the
# exact IK turns C by about 180 deg), then a corner in the tip path (Y turns back): a second run.
SEAM_PROGRAM = """G21 G90 G94
G0 X0 Y0 Z0 A20 C0
G1 F600 Y10 A-20 C6
Y0 A-25 C6
M2
"""


@pytest.fixture(scope="module")
def thesis():
    return load_machine("thesis-ac-head")


@pytest.mark.parametrize("interpolator", ["biarc", "subdivision"])
def test_a_run_after_a_pass_near_the_pole_continues_its_branch(thesis, interpolator):
    traj = plan_motion(parse_text(SEAM_PROGRAM, "seam.ngc"), thesis, interpolator)
    ia, ic = thesis.joint_names.index("a"), thesis.joint_names.index("c")
    runs = np.unique(traj.path_index)
    assert runs.size == 3                                         # the rapid and two feed runs
    # within every limit: no jump at the seam between the two feed runs (it was -40 deg of A)
    v, a, j = ratio_components(traj.joints, thesis.period_s, thesis.vmax, thesis.amax, thesis.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + TOLERANCE
    seam = int(np.flatnonzero(traj.path_index == runs[2])[0])
    assert np.abs(traj.joints[seam] - traj.joints[seam - 1]).max() < 1e-4       # at rest after the corner
    # the first feed run turned C by about 180 deg around the pole and arrived on the other branch of the
    # programmed key (A = -20, C = 6): A = +20, C = 186 (or -174); the second run stays on it to its end
    key = np.degrees(traj.joints[seam - 1, [ia, ic]])
    assert key[0] == pytest.approx(20.0, abs=1e-6)
    assert np.cos(np.radians(key[1] - 186.0)) == pytest.approx(1.0, abs=1e-12)
    assert np.degrees(traj.joints[-1, ia]) == pytest.approx(25.0, abs=1e-6)
    # exact IK: the joints realize the interpolated tool axis everywhere (the path stays out of the pole zone)
    kin = thesis.kinematics
    feed = traj.path_index != runs[0]                              # the rapid starts at the pole (A = 0)
    assert np.all(kin.pole_angle(traj.quat[feed]) > kin.pole_rad)
    assert kin.tool_axis_deviation(traj.quat[feed], traj.joints[feed]).max() < 1e-9


def pole_start_path(machine):
    """A biarc joint program on the thesis head leaving the pole (A = 0 at its first key)."""
    kin = machine.kinematics
    joints = np.zeros((3, machine.n_joints))
    joints[:, machine.joint_names.index("a")] = np.radians([0.0, 10.0, 25.0])
    joints[:, machine.joint_names.index("c")] = np.radians([0.0, -8.0, -12.0])
    tip, quat = kin.forward(joints)
    keys = KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=False, kinematics=kin)
    return build_biarc(keys, {}), keys


def in_zone(path, kin, u):
    """The samples the inverse kinematics puts in the pole zone (its own report)."""
    quat = path.quat(u)
    return kin.inverse(np.zeros((u.size, 3)), quat, np.zeros(kin.n_joints), return_info=True)[1].near_pole


def crawl_from_the_pole(path, kin, n=2000):
    """n increasing parameters, 3/4 of them in the pole zone at the path's start (the time law crawls there)."""
    u = np.linspace(path.u_start, path.u_end, 200001)
    inside = in_zone(path, kin, u)
    assert inside[0] and not inside.all()
    u_exit = u[np.argmin(inside)]
    return np.concatenate((np.linspace(path.u_start, u_exit, 3 * n // 4, endpoint=False),
                           np.linspace(u_exit, path.u_end, n - 3 * n // 4)))


def test_a_chunk_never_cuts_the_pole_zone(thesis, monkeypatch):
    """The zone's outer angle is interpolated between the samples around it, as in one call over u; a chunk
    that ended inside the zone held it to its end and the next turned it within the rest (a step in rate)."""
    path, keys = pole_start_path(thesis)
    kin = thesis.kinematics
    u = crawl_from_the_pole(path, kin)
    whole = path.joints(u, kin, keys.joints[0])
    monkeypatch.setattr(measure, "CHUNK", 256)                  # the zone spans several chunks
    chunked = measure.joints_chunked(path, u, kin, keys.joints[0])
    np.testing.assert_allclose(chunked, whole, rtol=0, atol=1e-12)
    # and C moves evenly through the zone (no held stretch, no burst)
    c = chunked[:, thesis.joint_names.index("c")]
    zone = in_zone(path, kin, u)
    steps = np.diff(c)[zone[1:] & zone[:-1]]
    assert steps.max() - steps.min() < 1e-12


def test_a_restart_inside_the_pole_zone_goes_back_to_its_start(thesis):
    path, _ = pole_start_path(thesis)
    kin = thesis.kinematics
    u = crawl_from_the_pole(path, kin)
    zone = in_zone(path, kin, u)
    exit_ = int(np.argmin(zone))
    assert measure.pole_zone_start(path, u, kin, exit_ - 10) == 0
    assert measure.pole_zone_start(path, u, kin, exit_ - 10, first=7) == 7
    assert measure.pole_zone_start(path, u, kin, exit_) == 0        # sample exit - 1 lies in the zone
    assert measure.pole_zone_start(path, u, kin, exit_ + 1) == exit_ + 1
    assert measure.pole_zone_start(path, u, kin, u.size) == u.size


@pytest.mark.parametrize("name", [name for name, _ in shipped_machines()])
def test_near_pole_is_the_inverse_kinematics_pole_zone(name):
    machine = load_machine(name)
    kin = machine.kinematics
    # the tool axis swept across the pole: the inner angle that puts it on the pole, +- 3 pole zones
    cand, sin_pole = kin.axis_solutions(kin.axis_outer[None])
    assert sin_pole[0] < 1e-12
    joints = np.zeros((4001, machine.n_joints))
    joints[:, kin.inner_joint] = cand[0, 0, 1] + np.linspace(-3.0, 3.0, 4001) * kin.pole_rad
    joints[:, kin.outer_joint] = np.linspace(0.0, 1.0, 4001)
    tip, quat = kin.forward(joints)
    _, info = kin.inverse(tip, quat, joints[0], return_info=True)
    assert info.near_pole.any() and not info.near_pole.all()
    np.testing.assert_array_equal(kin.near_pole(quat), info.near_pole)
    np.testing.assert_array_equal(kin.near_pole(kin.tool_axis(quat)), info.near_pole)


def test_a_path_whose_predecessor_now_ends_elsewhere_is_computed_again(thesis):
    """Re-planning recomputes a path from its first new sample; the paths after it, though none of their
    samples moved, must follow if the joints it now ends on differ (here: the old seed, the programmed key)."""
    from cncmotion.interpolate import get_interpolator
    from cncmotion.blocks.segment import motion_blocks, split_runs
    from cncmotion.pipeline import build_measures, path_spans
    from cncmotion.timelaw.sampling import _path_joints, _Samples

    blocks = motion_blocks(parse_text(SEAM_PROGRAM, "seam.ngc"), thesis)
    runs = split_runs(blocks, 30.0, "biarc")
    measures, _ = build_measures(blocks, *path_spans(blocks, runs), thesis, get_interpolator("biarc"), {}, None)
    us = [np.linspace(pm.knots[0], pm.knots[-1], 3001) for pm in measures]
    path = np.concatenate([np.full(u.size, p) for p, u in enumerate(us)])
    u = np.concatenate(us)
    samples = _Samples(chain=path, path=path, piece=np.zeros(u.size, np.int64), block=path, u=u, s=u)
    # every path computed from its own programmed start (what the old code did)
    joints = np.concatenate([measure.joints_chunked(pm.path, x, pm.kinematics, pm.seed) for pm, x in zip(measures, us)])
    last = np.cumsum([x.size for x in us]) - 1
    assert np.abs(joints[last[1] + 1] - joints[last[1]]).max() > 1.0          # the jump of A at the seam
    # a new round changes samples of the first feed run only
    new = np.arange(last[0] + 1 + 100, last[1] + 1)
    fresh = _path_joints(samples, new, joints, measures)
    assert not fresh[:new[0]].any() and fresh[new[0]:].all()
    assert np.abs(joints[last[1] + 1] - joints[last[1]]).max() < 1e-9
    assert np.degrees(joints[last[1], thesis.joint_names.index("a")]) == pytest.approx(20.0, abs=1e-6)


PROGRAMS = __import__("pathlib").Path(__file__).resolve().parents[1] / "programs"


def test_table_3_1_from_the_pole_plans_with_the_exact_ik_by_subdivision(thesis):
    """CC1 is the pole (A = 0): C turns from the programmed 0 to the direction the motion leaves the pole in
    while the axis is in the zone, which the time law crawls through (a zone of some 10^4 samples: it spans
    chunks and re-planning restarts, which once cut it: 'joint c exceeds its limits ... at sample 3').

    At corner_deg 20: at the default 30 the outcome at the zone's edge on line 9 is on a knife edge (planned
    or refused by rounding-level changes of the path's second derivatives; the kink of the linearly
    interpolated C at the zone's edge, see the session notes), and this test is about the zone's chunks.  With
    the 4-point scheme: the 6-point one (the default) passes the pole closer (0.027 deg) and is refused at line
    9 at corner 20 deg as well (joint a by a factor 1.13, the kink at the zone's edge; -O subdivision.ik=projected
    plans it)."""
    from cncmotion.gcode import parse_file

    traj = plan_motion(parse_file(PROGRAMS / "thesis-table-3-1.ngc"), thesis, "subdivision", {"scheme": "4point"},
                       corner_deg=20.0)
    v, a, j = ratio_components(traj.joints, thesis.period_s, thesis.vmax, thesis.amax, thesis.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + TOLERANCE
    ia, ic = thesis.joint_names.index("a"), thesis.joint_names.index("c")
    # the machine's start, not the grid's interpolated C (one zone step from it, as the seed stands before it)
    assert np.abs(traj.joints[0, [ia, ic]]).max() < 1e-5
    np.testing.assert_allclose(traj.joints[-1, [ia, ic]], np.radians([83.3593, -86.7452]), atol=1e-9)


def test_table_4_1_exact_ik_refusal_says_it_is_the_pole_and_what_avoids_it(thesis):
    """The Table 4.1 jump is gone (the run after line 14 continues the branch the near-pole pass of line 9
    arrived on); what remains with the exact IK are the passes by the pole, where C is interpolated in the zone
    with a kink at its edge that no slow-down removes: the start at the pole (A = 0 before line 8) and line 16's
    crossing of A = 0 (0.02 deg from the pole).  The first one refused was line 8 before the reversal-aware jerk
    budget (timelaw.reversal) and is line 16 with it; either is the pole.
    The refusal names the pole and the ways round it, and the projection plans the program."""
    from cncmotion.errors import MotionError
    from cncmotion.gcode import parse_file

    program = parse_file(PROGRAMS / "thesis-table-4-1.ngc")
    with pytest.raises(MotionError, match=r"thesis-table-4-1.ngc:(8|16):1: error: joint c .* from the pole of joint c "
                                          r".*linear interpolator, or ik: projected") as exc:
        plan_motion(program, thesis, "biarc")
    assert "jumps" not in str(exc.value)
    traj = plan_motion(program, thesis, "biarc", {"ik": "projected"})
    v, a, j = ratio_components(traj.joints, thesis.period_s, thesis.vmax, thesis.amax, thesis.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + TOLERANCE
    ia, ic = thesis.joint_names.index("a"), thesis.joint_names.index("c")
    np.testing.assert_allclose(traj.joints[-1, [ia, ic]], np.radians([22.7803, 0.0098]), atol=1e-9)


def test_pole_note_only_near_the_pole():
    from cncmotion.timelaw.checks import _pole_note

    for name, projected in (("thesis-ac-head", True), ("xyzac-trt", False)):
        machine = load_machine(name)
        kin = machine.kinematics
        cand, _ = kin.axis_solutions(kin.axis_outer[None])
        joints = np.zeros((2, machine.n_joints))
        joints[:, kin.inner_joint] = cand[0, 0, 1] + np.radians([0.5, 2.0])
        outer = kin.outer_joint
        note = _pole_note(machine, joints, outer)
        assert f"0.5 deg from the pole of joint {machine.joint_names[outer]}" in note
        assert ("ik: projected" in note) == projected
        assert _pole_note(machine, joints[1:], outer) == ""
        # a linear joint's refusal at the pole is not the pole's doing (issue 11: 'joint x exceeds ... pole of c')
        assert _pole_note(machine, joints, int(np.flatnonzero(~machine.rotary)[0])) == ""
