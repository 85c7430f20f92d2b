"""Comparison measures on synthetic streams with known answers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cncmotion.compare import (
    feed_ratio,
    format_table,
    joint_peaks,
    junction_jumps,
    motion_time_s,
    program_axis_speed,
    read_joint_stream,
    realized_axis_deviation_deg,
    stream_metrics,
    tool_axis_deviation_deg,
)
from cncmotion.differences import backward_differences
from cncmotion.errors import CncMotionError
from cncmotion.geometry.quat import qfrom_axis_angle, qrotate
from cncmotion.nearest_path import nearest_path_distance

T = 1e-3


def test_backward_differences_are_exact_for_a_cubic():
    t = np.arange(50) * T
    x = np.stack((t ** 3, 2 * t), axis=1)
    v, a, j = backward_differences(x, T)
    assert v.shape == (49, 2) and a.shape == (48, 2) and j.shape == (47, 2)
    assert np.allclose(j[:, 0], 6.0, rtol=1e-6)
    assert np.allclose(v[:, 1], 2.0) and np.allclose(a[:, 1], 0.0, atol=1e-9)


def test_motion_time_skips_rest_ticks_at_both_ends():
    # lcnc_run.sh: 2 ticks at rest, motion, 2 ticks at the final pose -> (rows - 3) ms
    moving = np.linspace(0, 1, 11)[1:-1]
    x = np.concatenate(([0, 0], moving, [1, 1]))[:, None]
    assert motion_time_s(x, T) == pytest.approx((x.shape[0] - 3) * T)
    # a stream of ours: first sample the start pose, last sample the final pose
    y = np.linspace(0, 1, 101)[:, None]
    assert motion_time_s(y, T) == pytest.approx(100 * T)
    assert motion_time_s(np.zeros((5, 2)), T) == 0.0


def test_joint_peaks_and_ratios():
    t = np.arange(1001) * T
    x = np.stack((np.sin(2 * np.pi * t), 3 * t), axis=1)
    p = joint_peaks(x, T, vmax=[2 * np.pi, 6.0], amax=[1.0, 1.0], jmax=[1e9, 1e9])
    assert p["v_max"][0] == pytest.approx(2 * np.pi, rel=1e-4)
    assert p["v_ratio"][0] == pytest.approx(1.0, rel=1e-4)
    assert p["v_ratio"][1] == pytest.approx(0.5)
    assert p["a_max"][0] == pytest.approx((2 * np.pi) ** 2, rel=1e-3)


def test_junction_jumps_see_a_corner_and_not_a_tangent_blend():
    t = np.arange(200) * T
    block = (t >= 0.1).astype(int)
    # a corner: slope 1 then slope 3 (velocity jump 2)
    corner = np.where(t < 0.1, t, 0.1 + 3 * (t - 0.1))
    # tangent-continuous: slope 1 then a parabola starting with slope 1 (acceleration 50)
    smooth = np.where(t < 0.1, t, 0.1 + (t - 0.1) + 25 * (t - 0.1) ** 2)
    jv, ja = junction_jumps(np.stack((corner, smooth), axis=1), T, block)
    assert jv[0] == pytest.approx(2.0, rel=1e-9)
    assert 0 < jv[1] <= 50 * T / 2 * (1 + 1e-9)          # an acceleration step adds at most |da| T / 2
    assert ja[1] == pytest.approx(50.0, rel=1e-6)        # the acceleration jump itself
    # the corner's acceleration is 0 on both sides: its spike straddles the junction and is the velocity jump
    assert ja[0] == pytest.approx(0.0, abs=1e-6)
    assert np.all(junction_jumps(np.stack((corner, smooth), 1), T, np.zeros(200))[0] == 0)


def _brute_polyline(p, v):
    a, b = v[:-1], v[1:]
    ab = b - a
    tt = np.clip(np.einsum("mij,ij->mi", p[:, None, :] - a[None], ab) / np.sum(ab * ab, 1), 0, 1)
    foot = a[None] + tt[..., None] * ab[None]
    return np.min(np.linalg.norm(p[:, None, :] - foot, axis=2), axis=1)


@pytest.fixture(params=["all segments", "k-d tree"])
def search(request, monkeypatch):
    """Run a nearest-point test both ways: exact over every segment, and through the k-d tree."""
    import cncmotion.nearest_path as nearest

    monkeypatch.setattr(nearest, "BRUTE_FORCE_SEGMENTS", 10_000 if request.param == "all segments" else 0)
    return request.param


def test_polyline_distance_matches_brute_force_and_a_known_offset(search):
    rng = np.random.default_rng(1)
    v = np.cumsum(rng.normal(size=(60, 3)) * [5, 5, 1], axis=0)
    # points along the path pushed off by up to 0.5 mm, plus far points
    seg = rng.integers(0, 59, 3000)
    w = rng.uniform(0, 1, 3000)[:, None]
    p = v[seg] + w * (v[seg + 1] - v[seg]) + rng.normal(size=(3000, 3)) * 0.3
    p = np.concatenate((p, rng.uniform(-40, 40, (200, 3))))
    assert np.allclose(nearest_path_distance(p, v), _brute_polyline(p, v), atol=1e-12)
    # a straight line and points at a known normal offset
    line = np.array([[0.0, 0, 0], [10, 0, 0], [20, 0, 0]])
    pts = np.array([[5.0, 0.25, 0], [15, 0, -0.5], [25, 0, 0], [-3, 4, 0]])
    assert np.allclose(nearest_path_distance(pts, line), [0.25, 0.5, 5.0, 5.0])


def test_great_circle_distance_of_tilted_axes(search):
    # key axes along the equator from x to y; a sample tilted up by delta from the arc's middle
    keys = np.array([[1.0, 0, 0], [np.sqrt(0.5), np.sqrt(0.5), 0], [0, 1, 0]])
    delta = np.radians(0.37)
    mid = np.array([np.cos(np.pi / 8), np.sin(np.pi / 8), 0])
    tilted = np.cos(delta) * mid + np.sin(delta) * np.array([0, 0, 1])
    beyond = np.array([np.cos(-0.2), np.sin(-0.2), 0])  # past the start of the path: to the end point
    d = nearest_path_distance(np.stack((tilted, beyond, keys[1])), keys, spherical=True)
    assert np.allclose(d, [delta, 0.2, 0.0], atol=1e-12)
    # brute force on random paths: dense slerp of the arcs
    rng = np.random.default_rng(4)
    k = rng.normal(size=(8, 3)) * 0.3 + [0, 0, 1]
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    s = k[rng.integers(0, 8, 500)] + rng.normal(size=(500, 3)) * 0.05
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    dense = []
    for i in range(7):
        om = np.arccos(np.clip(k[i] @ k[i + 1], -1, 1))
        f = np.linspace(0, 1, 4001)[:, None]
        dense.append((np.sin((1 - f) * om) * k[i] + np.sin(f * om) * k[i + 1]) / np.sin(om))
    dense = np.concatenate(dense)
    brute = np.min(np.arccos(np.clip(s @ dense.T, -1, 1)), axis=1)
    got = nearest_path_distance(s, k, spherical=True)
    assert np.all(got <= brute + 1e-9) and np.allclose(got, brute, atol=2e-4)


def test_tool_axis_deviation_and_realized_deviation():
    a = np.array([[0.0, 0, 1], [1, 0, 0]])
    b = np.array([[0.0, np.sin(0.01), np.cos(0.01)], [2, 0, 0]])
    assert np.allclose(tool_axis_deviation_deg(a, b), [np.degrees(0.01), 0.0], atol=1e-12)

    class Kin:
        def forward(self, joints):
            return joints[:, :3], qfrom_axis_angle(np.array([1.0, 0, 0]), joints[:, 3])

        def tool_axis_deviation(self, q, joints):
            a = qrotate(q, np.array([0.0, 0, 1]))
            b = qrotate(self.forward(joints)[1], np.array([0.0, 0, 1]))
            return np.arccos(np.clip(np.sum(a * b, -1), -1, 1))

    joints = np.array([[0, 0, 0, 0.0], [0, 0, 0, 0.2]])
    path_q = qfrom_axis_angle(np.array([1.0, 0, 0]), np.array([0.0, 0.25]))
    assert np.allclose(realized_axis_deviation_deg(path_q, joints, Kin()), [0, np.degrees(0.05)], atol=1e-12)


def test_feed_ratio_and_program_axis_speed():
    xyz = np.stack((np.arange(11) * 0.01, np.zeros(11), np.zeros(11)), axis=1)  # 10 mm/s at T = 1 ms
    rot = np.zeros((11, 2))
    speed = program_axis_speed(xyz, rot, T, np.zeros(11, bool))
    assert np.allclose(speed, 10.0)
    fmax, fmean = feed_ratio(speed, np.full(11, 12.5))
    assert fmax == pytest.approx(0.8) and fmean == pytest.approx(0.8)
    rot = np.stack((np.arange(11) * 0.03, np.arange(11) * 0.04), axis=1)
    assert np.allclose(program_axis_speed(np.zeros((11, 3)), rot, T, np.ones(11, bool)), 50.0)
    assert np.isnan(feed_ratio(speed, np.full(11, np.nan))[0])


def test_stream_metrics_on_a_known_stream_and_the_table(tmp_path):
    t = np.arange(1001) * T
    joints = np.stack((10 * t, np.zeros_like(t), np.zeros_like(t), np.radians(30) * t, np.zeros_like(t)), 1)
    tip = joints[:, :3] + [0, 0.1, 0]  # 0.1 mm beside the programmed line
    axis = np.tile([0.0, 0, 1], (t.size, 1))
    m = stream_metrics(joints, T, rotary=[False] * 3 + [True] * 2, vmax=[20] * 3 + [np.radians(60)] * 2,
                       amax=[100] * 5, jmax=[1e4] * 5, tip_mm=tip, tool_axis=axis,
                       key_tip_mm=np.array([[0.0, 0, 0], [10, 0, 0]]), key_axis=np.array([[0.0, 0, 1]] * 2),
                       block=np.zeros(t.size, int), feed_speed=np.full(t.size, 10.0),
                       feed_ref=np.full(t.size, 10.0))
    assert m["cycle_time_s"] == pytest.approx(1.0)
    assert m["v_max"][0] == pytest.approx(10.0) and m["v_ratio"][0] == pytest.approx(0.5)
    assert m["v_max"][3] == pytest.approx(30.0) and m["v_ratio"][3] == pytest.approx(0.5)  # deg/s
    assert m["tip_dev_max_mm"] == pytest.approx(0.1) and m["tip_dev_rms_mm"] == pytest.approx(0.1)
    assert m["axis_dev_max_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["feed_max_ratio"] == pytest.approx(1.0)
    json.dumps(m)  # every value is plain JSON
    # deviations over the feed moves only: a rapid far off the path does not count
    tip_off = tip.copy()
    tip_off[:100] += [0, 5.0, 0]
    rapid = np.arange(t.size) < 100
    kw = dict(rotary=[False] * 3 + [True] * 2, vmax=[20] * 5, amax=[100] * 5, jmax=[1e4] * 5, tool_axis=axis,
              key_tip_mm=np.array([[0.0, 0, 0], [10, 0, 0]]), key_axis=np.array([[0.0, 0, 1]] * 2))
    assert stream_metrics(joints, T, tip_mm=tip_off, **kw)["tip_dev_max_mm"] == pytest.approx(5.1)
    assert stream_metrics(joints, T, tip_mm=tip_off, feed_move=~rapid, **kw)["tip_dev_max_mm"] == pytest.approx(0.1)
    table = format_table({"linear": m, "biarc": m}, ["x", "y", "z", "a", "c"], ["mm"] * 3 + ["deg"] * 2)
    lines = table.splitlines()
    assert lines[0].split() == ["measure", "linear", "biarc"]
    assert any(line.startswith("cycle time [s]") and line.split()[-1] == "1" for line in lines)
    assert any(line.startswith("a max|v| [deg/s]") for line in lines)


def test_read_recorded_streams_in_every_accepted_format(tmp_path):
    values = np.array([[0.0, 1, 2, 3, 4], [0.5, 1, 2, 3.5, 4], [1.0, 1, 2, 4, 4]])
    hs = tmp_path / "lcnc.txt"
    hs.write_text("# halsampler: tick j0 j1 j2 j3 j4\n" + "".join(
        f"{k + 17} " + " ".join(f"{x:.9g}" for x in row) + "\n" for k, row in enumerate(values)))
    t, v = read_joint_stream(str(hs), 5, T)
    assert np.allclose(t, [0, T, 2 * T]) and np.allclose(v, values)
    st = tmp_path / "stream.txt"
    st.write_text("# cncmotion halstreamer\n" + "".join(" ".join(map(str, r)) + "\n" for r in values))
    t, v = read_joint_stream(str(st), 5, 0.002)
    assert np.allclose(t, [0, 0.002, 0.004]) and np.allclose(v, values)
    csv = tmp_path / "s.csv"
    csv.write_text("t,x,y,z,a,c\n" + "".join(f"{k * 0.004}," + ",".join(map(str, r)) + "\n"
                                              for k, r in enumerate(values)))
    t, v = read_joint_stream(str(csv), 5, T)
    assert np.allclose(t, [0, 0.004, 0.008]) and np.allclose(v, values)
    npy = tmp_path / "s.npy"
    np.save(npy, np.concatenate((np.arange(3)[:, None] * 0.001, values), axis=1))
    t, v = read_joint_stream(str(npy), 5, T)
    assert np.allclose(v, values)
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n4 5 6\n")
    with pytest.raises(CncMotionError, match="columns"):
        read_joint_stream(str(bad), 5, T)
    with pytest.raises(CncMotionError):
        read_joint_stream(str(tmp_path / "missing.txt"), 5, T)
