"""Smooth interpolators on CAM output (interpolate/reduce.py, interpolate/block_pieces.py): keys within the path
tolerance left out, every programmed point within it, G61 unchanged, one piece per block."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from cncmotion import pipeline, synthetic
from cncmotion.gcode import parse_text
from cncmotion.interpolate import get_interpolator
from cncmotion.interpolate.base import MEASURE_XYZ, KeyPoses
from cncmotion.interpolate.block_pieces import BlockPieces
from cncmotion.interpolate.reduce import arc_angle, kept_keys, orientation_points, reduce_and_build, segment_distance
from cncmotion.blocks.corners import passable_corners, reduced_runs
from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs
from cncmotion.machine import load_machine

INTERPOLATORS = ("biarc", "subdivision")
# the curve through keys inserted on the chords where the band forces it there (not the chords themselves, the
# default): what the tests of the check and of ``BlockPieces`` below look at, on programs whose band forces it
THROUGH_KEYS = {"band_forced": "keys"}


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def cam_keys(machine, seed: int, n_blocks: int = 80, tolerance_mm: float | None = None) -> KeyPoses:
    """The key poses of the longest run of a generated CAM program (TCP on)."""
    program = parse_text(synthetic.cam_block_text(machine, seed, n_blocks=n_blocks), f"cam-{seed}.ngc")
    if tolerance_mm is not None:
        from cncmotion.commands.tolerance_options import with_tolerances
        machine = with_tolerances(machine, (tolerance_mm, None))
    blocks = motion_blocks(program, machine)
    runs = reduced_runs(blocks, machine, 30.0, "biarc")
    f, s = max(zip(runs.first.tolist(), runs.stop.tolist()), key=lambda r: r[1] - r[0])
    return run_keys(blocks, machine, f, s)


def distances_from_curve(path, keys, samples_per_piece: int = 200):
    """Per programmed key: the least tip distance (mm) and tool-axis angle (deg) of the curve, each found over
    a dense sampling of the whole path (independent of the reduction's own nearest-point search)."""
    inner = np.asarray(path.inner.knots)
    s = np.linspace(0.0, 1.0, samples_per_piece + 1)
    u = (inner[:-1, None] + s[None, :] * np.diff(inner)[:, None]).reshape(-1)
    point = path(u)
    axes, factor = orientation_points(keys, point.quat)
    key_axes, _ = orientation_points(keys, keys.quat)
    tip_mm = np.empty(keys.n)
    axis_deg = np.empty(keys.n)
    for b in range(keys.n):
        d = np.linalg.norm(point.tip_mm - keys.tip_mm[b], axis=1)
        near = d <= d.min() + 2 * keys.tolerance_mm.max() + 1e-12
        tip_mm[b] = d.min()
        ang = factor * np.arctan2(np.linalg.norm(np.cross(axes[near], key_axes[b]), axis=1), axes[near] @ key_axes[b])
        axis_deg[b] = np.degrees(ang.min())
    return tip_mm, axis_deg


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_programmed_points_lie_within_the_tolerance_of_the_curve(machine, interpolator, seed):
    keys = cam_keys(machine, seed)
    path = reduce_and_build(get_interpolator(interpolator), keys, THROUGH_KEYS)
    assert isinstance(path, BlockPieces)
    assert (~path.kept).sum() >= 0.3 * keys.n            # the tiny blocks' keys are left out
    assert path.kept[0] and path.kept[-1]
    # the block ends on the curve: within the tolerance of their programmed key poses
    point = path(path.knots)
    tip_error = np.linalg.norm(point.tip_mm - keys.tip_mm, axis=1)
    axes, _ = orientation_points(keys, point.quat)
    key_axes, _ = orientation_points(keys, keys.quat)
    axis_error = np.degrees(np.arctan2(np.linalg.norm(np.cross(axes, key_axes), axis=1),
                                       np.sum(axes * key_axes, axis=1)))
    assert np.all(tip_error <= keys.tolerance_mm * (1 + 1e-9) + 1e-12)
    assert np.all(axis_error <= keys.tolerance_deg * (1 + 1e-6) + 1e-9)
    assert tip_error[0] == 0.0 and tip_error[-1] == 0.0
    # and every programmed point near the curve, measured independently
    tip_mm, axis_deg = distances_from_curve(path, keys)
    assert np.all(tip_mm <= keys.tolerance_mm + 1e-9)
    assert np.all(axis_deg <= keys.tolerance_deg + 1e-6)
    assert path.report["max_tip_ratio"] <= 1.0 and path.report["max_axis_ratio"] <= 1.0


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_a_run_the_band_forces_onto_the_chords_takes_the_chords(machine, interpolator):
    """The generated CAM curve (radius 40 mm, 2-4 mm chords: sagitta up to 0.05 mm) at the default 0.01 mm: the
    check must insert keys on the chords, so the run takes its chords with G2 corner blends (the linear path);
    with ``band_forced: keys`` the curve through the inserted keys; at 0.1 mm the band does not force the curve
    onto the chords and it stays the smooth curve through the kept keys."""
    from cncmotion.interpolate.linear import LinearPath
    build = get_interpolator(interpolator)
    keys = cam_keys(machine, 7, n_blocks=60)
    chords = reduce_and_build(build, keys, {})
    assert isinstance(chords, LinearPath) and chords.report["chords"] == "linear"
    assert chords.report["forced_pieces"] > 0 and chords.report["max_polyline_ratio"] > 1.0
    through = reduce_and_build(build, keys, THROUGH_KEYS)
    assert isinstance(through, BlockPieces) and through.report["inserted"] > 0
    loose = reduce_and_build(build, cam_keys(machine, 7, n_blocks=60, tolerance_mm=0.1), {})
    assert isinstance(loose, BlockPieces) and loose.report["inserted"] == 0


def test_a_tighter_tolerance_keeps_more_keys(machine):
    loose = kept_keys(cam_keys(machine, 4, tolerance_mm=0.05)).sum()
    tight = kept_keys(cam_keys(machine, 4, tolerance_mm=0.001)).sum()
    assert tight > loose


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_tolerance_zero_builds_the_interpolating_path_unchanged(machine, interpolator):
    keys = cam_keys(machine, 5, tolerance_mm=0.0)
    from dataclasses import replace
    exact = replace(keys, tolerance_mm=np.zeros(keys.n), tolerance_deg=np.zeros(keys.n))
    build = get_interpolator(interpolator)
    reduced = reduce_and_build(build, exact, {})
    plain = build(exact, {})
    assert not isinstance(reduced, BlockPieces)
    u = np.linspace(plain.knots[0], plain.knots[-1], 2001)
    assert np.array_equal(reduced(u).tip_mm, plain(u).tip_mm) and np.array_equal(reduced(u).quat, plain(u).quat)
    no_tolerance = replace(keys, tolerance_mm=None, tolerance_deg=None)
    assert not isinstance(reduce_and_build(build, no_tolerance, {}), BlockPieces)


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_g61_program_streams_are_those_without_the_reduction(machine, interpolator, monkeypatch):
    text = synthetic.cam_block_text(machine, 6, n_blocks=60).replace("G1 F600", "G61\nG1 F600")
    program = parse_text(text, "cam-g61.ngc")
    reduced = pipeline.plan_motion(program, machine, interpolator)
    monkeypatch.setattr(pipeline, "reduce_and_build", lambda build, keys, options: build(keys, options))
    monkeypatch.setattr(pipeline, "reduced_runs",
                        lambda blocks, machine, corner, interpolator: split_runs(blocks, corner, interpolator))
    plain = pipeline.plan_motion(program, machine, interpolator)
    assert not any(isinstance(p, BlockPieces) for p in reduced.paths)
    assert reduced.joints.tobytes() == plain.joints.tobytes() and reduced.block.tobytes() == plain.block.tobytes()


def _wrapper(machine, interpolator):
    keys = cam_keys(machine, 7, n_blocks=60)
    path = reduce_and_build(get_interpolator(interpolator), keys, THROUGH_KEYS)
    assert isinstance(path, BlockPieces) and path.native_rates
    return keys, path


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_block_pieces_rates_are_the_derivatives_of_the_curve(machine, interpolator):
    """feed_speed and piece_jets per block piece and local w against finite differences in w of the curve."""
    keys, path = _wrapper(machine, interpolator)
    n_pieces = len(path.knots) - 1
    rng = np.random.default_rng(0)
    piece = np.sort(rng.integers(0, n_pieces, 40))
    w = rng.uniform(0.05, 0.95, piece.size)
    h = 1e-5
    lo, hi = path.knots[piece], path.knots[piece + 1]
    tip = lambda ww: path(lo + ww * (hi - lo)).tip_mm
    speed_fd = np.linalg.norm(tip(w + h) - tip(w - h), axis=1) / (2 * h)
    speed = path.feed_speed(piece, w, np.full(piece.size, MEASURE_XYZ))
    assert np.allclose(speed, speed_fd, rtol=1e-5, atol=1e-9)
    j0, j1, j2 = path.piece_jets(piece, w)
    jp, j1p, _ = path.piece_jets(piece, w + h)
    jm, j1m, _ = path.piece_jets(piece, w - h)
    scale = np.abs(j1).max(axis=0) + 1e-9
    assert np.all(np.abs((jp - jm) / (2 * h) - j1) <= 1e-4 * scale)
    scale2 = np.abs(j2).max(axis=0) + np.abs(j1).max(axis=0) + 1e-9
    assert np.all(np.abs((j1p - j1m) / (2 * h) - j2) <= 1e-3 * scale2)
    # joints of the pieces are the joints of the curve at the same parameter
    u = lo + w * (hi - lo)
    assert np.allclose(j0, path.joints(u, keys.kinematics, keys.joints[0]), atol=1e-9)


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_block_pieces_meet_at_the_block_ends(machine, interpolator):
    keys, path = _wrapper(machine, interpolator)
    n_pieces = len(path.knots) - 1
    end = path.piece_jets(np.arange(n_pieces - 1), np.ones(n_pieces - 1))
    start = path.piece_jets(np.arange(1, n_pieces), np.zeros(n_pieces - 1))
    assert np.allclose(end[0], start[0], atol=1e-9)
    # dJ/du is continuous (C1): per unit u the two sides agree
    k = np.diff(path.knots)
    assert np.allclose(end[1] / k[:-1, None], start[1] / k[1:, None], rtol=1e-6, atol=1e-6)
    breaks = path.curvature_breaks()
    assert np.all(~np.isin(breaks, path.knots)) and np.all(np.diff(breaks) > 0)
    inner_knots = path.inner.knots[1:-1]
    assert np.all(np.isin(inner_knots[~np.isin(inner_knots, path.knots)], breaks))
    with pytest.raises(IndexError):
        path.feed_speed(np.array([n_pieces]), np.array([0.5]), np.array([MEASURE_XYZ]))


def test_geometry_helpers():
    a, b = np.array([0.0, 0, 0]), np.array([1.0, 0, 0])
    assert np.allclose(segment_distance(np.array([[0.5, 2, 0], [-1, 0, 0], [3, 0, 4]]), a, b), [2, 1, np.hypot(2, 4)])
    z, x = np.array([0.0, 0, 1]), np.array([1.0, 0, 0])
    mid_up = np.array([np.sin(0.4), 0.0, np.cos(0.4)])
    tilted = np.array([np.sin(0.4) * np.cos(0.1), np.sin(0.1), np.cos(0.4) * np.cos(0.1)])
    tilted /= np.linalg.norm(tilted)
    beyond = np.array([np.sin(-0.3), 0.0, np.cos(-0.3)])
    got = arc_angle(np.array([mid_up, tilted, beyond]), z, x)
    assert np.allclose(got, [0.0, np.arcsin(tilted[1]), 0.3])


def test_tiny_rounded_blocks_are_no_corner_but_a_real_corner_is(machine):
    text = "\n".join(["G21 G90 G94 G17", "G0 X0 Y0 Z20 A-30 C0", "M428", "G1 F600", "X3 Y0 Z20",
                      "X3.003 Y0.004 Z20",       # a 0.005 mm block turning 53 deg: rounding, within the tolerance
                      "X6 Y0.004 Z20", "X6 Y3 Z20",   # a real 90 deg corner
                      "M429", "M2"]) + "\n"
    blocks = motion_blocks(parse_text(text, "corners.ngc"), machine)
    passable = passable_corners(blocks, 30.0)
    assert passable.tolist() == [False, False, True, True, False]
    runs = split_runs(blocks, 30.0, "biarc", passable)
    assert (runs.stop - runs.first).tolist() == [1, 3, 1]
    from cncmotion.commands.tolerance_options import with_tolerances
    exact = motion_blocks(parse_text(text, "corners.ngc"), with_tolerances(machine, (0.0, None)))
    assert not passable_corners(exact, 30.0).any()


def _boat() -> Path | None:
    try:
        out = subprocess.run(["dpkg", "-L", "linuxcnc-uspace"], capture_output=True, text=True, check=False).stdout
    except OSError:
        return None
    hits = sorted(line for line in out.splitlines() if line.endswith("/boat-xyzac.ngc"))
    return Path(hits[0]) if hits else None


def test_boat_lines_491_to_515_run_in_a_fraction_of_the_interpolated_time(machine, monkeypatch):
    """LinuxCNC's boat demo (Hermle output, 0.007 mm blocks between 2-4 mm ones, G93): biarc through every key
    took 108 s of motion for these 25 lines; through the kept keys about 10 (linear: 7).  Since the time law's
    faster plan under a tolerance (issue 13) the reduced biarc takes 4.7 s and the one through every key 8.7 s."""
    boat = _boat()
    if boat is None:
        pytest.skip("linuxcnc-uspace's boat-xyzac.ngc is not installed")
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_reduce import program_section
    program = program_section(boat, 491, 515)
    reduced = pipeline.plan_motion(program, machine, "biarc")
    paths = [p for p in reduced.paths if isinstance(p, BlockPieces)]
    assert paths and sum((~p.kept).sum() for p in paths) >= 10
    assert all(p.report["max_tip_ratio"] <= 1.0 and p.report["max_axis_ratio"] <= 1.0 for p in paths)
    monkeypatch.setattr(pipeline, "reduce_and_build", lambda build, keys, options: build(keys, options))
    monkeypatch.setattr(pipeline, "reduced_runs",
                        lambda blocks, machine, corner, interpolator: split_runs(blocks, corner, interpolator))
    plain = pipeline.plan_motion(program, machine, "biarc")
    assert reduced.duration_s < 0.6 * plain.duration_s


def test_a_kept_junction_key_cuts_the_run_again(machine):
    """Two 90 deg corners 0.02 mm apart: over the band the path looks straight, but the jog is twice the
    tolerance, so Douglas-Peucker keeps its keys and the run is cut at both as before (exact stops)."""
    text = "G21 G90 G94 G17\nG0 X0 Y0 Z20 A-30 C0\nM428\nG1 X10 F600\nG1 Y0.02\nG1 X20\nM429\nM2\n"
    blocks = motion_blocks(parse_text(text, "jog.ngc"), machine)
    runs = reduced_runs(blocks, machine, 30.0, "biarc")
    plain = split_runs(blocks, 30.0, "biarc")
    assert runs.first.tolist() == plain.first.tolist() and runs.stop.tolist() == plain.stop.tolist()


def test_no_run_passes_through_a_kept_corner_key(machine):
    """Random tiny blocks (issue 11's stress program): where a run's Douglas-Peucker keeps the key of a junction
    that only the band made passable, the run is cut there again; every other passable junction is left out of
    the curve."""
    program = parse_text(synthetic.tiny_block_text(machine, 2, n_blocks=400, feed=1000, tcp=True, shape="random"),
                         "random-2.ngc")
    blocks = motion_blocks(program, machine)
    passable = passable_corners(blocks, 30.0)
    first_pass = split_runs(blocks, 30.0, "biarc", passable)
    runs = reduced_runs(blocks, machine, 30.0, "biarc")
    corners = np.zeros(blocks.n, dtype=bool)
    corners[np.setdiff1d(split_runs(blocks, 30.0, "biarc").first, runs.first)] = True    # corners not cut
    assert first_pass.n < runs.n and corners.any()
    for f, s in zip(runs.first.tolist(), runs.stop.tolist()):
        if corners[f + 1:s].any():
            kept = kept_keys(run_keys(blocks, machine, f, s))
            assert not np.any(kept[1:-1] & corners[f + 1:s])


def test_smooth_motion_on_short_cam_blocks_is_no_slower_than_linear(machine):
    """Issue 13 on ``bench_optimality``'s generated CAM program (1-4 mm chords of a 5-axis curve with pairs of
    0.005-0.01 mm blocks, xyzac-trt, 0.01 mm / 0.1 deg): the planned motion time of biarc and subdivision (a figure
    of the planner's own output) at most linear's, every sample within the tolerance of the programmed path, and
    the mean feed over the feed blocks at least 0.6 F.  Through the keys inserted on the chords (``band_forced:
    keys``, the construction of before) both were slower than linear here (35.9 / 37.5 s against 34.2 s)."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_optimality import cam_blocks_program
    from cncmotion.compare import trajectory_path_deviation
    program = parse_text(cam_blocks_program(n_points=120), "cam-short-blocks.ngc")
    blocks = motion_blocks(program, machine)
    linear = pipeline.plan_motion(program, machine, "linear")
    chord = np.linalg.norm(blocks.end[:, :3] - blocks.start[:, :3], axis=1)
    feed = blocks.motion == 1
    for interpolator in INTERPOLATORS:
        traj = pipeline.plan_motion(program, machine, interpolator)
        assert traj.duration_s <= linear.duration_s
        dev = trajectory_path_deviation(blocks, machine, traj.joints, traj.block)
        assert dev["tip_tolerance_ratio"] <= 1.0 and dev["axis_tolerance_ratio"] <= 1.0, dev
        in_feed = feed[np.searchsorted(blocks.row, traj.block)]
        mean_feed = chord[feed].sum() / (np.count_nonzero(in_feed) * traj.period_s)
        assert mean_feed >= 0.6 * 600.0 / 60.0


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_band_forced_takes_chords_or_keys_only(interpolator):
    from cncmotion.errors import MotionError
    from cncmotion.interpolate import validate_interpolator_options
    assert validate_interpolator_options(interpolator, {})["band_forced"] == "chords"
    with pytest.raises(MotionError, match="band_forced must be one of chords, keys"):
        validate_interpolator_options(interpolator, {"band_forced": "lines"})


def test_smooth_motion_on_the_boat_demo_is_no_slower_than_linear(machine):
    """LinuxCNC's boat demo (Hermle output, G93, xyzac-trt at its limits): the planned motion time of biarc and
    subdivision at most linear's (620.9 s; 615.7 / 616.8 s, where the runs whose curves the band forces onto the
    chords take them; through the inserted keys 621.2 / 621.9 s)."""
    boat = _boat()
    if boat is None:
        pytest.skip("linuxcnc-uspace's boat-xyzac.ngc is not installed")
    from cncmotion.gcode import parse_file, program_options
    program = parse_file(boat, **program_options(machine))
    linear = pipeline.plan_motion(program, machine, "linear").duration_s
    for interpolator in INTERPOLATORS:
        assert pipeline.plan_motion(program, machine, interpolator).duration_s <= linear
