"""The subdivision path's compiled evaluation against the numpy formulas it replaced (kept here as the ORACLE).

Location of the quintic piece, the quintic Hermite basis and the curve's jets, the pose and its derivatives
(``screw``: the dual velocity and its derivative; ``separate``: the quotient rule of R / |R|), the exact key
poses at integer u, (R, (1/2) P R) of a ``separate`` path, the dual velocity, the feed speed and the joint jets:
each kernel equals the oracle to rounding on random and edge-case inputs, with the oracle's errors.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncmotion.errors import MotionError
from cncmotion.geometry.dualvel import dual_velocity, dual_velocity_derivative, vec_mul_conj
from cncmotion.geometry.quat import qfrom_axis_angle, qmul, qnormalize
from cncmotion.interpolate import subdivision as S
from cncmotion.interpolate.subdivision import quintic, refine
from cncmotion.interpolate.base import KeyPoses
from cncmotion.kinematics.rates import directional_jets as _directional_jets, inverse_by_option, rotary_rates_by_option
from cncmotion.interpolate.base import MEASURE_ROTARY, MEASURE_XYZ
from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs
from cncmotion.machine import load_machine
from cncmotion.synthetic import short_block_program

EPS = np.finfo(float).eps


# --------------------------------------------------------------------------------------------------
# ORACLE: the numpy code of cncmotion/interpolate/subdivision.py before the kernels
# --------------------------------------------------------------------------------------------------

def oracle_locate(curve, u):
    u = np.asarray(u, dtype=float)
    n_span = curve.n_intervals
    slack = 1e-9 * max(1.0, float(n_span))
    inside = np.isfinite(u) & (u >= -slack) & (u <= n_span + slack)
    if not np.all(inside):
        bad = u[~inside].ravel()[0]
        raise MotionError(f"subdivision path evaluated at u = {bad!r} outside [0, {n_span}]")
    u = np.clip(u, 0.0, float(n_span))
    span = np.minimum(np.floor(u).astype(np.int64), n_span - 1)
    level = curve.levels[span]
    steps = (1 << level).astype(float)
    x = (u - span) * steps
    j = np.minimum(np.floor(x).astype(np.int64), (1 << level) - 1)
    return u, span, steps, j, x - j


def oracle_pieces(curve, u, order):
    u, span, steps, j, s = oracle_locate(curve, u)
    block = curve._pairs[curve._offset[span] + j]
    out = [np.einsum("...k,...kc->...c", quintic._quintic_basis(s, 0), block)]
    if order >= 1:
        out.append(np.einsum("...k,...kc->...c", quintic._quintic_basis(s, 1) * steps[..., None], block))
    if order >= 2:
        out.append(np.einsum("...k,...kc->...c", quintic._quintic_basis(s, 2) * (steps * steps)[..., None], block))
    return u, span, out


def oracle_omega_times(omega, q):
    return np.concatenate((q[..., 3:4] * omega + np.cross(omega, q[..., :3]),
                           -np.sum(omega * q[..., :3], axis=-1, keepdims=True)), axis=-1)


def oracle_screw_pose(q, order):
    real = q[0][..., :4]
    norm2 = np.sum(real * real, axis=-1, keepdims=True)
    unit = real / np.sqrt(norm2)
    tip = 2.0 * vec_mul_conj(q[0][..., 4:], real) / norm2
    if order == 0:
        return tip, unit
    omega, v0 = dual_velocity(q[0], q[1])
    tip1 = v0 + np.cross(omega, tip)
    quat1 = 0.5 * oracle_omega_times(omega, unit)
    if order == 1:
        return tip1, quat1
    d_omega, d_v0 = dual_velocity_derivative(q[0], q[1], q[2])
    tip2 = d_v0 + np.cross(d_omega, tip) + np.cross(omega, tip1)
    quat2 = 0.5 * (oracle_omega_times(d_omega, unit) + oracle_omega_times(omega, quat1))
    return tip2, quat2


def oracle_unit_derivatives(q, order):
    r = q[0][..., 3:7]
    norm = np.linalg.norm(r, axis=-1, keepdims=True)
    unit = r / norm
    if order == 0:
        return unit
    r1 = q[1][..., 3:7]
    n1 = np.sum(unit * r1, axis=-1, keepdims=True)
    unit1 = (r1 - unit * n1) / norm
    if order == 1:
        return unit1
    r2 = q[2][..., 3:7]
    n2 = (np.sum(r1 * r1, axis=-1, keepdims=True) + np.sum(r * r2, axis=-1, keepdims=True) - n1 * n1) / norm
    return (r2 - 2.0 * unit1 * n1 - unit * n2) / norm


def oracle_tip_dq(q, order):
    p = [c[..., :3] for c in q]
    r = [c[..., 3:7] for c in q]
    pure = [np.concatenate((c, np.zeros(c.shape[:-1] + (1,))), axis=-1) for c in p]
    if order == 0:
        dual = 0.5 * qmul(pure[0], r[0])
    elif order == 1:
        dual = 0.5 * (qmul(pure[1], r[0]) + qmul(pure[0], r[1]))
    else:
        dual = 0.5 * (qmul(pure[2], r[0]) + 2.0 * qmul(pure[1], r[1]) + qmul(pure[0], r[2]))
    return np.concatenate((r[order], dual), axis=-1)


def oracle_pose(path, u, order):
    u, span, q = oracle_pieces(path.curve, u, order)
    if path.position == "screw":
        tip, quat = oracle_screw_pose(q, order)
        if order == 0:
            tip = tip + path._frame_rows[span]
    else:
        tip, quat = q[order][..., :3], oracle_unit_derivatives(q, order)
    if order == 0:
        at_key = u == np.rint(u)
        if np.any(at_key):
            k = np.round(u[at_key]).astype(np.int64)
            tip[at_key] = path._key_tip[k]
            quat[at_key] = path._key_quat[k]
    return tip, quat


def oracle_homogeneous(path, u, order):
    u, span, q = oracle_pieces(path.curve, u, order)
    if path.position == "screw":
        return refine._shift_frame(q[order], path._frame_rows[span])
    return oracle_tip_dq(q, order)


def oracle_dual_velocity(path, u):
    u, span, q = oracle_pieces(path.curve, u, 1)
    if path.position == "screw":
        omega, v0 = dual_velocity(q[0], q[1])
        return omega, v0 - np.cross(omega, path._frame_rows[span])
    return dual_velocity(oracle_tip_dq(q, 0), oracle_tip_dq(q, 1))


def oracle_piece_u(path, piece, w):
    piece = np.asarray(piece, dtype=np.int64).reshape(-1)
    w = np.asarray(w, dtype=float).reshape(-1)
    k = path.knots[piece + 1] - path.knots[piece]
    u = np.clip(path.knots[piece] + w * k, path.knots[0], path.knots[-1])
    return piece, u, k


def oracle_joint_jets(path, u, seed_joints, second=True):
    kin = path.kinematics
    u = np.asarray(u, dtype=float).reshape(-1)
    order = np.argsort(u, kind="stable")
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    us = u[order]
    tip, q = oracle_pose(path, us, 0)
    joints = inverse_by_option(path.ik, kin, tip, q, seed_joints, "subdivision")
    tip1, q1 = oracle_pose(path, us, 1)
    tip2, q2 = oracle_pose(path, us, 2) if second else (np.zeros_like(tip), np.zeros_like(q))
    ri, li = np.asarray(kin.rotary_index), np.asarray(kin.linear_index)
    rot = joints[:, ri]
    rot1, rot2 = rotary_rates_by_option(path.ik, q, q1, q2, rot, kin, second)
    lin1, lin2 = _directional_jets(lambda a, b: kin.inverse_tcp(a, b)[:, li], tip, rot, tip1, rot1, tip2, rot2,
                                   second)
    d1 = np.empty_like(joints)
    d2 = np.empty_like(joints)
    d1[:, ri], d2[:, ri] = rot1, rot2
    d1[:, li], d2[:, li] = lin1, lin2
    return joints[inverse], d1[inverse], d2[inverse]


def oracle_feed_speed(path, piece, w, measure):
    piece, u, k = oracle_piece_u(path, piece, w)
    measure = np.broadcast_to(np.asarray(measure).reshape(-1), u.shape)
    speed = np.empty(u.shape)
    tip_rows = np.flatnonzero((measure == MEASURE_XYZ) & path.tcp)
    if tip_rows.size:
        if path.position == "separate":
            tip1 = oracle_pieces(path.curve, u[tip_rows], 1)[2][1][..., :3]
        else:
            tip1 = oracle_pose(path, u[tip_rows], 1)[0]
        speed[tip_rows] = np.linalg.norm(tip1, axis=-1)
    other = np.flatnonzero(~((measure == MEASURE_XYZ) & path.tcp))
    if other.size:
        kin = path.kinematics
        _, d1, _ = oracle_joint_jets(path, u[other], path.key_joints[piece[other[0]]], second=False)
        rot = measure[other] == MEASURE_ROTARY
        speed[other] = np.where(rot, np.linalg.norm(d1[:, kin.rotary_index], axis=-1) * np.degrees(1.0),
                                np.linalg.norm(d1[:, kin.linear_index], axis=-1))
    return speed * k


def oracle_eq45_scaled(win, lo, hi, w):
    return (0.5 * (win[:, lo + 1:hi + 1] - win[:, lo - 1:hi - 1])
            - w * (win[:, lo + 2:hi + 2] - win[:, lo - 2:hi - 2])) / (1.0 - 4.0 * w)


def oracle_segment_distance_to_origin(a, b):
    d = b - a
    dd = np.sum(d * d, axis=-1)
    t = np.clip(-np.sum(a * d, axis=-1) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * d, axis=-1)


_QUARTERS = np.array([0.0, 0.25, 0.5, 0.75])
_B_QUARTER = [quintic._quintic_basis(_QUARTERS, d) for d in range(4)]
_B_END = [quintic._quintic_basis(np.array(1.0), d) for d in range(4)]


def oracle_candidate(win, margin, level, start, n, double, w, key_accels=None):
    steps = 1 << level
    fine_tan = oracle_eq45_scaled(win, margin, margin + steps + 1, w)
    fine_d2 = (win[:, margin - 1:margin + steps] - 2.0 * win[:, margin:margin + steps + 1]
               + win[:, margin + 1:margin + steps + 2])
    if double:
        at_start = start == 0
        at_end = start == n - 2
        fine_tan[at_start, 0] = 0.0
        fine_tan[at_end, -1] = 0.0
        lo, hi = margin, margin + steps
        fine_d2[at_start, 0] = win[at_start, lo] - 2.0 * win[at_start, lo + 1] + win[at_start, lo + 2]
        fine_d2[at_end, -1] = win[at_end, hi] - 2.0 * win[at_end, hi - 1] + win[at_end, hi - 2]
    values = win[:, margin:margin + steps + 1:4]
    tangents = 4.0 * fine_tan[:, ::4]
    accels = 16.0 * fine_d2[:, ::4]
    if key_accels is None:
        key_accels = np.stack((accels[:, 0], accels[:, -1]), axis=1)
    else:
        scale = 0.25 ** (level - 2)
        accels[:, 0] = key_accels[:, 0] * scale
        accels[:, -1] = key_accels[:, 1] * scale
    block = np.stack((values[:, :-1], tangents[:, :-1], accels[:, :-1], values[:, 1:], tangents[:, 1:],
                      accels[:, 1:]), axis=2)
    m, pieces = values.shape[0], values.shape[1] - 1
    at = [np.einsum("qb,mpbc->mpqc", _B_QUARTER[d], block).reshape(m, 4 * pieces, -1) for d in range(4)]
    ends = [np.einsum("b,mbc->mc", _B_END[d], block[:, -1])[:, None] for d in range(4)]
    hermite = np.concatenate((at[0], ends[0]), axis=1)
    f = np.concatenate((at[2], ends[2]), axis=1) / 16.0
    df = np.concatenate((at[3], ends[3]), axis=1) / 64.0
    bend = np.stack((f[:, :-1], f[:, :-1] + df[:, :-1] / 3.0, f[:, 1:] - df[:, 1:] / 3.0, f[:, 1:]), axis=2)
    return values, tangents, accels, hermite, bend, key_accels


def oracle_component_bounds(win, margin, level, w, hermite, bend, parts):
    steps = 1 << level
    exact = win[:, margin:margin + steps + 1]
    out = []
    for sl in parts:
        c = win[:, margin - 2:margin + steps + 3, sl]
        d2 = np.linalg.norm(c[:, :-2] - 2.0 * c[:, 1:-1] + c[:, 2:], axis=-1).max(axis=1)
        h = hermite[..., sl]
        herm = np.linalg.norm(bend[..., sl], axis=-1).max(axis=-1) / 8.0
        at_points = np.linalg.norm(h - exact[..., sl], axis=-1)
        e = (np.maximum(at_points[:, :-1], at_points[:, 1:]) + herm).max(axis=1) + 4.0 * w * d2
        rho = (oracle_segment_distance_to_origin(h[:, :-1], h[:, 1:]) - herm).min(axis=1)
        norms = np.linalg.norm(h, axis=-1)
        sigma = (np.maximum(norms[:, :-1], norms[:, 1:]) + herm).max(axis=1)
        out.append((e, rho, sigma))
    return out


# --------------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------------

def rounding(path_or_curve, order, part="all"):
    """Rounding scale of order-``order`` values: what a piece combines (the data they are formed from, times the
    level step^order, plus the interval frames for a screw path's tip) in units of a few thousand ulps.  ``part``:
    ``quat`` (from the quaternion components only), ``tip`` or ``all``."""
    curve = getattr(path_or_curve, "curve", path_or_curve)
    pairs = curve._pairs
    screw = getattr(path_or_curve, "position", None) == "screw"
    if part == "quat":
        pairs = pairs[..., :4] if screw else pairs[..., 3:7]
    elif part == "tip" and not screw:
        pairs = pairs[..., :3]
    frames = getattr(path_or_curve, "_frame_rows", None)        # screw paths' frames; empty otherwise
    scale = np.abs(pairs).max() + (np.abs(frames).max() if frames is not None and frames.size and part != "quat"
                                   else 0.0) + 1.0
    return 2e3 * EPS * float(1 << int(curve.levels.max())) ** order * scale


def assert_close(got, want, atol):
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    finite = np.isfinite(want)
    np.testing.assert_allclose(got[finite], want[finite], rtol=0.0, atol=atol)


def random_keys(seed, n=12, step_mm=5.0, step_rad=0.3, offset=(300.0, -200.0, 100.0), tcp=False):
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=step_mm, size=(n, 3))
    steps[rng.integers(1, n)] *= 10.0                         # a long block next to short ones: grading splits it
    tip = np.cumsum(steps, axis=0) + np.asarray(offset)
    axis = qnormalize(rng.normal(size=(n, 3)) + [0.0, 0.0, 3.0])
    quat = qfrom_axis_angle(axis, np.cumsum(rng.normal(scale=step_rad, size=n)))
    return KeyPoses(tip_mm=tip, quat=quat, joints=np.zeros((n, 5)), tcp=tcp)


# the 4-point scheme with both end rules, then the 6-point one (the default; tangent ends only)
MODES = [{"scheme": "4point", "ends": e, "position": p, "grade": g, "tol_mm": t, "tol_deg": t}
         for e in ("tangent", "double") for p in ("screw", "separate") for g, t in ((2.0, 1e-3), (0.0, 1e-5))] + [
    {"scheme": "6point", "position": p, "grade": g, "tol_mm": t, "tol_deg": t}
    for p in ("screw", "separate") for g, t in ((2.0, 1e-3), (0.0, 1e-5))]


def edge_parameters(rng, path, n):
    """Random u, every knot and graded key, refined points of some intervals, one ulp either side of them, the
    domain ends and the slack beyond them, shuffled or not."""
    hi = float(path.curve.n_intervals)
    keys = np.arange(path.curve.n_intervals + 1, dtype=float)
    level_u = np.concatenate([i + np.arange(1 << int(k)) / float(1 << int(k))
                              for i, k in enumerate(path.levels[:4].tolist())])
    special = np.concatenate((keys, level_u, path.knots))
    slack = 1e-9 * max(1.0, hi)
    u = np.concatenate((rng.uniform(0.0, hi, n), special, np.nextafter(special, -np.inf),
                        np.nextafter(special, np.inf), [-0.5 * slack, hi + 0.5 * slack, -0.0]))
    return u if rng.random() < 0.5 else np.sort(u)


def machine_path(machine, tcp, seed=0, options=None, n_blocks=30):
    """The longest subdivision run of a short-block program on a shipped machine, and its kinematics."""
    m = load_machine(machine)
    program = short_block_program(m, seed, tcp=tcp, feed=1000.0, n_blocks=n_blocks)
    blocks = motion_blocks(program, m)
    runs = split_runs(blocks, 30.0, "subdivision")
    spans = [(f, s) for f, s, name in zip(runs.first, runs.stop, runs.interpolator) if name == "subdivision"]
    f, s = max(spans, key=lambda r: r[1] - r[0])
    keys = run_keys(blocks, m, f, s)
    return S.build_subdivision(keys, options or {}), m.kinematics


# --------------------------------------------------------------------------------------------------
# the curve and the pose
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("options", MODES)
def test_pieces_pose_homogeneous_and_dual_velocity_equal_the_oracle(options):
    path = S.build_subdivision(random_keys(1), options)
    rng = np.random.default_rng(2)
    u = edge_parameters(rng, path, 3000)
    for order in (0, 1, 2):
        got, want = path.curve.pieces(u, order), oracle_pieces(path.curve, u, order)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        for o, (a, b) in enumerate(zip(got[2], want[2])):
            assert_close(a, b, rounding(path, o))
        point = path(u, order)
        tip, quat = oracle_pose(path, u, order)
        assert_close(point.tip_mm, tip, rounding(path, order, "tip"))
        assert_close(point.quat, quat, rounding(path, order, "quat"))
        assert_close(path.homogeneous(u, order), oracle_homogeneous(path, u, order), rounding(path, order))
    for got, want in zip(path.dual_velocity(u), oracle_dual_velocity(path, u)):
        assert_close(got, want, rounding(path, 1))


@pytest.mark.parametrize("position", ["screw", "separate"])
def test_keys_are_the_key_poses_exactly(position):
    """At a graded key (integer u) the order-0 pose is the key's, bit for bit, as in the oracle."""
    keys = random_keys(3)
    path = S.build_subdivision(keys, {"position": position})
    u = np.arange(path.curve.n_intervals + 1, dtype=float)
    point = path(u)
    tip, quat = oracle_pose(path, u, 0)
    np.testing.assert_array_equal(point.tip_mm, tip)
    np.testing.assert_array_equal(point.quat, quat)
    np.testing.assert_array_equal(path(path.knots).tip_mm, keys.tip_mm)


def test_refined_poses_equal_the_oracle():
    for position in ("screw", "separate"):
        path = S.build_subdivision(random_keys(4), {"position": position})
        u, dq = path.refined_poses()
        want = []
        for i, level in enumerate(path.levels.tolist()):
            pts = path.curve.level_points(i)
            pts = pts if i == len(path.levels) - 1 else pts[:-1]
            want.append(refine._shift_frame(pts, path._frame_rows[i]) if position == "screw" else oracle_tip_dq([pts], 0))
        np.testing.assert_array_equal(dq, np.concatenate(want))
        assert u.shape == (dq.shape[0],)


def test_fourpoint_curve_equals_the_oracle():
    rng = np.random.default_rng(5)
    for ends in ("tangent", "double"):
        for dim in (1, 3, 5):
            curve = S.fourpoint_curve(np.cumsum(rng.normal(size=(9, dim)), axis=0), ends=ends, tol=1e-5)
            u = rng.uniform(0.0, 8.0, 1000)
            for order in (0, 1, 2):
                assert_close(curve(u, order), oracle_pieces(curve, u, order)[2][order], rounding(curve, order))


@functools.lru_cache(maxsize=None)
def small_path(seed, n, mode):
    return S.build_subdivision(random_keys(seed, n=n), MODES[mode])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 1), st.integers(2, 6), st.sampled_from([0, 2, 4, 6, 8, 10]),
       st.integers(0, 2))
