"""Dual-quaternion 4-point subdivision interpolator (ch. 4, Eqs. 4.2-4.7; App. A)."""

from pathlib import Path

import numpy as np
import pytest

from cncmotion.errors import MotionError
from cncmotion.geometry.dualquat import dq_from_pose, dq_to_pose, dq_transform_points
from cncmotion.geometry.dualvel import point_velocity, screw_axis, dual_velocity
from cncmotion.geometry.fourpoint import refine, subdivide
from cncmotion.geometry.quat import qconj, qfrom_axis_angle, qmul, qnormalize
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.subdivision import (
    build_subdivision, extended_polygon, fourpoint_curve, key_points, make_scheme, tip_deviation_from_polyline,
    validate_options,
)

W = 1.0 / 16.0

# Table 4.1 of the dissertation: x y z (pivot point), theta_A about x, theta_C about z (deg)
TABLE_4_1 = np.array([
    [-0.0499, 1.1717, 4.8600, 11.4210, 2.7550],
    [-0.0148, -1.1867, 5.2681, -7.3160, -1.1910],
    [0.0004, -2.7558, 5.1969, -16.7896, 0.0809],
    [0.0102, -4.1193, 4.9501, -24.0767, 0.3361],
    [0.0136, -5.2711, 4.6330, -28.9988, 0.3501],
    [0.0125, -6.2307, 4.3285, -31.4808, 0.2974],
    [0.0072, -6.7454, 4.2291, -28.4045, 0.2008],
    [-0.0012, -6.4152, 4.4644, -15.4525, 0.0082],
    [-0.0052, -5.5897, 4.6232, 2.6137, 0.9420],
    [-0.0017, -4.6435, 4.4840, 22.7803, 0.0098],
])


def scheme(keys, options=None):
    """The dissertation's scheme on the keys themselves (no grading: u = key index): the 4-point rule, selected
    explicitly (the default is the 6-point one)."""
    return build_subdivision(keys, {"grade": 0, "scheme": "4point", **(options or {})})


def _keys(tip, quat):
    return KeyPoses(tip_mm=np.asarray(tip, float), quat=np.asarray(quat, float), joints=np.zeros((len(tip), 5)))


def table_keys():
    a = np.radians(TABLE_4_1[:, 3])
    c = np.radians(TABLE_4_1[:, 4])
    q = qmul(qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), c), qfrom_axis_angle(np.array([1.0, 0.0, 0.0]), a))
    return _keys(TABLE_4_1[:, :3], q)


def random_keys(seed, n=8, step_mm=5.0, step_rad=0.3, offset=(300.0, -200.0, 100.0)):
    rng = np.random.default_rng(seed)
    tip = np.cumsum(rng.normal(scale=step_mm, size=(n, 3)), axis=0) + np.asarray(offset)
    axis = qnormalize(rng.normal(size=(n, 3)) + [0.0, 0.0, 3.0])
    quat = qfrom_axis_angle(axis, np.cumsum(rng.normal(scale=step_rad, size=n)))
    return _keys(tip, quat)


def reference_limit(keys, options, rounds):
    """Points of the limit curve at u = j 2^-rounds, by plain rounds of the kernel (no evaluator)."""
    opts = validate_options(options)
    pts = key_points(keys, opts["position"])
    n = keys.n
    if opts["scheme"] == "6point":
        six = make_scheme("6point", opts["w"])
        ref = extended_polygon(pts, opts["w"], "tangent", scheme="6point")     # positions -4 .. n+3
        for _ in range(rounds):
            ref = six.refine_open(ref)
        first = 4 << rounds
        ref = ref[first:first + (n - 1) * (1 << rounds) + 1]
    elif opts["ends"] == "double":
        ref = subdivide(pts, rounds, opts["w"])
    else:
        ref = extended_polygon(pts, opts["w"], "tangent")[1:-1]   # positions -2 .. n+1
        for _ in range(rounds):
            ref = refine(ref, opts["w"])
        first = 2 << rounds
        ref = ref[first:first + (n - 1) * (1 << rounds) + 1]
    if opts["position"] == "screw":
        quat, tip = dq_to_pose(ref)
    else:
        tip, quat = ref[:, :3], qnormalize(ref[:, 3:])
    return np.arange(ref.shape[0]) / float(1 << rounds), tip, quat


def angle_deg(p, q):
    """Rotation angle between unit quaternions, accurate near 0 (unlike arccos of the dot product)."""
    rel = qmul(qconj(p), q)
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(rel[..., :3], axis=-1), np.abs(rel[..., 3])))


MODES = [(e, p) for e in ("tangent", "double") for p in ("screw", "separate")]


# ------------------------------------------------------------------------------- the scheme itself

