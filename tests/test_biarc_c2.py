"""The C2 blend of the biarc (``biarc.c2: blend``, ``cncmotion/interpolate/biarc/blend.py``): curvature-continuous
within half the path tolerance, the C1 biarc itself where the tolerance is 0."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cncmotion.errors import MotionError
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.biarc import build_biarc
from cncmotion.interpolate.biarc.blend import _HERMITE_KINK_DEVIATION, quintic_hermite_coefficients
from cncmotion.interpolate.biarc.spline import RationalQuadraticSpline
from cncmotion.machine import load_machine
from cncmotion.timelaw.measure import PathMeasure

from test_biarc import THESIS, random_run, table_keys

TOL_MM, TOL_DEG = 0.01, 0.1


def with_tolerance(keys, tol_mm=TOL_MM, tol_deg=TOL_DEG):
    """``keys`` with the tolerance at every inner key and 0 at the run's ends (``blocks.segment.key_tolerances``)."""
    tip = np.full(keys.n, float(tol_mm))
    axis = np.full(keys.n, float(tol_deg))
    tip[[0, -1]] = axis[[0, -1]] = 0.0
    return dataclasses.replace(keys, tolerance_mm=tip, tolerance_deg=axis)


def rotation_deg(qa, qb):
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(qa * qb, axis=-1)), 0.0, 1.0)))


def one_sided(path, at, order, side=1e-6):
    """path(u, order) at every parameter of ``at`` from before and from after: each side's values at 1 and 2
    steps away extrapolated linearly to ``at`` (so that a steep third derivative is not read as a jump)."""
    step = side * (path.u_end - path.u_start)
    out = []
    for sign in (-1.0, 1.0):
        near, far = path(at + sign * step, order), path(at + 2 * sign * step, order)
        out.append(type(near)(tip_mm=2 * near.tip_mm - far.tip_mm, quat=2 * near.quat - far.quat))
    return out


def c1_breaks(path):
    return np.unique(np.concatenate((path.knots[1:-1], path.orientation.breaks[1:-1:2], path.position.breaks[1:-1:2])))


# ------------------------------------------------------------------------------------------------


def test_the_quintic_hermite_matches_value_and_two_derivatives_at_both_ends():
    rng = np.random.default_rng(0)
    p0, v0, a0, p1, v1, a1 = rng.normal(size=(6, 3, 2))
    h = np.array([0.5, 2.0, 3.0])
    c = quintic_hermite_coefficients(p0, v0, a0, p1, v1, a1, h)
    k = np.arange(6)
    for t, (p, v, a) in ((0.0, (p0, v0, a0)), (1.0, (p1, v1, a1))):
        value = np.einsum("mkd,k->md", c, t ** k)
        first = np.einsum("mkd,k->md", c[:, 1:], k[1:] * t ** (k[1:] - 1)) / h[:, None]
        second = np.einsum("mkd,k->md", c[:, 2:], k[2:] * (k[2:] - 1) * t ** (k[2:] - 2)) / (h * h)[:, None]
        assert np.allclose(value, p) and np.allclose(first, v) and np.allclose(second, a)


def test_the_kink_deviation_constant_is_the_maximum_for_two_parabolas():
    # C = (u)_+^2 / 2 on [-1, 1]: second derivative 0 then 1, the jump D = 1 with d = 1
    c = quintic_hermite_coefficients(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)),
                                     np.full((1, 1), 0.5), np.ones((1, 1)), np.ones((1, 1)), np.array([2.0]))
    t = np.linspace(0, 1, 200001)
    u = 2 * t - 1
    blend = np.polynomial.polynomial.polyval(t, c[0, :, 0])
    deviation = np.abs(blend - 0.5 * np.maximum(u, 0) ** 2).max()
    assert deviation == pytest.approx(_HERMITE_KINK_DEVIATION, rel=1e-4)


