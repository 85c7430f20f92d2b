"""Planar quaternions, the 4R chain and constrained subdivision (dissertation ch. 6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncmotion.errors import MotionError
from cncmotion.fourbar import FourBar, LinkageError, constrained_subdivision, deviation, key_positions
from cncmotion.fourbar.planar import (pq_conj, pq_from_pose, pq_make_signs_consistent, pq_minus_matrix, pq_mul,
                                      pq_normalize, pq_plus_matrix, pq_rotation, pq_to_matrix, pq_to_pose,
                                      pq_transform_points, pq_translation)
from cncmotion.fourbar.subdivision import check_shape_parameter, constrain_candidates
from cncmotion.fourbar.timing import compare_speed

DISSERTATION = FourBar(100.0, 200.0, 300.0, 300.0)  # a1, a2, g, h of section 6.3
# Not given in the dissertation: keeps its ground and coupler (g = h = 300) and lengthens both side links
# until s + l exceeds p + q by 50 (250 + 400 > 300 + 300), clearly non-Grashof and far from a change point.
NON_GRASHOF = FourBar(250.0, 400.0, 300.0, 300.0)


def _pose_matrix(angle, d):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, d[0]], [s, c, d[1]], [0.0, 0.0, 1.0]])


# ---- planar quaternions (Eqs. 6.1-6.7) ------------------------------------------------------------------
def test_eq_6_1_components_and_matrix_eq_6_6():
    angle, d = 0.7, np.array([3.0, -4.0])
    z = pq_from_pose(angle, d)
    s, c = math.sin(angle / 2), math.cos(angle / 2)
    np.testing.assert_allclose(z, [1.5 * c - 2.0 * s, -1.5 * s - 2.0 * c, s, c], atol=1e-15)
    assert z[2] ** 2 + z[3] ** 2 == pytest.approx(1.0)  # Eq. 6.2
    np.testing.assert_allclose(pq_to_matrix(z), _pose_matrix(angle, d), atol=1e-14)
    back_angle, back_d = pq_to_pose(-3.7 * z)  # homogeneous and sign-free, Eq. 6.7
    assert back_angle == pytest.approx(angle)
    np.testing.assert_allclose(back_d, d, atol=1e-13)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=8, max_size=8), st.floats(0.1, 10.0))
def test_composition_eqs_6_3_to_6_5(values, scale):
    g = np.array(values[:4]) + np.array([0, 0, 0, 6.0])  # keep Z3, Z4 away from (0, 0)
    h = np.array(values[4:]) + np.array([0, 0, 6.0, 0])
    gh = pq_mul(g, h)
    np.testing.assert_allclose(pq_plus_matrix(g) @ h, gh, atol=1e-12)
    np.testing.assert_allclose(pq_minus_matrix(h) @ g, gh, atol=1e-12)
    np.testing.assert_allclose(pq_to_matrix(gh), pq_to_matrix(g) @ pq_to_matrix(h), atol=1e-10)
    np.testing.assert_allclose(pq_to_matrix(scale * g), pq_to_matrix(g), atol=1e-12)
    identity = pq_mul(g, pq_conj(g))
    np.testing.assert_allclose(identity[:3], 0.0, atol=1e-12)
    assert identity[3] == pytest.approx(g[2] ** 2 + g[3] ** 2)


def test_points_rotation_translation_and_signs():
    rng = np.random.default_rng(6)
    z = rng.normal(size=(5, 4))
    pts = rng.normal(size=(5, 2))
    m = pq_to_matrix(z)
    expected = np.einsum("nij,nj->ni", m, np.concatenate((pts, np.ones((5, 1))), axis=1))[:, :2]
    np.testing.assert_allclose(pq_transform_points(z, pts), expected, atol=1e-12)
    np.testing.assert_allclose(pq_to_matrix(pq_rotation(0.4)), _pose_matrix(0.4, (0, 0)), atol=1e-15)
    np.testing.assert_allclose(pq_to_matrix(pq_translation(np.array([2.0, 5.0]))), _pose_matrix(0, (2, 5)))
    flipped = z * np.array([1, -1, 1, -1, 1])[:, None]
    consistent = pq_make_signs_consistent(flipped)
    assert np.all(np.einsum("ij,ij->i", consistent[1:], consistent[:-1]) >= 0.0)
    np.testing.assert_allclose(pq_normalize(consistent)[:, 2:] ** 2 @ np.ones(2), 1.0)


# ---- the 4R chain (Eqs. 6.8-6.16) ---------------------------------------------------------------------
def test_eq_6_9_is_the_product_eq_6_8_and_lies_on_both_manifolds_of_its_dyad():
    rng = np.random.default_rng(1)
    theta1, phi1 = rng.uniform(-math.pi, math.pi, (2, 50))
    y = DISSERTATION.dyad_quaternion(theta1, phi1)
    np.testing.assert_allclose(DISSERTATION.dyad_product(theta1, phi1), y, atol=1e-12)
    # The input dyad alone satisfies Eq. 6.11 for any (theta1, phi1); Eq. 6.12 only on the coupler curve.
    assert np.abs(DISSERTATION.constraint_residuals(y)[:, 0]).max() < 1e-13
    assert np.abs(DISSERTATION.constraint_residuals(y)[:, 1]).max() > 0.1


@pytest.mark.parametrize("linkage", [DISSERTATION, NON_GRASHOF, FourBar(300, 300, 100, 250),
                                     FourBar(200, 300, 300, 100)])
@pytest.mark.parametrize("branch", [1, -1])
def test_exact_coupler_closes_the_loop(linkage, branch):
    lo, hi = linkage.input_range()[0]
    theta1 = np.linspace(lo, hi, 97)
    z = linkage.coupler(theta1, branch)
    assert np.abs(linkage.constraint_residuals(z)).max() < 1e-12
    moving = linkage.moving_pivots(z)
    fixed = linkage.fixed_pivots()
    np.testing.assert_allclose(np.linalg.norm(moving[:, 0] - fixed[0], axis=1), linkage.a1, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(moving[:, 1] - fixed[1], axis=1), linkage.a2, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(moving[:, 1] - moving[:, 0], axis=1), linkage.h, rtol=1e-12)
    np.testing.assert_allclose(np.cos(linkage.input_angle(z) - theta1), 1.0, atol=1e-12)
    inner = slice(1, -1) if hi - lo < 2 * math.pi else slice(None)  # limit positions sit on both branches
    assert np.all(linkage.assembly_branch(z[inner]) == branch)


@pytest.mark.parametrize("branch", [1, -1])
def test_phi1_is_the_root_of_eq_6_15(branch):
    theta1 = np.linspace(0.05, 2 * math.pi - 0.05, 60)
    l = DISSERTATION
    big_a = 2 * l.h * l.a1 - 2 * l.g * l.h * np.cos(theta1)
    big_b = 2 * l.g * l.h * np.sin(theta1)
    big_c = l.g ** 2 + l.h ** 2 + l.a1 ** 2 - l.a2 ** 2 - 2 * l.a1 * l.g * np.cos(theta1)
    literal = 2 * np.arctan((-big_b + branch * np.sqrt(big_a ** 2 + big_b ** 2 - big_c ** 2)) / (big_c - big_a))
    np.testing.assert_allclose(np.cos(l.coupler_angle_phi1(theta1, branch) - literal), 1.0, atol=1e-12)


@pytest.mark.parametrize("lengths, kind, crank, rotates, change_point", [
    ((100, 200, 300, 300), "crank-rocker", "a1", True, False),    # the dissertation's
    ((200, 100, 300, 300), "crank-rocker", "a2", False, False),
    ((300, 300, 100, 250), "double-crank", None, True, False),
    ((200, 300, 300, 100), "double-rocker", None, False, False),
    ((250, 400, 300, 300), "rocker-rocker", None, False, False),
    ((100, 200, 300, 200), "crank-rocker", "a1", True, True),     # 100 + 300 = 200 + 200
])
def test_grashof_classification(lengths, kind, crank, rotates, change_point):
    c = FourBar(*lengths).classify()
    assert (c.kind, c.crank, c.input_rotates, c.change_point) == (kind, crank, rotates, change_point)
    assert c.grashof == (kind != "rocker-rocker")
    assert kind in c.describe()


def test_input_range_of_rocking_inputs_ends_at_limit_positions():
    (lo, hi), = NON_GRASHOF.input_range()
    # Non-Grashof: one interval; the input rocks about theta1 = pi here.
    assert lo < math.pi < hi and hi - lo < 2 * math.pi
    for edge in (lo, hi):
        np.testing.assert_allclose(NON_GRASHOF.coupler(edge, 1), NON_GRASHOF.coupler(edge, -1), atol=1e-5)
    with pytest.raises(LinkageError, match="outside the input range"):
        NON_GRASHOF.coupler(lo - 1e-3, 1)
    # Grashof double rocker: two mirror-image intervals, one per circuit.
    first, second = FourBar(200, 300, 300, 100).input_range()
    assert first == pytest.approx((-second[1], -second[0]))


@pytest.mark.parametrize("lengths, message", [
    ((1000, 200, 300, 300), "cannot be assembled"),
    ((100, 200, 300, 600), "cannot be assembled"),  # flat only
    ((0, 200, 300, 300), "a1 must be finite and > 0"),
    ((100, float("nan"), 300, 300), "a2 must be finite"),
    ((100, 200, "x", 300), "g must be a number"),
])
def test_impossible_linkages_are_errors(lengths, message):
    with pytest.raises(MotionError, match=message):
        FourBar(*lengths)


def test_slice_circles_give_both_positions_of_an_orientation():
    z = DISSERTATION.coupler(np.linspace(0, 2 * math.pi, 40, endpoint=False), 1)
    plus, minus, reachable = DISSERTATION.slice_solutions(7.0 * z[:, 2], 7.0 * z[:, 3])
    assert reachable.all()
    side = DISSERTATION.slice_side(z)
    on_curve = np.where((side > 0)[:, None], plus, minus) / 7.0
    np.testing.assert_allclose(on_curve, z[:, :2], atol=1e-10)
    for other in (plus, minus):
        both = np.concatenate((other / 7.0, z[:, 2:]), axis=1)
        assert np.abs(DISSERTATION.constraint_residuals(both)).max() < 1e-12
    # The coupler of this crank-rocker swings between about 19.2 and 59.8 deg: 0 and 90 deg are unreachable.
    _, _, reachable = DISSERTATION.slice_solutions(np.sin([0.0, math.pi / 4]), np.cos([0.0, math.pi / 4]))
    assert not reachable.any()


# ---- key positions and constrained subdivision --------------------------------------------------------
def test_keys_are_interpolated_and_constrained_points_are_exact():
    keys = key_positions(DISSERTATION, 8)
    assert keys.closed and keys.wrap_sign == 1
    np.testing.assert_allclose(keys.theta1, np.arange(8) * math.pi / 4)
    motion = constrained_subdivision(DISSERTATION, keys, 1 / 16, rounds=5, constrained_rounds=2)
    assert len(motion.z) == 8 * 32
    np.testing.assert_array_equal(motion.z[::32], keys.z)
    assert np.array_equal(motion.constrained, motion.level <= 2)
    assert np.count_nonzero(motion.constrained) == 32
    assert np.abs(DISSERTATION.constraint_residuals(motion.z[motion.constrained])).max() < 1e-13
    assert np.abs(DISSERTATION.constraint_residuals(motion.z[~motion.constrained])).max() > 1e-4
    # in round 2 one candidate next to the coupler's extreme orientation turns past it (no circle intersection)
    assert motion.fallbacks == 1
    assert constrained_subdivision(DISSERTATION, keys, 1 / 16, rounds=5, constrained_rounds=1).fallbacks == 0
    # the corrected points kept the candidates' orientation: refining the round-1 polygon reproduces Z3, Z4
    from cncmotion.geometry.fourpoint import refine
    np.testing.assert_allclose(refine(keys.z, 1 / 16, True)[1::2, 2:], motion.z[16::32, 2:], atol=1e-15)


def test_open_curve_of_a_non_grashof_linkage_doubles_its_end_points():
    keys = key_positions(NON_GRASHOF, 8)
    assert not keys.closed
    np.testing.assert_allclose(keys.theta1[[0, -1]], NON_GRASHOF.input_range()[0])
    motion = constrained_subdivision(NON_GRASHOF, keys, 1 / 16, rounds=4, constrained_rounds=1)
    assert len(motion.z) == 7 * 16 + 1
    np.testing.assert_array_equal(motion.z[::16], keys.z)
    # doubled end point: the first inserted point of a round is (1/2 + w) Z0 + (1/2 + w) Z1 - w Z0 - w Z2
    # before correction, so its orientation is that combination
    first = (0.5 + 1 / 16 - 1 / 16) * keys.z[0] + (0.5 + 1 / 16) * keys.z[1] - (1 / 16) * keys.z[2]
    np.testing.assert_allclose(motion.z[8, 2:], first[2:], atol=1e-15)
    assert np.abs(NON_GRASHOF.constraint_residuals(motion.z[motion.constrained])).max() < 1e-13


def test_unreachable_candidates_fall_back_to_the_exact_curve():
    keys = key_positions(NON_GRASHOF, 8)
    cand = 0.5 * (keys.z[:-1] + keys.z[1:])
    alpha = np.linspace(-math.pi, math.pi, 721)
    _, _, reachable = NON_GRASHOF.slice_solutions(np.sin(alpha / 2), np.cos(alpha / 2))
    assert 0 < np.count_nonzero(~reachable) < len(alpha)  # the coupler swings, it does not turn fully
    outside = alpha[~reachable][0]
    cand[0, 2:] = [np.sin(outside / 2), np.cos(outside / 2)]
    corrected, fallback = constrain_candidates(NON_GRASHOF, cand, keys.z[:-1], keys.z[1:])
    assert fallback[0]
    assert np.abs(NON_GRASHOF.constraint_residuals(corrected)).max() < 1e-12
    mid = keys.theta1[0] + 0.5 * (keys.theta1[1] - keys.theta1[0])
    assert math.cos(NON_GRASHOF.input_angle(corrected[0]) - mid) == pytest.approx(1.0)


def test_double_crank_curve_comes_back_negated_and_stays_smooth():
    linkage = FourBar(300, 300, 100, 250)  # the coupler turns fully with the input
    keys = key_positions(linkage, 8)
    assert keys.wrap_sign == -1
    motion = constrained_subdivision(linkage, keys, 1 / 16, rounds=4, constrained_rounds=1)
    z = motion.z
    assert np.all(np.einsum("ij,ij->i", z[1:], z[:-1]) > 0.0)
    assert np.dot(z[-1], z[0]) < 0.0  # the wrap carries the sign change
    assert deviation(linkage, z, measure="nearest").max_pct < 0.5


def test_deviation_of_exact_points_is_zero_and_scale_free():
    z = DISSERTATION.coupler(np.linspace(0.0, 2 * math.pi, 300), 1)
    assert deviation(DISSERTATION, z).max_pct < 1e-9
    assert deviation(DISSERTATION, z, measure="nearest").max_pct < 1e-6
    motion = constrained_subdivision(DISSERTATION, key_positions(DISSERTATION, 8), 1 / 16, 4, 1)
    scales = np.random.default_rng(3).uniform(-5, 5, (len(motion.z), 1))
    np.testing.assert_allclose(deviation(DISSERTATION, scales * motion.z).per_point,
                               deviation(DISSERTATION, motion.z).per_point, atol=1e-9)
    with pytest.raises(MotionError, match="measure"):
        deviation(DISSERTATION, z, measure="parametric")


def test_more_keys_converge_to_the_exact_curve():
    devs = [deviation(DISSERTATION, constrained_subdivision(DISSERTATION, key_positions(DISSERTATION, n),
                                                            1 / 16, 4, 1).z, measure="nearest").max_pct
            for n in (8, 16, 32)]
    assert devs[0] > devs[1] > devs[2]
    assert devs[2] < devs[0] / 50  # 4-point scheme: O(h^4) away from the ends


# ---- the dissertation's cases (section 6.3) ----------------------------------------------------------
# Keys equally spaced in the input angle theta1 from theta1 = 0, branch +1, 5 rounds.  Recorded figures:
# (dissertation max %, slice max %, slice rms %, nearest max %).  The literal "same Z3, Z4" measure is
# ill-conditioned where the coupler angle is extreme (the circles become tangent), so it exceeds the
# dissertation's figures; the nearest-point measure is below them; both keep the dissertation's order.
CASES = {
    "8 keys, w=1/16, 1 constrained": (DISSERTATION, 8, 1 / 16, 1, "input-angle", 2.69, 21.2734, 2.5837, 0.37345),
    "8 keys, w=1/8, 1 constrained": (DISSERTATION, 8, 1 / 8, 1, "input-angle", 5.83, 24.0359, 3.3825, 3.2686),
    "4 keys, w=1/16, unconstrained": (DISSERTATION, 4, 1 / 16, 0, "input-angle", 9.56, 70.2060, 19.8445, 8.0606),
    "non-Grashof, 8 keys, w=1/16": (NON_GRASHOF, 8, 1 / 16, 1, "arc-length", 1.86, 5.0515, 1.3873, 1.8719),
}


@pytest.mark.parametrize("name", list(CASES))
def test_dissertation_cases_are_stable_and_of_the_same_order(name):
    linkage, n, w, constrained, placement, reported, slice_max, slice_rms, nearest_max = CASES[name]
    keys = key_positions(linkage, n, placement=placement)
    motion = constrained_subdivision(linkage, keys, w, rounds=5, constrained_rounds=constrained)
    by_slice = deviation(linkage, motion.z)
    by_nearest = deviation(linkage, motion.z, measure="nearest")
    assert by_slice.max_pct == pytest.approx(slice_max, rel=1e-4)
    assert by_slice.rms_pct == pytest.approx(slice_rms, rel=1e-3)
    assert by_nearest.max_pct == pytest.approx(nearest_max, rel=1e-4)
    assert reported / 10 < by_nearest.max_pct < 1.05 * reported < by_slice.max_pct < 10 * reported
    # one more round changes the figures little: the limit curve is reached
    finer = constrained_subdivision(linkage, keys, w, rounds=6, constrained_rounds=constrained)
    assert deviation(linkage, finer.z, measure="nearest").max_pct == pytest.approx(nearest_max, rel=0.05)


def test_dissertation_ordering_of_cases():
    nearest = {name: case[-1] for name, case in CASES.items()}
    assert (nearest["8 keys, w=1/16, 1 constrained"] < nearest["8 keys, w=1/8, 1 constrained"]
            < nearest["4 keys, w=1/16, unconstrained"])


# ---- options ---------------------------------------------------------------------------------------
def test_shape_parameter_and_option_errors():
    assert check_shape_parameter(0.125) == 0.125
    assert check_shape_parameter(1 / 16) == 1 / 16
    for bad in (0.0, 0.13, -0.01, float("nan")):
        with pytest.raises(MotionError, match="shape parameter"):
            check_shape_parameter(bad)
    keys = key_positions(DISSERTATION, 8)
    with pytest.raises(MotionError, match="constrained rounds"):
        constrained_subdivision(DISSERTATION, keys, 1 / 16, 2, 3)
    with pytest.raises(MotionError, match="rounds must be >= 0"):
        constrained_subdivision(DISSERTATION, keys, 1 / 16, -1, 0)
    with pytest.raises(MotionError, match="at least 3 key positions"):
        key_positions(DISSERTATION, 2)
    with pytest.raises(MotionError, match="placement"):
        key_positions(DISSERTATION, 8, placement="coupler-angle")
    with pytest.raises(MotionError, match="branch"):
        key_positions(DISSERTATION, 8, branch=0)
    with pytest.raises(MotionError, match="interval 1 does not exist"):
        key_positions(DISSERTATION, 8, interval=1)


def test_branch_minus_one_is_the_mirror_image():
    plus = constrained_subdivision(DISSERTATION, key_positions(DISSERTATION, 8, 1), 1 / 16, 3, 1)
    minus = constrained_subdivision(DISSERTATION, key_positions(DISSERTATION, 8, -1), 1 / 16, 3, 1)
    mirror = np.array([1.0, -1.0, -1.0, 1.0])  # y -> -y maps (Z1, Z2, Z3, Z4) to (Z1, -Z2, -Z3, Z4)
    reorder = np.concatenate(([0], np.arange(len(plus.z) - 1, 0, -1)))  # theta1 -> -theta1
    mirrored = minus.z[reorder] * mirror
    np.testing.assert_allclose(mirrored * np.sign(mirrored[0, 3] * plus.z[0, 3]), plus.z, atol=1e-10)


def test_arc_length_keys_are_equally_spaced_along_the_image_curve():
    keys = key_positions(NON_GRASHOF, 9, placement="arc-length")
    dense = key_positions(NON_GRASHOF, 4001, placement="arc-length").z
    steps = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(steps)))
    idx = [int(np.argmin(np.linalg.norm(dense - k, axis=1))) for k in keys.z]
    np.testing.assert_allclose(np.diff(s[idx]), s[-1] / 8, rtol=2e-3)


def test_speed_comparison_counts_positions():
    keys = key_positions(DISSERTATION, 8)
    result = compare_speed(DISSERTATION, keys, 1 / 16, 2, 1, repeat=1)
    assert result.positions == 32
    assert result.subdivision_s > 0 and result.exact_s > 0 and result.ratio > 0
