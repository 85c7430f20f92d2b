"""Kinematics of every shipped machine: round trips, batch = loop, branch continuity through the pole, the
thesis head's Eq. 3.7, and LinuxCNC's trtfuncs.c formulas as the oracle of the table-rotary-tilting machines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cncmotion.errors import KinematicsError
from cncmotion.geometry.quat import qfrom_axis_angle, qmul, qrotate
from cncmotion.kinematics.thesis_head import eq312_313, eq37_quat
from cncmotion.machine import load_machine, shipped_machines

SHIPPED = [name for name, _ in shipped_machines()]
RNG_SEED = 20261213


def test_all_four_machines_are_shipped():
    assert {"xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head"} <= set(SHIPPED)


def random_joints(machine, n, rng):
    """Joint vectors within the limits (rotary within +-170 deg where unlimited), pole avoided."""
    lo = np.where(np.isfinite(machine.pos_min), machine.pos_min, -np.radians(170))
    hi = np.where(np.isfinite(machine.pos_max), machine.pos_max, np.radians(170))
    lo = np.where(machine.rotary, np.maximum(lo, -np.radians(700)), lo * 0.5)
    hi = np.where(machine.rotary, np.minimum(hi, np.radians(700)), hi * 0.5)
    j = lo + (hi - lo) * rng.random((n, machine.n_joints))
    kin = machine.kinematics
    # keep the tool at least 1 deg away from the pole so both branches are distinct
    _, q = kin.forward(j)
    far = kin.pole_angle(q) > np.radians(1.0)
    return j[far]


def axis_angle_error(kin, q1, q2):
    a, b = kin.tool_axis(q1), kin.tool_axis(q2)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


@pytest.mark.parametrize("name", SHIPPED)
def test_fk_ik_round_trip_random_poses(name):
    machine = load_machine(name)
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED)
    joints = random_joints(machine, 400, rng)
    tip, quat = kin.forward(joints)
    # one call per pose (independent seeds): a seed near the true joints recovers them exactly
    seeds = joints + rng.normal(0, 0.01, joints.shape) * machine.rotary
    for i in range(joints.shape[0]):
        back = kin.inverse(tip[i:i + 1], quat[i:i + 1], seeds[i])
        assert np.allclose(back[0], joints[i], atol=1e-9), (i, back[0], joints[i])
    # the whole batch with a far seed: FK(IK(x)) = x up to the spin about the tool axis
    back = kin.inverse(tip, quat, np.zeros(machine.n_joints))
    tip2, quat2 = kin.forward(back)
    assert np.allclose(tip2, tip, atol=1e-9)
    assert np.max(axis_angle_error(kin, quat, quat2)) < 1e-9


@pytest.mark.parametrize("name", SHIPPED)
def test_ik_of_arbitrary_orientations_keeps_tip_and_tool_axis(name):
    """Orientations off the machine's manifold (random spins): the tool axis is still exact."""
    machine = load_machine(name)
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 1)
    joints = random_joints(machine, 200, rng)
    tip, quat = kin.forward(joints)
    spin = qfrom_axis_angle(kin.tool_direction[None], rng.uniform(-np.pi, np.pi, len(quat)))
    spun = qmul(quat, spin) * rng.choice([-1.0, 1.0], (len(quat), 1)) * rng.uniform(0.5, 2, (len(quat), 1))
    back = np.array([kin.inverse(tip[i:i + 1], spun[i:i + 1], joints[i])[0] for i in range(len(tip))])
    tip2, quat2 = kin.forward(back)
    assert np.allclose(tip2, tip, atol=1e-9)
    assert np.max(axis_angle_error(kin, spun, quat2)) < 1e-9
    assert np.allclose(back, joints, atol=1e-9)


@pytest.mark.parametrize("name", SHIPPED)
def test_both_branches_reach_the_same_tool_axis(name):
    machine = load_machine(name)
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 2)
    joints = random_joints(machine, 100, rng)
    tip, quat = kin.forward(joints)
    cand, _ = kin.axis_solutions(kin.tool_axis(quat))
    for s in range(2):
        q = kin.orientation(cand[:, s, 0], cand[:, s, 1])
        assert np.max(axis_angle_error(kin, quat, q)) < 1e-9
    # the two solutions differ (away from the pole)
    assert np.all(np.abs(np.angle(np.exp(1j * (cand[:, 0, 0] - cand[:, 1, 0])))) > 1e-3)