@pytest.mark.parametrize("keys", [table_keys(), random_run(np.random.default_rng(1), 8)], ids=["table31", "random"])
def test_without_or_with_zero_tolerance_the_path_is_the_c1_biarc(keys):
    options = THESIS if keys.n == 10 else {}
    c1 = build_biarc(keys, {**options, "c2": "off"})
    for variant in (keys, with_tolerance(keys, 0.0, 0.0)):
        path = build_biarc(variant, options)
        assert type(path.orientation) is RationalQuadraticSpline and type(path.position) is RationalQuadraticSpline
        u = np.linspace(c1.u_start, c1.u_end, 301)
        for order in (0, 1, 2):
            assert np.array_equal(path(u, order).quat, c1(u, order).quat)
            assert np.array_equal(path(u, order).tip_mm, c1(u, order).tip_mm)
        assert np.array_equal(path.curvature_breaks(), c1.curvature_breaks()) and path.quadrature_breaks().size == 0
    # only the tip tolerance, or only the axis tolerance: no blend either (both bounds must allow one)
    assert type(build_biarc(with_tolerance(keys, TOL_MM, 0.0), options).position) is RationalQuadraticSpline


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_blend_is_c2_at_every_break_and_window_end_and_the_c1_biarc_is_not(seed):
    keys = with_tolerance(random_run(np.random.default_rng(seed), 9))
    c1, c2 = build_biarc(keys, {"c2": "off"}), build_biarc(keys, {})
    at = c1_breaks(c1)
    assert c2.blend_lo.size == at.size                   # every break blended (a budget at each)
    assert c2.curvature_breaks().size == 0
    ends = c2.quadrature_breaks()
    assert np.all(np.isin(c2.blend_lo, ends)) and np.all(np.isin(c2.blend_hi, ends))
    assert not np.any(np.isin(ends, c1.knots))           # a window is split at its key, never ends on one
    for order in (1, 2):
        for what in ("tip_mm", "quat"):
            before, after = one_sided(c2, at, order)
            jump = np.linalg.norm(getattr(after, what) - getattr(before, what), axis=-1)
            before1, after1 = one_sided(c1, at, order)
            jump1 = np.linalg.norm(getattr(after1, what) - getattr(before1, what), axis=-1)
            assert jump.max() < 1e-5 * (1 + np.abs(getattr(c2(at, order), what)).max())
            if order == 2:
                assert jump1.max() > 1e3 * jump.max()     # the C1 biarc does jump there
            before, after = one_sided(c2, ends, order)
            assert np.linalg.norm(getattr(after, what) - getattr(before, what), axis=-1).max() < 1e-5


@pytest.mark.parametrize("seed", [1, 4])
def test_the_blend_stays_within_half_the_tolerance_of_the_biarc_and_of_the_keys(seed):
    keys = with_tolerance(random_run(np.random.default_rng(seed), 9))
    c1, c2 = build_biarc(keys, {"c2": "off"}), build_biarc(keys, {})
    u = np.linspace(c1.u_start, c1.u_end, 40001)
    a, b = c2(u), c1(u)
    tip = np.linalg.norm(a.tip_mm - b.tip_mm, axis=1)
    assert tip.max() <= 0.5 * TOL_MM * (1 + 1e-9)
    assert rotation_deg(a.quat, b.quat).max() <= 0.5 * TOL_DEG * (1 + 1e-9)
    assert tip.max() > 0.1 * TOL_MM                      # the blend does use its budget
    keys_at = c2(c2.knots)
    assert np.linalg.norm(keys_at.tip_mm - keys.tip_mm, axis=1).max() <= 0.5 * TOL_MM
    assert rotation_deg(keys_at.quat, keys.quat).max() <= 0.5 * TOL_DEG
    # the run's ends (tolerance 0) are passed exactly
    assert np.array_equal(keys_at.tip_mm[[0, -1]], c1(c1.knots[[0, -1]]).tip_mm)
    # a smaller share, a tighter blend
    half = build_biarc(keys, {"c2_share": 0.25})
    assert np.linalg.norm(half(u).tip_mm - b.tip_mm, axis=1).max() <= 0.25 * TOL_MM * (1 + 1e-9)


