"""Dual velocity of homogeneous dual-quaternion curves (Appendix A) against finite differences."""

import numpy as np
import pytest

from cncmotion.geometry.dualquat import dq_from_pose, dq_mul, dq_transform_points
from cncmotion.geometry.dualvel import (
    body_point_velocity, dq_derivative_from_dual_velocity, dual_velocity, dual_velocity_derivative,
    point_velocity, point_velocity_screw, screw_axis,
)
from cncmotion.geometry.quat import qconj, qfrom_axis_angle, qmul, qnormalize

STEP = 1e-6


def _cubic_curve(seed):
    """A random homogeneous dual-quaternion cubic Q(u) (no unit norm, no Study condition) and derivatives."""
    coef = np.random.default_rng(seed).normal(size=(4, 8))
    coef[0, 3] += 3.0  # keep the real part away from zero on [0, 1]

    def curve(u, order=0):
        u = np.asarray(u, dtype=float)[..., None]
        out = 0.0
        for k in range(order, 4):
            fact = np.prod(np.arange(k - order + 1, k + 1)) if order else 1.0
            out = out + fact * coef[k] * u ** (k - order)
        return out

    return curve


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_body_point_velocity_matches_finite_differences(seed):
    curve = _cubic_curve(seed)
    u = np.linspace(0.05, 0.95, 7)
    body = np.random.default_rng(seed + 100).normal(scale=50.0, size=(7, 3))
    moved = lambda uu: dq_transform_points(curve(uu), body)  # noqa: E731
    fd = (moved(u + STEP) - moved(u - STEP)) / (2 * STEP)
    got = body_point_velocity(curve(u), curve(u, 1), body)
    np.testing.assert_allclose(got, fd, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("seed", [0, 5])
def test_angular_velocity_is_rotation_rate(seed):
    curve = _cubic_curve(seed)
    u = np.linspace(0.1, 0.9, 5)
    omega, _ = dual_velocity(curve(u), curve(u, 1))
    r = lambda uu: qnormalize(curve(uu)[..., :4])  # noqa: E731
    # r(u+h) r(u-h)* turns by |omega| 2h about omega: its vector part is sin(|omega| h) omega/|omega| ~ h omega
    rel = qmul(r(u + STEP), qconj(r(u - STEP)))
    np.testing.assert_allclose(rel[..., :3] / STEP, omega, rtol=1e-6, atol=1e-7)


def test_dual_velocity_scale_invariant():
    """A homogeneous curve times a non-constant real factor is the same motion: same dual velocity."""
    curve = _cubic_curve(7)
    u = np.linspace(0.0, 1.0, 9)
    f = 2.0 + np.sin(3 * u)[:, None]
    df = 3 * np.cos(3 * u)[:, None]
    q, dq = curve(u), curve(u, 1)
    a = dual_velocity(q, dq)
    b = dual_velocity(f * q, df * q + f * dq)
    np.testing.assert_allclose(b[0], a[0], atol=1e-12)
    np.testing.assert_allclose(b[1], a[1], atol=1e-11)


def test_derivative_of_dual_velocity_matches_finite_differences():
    curve = _cubic_curve(11)
    u = np.linspace(0.1, 0.9, 5)
    d_omega, d_v0 = dual_velocity_derivative(curve(u), curve(u, 1), curve(u, 2))
    hi = dual_velocity(curve(u + STEP), curve(u + STEP, 1))
    lo = dual_velocity(curve(u - STEP), curve(u - STEP, 1))
    np.testing.assert_allclose(d_omega, (hi[0] - lo[0]) / (2 * STEP), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(d_v0, (hi[1] - lo[1]) / (2 * STEP), rtol=1e-5, atol=1e-6)


def test_known_screw_motion():
    """Rotation about the axis through (0, 5, 0) along z at 2 rad/u with pitch 3 mm/rad."""
    axis_point = np.array([0.0, 5.0, 0.0])
    speed, pitch = 2.0, 3.0

    def motion(uu):
        # x' = R (x - a) + a + pitch * angle * z, i.e. t = a - R a + slide
        a = speed * uu
        qq = qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), a)
        tt = np.stack([np.sin(a) * 5.0, 5.0 - np.cos(a) * 5.0, pitch * a], axis=-1)
        return dq_from_pose(qq, tt)

    u = np.array([0.0, 0.4, 1.3])
    dq = motion(u)
    np.testing.assert_allclose(dq_transform_points(dq, axis_point), axis_point + np.outer(pitch * speed * u, [0, 0, 1]),
                               atol=1e-12)
    ddq = (motion(u + STEP) - motion(u - STEP)) / (2 * STEP)
    omega, v0 = dual_velocity(dq, ddq)
    np.testing.assert_allclose(omega, np.broadcast_to([0.0, 0.0, speed], omega.shape), atol=1e-8)
    l, l0, spd, slide = screw_axis(omega, v0)
    np.testing.assert_allclose(l, np.broadcast_to([0, 0, 1.0], l.shape), atol=1e-8)
    np.testing.assert_allclose(spd, speed, atol=1e-8)
    np.testing.assert_allclose(slide, pitch * speed, atol=1e-6)
    # l x l0 is the point of the axis nearest the origin: (0, 5, 0)
    np.testing.assert_allclose(np.cross(l, l0), np.broadcast_to(axis_point, l.shape), atol=1e-6)
    p = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(point_velocity_screw(l, l0, spd, slide, p), point_velocity(omega, v0, p), atol=1e-9)
    # the analytic derivative (1/2) V Q of Eq. 4.6 equals the finite difference of the motion
    np.testing.assert_allclose(dq_derivative_from_dual_velocity(dq, omega, v0), ddq, atol=1e-7)