def test_random_parameters_equal_the_oracle(seed, key_seed, n, mode, order):
    rng = np.random.default_rng(seed)
    path = small_path(key_seed, n, mode)
    hi = float(path.curve.n_intervals)
    u = rng.uniform(0.0, hi, int(rng.integers(0, 400)))
    at_key = rng.random(u.size) < 0.1
    u[at_key] = np.round(u[at_key])
    point = path(u, order)
    tip, quat = oracle_pose(path, u, order)
    assert_close(point.tip_mm, tip, rounding(path, order, "tip"))
    assert_close(point.quat, quat, rounding(path, order, "quat"))


def test_domain_errors_are_the_oracle_s():
    """A parameter farther outside [0, n] than the slack, nan or infinite is refused as in the oracle, naming the
    first such u in the flattened order (as a plain float, where numpy 2 printed np.float64(...)); within the
    slack it is clipped."""
    path = S.build_subdivision(random_keys(6), {})
    hi = float(path.curve.n_intervals)
    slack = 1e-9 * max(1.0, hi)
    for bad in ([0.5, -2.0 * slack, hi + 1.0], [hi + 2.0 * slack], [np.nan, 1.0], [1.0, np.inf], [-np.inf]):
        u = np.array(bad)
        with pytest.raises(MotionError):
            oracle_locate(path.curve, u)
        first = next(x for x in bad if not (-slack <= x <= hi + slack))
        for fn in (lambda v: path(v), lambda v: path(v, 2), path.dual_velocity, path.curve,
                   lambda v: path.homogeneous(v, 1)):
            with pytest.raises(MotionError) as ours:
                fn(u)
            assert str(ours.value) == f"subdivision path evaluated at u = {float(first)!r} outside [0, {int(hi)}]"
    edge = np.array([-0.5 * slack, hi + 0.5 * slack])
    np.testing.assert_array_equal(path.curve.pieces(edge, 0)[0], [0.0, hi])


