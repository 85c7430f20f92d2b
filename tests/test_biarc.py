"""Quaternion biarc interpolator: known answers of dissertation ch. 3 and the properties it promises."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncmotion.errors import MotionError
from cncmotion.geometry.quat import qmul, qnormalize, qrotate, wedge3
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.biarc import DEFAULT_OPTIONS, build_biarc

# Table 3.1: the ten key orientations CC1..CC10 (degrees).
TABLE_3_1_A = np.array([0, 5.737, 18.2106, 35.4977, 45.4198, 46.9018, 54.8255, 60.8735, 73.8073, 83.3593])
TABLE_3_1_C = np.array([0, -5.946, -16.6741, -20.4189, -30.4049, -47.4576, -58.5542, -74.7468, -81.813,
                        -86.7452])
# The dissertation's setting: uniform parameterization (Delta = 1 per arc), local tangents of
# magnitude 0.1 = |omega| / 2 with omega = 0.2 rad/s (Eq. 3.4).
THESIS = {"parameterization": "uniform", "tangent_magnitude": "constant", "angular_velocity_rad_s": 0.2}
TOOL_Y = np.array([0.0, 1.0, 0.0])  # tool along the moving y axis (DESIGN.md trap 3)


def head_quat_by_products(a, c):
    """D(A, C) = Rz(C) Rx(90 deg) Rz(A) by Hamilton products (independent of Eq. 3.7's closed form)."""
    a = np.asarray(a, float)
    c = np.asarray(c, float)
    zero = np.zeros_like(a)
    rz_a = np.stack((zero, zero, np.sin(a / 2), np.cos(a / 2)), -1)
    rz_c = np.stack((zero, zero, np.sin(c / 2), np.cos(c / 2)), -1)
    rx90 = np.array([np.sin(np.pi / 4), 0.0, 0.0, np.cos(np.pi / 4)])
    return qmul(qmul(rz_c, rx90), rz_a)


def projected_ac(quat, seed_ac=(0.0, 0.0)):
    """Eqs. 3.12-3.13 with atan2, (D1, D2, D3, D4) = (w, x, y, z) (traps 1-2), unwrapped along the rows."""
    q = np.asarray(quat, float).reshape(-1, 4)
    half_sum = np.arctan2(q[:, 2], q[:, 3])
    half_diff = np.arctan2(q[:, 1], q[:, 0])
    ac = np.unwrap(np.stack((half_sum - half_diff, half_sum + half_diff), 1), axis=0)
    return ac + 2 * np.pi * np.round((np.asarray(seed_ac) - ac[0]) / (2 * np.pi))


def table_keys():
    q = head_quat_by_products(np.radians(TABLE_3_1_A), np.radians(TABLE_3_1_C))
    return KeyPoses(tip_mm=np.zeros((10, 3)), quat=q, joints=np.zeros((10, 5)))


def angle_deg(u, v):
    cos = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def random_run(rng, n, turn_deg=30.0, step_mm=(0.5, 8.0), rot_deg=(0.5, 12.0), pure_rotation=0):
    """A run of n keys: tip polyline with turns below ``turn_deg``, orientations a random walk."""
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    tips = [rng.uniform(-50, 50, 3)]
    quats = [qnormalize(rng.normal(size=4))]
    for i in range(n - 1):
        axis = np.cross(direction, rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        turn = np.radians(rng.uniform(0, turn_deg))
        direction = qrotate(np.r_[axis * np.sin(turn / 2), np.cos(turn / 2)], direction)
        step = 0.0 if i < pure_rotation else rng.uniform(*step_mm)
        tips.append(tips[-1] + step * direction)
        rot_axis = rng.normal(size=3)
        rot_axis /= np.linalg.norm(rot_axis)
        ang = np.radians(rng.uniform(*rot_deg))
        quats.append(qmul(np.r_[rot_axis * np.sin(ang / 2), np.cos(ang / 2)], quats[-1]))
    return KeyPoses(tip_mm=np.array(tips), quat=np.array(quats), joints=np.zeros((n, 5)), tcp=True)


def junction_params(path):
    """Every key knot inside the run and every arc junction (the Q2 of each biarc)."""
    return np.unique(np.concatenate((path.knots[1:-1], path.orientation.breaks[1::2])))


# ------------------------------------------------------------------------------------------------
# Options
# ------------------------------------------------------------------------------------------------

def test_unknown_option_names_the_key_and_the_allowed_ones():
    with pytest.raises(MotionError) as exc:
        build_biarc(table_keys(), {"wieght": 2})
    msg = str(exc.value)
    assert "wieght" in msg
    for key in DEFAULT_OPTIONS:
        assert key in msg


@pytest.mark.parametrize("options", [
    {"weight": 0}, {"weight": -1}, {"weight": "heavy"}, {"tangent": "spline"}, {"ik": "magic"},
    {"tangent_magnitude": "huge"}, {"parameterization": "centripetal"}, {"angle_scale_mm": 0},
    {"weights": [1, 2, 3]}, {"weights": [[1, 1]] * 8 + [[1, -1]]}, {"tangent_scale": float("nan")},
    {"tangent": "angular_velocity", "angular_velocity_rad_s": [[0, 0, 1]] * 3},
    {"angular_velocity_rad_s": [[1], [1, 2]]}, {"angular_velocity_rad_s": [1, 2, 3]},
    {"angular_velocity_rad_s": [[1, 2, 3], [1, 2, "x"]]}, {"angular_velocity_rad_s": [[1, 2, float("inf")]]},
])
def test_bad_option_values_are_refused(options):
    with pytest.raises(MotionError):
        build_biarc(table_keys(), options)


def test_coincident_keys_are_refused():
    keys = table_keys()
    q = np.concatenate((keys.quat[:3], keys.quat[2:3], keys.quat[3:]))
    with pytest.raises(MotionError, match="zero-length"):
        build_biarc(KeyPoses(tip_mm=np.zeros((11, 3)), quat=q, joints=np.zeros((11, 5))), {})


def test_evaluation_outside_the_domain_is_refused():
    path = build_biarc(table_keys(), {})
    with pytest.raises(MotionError):
        path(path.u_end * 1.01)


# ------------------------------------------------------------------------------------------------
# Table 3.1 (dissertation Sec. 3.5, Figs. 3.4-3.8, DESIGN.md trap 4)
# ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("weight, expected_deg", [(0.5, 0.507), (2.0, 0.170)])
def test_table_3_1_projected_ik_tool_axis_deviation_trap_4(weight, expected_deg):
    """The tool axis of the projected joints differs from the biarc's by DESIGN.md trap 4's figures."""
    path = build_biarc(table_keys(), {**THESIS, "weight": weight})
    u = np.linspace(path.u_start, path.u_end, 9001)
    q = path(u).quat
    ac = projected_ac(q)
    realized = head_quat_by_products(ac[:, 0], ac[:, 1])
    deviation = angle_deg(qrotate(q, TOOL_Y), qrotate(realized, TOOL_Y))
    assert deviation.max() == pytest.approx(expected_deg, abs=0.005)
    # zero at the keys: they are on the head's constraint manifold
    assert np.max(deviation[::1000]) < 1e-5


@pytest.mark.parametrize("weight", [0.5, 2.0])
def test_table_3_1_joint_trajectories_pass_the_keys_are_c1_and_stay_near_linear(weight):
    path = build_biarc(table_keys(), {**THESIS, "weight": weight})
    keys_ac = np.radians(np.stack((TABLE_3_1_A, TABLE_3_1_C), 1))
    assert np.allclose(projected_ac(path(path.knots).quat), keys_ac, atol=1e-13)
    # C1 in A and C: one-sided difference quotients agree across every key and arc junction
    h = 1e-6
    for uj in junction_params(path):
        left = (projected_ac(path(np.array([uj - 2 * h, uj - h, uj])).quat))
        right = (projected_ac(path(np.array([uj, uj + h, uj + 2 * h])).quat))
        slope_left = (3 * left[2] - 4 * left[1] + left[0]) / (2 * h)
        slope_right = (-3 * right[0] + 4 * right[1] - right[2]) / (2 * h)
        assert np.allclose(slope_left, slope_right, atol=1e-5), uj
    # close to the piecewise-linear joint path in C-space (Figs. 3.5b, 3.8b): within a few degrees
    u = np.linspace(path.u_start, path.u_end, 4001)
    ac = np.degrees(projected_ac(path(u).quat))
    kd = np.degrees(keys_ac)
    dist = np.min([_segment_distance(ac, kd[i], kd[i + 1]) for i in range(9)], axis=0)
    assert dist.max() < (5.0 if weight == 0.5 else 1.5)
    assert dist.max() > 0.2  # but not the polyline itself


def test_table_3_1_weights_0_5_and_2_give_different_motions_fig_3_7():
    acs = []
    for weight in (0.5, 2.0):
        path = build_biarc(table_keys(), {**THESIS, "weight": weight})
        u = np.linspace(path.u_start, path.u_end, 1801)  # keys at every 200th sample
        acs.append(np.degrees(projected_ac(path(u).quat)))
    diff = np.abs(acs[0] - acs[1]).max(axis=0)
    assert np.all(diff > 2.0)
    # the same keys at the same u (uniform parameterization)
    assert np.allclose(acs[0][::200], acs[1][::200], atol=1e-12)


def _segment_distance(p, a, b):
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


# ------------------------------------------------------------------------------------------------
# Linear joint interpolation is a helix in the image space (Eqs. 3.14-3.19)
# ------------------------------------------------------------------------------------------------

def test_linear_a_c_interpolation_has_the_constant_curvature_and_torsion_of_eqs_3_18_3_19():
    a_keys = np.radians(TABLE_3_1_A)
    c_keys = np.radians(TABLE_3_1_C)
    h = 2e-3
    stencil = np.arange(-2, 3) * h
    worst_kappa = worst_tau = 0.0
    for i in range(9):
        da, dc = a_keys[i + 1] - a_keys[i], c_keys[i + 1] - c_keys[i]
        kappa_eq = 2 * abs(dc * da) / (dc ** 2 + da ** 2)          # Eq. 3.18
        tau_eq = abs(dc ** 2 - da ** 2) / (dc ** 2 + da ** 2)      # Eq. 3.19
        kappas, taus = [], []
        for t in np.linspace(0.05, 0.95, 7):
            tt = t + stencil
            x = head_quat_by_products(a_keys[i] + tt * da, c_keys[i] + tt * dc)  # Eqs. 3.14, 3.15, 3.7
            d1 = (x[3] - x[1]) / (2 * h)
            d2 = (x[3] - 2 * x[2] + x[1]) / h ** 2
            d3 = (x[4] - 2 * x[3] + 2 * x[1] - x[0]) / (2 * h ** 3)
            w = wedge3(d1, d2, x[2])
            kappas.append(np.sqrt(w @ w / (d1 @ d1) ** 3))                       # Eq. 3.16
            taus.append(np.linalg.det(np.stack((d1, d2, d3, x[2]))) / (w @ w))   # Eq. 3.17
        kappas, taus = np.array(kappas), np.abs(taus)
        worst_kappa = max(worst_kappa, np.max(np.abs(kappas - kappa_eq)))
        worst_tau = max(worst_tau, np.max(np.abs(taus - tau_eq)))
    assert worst_kappa < 1e-5
    assert worst_tau < 1e-4


def test_biarc_is_not_a_helix_its_arcs_are_planar_eq_3_6():
    """Every point of each arc lies in the hyperplane through 0 with normal Q0 ^ Q1 ^ Q2 (Eq. 3.6)."""
    path = build_biarc(table_keys(), {**THESIS, "weight": 0.5})
    c = path.orientation
    for k in range(c.breaks.size - 1):
        normal = wedge3(*c.ctrl[k])
        normal /= np.linalg.norm(normal)
        u = np.linspace(c.breaks[k], c.breaks[k + 1], 101)
        pts = path.homogeneous(u)
        assert np.max(np.abs(pts @ normal) / np.linalg.norm(pts, axis=1)) < 1e-12
        # the normalized rotations too (a multiple of a point of the hyperplane is in it)
        assert np.max(np.abs(path(u).quat @ normal)) < 1e-12
    # Piecewise: away from the two end biarcs (whose end tangent lies along the end chord, so both
    # of their arcs share one hyperplane) consecutive arcs lie in different hyperplanes.
    normals = np.array([wedge3(*ctrl) for ctrl in c.ctrl])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    cos = np.abs(np.sum(normals[1:] * normals[:-1], axis=1))
    assert np.allclose(cos[[0, -1]], 1.0)
    assert np.max(cos[1:-1]) < 1 - 1e-4


# ------------------------------------------------------------------------------------------------
# Properties on random runs
# ------------------------------------------------------------------------------------------------

OPTION_SETS = [
    {},
    {"weight": 0.5},
    {"weight": 2.0, "position_weight": 0.7},
    {"tangent": "angular_velocity"},
    {"tangent_magnitude": "constant", "angular_velocity_rad_s": 0.01, "parameterization": "uniform"},
    {"parameterization": "uniform", "tangent_scale": 0.5},
]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n=st.integers(2, 12), which=st.integers(0, len(OPTION_SETS) - 1),
       pure_rotation=st.integers(0, 2))
def test_random_runs_interpolate_the_keys_and_are_c1_everywhere(seed, n, which, pure_rotation):
    rng = np.random.default_rng(seed)
    keys = random_run(rng, n, pure_rotation=min(pure_rotation, n - 1))
    options = dict(OPTION_SETS[which])
    if rng.uniform() < 0.5 and "weights" not in options:
        options["weights"] = rng.uniform(0.3, 3.0, size=(n - 1, 2)).tolist()
    path = build_biarc(keys, options)
    at_keys = path(path.knots)
    assert np.max(np.abs(at_keys.quat - keys.quat)) < 1e-14
    assert np.max(np.abs(at_keys.tip_mm - keys.tip_mm)) < 1e-12
    span = path.u_end - path.u_start
    h = 1e-7 * span
    for uj in junction_params(path):
        u_left = np.array([uj - 2 * h, uj - h, uj])
        u_right = np.array([uj, uj + h, uj + 2 * h])
        for get in (lambda u: path.homogeneous(u), lambda u: path(u).quat, lambda u: path(u).tip_mm):
            left, right = get(u_left), get(u_right)
            slope_left = (3 * left[2] - 4 * left[1] + left[0]) / (2 * h)
            slope_right = (-3 * right[0] + 4 * right[1] - right[2]) / (2 * h)
            scale = 1.0 + np.max(np.abs(slope_left))
            assert np.max(np.abs(slope_left - slope_right)) < 1e-4 * scale, uj
        # the analytic derivative is the same from both sides
        d = path(np.array([uj - 1e-12 * span, uj + 1e-12 * span]), 1)
        assert np.allclose(d.quat[0], d.quat[1], atol=1e-8)
        assert np.allclose(d.tip_mm[0], d.tip_mm[1], atol=1e-8 * (1 + np.abs(d.tip_mm).max()))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), which=st.integers(0, len(OPTION_SETS) - 1))
