"""The linear interpolator's G64 corner blends: within the tolerance, G2 with the lines, exact under G61 and at rests."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.linear import build_linear, program_axes
from cncmotion.interpolate.linear_blend import MAX_FRACTION, MAX_SIDE_RATIO
from cncmotion.blocks.segment import motion_blocks, run_keys
from cncmotion.machine import load_machine, shipped_machines
from cncmotion.pipeline import plan_motion

MACHINES = [name for name, _ in shipped_machines()]


def _keys(machine, pts, tcp, tol_mm, tol_deg, motion=None):
    pts = np.asarray(pts, float)
    n = len(pts)
    nb = n - 1
    motion = np.ones(nb, dtype=np.int8) if motion is None else np.asarray(motion, dtype=np.int8)
    joints = machine.program_to_joints(pts, tcp)
    tip, quat = machine.kinematics.forward(joints)
    if tcp:
        tip = pts[:, :3].copy()
    program = program_axes(pts, motion, np.full((nb, 3), np.nan), np.full(nb, 17), np.ones(nb, int),
                           machine.program_columns, machine.rotary)
    tip_tol = np.full(n, float(tol_mm))
    axis_tol = np.full(n, float(tol_deg))
    tip_tol[[0, -1]] = axis_tol[[0, -1]] = 0.0
    return KeyPoses(tip, quat, joints, tcp, kinematics=machine.kinematics, program=program,
                    tolerance_mm=tip_tol, tolerance_deg=axis_tol)


def _exact(keys):
    return build_linear(KeyPoses(keys.tip_mm, keys.quat, keys.joints, keys.tcp, kinematics=keys.kinematics,
                                 program=keys.program), {})


def _random_corner(machine, rng):
    """Three program points (3, 6) near the middle of the machine's ranges: two feed blocks and their corner."""
    mid = np.zeros(6)
    span = np.zeros(6)
    for j, col in enumerate(machine.program_columns):
        lo, hi = machine.pos_min[j] * machine.output_scale[j], machine.pos_max[j] * machine.output_scale[j]
        mid[col] = 0.5 * (lo + hi) if np.isfinite(lo) and np.isfinite(hi) and hi - lo < 720 else 0.0
        span[col] = 20.0 if not machine.rotary[j] else 15.0
    p = mid + span * rng.uniform(-1, 1, (3, 6))
    if rng.random() < 0.25:           # rotary axes still at the corner: a 3-axis corner
        p[:, 3:] = p[0, 3:]
    # a corner that turns by up to about 30 deg (blended; sharper ones stay exact), shallow ones as CAM output has
    d = p[1] - p[0]
    p[2] = p[1] + d * rng.uniform(0.2, 3.0) + np.linalg.norm(d) * rng.uniform(0.0, 0.25) * rng.normal(0, 1, 6) / 2.5
    return p


def _tool_axis(kin, joints):
    return kin.tool_axis(kin.forward(joints)[1])


@pytest.mark.parametrize("machine_name", MACHINES)
@pytest.mark.parametrize("tcp", [False, True])
def test_blends_stay_within_the_tolerance(machine_name, tcp):
    """Random corners on every shipped machine, TCP on and off: the blended motion, sampled densely, keeps the tip
    within tolerance_mm of the programmed corner (under TCP: of the two programmed segments; without: of the
    unblended motion's tip at the same u) and the tool axis within tolerance_deg of the unblended motion's."""
    machine = load_machine(machine_name)
    kin = machine.kinematics
    rng = np.random.default_rng(13 + 2 * MACHINES.index(machine_name) + tcp)
    blended = 0
    for trial in range(60):
        pts = _random_corner(machine, rng)
        tol_mm, tol_deg = [0.001, 0.01, 0.1, 1.0, 3.0][trial % 5], [0.01, 0.1, 1.0, 3.0][trial % 4]
        keys = _keys(machine, pts, tcp, tol_mm, tol_deg)
        path, exact = build_linear(keys, {}), _exact(keys)
        blends = path.blends
        assert blends.n <= 1
        if not blends.n:
            continue
        blended += 1
        assert 0 < blends.before[0] <= MAX_FRACTION and 0 < blends.after[0] <= MAX_FRACTION
        if not blends.share_in[0]:      # t linear in u across the knot; a lopsided corner's is not (share 0.5)
            assert 1 / MAX_SIDE_RATIO - 1e-12 <= blends.after[0] / blends.before[0] <= MAX_SIDE_RATIO + 1e-12
        u = np.linspace(1.0 - blends.before[0], 1.0 + blends.after[0], 2001)
        j_blend, j_exact = path.joints(u), exact.joints(u)
        if tcp:
            p = path.program_axes(*path.piece_of(u))[:, :3]
            a, c, b = pts[0, :3], pts[1, :3], pts[2, :3]
            tip_dev = np.minimum(_distance(p, a, c), _distance(p, c, b))
        else:
            tip_dev = np.linalg.norm(kin.forward(j_blend)[0] - kin.forward(j_exact)[0], axis=1)
        axis_b, axis_e = _tool_axis(kin, j_blend), _tool_axis(kin, j_exact)
        axis_dev = np.degrees(np.arccos(np.clip(np.sum(axis_b * axis_e, axis=1), -1, 1)))
        assert tip_dev.max() <= tol_mm * (1 + 1e-9)
        assert axis_dev.max() <= tol_deg * (1 + 1e-6) + 1e-9
        # the blend ends on the lines: outside it the motion is the programmed one
        outside = np.array([1.0 - blends.before[0] - 1e-3, 1.0 + blends.after[0] + 1e-3])
        outside = outside[(outside > 0) & (outside < 2)]
        np.testing.assert_allclose(path.joints(outside), exact.joints(outside), atol=1e-12)
    assert blended >= 10          # the test must have blended corners to judge