def test_shapes_scalars_and_empty_parameters():
    path = S.build_subdivision(random_keys(7), {})
    u = np.linspace(0.0, path.u_end, 12).reshape(3, 4)
    assert path(u, 2).tip_mm.shape == (3, 4, 3) and path(u, 1).quat.shape == (3, 4, 4)
    assert path(np.float64(0.3)).tip_mm.shape == (3,)
    assert path(np.zeros(0), 2).quat.shape == (0, 4)
    assert [a.shape for a in path.dual_velocity(u)] == [(3, 4, 3)] * 2
    assert path.homogeneous(u, 2).shape == (3, 4, 8)
    with pytest.raises(MotionError, match="order"):
        path(u, 3)


# --------------------------------------------------------------------------------------------------
# the time law's hooks: feed speed, piece jets, joint jets
# --------------------------------------------------------------------------------------------------

def _pieces(rng, path, n):
    n_int = path.knots.size - 1
    piece = np.r_[np.sort(rng.integers(0, n_int, n)), np.arange(n_int), np.arange(n_int), [n_int - 1, 0]]
    w = np.r_[rng.uniform(0, 1, n), np.zeros(n_int), np.ones(n_int), [1 + 1e-12, -1e-13]]
    return piece, w


@pytest.mark.parametrize("machine,tcp,position", [("xyzac-trt", True, "auto"), ("xyzac-trt", True, "screw"),
                                                  ("ac-head", True, "auto"), ("ac-head", False, "auto"),
                                                  ("xyzbc-trt", False, "separate"),
                                                  ("thesis-ac-head", False, "auto")])