@pytest.mark.parametrize("name", SHIPPED)
def test_batch_equals_loop(name):
    machine = load_machine(name)
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 3)
    joints = random_joints(machine, 60, rng)
    tip, quat = kin.forward(joints)
    batch_tip, batch_q = kin.forward(joints)
    for i in range(len(joints)):
        t1, q1 = kin.forward(joints[i])
        assert np.allclose(t1, batch_tip[i]) and np.allclose(q1, batch_q[i])
    # inverse along a smooth path: batch equals sample-by-sample with the previous sample as seed
    path = joints[0] + np.linspace(0, 1, 50)[:, None] * (joints[1] - joints[0])
    ptip, pq = kin.forward(path)
    batch = kin.inverse(ptip, pq, path[0])
    seed = path[0]
    for i in range(len(path)):
        one = kin.inverse(ptip[i:i + 1], pq[i:i + 1], seed)[0]
        assert np.allclose(one, batch[i], atol=1e-10)
        seed = one
    # inverse_tcp broadcasts the same way
    rot = path[:, kin.rotary_index]
    assert np.allclose(kin.inverse_tcp(ptip, rot), path, atol=1e-9)
    assert np.allclose(kin.inverse_tcp(ptip[3], rot[3]), path[3], atol=1e-9)


@pytest.mark.parametrize("name", SHIPPED)
def test_unwrapped_rotary_past_360(name):
    """C programmed far past 360 deg comes back as programmed when seeded near it."""
    machine = load_machine(name)
    kin = machine.kinematics
    j = np.zeros(machine.n_joints)
    j[kin.outer_joint] = np.radians(-725.0)
    j[kin.inner_joint] = np.radians(-30.0)
    j[kin.linear_index] = [5.0, -3.0, 2.0]
    c = np.linspace(-725.0, -1440.0, 400)
    path = np.tile(j, (400, 1))
    path[:, kin.outer_joint] = np.radians(c)
    tip, q = kin.forward(path)
    back = kin.inverse(tip, q, path[0])
    assert np.allclose(back, path, atol=1e-9)


def pole_crossing_path(kin, miss_rad, n=2001, tilt=np.radians(5.0)):
    """Tool axis sweeping across the pole on a great circle that misses it by ``miss_rad``."""
    u = kin.axis_outer / np.linalg.norm(kin.axis_outer)
    # an orthonormal pair perpendicular to u
    p = np.cross(u, [0.3, 0.5, 0.7]); p /= np.linalg.norm(p)
    r = np.cross(u, p)
    s = np.linspace(-tilt, tilt, n)
    axes = (np.cos(s)[:, None] * (np.cos(miss_rad) * u + np.sin(miss_rad) * r) + np.sin(s)[:, None] * p)
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    # orientation taking the tool direction to each axis (shortest rotation; spin irrelevant)
    d = kin.tool_direction
    quat = []
    for a in axes:
        rot, _ = Rotation.align_vectors([a], [d])
        quat.append(rot.as_quat())
    return axes, np.array(quat)


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("miss_deg", [0.0, 1e-6, 0.005, 0.3])
def test_branch_continuity_through_the_pole(name, miss_deg):
    """No 180-deg jump of C between samples on a path through (or near) the singular orientation."""
    machine = load_machine(name)
    kin = machine.kinematics
    axes, quat = pole_crossing_path(kin, np.radians(miss_deg))
    tip = np.tile([1.0, 2.0, -3.0], (len(quat), 1))
    seed = np.zeros(machine.n_joints)
    joints, info = kin.inverse(tip, quat, seed, return_info=True)
    c = joints[:, kin.outer_joint]
    steps = np.abs(np.diff(joints[:, kin.rotary_index], axis=0))
    assert steps.max() < np.radians(10.0)                 # never a jump, let alone 180 deg
    c_travel = np.degrees(c.max() - c.min())
    if miss_deg < np.degrees(kin.pole_rad):
        # inside the pole zone C is interpolated linearly between the zone's entry and exit, on the branch
        # that turns C the least (at most 90 deg; about 0 when the path goes through the pole)
        assert info.near_pole.any()
        zone = np.flatnonzero(info.near_pole)
        dc = np.diff(c[zone[0] - 1:zone[-1] + 2])
        assert np.allclose(dc, dc[0], atol=1e-12)
        expected = 2 * np.degrees(np.arcsin(miss_deg / np.degrees(kin.pole_rad)))
        assert c_travel == pytest.approx(expected, abs=3.0)   # entry and exit are whole samples
        assert np.max(info.axis_error_rad) <= 2.0 * kin.pole_rad
    else:
        # outside the zone the exact solution is followed: C swings by ~180 deg, continuously
        assert not info.near_pole.any()
        m, t5 = np.radians(miss_deg), np.radians(5.0)
        assert c_travel == pytest.approx(180.0 - 2 * np.degrees(np.arctan2(np.cos(t5) * np.sin(m), np.sin(t5))),
                                         abs=1e-6)
        assert np.max(info.axis_error_rad) < 1e-9
    # the tip is exact everywhere
    tip2, _ = kin.forward(joints)
    assert np.allclose(tip2, tip, atol=1e-9)


