"""Streaming conversion (cncmotion.streaming, convert's default): windows of blocks cut where the machine rests
give the whole program's samples byte for byte (the pinned hashes of test_stream_hashes.py), written through
the same atomic writers; ``convert A B -j N -o DIR`` converts each program in a process of its own."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from cncmotion.cli import main
from cncmotion.gcode import parse_file, parse_text
from cncmotion.machine import load_machine
from cncmotion.streaming import MemorySink, SpooledStream, stream_motion

from test_stream_hashes import AS_WRITTEN, STREAMS, PROGRAMS, case_id, program as pinned_program

# the pinned streams of the programs as written: the shipped ones and LinuxCNC's impeller
CASES = [c for c in STREAMS if c[5] == AS_WRITTEN and c[0] != "impeller"]
IMPELLER_CASES = [c for c in STREAMS if c[5] == AS_WRITTEN and c[0] == "impeller"]

ROOT = Path(__file__).resolve().parents[1]


def streamed_digest(program, machine, interpolator, options, corner_deg, window_blocks):
    sink = MemorySink()
    summary = stream_motion(program, machine, interpolator, sink, dict(options), corner_deg=corner_deg,
                            window_blocks=window_blocks)
    joints, rows = sink.result()
    assert joints.shape[0] == summary.n_samples
    return summary, hashlib.sha256(joints.tobytes() + rows.tobytes()).hexdigest()


@pytest.mark.parametrize("name,machine,interpolator,options,corner_deg,how,samples,digest", CASES,
                         ids=[case_id(*c) for c in CASES])
def test_windows_of_one_block_give_the_pinned_streams(name, machine, interpolator, options, corner_deg, how,
                                                       samples, digest):
    """Windows as small as they go (one block: every window is cut at the first rest it holds) change no byte."""
    summary, got = streamed_digest(pinned_program(name, False), load_machine(machine), interpolator, options,
                                   corner_deg, 1)
    assert summary.n_samples == samples
    assert got == digest


def test_the_pinned_programs_are_cut_into_several_windows():
    """The identity above is not the trivial one of a single window: square-ac (24 chains) is cut 14 times by
    biarc (its runs end at the rests) and at its dwell and M-codes by linear (one path, cut inside)."""
    program = parse_file(PROGRAMS / "square-ac.ngc")
    machine = load_machine("xyzac-trt")
    for interpolator in ("biarc", "linear"):
        summary = stream_motion(program, machine, interpolator, MemorySink(), window_blocks=1)
        assert summary.stats["windows"] > 1, interpolator
        assert summary.stats["chains"] == 24


@pytest.mark.parametrize("name,machine,interpolator,options,corner_deg,how,samples,digest", IMPELLER_CASES,
                         ids=[case_id(*c) for c in IMPELLER_CASES])
def test_impeller_streamed_in_windows_keeps_its_hash(name, machine, interpolator, options, corner_deg, how,
                                                     samples, digest):
    summary, got = streamed_digest(pinned_program(name, False), load_machine(machine), interpolator, options,
                                   corner_deg, 400)
    assert (summary.n_samples, got) == (samples, digest)


def test_spool_rewinds_what_a_window_wrote(tmp_path):
    machine = load_machine("xyzac-trt")
    spool = SpooledStream(machine, directory=str(tmp_path))
    first = np.arange(10.0).reshape(2, 5)
    spool.write(first, np.zeros(2, np.int32))
    mark = spool.mark()
    spool.write(first + 100.0, np.zeros(2, np.int32))
    spool.rewind(mark)
    spool.write(first + 7.0, np.zeros(2, np.int32))
    assert spool.rows == 4
    from cncmotion.emit import StreamMeta, read_stream
    meta = StreamMeta(machine=machine.name, program="p", period_s=machine.period_s, joint_names=machine.joint_names,
                      units=machine.output_units)
    out = tmp_path / "s.npy"
    spool.write_to(out, "npy", meta)
    spool.close()
    from cncmotion.fileio import commit_outputs
    commit_outputs()
    back = read_stream(out)
    assert np.array_equal(back.values, machine.joints_to_output(np.vstack((first, first + 7.0))))
    assert np.array_equal(back.t_s, np.arange(4) * machine.period_s)
    assert list(tmp_path.iterdir()) == [out, Path(str(out) + ".json")] or sorted(tmp_path.iterdir()) == sorted(
        [out, Path(str(out) + ".json")])


def cli(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    return exc.value.code, capsys.readouterr().err


@pytest.mark.parametrize("fmt", ["halstreamer", "csv", "npy", "npz"])
def test_streamed_convert_writes_the_whole_plans_file(tmp_path, capsys, fmt):
    """The streamed file (windows of 2 blocks) is byte-identical to the one of a single window (the default
    window holds the whole of square-ac, so it is the whole program's plan), sidecar included, and ``--report``
    (which measures the spooled samples a chunk at a time) writes the same file."""
    part = PROGRAMS / "square-ac.ngc"
    streamed, whole = tmp_path / "streamed.out", tmp_path / "whole.out"
    base = ["convert", part, "-m", "xyzac-trt", "-i", "biarc", "-f", fmt, "-q"]
    assert cli(base + ["-o", streamed, "--window-blocks", "2"], capsys)[0] == 0
    assert cli(base + ["-o", whole, "--report", tmp_path / "r.json", "--window-blocks", "100000"], capsys)[0] == 0
    assert streamed.read_bytes() == whole.read_bytes()
    if fmt in ("csv", "npy"):
        a = json.loads(Path(str(streamed) + ".json").read_text())
        b = json.loads(Path(str(whole) + ".json").read_text())
        assert a.pop("file") != b.pop("file")
        assert a == b


BAD = "G21 G90 G94\nG1 X10 F600\nG1 X20 Q5\nM30\n"


def test_batch_converts_each_program_alone_and_exits_with_the_worst(tmp_path, capsys):
    good = tmp_path / "good.ngc"
    good.write_text((PROGRAMS / "square-ac.ngc").read_text())
    bad = tmp_path / "bad.ngc"
    bad.write_text(BAD)
    out = tmp_path / "out"
    out.mkdir()
    code, err = cli(["convert", good, bad, "-m", "xyzac-trt", "-o", out, "-j", "2"], capsys)
    assert code == 1                                            # the bad program's, worse than 0
    assert f"{bad}:3:" in err                                   # its error names file and line
    samples = next(c[6] for c in CASES if c[0] == "square-ac.ngc" and c[2] == "linear")   # its pinned count
    assert f"cncmotion: {good}: {samples} samples" in err      # the good one's summary names it
    assert sorted(p.name for p in out.iterdir()) == ["good.txt"]     # nothing of the bad one
    single = tmp_path / "single.txt"
    assert cli(["convert", good, "-m", "xyzac-trt", "-o", single, "-q"], capsys)[0] == 0
    assert (out / "good.txt").read_bytes() == single.read_bytes()


def test_batch_refuses_what_it_cannot_name(tmp_path, capsys):
    a = tmp_path / "a" / "part.ngc"
    b = tmp_path / "b" / "part.ngc"
    for p in (a, b):
        p.parent.mkdir()
        p.write_text(BAD)
    code, err = cli(["convert", a, b, "-m", "xyzac-trt", "-o", tmp_path], capsys)
    assert code == 2 and "part.txt" in err
    code, err = cli(["convert", a, "-m", "xyzac-trt", "-j", "2", "-o", tmp_path / "missing"], capsys)
    assert code == 2 and "existing directory" in err


@pytest.mark.parametrize("mode", ["G61.1", "G64"])
def test_a_long_program_is_planned_in_bounded_windows(mode):
    """A raster of 120 rows of 5 collinear blocks: under G61.1 each block end an exact stop, under G64 (blended
    corners) each row left by a retract, a rapid back and a plunge, where the machine rests.  Every window holds
    about window_blocks blocks, whatever the program's length, and the samples equal the whole program's."""
    from cncmotion.pipeline import plan_motion
    lines = [f"G21 G90 G94 {mode}", "G0 X0 Y0 Z5", "G1 Z0 F600", "F3000"]
    for r in range(120):
        if r:
            lines += ["G0 Z0.5", f"G0 X0 Y{0.5 * r:.1f}", "G1 Z0 F600", "F3000"]
        lines += [f"X{2 * k}" for k in range(1, 6)]
    lines += ["G0 Z5", "M30"]
    program = parse_text("\n".join(lines) + "\n", "raster.ngc")
    machine = load_machine("xyzbc-trt")
    sink = MemorySink()
    summary = stream_motion(program, machine, "linear", sink, window_blocks=50)
    traj = plan_motion(program, machine, "linear")
    joints, rows = sink.result()
    assert np.array_equal(joints, traj.joints) and np.array_equal(rows, traj.block)
    assert summary.stats["windows"] >= 15
    assert summary.stats["window_blocks_max"] <= 50


def test_no_cut_where_a_slow_down_window_crossed_between_chains():
    """A re-planning slow-down that reached from one chain into the next couples them: the window is not cut
    between them (the last other chain start is taken, or none)."""
    from types import SimpleNamespace
    from cncmotion.streaming import _Streamer
    chain_start = np.array([True, False, True, False, True, True])          # chains begin at blocks 0, 2, 4, 5
    me = SimpleNamespace(_may_begin=lambda a, b: np.ones(b - a, dtype=bool), forbidden=set())
    law = SimpleNamespace(chain_start=chain_start, spill=np.zeros((0, 3), dtype=np.int64))
    assert _Streamer._cut(me, 0, 6, law) == 5
    law.spill = np.array([[2, 3, 0]])          # a window from chain 2 (block 4) reached chain 3 (block 5)
    assert _Streamer._cut(me, 0, 6, law) == 4
    me.forbidden = {4}
    assert _Streamer._cut(me, 0, 6, law) == 2
    law.spill = np.array([[2, 3, 0], [0, 1, 0]])
    assert _Streamer._cut(me, 0, 6, law) is None


def test_block_tangents_in_chunks_are_the_whole_programs():
    """split_runs' tangents are found a chunk of blocks at a time (a 1 M-block program's temporary path was
    450 MB): the same values as in one piece, arcs and rapids included."""
    from cncmotion.blocks.segment import block_tangents, motion_blocks
    program = parse_file(PROGRAMS / "square-ac.ngc")
    blocks = motion_blocks(program, load_machine("xyzac-trt"))
    whole = block_tangents(blocks, chunk=10 ** 9)
    for chunk in (1, 2, 7):
        parts = block_tangents(blocks, chunk=chunk)
        assert all(np.array_equal(a, b) for a, b in zip(parts, whole))


def mixed_raster(rows: int) -> str:
    """Rows of short G1 blocks (some in G91, some arcs), a dwell, a tool change, a G64 P change and rapids
    between rows: modal state and rests on both sides of every chunk boundary."""
    lines = ["G21 G90 G94 G17", "S8000 M3", "G0 X0 Y0 Z5", "G1 Z0 F600"]
    for r in range(rows):
        y = 0.5 * r
        if r:
            lines += ["G0 Z0.5", f"G0 X0 Y{y:.1f}", "G1 Z0 F600"]
        lines += ["F2400", "G64 P0.01" if r % 2 else "G64 P0.05"]
        lines += [f"X{0.4 * k:.1f}" for k in range(1, 6)]
        lines += ["G91", "X0.3", "X0.3 Y0.01", "G90"]
        lines += [f"G2 X{2.6 + 0.4:.1f} Y{y:.2f} I0.2 J-0.005" if r % 3 == 0 else f"X3.0 Y{y:.2f}"]
        if r % 7 == 3:
            lines += ["G4 P0.1"]
        if r % 11 == 5:
            lines += ["T2 M6"]
    lines += ["G0 Z5", "M5", "M30"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("interpolator", ["linear", "biarc"])
def test_a_program_read_in_chunks_streams_the_whole_programs_samples(tmp_path, interpolator):
    """Chunks of a few hundred bytes of text (about 20 lines), windows of 30 blocks: the samples and their
    program rows are plan_motion's of the whole parse, and the buffer never held the whole program."""
    from cncmotion.gcode import ProgramChunks
    from cncmotion.pipeline import plan_motion
    path = tmp_path / "mixed.ngc"
    path.write_text(mixed_raster(60))
    machine = load_machine("xyzbc-trt")
    sink = MemorySink()
    src = ProgramChunks(path, chunk_bytes=300)
    summary = stream_motion(src, machine, interpolator, sink, window_blocks=30)
    traj = plan_motion(parse_file(path), machine, interpolator)
    joints, rows = sink.result()
    assert np.array_equal(joints, traj.joints) and np.array_equal(rows, traj.block)
    assert summary.stats["chunks"] > 20
    assert summary.stats["buffer_blocks_max"] < len(traj.block_feed) / 2