@pytest.mark.parametrize("ends", ["tangent", "double"])
def test_rounds_keep_old_points_and_follow_eq_4_2(ends):
    keys = table_keys()
    opts = validate_options({"scheme": "4point", "ends": ends})
    p = extended_polygon(key_points(keys, "screw"), W, ends)
    for _ in range(3):
        q = refine(p, W)
        np.testing.assert_array_equal(q[0::2], p)                      # interpolation: old points kept
        ext = np.concatenate((p[:1], p, p[-1:]))
        eq42 = (0.5 + W) * (ext[1:-2] + ext[2:-1]) - W * (ext[:-3] + ext[3:])
        np.testing.assert_allclose(q[1::2], eq42, rtol=0, atol=1e-14)  # Eq. 4.2
        # Fig. 4.2 / Eq. 4.7: new = S + 2w (S - T), on the line through the midpoints S_i and T_i
        s_mid = 0.5 * (ext[1:-2] + ext[2:-1])
        t_mid = 0.5 * (ext[:-3] + ext[3:])
        np.testing.assert_allclose(q[1::2], s_mid + 2 * W * (s_mid - t_mid), atol=1e-14)
        p = q
    assert opts["w"] == W


def test_new_pose_lies_on_the_screw_motion_through_the_midpoints():
    """The line (1 - t) S + t Q_{i+1/2} (Eq. 4.7) is a motion about one fixed screw axis (Fig. 4.2)."""
    pts = key_points(table_keys(), "screw")
    i = 3
    s_mid = 0.5 * (pts[i] + pts[i + 1])
    t_mid = 0.5 * (pts[i - 1] + pts[i + 2])
    new = refine(pts, W)[2 * i + 1]
    t = np.linspace(0.0, 1.0, 7)[:, None]
    line = (1 - t) * s_mid + t * new
    np.testing.assert_allclose(new - s_mid, 2 * W * (s_mid - t_mid), atol=1e-14)
    omega, v0 = dual_velocity(line, np.broadcast_to(new - s_mid, line.shape))
    l, l0, _, _ = screw_axis(omega, v0)
    np.testing.assert_allclose(l, np.broadcast_to(l[0], l.shape), atol=1e-9)
    np.testing.assert_allclose(l0, np.broadcast_to(l0[0], l0.shape), atol=1e-9)


def test_table_4_1_four_rounds_give_135_in_between_poses():
    """Ten positions, w = 1/16, four rounds: 145 poses, 135 of them new (the dissertation's count)."""
    keys = table_keys()
    path = scheme(keys, {"ends": "double", "tol_mm": 1e-4, "tol_deg": 1e-4})
    ref = subdivide(key_points(keys, "screw"), 4, W)
    assert ref.shape[0] == 145 and ref.shape[0] - keys.n == 135
    quat, tip = dq_to_pose(ref)
    # every interval is refined past four rounds, so u = j/16 are refined points: the same poses
    assert path.levels.min() >= 4
    point = path(np.arange(145) / 16.0)
    np.testing.assert_allclose(point.tip_mm, tip, atol=1e-12)
    assert angle_deg(point.quat, quat).max() < 1e-10


# --------------------------------------------------------------------------------- exactness

@pytest.mark.parametrize("ends,position", MODES)
def test_path_passes_exactly_through_keys(ends, position):
    keys = random_keys(1)
    path = scheme(keys, {"ends": ends, "position": position})
    point = path(path.knots)
    np.testing.assert_array_equal(point.tip_mm, keys.tip_mm)
    np.testing.assert_array_equal(point.quat, keys.quat)
    near = path(path.knots[1:-1] + 1e-12)
    np.testing.assert_allclose(near.tip_mm, keys.tip_mm[1:-1], atol=1e-9)
    single = path(2.0)
    np.testing.assert_array_equal(single.tip_mm, keys.tip_mm[2])
    assert path.knots.tolist() == list(range(keys.n))


@pytest.mark.parametrize("ends", ["tangent", "double"])
def test_cubic_in_every_component_is_reproduced(ends):
    """w = 1/16: points from a cubic in each of the 8 dual-quaternion components give that cubic."""
    rng = np.random.default_rng(5)
    coef = rng.normal(size=(4, 8))
    n = 9
    cubic = lambda u, d=0: sum(  # noqa: E731
        (np.prod(np.arange(k - d + 1, k + 1)) if d else 1.0) * coef[k] * np.asarray(u)[..., None] ** (k - d)
        for k in range(d, 4))
    pts = cubic(np.arange(n, dtype=float))
    u = np.linspace(0.0, n - 1, 301)
    if ends == "tangent":
        curve = fourpoint_curve(pts, W, "tangent", 1e-2, cubic(0.0, 1), cubic(n - 1.0, 1))
        np.testing.assert_allclose(curve(u), cubic(u), atol=1e-9)
        np.testing.assert_allclose(curve(u, 1), cubic(u, 1), atol=1e-7)
    else:
        # doubled end points disturb only the two key intervals at each end
        curve = fourpoint_curve(pts, W, "double", 1e-2)
        inner = (u >= 2.0) & (u <= n - 3.0)
        np.testing.assert_allclose(curve(u[inner]), cubic(u[inner]), atol=1e-9)
        assert np.abs(curve(u[~inner]) - cubic(u[~inner])).max() > 1e-3