def test_pole_rate_is_reported():
    """A path grazing the pole demands more C rate than the machine has: the machine says so."""
    machine = load_machine("xyzac-trt")
    kin = machine.kinematics
    axes, quat = pole_crossing_path(kin, np.radians(0.3), n=2001)   # 10 deg of tilt in 2 s
    tip = np.zeros((len(quat), 3))
    joints = kin.inverse(tip, quat, np.zeros(5))
    over = machine.rate_exceeded(joints)
    c = machine.joint_names.index("c")
    assert over[:, c].any() and not over[:, machine.joint_names.index("a")].any()
    warnings = machine.rate_warnings(joints)
    assert len(warnings) == 1 and warnings[0].startswith("joint c: demanded velocity")


# -- the thesis head ------------------------------------------------------------------------------------

def test_eq37_closed_form_equals_product_of_rotations():
    rng = np.random.default_rng(RNG_SEED + 4)
    a = rng.uniform(-2 * np.pi, 2 * np.pi, 500)
    c = rng.uniform(-4 * np.pi, 4 * np.pi, 500)
    z = np.array([0.0, 0.0, 1.0])
    x = np.array([1.0, 0.0, 0.0])
    rz_c = qfrom_axis_angle(np.tile(z, (500, 1)), c)
    rx_90 = qfrom_axis_angle(x, np.array(np.pi / 2))
    rz_a = qfrom_axis_angle(np.tile(z, (500, 1)), a)
    product = qmul(qmul(rz_c, rx_90), rz_a)
    # Eq. 3.7 as printed, (D1, D2, D3, D4) sqrt(2)/2, read as (w, x, y, z) (trap 1)
    d1, d2, d3, d4 = np.cos((c + a) / 2), np.cos((c - a) / 2), np.sin((c - a) / 2), np.sin((c + a) / 2)
    printed_wxyz = np.sqrt(0.5) * np.stack((d1, d2, d3, d4), axis=-1)
    as_xyzw = printed_wxyz[:, [1, 2, 3, 0]]
    assert np.allclose(product, as_xyzw, atol=1e-14)
    assert np.allclose(eq37_quat(a, c), product, atol=1e-14)
    # the other reading (x, y, z, w) is a different rotation in general (the trap)
    assert np.max(np.abs(np.abs(np.sum(printed_wxyz * product, axis=-1)) - 1)) > 0.1
    # Eq. 3.8 holds on the manifold in the (w, x, y, z) reading
    assert np.allclose(d1**2 - d2**2 - d3**2 + d4**2, 0.0, atol=1e-12)
    # the thesis machine's orientation is Eq. 3.7, its tool axis that of trap 3
    kin = load_machine("thesis-ac-head").kinematics
    j = np.zeros((500, 5))
    j[:, kin.inner_joint], j[:, kin.outer_joint] = a, c
    _, q = kin.forward(j)
    assert np.allclose(q, product, atol=1e-14)
    expected_axis = np.stack((-np.sin(a) * np.cos(c), -np.sin(a) * np.sin(c), np.cos(a)), axis=-1)
    assert np.allclose(kin.tool_axis(q), expected_axis, atol=1e-14)


