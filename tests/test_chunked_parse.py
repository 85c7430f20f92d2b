"""A program read a chunk of lines at a time (``gcode.ProgramChunks``) is ``parse_file``'s, row for row: the
modal state (units, distance modes, plane, feed and its mode, motion, path control, spindle, tool, the end
point) carried across chunk boundaries; errors at the same line and column; o-word programs held whole."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cncmotion.errors import GCodeError
from cncmotion.gcode import ProgramChunks, parse_file

PLAIN = """(modal state that must cross chunk boundaries)
G21 G90 G17 G94
S8000 M3 T2 M6
G0 X1 Y2 Z3
G1 Z-1 F300
X5
G91 X0.5 Y0.25
X0.5
G90 G20 X1 Y1
G1 X1.5 F20
G21 G64 P0.02 Q0.01
X10 Y10
G2 X20 Y10 I5 J0
X30 R5
G3 X20 Y10 I-5 J0 F250
G18 G2 X25 Z-1 I2.5 K0
G17 G61
N100 G1 X0 Y0
/ X3 Y3
G64
G93 G1 X5 F10
X6 F12
G94 F400 X7 A10
M5
G4 P0.5
S1000 M4 X8
G0 Z5
M30
X99 (not run after M30)
"""


def columns(program):
    out = {}
    for f in dataclasses.fields(program):
        v = getattr(program, f.name)
        if isinstance(v, np.ndarray):
            out[f.name] = v
    return out


def concatenated(chunks):
    parts = list(chunks)
    cols = {}
    for name in columns(parts[0]):
        if name in ("m_block",):
            offsets = np.cumsum([0] + [p.n_blocks for p in parts[:-1]])
            cols[name] = np.concatenate([p.m_block + o for p, o in zip(parts, offsets)])
        else:
            cols[name] = np.concatenate([getattr(p, name) for p in parts])
    return cols, parts


@pytest.mark.parametrize("chunk_bytes", [1, 17, 64, 200, 1 << 20])
def test_chunked_parse_is_the_whole_parse(tmp_path, chunk_bytes):
    path = tmp_path / "plain.ngc"
    path.write_text(PLAIN * 3 if chunk_bytes == 0 else PLAIN.replace("M30\n", "") * 3 + "M30\n")
    whole = parse_file(path)
    src = ProgramChunks(path, chunk_bytes=chunk_bytes)
    cols, parts = concatenated(src.chunks())
    assert not src.stats["whole"]
    if chunk_bytes < 100:
        assert len(parts) > 10          # the boundaries fall everywhere
    for name, v in columns(whole).items():
        np.testing.assert_array_equal(cols[name], v, err_msg=name)
    assert {ax for p in parts for ax in p.axes_used} == set(whole.axes_used)


def test_chunked_rows_number_on_and_axis_first_lines_are_the_files(tmp_path):
    path = tmp_path / "p.ngc"
    path.write_text("G21 G90\nG0 X1\n" + "G1 X2 F100\n" * 20 + "G1 Y5\nM30\n")
    parts = list(ProgramChunks(path, chunk_bytes=40).chunks())
    first_y = [p.axis_first["y"] for p in parts if "y" in p.axis_first]
    assert first_y[0][0] == parse_file(path).axis_first["y"][0] == 23


@pytest.mark.parametrize("text,chunk_bytes", [
    ("G21\nG1 X1 F100\n" + "X2\n" * 40 + "G1 X3 Q7\n", 20),        # an interpreter fault in the last chunk
    ("G21\nG1 X1 F100\n" + "X2\n" * 40 + "G1 X$3\n", 20),          # a lexer fault in the last chunk
    ("G21\nG1 X1 F100\n" + "X2\n" * 40 + "G1 X3 M77\nX$3\n", 1000),  # an earlier interpreter fault wins
    ("G21\nG91\n" + "X2\n" * 40 + "G1 X3\n", 20),                  # no feed: G1's F was never given
])
def test_chunked_errors_are_the_whole_parses(tmp_path, text, chunk_bytes):
    path = tmp_path / "bad.ngc"
    path.write_text(text)
    with pytest.raises(GCodeError) as whole:
        parse_file(path)
    with pytest.raises(GCodeError) as chunked:
        ProgramChunks(path, chunk_bytes=chunk_bytes).validate()
    assert str(chunked.value) == str(whole.value)


def test_feed_carried_from_an_earlier_chunk_is_no_fault(tmp_path):
    path = tmp_path / "p.ngc"
    path.write_text("G21 G1 X1 F100\n" + "X2\nX1\n" * 30 + "X1 Q7\n")    # fault on the last line only
    with pytest.raises(GCodeError) as chunked:
        ProgramChunks(path, chunk_bytes=16).validate()
    assert chunked.value.line == 62


def test_a_program_with_o_words_and_parameters_is_held_whole(tmp_path):
    path = tmp_path / "o.ngc"
    path.write_text("#1 = 2\nG21 G1 F100 X0\no100 repeat [3]\nG91 X#1\no100 endrepeat\nG90 X[#1 * 5]\nM30\n")
    src = ProgramChunks(path, chunk_bytes=8)
    cols, parts = concatenated(src.chunks())
    assert src.stats["whole"]
    for name, v in columns(parse_file(path)).items():
        np.testing.assert_array_equal(cols[name], v, err_msg=name)


def test_blocks_csv_written_a_chunk_at_a_time_is_the_whole_programs(tmp_path, monkeypatch):
    from cncmotion.cli import main
    from cncmotion.commands.blocks import block_arrays, csv_rows
    import cncmotion.gcode.chunks as chunks
    path = tmp_path / "plain.ngc"
    path.write_text(PLAIN.replace("M30\n", "") * 4 + "G43.4 H1\nX1\nG49\nX2\nM30\n")
    whole = parse_file(path)
    cols = block_arrays(whole)
    expected = (",".join(c[0] for c in cols) + "\n").encode("ascii") + csv_rows(cols, whole.n_blocks)
    monkeypatch.setattr(chunks, "DEFAULT_CHUNK_BYTES", 50)
    out = tmp_path / "blocks.csv"
    with pytest.raises(SystemExit) as done:
        main(["blocks", str(path), "-o", str(out)])
    assert done.value.code in (0, None)
    assert out.read_bytes() == expected


@pytest.mark.parametrize("text", ["%\nG21 G1 X1 F100\n" + "X2\nX1\n" * 30 + "%\nX9\n",      # a tape program
                                  "G21 G1 X1 F100\n" + "X2\nX1\n" * 30 + "%\nX9\n"])      # a '%' line later
def test_percent_lines_are_read_as_the_whole_parse_reads_them(tmp_path, text):
    path = tmp_path / "p.ngc"
    path.write_text(text)
    try:
        whole = parse_file(path)
    except GCodeError as exc:
        with pytest.raises(GCodeError) as chunked:
            ProgramChunks(path, chunk_bytes=16).validate()
        assert str(chunked.value) == str(exc)
        return
    cols, _ = concatenated(ProgramChunks(path, chunk_bytes=16).chunks())
    for name, v in columns(whole).items():
        np.testing.assert_array_equal(cols[name], v, err_msg=name)


@pytest.mark.parametrize("keep_bytes,reads", [(1 << 20, 1), (2000, 2), (0, 2)])
def test_chunks_kept_by_validate_are_the_chunks_read_again(tmp_path, monkeypatch, keep_bytes, reads):
    """``keep_bytes``: within the bound the chunks ``validate`` read are handed out by ``chunks()`` and the file is
    lexed once; over it (or 0) it is lexed again; the rows are the same either way, and a second ``chunks()``
    reads the file again."""
    from cncmotion.gcode import chunks as chunks_module
    path = tmp_path / "plain.ngc"
    path.write_text(PLAIN.replace("M30\n", "") * 20 + "M30\n")
    calls = []
    real = chunks_module.lex
    monkeypatch.setattr(chunks_module, "lex", lambda *a, **k: calls.append(1) or real(*a, **k))
    src = ProgramChunks(path, chunk_bytes=64, keep_bytes=keep_bytes)
    src.validate()
    per_read = len(calls)
    cols, parts = concatenated(src.chunks())
    assert len(calls) == reads * per_read and len(parts) > 10
    for name, v in columns(parse_file(path)).items():
        np.testing.assert_array_equal(cols[name], v, err_msg=name)
    again, _ = concatenated(src.chunks())
    assert len(calls) == (reads + 1) * per_read
    for name, v in cols.items():
        np.testing.assert_array_equal(again[name], v, err_msg=name)