def test_analytic_derivatives_match_finite_differences(seed, which):
    rng = np.random.default_rng(seed)
    keys = random_run(rng, 6)
    path = build_biarc(keys, OPTION_SETS[which])
    breaks = path.orientation.breaks
    # points strictly inside arcs (second derivatives jump at the breaks)
    u = (breaks[:-1, None] + np.diff(breaks)[:, None] * np.array([0.13, 0.5, 0.91])).ravel()
    h = 1e-6 * (path.u_end - path.u_start)
    for order in (1, 2):
        lo, hi, mid = path(u - h, order - 1), path(u + h, order - 1), path(u, order)
        for name in ("quat", "tip_mm"):
            fd = (getattr(hi, name) - getattr(lo, name)) / (2 * h)
            exact = getattr(mid, name)
            assert np.max(np.abs(fd - exact)) < 1e-5 * (1 + np.max(np.abs(exact))), (order, name)
    # the normalized curve stays unit and its derivative is tangent to the unit sphere
    q, q1 = path(u).quat, path(u, 1).quat
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.max(np.abs(np.sum(q * q1, axis=1))) < 1e-12


def test_derivative_at_a_key_is_the_tangent_homogeneous_and_its_projection_normalized():
    rng = np.random.default_rng(7)
    path = build_biarc(random_run(rng, 7), {"weight": 0.8})
    t = path.quat_tangents
    assert np.allclose(path.homogeneous(path.knots, 1), t, atol=1e-12)
    q = path.key_quat
    projected = t - np.sum(q * t, axis=1, keepdims=True) * q
    assert np.allclose(path(path.knots, 1).quat, projected, atol=1e-12)
    # the chord tangents of Fig. 3.3 are not orthogonal to q, so these differ
    assert np.max(np.abs(projected - t)) > 1e-6
    assert np.allclose(path(path.knots, 1).tip_mm, path.position_tangents, atol=1e-12)