def test_eq312_313_atan2_recovers_angles_and_plain_arctan_does_not():
    a, c = 1.2, 2.0
    q = eq37_quat(a, c)
    a2, c2 = eq312_313(q)
    assert np.isclose(a2, a) and np.isclose(np.angle(np.exp(1j * (c2 - c))), 0)
    w, x, y, z = q[3], q[0], q[1], q[2]
    a_plain = np.arctan(z / w) - np.arctan(y / x)
    assert np.isclose(a_plain, -1.94, atol=0.01)     # DESIGN.md trap 2
    # sign of the quaternion does not matter (mod 2 pi)
    a3, c3 = eq312_313(-q)
    assert np.isclose(np.angle(np.exp(1j * (a3 - a))), 0) and np.isclose(np.angle(np.exp(1j * (c3 - c))), 0)


def test_inverse_projected_on_and_off_the_manifold():
    machine = load_machine("thesis-ac-head")
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 5)
    c = np.radians(np.linspace(-30, 700, 300))
    a = np.radians(40 * np.sin(np.linspace(0, 3, 300)))
    j = np.zeros((300, 5))
    j[:, kin.outer_joint], j[:, kin.inner_joint] = c, a
    j[:, kin.linear_index] = rng.normal(0, 50, (300, 3))
    tip, q = kin.forward(j)
    back = kin.inverse_projected(tip, q, j[0])
    assert np.allclose(back, j, atol=1e-10)
    # off the manifold (an interpolated quaternion): exact IK keeps the tool axis, the projection does not
    mid = q[:-1] + q[1:]
    mid[::7] += rng.normal(0, 0.05, mid[::7].shape)
    mid /= np.linalg.norm(mid, axis=-1, keepdims=True)
    proj = kin.inverse_projected(tip[:-1], mid, j[0])
    exact = kin.inverse(tip[:-1], mid, j[0])
    assert np.max(kin.tool_axis_deviation(mid, exact)) < 1e-9
    assert np.max(kin.tool_axis_deviation(mid, proj)) > 1e-3


# -- LinuxCNC's trtfuncs.c as the oracle ---------------------------------------------------------------

def trt_xyzac_forward(j, xr, yr, zr, dy, dz):
    jx, jy, jz, a, c = j.T
    sa, ca, sc, cc = np.sin(a), np.cos(a), np.sin(c), np.cos(c)
    x = cc * (jx - xr) + sc * ca * (jy - dy - yr) + sc * sa * (jz - dz - zr) + sc * dy + xr
    y = -sc * (jx - xr) + cc * ca * (jy - dy - yr) + cc * sa * (jz - dz - zr) + cc * dy + yr
    z = 0 - sa * (jy - dy - yr) + ca * (jz - dz - zr) + dz + zr
    return np.stack((x, y, z), axis=-1)


def trt_xyzac_inverse(w, a, c, xr, yr, zr, dy, dz):
    x, y, z = w.T
    sa, ca, sc, cc = np.sin(a), np.cos(a), np.sin(c), np.cos(c)
    jx = cc * (x - xr) - sc * (y - yr) + xr
    jy = sc * ca * (x - xr) + cc * ca * (y - yr) - sa * (z - zr) - ca * dy + sa * dz + dy + yr
    jz = sc * sa * (x - xr) + cc * sa * (y - yr) + ca * (z - zr) - sa * dy - ca * dz + dz + zr
    return np.stack((jx, jy, jz), axis=-1)


def trt_xyzbc_forward(j, xr, yr, zr, dx, dz):
    jx, jy, jz, b, c = j.T
    sb, cb, sc, cc = np.sin(b), np.cos(b), np.sin(c), np.cos(c)
    x = cc * cb * (jx - dx - xr) + sc * (jy - yr) - cc * sb * (jz - dz - zr) + cc * dx + xr
    y = -sc * cb * (jx - dx - xr) + cc * (jy - yr) + sc * sb * (jz - dz - zr) - sc * dx + yr
    z = sb * (jx - dx - xr) + cb * (jz - dz - zr) + dz + zr
    return np.stack((x, y, z), axis=-1)