def _distance(p, a, b):
    ab = b - a
    f = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + f[:, None] * ab), axis=1)


def _one_sided_jets(path, u, side, h=1e-5):
    """J, J_s, J_ss (nj,) of the path at u from one side (side -1 or +1): second-order one-sided differences of
    the joints in u over points that all lie on that side, turned into the X Y Z feed measure s."""
    steps = side * h * np.arange(4)
    j = path.joints(u + steps)
    piece, w = path.piece_of(u + steps)
    sigma = path.feed_speed(piece, w, np.zeros(4, dtype=np.int8))
    d1 = side * (-11 * j[0] + 18 * j[1] - 9 * j[2] + 2 * j[3]) / (6 * h)
    d2 = (2 * j[0] - 5 * j[1] + 4 * j[2] - j[3]) / (h * h)
    ds = side * (-11 * sigma[0] + 18 * sigma[1] - 9 * sigma[2] + 2 * sigma[3]) / (6 * h)
    return j[0], d1 / sigma[0], (d2 - d1 * ds / sigma[0]) / sigma[0] ** 2


@pytest.mark.parametrize("tcp", [False, True])
def test_blends_are_g2_with_the_lines_and_across_the_knot(tcp):
    """J, J_s and J_ss are continuous where a blend meets its lines and at the knot that splits it (one-sided
    differences from either side agree); the unblended corner's J_s jumps (what made every corner a stop)."""
    machine = load_machine("xyzac-trt")
    pts = [[0, 0, 0, -10, 0, 0], [5, 1, -1, -12, 0, 10], [9, 3, -1, -13, 0, 25], [12, 6, -0.5, -13, 0, 30]]
    keys = _keys(machine, pts, tcp, 0.05, 0.5)
    path = build_linear(keys, {})
    blends = path.blends
    assert blends.n == 2
    breaks = path.quadrature_breaks()
    np.testing.assert_allclose(breaks, np.sort(np.concatenate((blends.key - blends.before, blends.key + blends.after))))
    for u in np.concatenate((breaks, blends.key.astype(float))):
        lo, hi = _one_sided_jets(path, u, -1), _one_sided_jets(path, u, +1)
        for order, (a, b) in enumerate(zip(lo, hi)):
            scale = max(1.0, float(np.abs(a).max()), float(np.abs(b).max()))
            assert np.abs(a - b).max() <= 1e-4 * scale, (u, order, a, b)
    exact = _exact(keys)
    for k in blends.key.astype(float):
        jump = _one_sided_jets(exact, k, -1)[1] - _one_sided_jets(exact, k, +1)[1]
        assert np.abs(jump).max() > 1e-2


@pytest.mark.parametrize("short_mm,blended", [(3.0, True), (0.01, False)])
def test_a_tiny_block_beside_a_long_one_keeps_its_corners(short_mm, blended):
    """Blocks whose lengths differ more than MAX_LENGTH_RATIO would get a lopsided blend: their corners stay exact."""
    machine = load_machine("xyzac-trt")
    pts = [[0, 0, 0, 0, 0, 0], [10, 0, 0, 0, 0, 0], [10 + short_mm, 0.1 * short_mm, 0, 0, 0, 0]]
    path = build_linear(_keys(machine, pts, True, 0.05, 0.5), {})
    assert path.blends.n == int(blended)