def test_pure_translation_screw_axis():
    l, l0, spd, slide = screw_axis(np.zeros(3), np.array([0.0, 3.0, 4.0]))
    np.testing.assert_allclose(l, [0, 0.6, 0.8])
    assert spd == 0.0 and slide == pytest.approx(5.0)
    np.testing.assert_allclose(point_velocity_screw(l, l0, spd, slide, np.ones(3)), [0, 3, 4])


def test_eq_4_6_round_trip_for_unit_and_homogeneous():
    rng = np.random.default_rng(3)
    q = qnormalize(rng.normal(size=(6, 4)))
    dq = dq_from_pose(q, rng.normal(scale=20, size=(6, 3)))
    omega = rng.normal(size=(6, 3))
    v0 = rng.normal(size=(6, 3))
    for scale in (1.0, 0.3):
        d = dq_derivative_from_dual_velocity(scale * dq, omega, v0)
        got = dual_velocity(scale * dq, d)
        np.testing.assert_allclose(got[0], omega, atol=1e-12)
        np.testing.assert_allclose(got[1], v0, atol=1e-12)


def test_frame_change_moves_v0_not_omega():
    """Left-multiplying by a constant translation T(c): omega unchanged, v0 -> v0 - omega x c."""
    curve = _cubic_curve(4)
    u = np.linspace(0.0, 1.0, 4)
    c = np.array([10.0, -20.0, 5.0])
    shift = dq_from_pose(np.array([0.0, 0.0, 0.0, 1.0]), -c)
    a = dual_velocity(curve(u), curve(u, 1))
    b = dual_velocity(dq_mul(shift, curve(u)), dq_mul(shift, curve(u, 1)))
    np.testing.assert_allclose(b[0], a[0], atol=1e-12)
    np.testing.assert_allclose(b[1], a[1] + np.cross(a[0], c), atol=1e-10)


def test_vec_mul_conj_is_the_vector_part_of_the_product():
    from cncmotion.geometry.dualvel import vec_mul_conj

    rng = np.random.default_rng(21)
    a, b = rng.normal(size=(2, 10, 4))
    np.testing.assert_allclose(vec_mul_conj(a, b), qmul(a, qconj(b))[:, :3], atol=1e-14)