def trt_xyzbc_inverse(w, b, c, xr, yr, zr, dx, dz):
    x, y, z = w.T
    sb, cb, sc, cc = np.sin(b), np.cos(b), np.sin(c), np.cos(c)
    dpx = -cb * dx - sb * dz + dx
    dpz = sb * dx - cb * dz + dz
    jx = cc * cb * (x - xr) - sc * cb * (y - yr) + sb * (z - zr) + dpx + xr
    jy = sc * (x - xr) + cc * (y - yr) + yr
    jz = -cc * sb * (x - xr) + sc * sb * (y - yr) + cb * (z - zr) + dpz + zr
    return np.stack((jx, jy, jz), axis=-1)


def random_trt_joints(rng, n):
    j = np.empty((n, 5))
    j[:, :3] = rng.uniform(-150, 150, (n, 3))
    j[:, 3] = rng.uniform(-np.radians(100), np.radians(50), n)
    j[:, 4] = rng.uniform(-np.radians(3600), np.radians(3600), n)
    return j


def test_xyzac_trt_matches_trtfuncs():
    machine = load_machine("xyzac-trt")
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 6)
    j = random_trt_joints(rng, 2000)
    par = dict(xr=0.0, yr=0.0, zr=0.0, dy=20.0, dz=10.0)   # the sim's HAL settings, tool offset 0
    tip, _ = kin.forward(j)
    assert np.allclose(tip, trt_xyzac_forward(j, **par), atol=1e-9)
    assert np.allclose(kin.inverse_tcp(tip, j[:, 3:]), j, atol=1e-9)
    assert np.allclose(kin.inverse_tcp(tip, j[:, 3:])[:, :3], trt_xyzac_inverse(tip, j[:, 3], j[:, 4], **par),
                       atol=1e-9)
    # the tool axis in the workpiece frame of the LinuxCNC forward map's rotation: (sin a sin c, sin a cos c, cos a)
    _, q = kin.forward(j)
    a, c = j[:, 3], j[:, 4]
    assert np.allclose(kin.tool_axis(q), np.stack((np.sin(a) * np.sin(c), np.sin(a) * np.cos(c), np.cos(a)), -1))


def test_trt_machines_match_trtfuncs_with_rot_point_and_tool_offset():
    """General parameters (rotation point, offsets, tool length): the world point of trtfuncs minus dt along Z."""
    from cncmotion.kinematics.base import JointSpec
    from cncmotion.kinematics.trt import TableRotaryTilting

    rng = np.random.default_rng(RNG_SEED + 7)
    xr, yr, zr, dt = 3.5, -7.25, 12.0, 15.0
    for names, tilt_dir, oracle_f, oracle_i, key in (
            (("x", "y", "z", "a", "c"), (1, 0, 0), trt_xyzac_forward, trt_xyzac_inverse, "dy"),
            (("x", "y", "z", "b", "c"), (0, 1, 0), trt_xyzbc_forward, trt_xyzbc_inverse, "dx")):
        off, z_off = 20.0 if key == "dy" else -20.0, 10.0 if key == "dy" else -15.0
        spec = JointSpec("<test>", names, names, np.array([0, 0, 0, 1, 1], bool), np.full(5, -np.inf),
                         np.full(5, np.inf))
        pivot = np.array([xr, yr + off, zr + z_off]) if key == "dy" else np.array([xr + off, yr, zr + z_off])
        kin = TableRotaryTilting(spec, 3, tilt_dir, pivot, 4, (0, 0, 1), (xr, yr, zr), tool_length_mm=dt)
        par = dict(xr=xr, yr=yr, zr=zr, dz=z_off + dt, **{key: off})
        j = random_trt_joints(rng, 1000)
        tip, _ = kin.forward(j)
        world = oracle_f(j, **par)
        assert np.allclose(tip, world - [0, 0, dt], atol=1e-9)
        assert np.allclose(kin.inverse_tcp(world - [0, 0, dt], j[:, 3:])[:, :3], oracle_i(world, j[:, 3], j[:, 4], **par),
                           atol=1e-9)