def test_angular_velocity_tangents_follow_eq_3_4():
    rng = np.random.default_rng(3)
    keys = random_run(rng, 5)
    omega = rng.normal(size=(5, 3)) * 0.05
    path = build_biarc(keys, {"tangent": "angular_velocity", "angular_velocity_rad_s": omega.tolist()})
    # q' = omega q / 2 exactly; orthogonal to q, so the normalized curve reproduces it
    expected = 0.5 * qmul(np.concatenate((omega, np.zeros((5, 1))), 1), keys.quat)
    assert np.allclose(path(path.knots, 1).quat, expected, atol=1e-13)
    # the angular velocity of the unit curve, 2 q' q*, is the given one at every key
    q, q1 = path(path.knots).quat, path(path.knots, 1).quat
    w = 2 * qmul(q1, q * np.array([-1, -1, -1, 1]))
    assert np.allclose(w[:, :3], omega, atol=1e-13)
    assert np.allclose(w[:, 3], 0.0, atol=1e-13)
    # a scalar angular velocity in constant mode: |q'| = |omega| / 2 with the neighbours' axis
    path = build_biarc(keys, {"tangent": "angular_velocity", "tangent_magnitude": "constant",
                              "angular_velocity_rad_s": 0.2})
    assert np.allclose(np.linalg.norm(path.quat_tangents, axis=1), 0.1)