def test_cubic_tip_path_reproduced_through_end_velocities():
    """A pure translation along a cubic: unit dual quaternions that are a cubic in u."""
    rng = np.random.default_rng(8)
    coef = rng.normal(scale=10.0, size=(4, 3))
    n = 7
    tip = lambda u: sum(coef[k] * np.asarray(u, float)[..., None] ** k for k in range(4))  # noqa: E731
    vel = lambda u: sum(k * coef[k] * np.asarray(u, float)[..., None] ** (k - 1) for k in range(1, 4))  # noqa: E731
    q = np.tile(qfrom_axis_angle(np.array([0.0, 0.6, 0.8]), np.array(0.4)), (n, 1))
    keys = _keys(tip(np.arange(n)), q)
    for position in ("screw", "separate"):
        path = scheme(keys, {"position": position, "start_velocity": [0, 0, 0, *vel(0.0)],
                                        "end_velocity": [0, 0, 0, *vel(n - 1.0)]})
        u = np.linspace(0, n - 1, 157)
        np.testing.assert_allclose(path(u).tip_mm, tip(u), atol=1e-7)
        np.testing.assert_allclose(path(u, 1).tip_mm, vel(u), atol=1e-5)


def test_end_velocity_option_sets_the_end_dual_velocity():
    keys = random_keys(2)
    start = np.array([0.1, -0.2, 0.3, 5.0, -1.0, 2.0])
    end = np.array([-0.3, 0.0, 0.2, 1.0, 4.0, -3.0])
    path = scheme(keys, {"start_velocity": start, "end_velocity": end.tolist()})
    for u, want in ((0.0, start), (keys.n - 1.0, end)):
        omega, v0 = path.dual_velocity(u)
        np.testing.assert_allclose(omega, want[:3], atol=1e-9)
        np.testing.assert_allclose(path(u, 1).tip_mm, want[3:], atol=1e-8)
        np.testing.assert_allclose(v0 + np.cross(omega, keys.tip_mm[int(u)]), want[3:], atol=1e-8)


# ------------------------------------------------------------------------------- the error bound

@pytest.mark.parametrize("ends,position,name", [m + ("4point",) for m in MODES]
                         + [("tangent", "screw", "6point"), ("tangent", "separate", "6point")])
@pytest.mark.parametrize("tol", [1e-2, 1e-4])
def test_certified_bound_holds_against_a_much_finer_subdivision(ends, position, name, tol):
    keys = random_keys(3)
    options = {"scheme": name, "ends": ends, "position": position, "tol_mm": tol, "tol_deg": tol}
    path = scheme(keys, options)
    assert np.all(path.bound_mm <= tol) and np.all(path.bound_deg <= tol)
    u, tip, quat = reference_limit(keys, options, int(path.levels.max()) + 3)
    point = path(u)
    span = np.minimum(np.floor(u).astype(int), keys.n - 2)
    err_mm = np.linalg.norm(point.tip_mm - tip, axis=-1)
    err_deg = angle_deg(point.quat, quat)
    assert np.all(err_mm <= path.bound_mm[span] * (1 + 1e-6) + 1e-12)
    assert np.all(err_deg <= path.bound_deg[span] * (1 + 1e-6) + 1e-12)
    # and the bound is not vacuous: the measured error reaches a fair part of it somewhere (6-point: a small part,
    # its second-difference term is of order h^2, the error of its C2 evaluation higher)
    assert max(err_mm.max() / tol, err_deg.max() / tol) > (0.05 if name == "4point" else 1e-4)


def test_tolerance_drives_the_refinement_level():
    keys = random_keys(4)
    coarse = scheme(keys, {"tol_mm": 1e-1, "tol_deg": 1e-1})
    fine = scheme(keys, {"tol_mm": 1e-5, "tol_deg": 1e-5})
    assert np.all(fine.levels >= coarse.levels) and fine.levels.sum() > coarse.levels.sum()
    u = np.linspace(0, keys.n - 1, 211)
    a, b = coarse(u), fine(u)
    span = np.minimum(np.floor(u).astype(int), keys.n - 2)
    assert np.all(np.linalg.norm(a.tip_mm - b.tip_mm, axis=-1) <= coarse.bound_mm[span] + fine.bound_mm[span])


def test_bound_independent_of_where_the_part_sits():
    near = scheme(random_keys(6, offset=(0.0, 0.0, 0.0)), {})
    far = scheme(random_keys(6, offset=(2000.0, -1500.0, 800.0)), {})
    np.testing.assert_array_equal(near.levels, far.levels)


# --------------------------------------------------------------------------------- continuity

def _vertices(path):
    """u of every refined point (where Hermite pieces meet), including keys where levels differ."""
    return np.concatenate([i + np.arange(1, (1 << lv) + 1) / float(1 << lv) for i, lv in enumerate(path.levels)])[:-1]