def test_feed_speed_and_jets_equal_the_oracle(machine, tcp, position):
    path, kin = machine_path(machine, tcp, options={"position": position})
    rng = np.random.default_rng(8)
    piece, w = _pieces(rng, path, 1500)
    scale = rounding(path, 1) * float(np.max(np.diff(path.knots)))
    for measure in (np.full(piece.size, MEASURE_XYZ), np.full(piece.size, MEASURE_ROTARY),
                    rng.choice([MEASURE_XYZ, MEASURE_ROTARY], piece.size)):
        want = oracle_feed_speed(path, piece, w, measure)
        # joint measures go through the rates of the inverse kinematics (differences of inverse_tcp): their
        # rounding is that of the pose times the stencil's 1 / step
        assert_close(path.feed_speed(piece, w, measure), want, 1e-9 * np.abs(want).max() + scale)
    _, u, k = oracle_piece_u(path, piece, w)
    want = oracle_joint_jets(path, u, path.key_joints[piece[0]])
    assert_jets_close(path.piece_jets(piece, w), (want[0], want[1] * k[:, None], want[2] * (k * k)[:, None]), kin)


def assert_jets_close(got, want, kin):
    """Joints and first rates to 1e-9 of their size; second rates of the rotary joints (closed form) too, of the
    linear joints (second directional differences of inverse_tcp, whose rounding the 1 / step^2 magnifies:
    about 1e-6 of their size in the oracle itself) to 1e-5."""
    ri, li = kin.rotary_index, kin.linear_index
    for order, (a, b) in enumerate(zip(got, want)):
        if order < 2:
            assert_close(a, b, 1e-9 * np.abs(b).max() + 1e-12)
        else:
            assert_close(a[:, ri], b[:, ri], 1e-9 * np.abs(b[:, ri]).max() + 1e-12)
            assert_close(a[:, li], b[:, li], 1e-5 * np.nanmax(np.abs(b[:, li]), initial=0.0) + 1e-12)