def test_measure_lengths_and_feed_speed_agree_on_blended_blocks():
    machine = load_machine("xyzac-trt")
    pts = [[0, 0, 0, 0, 0, 0], [5, 1, -1, -2, 0, 10], [9, 3, -1, -3, 0, 25], [10.5, 3.6, -1, -3, 0, 26]]
    path = build_linear(_keys(machine, pts, True, 0.05, 0.5), {})
    assert path.blends.n == 2
    xyz, rot = path.measure_lengths()
    w = np.linspace(0, 1, 200001)
    for b in range(3):
        piece = np.full(w.shape, b)
        for measure, want in ((0, xyz[b]), (1, rot[b])):
            speed = path.feed_speed(piece, w, np.full(w.shape, measure))
            np.testing.assert_allclose(np.trapezoid(speed, w), want, rtol=1e-8)
    mask, _ = path.constant_speed_pieces(np.zeros(3, dtype=np.int8))
    assert not mask.any()        # every block has a blend at one end at least


CORNERS = """G21 G90 G94 G64 P0.1 F600
G0 X0 Y0 Z5 A0 C0
G1 Z0
G1 X10 Y0
G1 X20 Y2
G1 X30 Y3 C5
G4 P0.2
G1 X40 Y5 C10
M8
G1 X50 Y6 C12
G1 X60 Y6.5 C15
G1 X70 Y8 C15 A-3
M2
"""


def test_g61_is_the_exact_path_and_rests_stay_exact():
    machine = load_machine("xyzac-trt")
    program = parse_text(CORNERS)
    blocks = motion_blocks(program, machine)
    keys = run_keys(blocks, machine, 1, blocks.n)
    path = build_linear(keys, {})
    # blocks 1..8: Z plunge, X10, X20 Y2, X30 C5 | dwell | X40 C10 | M8 | X50, X60, X70 A-3
    corners = set((path.blends.key + 1).tolist())          # the block after each blended corner
    # not 2 (the plunge turns 90 deg: sharper than MAX_TURN_DEG), 5 (after the dwell) nor 6 (after M8: rests)
    assert corners == {3, 4, 7, 8}
    g61 = parse_text(CORNERS.replace("G64 P0.1", "G61"))
    exact_keys = run_keys(motion_blocks(g61, machine), machine, 1, blocks.n)
    assert build_linear(exact_keys, {}).blends.n == 0
    np.testing.assert_array_equal(build_linear(exact_keys, {}).joints(np.linspace(0, blocks.n - 1, 101)),
                                  _exact(keys).joints(np.linspace(0, blocks.n - 1, 101)))


def _assert_within_limits(t, machine):
    """Every joint's v, a and jerk of the stream (differences at the period) within the machine's limits."""
    v = np.diff(t.joints, axis=0) / t.period_s
    a = np.diff(v, axis=0) / t.period_s
    jerk = np.diff(a, axis=0) / t.period_s
    assert np.all(np.abs(v).max(axis=0) <= machine.vmax * (1 + 1e-6))
    assert np.all(np.abs(a).max(axis=0) <= machine.amax * (1 + 1e-3))
    assert np.all(np.abs(jerk).max(axis=0) <= machine.jmax * (1 + 1e-3))


def test_blended_program_runs_within_the_limits_and_passes_its_corners():
    machine = load_machine("xyzac-trt")
    program = parse_text(CORNERS)
    traj = plan_motion(program, machine, "linear")
    exact = plan_motion(parse_text(CORNERS.replace("G64 P0.1", "G61")), machine, "linear")
    for t in (traj, exact):
        _assert_within_limits(t, machine)

    def stops(t):
        """Inner samples where the joints nearly rest (|v| below 0.01 mm/s or rad/s), counted once per rest."""
        slow = np.linalg.norm(np.diff(t.joints, axis=0), axis=1) / t.period_s < 1e-2
        return int(np.sum(slow[1:] & ~slow[:-1]))
    # G61 stops at the six corners and the two rests; G64 only at the rests (and the rapid's end)
    assert stops(exact) >= stops(traj) + 4


# -- tiny blocks merged into one blend of their neighbours, lopsided corners ---------------------------------

def _tiny_block_points(rotary: bool):
    """A 3 mm block, a 0.007 mm one that zigs off their line (CAM output), a 2.5 mm one turning 3 deg, and an end."""
    c = 1.0 if rotary else 0.0
    return [[0, 0, 0, -10, 0, 0], [3, 0, 0, -10 - 0.3 * c, 0, 2 * c], [3.005, 0.005, 0, -10 - 0.3 * c, 0, 2 * c],
            [5.5, 0.135, 0, -10 - 0.5 * c, 0, 3 * c], [8, 0.3, 0, -10 - 0.6 * c, 0, 4 * c]]