@pytest.mark.parametrize("ends,position", MODES)
def test_c1_across_refined_points_and_keys(ends, position):
    keys = uneven_keys()
    path = scheme(keys, {"ends": ends, "position": position, "tol_mm": 1e-3, "tol_deg": 1e-3})
    assert len(set(path.levels.tolist())) > 1           # neighbouring intervals at different levels
    v = _vertices(path)
    eps = 1e-9
    left, right = path(v - eps, 1), path(v + eps, 1)
    scale = np.abs(path(np.linspace(0, 6, 301), 1).tip_mm).max()
    np.testing.assert_allclose(left.tip_mm, right.tip_mm, atol=1e-6 * scale)
    np.testing.assert_allclose(left.quat, right.quat, atol=1e-6)
    # one-sided finite differences of the pose agree with the analytic derivative on both sides
    h = 1e-5
    p0 = path(v)
    fwd = (path(v + h).tip_mm - p0.tip_mm) / h
    bwd = (p0.tip_mm - path(v - h).tip_mm) / h
    d1 = path(v, 1).tip_mm
    np.testing.assert_allclose(fwd, d1, atol=1e-3 * scale)
    np.testing.assert_allclose(bwd, d1, atol=1e-3 * scale)


@pytest.mark.parametrize("ends,position", MODES)
def test_derivatives_match_finite_differences(ends, position):
    keys = random_keys(9)
    path = scheme(keys, {"ends": ends, "position": position})
    u = np.linspace(0.013, keys.n - 1.017, 173)   # away from refined points (second derivatives jump there)
    v = _vertices(path)
    u = u[np.min(np.abs(u[:, None] - v[None, :]), axis=1) > 1e-4]
    h = 1e-6
    for order in (1, 2):
        hi, lo, d = path(u + h, order - 1), path(u - h, order - 1), path(u, order)
        scale = max(1.0, np.abs(d.tip_mm).max())
        np.testing.assert_allclose(d.tip_mm, (hi.tip_mm - lo.tip_mm) / (2 * h), atol=2e-6 * scale)
        np.testing.assert_allclose(d.quat, (hi.quat - lo.quat) / (2 * h), atol=2e-6 * max(1.0, np.abs(d.quat).max()))


def test_double_ends_stop_and_tangent_ends_do_not():
    keys = random_keys(10)
    double = scheme(keys, {"ends": "double"})
    tangent = scheme(keys, {"ends": "tangent"})
    for u in (0.0, keys.n - 1.0):
        np.testing.assert_array_equal(double(u, 1).tip_mm, 0.0)
        assert np.linalg.norm(tangent(u, 1).tip_mm) > 1.0


# ------------------------------------------------------------------------------- dual velocity

@pytest.mark.parametrize("position", ["screw", "separate"])
def test_dual_velocity_is_the_motion_of_body_points(position):
    keys = random_keys(11)
    path = scheme(keys, {"position": position})
    u = np.linspace(0.05, keys.n - 1.05, 41)
    body = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 50.0], [10.0, -20.0, 5.0]])
    omega, v0 = path.dual_velocity(u)

    def moved(uu):
        pt = path(uu)
        return dq_transform_points(dq_from_pose(pt.quat, pt.tip_mm)[:, None, :], body[None])

    h = 1e-6
    fd = (moved(u + h) - moved(u - h)) / (2 * h)
    got = point_velocity(omega[:, None, :], v0[:, None, :], moved(u))
    np.testing.assert_allclose(got, fd, atol=1e-5 * max(1.0, np.abs(fd).max()))
    np.testing.assert_allclose(got[:, 0], path(u, 1).tip_mm, atol=1e-9)
    # the world-frame homogeneous curve gives the same dual velocity
    w2, v2 = dual_velocity(path.homogeneous(u), path.homogeneous(u, 1))
    np.testing.assert_allclose(w2, omega, atol=1e-12)
    np.testing.assert_allclose(v2, v0, atol=1e-8)


# ------------------------------------------------------------------------------------- trap 6

def test_screw_coupling_leaves_the_line_separate_does_not():
    """Collinear programmed tips with a turning tool: screw motion bows off the line (trap 6)."""
    n = 6
    tip = np.stack([np.linspace(0, 50, n), np.zeros(n), np.full(n, 20.0)], axis=-1)
    quat = qfrom_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians([0.0, 0.0, 30.0, 30.0, 0.0, 0.0]))
    keys = _keys(tip, quat)
    screw_max, screw_rms = tip_deviation_from_polyline(scheme(keys, {"position": "screw"}), keys)
    sep_max, sep_rms = tip_deviation_from_polyline(scheme(keys, {"position": "separate"}), keys)
    assert sep_max < 1e-9 and sep_rms <= sep_max
    assert screw_max > 0.1 and 0 < screw_rms < screw_max


def test_constant_orientation_on_a_line_is_the_line_in_both_modes():
    n = 5
    tip = np.stack([np.linspace(0, 40, n), np.linspace(0, 10, n), np.zeros(n)], axis=-1)
    quat = np.tile(qfrom_axis_angle(np.array([1.0, 0.0, 0.0]), np.array(0.3)), (n, 1))
    keys = _keys(tip, quat)
    for position in ("screw", "separate"):
        assert tip_deviation_from_polyline(scheme(keys, {"position": position}), keys)[0] < 1e-9