@pytest.mark.parametrize("second", [True, False])
def test_joint_jets_of_unsorted_parameters_equal_the_oracle(second):
    path, kin = machine_path("xyzac-trt", False, seed=3)
    rng = np.random.default_rng(9)
    u = np.r_[rng.uniform(path.u_start, path.u_end, 1000), path.knots]
    rng.shuffle(u)
    seed = path.key_joints[0]
    got = path.joint_jets(u, seed, second)
    want = oracle_joint_jets(path, u, seed, second)
    if second:
        assert_jets_close(got, want, kin)
    else:
        assert_jets_close(got[:2], want[:2], kin)
        np.testing.assert_array_equal(np.isnan(got[2]), np.isnan(want[2]))


def test_bad_pieces_and_parameters_are_refused():
    path, _ = machine_path("xyzac-trt", True)
    n_int = path.knots.size - 1
    for measure in (MEASURE_XYZ, MEASURE_ROTARY):
        with pytest.raises(IndexError):
            path.feed_speed([n_int], [0.5], [measure])
        with pytest.raises(IndexError):
            path.feed_speed([0, -1], [0.5, 0.5], [measure])
        with pytest.raises(MotionError, match="outside"):
            path.feed_speed([0], [np.nan], [measure])
    with pytest.raises(IndexError):
        path.piece_jets([n_int], [0.5])
    assert path.feed_speed(np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int8)).shape == (0,)
    assert [a.shape for a in path.piece_jets(np.zeros(0, np.int64), np.zeros(0))] == [(0, 5)] * 3