def test_xyzbc_trt_matches_trtfuncs():
    machine = load_machine("xyzbc-trt")
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 8)
    j = random_trt_joints(rng, 2000)
    par = dict(xr=0.0, yr=0.0, zr=0.0, dx=-20.0, dz=-15.0)
    tip, quat = kin.forward(j)
    assert np.allclose(tip, trt_xyzbc_forward(j, **par), atol=1e-9)
    assert np.allclose(kin.inverse_tcp(tip, j[:, 3:])[:, :3], trt_xyzbc_inverse(tip, j[:, 3], j[:, 4], **par),
                       atol=1e-9)
    # full inverse from the pose (tool axis) picks the same angles when seeded at them
    back = np.array([kin.inverse(tip[i], quat[i], j[i]) for i in range(200)])
    assert np.allclose(back, j[:200], atol=1e-9)


def test_unreachable_tool_axis_is_an_error():
    from cncmotion.kinematics.base import JointSpec
    from cncmotion.kinematics.head import SpindleHead

    names = ("x", "y", "z", "a", "c")
    spec = JointSpec("<test>", names, names, np.array([0, 0, 0, 1, 1], bool), np.full(5, -np.inf), np.full(5, np.inf))
    # a 45-deg "nutating" head: C about Z, then an axis at 45 deg; the tool reaches only a cone of 90 deg
    tilted = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    kin = SpindleHead(spec, 4, (0, 0, 1), 3, tilted, tool_direction=(0, 0, 1), pivot_mm=100)
    down = qfrom_axis_angle(np.array([1.0, 0, 0]), np.array(np.pi))
    with pytest.raises(KinematicsError, match="sample 0: tool axis"):
        kin.inverse(np.zeros((1, 3)), down[None], np.zeros(5))
    # reachable ones round-trip
    j = np.array([[1.0, 2.0, 3.0, 1.0, 0.5]])
    tip, q = kin.forward(j)
    assert np.allclose(kin.inverse(tip, q, j[0] + 0.01), j, atol=1e-9)
    assert np.allclose(qrotate(q, [0, 0, 1]), kin.tool_axis(q))


def test_pole_zone_at_the_ends_interpolates_from_seed_to_end_joints():
    machine = load_machine("ac-head")
    kin = machine.kinematics
    # vertical tool throughout: every sample is at the pole
    n = 50
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    tip = np.zeros((n, 3))
    seed = np.zeros(5)
    seed[kin.outer_joint] = np.radians(10.0)
    end = np.zeros(5)
    end[kin.outer_joint] = np.radians(370.0)
    held = kin.inverse(tip, quat, seed)
    assert np.allclose(held[:, kin.outer_joint], np.radians(10.0))
    moved, info = kin.inverse(tip, quat, seed, end_joints=end, return_info=True)
    c = moved[:, kin.outer_joint]
    assert info.near_pole.all() and np.all(info.branch == -1)
    assert np.isclose(c[-1], np.radians(370.0)) and np.allclose(np.diff(c), np.diff(c)[0])
    assert np.max(info.axis_error_rad) < 1e-12 and np.allclose(moved[:, kin.inner_joint], 0.0)
    # a path that starts away from the pole and ends on it: C runs from the last solved value to end_joints'
    j = np.zeros((n, 5))
    j[:, kin.inner_joint] = np.radians(np.linspace(20.0, 0.0, n))
    j[:, kin.outer_joint] = np.radians(45.0)
    tip, quat = kin.forward(j)
    end[kin.outer_joint] = np.radians(50.0)
    out = kin.inverse(tip, quat, j[0], end_joints=end)
    c = np.degrees(out[:, kin.outer_joint])
    assert np.isclose(c[0], 45.0) and np.isclose(c[-1], 50.0) and np.all(np.diff(c) >= -1e-12)
    with pytest.raises(KinematicsError, match="end_joints"):
        kin.inverse(tip, quat, j[0], end_joints=np.zeros(3))


NCFILES = Path(__file__).resolve().parents[2] / "shared" / "ncfiles"