def test_tip_deviation_known_value():
    """A path whose tip is a semicircle of radius 5 above a 10 mm chord deviates by 5 mm at most."""
    class Arc:
        knots = np.array([0.0, 1.0])

        def __call__(self, u, order=0):
            ang = np.pi * (1 - np.asarray(u))
            return type("P", (), {"tip_mm": np.stack([5 + 5 * np.cos(ang), 5 * np.sin(ang), 0 * ang], -1)})

    keys = _keys([[0, 0, 0], [10, 0, 0]], [[0, 0, 0, 1.0]] * 2)
    dmax, drms = tip_deviation_from_polyline(Arc(), keys, n=1001)
    assert dmax == pytest.approx(5.0, abs=1e-6)
    assert drms == pytest.approx(5.0 / np.sqrt(2.0), rel=1e-3)


# ---------------------------------------------------------------------------------- interface

def test_batch_equals_loop_and_shapes():
    keys = random_keys(12)
    path = scheme(keys, {})
    u = np.array([[0.1, 2.5], [3.75, 6.9]])
    batch = path(u, 1)
    assert batch.tip_mm.shape == (2, 2, 3) and batch.quat.shape == (2, 2, 4)
    for idx in np.ndindex(u.shape):
        one = path(u[idx], 1)
        np.testing.assert_allclose(one.tip_mm, batch.tip_mm[idx], atol=1e-12)
    assert path(0.5).tip_mm.shape == (3,)


@pytest.mark.parametrize("options,message", [
    ({"w": 0.125}, "0 < w < 1/8"), ({"w": 0.0}, "0 < w < 1/8"), ({"w": -0.01}, "0 < w < 1/8"),
    ({"w": "x"}, "w"), ({"ends": "open"}, "ends"), ({"position": "both"}, "position"),
    ({"tol_mm": 0}, "tol_mm"), ({"tol_deg": float("nan")}, "tol_deg"), ({"max_level": 99}, "max_level"),
    ({"ends": "double", "start_velocity": [0] * 6}, "ends: tangent"), ({"start_velocity": [1, 2]}, "6 numbers"),
    ({"weight": 1}, "allowed: w, ends"), ({"ik": "nearest"}, "ik must be one of exact, projected"),
])
def test_bad_options_are_refused(options, message):
    with pytest.raises(MotionError, match=message.replace("(", r"\(")):
        scheme(random_keys(0), options)


def test_bad_evaluation_is_refused():
    path = scheme(random_keys(0, n=4), {})
    with pytest.raises(MotionError, match="outside"):
        path(3.5)
    with pytest.raises(MotionError, match="order"):
        path(1.0, 3)
    with pytest.raises(MotionError, match="at least 2"):
        scheme(_keys([[0, 0, 0]], [[0, 0, 0, 1.0]]), {})


def test_unreachable_tolerance_names_the_interval():
    with pytest.raises(MotionError, match="key interval .* max_level=2"):
        scheme(random_keys(0), {"tol_mm": 1e-9, "max_level": 2})


def test_two_keys_and_opposite_quaternion_signs():
    q = qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0]))
    keys = _keys([[0, 0, 0], [10, 0, 0]], q * np.array([[1.0], [-1.0]]))   # second key given with w < 0
    for ends in ("tangent", "double"):
        path = scheme(keys, {"ends": ends})
        mid = path(0.5)
        assert angle_deg(mid.quat, qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(0.5))) < 1e-3
        assert np.dot(path(1.0).quat, mid.quat) > 0


def test_refined_poses_are_the_path_at_their_parameters():
    keys = random_keys(13)
    path = scheme(keys, {"ends": "double"})
    u, dq = path.refined_poses()
    assert u.shape[0] == dq.shape[0] == path.n_points - (keys.n - 2)
    assert np.all(np.diff(u) > 0) and u[0] == 0.0 and u[-1] == keys.n - 1
    quat, tip = dq_to_pose(dq)
    point = path(u)
    np.testing.assert_allclose(point.tip_mm, tip, atol=1e-9)
    assert angle_deg(point.quat, quat).max() < 1e-9


def test_fourpoint_curve_certifies_its_tolerance():
    rng = np.random.default_rng(14)
    pts = np.cumsum(rng.normal(size=(6, 3)), axis=0)
    curve = fourpoint_curve(pts, 0.1, "tangent", 1e-4)
    assert np.all(curve.bounds[:, 0] <= 1e-4)
    ref = extended_polygon(pts, 0.1, "tangent")[1:-1]
    rounds = int(curve.levels.max()) + 3
    for _ in range(rounds):
        ref = refine(ref, 0.1)
    first = 2 << rounds
    ref = ref[first:first + 5 * (1 << rounds) + 1]
    u = np.arange(ref.shape[0]) / float(1 << rounds)
    err = np.linalg.norm(curve(u) - ref, axis=-1)
    span = np.minimum(np.floor(u).astype(int), 4)
    assert np.all(err <= curve.bounds[span, 0] + 1e-12)


NCFILES = Path(__file__).resolve().parents[2] / "shared" / "ncfiles"


