"""Quaternion, dual-quaternion and 4-point kernels against independent references (scipy, matrices)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cncmotion.errors import MotionError
from cncmotion.geometry import dualquat as dq
from cncmotion.geometry import fourpoint
from cncmotion.geometry import quat as q

RNG = np.random.default_rng(20261213)


def random_quats(n):
    return Rotation.random(n, random_state=7).as_quat()


def test_qmul_matches_scipy_composition():
    a, b = random_quats(50), Rotation.random(50, random_state=8).as_quat()
    ours = q.qmul(a, b)
    ref = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    # same rotation: equal up to sign
    assert np.allclose(np.abs(np.sum(ours * ref, axis=-1)), 1.0, atol=1e-12)


def test_hamilton_units():
    i, j, k, one = np.eye(4)
    assert np.allclose(q.qmul(i, j), k)
    assert np.allclose(q.qmul(j, k), i)
    assert np.allclose(q.qmul(q.qmul(i, j), k), -one)  # ijk = -1 (Eq. 3.2)


def test_rotate_homogeneous_and_matrix():
    a = random_quats(20)
    v = RNG.normal(size=(20, 3))
    ref = Rotation.from_quat(a).apply(v)
    assert np.allclose(q.qrotate(a, v), ref, atol=1e-12)
    assert np.allclose(q.qrotate(-3.5 * a, v), ref, atol=1e-12)  # a non-zero multiple is the same rotation
    assert np.allclose(q.qto_matrix(2.0 * a), Rotation.from_quat(a).as_matrix(), atol=1e-12)
    back = q.qfrom_matrix(q.qto_matrix(a))
    assert np.allclose(np.abs(np.sum(back * a, axis=-1)), 1.0, atol=1e-12)


def test_axis_angle_log_exp_round_trip():
    rv = RNG.normal(size=(30, 3))
    rv *= (np.pi * 0.999 * RNG.random(30) / np.linalg.norm(rv, axis=-1))[:, None]
    rv[0] = 0.0
    assert np.allclose(q.qlog(q.qexp(rv)), rv, atol=1e-12)
    axis = rv[1] / np.linalg.norm(rv[1])
    angle = np.linalg.norm(rv[1])
    assert np.allclose(q.qfrom_axis_angle(axis, np.array(angle)), q.qexp(rv[1]))


def test_angle_between_ignores_sign():
    a = random_quats(10)
    b = q.qmul(a, q.qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), np.full(10, 0.3)))
    assert np.allclose(q.qangle_between(a, -2.0 * b), 0.3, atol=1e-12)


def test_sign_consistency():
    a = random_quats(40)
    flipped = a * np.where(RNG.random(40) < 0.5, -1.0, 1.0)[:, None]
    fixed = q.make_signs_consistent(flipped)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=-1) >= 0)
    assert np.allclose(np.abs(np.sum(fixed * a, axis=-1)), 1.0)


def test_wedge3_orthogonal_and_determinant():
    a, b, c, x = RNG.normal(size=(4, 4))
    n = q.wedge3(a, b, c)
    assert np.allclose([n @ a, n @ b, n @ c], 0.0, atol=1e-12)
    assert np.isclose(n @ x, np.linalg.det(np.stack([a, b, c, x])))


def test_dual_quaternion_pose_round_trip_and_composition():
    rot = random_quats(25)
    t = RNG.normal(size=(25, 3)) * 100.0
    d = dq.dq_from_pose(rot, t)
    r2, t2 = dq.dq_to_pose(4.0 * d)  # homogeneous
    assert np.allclose(np.abs(np.sum(r2 * rot, axis=-1)), 1.0)
    assert np.allclose(t2, t, atol=1e-10)
    p = RNG.normal(size=(25, 3))
    assert np.allclose(dq.dq_transform_points(d, p), Rotation.from_quat(rot).apply(p) + t, atol=1e-10)
    e = dq.dq_from_pose(random_quats(25)[::-1], t[::-1])
    assert np.allclose(dq.dq_transform_points(dq.dq_mul(e, d), p),
                       dq.dq_transform_points(e, dq.dq_transform_points(d, p)), atol=1e-9)
    m = dq.dq_to_matrix(d)
    ph = np.concatenate((p, np.ones((25, 1))), axis=1)
    assert np.allclose(np.einsum("nij,nj->ni", m, ph)[:, :3], dq.dq_transform_points(d, p), atol=1e-10)


def test_dq_normalize_study_condition():
    d = RNG.normal(size=(10, 8))
    u = dq.dq_normalize(d)
    assert np.allclose(np.linalg.norm(u[:, :4], axis=-1), 1.0)
    assert np.allclose(np.sum(u[:, :4] * u[:, 4:], axis=-1), 0.0, atol=1e-12)


def test_four_point_interpolates_and_follows_eq_4_2():
    p = RNG.normal(size=(9, 8))
    r = fourpoint.refine(p, 1 / 16)
    assert r.shape == (17, 8)
    assert np.array_equal(r[0::2], p)
    w = 1 / 16
    i = 3
    assert np.allclose(r[2 * i + 1], (0.5 + w) * (p[i] + p[i + 1]) - w * (p[i - 1] + p[i + 2]))


def test_four_point_reproduces_cubics_with_w_1_16():
    x = np.linspace(-1.0, 2.0, 12)
    poly = 0.3 * x**3 - x**2 + 2 * x - 1
    r = fourpoint.refine(poly, 1 / 16)
    xm = np.linspace(-1.0, 2.0, 23)
    exact = 0.3 * xm**3 - xm**2 + 2 * xm - 1
    assert np.allclose(r[2:-2], exact[2:-2], atol=1e-12)  # away from the doubled ends


def test_table_4_1_count_of_in_between_positions():
    # ten positions, four rounds, doubled ends: 145 points, 135 of them new (dissertation ch. 4)
    assert fourpoint.subdivide(np.zeros((10, 8)), 4).shape[0] - 10 == 135


def test_four_point_rejects_w_outside_c1_range():
    for w in (0.0, 0.125, -0.1, float("nan")):
        with pytest.raises(MotionError):
            fourpoint.subdivide(np.zeros((5, 3)), 1, w)


def test_limit_tangent_of_line_is_exact():
    p = np.linspace(0.0, 9.0, 10)[:, None] * np.array([1.0, 2.0, -1.0])
    t = fourpoint.limit_tangent(p, 0)
    assert np.allclose(t[2:-2], [1.0, 2.0, -1.0])