# --------------------------------------------------------------------------------------------------
# the refinement's candidate data and bounds
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("ends", ["tangent", "double"])
@pytest.mark.parametrize("position", ["screw", "separate"])
def test_candidate_and_bounds_equal_the_oracle(ends, position):
    """Windows as _refine_spans refines them, levels 2..6: the candidate level's points, tangents and second
    derivatives, the key accelerations and the (e, rho, sigma) of every component part, as the oracle's."""
    for seed, n in ((10, 2), (11, 3), (12, 9)):
        keys = random_keys(seed, n=n)
        w = 1.0 / 16.0          # geometry.fourpoint.W_DEFAULT
        four = S.make_scheme("4point", w)
        points = S.key_points(keys, position)
        ext = S.extended_polygon(points, w, ends)
        win = np.stack([ext[i:i + 8] for i in range(n - 1)])
        if position == "screw":
            win = refine._shift_frame(win, -np.asarray(keys.tip_mm)[:-1, None, :])
            parts = (slice(0, 4), slice(4, 8))
        else:
            parts = (slice(0, 3), slice(3, 7))
        start = np.arange(n - 1)
        margin, level, key_ours, key_oracle = 3, 0, None, None
        while level < 6:
            win, margin = refine._refine_windows(win, margin, level, start, n, ends == "double", four)
            level += 1
            if level < 2:
                continue
            values, tangents, accels, bounds, key_ours = refine._candidate(win, margin, level, start, n, ends == "double",
                                                                      four, key_ours, parts)
            ov, ot, oa, hermite, bend, key_oracle = oracle_candidate(win, margin, level, start, n, ends == "double",
                                                                     w, key_oracle)
            for got, want in ((values, ov), (tangents, ot), (accels, oa), (key_ours, key_oracle)):
                np.testing.assert_array_equal(got, want)
            want = oracle_component_bounds(win, margin, level, w, hermite, bend, parts)
            for k, triple in enumerate(want):
                for i, b in enumerate(triple):
                    np.testing.assert_allclose(bounds[:, k, i], b, rtol=1e-13, atol=1e-300)


