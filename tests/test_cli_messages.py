"""Every failure of the CLI is one message line in its documented form with its documented exit status
(``cncmotion.errors``; README "Exit codes"); no traceback unless --debug."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from cncmotion.cli import main
from cncmotion.errors import LimitError, ResourceLimitError

ROOT = Path(__file__).resolve().parents[1]
GOOD = "G21 G90 G94\nG0 X5 Y5\nG1 X20 F600\nM2\n"
LOCATED = r"^{file}:{line}:{col}: error: [^\n]+$"


def cli(args, capsys):
    """(exit status, stdout, stderr) of ``cncmotion ARGS`` run through the console entry point."""
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def one_line(err: str) -> str:
    assert err.endswith("\n") and err.count("\n") == 1, f"not one message line: {err!r}"
    assert "Traceback" not in err
    return err[:-1]


@pytest.fixture()
def program(tmp_path):
    def write(text, name="part.ngc"):
        path = tmp_path / name
        path.write_text(text)
        return path
    return write


def test_a_program_error_is_file_line_col_error_expected(program, tmp_path, capsys):
    bad = program("G21\nG1 X1 Y2 Y3 F100\n")
    code, _, err = cli(["convert", bad, "-m", "xyzac-trt", "-o", tmp_path / "o.txt"], capsys)
    assert code == 1
    assert re.match(rf"^{re.escape(str(bad))}:2:\d+: error: Y word appears twice[^;]*; expected .+$", one_line(err))


def test_arc_turns_past_the_limit_are_refused_for_the_limit(program, tmp_path, capsys):
    code, _, err = cli(["convert", program("G21 G90\nG2 X10 Y0 I5 J0 P100000000 F600\nM2\n"), "-m", "xyzac-trt",
                        "-o", tmp_path / "o.txt"], capsys)
    assert code == 1
    assert "P1e+08 are more than a million turns; expected" in one_line(err)
    code, _, err = cli(["convert", program("G21 G90\nG2 X10 Y0 I5 J0 P2.5 F600\nM2\n"), "-m", "xyzac-trt",
                        "-o", tmp_path / "o.txt"], capsys)
    assert code == 1 and "P2.5 is not a whole number >= 1" in one_line(err)


def test_a_ragged_option_list_is_a_message_not_an_internal_error(program, tmp_path, capsys):
    code, _, err = cli(["convert", program(GOOD), "-m", "xyzac-trt", "-i", "biarc", "-o", tmp_path / "o.txt",
                        "-O", "biarc.angular_velocity_rad_s=[[1],[1,2]]"], capsys)
    assert code == 1
    assert one_line(err) == ("cncmotion: error: biarc option angular_velocity_rad_s must be a number > 0 or a list "
                             "of [wx, wy, wz] vectors, one per key (got [[1], [1, 2]])")
    assert not (tmp_path / "o.txt").exists()


def test_a_time_law_refusal_at_the_pole_reads_file_line_col_error_expected(program, tmp_path, capsys):
    """Ten short 5-axis blocks within 0.1 deg of xyzac-trt's pole: biarc's exact inverse kinematics cannot be
    followed there; the refusal is in the documented form, names the pole, and says what was expected."""
    blocks = "".join(f"G1 X{0.01 * k:.3f} Y{0.005 * k:.3f} A{-0.01 * k:.3f} C{0.02 * k:.3f}\n" for k in range(1, 11))
    path = program("G21 G90 G94\nF600\n" + blocks + "M2\n")
    code, _, err = cli(["convert", path, "-m", "xyzac-trt", "-i", "biarc", "-o", tmp_path / "o.txt"], capsys)
    line = one_line(err)
    assert code == 3
    assert re.match(rf"^{re.escape(str(path))}:\d+:1: error: .*pole of joint c.*; expected a joint path smooth "
                    rf"enough to follow within the machine's limits$", line), line
    assert not (tmp_path / "o.txt").exists()


def test_a_machine_error_is_file_key_path_what_got(program, tmp_path, capsys):
    text = (ROOT / "machines" / "xyzac-trt.yaml").read_text()
    assert "vmax_mm_s: 20," in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("vmax_mm_s: 20,", "vmax_mm_s: -5,", 1))
    code, _, err = cli(["convert", program(GOOD), "-m", bad, "-o", tmp_path / "o.txt"], capsys)
    assert code == 1
    assert one_line(err) == f"{bad}: joints.x.vmax_mm_s: must be > 0 (got -5)"


def test_a_joint_range_refusal_is_located_and_exits_3(program, tmp_path, capsys):
    path = program("G21 G90 G94\nG1 X2000 F6000\nM2\n")
    code, _, err = cli(["convert", path, "-m", "xyzac-trt", "-o", tmp_path / "o.txt", "-q"], capsys)
    assert code == 3
    line = one_line(err)
    assert re.match(LOCATED.format(file=re.escape(str(path)), line=2, col=1), line)
    assert "joint x would be 2000 mm" in line and line.endswith("; expected x within [-200, 200] mm")
    assert not (tmp_path / "o.txt").exists()


def test_no_motion_and_no_feed_are_located_input_errors(program, tmp_path, capsys):
    path = program("G21\nM2\n")
    code, _, err = cli(["convert", path, "-m", "xyzac-trt", "-o", tmp_path / "o.txt"], capsys)
    assert code == 1
    assert one_line(err) == f"{path}:1:1: error: the program has no motion; expected a block that moves an axis (G0 G1 G2 G3)"
    path = program("G21 G90\nG1 X1\nM2\n", "nofeed.ngc")
    for command in (["convert", path, "-m", "xyzac-trt", "-o", tmp_path / "o.txt"], ["compare", path, "-m", "xyzac-trt"]):
        code, _, err = cli(command, capsys)
        assert code == 1
        assert re.match(LOCATED.format(file=re.escape(str(path)), line=2, col=1) + r"", one_line(err))
        assert "; expected an F word" in err


@pytest.mark.parametrize("raised, code", [
    (LimitError("line 3: joint c exceeds its limits by a factor 2 however slowly the path is run"), 3),
    (ResourceLimitError("the motion would take 5e+06 samples", line=3, expected="at most 1e+06 (--max-samples)"), 3),
])
def test_planner_errors_name_the_file(program, tmp_path, capsys, monkeypatch, raised, code):
    """The time law's refusals knew only the line (``cncmotion: line 3: ...``): plan_motion names the file."""
    import cncmotion.pipeline

    def refuse(*args, **kwargs):
        raise raised
    monkeypatch.setattr(cncmotion.pipeline, "plan_time_law", refuse)
    path = program(GOOD)
    status, _, err = cli(["convert", path, "-m", "xyzac-trt", "-o", tmp_path / "o.txt"], capsys)
    assert status == code
    line = one_line(err)
    assert re.match(LOCATED.format(file=re.escape(str(path)), line=3, col=1), line)
    assert "line 3" not in line


