"""A linear path of millions of blocks: its parameter u (block number plus the place in the block) loses the
place's bits, so long linear paths are cut where their pieces are independent (``segment.split_long_linear``),
in the whole-program plan and in a streamed one alike; and a re-planning slow-down near a chain's end stays in
its chain (``plan._local_speed``)."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.blocks import segment
from cncmotion.gcode import parse_file, parse_text
from cncmotion.machine import load_machine
from cncmotion.streaming import MemorySink, stream_motion

from test_streaming import mixed_raster


def raster(rows: int, blocks_per_row: int = 20) -> str:
    lines = ["G21 G90 G94", "G0 X0 Y0 Z5", "G1 Z0 F600", "F1200"]
    for r in range(rows):
        if r:
            lines += ["G0 Z0.5", f"G0 X0 Y{0.1 * r:.1f}", "G1 Z0 F600", "F1200"]
        lines += [f"X{0.05 * k:.2f}" for k in range(1, blocks_per_row + 1)]
    return "\n".join(lines + ["G0 Z5", "M30"]) + "\n"


def test_a_long_linear_path_is_cut_at_the_first_free_junction_past_the_length(monkeypatch):
    from cncmotion.blocks.segment import motion_blocks
    from cncmotion.pipeline import prepare_motion
    monkeypatch.setattr(segment, "LINEAR_PATH_BLOCKS", 30)
    program = parse_text(raster(12), "raster.ngc")
    machine = load_machine("xyzbc-trt")
    blocks = motion_blocks(program, machine)
    prepared = prepare_motion(program, machine, "linear", None, None, None)
    cuts = segment.linear_path_cuts(blocks)
    spans = prepared.spans
    assert len(spans) > 5 and spans[0][0] == 0 and spans[-1][1] == blocks.n
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
    for f, s in spans[1:]:
        assert cuts[f]                                           # only where no blend reaches the key
    for (f, s), (f2, _) in zip(spans, spans[1:]):
        assert f2 - f >= 30                                      # at least the length ...
        assert not np.any(cuts[f + 30:f2])                       # ... and the first free junction past it
    # without the cut it is one path
    monkeypatch.setattr(segment, "LINEAR_PATH_BLOCKS", 10 ** 9)
    assert len(prepare_motion(program, machine, "linear", None, None, None).spans) == 1


@pytest.mark.parametrize("length", [7, 30, 10 ** 9])
def test_cut_paths_stream_as_the_whole_program_and_move_as_one_path(monkeypatch, tmp_path, length):
    """Windows of 25 blocks, chunks of 300 bytes: the streamed samples are the whole program's, byte for
    byte, with the paths cut every ``length`` blocks; and the motion is the uncut path's up to rounding."""
    from cncmotion.gcode import ProgramChunks
    from cncmotion.pipeline import plan_motion
    path = tmp_path / "mixed.ngc"
    path.write_text(mixed_raster(40))
    machine = load_machine("xyzbc-trt")
    uncut = plan_motion(parse_file(path), machine, "linear")
    monkeypatch.setattr(segment, "LINEAR_PATH_BLOCKS", length)
    whole = plan_motion(parse_file(path), machine, "linear")
    sink = MemorySink()
    stream_motion(ProgramChunks(path, chunk_bytes=300), machine, "linear", sink, window_blocks=25)
    joints, rows = sink.result()
    assert np.array_equal(joints, whole.joints) and np.array_equal(rows, whole.block)
    assert whole.joints.shape == uncut.joints.shape
    np.testing.assert_allclose(whole.joints, uncut.joints, rtol=0, atol=1e-9)


def test_a_path_far_from_its_start_needs_no_replanning_once_cut(monkeypatch):
    """The rows of a raster planned as the rest of a linear path 2^22 blocks long (``OffsetLinearPath``, as a
    streamed window inside one does) exceed a joint limit near their rests and need a re-planning round;
    the same rows at the start of a path do not (what the cut gives a long program)."""
    import cncmotion.interpolate.linear as linear
    from cncmotion.pipeline import plan_motion
    from cncmotion.streaming import OffsetLinearPath
    program = parse_text(raster(5, 1000), "raster.ngc")
    machine = load_machine("xyzbc-trt")
    near = plan_motion(program, machine, "linear")
    monkeypatch.setattr(linear, "build_linear", lambda keys, opts: OffsetLinearPath(keys, 2 ** 22))
    far = plan_motion(program, machine, "linear")
    assert near.stats["replans"] == 0
    assert far.stats["replans"] >= 1 and far.n_samples > near.n_samples


def test_a_slow_down_near_a_chains_end_is_measured_at_its_own_speed():
    """The speed around a violation is the chain's own: the step from a chain's last sample to the next
    chain's first (a jump of s back to 0) is no speed."""
    from cncmotion.timelaw.plan import _local_speed
    values = np.array([0.0, 0.01, 0.02, 0.03, 0.0, 0.01])           # two chains of s (mm), 1 ms apart
    counts = np.array([4, 2])
    speed = _local_speed(values, counts, np.array([0.03]), np.array([0]), 0.001)
    assert speed[0] == pytest.approx(10.0)