def test_builds_equal_the_oracle_s():
    """Whole builds through the oracle's candidate and bounds: the same levels, data and certified bounds."""
    def oracle_build(keys, options):
        saved = refine._candidate

        def numpy_candidate(win, margin, level, start, n, double, scheme, key_accels, parts):
            assert scheme.name == "4point"       # the oracle is the 4-point scheme's
            w = scheme.w
            v, t, a, hermite, bend, key = oracle_candidate(win, margin, level, start, n, double, w, key_accels)
            b = oracle_component_bounds(win, margin, level, w, hermite, bend, parts)
            return v, t, a, np.stack([np.stack(triple, axis=-1) for triple in b], axis=1), key

        refine._candidate = numpy_candidate
        try:
            return S.build_subdivision(keys, options)
        finally:
            refine._candidate = saved

    for options in MODES[:4] + [{"scheme": "4point", "position": "screw"}, {"scheme": "4point"}]:
        keys = random_keys(13, n=10)
        ours, theirs = S.build_subdivision(keys, options), oracle_build(keys, options)
        np.testing.assert_array_equal(ours.levels, theirs.levels)
        for name in ("values", "tangents", "accels"):
            np.testing.assert_array_equal(getattr(ours.curve, name), getattr(theirs.curve, name))
        np.testing.assert_allclose(ours.curve.bounds, theirs.curve.bounds, rtol=1e-13)
