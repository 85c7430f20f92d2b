"""The compiled inverse kinematics (``kinematics.eq1_kernels._rotary_kernel``, the ``_tcp_kernel`` of each machine family)
against the whole-array numpy code they replaced, kept here as the ORACLE: same branch, unwrapping, pole zone,
errors and ``InverseInfo``, values equal to rounding.  Shipped machines and random geometries (axes at any
angle, fixed rotations, joint orders, limits), smooth paths through and around the pole, fresh and continuous
seeds, edge cases (empty, one sample, zone at the start, the end, the whole batch, bad poses, unreachable axes).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncmotion.errors import KinematicsError
from cncmotion.geometry.quat import qconj, qfrom_axis_angle, qmul, qrotate
from cncmotion.kinematics.base import CONTINUITY_RAD, JointSpec, rotation_quat, vector_angle, wrap_angle
from cncmotion.kinematics.head import SpindleHead
from cncmotion.kinematics.thesis_head import ThesisHead
from cncmotion.kinematics.trt import TableRotaryTilting
from cncmotion.machine import load_machine, shipped_machines

SHIPPED = [name for name, _ in shipped_machines()]
RAD_TOL = 1e-12        # rad, on angles up to a few hundred rad
MM_TOL = 1e-10         # mm, on positions up to about 1000 mm


# ------------------------------------------------------------------------------------------------
# ORACLE: the numpy implementation of Kinematics.inverse / inverse_tcp before the kernels (verbatim
# in its formulas; written as functions of a kinematics object)
# ------------------------------------------------------------------------------------------------

def oracle_constants(kin):
    k = float(kin.axis_outer @ kin.axis_inner)
    w = np.cross(kin.axis_outer, kin.axis_inner)
    w_unit = w / float(np.linalg.norm(w))
    frame = np.stack((kin.axis_outer, w_unit, np.cross(kin.axis_outer, w_unit)))
    ve = float(kin.axis_inner @ kin.tool_zero)
    v_x_e = np.cross(kin.axis_inner, kin.tool_zero)
    e_perp = kin.tool_zero - ve * kin.axis_inner
    coeffs = (float(kin.axis_outer @ v_x_e), float(w @ v_x_e), float(kin.axis_outer @ e_perp), float(w @ e_perp))
    lo = kin.spec.pos_min[[kin.outer_joint, kin.inner_joint]]
    hi = kin.spec.pos_max[[kin.outer_joint, kin.inner_joint]]
    return k, frame, ve, coeffs, lo, hi


def oracle_solutions(kin, axis):
    k, frame, ve, coeffs, _, _ = oracle_constants(kin)
    t = np.asarray(axis, dtype=float)
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    ut, tw, tx = (t @ frame.T).T
    one_k2 = 1.0 - k * k
    alpha = (ut - k * ve) / one_k2
    beta = (ve - k * ut) / one_k2
    sin2 = tw * tw + tx * tx
    r2 = ((ut * ut - alpha * alpha - beta * beta - 2.0 * alpha * beta * k) + sin2) / one_k2
    bad = np.flatnonzero(~(r2 >= -1e-9))
    if bad.size:
        i = int(bad[0])
        raise KinematicsError(f"sample {i}: tool axis ({t[i, 0]:.6g}, {t[i, 1]:.6g}, {t[i, 2]:.6g}) cannot be "
                              f"reached by the rotary axes of this machine")
    r = np.sqrt(np.maximum(r2, 0.0))
    a1, a2, b1, b2 = coeffs
    out = np.empty((t.shape[0], 2, 2))
    for s, sign in enumerate((1.0, -1.0)):
        sr = sign * r
        out[:, s, 1] = np.arctan2(alpha * a1 + sr * a2, alpha * b1 + sr * b2)
        out[:, s, 0] = np.arctan2(beta * tw + sr * tx, sr * tw - beta * tx)
    return out, np.sqrt(sin2), r


def oracle_angle_about(axis, a, b):
    a_p = a - np.sum(a * axis, axis=-1, keepdims=True) * axis
    b_p = b - np.sum(b * axis, axis=-1, keepdims=True) * axis
    return np.arctan2(np.sum(axis * np.cross(a_p, b_p), axis=-1), np.sum(a_p * b_p, axis=-1))


def oracle_best_inner(kin, axis, theta_outer):
    back = qrotate(rotation_quat(kin.axis_outer, -theta_outer), axis)
    return oracle_angle_about(kin.axis_inner, kin.tool_zero, back)


def oracle_choose_branch(kin, unwrapped, seed):
    _, _, _, _, lo, hi = oracle_constants(kin)
    dist = np.max(np.abs(unwrapped[0] - seed[None]), axis=-1)
    continuous = dist <= CONTINUITY_RAD
    within = np.all((unwrapped >= lo - 1e-12) & (unwrapped <= hi + 1e-12), axis=(0, 2))
    cost = np.sum((unwrapped[0] - seed[None]) ** 2, axis=-1)
    if continuous.any() and not continuous.all():
        keys = [(not continuous[b], cost[b]) for b in range(2)]
    else:
        keys = [(not within[b], cost[b]) for b in range(2)]
    return int(min(range(2), key=lambda b: keys[b]))


def oracle_rotary_from_axis(kin, axis, seed_outer, seed_inner, end_outer=None, want_error=True):
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    n = axis.shape[0]
    if n == 0:
        empty = np.zeros(0)
        return empty, empty.copy(), (np.zeros(0, bool), empty.copy(), np.zeros(0, np.int8))
    cand, sin_pole, r = oracle_solutions(kin, axis)
    near_pole = sin_pole < np.sin(kin.pole_rad)
    valid = np.flatnonzero(~near_pole)
    seed = np.array([seed_outer, seed_inner])
    branch = np.full(n, -1, dtype=np.int8)
    idx, outer, inner = [np.array([-1])], [np.array([seed_outer])], [np.array([seed_inner])]
    if valid.size:
        c = cand[valid]
        rv = r[valid]
        check = np.flatnonzero(np.minimum(rv[1:], rv[:-1]) < 0.25)
        swap = np.zeros(c.shape[0] - 1, dtype=bool)
        if check.size:
            d = wrap_angle(c[check + 1, :, None, :] - c[check, None, :, :])
            cost = np.sum(d * d, axis=-1)
            swap[check] = cost[:, 0, 1] + cost[:, 1, 0] < cost[:, 0, 0] + cost[:, 1, 1]
        parity = np.concatenate(([0], np.cumsum(swap) % 2)).astype(int)
        if swap.any():
            rows = np.arange(c.shape[0])
            curves = np.stack((c[rows, parity], c[rows, 1 - parity]), axis=1)
        else:
            curves = c
        first = seed + wrap_angle(curves[0] - seed)
        steps = wrap_angle(np.diff(curves, axis=0))
        unwrapped = first[None] + np.concatenate((np.zeros((1, 2, 2)), np.cumsum(steps, axis=0)), axis=0)
        b = oracle_choose_branch(kin, unwrapped, seed)
        chosen = unwrapped[:, b]
        branch[valid] = np.where(parity == 0, b, 1 - b)
        idx.append(valid)
        outer.append(chosen[:, 0])
        inner.append(chosen[:, 1])
    if end_outer is not None and near_pole[-1]:
        idx.append(np.array([n - 1]))
        outer.append(np.array([float(end_outer)]))
        inner.append(inner[-1][-1:])
    idx, outer, inner = np.concatenate(idx), np.concatenate(outer), np.concatenate(inner)
    th_o = np.interp(np.arange(n), idx, outer)
    inner_ref = np.interp(np.arange(n), idx, inner)
    th_i = inner_ref.copy()
    if valid.size:
        th_i[valid] = chosen[:, 1]
    if near_pole.any():
        p = np.flatnonzero(near_pole)
        best = oracle_best_inner(kin, axis[p], th_o[p])
        th_i[p] = inner_ref[p] + wrap_angle(best - inner_ref[p])
    rows = np.arange(n) if want_error else np.flatnonzero(near_pole)
    err = np.full(n, np.nan)
    if rows.size:
        achieved = qrotate(kin.orientation(th_o[rows], th_i[rows]), kin.tool_direction)
        err[rows] = vector_angle(achieved, axis[rows])
    return th_o, th_i, (near_pole, err, branch)


def oracle_linear_from_tip(kin, tip, theta_outer, theta_inner):
    tip = np.asarray(tip, dtype=float)
    if isinstance(kin, TableRotaryTilting):
        q_second = rotation_quat(kin.axis_outer, theta_outer)
        q_first = rotation_quat(kin.axis_inner, theta_inner)
        back = qrotate(qconj(q_second), tip - kin.second_point)
        m = kin.first_point + qrotate(qconj(q_first), back - (kin.first_point - kin.second_point))
        return m + kin.tool_length_mm * kin.tool_direction
    axis = qrotate(kin.orientation(theta_outer, theta_inner), kin.tool_direction)   # eq37_quat on a ThesisHead
    return tip + kin.reach_mm * axis


def oracle_inverse_tcp(kin, tip_mm, rotary):
    tip_mm = np.asarray(tip_mm, dtype=float)
    rotary = np.asarray(rotary, dtype=float)
    shape = np.broadcast_shapes(tip_mm.shape[:-1], rotary.shape[:-1])
    joints = np.empty(shape + (kin.n_joints,))
    joints[..., kin.rotary_index] = np.broadcast_to(rotary, shape + rotary.shape[-1:])
    th_o = joints[..., kin.outer_joint]
    th_i = joints[..., kin.inner_joint]
    joints[..., kin.linear_index] = oracle_linear_from_tip(kin, np.broadcast_to(tip_mm, shape + (3,)), th_o, th_i)
    return joints


def oracle_inverse(kin, tip_mm, quat, seed, end_joints=None):
    tip_mm = np.atleast_2d(np.asarray(tip_mm, dtype=float))
    quat = np.atleast_2d(np.asarray(quat, dtype=float))
    seed = np.asarray(seed, dtype=float).reshape(-1)
    norm2 = np.sum(quat * quat, axis=-1)
    bad = np.flatnonzero(~(np.isfinite(norm2) & (norm2 > 1e-300)) | ~np.all(np.isfinite(tip_mm), axis=-1))
    if bad.size:
        i = int(bad[0])
        raise KinematicsError(f"sample {i}: tip {tip_mm[i].tolist()} / orientation {quat[i].tolist()} is not a pose "
                              f"(zero or non-finite values)")
    axis = qrotate(quat, kin.tool_direction)
    end_outer = None if end_joints is None else np.asarray(end_joints, float)[kin.outer_joint]
    th_o, th_i, info = oracle_rotary_from_axis(kin, axis, seed[kin.outer_joint], seed[kin.inner_joint], end_outer)
    rotary = np.empty((tip_mm.shape[0], len(kin.rotary_index)))
    pos = {j: i for i, j in enumerate(kin.rotary_index)}
    rotary[:, pos[kin.outer_joint]] = th_o
    rotary[:, pos[kin.inner_joint]] = th_i
    return oracle_inverse_tcp(kin, tip_mm, rotary), info


# ------------------------------------------------------------------------------------------------
# comparison helpers
# ------------------------------------------------------------------------------------------------

def assert_close_joints(kin, got, want, cond=None):
    """Joints equal to rounding: RAD_TOL, MM_TOL relative to the values, plus where given the conditioning
    ``cond`` (n,) (rad: how far a change of the tool axis by rounding moves the angles of a sample; the two
    solutions of Eq. (1) meet at r = 0 and the outer angle is free at the pole)."""
    rot, lin = kin.rotary_index, kin.linear_index
    scale = np.maximum(1.0, np.abs(want))
    extra = np.zeros(got.shape[:-1]) if cond is None else cond
    d_rot = np.abs(got[..., rot] - want[..., rot]) - extra[..., None]
    d_lin = np.abs(got[..., lin] - want[..., lin]) - 2e3 * extra[..., None]
    assert np.all(d_rot <= RAD_TOL * scale[..., rot]), np.max(d_rot)
    assert np.all(d_lin <= MM_TOL * scale[..., lin]), np.max(d_lin)


def conditioning(kin, quat):
    """1e-13 / ((1 - k^2) min(r, sin_pole)) per sample (capped at 1e-6 rad), from the oracle's Eq. (1)."""
    k = oracle_constants(kin)[0]
    _, sin_pole, r = oracle_solutions(kin, qrotate(quat, kin.tool_direction))
    return np.minimum(1e-13 / np.maximum((1.0 - k * k) * np.minimum(r, sin_pole), 1e-300), 1e-6)


