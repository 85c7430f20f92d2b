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

from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.biarc import build_biarc
from cncmotion.machine import load_machine, shipped_machines
from cncmotion.timelaw import measure

@pytest.fixture(scope="module")
def thesis():
    return load_machine("thesis-ac-head")


def pole_start_path(machine):
    """A biarc joint program on the thesis head leaving the pole (A = 0 at its first key)."""
    kin = machine.kinematics
    joints = np.zeros((3, machine.n_joints))
    joints[:, machine.joint_names.index("a")] = np.radians([0.0, 10.0, 25.0])
    joints[:, machine.joint_names.index("c")] = np.radians([0.0, -8.0, -12.0])
    tip, quat = kin.forward(joints)
    keys = KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=False, extra={"kinematics": kin})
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
