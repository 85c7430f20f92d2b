"""The executing interpreter: parameters, expressions, o-words, offsets, tool lengths, canned cycles.

Known answers by hand, and (where LinuxCNC's rs274 is installed) the same motion as ``rs274 -g``.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from cncmotion.errors import GCodeError
from cncmotion.gcode import ToolTable, parse_file, parse_text

from gcode_helpers import RS274, assert_error_at, assert_reads_as_rs274, assert_same_motions, program_motions, rs274_motions, run_rs274


def x_of(text, **kw):
    """X end points (program coordinates) of the moving blocks."""
    p = parse_text(text, "t.ngc", **kw)
    off = p.extra.get("work_offset")
    x = p.end[:, 0] - (off[:, 0] if off is not None else 0.0)
    return x[p.motion >= 0].tolist()


@pytest.mark.parametrize("expr, value", [
    ("1 + 2 * 3 ** 2", 19.0),         # ** before * before +
    ("2 ** 3 ** 2", 64.0),            # left to right, as LinuxCNC
    ("7 MOD 3", 1.0), ("-7 MOD 3", 2.0), ("7.5 MOD 2", 1.5),
    ("10 - 4 - 3", 3.0), ("12 / 3 / 2", 2.0),
    ("1 EQ 1.00001", 1.0), ("1 NE 1.001", 1.0), ("2 GT 1 AND 0", 0.0), ("0 OR 3 LT 4", 1.0),
    ("1 XOR 1", 0.0), ("1 + 1 EQ 2", 1.0),
    ("ATAN[1]/[-1]", 135.0), ("ABS[-2.5]", 2.5), ("ACOS[0]", 90.0), ("ASIN[1]", 90.0),
    ("COS[60]", 0.5), ("SIN[30]", 0.5), ("TAN[45]", 1.0), ("EXP[0]", 1.0), ("LN[1]", 0.0), ("SQRT[16]", 4.0),
    ("FIX[-1.5]", -2.0), ("FUP[-1.5]", -1.0), ("ROUND[2.5]", 3.0), ("ROUND[-2.5]", -3.0),
    ("-[2] * 3", -6.0), ("[1 + [2 * [3 + 4]]]", 15.0),
])
def test_expressions_follow_linuxcnc_precedence_and_functions(expr, value):
    assert x_of(f"G0 X[{expr}]\n") == [pytest.approx(value, abs=1e-12)]


def test_parameters_numbered_named_indirect_and_assignments_after_the_line():
    text = """#1 = 1