def impeller_runs():
    """(machine, blocks, runs) of the real 5-axis impeller program on xyzac-trt (corner 30 deg); skips the test
    where ../shared/ncfiles is absent."""
    source = NCFILES / "linuxcnc_impeller-7bl-xyzac.ngc"
    if not source.exists():
        pytest.skip(f"{source} not present (../shared/ncfiles is beside the project only on the build host)")
    from cncmotion.gcode import parse_file
    from cncmotion.blocks.segment import motion_blocks, split_runs
    from cncmotion.machine import load_machine

    machine = load_machine("xyzac-trt")
    blocks = motion_blocks(parse_file(source), machine)
    return machine, blocks, split_runs(blocks, 30.0, "subdivision")


def test_real_impeller_program_runs():
    """The longest smoothed run of a real 5-axis impeller program (TCP on the xyzac-trt table)."""
    from cncmotion.blocks.segment import run_keys

    machine, blocks, runs = impeller_runs()
    longest = int(np.argmax(np.where(np.asarray(runs.interpolator) == "subdivision", runs.stop - runs.first, -1)))
    keys = run_keys(blocks, machine, int(runs.first[longest]), int(runs.stop[longest]))
    assert keys.n > 100
    for position in ("screw", "separate"):
        path = build_subdivision(keys, {"position": position})
        assert np.all(path.bound_mm <= 1e-3) and np.all(path.bound_deg <= 1e-3)
        np.testing.assert_array_equal(path(path.knots).tip_mm, keys.tip_mm)
        inner = path.knots[1:-1]
        left, right = path(inner - 1e-9, 1), path(inner + 1e-9, 1)
        np.testing.assert_allclose(left.tip_mm, right.tip_mm, atol=1e-5 * np.abs(left.tip_mm).max())
        dmax, drms = tip_deviation_from_polyline(path, keys, n=8)
        assert 0.0 < drms < dmax < 0.5     # 4-point smoothing through unevenly spaced CAM points: ~0.08 mm


def test_batches_keep_their_shape_and_equal_the_flat_evaluation():
    keys = random_keys(15)
    path = scheme(keys, {})
    u = np.linspace(0.0, keys.n - 1.0, 1001).reshape(7, 143)
    whole = path(u, 1)
    flat = path(u.reshape(-1), 1)
    assert whole.tip_mm.shape == (7, 143, 3)
    np.testing.assert_array_equal(whole.tip_mm.reshape(-1, 3), flat.tip_mm)
    np.testing.assert_array_equal(whole.quat.reshape(-1, 4), flat.quat)
    omega, v0 = path.dual_velocity(u)
    assert omega.shape == v0.shape == (7, 143, 3)
    np.testing.assert_array_equal(v0.reshape(-1, 3), path.dual_velocity(u.reshape(-1))[1])
    np.testing.assert_array_equal(path.homogeneous(u).shape, (7, 143, 8))
    np.testing.assert_array_equal(path(u).tip_mm[0, 0], keys.tip_mm[0])


def uneven_keys():
    """Seven keys with blocks of 1 to 9 mm, turning unevenly: neighbouring key intervals refine to different levels."""
    tip = np.cumsum(np.array([[0, 0, 0], [1, 0, 0], [9, 1, 0], [0.5, 0.2, 0.1], [6, -2, 1], [1, 1, 1], [2, 0, 0]],
                             float), axis=0)
    quat = qfrom_axis_angle(qnormalize(np.array([[0.2, 0.1, 1.0]] * 7)), np.array([0, .05, .6, .62, .1, .2, .3]))
    return _keys(tip, quat)


@pytest.mark.parametrize("name", ["4point", "6point"])
@pytest.mark.parametrize("position", ["screw", "separate"])
def test_second_derivative_continuous_at_refined_points_and_keys(position, name):
    """C2 evaluation: the jerk-limited time law sees no curvature jumps (levels differ between keys)."""
    path = scheme(uneven_keys(), {"position": position, "scheme": name})
    assert len(set(path.levels.tolist())) > 1
    v = _vertices(path)
    left, right = path(v - 1e-10, 2), path(v + 1e-10, 2)
    scale = np.abs(path(np.linspace(0, 6, 601), 2).tip_mm).max()
    np.testing.assert_allclose(left.tip_mm, right.tip_mm, atol=1e-5 * scale)
    np.testing.assert_allclose(left.quat, right.quat, atol=1e-5 * max(1.0, np.abs(left.quat).max()))


# ------------------------------------------------------------------------ uneven blocks (grading)

def _long_then_short_keys():
    """A 2.57 mm block followed by 0.21 mm blocks, turning slowly (the impeller's lines 52-53)."""
    step = np.array([1.0, 0.5, -0.45])
    lengths = [1.0, 1.0, 2.57, 0.21, 0.19, 0.17, 0.16, 0.15]
    tip = np.vstack(([0.0, 0.0, 0.0], np.cumsum([l * step / np.linalg.norm(step) for l in lengths], axis=0)))
    tip[:, 1] += 0.02 * np.arange(tip.shape[0]) ** 2          # a gentle curve, not a line
    quat = qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(np.linspace(0.0, 8.0, tip.shape[0])))
    return _keys(tip, quat)