def test_per_arc_weights_split_the_interval_so_that_alpha_equals_beta():
    path = build_biarc(table_keys(), {**THESIS, "weights": [[0.5, 2.0]] + [[1.0, 1.0]] * 8})
    b = path.orientation.breaks
    assert b[1] == pytest.approx(0.4)  # h w1 / (w1 + w3) = 2 * 0.5 / 2.5
    qc = path.control_quaternions[0]
    alpha = 2.0 / (2 * 2.5)
    assert np.allclose(qc[1], qc[0] + alpha * path.quat_tangents[0])
    assert np.allclose(qc[3], qc[4] - alpha * path.quat_tangents[1])
    assert np.allclose(qc[2], 0.5 * (qc[1] + qc[3]))  # Eq. 3.31


def test_arc_type_follows_the_weight():
    """w < 1 elliptic, w = 1 parabolic, w > 1 hyperbolic: the conic's discriminant sign in the arc plane."""
    keys = table_keys()
    kinds = []
    for weight in (0.5, 1.0, 2.0):
        path = build_biarc(keys, {**THESIS, "weight": weight})
        p0, p1, p2 = path.orientation.ctrl[4]
        # a rational quadratic in standard form with weight w: the point at t = 1/2 divides the segment
        # from the chord midpoint M to P1 in the ratio w : 1 (shoulder point), w/(1+w)
        u_mid = 0.5 * (path.orientation.breaks[4] + path.orientation.breaks[5])
        shoulder = path.homogeneous(np.array([u_mid]))[0]
        m = 0.5 * (p0 + p2)
        ratio = np.linalg.norm(shoulder - m) / np.linalg.norm(p1 - m)
        assert ratio == pytest.approx(weight / (1 + weight), rel=1e-12)
        kinds.append(ratio)
    assert kinds[0] < 0.5 - 0.1 and kinds[1] == pytest.approx(0.5) and kinds[2] > 0.5 + 0.1


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), weight=st.sampled_from([0.3, 1.0, 3.0]))
def test_chord_tangents_make_no_loops_the_curve_moves_forward_along_every_chord(seed, weight):
    rng = np.random.default_rng(seed)
    # uneven steps (a long block next to a very short one) are where an unlimited biarc loops
    keys = random_run(rng, 8, turn_deg=60.0, step_mm=(0.05, 20.0), rot_deg=(0.1, 25.0))
    path = build_biarc(keys, {"weight": weight, "position_weight": weight})
    for i in range(keys.n - 1):
        u = np.linspace(path.knots[i], path.knots[i + 1], 400)
        for points, curve in ((keys.tip_mm, path(u).tip_mm), (path.key_quat, path.homogeneous(u))):
            chord = points[i + 1] - points[i]
            along = (curve - points[i]) @ chord
            assert np.all(np.diff(along) >= -1e-9 * (chord @ chord))
            assert along[0] == pytest.approx(0.0, abs=1e-12) and along[-1] == pytest.approx(chord @ chord)


