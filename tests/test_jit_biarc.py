"""The biarc path's compiled kernels against the numpy formulas they replaced (kept here as the ORACLE).

Spline location and jets, |C'|, the normalized orientation's jets and its norm check, the domain clip and
the one-ulp-inside rule of ``_piece_u``, the exact-axis rates and the directional differences of the linear
joints: each kernel equals the oracle to rounding on random and edge-case inputs.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncmotion.errors import MotionError
from cncmotion.geometry.quat import qmul, qnormalize, qrotate
from cncmotion.interpolate import biarc as B
from cncmotion.interpolate.biarc import path as biarc_path
from cncmotion.kinematics import rates
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.base import MEASURE_XYZ
from cncmotion.machine import load_machine

RTOL = 1e-12


# --------------------------------------------------------------------------------------------------
# ORACLE: the numpy code of cncmotion/interpolate/biarc.py before the kernels
# --------------------------------------------------------------------------------------------------

def oracle_locate(spline, u):
    breaks = spline.breaks
    k = np.searchsorted(breaks, u, side="right") - 1
    np.clip(k, 0, breaks.size - 2, out=k)
    t = (u - breaks[k]) / np.diff(breaks)[k]
    return k, t


def oracle_rational_quadratic(p0, wp1, p2, w, t, max_order):
    s = 1.0 - t
    b0, b1, b2 = s * s, 2.0 * t * s, t * t
    num = b0[:, None] * p0 + b1[:, None] * wp1 + b2[:, None] * p2
    den = b0 + b1 * w + b2
    c = num / den[:, None]
    if max_order == 0:
        return [c]
    num1 = -2.0 * s[:, None] * p0 + (2.0 - 4.0 * t)[:, None] * wp1 + 2.0 * t[:, None] * p2
    den1 = -2.0 * s + (2.0 - 4.0 * t) * w + 2.0 * t
    c1 = (num1 - c * den1[:, None]) / den[:, None]
    if max_order == 1:
        return [c, c1]
    num2 = 2.0 * p0 - 4.0 * wp1 + 2.0 * p2
    den2 = 2.0 - 4.0 * w + 2.0
    return [c, c1, (num2 - 2.0 * c1 * den1[:, None] - c * den2[:, None]) / den[:, None]]


def _controls(spline):
    ctrl, w = spline.ctrl, spline.weight
    return ctrl[:, 0], ctrl[:, 1] * w[:, None], ctrl[:, 2], w, np.diff(spline.breaks)


def oracle_jets(spline, u, max_order=2):
    u = np.asarray(u, dtype=float)
    k, t = oracle_locate(spline, u.reshape(-1))
    p0, wp1, p2, w, delta = _controls(spline)
    values = oracle_rational_quadratic(p0[k], wp1[k], p2[k], w[k], t, max_order)
    out = []
    for order, v in enumerate(values):
        if order:
            v = v / (delta[k] ** order)[:, None]
        out.append(v.reshape(u.shape + (spline.dim,)))
    return out


def oracle_speed(spline, u):
    u = np.asarray(u, dtype=float)
    k, t = oracle_locate(spline, u.reshape(-1))
    p0, wp1, p2, w, delta = _controls(spline)
    s = 1.0 - t
    w = w[k]
    den = s * s + 2.0 * t * s * w + t * t
    den1 = -2.0 * s + (2.0 - 4.0 * t) * w + 2.0 * t
    c0 = -2.0 * s * den - s * s * den1
    c1 = (2.0 - 4.0 * t) * den - 2.0 * t * s * den1
    c2 = 2.0 * t * den - t * t * den1
    v = c0[:, None] * p0[k] + c1[:, None] * wp1[k] + c2[:, None] * p2[k]
    return (np.sqrt(np.einsum("ij,ij->i", v, v)) / (den * den * delta[k])).reshape(u.shape)


def oracle_domain(path, u):
    u = np.asarray(u, dtype=float)
    lo, hi = path.knots[0], path.knots[-1]
    slack = biarc_path._DOMAIN_SLACK * (hi - lo)
    if u.size and (np.min(u) < lo - slack or np.max(u) > hi + slack):
        raise MotionError(f"biarc path evaluated at u outside [{lo:g}, {hi:g}] "
                          f"(got {np.min(u):g} .. {np.max(u):g})")
    return np.clip(u, lo, hi)


def oracle_quat_jets(path, u, max_order=2):
    u = oracle_domain(path, u)
    cs = oracle_jets(path.orientation, u, max_order)
    c = cs[0]
    r = np.linalg.norm(c, axis=-1, keepdims=True)
    if r.size and np.min(r) < biarc_path._MIN_HOMOGENEOUS_NORM:
        raise MotionError("biarc orientation curve passes through 0 in the image space "
                          "(tangents too long for the key spacing; use tangent_magnitude: chord)")
    q = c / r
    if max_order == 0:
        return [q]
    c1 = cs[1]
    r1 = np.sum(q * c1, axis=-1, keepdims=True)
    q1 = (c1 - q * r1) / r
    if max_order == 1:
        return [q, q1]
    c2 = cs[2]
    r2 = (np.sum(c1 * c1, axis=-1, keepdims=True) + np.sum(c * c2, axis=-1, keepdims=True) - r1 * r1) / r
    return [q, q1, (c2 - 2.0 * q1 * r1 - q * r2) / r]


def oracle_piece_u(path, piece, w):
    piece = np.asarray(piece, dtype=np.int64).reshape(-1)
    w = np.asarray(w, dtype=float).reshape(-1)
    k = path.knots[piece + 1] - path.knots[piece]
    u = oracle_domain(path, path.knots[piece] + w * k)
    end = path.knots[piece + 1]
    return piece, np.where(u >= end, np.nextafter(end, -np.inf), u), k


def oracle_axis_derivatives(kin, rot):
    ri = list(kin.rotary_index)
    o, i = ri.index(kin.outer_joint), ri.index(kin.inner_joint)
    u, v = kin.axis_outer, kin.axis_inner
    q_o, w, t, col_o, col_i = kin.tool_axis_jacobian(rot[:, o], rot[:, i])
    jac = np.empty((rot.shape[0], 3, 2))
    jac[:, :, o], jac[:, :, i] = col_o, col_i
    inner_curv = qrotate(q_o, np.cross(v, np.cross(v, w)))

    def second(r):
        ro, rin = r[:, o:o + 1], r[:, i:i + 1]
        return ro * ro * np.cross(u, col_o) + 2.0 * ro * rin * np.cross(u, col_i) + rin * rin * inner_curv

    return t, jac, second


def oracle_solve_tangent(jac, rhs, damping):
    jtj = np.einsum("mki,mkj->mij", jac, jac) + damping * np.eye(2)
    jtr = np.einsum("mki,mk->mi", jac, rhs)
    return np.linalg.solve(jtj, jtr[..., None])[..., 0]


def oracle_exact_axis_rates(q, q1, q2, rot, kin, second=True):
    conj = q * np.array([-1.0, -1.0, -1.0, 1.0])
    omega = 2.0 * qmul(q1, conj)[:, :3]
    omega1 = 2.0 * qmul(q2, conj)[:, :3]
    t, jac, curvature = oracle_axis_derivatives(kin, rot)
    t1 = np.cross(omega, t)
    t2 = np.cross(omega1, t) + np.cross(omega, t1)
    damping = max(np.sin(float(getattr(kin, "pole_rad", 0.0))) ** 2, 1e-14)
    rot1 = oracle_solve_tangent(jac, t1, damping)
    if not second:
        return rot1, np.full_like(rot1, np.nan)
    return rot1, oracle_solve_tangent(jac, t2 - curvature(rot1), damping)


def oracle_directional_jets(fn, x, y, x1, y1, x2, y2, second=True):
    scale = np.maximum(np.linalg.norm(y1, axis=1) + np.linalg.norm(x1, axis=1) * 1e-2, 1e-12)
    h = (rates.CURV_STEP / scale)[:, None]
    plus, minus = fn(x + h * x1, y + h * y1), fn(x - h * x1, y - h * y1)
    d1 = (plus - minus) / (2.0 * h)
    if not second:
        return d1, np.full_like(d1, np.nan)
    mid = fn(x, y)
    scale2 = np.maximum(np.linalg.norm(y2, axis=1) + np.linalg.norm(x2, axis=1) * 1e-2, 1e-12)
    g = (rates.CURV_STEP / scale2)[:, None]
    d2 = (plus - 2.0 * mid + minus) / (h * h) + (fn(x + g * x2, y + g * y2) - fn(x - g * x2, y - g * y2)) / (2.0 * g)
    return d1, d2


def oracle_joint_jets(path, u, kin, seed, second=True):
    u = oracle_domain(path, np.asarray(u, dtype=float).reshape(-1))
    order = np.argsort(u, kind="stable")
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    us = u[order]
    q, q1, q2 = oracle_quat_jets(path, us, 2)
    tip, tip1, tip2 = oracle_jets(path.position, us, 2)
    if path.tcp:
        joints = kin.inverse(tip, q, seed)
    else:
        joints = kin.inverse(np.zeros((us.size, 3)), q, seed)
        joints[:, kin.linear_index] = tip
    ri, li = np.asarray(kin.rotary_index), np.asarray(kin.linear_index)
    rot = joints[:, ri]
    rot1, rot2 = oracle_exact_axis_rates(q, q1, q2, rot, kin, second)
    d1, d2 = np.empty_like(joints), np.empty_like(joints)
    d1[:, ri], d2[:, ri] = rot1, rot2
    if path.tcp:
        lin1, lin2 = oracle_directional_jets(lambda a, b: kin.inverse_tcp(a, b)[:, li], tip, rot, tip1, rot1,
                                             tip2, rot2, second)
    else:
        lin1, lin2 = tip1, tip2
    d1[:, li], d2[:, li] = lin1, lin2
    return joints[inverse], d1[inverse], d2[inverse]


# --------------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------------

def assert_close(got, want, rtol=RTOL):
    """Equal to rounding: |got - want| <= rtol max|want| per array (nan where the oracle has nan)."""
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    finite = np.isfinite(want)
    scale = np.max(np.abs(want[finite]), initial=0.0)
    np.testing.assert_allclose(got[finite], want[finite], rtol=rtol, atol=rtol * scale)


def random_spline(rng, n_arcs, dim):
    breaks = np.cumsum(np.r_[rng.uniform(-5, 5), rng.uniform(0.01, 3.0, n_arcs)])
    ctrl = rng.normal(size=(n_arcs, 3, dim)) * rng.uniform(0.1, 100.0)
    return B.RationalQuadraticSpline(breaks, ctrl, rng.uniform(0.2, 5.0, n_arcs))


def edge_parameters(rng, breaks, n):
    """Random u in and slightly out of the domain, every break, one ulp either side of it, shuffled or not."""
    lo, hi = breaks[0], breaks[-1]
    u = np.concatenate((rng.uniform(lo, hi, n), breaks, np.nextafter(breaks, -np.inf),
                        np.nextafter(breaks, np.inf), [lo - 1.0, hi + 1.0, -np.inf, np.inf]))
    return u if rng.random() < 0.5 else np.sort(u)


def tcp_path(seed=0, n=60, machine="xyzac-trt", options=None):
    """A biarc TCP path of n keys on a trt machine (forward kinematics of a smooth joint walk)."""
    m = load_machine(machine)
    rng = np.random.default_rng(seed)
    joints = np.zeros((n, 5))
    joints[:, :3] = np.cumsum(rng.normal(size=(n, 3)) * 0.3 + [0.5, 0, 0], axis=0)
    joints[:, 3] = np.radians(-20 + 15 * np.sin(np.arange(n) / 7))
    joints[:, 4] = np.radians(np.arange(n) * 3.0)
    tip, quat = m.kinematics.forward(joints)
    keys = KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=True, kinematics=m.kinematics)
    return B.build_biarc(keys, options or {}), m.kinematics, joints


# --------------------------------------------------------------------------------------------------
# the spline
# --------------------------------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_locate_jets_and_speed_equal_the_oracle(n_arcs, dim, seed):
    rng = np.random.default_rng(seed)
    spline = random_spline(rng, n_arcs, dim)
    u = edge_parameters(rng, spline.breaks, 300)
    k, t = spline.locate(u)
    k0, t0 = oracle_locate(spline, u)
    np.testing.assert_array_equal(k, k0)
    np.testing.assert_array_equal(t, t0)
    finite = np.isfinite(u)
    for max_order in (0, 1, 2):
        for got, want in zip(spline.jets(u[finite], max_order), oracle_jets(spline, u[finite], max_order)):
            assert_close(got, want)
    assert_close(spline.speed(u[finite]), oracle_speed(spline, u[finite]))


def test_arc_index_at_the_edges_is_searchsorted_clipped():
    """Below the domain: the first arc; from its end on and nan: the last; a break: the arc starting there."""
    spline = random_spline(np.random.default_rng(1), 7, 3)
    b = spline.breaks
    u = np.array([-np.inf, b[0] - 1, b[0], b[1], np.nextafter(b[1], -np.inf), b[-2], b[-1], b[-1] + 1, np.inf,
                  np.nan])
    for hint_order in (u, u[::-1]):
        k, _ = spline.locate(hint_order)
        k0 = np.clip(np.searchsorted(b, hint_order, side="right") - 1, 0, b.size - 2)
        np.testing.assert_array_equal(k, k0)
    one = B.RationalQuadraticSpline(b[:2], spline.ctrl[:1], spline.weight[:1])
    k, _ = one.locate(np.array([b[0] - 1, b[0], b[1], b[1] + 1, np.nan]))
    np.testing.assert_array_equal(k, 0)


def test_shapes_and_empty_parameters():
    spline = random_spline(np.random.default_rng(2), 5, 4)
    u = np.linspace(spline.breaks[0], spline.breaks[-1], 12).reshape(3, 4)
    assert [v.shape for v in spline.jets(u)] == [(3, 4, 4)] * 3
    assert spline(u, 1).shape == (3, 4, 4) and spline.speed(u).shape == (3, 4)
    assert spline.speed(np.float64(spline.breaks[1])).shape == ()
    assert [v.shape for v in spline.jets(np.zeros(0), 2)] == [(0, 4)] * 3
    assert spline.speed(np.zeros(0)).shape == (0,)


# --------------------------------------------------------------------------------------------------
# the path: orientation jets, domain, piece parameters
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("options", [{}, {"weight": 0.6, "tangent": "angular_velocity"}, {"weights": None,
                                                                                         "weight": 2.5}])
def test_quat_jets_equal_the_oracle(options):
    path, _, _ = tcp_path(3, options=options)
    rng = np.random.default_rng(4)
    u = edge_parameters(rng, path.orientation.breaks, 2000)
    u = np.clip(u, path.u_start, path.u_end)
    for max_order in (0, 1, 2):
        for got, want in zip(path.quat_jets(u, max_order), oracle_quat_jets(path, u, max_order)):
            assert_close(got, want)
    assert path.quat(u[:2000].reshape(-1, 4), 2).shape == (500, 4, 4)


def test_homogeneous_norm_check_is_the_oracle_s():
    """|C| below the limit is refused; a nan parameter (np.min is nan) is not, in both."""
    path, _, _ = tcp_path(5)
    arcs = path.orientation
    ctrl = arcs.ctrl.copy()
    ctrl[3, 1] = -0.5 * (ctrl[3, 0] + ctrl[3, 2])      # the middle of arc 3 through (about) the origin
    ctrl[3, 1] *= 1.0 / arcs.weight[3]
    path.orientation = B.RationalQuadraticSpline(arcs.breaks, ctrl, arcs.weight)
    u = np.linspace(arcs.breaks[3], arcs.breaks[4], 101)
    for fn in (path.quat_jets, lambda v, o: oracle_quat_jets(path, v, o)):
        with pytest.raises(MotionError, match="passes through 0"):
            fn(u, 1)
        fn(np.r_[u, np.nan], 1)
        fn(u[:3], 2)


def test_domain_clip_and_error_equal_the_oracle():
    path, _, _ = tcp_path(6)
    lo, hi = path.u_start, path.u_end
    slack = biarc_path._DOMAIN_SLACK * (hi - lo)
    inside = np.array([lo - 0.5 * slack, -0.0, lo, 0.5 * (lo + hi), hi, hi + 0.5 * slack, np.nan])
    got, want = path._domain(inside), oracle_domain(path, inside)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
    for bad in ([lo - 2 * slack, hi], [lo, hi + 2 * slack], [np.inf], [lo, -np.inf]):
        with pytest.raises(MotionError) as ours:
            path._domain(np.array(bad))
        with pytest.raises(MotionError) as theirs:
            oracle_domain(path, np.array(bad))
        assert str(ours.value) == str(theirs.value)


def test_piece_u_keeps_the_one_ulp_inside_rule():
    path, _, _ = tcp_path(7)
    n = path.knots.size - 1
    rng = np.random.default_rng(8)
    piece = np.r_[rng.integers(0, n, 500), np.arange(n), np.arange(n), [n - 1, n - 1, 0]]
    w = np.r_[rng.uniform(0, 1, 500), np.zeros(n), np.ones(n), [1 + 1e-12, 1.0, -1e-13]]
    got, want = path._piece_u(piece, w), oracle_piece_u(path, piece, w)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
    assert np.all(got[1][n + 500:2 * n + 500] < path.knots[1:])      # w = 1: one ulp inside its interval
    with pytest.raises(MotionError, match="outside"):
        path._piece_u([n - 1], [1.01])
    with pytest.raises(IndexError):
        path._piece_u([n], [0.5])


# --------------------------------------------------------------------------------------------------
# rates: exact-axis IK and directional differences of the linear joints
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("machine", ["xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head"])
def test_exact_axis_rates_equal_the_oracle(machine):
    kin = load_machine(machine).kinematics
    rng = np.random.default_rng(9)
    m = 3000
    q = qnormalize(rng.normal(size=(m, 4)))
    q1, q2 = rng.normal(size=(m, 4)), rng.normal(size=(m, 4)) * 10
    rot = rng.uniform(-1.5, 1.5, (m, 2))
    rot[:20, list(kin.rotary_index).index(kin.inner_joint)] = 0.0      # some at the pole (A = 0 on trt)
    for second in (True, False):
        got = rates.exact_axis_rates(q, q1, q2, rot, kin, second)
        want = oracle_exact_axis_rates(q, q1, q2, rot, kin, second)
        for a, b in zip(got, want):
            assert_close(a, b, rtol=1e-10)
    # non-contiguous inputs (as sliced by a caller) give the same
    wide = np.concatenate((q, q1, q2), axis=1)
    got = rates.exact_axis_rates(wide[:, :4], wide[:, 4:8], wide[:, 8:], rot, kin)
    for a, b in zip(got, rates.exact_axis_rates(q, q1, q2, rot, kin)):
        np.testing.assert_array_equal(a, b)


def test_directional_jets_equal_the_oracle():
    path, kin, joints = tcp_path(10)
    rng = np.random.default_rng(11)
    m = 2000
    x, x1, x2 = rng.normal(size=(3, m, 3)) * np.array([50.0, 5.0, 1.0])[:, None, None]
    y, y1, y2 = rng.normal(size=(3, m, 2))
    y1[:5], x1[:5] = 1e-14 * y1[:5], 0.0                          # the 1e-12 floor of the step
    y2[5:10], x2[5:10] = 0.0, 0.0
    li = np.asarray(kin.linear_index)

    def fn(a, b):
        return kin.inverse_tcp(a, b)[:, li]

    for second in (True, False):
        got = rates.directional_jets(fn, x, y, x1, y1, x2, y2, second)
        want = oracle_directional_jets(fn, x, y, x1, y1, x2, y2, second)
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("second", [True, False])
def test_joint_jets_piece_jets_and_feed_speed_equal_the_oracle(second):
    path, kin, joints = tcp_path(12, n=80)
    rng = np.random.default_rng(13)
    u = np.r_[rng.uniform(path.u_start, path.u_end, 3000), path.knots[1:-1], path.orientation.breaks[1::2]]
    rng.shuffle(u)
    got = path.joint_jets(u, joints[0], second=second)
    want = oracle_joint_jets(path, u, kin, joints[0], second=second)
    for a, b in zip(got, want):
        assert_close(a, b, rtol=1e-9)
    piece = np.sort(rng.integers(0, path.knots.size - 1, 2000))
    w = rng.uniform(0, 1, piece.size)
    w[::50] = 1.0
    pu = oracle_piece_u(path, piece, w)
    j0, j1, j2 = path.piece_jets(piece, w)
    o0, o1, o2 = oracle_joint_jets(path, pu[1], kin, path.key_joints[piece[0]])
    for a, b in zip((j0, j1, j2), (o0, o1 * pu[2][:, None], o2 * (pu[2] ** 2)[:, None])):
        assert_close(a, b, rtol=1e-9)
    speed = path.feed_speed(piece, w, np.full(piece.size, MEASURE_XYZ))
    assert_close(speed, oracle_speed(path.position, pu[1]) * pu[2])


def test_joint_program_path_equals_the_oracle():
    """Joint programs: the linear joints are the position curve; joints and jets as the oracle's."""
    head = load_machine("thesis-ac-head")
    rng = np.random.default_rng(14)
    n = 30
    joints = np.zeros((n, 5))
    joints[:, :3] = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    joints[:, 3] = np.radians(np.linspace(5, 80, n))
    joints[:, 4] = np.radians(np.linspace(-5, -85, n))
    tip, quat = head.kinematics.forward(joints)
    keys = KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=False, kinematics=head.kinematics)
    path = B.build_biarc(keys, {})
    u = np.sort(rng.uniform(path.u_start, path.u_end, 1500))
    kin = head.kinematics
    want = kin.inverse(np.zeros((u.size, 3)), oracle_quat_jets(path, u, 0)[0], joints[0])
    want[:, kin.linear_index] = oracle_jets(path.position, u, 0)[0]
    assert_close(path.joints(u, kin, joints[0]), want)
    for a, b in zip(path.joint_jets(u, joints[0]), oracle_joint_jets(path, u, kin, joints[0])):
        assert_close(a, b, rtol=1e-9)