def _polyline_distance(p, pts):
    pts = np.asarray(pts, float)[:, :3]
    return np.min([_distance(p, pts[i], pts[i + 1]) for i in range(len(pts) - 1)], axis=0)


@pytest.mark.parametrize("tcp,rotary", [(False, False), (True, False), (True, True)])
def test_a_tiny_block_is_merged_into_one_blend_within_the_tolerance(tcp, rotary):
    """The 0.007 mm block lies on one blend of its neighbours from end to end (no exact corner left; without TCP
    only where the rotary axes stand still, module docstring of ``linear_blend``); every
    programmed point is within the tolerance of the densely sampled curve, the curve within the tolerance of the
    programmed path (the tips' polyline) and the tool axis within the tolerance of the unblended motion's."""
    machine = load_machine("xyzac-trt")
    kin = machine.kinematics
    pts = _tiny_block_points(rotary)
    tol_mm, tol_deg = 0.01, 0.1
    keys = _keys(machine, pts, tcp, tol_mm, tol_deg)
    path, exact = build_linear(keys, {}), _exact(keys)
    bl = path.blends
    merged = np.flatnonzero(bl.inner > 0)
    assert merged.size == 1 and bl.key[merged[0]] == 1 and bl.inner[merged[0]] == 1
    assert bl.whole_blend[1] == merged[0] and path.constant_speed_pieces(np.zeros(4, np.int8))[0][1] == np.False_
    u = np.linspace(0.0, 4.0, 400001)
    j_blend, j_exact = path.joints(u), exact.joints(u)
    # the programmed tips: under TCP the program's X Y Z; without, the kinematics' tips of the programmed joints
    # (the rotary axes stand still: the tip path is the program polyline moved rigidly)
    pts_array = np.asarray(pts, float)
    programmed = pts_array[:, :3] if tcp else kin.forward(machine.program_to_joints(pts_array, False))[0]
    tip = path.program_axes(*path.piece_of(u))[:, :3] if tcp else kin.forward(j_blend)[0]
    assert _polyline_distance(tip, programmed).max() <= tol_mm * (1 + 1e-9)
    cos = np.sum(_tool_axis(kin, j_blend) * _tool_axis(kin, j_exact), axis=1)
    axis_dev = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    assert axis_dev.max() <= tol_deg * (1 + 1e-6) + 1e-9
    for p in programmed:
        assert np.min(np.linalg.norm(tip - p, axis=1)) <= tol_mm * (1 + 1e-9)


@pytest.mark.parametrize("tcp", [False, True])
def test_a_merged_blend_is_g2_at_its_lines_and_its_knots(tcp):
    """J, J_s and J_ss are continuous where the merged blend meets its lines and at the knots of the tiny block
    (where dt/du changes: the curve in s is one quintic); rotary axes moving under TCP, standing still without."""
    machine = load_machine("xyzac-trt")
    path = build_linear(_keys(machine, _tiny_block_points(tcp), tcp, 0.01, 0.1), {})
    bl = path.blends
    assert np.any(bl.inner > 0)
    for u in np.concatenate((path.quadrature_breaks(), [1.0, 2.0])):
        lo, hi = _one_sided_jets(path, u - 1e-12, -1, 1e-3), _one_sided_jets(path, u, +1, 1e-3)   # a knot: next block's
        for order, (a, b) in enumerate(zip(lo, hi)):
            scale = max(1.0, float(np.abs(a).max()), float(np.abs(b).max()))
            assert np.abs(a - b).max() <= 1e-4 * scale, (u, order, a, b)


def test_merged_and_lopsided_blocks_lengths_agree_with_their_feed_speed():
    machine = load_machine("xyzac-trt")
    pts = _tiny_block_points(True) + [[20, 0.9, 0, -11.08, 0, 8.8]]     # the last corner: 2.5 mm into 12 mm: lopsided
    path = build_linear(_keys(machine, pts, True, 0.01, 0.1), {})
    bl = path.blends
    assert np.any(bl.inner > 0) and np.any((bl.inner == 0) & (bl.share_in == 0.5))
    xyz, rot = path.measure_lengths()
    w = np.linspace(0, 1, 200001)
    for b in range(len(pts) - 1):
        piece = np.full(w.shape, b)
        for measure, want in ((0, xyz[b]), (1, rot[b])):
            speed = path.feed_speed(piece, w, np.full(w.shape, measure))
            np.testing.assert_allclose(np.trapezoid(speed, w), want, rtol=1e-6)