def test_pure_rotation_block_keeps_the_tool_tip_still():
    rng = np.random.default_rng(11)
    keys = random_run(rng, 6)
    tips = keys.tip_mm.copy()
    tips[3] = tips[2]  # block 3 only turns the tool
    keys = KeyPoses(tip_mm=tips, quat=keys.quat, joints=keys.joints, tcp=True)
    path = build_biarc(keys, {})
    u = np.linspace(path.knots[2], path.knots[3], 50)
    assert np.max(np.abs(path(u).tip_mm - tips[2])) < 1e-12
    assert angle_deg(path(u[:1]).quat, path(u[-1:]).quat)[0] > 0.1


def test_batch_equals_loop_and_shapes_follow_u():
    path = build_biarc(table_keys(), {"weight": 0.7})
    u = np.linspace(path.u_start, path.u_end, 12).reshape(3, 4)
    batch = path(u, 1)
    assert batch.quat.shape == (3, 4, 4) and batch.tip_mm.shape == (3, 4, 3)
    for idx in np.ndindex(u.shape):
        one = path(u[idx], 1)
        assert one.quat.shape == (4,)
        assert np.allclose(one.quat, batch.quat[idx], atol=0, rtol=0)


def test_chord_parameterization_is_tip_length_plus_scaled_angle():
    rng = np.random.default_rng(5)
    keys = random_run(rng, 5)
    path = build_biarc(keys, {"angle_scale_mm": 20.0})
    dp = np.linalg.norm(np.diff(keys.tip_mm, axis=0), axis=1)
    q = keys.quat
    theta = 2 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0, 1))
    assert np.allclose(np.diff(path.knots), np.hypot(dp, 20.0 * theta))
    assert path.knots[0] == 0.0