def _along_chord_speed(path, keys, n=400):
    """Per key interval, the least tip velocity along the programmed chord, per chord length and unit w."""
    knots = path.knots
    w = (np.arange(n) + 0.5) / n
    u = knots[:-1, None] + w[None] * np.diff(knots)[:, None]
    d = path(u.ravel(), 1).tip_mm.reshape(u.shape + (3,)) * np.diff(knots)[:, None, None]
    chord = np.diff(np.asarray(keys.tip_mm), axis=0)
    return np.min(np.einsum("inc,ic->in", d, chord), axis=1) / np.sum(chord * chord, axis=1)


def test_uniform_scheme_runs_back_after_a_long_block_and_grading_does_not():
    keys = _long_then_short_keys()
    plain = scheme(keys)
    assert _along_chord_speed(plain, keys).min() < 0.0          # the tip overshoots and runs back
    for position in ("screw", "separate"):
        path = build_subdivision(keys, {"position": position})
        assert path.knots[0] == 0.0 and path.knots.shape == (keys.n,) and np.all(np.diff(path.knots) >= 1)
        np.testing.assert_allclose(path(path.knots).tip_mm, keys.tip_mm, atol=1e-12)
        assert angle_deg(path(path.knots).quat, keys.quat).max() < 1e-9
        assert _along_chord_speed(path, keys).min() > 0.3
        assert tip_deviation_from_polyline(path, keys)[0] < 0.5 * tip_deviation_from_polyline(plain, keys)[0]
        parts = np.diff(path.knots)
        length = np.linalg.norm(np.diff(keys.tip_mm, axis=0), axis=1) / parts
        assert np.all(np.maximum(length[1:] / length[:-1], length[:-1] / length[1:]) <= 2.0 + 1e-9)


def test_grade_option_is_checked():
    for bad in (0.5, -1, "x", True, float("nan")):
        with pytest.raises(MotionError, match="grade"):
            build_subdivision(random_keys(0), {"grade": bad})
    keys = _long_then_short_keys()
    assert build_subdivision(keys, {"grade": 1.2}).knots[-1] > build_subdivision(keys, {"grade": 3}).knots[-1]


def test_impeller_line_52_plans_without_a_joint_step(tmp_path):
    """Regression: on the impeller's first 60 lines the uniform scheme looped back at the end of line 53
    (after the 2.57 mm line 52), the tip stalled while A and C turned, and the time law stopped with a
    z step at line 52 however slowly it ran.  Graded, it plans within the limits."""
    source = NCFILES / "linuxcnc_impeller-7bl-xyzac.ngc"
    if not source.exists():
        pytest.skip(f"{source} not present (../shared/ncfiles is beside the project only on the build host)")
    from cncmotion.gcode import parse_text
    from cncmotion.machine import load_machine
    from cncmotion.pipeline import plan_motion
    from cncmotion.timelaw.plan import TOLERANCE, check_stream

    text = "".join(source.read_text().splitlines(keepends=True)[:60]) + "M2\n"
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(text, "impeller60.ngc"), machine, "subdivision")
    ratio = check_stream(traj.joints, traj.period_s, machine.vmax, machine.amax, machine.jmax)
    assert ratio.max() <= 1.0 + TOLERANCE
    assert 52 in set(traj.line.tolist()) and 53 in set(traj.line.tolist())
    assert traj.duration_s < 60.0          # the ungraded first plan took ~2000 s for 80 lines
    from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs
    blocks = motion_blocks(parse_text(text, "impeller60.ngc"), machine)
    runs = split_runs(blocks, 30.0, "subdivision")
    b53 = int(np.flatnonzero(blocks.line == 53)[0])
    r = int(np.flatnonzero((runs.first <= b53) & (runs.stop > b53))[0])
    keys = run_keys(blocks, machine, int(runs.first[r]), int(runs.stop[r]))
    assert _along_chord_speed(scheme(keys), keys).min() < 0.0      # what went wrong
    assert _along_chord_speed(build_subdivision(keys), keys).min() > 0.3


def _machine_run_keys():
    """Key poses of a small tool-tip (M428, G93) program on the xyzac-trt table, one smoothed run."""
    from cncmotion.gcode import parse_text
    from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs
    from cncmotion.machine import load_machine

    t = np.linspace(0.0, 1.0, 10)
    lines = ["M428", "G93", "G0 X10 Y-20 Z30 A-60 C-30"]
    lines += [f"G1 X{10 - 12 * s:.4f} Y{-20 - 6 * s - 3 * s * s:.4f} Z{30 - 8 * s:.4f} A{-60 + 9 * s * s:.4f} "
              f"C{-30 - 25 * s:.4f} F300" for s in t[1:]]
    text = "\n".join(lines + ["M2", ""])
    machine = load_machine("xyzac-trt")
    blocks = motion_blocks(parse_text(text, "tcp.ngc"), machine)
    runs = split_runs(blocks, 30.0, "subdivision")
    r = int(np.argmax(runs.stop - runs.first))
    return machine, blocks, run_keys(blocks, machine, int(runs.first[r]), int(runs.stop[r])), int(runs.first[r])