def assert_same_inverse(kin, tip, quat, seed, end_joints=None):
    """Kernel inverse (with and without return_info) = oracle, or both raise the same KinematicsError."""
    try:
        want, (near, err, branch) = oracle_inverse(kin, tip, quat, seed, end_joints)
    except KinematicsError as exc:
        with pytest.raises(KinematicsError) as got_exc:
            kin.inverse(tip, quat, seed, end_joints=end_joints)
        assert str(got_exc.value) == str(exc)
        return str(exc)
    got, info = kin.inverse(tip, quat, seed, end_joints=end_joints, return_info=True)
    assert got.shape == want.shape
    assert_close_joints(kin, got, want, conditioning(kin, np.atleast_2d(quat)))
    assert np.array_equal(info.near_pole, near)
    assert np.array_equal(info.branch, branch) and info.branch.dtype == np.int8
    assert np.allclose(info.axis_error_rad, err, rtol=0, atol=1e-12, equal_nan=True)
    assert np.array_equal(kin.inverse(tip, quat, seed, end_joints=end_joints), got)
    return None


def make_spec(names=("x", "y", "z", "a", "c"), lo_deg=(-100.0, -3600.0), hi_deg=(50.0, 3600.0)):
    rotary = np.array([n in "abc" for n in names])
    pos_min = np.full(len(names), -1000.0)
    pos_max = np.full(len(names), 1000.0)
    rot = np.flatnonzero(rotary)
    pos_min[rot] = np.radians(lo_deg)
    pos_max[rot] = np.radians(hi_deg)
    return JointSpec("test", tuple(names), tuple(names), rotary, pos_min, pos_max)