#1 = 2 G0 X#1
G0 X#1
#<len> = 3 #<_glob> = 4
G0 X[#<len> + #<_glob>]
#2 = 5
#[#2 + 1] = 7
G0 X##2
G0 X#6
G0 X[EXISTS[#<len>] + EXISTS[#<nope>] * 10]
#<a b> = 9
G0 X#<ab>
"""
    assert x_of(text) == [1.0, 2.0, 7.0, 0.0, 7.0, 1.0, 9.0]


def test_subroutines_arguments_locals_and_return_values():
    text = """o<add> sub
  #<sum> = [#1 + #2]
  G1 X#<sum> F100
  o<add> return [#<sum> * 2]
o<add> endsub
#1 = 100
o<add> call [1] [2]
G1 X#<_value>
G1 X#1
o10 sub
 G1 X#3
o10 endsub
o10 call [0] [0] [5]
"""
    assert x_of(text) == [3.0, 6.0, 100.0, 5.0]


def test_loops_break_continue_and_branches():
    text = """#1 = 0
o1 while [#1 LT 5]
  #1 = [#1 + 1]
  o2 if [#1 EQ 2]
    o1 continue
  o2 elseif [#1 EQ 4]
    o1 break
  o2 else
    G0 X#1
  o2 endif
o1 endwhile
#2 = 0
o3 do
  #2 = [#2 + 10]
  G0 X#2
o3 while [#2 LT 30]
o4 repeat [3]
  G0 X-1
o4 endrepeat
o5 repeat [0]
  G0 X-2
o5 endrepeat
"""
    assert x_of(text) == [1.0, 3.0, 10.0, 20.0, 30.0, -1.0, -1.0, -1.0]


def test_subroutine_file_on_the_subroutine_path(tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "square.ngc").write_text("o<square> sub\nG1 X#1 F100\nG1 Y#1\no<square> endsub\nM2\n")
    prog = tmp_path / "main.ngc"
    prog.write_text("o<square> call [4]\nM2\n")
    p = parse_file(prog, subroutine_path=[tmp_path / "lib"])
    moving = p.motion >= 0
    assert p.end[moving, :2].tolist() == [[4.0, 0.0], [4.0, 4.0]]
    assert p.line[moving].tolist() == [2, 3]  # lines of square.ngc
    assert p.extra["source_files"][int(p.extra["source_file"][0])].endswith("square.ngc")
    with pytest.raises(GCodeError) as info:
        parse_file(prog)
    assert (info.value.line, info.value.col) == (1, 1) and "o<square>" in str(info.value)


def test_a_loop_of_many_iterations_makes_columnar_rows():
    n = 100_000
    p = parse_text(f"G1 F100\n#1 = 0\no1 while [#1 LT {n}]\n  G1 X[#1 MOD 7] Y#1\n  #1 = [#1 + 1]\no1 endwhile\nM2\n")
    assert p.n_blocks == n + 2 and p.end.dtype == np.float64 and p.end.shape == (n + 2, 6)
    assert p.end[-2, 1] == n - 1 and p.end[-2, 0] == (n - 1) % 7
    assert np.all(p.line[1:-1] == 4)


def test_the_executed_line_bound_refuses_an_endless_loop_at_its_line():
    with pytest.raises(GCodeError) as info:
        parse_text("G0 X0\no1 while [1]\n  #1 = [#1 + 1]\no1 endwhile\n", "t.ngc", max_executed_lines=1000)
    e = info.value
    assert e.line in (2, 3, 4) and "more than 1000 lines" in str(e)


def test_debug_print_and_msg_go_to_the_log(caplog):
    with caplog.at_level(logging.INFO, logger="cncmotion.gcode"):
        parse_text("#1 = 2.5\n#<r> = 3\n(DEBUG, one=#1 r=#<r> none=#<nope>)\n(MSG, hello)\n(PRINT, p=#1)\nG0 X1\n")
    text = caplog.text
    assert "DEBUG, one=2.500000 r=3.000000 none=######" in text
    assert "MSG, hello" in text and "PRINT, p=2.500000" in text


def test_offsets_tool_length_and_stored_positions():
    tools = ToolTable({1: {"z": 10.0}, 2: {"z": 25.0}})
    p = parse_text("""G10 L2 P1 X100 Y50
G0 X0 Y0 Z0
G43 H1 G0 Z5
G92 X10
G0 X10
G92.1
G53 G0 Z0
G49 G0 Z1
G55 G0 X1
M2
""", "t.ngc", tool_table=tools)
    prog = p.end - p.extra["work_offset"]
    assert p.line.tolist() == [2, 3, 5, 7, 8, 9, 10]  # (G10, G92, G92.1 make no block)
    assert prog[0, :3].tolist() == [0, 0, 0] and p.end[0, :2].tolist() == [100, 50]
    assert prog[1, 2] == 5 and p.extra["tool_length_mm"][1] == 10
    assert p.end[2, 0] == 100 and prog[2, 0] == 10  # G92 X10 at machine X100: program X10 is machine 100
    assert p.end[3, 2] == -10  # G53 Z0 with a 10 mm tool: the tip is 10 below the machine zero
    assert prog[4, 2] == 1 and p.extra["tool_length_mm"][4] == 0
    assert p.end[5, 0] == 1  # G55 is all zero


def test_g43_1_z_is_the_tool_length_not_a_move(tmp_path):
    text = "G21 G17 F100\nG1 X0\nG43.1 Z2\nG1 X1\nM2\n"
    p = parse_text(text, "t.ngc")
    assert p.end[p.motion >= 0][:, 2].tolist() == [0.0, -2.0]  # nothing moves: the next block is at program Z -2
    if RS274 is not None:
        assert_reads_as_rs274(text, tmp_path / "g43_1.ngc")


def test_path_control_columns():
    p = parse_text("G0 X1\nG64 P0.1 G0 X2\nG64 G0 X3\nG64 P0.2 Q0.05 G0 X4\nG61 G0 X5\nG61.1 G0 X6\n"
                   "G20 G64 P0.01 G0 X1\n")
    assert p.path_mode.tolist() == [640, 640, 640, 640, 610, 611, 640]
    tol, naive = p.path_tolerance_mm, p.path_naive_tolerance_mm
    assert math.isnan(tol[0]) and tol[1] == 0.1 and naive[1] == 0.1 and math.isnan(tol[2])
    assert tol[3] == 0.2 and naive[3] == 0.05 and math.isnan(tol[4]) and math.isnan(naive[5])
    assert tol[6] == pytest.approx(0.254) and naive[6] == pytest.approx(0.254)


def test_work_offsets_at_the_start():
    p = parse_text("G55 G0 X1\n", "t.ngc", work_offsets={2: (10, 20, 0, 0, 0, 0)})
    assert p.end[0, :2].tolist() == [11, 0]  # Y stays where the machine is: program Y -20
    assert (p.end[0] - p.extra["work_offset"][0])[:2].tolist() == [1, -20]


@pytest.mark.parametrize("text, line, col, fragment", [
    ("G0 X1\nG1 X[1 + ]\n", 2, 10, "a value was expected"),
    ("#1 = [2 MOD 0]\n", 1, 9, "MOD by zero"),
    ("G0 X#6000\n", 1, 5, "parameter #6000 does not exist"),
    ("o1 sub\no1 endsub\no1 sub\no1 endsub\no2 call\n", 5, 1, "call of o2"),
    ("o1 while [1]\no2 endwhile\n", 2, 1, "o2 endwhile without a matching o2 while"),
    ("o1 if [1]\no1 else\no1 else\no1 endif\n", 3, 1, "after o1 else"),
    ("o1 break\n", 1, 1, "outside a loop"),
    ("G0 X1\nG0 X1 Y2 @1\n", 2, 10, "polar words @ ^ and X / Y"),
    ("G38.2 Z-1\n", 1, 1, "G38.2 with a zero feed rate"),
    ("G17\nF100\nG5.1 X1 Y1 I1\n", 3, 1, "G5.1 without both I and J"),
    ("G18\nF100\nG5.1 X1 Z1 I1 J1\n", 3, 1, "outside the XY plane"),
    ("G17\nF100\nG5.1 X1 Y1 Z1 I1 J1\n", 3, 12, "splines move in X and Y only"),
    ("G17\nG5.1 X1 Y1 I1 J1\n", 2, 1, "zero feed rate"),
    ("G17\nF100\nG5 X1 Y1 I1 P1 Q1\n", 3, 10, "only one of I and J"),
    ("G17\nF100\nG5.2 X1 Y1 P1\n", 3, 1, "G5.2 / G5.3 are not implemented"),
])
def test_new_errors_name_file_line_column(text, line, col, fragment):
    assert_error_at(text, line, col, fragment)


def test_an_interpreter_error_earlier_in_execution_comes_first():
    with pytest.raises(GCodeError) as info:
        parse_text("G0 X1\nM123\n#1 = [1/0]\n", "t.ngc")
    assert info.value.line == 2 and "M123" in str(info.value)


COVER = """G21 G90 G17 G94 F300
#<depth> = -2
G10 L2 P2 X10 Y5
G55 G0 X0 Y0 Z10
G43 H1 Z8
G98 G81 X1 Y1 Z#<depth> R2
X3
G99 G83 X5 Y1 Z-3 R1 Q1.1
G73 X6 Y1 Z-3 R1 Q0.7
G82 X7 P0.5 Z-1 R1
G85 X8 Z-1 R1
G89 X9 P0.2 Z-1 R2
G80
G92 X0 Y0
G1 X5 Y5
G2 X10 Y0 I5 J0
G92.1
G28.1
G0 X1 Y1 Z3
G28 Z5
G30
G53 G0 Z0
G49
G54 G91 G0 X1 Y1
G90
o100 sub
  G1 X[#1 * COS[#2]] Y[#1 * SIN[#2]]
o100 endsub
#3 = 0
o101 while [#3 LT 360]
  o100 call [10] [#3]
  #3 = [#3 + 45]
o101 endwhile
G0 @5 ^30
G91 G0 ^60
G90 G7 G0 X10
G8 G0 X10
M2
"""


@pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")
def test_offsets_cycles_subs_and_polar_match_rs274(tmp_path):
    path = tmp_path / "cover.ngc"
    path.write_text(COVER)
    table = tmp_path / "tool.tbl"
    # rs274 standalone reads LinuxCNC's sample table, in inches (T1 Z 0.511 in)
    table.write_text("T1 P1 D0.125000 Z+0.511000 ;1/8 end mill\n")
    calls, messages = run_rs274(path)
    assert any(name == "PROGRAM_END" for name, _ in calls), messages
    prog = parse_file(path, tool_table=ToolTable.read(table, mm_per_unit=25.4))
    ours = program_motions(prog)
    assert_same_motions(ours, rs274_motions(calls))
    assert len(ours) > 60


def test_errors_come_in_line_order_across_the_lexer_and_the_interpreter():
    with pytest.raises(GCodeError) as info:
        parse_text("G0 X1\nM123\nG1 X2 F1\nG1 X3\nG1 X4\nG1 X5\nG1 E7\n", "t.ngc")
    assert info.value.line == 2 and "M123" in str(info.value)
    with pytest.raises(GCodeError) as info:
        parse_text("G0 X1\nG1 X2 F1\nG1 E7\n", "t.ngc")
    assert (info.value.line, info.value.col) == (3, 4)


def test_an_axis_the_machine_lacks_is_refused_at_its_first_word():
    from cncmotion.machine import load_machine
    machine = load_machine("xyzbc-trt")
    p = parse_text("G0 X1\nG1 Y2 F100\n#1 = 5\nG1 X3 A#1\n", "t.ngc")
    with pytest.raises(GCodeError) as info:
        p.check_axes(machine.program_axes, machine.name)
    e = info.value
    assert (e.line, e.col) == (4, 7) and "A word for an axis xyzbc-trt does not have" in str(e)
    parse_text("G0 X1 B2 C3\n").check_axes(machine.program_axes)  # its own axes pass


BOATS = "/usr/share/doc/linuxcnc/examples/sample-configs/sim/gmoccapy/non_trivial_kinematics/table-rotary-tilting/" \
    "examples/boat-{}.ngc"


@pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")
@pytest.mark.parametrize("kins", ["xyzbc", "xyzac"])
def test_boat_demos_read_on_the_shipped_machines_as_rs274_moves(kins):
    from pathlib import Path

    from cncmotion.gcode import program_options
    from cncmotion.machine import load_machine
    path = Path(BOATS.format(kins))
    if not path.exists():
        pytest.skip("linuxcnc-uspace's boat demos are absent")
    machine = load_machine(f"{kins}-trt")
    prog = parse_file(path, **program_options(machine))  # G43 H1 from the shipped sims' tool table
    prog.check_axes(machine.program_axes, machine.name)
    assert "tool_length_mm" not in prog.extra  # (T1 of the sims has length 0: no other length was in effect)
    calls, messages = run_rs274(path)
    assert any(name == "PROGRAM_END" for name, _ in calls), messages
    ours = program_motions(prog)
    assert_same_motions(ours, rs274_motions(calls))
    assert len(ours) > 1800


def test_start_offsets_of_g54_apply_from_the_first_block():
    p = parse_text("#1 = 1\nG0 X#1\n", "t.ngc", work_offsets={1: (10, 0, 0, 0, 0, 0)})
    assert p.end[0, 0] == 11 and p.extra["work_offset"][0, 0] == 10


def test_machine_yaml_program_keys_reach_the_interpreter(tmp_path):
    import yaml

    from cncmotion.gcode import program_options
    from cncmotion.machine import load_machine
    from cncmotion.machine.loader import resolve_machine_path
    doc = yaml.safe_load(resolve_machine_path("xyzac-trt").read_text())
    (tmp_path / "subs").mkdir()
    (tmp_path / "subs" / "lift.ngc").write_text("o<lift> sub\nG0 Z#1\no<lift> endsub\n")
    (tmp_path / "tools.tbl").write_text("T7 P1 Z12.5 D6 ;a 12.5 mm tool\n")
    doc["program"].update({"tool_table": "tools.tbl", "subroutine_path": ["subs"],
                           "work_offsets": {"G55": [1, 2, 3, 0, 0, 0]}, "max_executed_lines": 50})
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(doc))
    machine = load_machine(tmp_path / "m.yaml")
    options = program_options(machine)
    p = parse_text("G55\nT7 M6 G43\no<lift> call [4]\nM2\n", "t.ngc", **options)
    moving = p.motion >= 0
    assert p.end[moving][0].tolist() == [0, 0, 7, 0, 0, 0]  # program Z4 + G55's 3
    assert p.extra["tool_length_mm"][moving][0] == 12.5
    with pytest.raises(GCodeError) as info:
        parse_text("o1 while [1]\no1 endwhile\n", "t.ngc", **options)
    assert "more than 50 lines" in str(info.value)
    doc["program"]["work_offsets"] = {"G60": [0] * 6}
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(doc))
    from cncmotion.errors import MachineError
    with pytest.raises(MachineError) as info:
        load_machine(tmp_path / "bad.yaml")
    assert "program.work_offsets.G60" in str(info.value)


def test_a_linuxcnc_var_file_sets_offsets_and_stored_positions(tmp_path):
    from cncmotion.gcode import read_var_file
    var = tmp_path / "linuxcnc.var"
    var.write_text("5161\t1.000000\n5162\t2.000000\n5163\t3.000000\n5220\t2.000000\n5241\t10.000000\n")
    p = parse_text("G0 X1\nG28\n", "t.ngc", parameters=read_var_file(var))
    assert p.end[0, 0] == 11  # G55 (#5220 = 2) with X10
    assert p.end[-1, :3].tolist() == [1, 2, 3]  # G28's stored machine position
    var.write_text("5221 x\n")
    with pytest.raises(GCodeError) as info:
        read_var_file(var)
    assert info.value.line == 1


def test_g43_without_z_moves_nothing_also_after_a_tool_change():
    """LinuxCNC: a G43 without Z shifts the program Z by the change of length and moves nothing.  In a block
    with M6, standalone rs274 instead re-synchronizes to the last Z it printed (its stub canon); cncmotion
    follows the controller (tests/test_gcode_linuxcnc_set.py's STANDALONE_RS274_DIFFERS)."""
    tools = ToolTable({1: {"z": 12.9794}, 2: {"z": 2.54}})
    p = parse_text("G53 G0 Z0\nG43 H1\nG0 X1\nT1 M6 G43 H2\nG0 X2\nM2\n", "t.ngc", tool_table=tools)
    moving = p.motion >= 0
    z = p.end[moving, 2]
    length = p.extra["tool_length_mm"][moving]
    assert z.tolist() == pytest.approx([0.0, -12.9794, -2.54])
    assert (z + length).tolist() == pytest.approx([0.0, 0.0, 0.0])  # the machine's Z never moves


def test_hostile_values_are_bounded():
    assert x_of("#1 = 1\nG0 X[" + "+".join(["#1"] * 1300) + "]\n") == [1300.0]  # no deep recursion
    for text in ("G0 X[" + "-" * 3000 + "1]\n", "G0 X" + "[" * 2000 + "1" + "]" * 2000 + "\n", "G0 X" + "#" * 3000 + "1\n"):
        with pytest.raises(GCodeError) as info:
            parse_text(text, "t.ngc")
        assert "nested more than 100 deep" in str(info.value)


@pytest.mark.parametrize("line", ["G0 X1 (a (b) Y2", "G0 X1 (open", "G0 X1 (a (b", "O100 (a (b)", "(a)(b (c))"])
def test_comment_faults_read_the_same_on_both_paths(line):
    """One comment scanner (strict.comment_end): the vectorized reader and the executing interpreter (a
    parameter on the line before sends the program there) report a bad comment at the same place."""
    faults = []
    for head in ("G0 X0\n", "#1 = 1\n"):
        with pytest.raises(GCodeError) as info:
            parse_text(head + line + "\n", "t.ngc")
        e = info.value
        faults.append((e.line, e.col, e.what))
    assert faults[0] == faults[1] and faults[0][0] == 2, faults