def test_native_time_law_hooks_agree_with_differences_through_the_inverse_kinematics():
    from cncmotion.timelaw.measure import PathMeasure

    machine, blocks, keys, first = _machine_run_keys()
    assert keys.tcp and keys.n >= 8
    path = build_subdivision(keys, {})
    measure = blocks.measure[first:first + keys.n - 1]
    fast = PathMeasure(path, measure, machine.kinematics, keys.joints[0], keys.tcp)
    assert fast.native
    slow = PathMeasure(path, measure, machine.kinematics, keys.joints[0], keys.tcp)
    slow.native, slow.floor = False, np.zeros(slow.n_pieces)
    rng = np.random.default_rng(7)
    piece = np.sort(rng.integers(0, fast.n_pieces, 200))
    u = np.sort(fast.knots[piece] + rng.uniform(0.02, 0.98, 200) * np.diff(fast.knots)[piece])
    piece = np.clip(np.searchsorted(fast.knots, u, side="right") - 1, 0, fast.n_pieces - 1)
    a = fast.jets(piece, u)
    # central differences of the joints with a step where rounding in the IK does not dominate d2
    h = 1e-3
    f = [path.joints(u + c * h, machine.kinematics, keys.joints[0]) for c in (-1.0, 0.0, 1.0)]
    np.testing.assert_allclose(a[0], f[1], atol=1e-12)
    for k, fd, rel in ((1, (f[2] - f[0]) / (2 * h), 1e-6), (2, (f[2] - 2 * f[1] + f[0]) / (h * h), 1e-3)):
        scale = np.abs(fd).max(axis=0) + 1e-9
        assert np.all(np.abs(a[k] - fd).max(axis=0) <= rel * scale), k
    np.testing.assert_allclose(fast.speed(piece, u), slow.speed(piece, u), rtol=1e-12)
    np.testing.assert_allclose(fast.piece_lengths(), slow.piece_lengths(), rtol=1e-9)
    # without the machine's kinematics the path takes the time law's generic route (base.Path contract)
    plain = build_subdivision(KeyPoses(keys.tip_mm, keys.quat, keys.joints, keys.tcp), {})
    assert path.native_rates and not plain.native_rates
    assert not PathMeasure(plain, measure, machine.kinematics, keys.joints[0], keys.tcp).native


def test_auto_position_is_separate_for_tool_tip_keys_and_screw_otherwise():
    n = 6
    tip = np.stack([np.linspace(0, 50, n), np.zeros(n), np.full(n, 20.0)], axis=-1)
    quat = qfrom_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians([0.0, 0.0, 30.0, 30.0, 0.0, 0.0]))
    tcp = KeyPoses(tip, quat, np.zeros((n, 5)), True)
    joint = KeyPoses(tip, quat, np.zeros((n, 5)), False)
    assert build_subdivision(tcp, {}).options["position"] == "separate"
    assert build_subdivision(joint, {}).options["position"] == "screw"
    assert tip_deviation_from_polyline(build_subdivision(tcp, {}), tcp)[0] < 1e-9
    assert tip_deviation_from_polyline(build_subdivision(joint, {}), joint)[0] > 0.1
    assert build_subdivision(tcp, {"position": "screw"}).options["position"] == "screw"


def test_projected_ik_plans_table_3_1_from_the_pole():
    """Table 3.1 starts at the pole of the thesis head (A = 0), where the exact-axis inverse kinematics is
    singular; with the dissertation's projection (ik: projected, Eqs. 3.12-3.13) the subdivision motion is
    planned within every limit from that first key, passes at its speed, and ends on the last key."""
    from pathlib import Path as FilePath

    from cncmotion.gcode import parse_file
    from cncmotion.machine import load_machine
    from cncmotion.pipeline import plan_motion
    from cncmotion.timelaw.plan import TOLERANCE, ratio_components

    machine = load_machine("thesis-ac-head")
    program = parse_file(FilePath(__file__).resolve().parents[1] / "programs" / "thesis-table-3-1.ngc")
    traj = plan_motion(program, machine, "subdivision", {"ik": "projected"}, corner_deg=90.0)
    v, a, j = ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + TOLERANCE
    last = np.radians([83.3593, -86.7452])                       # CC10: A, C
    np.testing.assert_allclose(traj.joints[-1, [3, 4]], last, atol=1e-9)
    assert 13.0 < traj.duration_s < 15.0                          # the biarc takes 13.3 s, linear 13.9 s


def test_projected_ik_needs_the_thesis_head():
    from cncmotion.machine import load_machine

    machine = load_machine("xyzac-trt")
    path = scheme(random_keys(0, n=4), {"ik": "projected"})
    with pytest.raises(MotionError, match="thesis_head"):
        path.joints(np.linspace(0, 3, 5), machine.kinematics, np.zeros(5))