def random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_kinematics(rng):
    """A head or table machine with axes at random angles (not parallel), random joint order and limits."""
    names = list(rng.permutation(["x", "y", "z", "a", "c"]))
    spec = make_spec(tuple(names), lo_deg=(rng.uniform(-200, -20), -3600.0), hi_deg=(rng.uniform(20, 200), 3600.0))
    d1 = random_unit(rng)
    d2 = random_unit(rng)
    while abs(d1 @ d2) > 0.95:
        d2 = random_unit(rng)
    tool = random_unit(rng)
    pole = np.radians(rng.choice([0.0, 0.02, 0.5]))
    a, c = names.index("a"), names.index("c")
    if rng.random() < 0.5:
        fixed = qfrom_axis_angle(random_unit(rng), rng.uniform(-np.pi, np.pi))
        return SpindleHead(spec, c, d1, a, d2, fixed_rotation=fixed, tool_direction=tool,
                           pivot_mm=rng.uniform(0, 300), tool_length_mm=rng.uniform(-20, 80), pole_rad=pole)
    return TableRotaryTilting(spec, a, d1, rng.uniform(-50, 50, 3), c, d2, rng.uniform(-50, 50, 3),
                              tool_direction=tool, tool_length_mm=rng.uniform(-20, 80), pole_rad=pole)


