"""Two-parameter motions (dissertation ch. 5): the tensor-product scheme (Eq. 5.2) and the swept surface of a cylinder."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings, strategies as st

from cncmotion.cli import cli
from cncmotion.errors import MotionError, SourceError
from cncmotion.geometry import dualvel
from cncmotion.geometry.dualquat import dq_normalize
from cncmotion.sweep.cylinder import Cylinder, PoseFrames
from cncmotion.sweep.mesh import build_mesh, points_csv
from cncmotion.sweep.poses import ac_quaternion
from cncmotion.sweep.grid_input import read_grid
from cncmotion.sweep.tensor import (envelope_check_grid, grid_signs_consistent, refine_grid,
                                    subdivide_grid, subdivide_grid_motion, sweep_cylinder_grid)

W = 1 / 16


def patch_poses(a_amp=40.0, c_amp=60.0, ni=4, nj=5):
    """A tool swept over a curved 4 x 5 patch, tilting about x with i and turning about z with j."""
    i, j = np.meshgrid(np.arange(ni), np.arange(nj), indexing="ij")
    tip = np.stack((3.0 * i, 3.0 * j, 0.3 * (i - 1.5) ** 2 + 0.2 * np.sin(j)), axis=-1)
    return tip, ac_quaternion(a_amp * (i - 1.5), c_amp * (j - 2))


PATCH_CYL = Cylinder(radius=1.0, height=4.0, ref=-3.0)


@pytest.fixture(scope="module")
def patch_surface():
    tip, quat = patch_poses()
    motion = subdivide_grid_motion(tip, quat, PATCH_CYL, rounds=3)
    return sweep_cylinder_grid(motion, PATCH_CYL, n_edge=360)


# ---------------------------------------------------------------- Eq. 5.2
def test_grid_is_interpolated():
    rng = np.random.default_rng(10)
    p = rng.normal(size=(4, 6, 8))
    for k in (1, 2, 3):
        out = subdivide_grid(p, k, W)
        assert out.shape == ((4 - 1) * 2 ** k + 1, (6 - 1) * 2 ** k + 1, 8)
        assert np.array_equal(out[:: 2 ** k, :: 2 ** k], p)


@settings(max_examples=25, deadline=None)
@given(ni=st.integers(2, 6), nj=st.integers(2, 6), rounds=st.integers(1, 3), w=st.floats(0.001, 0.124),
       seed=st.integers(0, 2 ** 31))
def test_i_first_and_j_first_give_the_same_net(ni, nj, rounds, w, seed):
    """Fig. 5.1: refining along i then j equals j then i (the two refinements are commuting linear maps)."""
    p = np.random.default_rng(seed).normal(size=(ni, nj, 8))
    a = subdivide_grid(p, rounds, w, order="ij")
    b = subdivide_grid(p, rounds, w, order="ji")
    assert np.allclose(a, b, atol=1e-12 * max(1.0, np.abs(p).max()))


def test_new_points_follow_eq_5_2():
    rng = np.random.default_rng(11)
    p = rng.normal(size=(5, 5, 3))
    out = refine_grid(p, W)
    ext = np.concatenate((p[:1], p, p[-1:]), axis=0)  # doubled boundary rows
    col = (0.5 + W) * (ext[1:-2] + ext[2:-1]) - W * (ext[:-3] + ext[3:])
    assert np.allclose(out[1::2, 0::2], col, atol=1e-14)
    row_pass = out[:, 0::2]
    ext = np.concatenate((row_pass[:, :1], row_pass, row_pass[:, -1:]), axis=1)
    new = (0.5 + W) * (ext[:, 1:-2] + ext[:, 2:-1]) - W * (ext[:, :-3] + ext[:, 3:])
    assert np.allclose(out[:, 1::2], new, atol=1e-14)


def test_bicubic_is_reproduced_away_from_the_boundary():
    i, j = np.meshgrid(np.arange(8.0), np.arange(7.0), indexing="ij")

    def f(u, v):
        return 0.3 * u ** 3 - u * v ** 2 + 2 * v ** 3 - 0.5 * u * v + u - 4

    out = subdivide_grid(f(i, j)[..., None], 1, W)[..., 0]
    ui, vj = np.meshgrid(np.arange(15) / 2, np.arange(13) / 2, indexing="ij")
    inner = (slice(3, -3), slice(3, -3))  # new points whose four neighbours are all genuine
    assert np.allclose(out[inner], f(ui, vj)[inner], atol=1e-11)
    assert not np.allclose(out, f(ui, vj), atol=1e-6)  # the doubled boundary rows do not reproduce cubics


def test_signs_made_consistent_do_not_change_the_motion():
    tip, quat = patch_poses()
    flipped = quat.copy()
    flipped[1, 2] *= -1
    flipped[3, 0] *= -1
    a = subdivide_grid_motion(tip, quat, PATCH_CYL, 2)
    b = subdivide_grid_motion(tip, flipped, PATCH_CYL, 2)
    ua, ub = dq_normalize(a.q), dq_normalize(b.q)
    same = np.minimum(np.abs(ua - ub).max(axis=-1), np.abs(ua + ub).max(axis=-1))
    assert same.max() < 1e-12
    d = np.zeros((2, 2, 8))
    d[..., 3] = 1
    # about z: (0, 0) and (0, 1) at 0, (1, 0) at 2 rad, (1, 1) at pi + 0.4 rad: consistent along the first
    # column and along the rows, but then (0, 1) and (1, 1) have opposite signs: the loop turns too far
    d[1, 0, :4] = [0, 0, np.sin(1.0), np.cos(1.0)]
    d[1, 1, :4] = [0, 0, np.cos(0.2), -np.sin(0.2)]
    with pytest.raises(MotionError, match="half turn"):
        grid_signs_consistent(d)


# ---------------------------------------------------------------- the swept surface
def _velocities(motion):
    q = motion.q.reshape(-1, 8)
    out = []
    for d in (motion.du, motion.dv):
        out.append(dualvel.dual_velocity(q, d.reshape(-1, 8)))
    return q, out


def test_face_points_satisfy_both_envelope_conditions(patch_surface):
    motion = patch_surface.motion
    q, ((om_u, v0_u), (om_v, v0_v)) = _velocities(motion)
    frames = PoseFrames.of(q)
    f = patch_surface.features["cylinder"]
    pts = f.points.reshape(q.shape[0], -1, 3)
    ok = f.valid.reshape(q.shape[0], -1)
    assert ok.sum() > 200
    loc = frames.to_local(np.where(ok[..., None], pts, 0.0))
    nrm_l = np.concatenate((loc[..., :2] / PATCH_CYL.radius, np.zeros(loc.shape[:-1] + (1,))), axis=-1)
    nrm = np.einsum("mij,mnj->mni", frames.rot, nrm_l)
    for om, v0 in ((om_u, v0_u), (om_v, v0_v)):
        v = v0[:, None] + np.cross(om[:, None], pts)
        rel = np.abs(np.sum(nrm * v, axis=-1)) / np.linalg.norm(v, axis=-1)
        assert np.max(rel[ok]) < 1e-9
    assert np.allclose(np.linalg.norm(loc[..., :2], axis=-1)[ok], PATCH_CYL.radius, atol=1e-9)
    assert np.all((loc[..., 2][ok] > -1e-9) & (loc[..., 2][ok] < PATCH_CYL.height + 1e-9))


def test_edge_points_satisfy_eq_2_44(patch_surface):
    motion = patch_surface.motion
    q, ((om_u, v0_u), (om_v, v0_v)) = _velocities(motion)
    frames = PoseFrames.of(q)
    for name, z_e, n0z in (("top_edge", PATCH_CYL.height, 1.0), ("bottom_edge", 0.0, -1.0)):
        f = patch_surface.features[name]
        pts = f.points.reshape(q.shape[0], -1, 3)
        ok = f.valid.reshape(q.shape[0], -1)
        assert ok.sum() > 100
        loc = frames.to_local(np.where(ok[..., None], pts, 0.0))
        n1 = np.einsum("mij,mnj->mni", frames.rot,
                       np.concatenate((loc[..., :2] / PATCH_CYL.radius, np.zeros(loc.shape[:-1] + (1,))), axis=-1))
        n0 = np.broadcast_to(n0z * frames.rot[:, None, :, 2], n1.shape)
        for om, v0 in ((om_u, v0_u), (om_v, v0_v)):
            v = v0[:, None] + np.cross(om[:, None], pts)
            prod = np.sum(n0 * v, axis=-1) * np.sum(n1 * v, axis=-1) / np.sum(v * v, axis=-1)
            assert np.max(prod[ok]) < 1e-9  # (N0 . V)(N1 . V) <= 0 in both directions


def test_envelope_check_agrees_on_the_patch(patch_surface):
    rep = envelope_check_grid(patch_surface, n_phi=720)
    assert "dualvel" in rep.velocity_source
    assert rep.n_points["cylinder"] > 200 and rep.n_points["top"] > 0 and rep.n_points["top_edge"] > 100
    for name, dist in rep.max_distance.items():
        assert dist < 1e-9, (name, dist)
    for name in ("cylinder", "top", "bottom"):
        assert rep.unmatched[name] == 0
    # where V_u or V_v is nearly along the edge tangent the check's cone angles turn faster than its
    # sampling: a few edge points are not re-found (fewer with more samples; tensor.envelope_check_grid)
    for name in ("top_edge", "bottom_edge"):
        assert rep.unmatched[name] <= 0.02 * rep.n_points[name]


def test_patch_mesh(patch_surface):
    mesh = build_mesh(patch_surface)
    assert mesh.n_faces > 1000
    assert set(np.unique(mesh.face_feature)) >= {0, 3, 4}
    csv = points_csv(patch_surface)
    assert csv.startswith("i,j,feature,x,y,z\n") and csv.count("\n") == 1 + sum(patch_surface.count().values())


# ---------------------------------------------------------------- grid files and the command
def _write_grids(tmp_path, tip, quat_deg):
    ni, nj = tip.shape[:2]
    a, c = quat_deg
    rows = [f"[{', '.join(f'[{tip[i, j, 0]:g}, {tip[i, j, 1]:g}, {tip[i, j, 2]:.12g}, {a[i, j]:g}, {c[i, j]:g}]' for j in range(nj))}]"
            for i in range(ni)]
    yml = tmp_path / "grid.yaml"
    yml.write_text("# a patch\ngrid:\n" + "".join(f"  - {r}\n" for r in rows))
    csv = tmp_path / "grid.csv"
    lines = ["i,j,x,y,z,theta_A,theta_C"]
    for i in range(ni):
        for j in range(nj):
            lines.append(f"{i},{j},{tip[i, j, 0]:g},{tip[i, j, 1]:g},{tip[i, j, 2]:.12g},{a[i, j]:g},{c[i, j]:g}")
    csv.write_text("\n".join([lines[0]] + lines[1:][::-1]) + "\n")  # entries in any order
    return yml, csv


def test_grid_files_and_cli(tmp_path):
    i, j = np.meshgrid(np.arange(4), np.arange(5), indexing="ij")
    tip, _ = patch_poses()
    yml, csv = _write_grids(tmp_path, tip, (40.0 * (i - 1.5), 60.0 * (j - 2)))
    t1, q1, _ = read_grid(str(yml))
    t2, q2, _ = read_grid(str(csv))
    assert np.allclose(t1, tip) and np.allclose(t2, tip) and np.allclose(q1, q2)
    runner = CliRunner()
    res = runner.invoke(cli, ["sweep", "--grid", str(yml), "--radius", "1", "--height", "4", "--ref", "-3",
                              "--rounds", "2", "-o", str(tmp_path / "g.ply"), "--points", str(tmp_path / "g.csv"),
                              "--check"])
    assert res.exit_code == 0, res.output
    assert "4 x 5 key poses, 2 rounds -> 13 x 17 positions" in res.output
    assert "envelope check, two-parameter" in res.output
    res = runner.invoke(cli, ["sweep", "--grid", str(yml), "--radius", "1", "--height", "4", "--line", "midpoint",
                              "-o", str(tmp_path / "h.ply")])
    assert res.exit_code != 0 and "tangent screw lines" in str(res.exception)


def test_grid_file_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("grids: []\n")
    with pytest.raises(SourceError, match="exactly one key 'grid'"):
        read_grid(str(bad))
    bad.write_text("grid: [[[0, 0, 0, 0, 0], [1, 0, 0, 0, 0]], [[0, 1, 0, 0, 0]]]\n")
    with pytest.raises(SourceError, match="unequal length"):
        read_grid(str(bad))
    csv = tmp_path / "bad.csv"
    csv.write_text("i,j,x,y,z,a,c\n0,0,0,0,0,0,0\n0,1,0,0,0,0,0\n1,1,0,0,0,0,0\n")
    with pytest.raises(SourceError, match=r"grid entry \(1, 0\) missing"):
        read_grid(str(csv))
    csv.write_text("i,j,x,y,z,a,c\n0,0,0,0,0,0,0\n0,0,1,0,0,0,0\n")
    with pytest.raises(SourceError, match="given twice"):
        read_grid(str(csv))
