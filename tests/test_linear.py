"""The linear interpolator: program-axis lines and arcs, TCP joint map, exact feed measure, registry."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.errors import MotionError
from cncmotion.interpolate import INTERPOLATORS, get_interpolator
from cncmotion.interpolate.base import MEASURE_ROTARY, MEASURE_XYZ, KeyPoses
from cncmotion.interpolate.linear import LinearPath, PosePolyline, build_linear, program_axes
from cncmotion.machine import load_machine


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def _path(machine, pts, motion, tcp=False, center=None, plane=None, turns=None):
    pts = np.asarray(pts, float)
    nb = len(pts) - 1
    center = np.full((nb, 3), np.nan) if center is None else np.asarray(center, float)
    plane = np.full(nb, 17) if plane is None else np.asarray(plane)
    turns = np.ones(nb, int) if turns is None else np.asarray(turns)
    joints = machine.program_to_joints(pts, tcp)
    tip, quat = machine.kinematics.forward(joints)
    program = program_axes(pts, motion, center, plane, turns, machine.program_columns, machine.rotary)
    return build_linear(KeyPoses(tip, quat, joints, tcp, kinematics=machine.kinematics, program=program), {})


def test_registry_lists_the_three_and_imports_lazily():
    assert set(INTERPOLATORS) == {"linear", "biarc", "subdivision"}
    assert get_interpolator("linear") is build_linear
    with pytest.raises(MotionError, match="unknown interpolator 'spline'"):
        get_interpolator("spline")


def test_unknown_option_is_an_error(machine):
    pts = [[0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0]]
    with pytest.raises(MotionError, match="unknown option"):
        keys = KeyPoses(np.zeros((2, 3)), np.tile([0, 0, 0, 1.0], (2, 1)), np.zeros((2, 5)))
        build_linear(keys, {"weight": 2})
    assert isinstance(_path(machine, pts, [1]), LinearPath)


def test_lines_in_joint_space_are_the_programmed_lines(machine):
    pts = [[0, 0, 0, 0, 0, 0], [10, 5, -2, 0, 0, 30], [10, 20, -2, 0, 0, -60]]
    path = _path(machine, pts, [1, 1])
    w = np.linspace(0, 1, 11)
    for b in range(2):
        j = path.joints(b + w)
        p0, p1 = np.array(pts[b]), np.array(pts[b + 1])
        want = machine.program_to_joints(p0 + w[:, None] * (p1 - p0), False)
        np.testing.assert_allclose(j, want, atol=1e-12)
    np.testing.assert_array_equal(path.joints(np.array([2.0])), machine.program_to_joints(np.array(pts[2:]), False))
    np.testing.assert_allclose(path.measure_lengths()[0], [np.hypot(np.hypot(10, 5), 2), 15.0])
    np.testing.assert_allclose(path.measure_lengths()[1], [30.0, 90.0])


@pytest.mark.parametrize("code", [2, 3])
def test_arcs_are_circles_in_the_plane_with_the_right_sense(machine, code):
    # quarter circle radius 10 about (0, 0) from (10, 0) to (0, 10): CCW is 90 deg, CW is 270 deg; helical Z
    pts = [[10, 0, 0, 0, 0, 0], [0, 10, 4, 0, 0, 0]]
    path = _path(machine, pts, [code], center=[[0, 0, 0]])
    u = np.linspace(0, 1, 101)
    p = path.program_axes(np.zeros_like(u, dtype=int), u)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), 10.0, atol=1e-12)
    np.testing.assert_allclose(p[:, 2], 4 * u, atol=1e-12)
    np.testing.assert_allclose(p[-1], pts[1], atol=1e-12)
    mid = p[50]
    sweep = np.pi / 2 if code == 3 else 1.5 * np.pi
    ang = np.pi / 4 if code == 3 else -3 * np.pi / 4
    np.testing.assert_allclose(mid[:2], [10 * np.cos(ang), 10 * np.sin(ang)], atol=1e-12)
    np.testing.assert_allclose(path.measure_lengths()[0][0], np.hypot(10 * sweep, 4), rtol=1e-13)


def test_full_circle_turns_and_g18_plane(machine):
    # G18: ZX plane, CCW from +Z towards +X; a full circle with P2 is two turns
    pts = [[0, 0, 5, 0, 0, 0], [0, 0, 5, 0, 0, 0]]
    path = _path(machine, pts, [3], center=[[0, 0, 0]], plane=[18], turns=[2])
    np.testing.assert_allclose(path.measure_lengths()[0][0], 2 * 2 * np.pi * 5, rtol=1e-13)
    q = path.program_axes(np.array([0]), np.array([1 / 8]))[0]      # a quarter turn: z=0, x=+5 (CCW in Z->X)
    np.testing.assert_allclose(q[[2, 0]], [0, 5], atol=1e-12)


def test_tcp_keeps_the_tip_on_the_line_and_rotary_linear(machine):
    pts = [[0, 0, 0, 0, 0, 0], [20, -10, 5, -30, 0, 90]]
    path = _path(machine, pts, [1], tcp=True)
    u = np.linspace(0, 1, 21)
    j = path.joints(u)
    tip, _ = machine.kinematics.forward(j)
    p0, p1 = np.array(pts[0]), np.array(pts[1])
    np.testing.assert_allclose(tip, p0[:3] + u[:, None] * (p1 - p0)[:3], atol=1e-10)
    np.testing.assert_allclose(np.degrees(j[:, machine.kinematics.rotary_index]),
                               (p0 + u[:, None] * (p1 - p0))[:, [3, 5]], atol=1e-10)
    np.testing.assert_allclose(path(u).tip_mm, tip, atol=1e-10)
    # the joints are curved under TCP: jets by differences agree with much finer differences
    w = np.array([0.0, 0.3, 1.0])
    j0, j1, j2 = path.piece_jets(np.zeros(3, int), w)
    h = 1e-6
    fine = (path.piece_joints(np.zeros(3, int), np.clip(w + h, 0, 1)) -
            path.piece_joints(np.zeros(3, int), np.clip(w - h, 0, 1))) / (np.clip(w + h, 0, 1) - np.clip(w - h, 0, 1))[:, None]
    np.testing.assert_allclose(j1, fine, rtol=1e-5, atol=1e-6)
    assert np.abs(j2).max() > 1.0


def test_feed_speed_measures(machine):
    pts = [[0, 0, 0, 0, 0, 0], [3, 4, 0, 0, 0, 0], [3, 4, 0, 10, 0, 0]]
    path = _path(machine, pts, [1, 1])
    sp = path.feed_speed(np.array([0, 1]), np.array([0.5, 0.5]), np.array([MEASURE_XYZ, MEASURE_ROTARY]))
    np.testing.assert_allclose(sp, [5.0, 10.0])


def test_pose_polyline_hits_the_keys():
    rng = np.random.default_rng(3)
    tip = rng.normal(size=(5, 3))
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[1:] *= np.sign(np.sum(q[1:] * q[:-1], axis=1))[:, None]
    path = build_linear(KeyPoses(tip, q, np.zeros((5, 5))), {})
    assert isinstance(path, PosePolyline)
    pt = path(np.arange(5.0))
    np.testing.assert_allclose(pt.tip_mm, tip, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(pt.quat * q, axis=1)), 1.0, atol=1e-12)