def path_joints(kin, rng, n):
    """A smooth joint path (rotary joints wandering by up to a few turns), as (n, nj)."""
    nj = kin.n_joints
    s = np.linspace(0.0, 1.0, n)[:, None]
    a, b = rng.uniform(-1, 1, (2, nj)) * np.where(kin.rotary, 4.0, 200.0)
    wiggle = np.sin(s * rng.uniform(1, 12, nj) + rng.uniform(0, 6, nj)) * np.where(kin.rotary, 0.5, 20.0)
    return a + (b - a) * s + wiggle


def pose_batch(kin, joints, rng, spin=True):
    tip, quat = kin.forward(joints)
    if spin:   # orientations off the machine's manifold, of any scale and sign: the axis is what counts
        q_spin = qfrom_axis_angle(kin.tool_direction[None], rng.uniform(-np.pi, np.pi, len(quat)))
        quat = qmul(quat, q_spin) * rng.choice([-1.0, 1.0], (len(quat), 1)) * rng.uniform(0.2, 5.0, (len(quat), 1))
    return tip, quat


def pole_joints(kin, theta_inner_pole):
    """Joints (n, nj) whose tool axis lies on the pole, sweeping the outer angle."""
    j = np.zeros((7, kin.n_joints))
    j[:, kin.linear_index] = [10.0, -5.0, 3.0]
    j[:, kin.inner_joint] = theta_inner_pole
    j[:, kin.outer_joint] = np.linspace(-1.0, 2.0, 7)
    return j


