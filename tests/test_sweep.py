"""Swept surface of a cylinder under the subdivided dual-quaternion motion (dissertation ch. 4, Eqs. 2.14-2.43)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import cli
from cncmotion.errors import CncMotionError, MotionError, SourceError
from cncmotion.geometry import dualvel, fourpoint
from cncmotion.geometry.dualquat import dq_from_pose, dq_normalize, dq_to_pose, dq_transform_points
from cncmotion.geometry.quat import qfrom_axis_angle, qmul, qconj, qnormalize, qrotate, wedge3
from cncmotion.sweep.check import envelope_check
from cncmotion.sweep.cylinder import (Cylinder, PoseFrames, characteristic_at_heights, cylinder_keys,
                                      sweep_cylinder)
from cncmotion.sweep.mesh import build_mesh, obj_text, ply_bytes, points_csv, stl_bytes
from cncmotion.sweep.motion import lower_midpoints, subdivide_motion
from cncmotion.sweep.planes import line_velocity, plane_matrix, point_transform, transform_planes, wedge_point
from cncmotion.sweep.polyroots import unit_interval_roots
from cncmotion.sweep.poses import TABLE_4_1, ac_quaternion, poses_from_table, read_pose_csv

ROOT = Path(__file__).resolve().parents[1]
NCFILES = Path(__file__).resolve().parents[2] / "shared" / "ncfiles"
TABLE_CYL = Cylinder(radius=0.25, height=1.0, ref=0.5)


def random_dq(rng, n, unit=False):
    q = qnormalize(rng.normal(size=(n, 4)))
    t = rng.normal(size=(n, 3)) * 3
    d = dq_from_pose(q, t)
    if unit:
        return d
    # a real multiple and a dual part off the Study quadric: the same displacement (Eq. 2.10)
    d = d * rng.uniform(0.5, 2.0, size=(n, 1))
    d[:, 4:] += rng.normal(size=(n, 1)) * d[:, :4]
    return d


@pytest.fixture(scope="module")
def table_surface():
    tip, quat = poses_from_table(TABLE_4_1)
    motion = subdivide_motion(cylinder_keys(tip, quat, TABLE_CYL), rounds=4, w=1 / 16)
    return sweep_cylinder(motion, TABLE_CYL)


# ---------------------------------------------------------------- planes and points (Eqs. 2.14, 2.15)
def test_plane_matrix_moves_planes_like_the_points_on_them():
    rng = np.random.default_rng(1)
    d = random_dq(rng, 50)
    normal = qnormalize(rng.normal(size=(50, 4)))[:, :3]
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    plane = np.concatenate((normal, rng.normal(size=(50, 1))), axis=1)
    # a point on each plane
    x = rng.normal(size=(50, 3))
    x -= (np.sum(normal * x, axis=1) + plane[:, 3])[:, None] * normal
    moved_plane = transform_planes(plane_matrix(d), plane)
    moved_point = dq_transform_points(d, x)
    assert np.max(np.abs(np.sum(moved_plane[:, :3] * moved_point, axis=1) + moved_plane[:, 3])
                  / np.linalg.norm(moved_plane[:, :3], axis=1)) < 1e-12
    # Eq. 2.14 with homogeneous points agrees with dq_transform_points
    ph = point_transform(d, np.concatenate((x, np.ones((50, 1))), axis=1))
    assert np.allclose(ph[:, :3] / ph[:, 3:], moved_point, atol=1e-12)
    # unit Q: (R m, m4 - t . R m) exactly, no scale factor
    du = dq_normalize(d)
    r, t = dq_to_pose(du)
    rm = qrotate(r, normal)
    expect = np.concatenate((rm, (plane[:, 3] - np.sum(t * rm, axis=1))[:, None]), axis=1)
    assert np.allclose(transform_planes(plane_matrix(du), plane), expect, atol=1e-12)


def test_plane_matrix_is_eq_2_15_and_its_polar_form():
    rng = np.random.default_rng(2)
    a, b = random_dq(rng, 20), random_dq(rng, 20)
    plane = rng.normal(size=(20, 4))
    pure = np.concatenate((plane[:, :3], np.zeros((20, 1))), axis=1)

    def eq_2_15(q, mm, mpure):
        qr, q0 = q[:, :4], q[:, 4:]
        return qmul(qmul(qr, mm), qconj(qr)) + qmul(qmul(q0, mpure), qconj(qr)) - qmul(qmul(qr, mpure), qconj(q0))

    assert np.allclose(transform_planes(plane_matrix(a), plane), eq_2_15(a, plane, pure), atol=1e-10)
    # polar form: H(a + tau b) = H(a) + 2 tau K(a, b) + tau^2 H(b)
    tau = 0.37
    lhs = plane_matrix(a + tau * b)
    rhs = plane_matrix(a) + 2 * tau * plane_matrix(a, b) + tau ** 2 * plane_matrix(b)
    assert np.allclose(lhs, rhs, atol=1e-10)


def test_wedge_point_is_wedge3_and_lies_on_the_three_planes():
    rng = np.random.default_rng(3)
    a, b, c = rng.normal(size=(3, 30, 4))
    p = wedge_point(a, b, c)
    assert np.allclose(p, wedge3(a, b, c), atol=1e-12)
    for plane in (a, b, c):
        assert np.max(np.abs(np.sum(plane * p, axis=1))) < 1e-12


def test_line_velocity_matches_appendix_a_and_finite_differences():
    rng = np.random.default_rng(4)
    q, d = random_dq(rng, 10), rng.normal(size=(10, 8))
    omega, t, dt = line_velocity(q, d)
    om_a, v0 = dualvel.dual_velocity(q, d)
    assert np.allclose(omega, om_a, atol=1e-12)
    assert np.allclose(dt, v0 + np.cross(om_a, t), atol=1e-12)
    x_body = rng.normal(size=(10, 3))
    h = 1e-6
    fd = (dq_transform_points(q + h * d, x_body) - dq_transform_points(q - h * d, x_body)) / (2 * h)
    x_now = dq_transform_points(q, x_body)
    assert np.allclose(dt + np.cross(omega, x_now - t), fd, atol=1e-7)


# ---------------------------------------------------------------- the discrete motion (Eqs. 4.2-4.7)
def test_table_4_1_gives_145_positions_135_in_between():
    tip, quat = poses_from_table(TABLE_4_1)
    motion = subdivide_motion(cylinder_keys(tip, quat, TABLE_CYL), rounds=4)
    assert motion.n_positions == 145 and motion.n_keys == 10 and motion.n_inbetween == 135
    # interpolation: the key poses are positions 0, 16, 32, ...
    r, t = dq_to_pose(motion.q[::16])
    pivot = dq_transform_points(motion.q[::16], np.array([0.0, 0.0, 0.5]))
    assert np.allclose(pivot, TABLE_4_1[:, :3], atol=1e-12)
    axis = qrotate(r, np.array([0.0, 0.0, 1.0]))
    a, c = np.radians(TABLE_4_1[:, 3]), np.radians(TABLE_4_1[:, 4])
    expect = np.stack((np.sin(a) * np.sin(c), -np.sin(a) * np.cos(c), np.cos(a)), axis=1)  # Rz(C) Rx(A) e_z
    assert np.allclose(axis, expect, atol=1e-12)


def test_each_new_position_lies_on_the_line_through_the_midpoints():
    rng = np.random.default_rng(5)
    keys = random_dq(rng, 7, unit=True)
    keys[:, :4] = qnormalize(keys[:, :4] * 0.2 + np.array([0, 0, 0, 1.0]))  # moderate rotations
    from cncmotion.geometry.dualquat import dq_make_signs_consistent

    p = dq_make_signs_consistent(keys)
    s = lower_midpoints(p)
    t = 0.5 * (p[:-1] + p[1:])
    new = fourpoint.refine(p, 1 / 16)[1::2]
    # Eq. 4.4: Q_{i+1/2} = T_i + 2 w (T_i - S_i), on the line S_i T_i (Fig. 4.2)
    assert np.allclose(new, t + 2 / 16 * (t - s), atol=1e-14)
    motion = subdivide_motion(keys, rounds=1, line="midpoint")
    assert np.allclose(motion.d[1::2], new - s, atol=1e-14)


def test_midpoint_line_direction_is_the_second_derivative():
    """For a cubic curve (reproduced by w = 1/16), Q_{i+1/2} - S_i = -(9/8) p''(i + 1/2) exactly."""
    rng = np.random.default_rng(7)
    coef = rng.normal(size=(4, 8))
    u = np.arange(8.0)

    def p(x, der=0):
        c = np.polynomial.polynomial.polyder(coef, der) if der else coef
        return np.polynomial.polynomial.polyval(x, c).T

    pts = p(u)
    motion = subdivide_motion(pts, rounds=1, line="midpoint")
    mid = u[:-1] + 0.5
    interior = slice(1, -1)  # gaps whose four neighbours are genuine (not the doubled ends)
    assert np.allclose(motion.q[1::2][interior], p(mid)[interior], atol=1e-10)
    assert np.allclose(motion.d[1::2][interior], -9 / 8 * p(mid, 2)[interior], atol=1e-10)
    tangent = subdivide_motion(pts, rounds=1).d
    # Eq. 4.5 gives p' where its five points are on the cubic (refined points 1 and 13 use the doubled ends)
    assert np.allclose(tangent[4:-4], p(np.arange(15) / 2, 1)[4:-4], atol=1e-9)


def test_bad_inputs_are_refused():
    keys = dq_from_pose(np.array([[0, 0, 0, 1.0]] * 3), np.zeros((3, 3)))
    with pytest.raises(MotionError, match="w must satisfy"):
        subdivide_motion(keys, 2, w=0.125)
    with pytest.raises(MotionError, match="screw line"):
        subdivide_motion(keys, 2, line="bogus")
    with pytest.raises(MotionError, match="at least 2"):
        subdivide_motion(keys[:1], 2)
    with pytest.raises(MotionError, match="radius"):
        Cylinder(0.0, 1.0)


# ---------------------------------------------------------------- known answers for simple motions
def test_screw_about_a_diameter_of_the_bottom_face():
    """Screw motion about the x axis (a diameter of the bottom face), pitch h per rad.

    In the cutter frame V(p) = (h, -z, y), so N . V = h cos(phi) - z sin(phi): at height z the characteristic
    points are at phi = atan2(h, z) and phi + pi; the face rulings are the diameters along x (V_z = y = 0);
    an edge point at height z_e grazes where (N0 . V)(N1 . V) = +-r sin(phi) (h cos(phi) - z_e sin(phi)) <= 0.
    The positions are built on the exact screw motion with its exact derivative (no subdivision).
    """
    from cncmotion.sweep.motion import DiscreteMotion

    cyl = Cylinder(radius=2.0, height=5.0, ref=0.0)
    h = 1.5
    theta = np.radians([0.0, 20.0, 45.0, 90.0])
    ex = np.array([1.0, 0.0, 0.0])
    q = dq_from_pose(qfrom_axis_angle(ex, theta), h * theta[:, None] * ex)
    dq = dualvel.dq_derivative_from_dual_velocity(q, np.broadcast_to(ex, (4, 3)), np.broadcast_to(h * ex, (4, 3)))
    motion = DiscreteMotion(q=q, d=dq, u=np.arange(4.0), rounds=0, w=1 / 16, line="tangent")
    surf = sweep_cylinder(motion, cyl, n_z=9, n_edge=72)
    frames = PoseFrames.of(motion.q)
    f = surf.features["cylinder"]
    assert f.valid.all()
    loc = frames.to_local(f.points)
    assert np.allclose(np.hypot(loc[..., 0], loc[..., 1]), 2.0, atol=1e-9)
    phi = np.arctan2(loc[..., 1], loc[..., 0])
    expect = np.arctan2(h, loc[..., 2])
    assert np.allclose(np.abs(np.sin(phi - expect)), 0.0, atol=1e-9)
    z = loc.reshape(4, 2, -1, 3)[..., 2]
    assert np.allclose(z[..., 0], 0.0, atol=1e-12) and np.allclose(z[..., -1], 5.0, atol=1e-12)
    assert np.all(np.diff(z, axis=-1) > 0)  # each branch a graph over the height
    for name, z in (("top", 5.0), ("bottom", 0.0)):
        f = surf.features[name]
        assert f.valid.all()
        loc = frames.to_local(f.points)
        assert np.allclose(loc[..., 1], 0.0, atol=1e-9) and np.allclose(loc[..., 2], z, atol=1e-9)
        assert np.allclose(np.abs(loc[:, [0, -1], 0]), 2.0, atol=1e-9)
    ang = np.linspace(0.0, 2 * np.pi, 100000, endpoint=False)
    for name, z_e, sign in (("top_edge", 5.0, 1.0), ("bottom_edge", 0.0, -1.0)):
        def product(a):
            return sign * 2.0 * np.sin(a) * (h * np.cos(a) - z_e * np.sin(a))

        f = surf.features[name]
        loc = frames.to_local(np.where(f.valid[..., None], f.points, 0.0))
        a = np.arctan2(loc[..., 1], loc[..., 0])
        assert np.allclose(loc[..., 2][f.valid], z_e, atol=1e-9)
        assert np.max(product(a)[f.valid]) < 1e-9  # every sample grazes
        # the arcs cover the whole grazing set: their total length is its measure
        per = f.points.shape[1] // 2
        ends = a.reshape(4, 2, per)[..., [0, -1]]
        length = np.where(f.valid.reshape(4, 2, per)[..., 0], np.mod(ends[..., 1] - ends[..., 0], 2 * np.pi), 0.0)
        assert np.allclose(length.sum(axis=1), 2 * np.pi * np.mean(product(ang) <= 0), atol=1e-3)


def test_rotation_about_a_parallel_axis_gives_rulings_at_d_plus_minus_r():
    cyl = Cylinder(radius=1.0, height=2.0, ref=1.0)
    pivot = np.array([4.0, 0.0, 0.0])  # rotation axis: parallel to the cylinder axis, at distance 4
    ang = np.radians(np.arange(6) * 15.0)
    rot = qfrom_axis_angle(np.array([0, 0, 1.0]), ang)
    tip = pivot - qrotate(rot, pivot)
    motion = subdivide_motion(cylinder_keys(tip, rot, cyl), rounds=3)
    surf = sweep_cylinder(motion, cyl, n_z=5)
    f = surf.features["cylinder"]
    assert f.valid.all()
    dist = np.linalg.norm(f.points[..., :2] - pivot[:2], axis=-1)
    assert np.allclose(np.sort(dist, axis=1)[:, [0, -1]], [3.0, 5.0], atol=1e-9)
    # the faces move in their own planes: no ruling line, and every edge point grazes (N0 . V = 0)
    assert not surf.features["top"].valid.any() and not surf.features["bottom"].valid.any()
    edge = surf.features["top_edge"]
    per = edge.points.shape[1] // 2
    loc = PoseFrames.of(motion.q).to_local(np.where(edge.valid[..., None], edge.points, 0.0))
    a = np.arctan2(loc[..., 1], loc[..., 0]).reshape(-1, 2, per)[..., [0, -1]]
    length = np.where(edge.valid.reshape(-1, 2, per)[..., 0], np.mod(a[..., 1] - a[..., 0] - 1e-12, 2 * np.pi), 0.0)
    assert np.allclose(length.sum(axis=1), 2 * np.pi, atol=1e-9)  # the arcs make up the whole edge


# ---------------------------------------------------------------- the independent envelope check (Eq. 4.1)
def test_characteristic_points_satisfy_the_envelope_condition(table_surface):
    motion = table_surface.motion
    frames = PoseFrames.of(motion.q)
    tangent = fourpoint.limit_tangent(motion.q, motion.rounds, motion.w)
    omega, v0 = dualvel.dual_velocity(motion.q, tangent)
    f = table_surface.features["cylinder"]
    loc = frames.to_local(f.points)
    nrm_local = np.concatenate((loc[..., :2] / TABLE_CYL.radius, np.zeros(loc.shape[:-1] + (1,))), axis=-1)
    nrm = np.einsum("mij,mnj->mni", frames.rot, nrm_local)
    v = v0[:, None, :] + np.cross(omega[:, None, :], f.points)
    speed = np.linalg.norm(v, axis=-1)
    assert np.allclose(np.linalg.norm(loc[..., :2], axis=-1), TABLE_CYL.radius, atol=1e-9)
    assert np.max(np.abs(np.sum(nrm * v, axis=-1)) / speed) < 1e-9
    assert np.all((loc[..., 2] > -1e-9) & (loc[..., 2] < 1 + 1e-9))


def test_envelope_check_agrees_on_table_4_1(table_surface):
    rep = envelope_check(table_surface, n_phi=720, n_z=13, n_lines=12, n_line_samples=360)
    assert "dualvel" in rep.velocity_source
    assert rep.n_points["cylinder"] > 1000
    assert rep.max_distance["cylinder"] < 1e-8            # exact methods: rounding only
    assert rep.max_distance["cylinder_mesh"] < 2e-3       # polyline chord error of 41 samples a branch
    for name in ("top", "bottom"):
        assert rep.n_points[name] > 0 and rep.max_distance[name] < 1e-10
    for name in ("top_edge", "bottom_edge"):
        assert rep.max_distance[name] <= rep.resolution[name]
    assert all(v == 0 for v in rep.mismatched_positions.values())


def test_dissertation_midpoint_line_is_not_the_envelope():
    """Eq. 4.7's line S_i -> Q_{i+1/2} runs along the curve's second derivative: far from N . V = 0."""
    tip, quat = poses_from_table(TABLE_4_1)
    motion = subdivide_motion(cylinder_keys(tip, quat, TABLE_CYL), rounds=4, line="midpoint")
    rep = envelope_check(sweep_cylinder(motion, TABLE_CYL, n_z=9, n_edge=72), n_phi=360, n_z=7, n_lines=6,
                         n_line_samples=90)
    assert rep.max_distance["cylinder"] > 0.05


def test_characteristic_at_heights_has_two_opposite_points_per_height(table_surface):
    """N . V is linear along each ruling and first order in cos, sin: two characteristic points per height,
    on opposite rulings (Eq. 2.42 "two characteristic curves which are diametrically opposite")."""
    z = np.tile(np.linspace(0.05, 0.95, 7), (table_surface.motion.n_positions, 1))
    cand, phi = characteristic_at_heights(table_surface.motion, TABLE_CYL, z)
    ok = np.isfinite(phi)
    assert np.all(ok.sum(axis=-1) >= 2)
    # distinct angles (a point on a half's end ruling is found by both halves)
    first = np.nanmin(phi, axis=-1)
    rel = np.mod(phi - first[..., None] + 1e-9, 2 * np.pi) - 1e-9
    same = np.abs(rel) < 1e-7
    opposite = np.abs(rel - np.pi) < 1e-7
    assert np.all(same | opposite | ~ok)
    assert np.all(np.any(opposite & ok, axis=-1))


# ---------------------------------------------------------------- polynomial roots
def test_unit_interval_roots_finds_known_roots_and_skips_complex_ones():
    rng = np.random.default_rng(6)
    roots = rng.uniform(0, 1, size=(200, 2))
    coeffs = []
    for r0, r1 in roots:
        # (s - r0)(s - r1)(s^2 + 1)(s - 3): two roots in [0, 1]
        c = np.polynomial.polynomial.polyfromroots([r0, r1, 3.0])
        coeffs.append(np.polynomial.polynomial.polymul(c, [1.0, 0, 1.0]))
    found = unit_interval_roots(np.array(coeffs))
    assert found.shape == (200, 5)
    assert np.all(np.sum(np.isfinite(found), axis=1) == 2)
    assert np.allclose(found[:, :2], np.sort(roots, axis=1), atol=1e-9)
    # degree drop (leading zero) and the zero polynomial
    got = unit_interval_roots(np.array([[-0.5, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]))
    assert np.isclose(got[0, 0], 0.5) and np.all(np.isnan(got[1]))


# ---------------------------------------------------------------- meshes and files
def test_mesh_files_round_trip(table_surface):
    mesh = build_mesh(table_surface)
    assert mesh.n_faces > 1000 and set(np.unique(mesh.face_feature)) >= {0, 3, 4}
    data = ply_bytes(mesh, "test")
    head, body = data.split(b"end_header\n", 1)
    assert b"element vertex %d" % mesh.vertices.shape[0] in head
    vdt = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("r", "u1"), ("g", "u1"), ("b", "u1"),
                    ("feature", "u1"), ("position", "<i4")])
    v = np.frombuffer(body[: vdt.itemsize * mesh.vertices.shape[0]], dtype=vdt)
    assert np.array_equal(np.stack((v["x"], v["y"], v["z"]), axis=1), mesh.vertices)
    assert len(body) == vdt.itemsize * mesh.vertices.shape[0] + 14 * mesh.n_faces
    stl = stl_bytes(mesh)
    assert len(stl) == 84 + 50 * mesh.n_faces and struct.unpack("<I", stl[80:84])[0] == mesh.n_faces
    obj = obj_text(mesh)
    kinds = [line.split(" ", 1)[0] for line in obj.splitlines()]
    assert kinds.count("f") == mesh.n_faces and kinds.count("v") == mesh.vertices.shape[0]
    assert "g cylinder" in obj
    csv = points_csv(table_surface)
    assert csv.startswith("position,u,feature,x,y,z\n")
    assert csv.count("\n") == 1 + sum(table_surface.count().values())
    # every triangle is small: no bridging across gaps
    tri = mesh.vertices[mesh.faces]
    assert np.max(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)) < 0.5


# ---------------------------------------------------------------- poses and the command
def test_pose_csv_reader():
    rows = read_pose_csv("# comment\nx,y,z,theta_A,theta_C\n1,2,3,10,20\n4,5,6,30,40\n")
    assert np.allclose(rows, [[1, 2, 3, 10, 20], [4, 5, 6, 30, 40]])
    rows = read_pose_csv("C_deg,A_deg,z,y,x\n20,10,3,2,1\n0,0,0,0,0\n")
    assert np.allclose(rows[0], [1, 2, 3, 10, 20])
    with pytest.raises(SourceError, match=r"poses.csv:1:3: error: unknown column 'zz'"):
        read_pose_csv("x,y,zz,a,c\n", "poses.csv")
    with pytest.raises(SourceError, match=r":3:2: error: not a number"):
        read_pose_csv("x,y,z,a,c\n1,2,3,4,5\n1,b,3,4,5\n", "p.csv")
    q = ac_quaternion(90.0, 90.0)
    assert np.allclose(qrotate(q, np.array([0, 0, 1.0])), [1.0, 0, 0], atol=1e-12)


def test_cli_table_4_1_program_and_poses(tmp_path):
    runner = CliRunner()
    out = tmp_path / "t41.ply"
    res = runner.invoke(cli, ["sweep", str(ROOT / "programs" / "thesis-table-4-1.ngc"), "--direct", "--radius",
                              "0.25", "--height", "1", "--ref", "0.5", "-o", str(out), "--stl",
                              str(tmp_path / "t41.stl"), "--points", str(tmp_path / "t41.csv"), "--plot",
                              str(tmp_path / "t41.png"), "--check"])
    assert res.exit_code == 0, res.output
    assert "145 positions (135 in-between)" in res.output
    assert out.read_bytes().startswith(b"ply\n")
    assert (tmp_path / "t41.png").read_bytes()[:4] == b"\x89PNG"
    assert "cylinder     points" in res.output
    csv = tmp_path / "poses.csv"
    csv.write_text("x,y,z,theta_A,theta_C\n" + "\n".join(",".join(map(str, r)) for r in TABLE_4_1) + "\n")
    res2 = runner.invoke(cli, ["sweep", "--poses", str(csv), "--radius", "0.25", "--height", "1", "--ref", "0.5",
                               "-o", str(tmp_path / "p.obj")])
    assert res2.exit_code == 0, res2.output
    assert (tmp_path / "p.obj").read_text().count("\nf ") > 1000


def test_cli_errors(tmp_path):
    runner = CliRunner()
    res = runner.invoke(cli, ["sweep", "--radius", "1", "--height", "1", "-o", str(tmp_path / "a.ply")])
    assert res.exit_code != 0 and "exactly one of" in res.output
    res = runner.invoke(cli, ["sweep", str(ROOT / "programs" / "thesis-table-4-1.ngc"), "--radius", "1",
                              "--height", "1", "-o", str(tmp_path / "a.ply")])
    assert res.exit_code != 0 and "-m MACHINE" in res.output
    res = runner.invoke(cli, ["sweep", str(ROOT / "programs" / "thesis-table-4-1.ngc"), "--direct", "--radius",
                              "1", "--height", "1", "-o", str(tmp_path / "a.xyz")])
    assert isinstance(res.exception, CncMotionError) and "unknown mesh format" in str(res.exception)
    assert not (tmp_path / "a.xyz").exists()


@pytest.mark.parametrize("name,machine", [("linuxcnc_tp-abc_tangent.ngc", "xyzac-trt"),
                                          ("linuxcnc_tp-abc_tangent.ngc", "xyzbc-trt")])
def test_real_program_through_a_machine(tmp_path, name, machine):
    path = NCFILES / name
    if not path.exists():
        pytest.skip(f"{path} not present (needs ../shared/ncfiles beside the project)")
    from cncmotion.commands.sweep import _key_poses_from_program

    try:
        tip, quat, axis, _ = _key_poses_from_program(str(path), machine, False)
    except CncMotionError as exc:  # a program this machine cannot run is not this test's subject
        pytest.skip(f"{name} on {machine}: {exc}")
    cyl = Cylinder(radius=3.0, height=20.0, ref=0.0)
    motion = subdivide_motion(cylinder_keys(tip, quat, cyl, axis), rounds=2)
    surf = sweep_cylinder(motion, cyl, n_z=9, n_edge=72)
    rep = envelope_check(surf, n_phi=360, n_z=5, n_lines=6, n_line_samples=120)
    assert rep.max_distance["cylinder"] < 1e-6 * 20
    assert rep.mismatched_positions["cylinder"] == 0


def test_plot_without_matplotlib_says_so(tmp_path, monkeypatch, table_surface):
    import sys

    from cncmotion.errors import OutputError
    from cncmotion.sweep.mesh import plot_png

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(OutputError, match="needs matplotlib"):
        plot_png(str(tmp_path / "x.png"), build_mesh(table_surface))
    assert not (tmp_path / "x.png").exists()


def test_three_axis_motion_has_two_full_rulings():
    """A vertical cutter moved across its axis (no tilt): Eq. 2.42 degenerates, the curve is two rulings."""
    cyl = Cylinder(radius=3.0, height=20.0, ref=0.0)
    tip = np.array([[0.0, 0, 0], [10, 0, 0], [20, 5, 0], [30, 15, 0]])
    motion = subdivide_motion(cylinder_keys(tip, np.tile([0, 0, 0, 1.0], (4, 1)), cyl), rounds=3)
    surf = sweep_cylinder(motion, cyl, n_z=5)
    f = surf.features["cylinder"]
    assert f.valid.all()
    tangent = fourpoint.limit_tangent(motion.q, 3, 1 / 16)
    omega, v0 = dualvel.dual_velocity(motion.q, tangent)
    assert np.allclose(omega, 0.0, atol=1e-12)
    # the rulings are where the horizontal normal is perpendicular to the (horizontal) velocity
    centre = dq_transform_points(motion.q, np.zeros(3))
    nrm = f.points - centre[:, None, :]
    assert np.allclose(np.hypot(nrm[..., 0], nrm[..., 1]), 3.0, atol=1e-9)
    assert np.max(np.abs(np.sum(nrm * v0[:, None, :], axis=-1))) < 1e-9 * np.max(np.linalg.norm(v0, axis=-1))
    rep = envelope_check(surf, n_phi=360, n_z=5, n_lines=6, n_line_samples=120)
    assert rep.max_distance["cylinder"] < 1e-9 and rep.mismatched_positions["cylinder"] == 0


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_random_motions_pass_the_envelope_check(seed):
    """Seeded random key poses (no tilt, small and large rotations; short and long cutters)."""
    from cncmotion.geometry.quat import qexp

    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 7))
    scale = [0.0, 0.01, 0.3, 0.7][seed % 4]
    q = qexp(np.cumsum(rng.normal(scale=scale, size=(n, 3)), axis=0))
    tip = np.cumsum(rng.normal(scale=[0.2, 5.0, 20.0][seed % 3], size=(n, 3)), axis=0)
    cyl = Cylinder(rng.uniform(0.5, 5), rng.uniform(1, 30), rng.uniform(-5, 10))
    motion = subdivide_motion(cylinder_keys(tip, q, cyl), int(rng.integers(1, 4)))
    surf = sweep_cylinder(motion, cyl, n_z=9, n_edge=72)
    assert surf.features["cylinder"].valid.all()
    rep = envelope_check(surf, n_phi=360, n_z=5, n_lines=6, n_line_samples=120)
    size = max(cyl.radius, cyl.height)
    assert rep.max_distance["cylinder"] < 1e-8 * size
    assert rep.mismatched_positions["cylinder"] == 0
    for name in ("top", "bottom"):
        assert rep.max_distance[name] < 1e-9 * size
    # a grazing arc shorter than the edge sampling can be seen by one method only; the rest agree
    for name in ("top_edge", "bottom_edge"):
        assert rep.mismatched_positions[name] <= 0.1 * motion.n_positions