def test_impeller_keys_come_back_as_programmed():
    """Every tool-tip block of LinuxCNC's impeller demo: IK of FK of the programmed joints is the programmed
    A and C (mod 360 where the program itself jumps C by a turn), the tip and tool axis exact."""
    path = NCFILES / "linuxcnc_impeller-7bl-xyzac.ngc"
    if not path.is_file():
        pytest.skip("../shared/ncfiles not available")
    gcode = pytest.importorskip("cncmotion.gcode")
    program = gcode.parse_file(path)
    machine = load_machine("xyzac-trt")
    kin = machine.kinematics
    tcp = machine.tcp_state(program)
    rows = np.flatnonzero(tcp)
    joints = machine.program_to_joints(program.end, tcp)[rows]
    machine.check_limits(joints)
    tip, quat = kin.forward(joints)
    back, info = kin.inverse(tip, quat, joints[0], return_info=True)
    ok = ~info.near_pole
    assert ok.sum() > 4400
    diff = back - joints
    diff[:, kin.rotary_index] = np.angle(np.exp(1j * diff[:, kin.rotary_index]))
    assert np.max(np.abs(diff[ok])) < 1e-9
    tip2, quat2 = kin.forward(back)
    assert np.allclose(tip2, tip, atol=1e-9)
    assert np.max(info.axis_error_rad) < 1e-9          # at the pole (A = 0 exactly) any C is exact
    assert np.max(np.abs(np.diff(back[:, kin.rotary_index], axis=0))) < np.pi


@pytest.mark.parametrize("name", SHIPPED)
def test_joint_velocity_equals_finite_differences(name):
    machine = load_machine(name)
    kin = machine.kinematics
    n = 2001
    s = np.linspace(0.0, 1.0, n)
    h = s[1] - s[0]
    j = np.zeros((n, 5))
    j[:, kin.linear_index] = np.stack((30 * np.sin(2 * s), 10 * s, 5 * np.cos(3 * s)), axis=-1)
    j[:, kin.inner_joint] = np.radians(-40 + 30 * np.sin(2 * s))
    j[:, kin.outer_joint] = np.radians(300 * s)
    tip, q = kin.forward(j)
    axis = kin.tool_axis(q)
    rate = kin.joint_velocity(j, np.gradient(tip, h, axis=0), np.gradient(axis, h, axis=0))
    fd = np.gradient(j, h, axis=0)
    assert np.max(np.abs(rate - fd)[2:-2]) < 1e-3 * np.max(np.abs(fd))
    # near the pole the outer (C) rate demanded by a given tool-axis speed grows like 1 / sin(angle to the pole)
    jp = np.zeros((3, 5))
    jp[:, kin.inner_joint] = np.radians([1.0, 0.1, 0.01])
    _, qp = kin.forward(jp)
    tp = kin.tool_axis(qp)
    sideways = np.cross(kin.axis_outer, tp)
    sideways /= np.linalg.norm(sideways, axis=-1, keepdims=True)
    r = kin.joint_velocity(jp, np.zeros((3, 3)), sideways)[:, kin.outer_joint]
    assert np.allclose(np.abs(r) * np.sin(np.radians([1.0, 0.1, 0.01])), 1.0, rtol=1e-6)


def test_inverse_input_errors_and_empty_batch():
    kin = load_machine("xyzac-trt").kinematics
    assert kin.inverse(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(5), end_joints=np.zeros(5)).shape == (0, 5)
    assert kin.inverse(np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(5)).shape == (5,)
    with pytest.raises(KinematicsError, match="sample 1: .* is not a pose"):
        kin.inverse(np.zeros((2, 3)), np.array([[0, 0, 0, 1.0], [0, 0, 0, 0]]), np.zeros(5))
    with pytest.raises(KinematicsError, match="sample 0: .* is not a pose"):
        kin.inverse(np.full((1, 3), np.nan), np.array([[0, 0, 0, 1.0]]), np.zeros(5))
    with pytest.raises(KinematicsError, match="seed of 5"):
        kin.inverse(np.zeros((1, 3)), np.array([[0, 0, 0, 1.0]]), np.zeros(4))
    with pytest.raises(KinematicsError, match="joint vectors of 5"):
        kin.forward(np.zeros((3, 4)))