def oracle_polynomial_jets(coef, t, h, max_order):
    """The numpy Horner of ``biarc.blend`` before its kernel: [H, H', H''] of quintics coef (m, 6, dim) at t."""
    t = t[:, None]
    value = coef[:, 5]
    for k in range(4, -1, -1):
        value = value * t + coef[:, k]
    out = [value]
    if max_order >= 1:
        first = 5.0 * coef[:, 5]
        for k in range(4, 0, -1):
            first = first * t + k * coef[:, k]
        out.append(first / h[:, None])
    if max_order >= 2:
        second = 20.0 * coef[:, 5]
        for k in range(4, 1, -1):
            second = second * t + k * (k - 1) * coef[:, k]
        out.append(second / (h * h)[:, None])
    return out


@pytest.mark.parametrize("dim", [3, 4])
@pytest.mark.parametrize("max_order", [0, 1, 2])
def test_window_jets_equal_the_numpy_horner_bit_for_bit(dim, max_order):
    from cncmotion.interpolate.biarc.blend import _window_jets
    rng = np.random.default_rng(dim + 10 * max_order)
    coef = rng.normal(0.0, 10.0, (50, 6, dim)) * 10.0 ** rng.integers(-6, 3, (50, 1, 1))
    j = rng.integers(0, 50, 20_000)
    t = np.concatenate((rng.random(19_990), [0.0, 1.0, 0.5, 1e-300, 1.0 - 1e-16, 0.25, 0.75, 1e-9, 0.999, 0.3]))
    h = rng.uniform(1e-6, 2.0, t.size)
    got = _window_jets(coef, j, t, h, max_order)
    want = oracle_polynomial_jets(coef[j], t, h, max_order)
    assert len(got) == len(want) == max_order + 1
    for g, w in zip(got, want):
        assert g.shape == w.shape and np.array_equal(g.view(np.int64), w.view(np.int64))


def test_blended_speed_equals_the_numpy_norm_of_the_window_jets_bit_for_bit():
    from cncmotion.interpolate.biarc.blend import BlendedSpline
    rng = np.random.default_rng(18)
    for dim in (3, 4):
        base = random_spline(rng, 40, dim)
        knots = base.breaks
        centre = knots[1:-1]
        half = 0.3 * np.minimum(np.diff(knots)[:-1], np.diff(knots)[1:])
        spline = BlendedSpline(base, centre - half, centre + half)
        u = np.concatenate((rng.uniform(knots[0], knots[-1], 50_000), spline.lo, spline.hi, knots,
                            np.nextafter(spline.hi, -np.inf)))
        want = base.speed(u)
        j = np.searchsorted(spline.lo, u, side="right") - 1
        rows = np.flatnonzero((j >= 0) & (u < spline.hi[np.maximum(j, 0)]))
        j = j[rows]
        h = spline.hi[j] - spline.lo[j]
        first = oracle_polynomial_jets(spline.coef[j], (u[rows] - spline.lo[j]) / h, h, 1)[1]
        want[rows] = np.linalg.norm(first, axis=-1)
        assert rows.size > 1000
        assert np.array_equal(spline.speed(u).view(np.int64), want.view(np.int64))