@pytest.mark.parametrize("tcp", [False, True])
def test_a_lopsided_corner_is_blended_within_the_tolerance_and_g2(tcp):
    """Blocks of 1.5 and 10 mm (a length ratio above MAX_LENGTH_RATIO) turning 8 deg: one blend cutting the same
    X Y Z length from both, within the tolerance, G2 at its lines and at its knot."""
    machine = load_machine("xyzac-trt")
    kin = machine.kinematics
    pts = [[0, 0, 0, -10, 0, 5], [1.5, 0, 0, -10, 0, 5], [11.4, 1.39, 0, -10, 0, 5]]
    keys = _keys(machine, pts, tcp, 0.01, 0.1)
    path, exact = build_linear(keys, {}), _exact(keys)
    bl = path.blends
    assert bl.n == 1 and bl.share_in[0] == 0.5 and bl.inner[0] == 0
    np.testing.assert_allclose(bl.before[0] * 1.5, bl.after[0] * np.linalg.norm(np.subtract(pts[2], pts[1])[:3]))
    u = np.linspace(0.0, 2.0, 200001)
    j_blend, j_exact = path.joints(u), exact.joints(u)
    if tcp:
        tip = path.program_axes(*path.piece_of(u))[:, :3]
        dev = _polyline_distance(tip, pts)
    else:
        tip = kin.forward(j_blend)[0]
        dev = np.linalg.norm(tip - kin.forward(j_exact)[0], axis=1)
    assert dev.max() <= 0.01 * (1 + 1e-9)
    for u0 in np.concatenate((path.quadrature_breaks(), [1.0])):
        lo, hi = _one_sided_jets(path, u0 - 1e-12, -1), _one_sided_jets(path, u0, +1)
        for order, (a, b) in enumerate(zip(lo, hi)):
            scale = max(1.0, float(np.abs(a).max()), float(np.abs(b).max()))
            assert np.abs(a - b).max() <= 1e-4 * scale, (u0, order, a, b)


TINY_BLOCKS = """G21 G90 G94 G64 P0.01 F600
M428
G0 X0 Y0 Z5 A0 C0
G1 Z0
G1 X3 Y0
G1 X3.005 Y0.005
G1 X5.5 Y0.135
G1 X5.506 Y0.14
G1 X5.512 Y0.141
G1 X8 Y0.3
G1 X9.5 Y0.33
G1 X19.5 Y1.5
M2
"""


def test_a_program_of_tiny_blocks_runs_within_limits_and_tolerance_without_stopping_at_them():
    """Planned on xyzac-trt (TCP on): every joint's v, a and jerk within its limits, every sample's tool tip
    within the tolerance of the programmed polyline, and no rest between the plunge and the end (G61 rests at
    every corner)."""
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(TINY_BLOCKS), machine, "linear")
    exact = plan_motion(parse_text(TINY_BLOCKS.replace("G64 P0.01", "G61")), machine, "linear")
    _assert_within_limits(traj, machine)
    pts = [[0, 0, 0], [3, 0, 0], [3.005, 0.005, 0], [5.5, 0.135, 0], [5.506, 0.14, 0], [5.512, 0.141, 0],
           [8, 0.3, 0], [9.5, 0.33, 0], [19.5, 1.5, 0]]
    feed = traj.line >= 5
    assert _polyline_distance(traj.tip_mm[feed], pts).max() <= 0.01 * (1 + 1e-6)

    def rests(t):
        slow = np.linalg.norm(np.diff(t.joints, axis=0), axis=1) / t.period_s < 1e-2
        return int(np.sum(slow[1:] & ~slow[:-1]))
    assert rests(exact) >= rests(traj) + 6
    assert traj.duration_s < exact.duration_s


def test_a_program_of_tiny_blocks_streams_in_windows_as_planned_whole():
    """A window never begins inside a merged blend: windows of one block give the whole plan's samples byte for
    byte (``cncmotion.streaming``), on the program of tiny blocks with a rest in its middle."""
    from test_stream_hashes import stream_digest
    from test_streaming import streamed_digest
    machine = load_machine("xyzac-trt")
    text = TINY_BLOCKS.replace("G1 X8 Y0.3\n", "G1 X8 Y0.3\nG4 P0.1\n")
    whole = plan_motion(parse_text(text), machine, "linear")
    summary, got = streamed_digest(parse_text(text), machine, "linear", {}, None, 1)
    assert summary.stats["windows"] > 1
    assert (summary.n_samples, got) == (whole.n_samples, stream_digest(whole))