# ------------------------------------------------------------------------------------------------
# tests
# ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("seed_kind", ["path", "far", "other_branch"])
def test_shipped_machines_paths_match_oracle(name, seed_kind):
    kin = load_machine(name).kinematics
    rng = np.random.default_rng(abs(hash((name, seed_kind))) % 2**32)
    for _ in range(4):
        joints = path_joints(kin, rng, 700)
        tip, quat = pose_batch(kin, joints, rng)
        seed = joints[0].copy()
        if seed_kind == "far":
            seed[kin.rotary_index] += rng.uniform(1.0, 3.0, 2)
        elif seed_kind == "other_branch":
            cand, _ = kin.axis_solutions(kin.tool_axis(quat[:1]))
            seed[[kin.outer_joint, kin.inner_joint]] = cand[0, 1] + 0.01
        assert_same_inverse(kin, tip, quat, seed)
        assert_same_inverse(kin, tip[::-1], quat[::-1], seed)


@pytest.mark.parametrize("name", SHIPPED)
def test_pole_zone_matches_oracle(name):
    """Batches through, starting in, ending in and lying wholly in the pole zone, with and without end_joints."""
    kin = load_machine(name).kinematics
    # inner angle that puts the tool axis on the pole: a solution of Eq. (1) for t = u
    cand, sin_pole = kin.axis_solutions(kin.axis_outer[None])
    assert sin_pole[0] < 1e-12
    pole_in = cand[0, 0, 1]
    rng = np.random.default_rng(7)
    n = 400
    joints = np.zeros((n, kin.n_joints))
    joints[:, kin.linear_index] = rng.uniform(-50, 50, 3)
    s = np.linspace(-1.0, 1.0, n)
    joints[:, kin.outer_joint] = 0.3 + 2.0 * s
    joints[:, kin.inner_joint] = pole_in + np.radians(0.05) * np.sin(5 * s) * (1 + s)
    tip, quat = kin.forward(joints)
    end = joints[-1] + 0.2
    end_far = end.copy()
    end_far[kin.outer_joint] += 20.0            # also the inner angle's anchor must be the last one, not this
    for lo, hi in [(0, n), (150, n), (0, 150), (160, 200), (170, 190), (100, 300)]:
        for seed in (joints[lo], joints[lo] + 0.5):
            for end_joints in (None, end, end_far):
                assert_same_inverse(kin, tip[lo:hi], quat[lo:hi], seed, end_joints)
    # the pole exactly, every sample
    pj = pole_joints(kin, pole_in)
    ptip, pquat = kin.forward(pj)
    for end_joints in (None, pj[-1] + 1.0, pj[-1] + 20.0):
        assert_same_inverse(kin, ptip, pquat, pj[0], end_joints)
        joints_got, info = kin.inverse(ptip, pquat, pj[0], end_joints=end_joints, return_info=True)
        assert info.near_pole.all() and np.all(info.branch == -1)