# ------------------------------------------------------------------------------------------------
# Projected IK through the kinematics interface
# ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def thesis_machine():
    from cncmotion.machine import load_machine

    return load_machine("thesis-ac-head")


def table_keys_on(machine, tcp=False):
    """Table 3.1 as a joint program on the thesis head (X Y Z at 0) with the kinematics in ``extra``."""
    kin = machine.kinematics
    joints = np.zeros((10, machine.n_joints))
    joints[:, machine.joint_names.index("a")] = np.radians(TABLE_3_1_A)
    joints[:, machine.joint_names.index("c")] = np.radians(TABLE_3_1_C)
    tip, quat = kin.forward(joints)
    return KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=tcp, kinematics=kin)


@pytest.mark.parametrize("weight, expected_deg", [(0.5, 0.507), (2.0, 0.170)])
def test_table_3_1_on_the_thesis_machine_projected_and_exact_ik(thesis_machine, weight, expected_deg):
    from cncmotion.compare import realized_axis_deviation_deg

    kin = thesis_machine.kinematics
    keys = table_keys_on(thesis_machine)
    ia, ic = thesis_machine.joint_names.index("a"), thesis_machine.joint_names.index("c")
    for ik in ("projected", "exact"):
        path = build_biarc(keys, {**THESIS, "weight": weight, "ik": ik})
        u = np.linspace(path.u_start, path.u_end, 9001)  # the keys at every 1000th sample
        joints = path.joints(u, kin, keys.joints[0])
        # Through the ten keys.  CC1 (A = 0) is the pole of the tool axis: there C does not change the
        # tool axis, and the exact-axis IK ramps C to the direction the biarc leaves the pole in (a few
        # deg), while the projection reads C from the whole quaternion (spin included) and keeps it.
        first = 0 if ik == "projected" else 1
        assert np.allclose(joints[::1000][first:], keys.joints[first:], atol=1e-9)
        assert joints[0, ia] == pytest.approx(0.0, abs=1e-12)
        assert np.max(np.abs(joints[:, kin.linear_index])) == 0.0      # joint program: X Y Z stay
        deviation = realized_axis_deviation_deg(path.quat(u), joints, kin)
        if ik == "projected":
            assert deviation.max() == pytest.approx(expected_deg, abs=0.005)   # DESIGN.md trap 4
            assert np.allclose(joints[:, [ia, ic]], projected_ac(path.quat(u)), atol=1e-12)
        else:
            # exact for the tool axis, except inside the 0.02 deg pole zone around CC1 (A = 0)
            away = np.abs(joints[:, ia]) > np.radians(0.05)
            assert deviation[away].max() < 1e-9
            assert deviation.max() < 0.03
        # C1 in A and C at every key and arc junction after the first (the pole at CC1 aside)
        h = 1e-6
        for uj in junction_params(path)[1:]:
            j = path.joints(np.array([uj - 2 * h, uj - h, uj, uj + h, uj + 2 * h]), kin, joints[0])
            left = (3 * j[2] - 4 * j[1] + j[0]) / (2 * h)
            right = (-3 * j[2] + 4 * j[3] - j[4]) / (2 * h)
            assert np.allclose(left[[ia, ic]], right[[ia, ic]], atol=1e-4), (ik, uj)


def test_joint_program_tip_is_the_forward_kinematics_of_the_joints(thesis_machine):
    kin = thesis_machine.kinematics
    keys = table_keys_on(thesis_machine)
    path = build_biarc(keys, {"weight": 0.7})
    u = np.linspace(path.u_start, path.u_end, 501)
    joints = path.joints(u, kin, keys.joints[0])
    tip, _ = kin.forward(joints)
    assert np.allclose(path(u).tip_mm, tip, atol=1e-9)
    assert np.allclose(path(path.knots).tip_mm, keys.tip_mm, atol=1e-9)
    # its derivative by differences inside the arcs, compared on points off the breaks
    b = path.orientation.breaks
    um = 0.5 * (b[1:] + b[:-1])
    d = path(um, 1).tip_mm
    hh = 1e-5
    fd = (path(um + hh).tip_mm - path(um - hh).tip_mm) / (2 * hh)
    assert np.allclose(d, fd, rtol=1e-5, atol=1e-6)