@pytest.mark.parametrize("name", SHIPPED)
def test_round_trip_at_edge_values(name):
    """Angles exactly at limits, at 0, +-90, +-180 and whole turns, and exactly at the pole."""
    machine = load_machine(name)
    kin = machine.kinematics
    lo, hi = machine.pos_min[kin.inner_joint], machine.pos_max[kin.inner_joint]
    inner_vals = [v for v in (lo, hi, 0.0, np.pi / 2, -np.pi / 2, np.radians(1e-9)) if lo <= v <= hi]
    outer_vals = [0.0, np.pi, -np.pi, np.pi / 2, 2 * np.pi, -4 * np.pi, np.radians(359.999999)]
    rows = []
    for a in inner_vals:
        for c in outer_vals:
            j = np.zeros(5)
            j[kin.linear_index] = [12.5, -7.0, 3.25]
            j[kin.inner_joint], j[kin.outer_joint] = a, c
            rows.append(j)
    joints = np.array(rows)
    assert not machine.limit_violations(joints).any()
    tip, quat = kin.forward(joints)
    for i in range(len(joints)):
        back, info = kin.inverse(tip[i], quat[i], joints[i], return_info=True)
        if info.near_pole[0]:
            # at the pole C is free: the seed's C is kept, the tool axis and tip are exact
            assert np.isclose(back[kin.outer_joint], joints[i, kin.outer_joint])
        assert np.allclose(back, joints[i], atol=1e-9), (i, back, joints[i])
        tip2, q2 = kin.forward(back)
        assert np.allclose(tip2, tip[i], atol=1e-9)
        assert axis_angle_error(kin, quat[i], q2) < 1e-9


def test_ac_head_closed_form():
    """ISO A/C head: Q = Rz(C) Rx(A), tool axis (sin A sin C, -sin A cos C, cos A), tip 150 mm from the pivot."""
    machine = load_machine("ac-head")
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 9)
    j = random_joints(machine, 300, rng)
    a, c = j[:, kin.inner_joint], j[:, kin.outer_joint]
    axis = np.stack((np.sin(a) * np.sin(c), -np.sin(a) * np.cos(c), np.cos(a)), axis=-1)
    tip, q = kin.forward(j)
    assert np.allclose(kin.tool_axis(q), axis, atol=1e-14)
    assert np.allclose(tip, j[:, kin.linear_index] - 150.0 * axis, atol=1e-12)
    ref = (Rotation.from_rotvec(np.outer(c, [0, 0, 1])) * Rotation.from_rotvec(np.outer(a, [1, 0, 0]))).as_quat()
    assert np.allclose(np.abs(np.sum(ref * q, axis=-1)), 1.0, atol=1e-12)


def test_generic_head_type_is_linuxcnc_5axiskins(tmp_path):
    """A ``type: head`` machine with C about Z carrying B about Y: LinuxCNC's 5axiskins forward map
    (tip = joints - (pivot + tool) (sin B cos C, sin B sin C, cos B))."""
    text = """
joints:
  x: {min_mm: -500, max_mm: 500, vmax_mm_s: 200, amax_mm_s2: 800, jmax_mm_s3: 8000}
  y: {min_mm: -500, max_mm: 500, vmax_mm_s: 200, amax_mm_s2: 800, jmax_mm_s3: 8000}
  z: {min_mm: -500, max_mm: 100, vmax_mm_s: 200, amax_mm_s2: 800, jmax_mm_s3: 8000}
  b: {min_deg: -120, max_deg: 120, vmax_deg_s: 60, amax_deg_s2: 200, jmax_deg_s3: 2000}
  c: {min_deg: -36000, max_deg: 36000, vmax_deg_s: 60, amax_deg_s2: 200, jmax_deg_s3: 2000}
kinematics:
  type: head
  head_axes:
    - {joint: c, direction: [0, 0, 1]}
    - {joint: b, direction: [0, 1, 0]}
  pivot_mm: 250
  tool_length_mm: 12.5
controller: {rapid_mm_s: 200}
"""
    path = tmp_path / "bc-head.yaml"
    path.write_text(text)
    machine = load_machine(path)
    kin = machine.kinematics
    rng = np.random.default_rng(RNG_SEED + 10)
    j = random_joints(machine, 300, rng)
    b, c = j[:, 3], j[:, 4]
    reach = 250.0 + 12.5
    expected = j[:, :3] - reach * np.stack((np.sin(b) * np.cos(c), np.sin(b) * np.sin(c), np.cos(b)), axis=-1)
    tip, q = kin.forward(j)
    assert np.allclose(tip, expected, atol=1e-12)
    back = np.array([kin.inverse(tip[i], q[i], j[i] + 0.01) for i in range(len(j))])
    assert np.allclose(back, j, atol=1e-9)