def test_rotary_from_axis_and_axis_solutions_match_oracle():
    kin = load_machine("thesis-ac-head").kinematics
    rng = np.random.default_rng(11)
    joints = path_joints(kin, rng, 500)
    joints[200:260, kin.inner_joint] = 1e-6 * rng.normal(size=60)           # a stretch in the pole zone
    axis = kin.tool_axis(kin.forward(joints)[1]) * rng.uniform(0.5, 2.0, (500, 1))
    for want_error in (True, False):
        for end_outer in (None, 1.5):
            th_o, th_i, info = kin.rotary_from_axis(axis, joints[0, kin.outer_joint], joints[0, kin.inner_joint],
                                                    end_outer, want_error=want_error)
            o_o, o_i, (near, err, branch) = oracle_rotary_from_axis(kin, axis, joints[0, kin.outer_joint],
                                                                    joints[0, kin.inner_joint], end_outer, want_error)
            assert np.max(np.abs(th_o - o_o)) < RAD_TOL * 100 and np.max(np.abs(th_i - o_i)) < RAD_TOL * 100
            assert np.array_equal(info.near_pole, near) and np.array_equal(info.branch, branch)
            assert np.array_equal(np.isnan(info.axis_error_rad), np.isnan(err))
            assert np.allclose(info.axis_error_rad, err, atol=1e-12, equal_nan=True)
    cand, sin_pole = kin.axis_solutions(axis)
    o_cand, o_sin, _ = oracle_solutions(kin, axis)
    assert np.max(np.abs(cand - o_cand)) < 1e-14 and np.max(np.abs(sin_pole - o_sin)) < 1e-15
    th_o, th_i, info = kin.rotary_from_axis(np.zeros((0, 3)), 0.0, 0.0)
    assert th_o.shape == th_i.shape == info.near_pole.shape == info.branch.shape == (0,)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["path", "far", "random_quats"]))
def test_random_geometries_match_oracle(rng_seed, kind):
    """Axes at any angle: the labels of the two solutions trade places near the edge of the reachable cone
    (r -> 0), unreachable axes raise, branch choice by limits where the seed is far."""
    rng = np.random.default_rng(rng_seed)
    kin = random_kinematics(rng)
    n = int(rng.integers(1, 400))
    joints = path_joints(kin, rng, n)
    tip, quat = pose_batch(kin, joints, rng)
    seed = joints[0] + np.where(kin.rotary, rng.normal(0, 0.01, kin.n_joints), 0.0)
    if kind == "far":
        seed = seed + np.where(kin.rotary, rng.uniform(-4, 4, kin.n_joints), 0.0)
    elif kind == "random_quats":   # a smooth random walk of orientations, some of them unreachable
        quat = np.cumsum(rng.normal(0, 0.05, (n, 4)), axis=0) + rng.normal(size=4)
    assert_same_inverse(kin, tip, quat, seed)
    rot = rng.uniform(-7, 7, (n, 2))
    assert_close_joints(kin, kin.inverse_tcp(tip, rot), oracle_inverse_tcp(kin, tip, rot))