def test_a_parsed_program_handed_in_row_chunks_streams_the_pinned_samples():
    """A parsed Program handed on 2 rows at a time with windows of one block: the whole plan's samples."""
    case = next(c for c in CASES if c[0] == "thesis-table-4-1.ngc" and c[2] == "biarc")
    name, machine, interpolator, options, corner_deg, how, samples, _ = case
    from cncmotion.pipeline import plan_motion
    program, machine = pinned_program(name, False), load_machine(machine)
    sink = MemorySink()
    summary = stream_motion(program, machine, interpolator, sink, dict(options), corner_deg=corner_deg,
                            window_blocks=1, chunk_rows=2)
    traj = plan_motion(program, machine, interpolator, dict(options), corner_deg=corner_deg)
    joints, rows = sink.result()
    assert summary.n_samples == samples
    assert np.array_equal(joints, traj.joints) and np.array_equal(rows, traj.block)
    assert summary.stats["chunks"] > 4


def test_a_bad_last_line_leaves_no_output(tmp_path, capsys):
    """Every line is read before anything is planned: a fault on the last line of a program of many chunks
    names its file, line and column, and nothing is written."""
    path = tmp_path / "long.ngc"
    text = mixed_raster(40)
    path.write_text(text.replace("M30\n", "G1 X1 Q7\nM30\n"))
    out = tmp_path / "out.txt"
    code, err = cli(["convert", path, "-m", "xyzbc-trt", "-o", out], capsys)
    line = text.count("\n") - 1 + 1
    assert code == 1 and f"{path}:{line}:" in err
    assert not out.exists() and not list(tmp_path.glob("*.txt*"))
