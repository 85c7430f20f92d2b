"""``cncmotion blocks --format csv``: the compiled row writer (programs of ``COMPILED_FROM_BLOCKS`` blocks or more)
writes the bytes of the cell-by-cell one (``repr`` of floats, empty NaN, ``str`` of integers, 0 / 1 flags,
texts)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion import synthetic
from cncmotion.cli import cli
from cncmotion.commands import blocks as blocks_command
from cncmotion.gcode import parse_file, parse_text
from cncmotion.machine import load_machine

from gcode_helpers import NCFILES, PROGRAMS


def both_writers(program, monkeypatch):
    cols = blocks_command.block_arrays(program)
    monkeypatch.setattr(blocks_command, "COMPILED_FROM_BLOCKS", 10 ** 12)
    by_cell = blocks_command.csv_rows(cols, program.n_blocks)
    monkeypatch.setattr(blocks_command, "COMPILED_FROM_BLOCKS", 0)
    compiled = blocks_command.csv_rows(cols, program.n_blocks)
    return by_cell, compiled


@pytest.mark.parametrize("name", ["square-ac.ngc", "thesis-table-3-1.ngc", "thesis-table-4-1.ngc",
                                  "impeller", "cam"])
def test_compiled_rows_are_the_cell_by_cell_rows(name, monkeypatch):
    if name == "impeller":
        path = NCFILES / "linuxcnc_impeller-7bl-xyzac.ngc"
        if not path.exists():
            pytest.skip("../shared/ncfiles is absent")
        program = parse_file(path)
    elif name == "cam":
        program = parse_text(synthetic.cam_block_text(load_machine("xyzac-trt"), 3, n_blocks=3000), "cam.ngc")
    else:
        program = parse_file(PROGRAMS / name)
    by_cell, compiled = both_writers(program, monkeypatch)
    assert compiled == by_cell
    assert by_cell.count(b"\n") == program.n_blocks
    if name == "square-ac.ngc":             # every kind of cell is there: texts, NaN feed, arcs, M codes, flags
        rows = by_cell.decode().splitlines()
        assert rows[0].split(",")[1] == "" and ",G93," in by_cell.decode() and "M30" in rows[-1]


def test_a_program_of_no_blocks_that_calls_a_subroutine_on_the_path(tmp_path):
    """The header of a program without blocks comes from a parse with the same options as the chunks' (a
    subroutine found only on --subroutine-path, which a parse without it refuses)."""
    subs = tmp_path / "subs"
    subs.mkdir()
    (subs / "nothing.ngc").write_text("o<nothing> sub\n#1 = 2\no<nothing> endsub\nM2\n")
    path = tmp_path / "calls.ngc"
    path.write_text("o<nothing> call\n")
    out = tmp_path / "calls.csv"
    result = CliRunner().invoke(cli, ["blocks", str(path), "--subroutine-path", str(subs), "-o", str(out)])
    assert result.exit_code == 0, result.output
    program = parse_file(path, subroutine_path=(str(subs),))
    assert program.n_blocks == 0
    assert out.read_bytes() == (",".join(c[0] for c in blocks_command.block_arrays(program)) + "\n").encode()


def test_a_long_program_through_the_command_line(tmp_path, monkeypatch):
    monkeypatch.setattr(blocks_command, "COMPILED_FROM_BLOCKS", 20_000)
    program_text = synthetic.cam_block_text(load_machine("xyzac-trt"), 5, n_blocks=25_000)
    path = tmp_path / "long.ngc"
    path.write_text(program_text)
    out = tmp_path / "long.csv"
    result = CliRunner().invoke(cli, ["blocks", str(path), "-o", str(out)])
    assert result.exit_code == 0, result.output
    program = parse_file(path)
    assert program.n_blocks >= blocks_command.COMPILED_FROM_BLOCKS
    cols = blocks_command.block_arrays(program)
    header = (",".join(c[0] for c in cols) + "\n").encode()
    rows = "".join(",".join(blocks_command._csv_cell(v) for v in row) + "\n"
                   for row in zip(*[c[1] for c in blocks_command.block_columns(program)])).encode()
    assert out.read_bytes() == header + rows
    x = np.array([float(r.split(b",")[2]) for r in rows.splitlines()])
    np.testing.assert_array_equal(x, program.end[:, 0])