def shortest_arc(d, axes):
    """Unit quaternions (n, 4) rotating the unit vector d onto each unit axis (n, 3) (none antiparallel)."""
    q = np.concatenate((np.cross(d, axes), 1.0 + axes @ d[:, None]), axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@pytest.mark.parametrize("name", SHIPPED)
def test_label_swaps_through_the_pole_match_oracle(name):
    """Tool axes sweeping across the pole on great circles that miss it by less than the zone: the two
    solutions trade labels between the samples on either side of the zone, where r is small; the swaps, the
    zone and the branch are the oracle's."""
    kin = load_machine(name).kinematics
    rng = np.random.default_rng(19)
    u = kin.axis_outer
    swaps = 0
    for _ in range(12):
        p = np.cross(u, random_unit(rng))
        p /= np.linalg.norm(p)
        miss = rng.uniform(0.0, 0.9) * kin.pole_rad * rng.choice([-1.0, 1.0])
        s = np.linspace(-1.0, 1.0, int(rng.integers(50, 600)))[:, None] * np.radians(rng.uniform(0.5, 20.0))
        axes = np.cos(s) * (np.cos(miss) * u + np.sin(miss) * np.cross(u, p)) + np.sin(s) * p
        quat = shortest_arc(kin.tool_direction, axes)
        tip = rng.uniform(-50, 50, (len(quat), 3))
        seed = np.zeros(kin.n_joints)
        seed[kin.rotary_index] = rng.uniform(-3, 3, 2)
        assert_same_inverse(kin, tip, quat, seed)
        branch = kin.inverse(tip, quat, seed, return_info=True)[1].branch
        swaps += int(np.count_nonzero(np.diff(branch[branch >= 0])))
    assert swaps > 0


def test_cone_edge_of_a_nutating_head_matches_oracle():
    """A 45-deg nutating head: paths that graze the edge of its reachable cone (the tool 90 deg from the C
    axis, r -> 0, the two solutions meet); axes beyond the cone raise the oracle's error at the same sample."""
    spec = make_spec(lo_deg=(-3600.0, -3600.0), hi_deg=(3600.0, 3600.0))
    d2 = np.array([0.0, np.sqrt(0.5), np.sqrt(0.5)])
    kin = SpindleHead(spec, 4, [0.0, 0.0, 1.0], 3, d2, tool_direction=[0.0, 0.0, 1.0], pivot_mm=120.0,
                      pole_rad=np.radians(0.02))
    rng = np.random.default_rng(5)
    for _ in range(20):
        n = 300
        joints = np.zeros((n, 5))
        joints[:, kin.outer_joint] = np.cumsum(rng.normal(0, 0.02, n)) + rng.uniform(-3, 3)
        joints[:, kin.inner_joint] = np.pi + rng.uniform(0.05, 0.4) * np.cos(np.linspace(0, rng.uniform(2, 9), n))
        tip, quat = kin.forward(joints)
        assert_same_inverse(kin, tip, quat, joints[0])
        bad_q = quat.copy()
        bad_q[n // 2 + 3] = qfrom_axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(rng.uniform(91.0, 180.0)))
        assert f"sample {n // 2 + 3}: tool axis" in assert_same_inverse(kin, tip, bad_q, joints[0])
        # a bad pose after the unreachable sample is reported first, as the oracle checks poses first
        bad_q[n - 2] = np.nan
        assert f"sample {n - 2}: tip" in assert_same_inverse(kin, tip, bad_q, joints[0])


@pytest.mark.parametrize("name", SHIPPED)
def test_errors_and_edge_cases_match_oracle(name):
    kin = load_machine(name).kinematics
    rng = np.random.default_rng(3)
    joints = path_joints(kin, rng, 20)
    tip, quat = kin.forward(joints)
    for k in (0, 7, 19):
        bad = quat.copy()
        bad[k] = 0.0
        assert f"sample {k}:" in assert_same_inverse(kin, tip, bad, joints[0])
        bad_tip = tip.copy()
        bad_tip[k, 1] = np.nan
        assert f"sample {k}:" in assert_same_inverse(kin, bad_tip, quat, joints[0])
        inf_q = quat.copy()
        inf_q[k, 3] = np.inf
        assert f"sample {k}:" in assert_same_inverse(kin, tip, inf_q, joints[0])
    # one sample, and one sample as 1-D arrays
    assert_same_inverse(kin, tip[:1], quat[:1], joints[0])
    assert np.allclose(kin.inverse(tip[0], quat[0], joints[0]), oracle_inverse(kin, tip[:1], quat[:1], joints[0])[0][0],
                       atol=MM_TOL)
    # empty batch
    out, info = kin.inverse(np.zeros((0, 3)), np.zeros((0, 4)), joints[0], return_info=True)
    assert out.shape == (0, kin.n_joints) and info.near_pole.shape == (0,)
    # views, Fortran order, read-only and integer inputs give the same joints
    want = kin.inverse(tip, quat, joints[0])
    wide = np.zeros((20, 8))
    wide[:, ::2] = quat
    ro_tip = tip.copy()
    ro_tip.flags.writeable = False
    for t, q in [(np.asfortranarray(tip), np.asfortranarray(quat)), (ro_tip, wide[:, ::2]), (tip[::1], quat[::1])]:
        assert np.array_equal(kin.inverse(t, q, joints[0]), want)
    assert np.array_equal(kin.inverse(np.round(tip).astype(int), quat, joints[0]),
                          kin.inverse(np.round(tip), quat, joints[0]))


@pytest.mark.parametrize("name", SHIPPED)
def test_inverse_tcp_and_linear_from_tip_match_oracle(name):
    kin = load_machine(name).kinematics
    rng = np.random.default_rng(13)
    tip = rng.uniform(-300, 300, (50, 3))
    rot = rng.uniform(-20, 20, (50, 2))
    assert_close_joints(kin, kin.inverse_tcp(tip, rot), oracle_inverse_tcp(kin, tip, rot))
    # broadcasting: one tip, many angles; many tips, one angle pair; a grid; scalars
    for t, r in [(tip[0], rot), (tip, rot[0]), (tip.reshape(5, 10, 3), rot[:10]), (tip[3], rot[3]),
                 (tip.reshape(5, 10, 3)[:, :1], rot.reshape(5, 10, 2))]:
        got = kin.inverse_tcp(t, r)
        want = oracle_inverse_tcp(kin, t, r)
        assert got.shape == want.shape
        assert_close_joints(kin, got, want)
    th_o, th_i = rot[:, 0], rot[:, 1]
    got = kin.linear_from_tip(tip, th_o, th_i)
    want = oracle_linear_from_tip(kin, tip, th_o, th_i)
    assert got.shape == want.shape and np.max(np.abs(got - want)) < MM_TOL * 300
    assert np.allclose(kin.linear_from_tip(tip[0], 0.3, -0.2), oracle_linear_from_tip(kin, tip[0], 0.3, -0.2),
                       rtol=0, atol=MM_TOL)
    assert kin.inverse_tcp(np.zeros((0, 3)), np.zeros((0, 2))).shape == (0, kin.n_joints)
    with pytest.raises(KinematicsError):
        kin.inverse_tcp(tip[:, :2], rot)


def test_thesis_head_linear_joints_follow_eq37():
    """The head kernel multiplies R(C) Rx(90) R(A) out in Hamilton products; the ThesisHead's orientation is
    Eq. 3.7's closed form: the same rotation, so the same linear joints to rounding."""
    kin = load_machine("thesis-ac-head").kinematics
    assert isinstance(kin, ThesisHead)
    rng = np.random.default_rng(17)
    tip = rng.uniform(-300, 300, (1000, 3))
    rot = rng.uniform(-30, 30, (1000, 2))
    got = kin.inverse_tcp(tip, rot)
    tip_back = kin.tip_from_joints(got[:, kin.linear_index], got[:, kin.outer_joint], got[:, kin.inner_joint])
    assert np.max(np.abs(tip_back - tip)) < 1e-11


def ORACLE_tool_axis_jacobian(kin, theta_outer, theta_inner):
    q_o = rotation_quat(kin.axis_outer, theta_outer)
    w = qrotate(rotation_quat(kin.axis_inner, theta_inner), kin.tool_zero)
    t = qrotate(q_o, w)
    return q_o, w, t, np.cross(kin.axis_outer, t), qrotate(q_o, np.cross(kin.axis_inner, w))


@pytest.mark.parametrize("name", SHIPPED)
def test_tool_axis_jacobian_matches_oracle_and_differences(name):
    kin = load_machine(name).kinematics
    rng = np.random.default_rng(7)
    th_o, th_i = rng.uniform(-7.0, 7.0, (40, 3)), rng.uniform(-7.0, 7.0, (40, 3))
    got = kin.tool_axis_jacobian(th_o, th_i)
    for g, w in zip(got, ORACLE_tool_axis_jacobian(kin, th_o, th_i)):
        assert g.shape == w.shape
        np.testing.assert_array_equal(g, w)
    # the columns are the partial derivatives of t (central differences), and scalars broadcast
    h = 1e-6
    t_plus_o = kin.tool_axis_jacobian(th_o + h, th_i)[2]
    t_minus_o = kin.tool_axis_jacobian(th_o - h, th_i)[2]
    t_plus_i = kin.tool_axis_jacobian(th_o, th_i + h)[2]
    t_minus_i = kin.tool_axis_jacobian(th_o, th_i - h)[2]
    np.testing.assert_allclose((t_plus_o - t_minus_o) / (2 * h), got[3], atol=1e-9)
    np.testing.assert_allclose((t_plus_i - t_minus_i) / (2 * h), got[4], atol=1e-9)
    assert [c.shape for c in kin.tool_axis_jacobian(0.3, np.zeros(2))] == [(2, 4), (2, 3), (2, 3), (2, 3), (2, 3)]