def test_projected_ik_is_refused_on_another_machine():
    from cncmotion.machine import load_machine

    machine = load_machine("xyzac-trt")
    kin = machine.kinematics
    joints = np.zeros((3, 5))
    joints[:, 3] = np.radians([0, 10, 20])
    joints[:, 0] = [0, 1, 2]
    tip, quat = kin.forward(joints)
    keys = KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=True, kinematics=kin)
    path = build_biarc(keys, {"ik": "projected"})
    with pytest.raises(MotionError, match="3.12"):
        path.joints(np.array([0.0, 1.0]), kin, joints[0])
    # exact IK on a TCP program: the tip follows the position curve through the key tips
    u = np.linspace(path.u_start, path.u_end, 51)
    exact = build_biarc(keys, {}).joints(u, kin, joints[0])
    assert np.allclose(kin.forward(exact)[0], build_biarc(keys, {})(u).tip_mm, atol=1e-9)


@pytest.mark.parametrize("machine_name, tcp", [("thesis-ac-head", False), ("thesis-ac-head", True),
                                               ("xyzac-trt", True), ("xyzac-trt", False)])
@pytest.mark.parametrize("ik", ["exact", "projected"])
@pytest.mark.parametrize("c2", ["off", "blend"])
def test_native_joint_jets_and_feed_speed_match_differences_of_the_joints(machine_name, tcp, ik, c2):
    """The time law's native hooks (piece_jets, feed_speed) agree with differences through the IK, on the C1
    biarc and on its C2 blend (tolerance 0.01 mm, 0.1 deg at the inner keys)."""
    from cncmotion.interpolate.base import MEASURE_ROTARY, MEASURE_XYZ
    from cncmotion.machine import load_machine

    machine = load_machine(machine_name)
    if ik == "projected" and machine_name != "thesis-ac-head":
        pytest.skip("the projection is the thesis head's")
    kin = machine.kinematics
    rng = np.random.default_rng(8)
    joints = np.zeros((7, machine.n_joints))
    joints[:, kin.linear_index] = np.cumsum(rng.normal(size=(7, 3)), axis=0) * 4
    joints[:, kin.rotary_index[0]] = np.radians(np.linspace(15, 40, 7)) * (1 if machine_name != "xyzac-trt" else -1)
    joints[:, kin.rotary_index[1]] = np.radians(np.linspace(-10, 60, 7))
    tip, quat = kin.forward(joints)
    tol = np.where(np.arange(7) % 6 == 0, 0.0, 1.0)
    keys = KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=tcp, kinematics=kin, tolerance_mm=0.01 * tol,
                    tolerance_deg=0.1 * tol)
    path = build_biarc(keys, {"ik": ik, "weight": 0.8, "c2": c2})
    assert path.blend_lo.size == (0 if c2 == "off" else 2 * keys.n - 3)     # every inner key and junction
    b = path.orientation.breaks
    u = np.sort(np.concatenate([b[:-1] + f * np.diff(b) for f in (0.2, 0.5, 0.8)]))
    j0, j1, j2 = path.joint_jets(u, joints[0])
    assert np.allclose(j0, path.joints(u, kin, joints[0]), atol=0)
    h = 1e-5 * (path.u_end - path.u_start)
    jp, jm = path.joints(u + h, kin, j0[0]), path.joints(u - h, kin, j0[0])
    assert np.allclose(j1, (jp - jm) / (2 * h), rtol=1e-5, atol=1e-7)
    assert np.allclose(j2, (jp - 2 * j0 + jm) / h ** 2, rtol=1e-3, atol=1e-5 * (1 + np.abs(j2).max()))
    # the piece form: derivatives with respect to the local w of each key interval
    piece = np.clip(np.searchsorted(path.knots, u, side="right") - 1, 0, keys.n - 2)
    k = np.diff(path.knots)[piece]
    w = (u - path.knots[piece]) / k
    p0, p1, p2 = path.piece_jets(piece, w)
    assert np.allclose(p1, j1 * k[:, None]) and np.allclose(p2, j2 * (k * k)[:, None])
    xyz = path.feed_speed(piece, w, np.full(u.size, MEASURE_XYZ))
    program_xyz = path(u, 1).tip_mm if tcp else j1[:, kin.linear_index]
    assert np.allclose(xyz, np.linalg.norm(program_xyz, axis=1) * k)
    rot = path.feed_speed(piece, w, np.full(u.size, MEASURE_ROTARY))
    assert np.allclose(rot, np.degrees(np.linalg.norm(j1[:, kin.rotary_index], axis=1)) * k)