def test_an_internal_error_is_one_line_and_debug_shows_the_traceback(program, tmp_path, capsys, monkeypatch):
    import cncmotion.pipeline

    def crash(*args, **kwargs):
        raise ZeroDivisionError("float division by zero\nsecond line")
    monkeypatch.setattr(cncmotion.pipeline, "plan_time_law", crash)
    args = ["convert", program(GOOD), "-m", "xyzac-trt", "-o", tmp_path / "o.txt"]
    code, _, err = cli(args, capsys)
    assert code == 70
    assert one_line(err) == ("cncmotion: error: internal error (ZeroDivisionError: float division by zero; second "
                             "line); rerun with --debug to see the traceback, and please report it")
    code, _, err = cli(["--debug"] + args, capsys)
    assert code == 70
    assert err.startswith("Traceback (most recent call last):") and "in crash" in err
    assert err.splitlines()[-1].startswith("cncmotion: error: internal error (ZeroDivisionError")


def test_out_of_memory_is_one_line(program, tmp_path, capsys, monkeypatch):
    import cncmotion.pipeline

    def exhaust(*args, **kwargs):
        raise MemoryError()
    monkeypatch.setattr(cncmotion.pipeline, "plan_time_law", exhaust)
    code, _, err = cli(["convert", program(GOOD), "-m", "xyzac-trt", "-o", tmp_path / "o.txt"], capsys)
    assert code == 70 and one_line(err).startswith("cncmotion: error: internal error: out of memory")


def test_an_os_error_reaching_the_cli_is_an_io_error(program, tmp_path, capsys, monkeypatch):
    import cncmotion.gcode

    def unreadable(path, **kwargs):
        raise PermissionError(13, "Permission denied", str(path))
    monkeypatch.setattr(cncmotion.gcode, "parse_file", unreadable)
    # (convert without --report reads the program a chunk at a time)
    monkeypatch.setattr(cncmotion.gcode.ProgramChunks, "validate", lambda self, *a: unreadable(self.filename))
    path = program(GOOD)
    code, _, err = cli(["convert", path, "-m", "xyzac-trt", "-o", tmp_path / "o.txt"], capsys)
    assert code == 4 and one_line(err) == f"cncmotion: error: {path}: Permission denied"


def test_usage_errors_are_one_line_and_exit_2(program, capsys):
    code, _, err = cli(["convert", program(GOOD)], capsys)
    assert code == 2
    assert one_line(err) == "cncmotion: error: Missing option '-m' / '--machine'. (see 'cncmotion convert --help')"
    code, _, err = cli(["frobnicate"], capsys)
    assert code == 2 and one_line(err).startswith("cncmotion: error: No such command 'frobnicate'")


def test_a_shipped_machine_copy_named_as_output_is_refused(program, tmp_path, capsys):
    machine = tmp_path / "m.yaml"
    shutil.copy(ROOT / "machines" / "xyzac-trt.yaml", machine)
    before = machine.read_bytes()
    code, _, err = cli(["convert", program(GOOD), "-m", machine, "-o", machine], capsys)
    assert code == 4 and "-o names the input" in one_line(err)
    assert machine.read_bytes() == before