def test_a_key_under_g61_keeps_its_curvature_jump_and_is_passed_exactly():
    keys = with_tolerance(random_run(np.random.default_rng(5), 7))
    tip, axis = keys.tolerance_mm.copy(), keys.tolerance_deg.copy()
    tip[3] = axis[3] = 0.0
    exact = dataclasses.replace(keys, tolerance_mm=tip, tolerance_deg=axis)
    c2 = build_biarc(exact, {})
    assert np.array_equal(c2(c2.knots[3]).tip_mm, keys.tip_mm[3])
    assert not np.any((c2.blend_lo < c2.knots[3]) & (c2.blend_hi > c2.knots[3]))
    before, after = one_sided(c2, np.array([c2.knots[3]]), 2)
    assert np.linalg.norm(after.tip_mm - before.tip_mm) > 1e-3


def jss_one_sided(pm, at, side=1e-6):
    """Joint curvature in the feed measure, J_ss (m, nj), at the parameters ``at`` from before and from after
    (extrapolated from 1 and 2 steps away, as ``one_sided``)."""

    def jss(u):
        piece = np.clip(np.searchsorted(pm.knots, u, side="right") - 1, 0, pm.n_pieces - 1)
        _, j1, j2 = pm.jets(piece, u)
        sigma, dsigma = pm.speed(piece, u, with_derivative=True)
        return (j2 - j1 * (dsigma / sigma)[:, None]) / (sigma * sigma)[:, None]

    step = side * (pm.knots[-1] - pm.knots[0])
    return [2 * jss(at + sign * step) - jss(at + 2 * sign * step) for sign in (-1.0, 1.0)]


@pytest.mark.parametrize("tcp", [True, False])
def test_joint_curvature_is_continuous_across_keys_and_blend_ends_on_xyzac_trt(tcp):
    """J_ss of the joints (the time law's curvature, from the native jets) has no jump left; the C1 biarc's does."""
    machine = load_machine("xyzac-trt")
    kin = machine.kinematics
    rng = np.random.default_rng(8)
    n = 8
    joints = np.zeros((n, machine.n_joints))
    joints[:, kin.linear_index] = np.cumsum(rng.uniform(0.5, 2.0, size=(n, 3)), axis=0)
    joints[:, kin.rotary_index[0]] = np.radians(np.linspace(-20, -35, n) + rng.uniform(-1, 1, n))
    joints[:, kin.rotary_index[1]] = np.radians(np.linspace(-10, 30, n) + rng.uniform(-1, 1, n))
    tip, quat = kin.forward(joints)
    keys = with_tolerance(KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=tcp, kinematics=kin))
    c1, c2 = build_biarc(keys, {"c2": "off"}), build_biarc(keys, {})
    measure = np.zeros(n - 1, dtype=np.int8)
    pm1 = PathMeasure(c1, measure, kin, joints[0], tcp)
    pm2 = PathMeasure(c2, measure, kin, joints[0], tcp)
    at = c1_breaks(c1)
    b1, a1 = jss_one_sided(pm1, at)
    b2, a2 = jss_one_sided(pm2, at)
    scale = np.abs(a2).max(axis=0) + 1e-12
    assert np.all(np.abs(a2 - b2).max(axis=0) < 1e-4 * scale)
    assert np.all(np.abs(a1 - b1).max(axis=0)[kin.linear_index] > 1e-2 * scale[kin.linear_index])
    ends = c2.quadrature_breaks()
    b2, a2 = jss_one_sided(pm2, ends)
    assert np.all(np.abs(a2 - b2).max(axis=0) < 1e-4 * scale)


@pytest.mark.parametrize("options, match", [({"c2": "yes"}, "c2 must be one of blend, off"),
                                            ({"c2_share": 0}, "c2_share must be a number > 0"),
                                            ({"c2_share": 1.5}, "c2_share must be a number > 0 and <= 1")])
