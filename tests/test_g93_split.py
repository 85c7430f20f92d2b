"""Smooth G93 runs end their blocks where the linear path does (interpolate/g93_split.py), and a run of one line
block with a path tolerance is the linear path's (blocks/segment.split_runs): issue 13 on the impeller."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion import pipeline
from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs
from cncmotion.commands.tolerance_options import with_tolerances
from cncmotion.gcode import parse_text
from cncmotion.interpolate.block_pieces import BlockPieces
from cncmotion.interpolate.g93_split import linear_split_knots
from cncmotion.machine import load_machine

INTERPOLATORS = ("biarc", "subdivision")


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def g93_program(n: int = 32, feed: float = 159.0, mode: str = "G93") -> str:
    """A gently curving 5-axis line under TCP, blocks alternating 1.5 / 1.0 mm, one F over all of them (the
    impeller's CAM style: under G93 the programmed speed jumps by 1.5 x at every junction)."""
    lines = ["G21 G17 G40 G90", "M428", "G0 X-14 Y-36 Z3 A-46.8 C-89.4", mode]
    s = 0.0
    for k in range(n):
        s += 1.0 if k % 2 else 1.5
        w = s / 40.0
        lines.append("G1 X%.3f Y%.3f Z%.3f A%.3f C%.3f F%g" % (
            -14 + 0.6 * s + 2.0 * np.sin(w), -36 + 0.55 * s, 4.5 + 0.55 * s - 1.5 * np.cos(w),
            -46.8 + 0.2 * np.sin(w), -89.4 - 0.06 * s, feed))
    lines += ["G94", "M429", "M2"]
    return "\n".join(lines) + "\n"


def inner_feed_jumps(traj, blocks):
    """Per inner junction of the feed blocks: the ratio of the planned feeds (the time law's block_feed)."""
    feed = np.asarray(traj.block_feed)[blocks.motion == 1]
    return np.maximum(feed[1:], feed[:-1]) / np.minimum(feed[1:], feed[:-1])


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_g93_smooth_blocks_take_the_linear_paths_speed_jumps_and_its_time(machine, interpolator):
    """On one F over blocks of 1.5 / 1.0 mm the smooth run's planned G93 feeds jump as little as linear's
    (whose corner blends put its block ends on the longer block's side), where they jumped by the programmed
    1.5 x; and its motion time is then within 1 ms per block of linear's (cut at the keys, 3.5 ms per block
    more: 15640 / 15637 samples against 15524)."""
    program = parse_text(g93_program(), "g93.ngc")
    blocks = motion_blocks(program, machine)
    linear = pipeline.plan_motion(program, machine, "linear")
    smooth = pipeline.plan_motion(program, machine, interpolator)
    jumps_linear, jumps_smooth = inner_feed_jumps(linear, blocks), inner_feed_jumps(smooth, blocks)
    assert np.median(jumps_linear) < 1.4
    np.testing.assert_allclose(jumps_smooth, jumps_linear, rtol=0.02)
    assert smooth.n_samples <= linear.n_samples + blocks.n


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_moved_block_ends_lie_on_the_curve_within_the_tolerance_of_the_program(machine, interpolator):
    program = parse_text(g93_program(), "g93.ngc")
    prepared = pipeline.prepare_motion(program, machine, interpolator, None, None, None)
    (f, s), = [span for span, name in zip(prepared.spans, prepared.span_names) if name == interpolator]
    measures, _ = pipeline.build_measures(prepared.blocks, [(f, s)], [interpolator], machine, prepared.build,
                                          prepared.opts, None)
    path = measures[0].path
    assert isinstance(path, BlockPieces) and path.report["g93_split_moved"] > 0
    keys = run_keys(prepared.blocks, machine, f, s)
    ends = path(np.asarray(path.knots)[1:-1]).tip_mm
    moved = np.linalg.norm(ends - keys.tip_mm[1:-1], axis=1)
    assert moved.max() > 0.02                 # the ends moved (the linear path's are 0.03-0.04 mm off the keys)
    assert moved.max() < 0.5 * np.min(np.linalg.norm(np.diff(keys.tip_mm, axis=0), axis=1))
    # each end within the tip tolerance of the programmed segments beside it
    a, b, c = keys.tip_mm[:-2], keys.tip_mm[1:-1], keys.tip_mm[2:]

    def segment(p, q, x):
        t = np.clip(np.sum((x - p) * (q - p), axis=1) / np.sum((q - p) ** 2, axis=1), 0.0, 1.0)
        return np.linalg.norm(x - (p + t[:, None] * (q - p)), axis=1)
    off = np.minimum(segment(a, b, ends), segment(b, c, ends))
    assert off.max() <= keys.tolerance_mm[1:-1].min()


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
def test_no_block_end_moves_under_g94_or_tolerance_0(machine, interpolator):
    for text, loaded in ((g93_program(mode="G94", feed=300.0), machine),
                         (g93_program(), with_tolerances(machine, (0.0, 0.0)))):
        program = parse_text(text, "g93.ngc")
        blocks = motion_blocks(program, loaded)
        prepared = pipeline.prepare_motion(program, loaded, interpolator, None, None, None)
        (f, s), = [span for span, name in zip(prepared.spans, prepared.span_names) if name == interpolator]
        keys = run_keys(blocks, loaded, f, s)
        built = prepared.build(keys, prepared.opts)
        assert linear_split_knots(built, keys, bool(np.all(blocks.feed_mode[f:s] == 93))) is built


def test_a_lone_tcp_line_block_with_a_tolerance_is_linear_and_under_tolerance_0_smooth(machine):
    text = "G21 G90 G94\nM428\nG0 X0 Y0 Z5\nG1 X10 Y0 Z5 F600\nG1 X10 Y10 Z5\nG1 X0 Y10 Z5\nG1 X-10 Y11 Z5\nM429\nM2\n"
    program = parse_text(text, "lone.ngc")
    joint_program = parse_text(text.replace("M428\n", "").replace("M429\n", ""), "lone-joints.ngc")
    runs = split_runs(motion_blocks(joint_program, machine), 30.0, "biarc")
    assert runs.interpolator == ("linear", "biarc", "biarc", "biarc")     # without TCP: not reduced, kept
    for loaded, lone_name in ((machine, "linear"), (with_tolerances(machine, (0.0, 0.0)), "biarc")):
        runs = split_runs(motion_blocks(program, loaded), 30.0, "biarc")
        sizes = (runs.stop - runs.first).tolist()
        assert sizes == [1, 1, 1, 2]               # the G0, X10 Y0, X10 Y10 (90 deg corners), the last two
        assert runs.interpolator == ("linear", lone_name, lone_name, "biarc")