def test_joint_tangents_lie_on_the_head_manifold_eq_3_8_and_leave_the_pole_along_c(thesis_machine):
    """tangent: joints puts every key tangent in the tangent space of D1^2 - D2^2 - D3^2 + D4^2 = 0."""
    kin = thesis_machine.kinematics
    keys = table_keys_on(thesis_machine)
    q_form = np.diag([1.0, -1.0, -1.0, 1.0])                    # Eq. 3.10 in (w, x, y, z)

    def off_manifold(path):
        wxyz = [3, 0, 1, 2]
        q, t = path.key_quat[:, wxyz], path.quat_tangents[:, wxyz]
        return np.abs(np.einsum("ij,jk,ik->i", q, q_form, t)).max()

    local = build_biarc(keys, {})
    on = build_biarc(keys, {"tangent": "joints"})
    assert off_manifold(on) < 1e-9 < 1e-5 < off_manifold(local)
    # keys exact and C1 as ever
    assert np.allclose(on(on.knots).quat, keys.quat, atol=1e-14)
    # exact-axis IK: C leaves CC1 (A = 0, the pole) along the programmed C = 0 instead of swinging
    u = np.linspace(on.u_start, on.u_end, 20001)
    c = {name: np.degrees(p.joints(u, kin, keys.joints[0])[:, 4]) for name, p in (("local", local), ("on", on))}
    rate = {k: np.max(np.abs(np.diff(v) / np.diff(u))) for k, v in c.items()}
    assert rate["on"] < 5.0 < 50.0 < rate["local"]          # deg per unit u
    assert abs(c["on"][0]) < 0.01


@pytest.mark.parametrize("name", ["xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head"])
def test_tool_axis_jacobian_and_curvature_in_closed_form_equal_differences(name):
    """The exact-IK rates solve J theta' = t' with J and H(theta', theta') of the forward tool-axis map in
    closed form (Eq. (1) of the kinematics); they equal central differences of forward kinematics."""
    from cncmotion.kinematics.rates import axis_derivatives as _axis_derivatives
    from cncmotion.machine import load_machine

    kin = load_machine(name).kinematics
    rng = np.random.default_rng(5)
    rot = rng.uniform(-1.5, 1.5, (400, 2))
    rates = rng.normal(size=(400, 2))
    joints = np.zeros((400, kin.n_joints))

    def axis(r):
        j = joints.copy()
        j[:, kin.rotary_index] = r
        return kin.tool_axis(kin.forward(j)[1])

    t, jac, second = _axis_derivatives(kin, rot)
    np.testing.assert_allclose(t, axis(rot), atol=1e-15)
    h = 1e-6
    for c in range(2):
        step = np.zeros(2)
        step[c] = h
        np.testing.assert_allclose(jac[:, :, c], (axis(rot + step) - axis(rot - step)) / (2 * h), atol=1e-9)
    s = 1e-4
    fd = (axis(rot + s * rates) - 2 * axis(rot) + axis(rot - s * rates)) / (s * s)
    np.testing.assert_allclose(second(rates), fd, atol=1e-6)


def test_rational_quadratic_speed_equals_the_norm_of_the_derivative():
    """``RationalQuadraticSpline.speed`` (the feed measure's integrand) is |C'(u)| without forming C."""
    from cncmotion.interpolate.biarc import biarc_spline

    rng = np.random.default_rng(8)
    n = 40
    knots = np.cumsum(rng.uniform(0.5, 2.0, n))
    points = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    tangents = rng.normal(size=(n, 3))
    spline = biarc_spline(points, tangents, knots, rng.uniform(0.3, 3.0, n - 1), rng.uniform(0.3, 3.0, n - 1))
    u = np.concatenate((rng.uniform(knots[0], knots[-1], 5000), knots, spline.breaks))
    want = np.linalg.norm(spline(u, 1), axis=-1)
    np.testing.assert_allclose(spline.speed(u), want, rtol=1e-11, atol=1e-12 * want.max())
    assert spline.speed(u[:5000].reshape(50, 100)).shape == (50, 100)