def test_bad_c2_options_are_refused(options, match):
    with pytest.raises(MotionError, match=match):
        build_biarc(random_run(np.random.default_rng(0), 3), options)


def test_a_blended_program_is_planned_within_the_joint_limits_and_keeps_its_programmed_points():
    """Through the pipeline (G64, the machine's 0.01 mm / 0.1 deg): no curvature break is left for the time law,
    every joint stays within v, a and jerk, and every key tip is within half the tolerance of the program."""
    import cncmotion.timelaw.plan as plan
    from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs
    from cncmotion.pipeline import plan_motion

    from test_timelaw import _gentle_tcp_program

    machine = load_machine("xyzac-trt")
    program = _gentle_tcp_program(seed=4, n=14, feed=600)
    blocks = motion_blocks(program, machine)
    runs = split_runs(blocks, 90.0, "biarc")
    blended = 0
    for f, s, name in zip(runs.first.tolist(), runs.stop.tolist(), runs.interpolator):
        if name != "biarc":
            continue
        keys = run_keys(blocks, machine, f, s)
        path = build_biarc(keys, {})
        blended += path.blend_lo.size
        assert path.curvature_breaks().size == 0
        assert np.linalg.norm(path(path.knots).tip_mm - keys.tip_mm, axis=1).max() <= 0.5 * TOL_MM
    assert blended >= 2 * 14 - 3
    traj = plan_motion(program, machine, "biarc", corner_deg=90.0)
    v, a, j = plan.ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + plan.TOLERANCE


BOAT_LINES_1273 = """G21 G90 G93
M428
G0 X-39.113 Y-4.213 Z-1.17 A-17.475 C155.384
G1 X-39.222 Y-4.098 Z-1.223 A-19.863 C153.22 F328.3129
X-39.224 Y-4.096 Z-1.224 A-19.891 C153.198 F31769.3374
X-39.431 Y-3.877 Z-1.339 A-24.517 C150.206 F220.2944
X-39.598 Y-3.7 Z-1.457 A-28.286 C148.47 F345.4016
X-39.748 Y-3.54 Z-1.58 A-31.66 C147.247 F450.9061
M429
M2
"""


def test_a_window_that_would_nearly_stop_the_tip_is_refused_by_the_speed_check():
    """Lines 1273-1277 of LinuxCNC's boat demo: a 0.003 mm block between 0.16 and 0.3 mm ones.  An uneven window
    (each side half its own neighbour's distance) nearly stops the tip inside it (the boat's plan was refused
    with it); the verification's speed check catches that, and the blend it builds keeps the speed."""
    from cncmotion.gcode import parse_text
    from cncmotion.interpolate.biarc.blend import _MIN_SPEED_SHARE, window_deviation
    from cncmotion.blocks.segment import motion_blocks, run_keys

    machine = load_machine("xyzac-trt")
    blocks = motion_blocks(parse_text(BOAT_LINES_1273, "boat-1273.ngc"), machine)
    keys = run_keys(blocks, machine, 1, blocks.n)
    c1 = build_biarc(keys, {"c2": "off"})
    centre = c1.knots[1]
    before = 0.5 * (centre - c1.orientation.breaks[1])
    after = 0.5 * (c1.orientation.breaks[3] - centre)
    assert after < 0.05 * before
    uneven = c1.with_blends(np.array([centre - before]), np.array([centre + after]), np.array([centre]))
    _, _, speed_kept = window_deviation(uneven, c1, uneven.blend_lo, uneven.blend_hi)
    assert not speed_kept[0]
    blended = build_biarc(keys, {})
    assert blended.blend_lo.size
    for lo, hi in zip(blended.blend_lo, blended.blend_hi):
        u = np.linspace(lo, hi, 401)
        assert blended.position.speed(u).min() >= _MIN_SPEED_SHARE * c1.position.speed(u).min()
