"""``cncmotion blocks``: CSV and JSON listings, errors on stderr with no output file."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import cli, main
from cncmotion.gcode import parse_file

from gcode_helpers import NCFILES, PROGRAMS

SQUARE = PROGRAMS / "square-ac.ngc"


def test_csv_to_stdout_has_the_issue_columns():
    result = CliRunner().invoke(cli, ["blocks", str(SQUARE), "--format", "csv"])
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(io.StringIO(result.output)))
    header = result.output.splitlines()[0].split(",")
    assert header[:10] == ["line", "motion", "x", "y", "z", "a", "c", "feed", "feed_mode", "tcp"]
    prog = parse_file(SQUARE)
    assert len(rows) == prog.n_blocks
    assert [int(r["line"]) for r in rows] == prog.line.tolist()
    assert {r["motion"] for r in rows} == {"", "G0", "G1", "G2", "G3"}
    np.testing.assert_array_equal([float(r["c"]) for r in rows], prog.end[:, 5])
    assert {r["feed_mode"] for r in rows} == {"G93", "G94"}
    assert rows[0]["tcp"] == "0" and rows[1]["tcp"] == "1" and rows[-1]["tcp"] == "0"
    arc = next(r for r in rows if r["motion"] == "G3")
    assert arc["arc_cx"] != "" and arc["arc_turns"] == "1"
    assert any(r["dwell_s"] == "0.5" for r in rows)
    assert rows[-1]["m_codes"] == "M30" and rows[-1]["stop"] == "1"


def test_json_to_file_same_data(tmp_path):
    out = tmp_path / "blocks.json"
    result = CliRunner().invoke(cli, ["blocks", str(SQUARE), "--format", "json", "-o", str(out)])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    prog = parse_file(SQUARE)
    assert doc["axes"] == ["x", "y", "z", "a", "c"]
    assert len(doc["blocks"]) == prog.n_blocks
    assert doc["columns"][:3] == ["line", "motion", "x"]
    first = doc["blocks"][0]
    assert first["feed"] is None and first["motion"] == ""
    assert [b["z"] for b in doc["blocks"]] == prog.end[:, 2].tolist()


def test_real_5axis_program_lists_every_block():
    path = NCFILES / "linuxcnc_impeller-7bl-xyzac.ngc"
    if not path.exists():
        pytest.skip("../shared/ncfiles is absent")
    result = CliRunner().invoke(cli, ["blocks", str(path)])
    assert result.exit_code == 0
    lines = result.output.splitlines()
    assert len(lines) == 1 + 4498
    assert lines[0].startswith("line,motion,x,y,z,a,c,feed,feed_mode,tcp")
    assert "G93" in lines[10] and ",1," in lines[10]


def test_error_goes_to_stderr_and_no_file_is_created(tmp_path, capsys):
    bad = tmp_path / "bad.ngc"
    bad.write_text("G0 X1\nG1 Y2 Y3 F100\n")
    out = tmp_path / "out.csv"
    with pytest.raises(SystemExit) as info:
        main(["blocks", str(bad), "-o", str(out)])
    assert info.value.code == 1
    err = capsys.readouterr().err
    assert f"{bad}:2:7: error: Y word appears twice" in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [bad]  # no temporary file left either


def test_existing_output_is_untouched_on_error(tmp_path, capsys):
    bad = tmp_path / "bad.ngc"
    bad.write_text("#1=[5\n")
    out = tmp_path / "out.csv"
    out.write_text("previous\n")
    with pytest.raises(SystemExit):
        main(["blocks", str(bad), "-o", str(out), "--format", "json"])
    assert out.read_text() == "previous\n"
    assert "'[' is not closed" in capsys.readouterr().err


def test_missing_program_exits_non_zero(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["blocks", str(tmp_path / "none.ngc")])
    assert info.value.code == 1
    assert "cannot read the program" in capsys.readouterr().err


def test_block_delete_switch(tmp_path):
    prog = tmp_path / "bd.ngc"
    prog.write_text("G0 X1\n/G0 X2\n")
    on = CliRunner().invoke(cli, ["blocks", str(prog), "--block-delete"])
    off = CliRunner().invoke(cli, ["blocks", str(prog)])
    assert len(on.output.splitlines()) == 2 and len(off.output.splitlines()) == 3
