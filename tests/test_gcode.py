"""G-code parser: one test per feature and per error (line, column and message asserted)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cncmotion.errors import GCodeError
from cncmotion.gcode import TCP_CODES, parse_file, parse_text
from cncmotion.gcode.lexer import MAX_LINE_BYTES

from gcode_helpers import NCFILES, PROGRAMS


def err(text, filename="t.ngc", **kw):
    with pytest.raises(GCodeError) as info:
        parse_text(text, filename, **kw)
    return info.value


def check(text, line, col, *fragments):
    e = err(text)
    assert (e.line, e.col) == (line, col), str(e)
    for frag in fragments:
        assert frag in str(e), str(e)
    assert str(e).startswith(f"t.ngc:{line}:{col}: error: ")
    return e


# ---------------------------------------------------------------------------------------------- syntax

def test_words_lower_case_spaces_and_dot_numbers():
    p = parse_text("g1 x 1 0.5 Y-.5 z+2. a0. c .25 f 1 00\n")
    np.testing.assert_array_equal(p.end[0], [10.5, -0.5, 2.0, 0.0, 0.0, 0.25])
    assert p.feed[0] == 100.0 and p.motion[0] == 1
    assert p.axes_used == ("x", "y", "z", "a", "c")


def test_numbers_are_correctly_rounded_like_strtod():
    values = ["0.1", "123.456", "-71.841", "99999999.9999999", "0.000000001", "1234567890123456789.5",
              "3.14159265358979323846", ".3", "7."]
    text = "\n".join(f"G0 X{v}" for v in values) + "\n"
    p = parse_text(text)
    assert p.end[:, 0].tolist() == [float(v) for v in values]


def test_comments_percent_program_name_n_numbers_and_bom():
    text = ("\ufeff%\nO1234 (part name)\nN10 G21 G90 (units) ; trailing\n"
            "n20 g0 x1 (a) y2 ; (not a comment opener\n%\nthis text after the closing percent is ignored\n")
    p = parse_text(text)
    assert p.program_names == ("1234",)
    assert p.line.tolist() == [3, 4]
    np.testing.assert_array_equal(p.end[1, :2], [1, 2])


def test_text_program_name_and_comment_with_utf8():
    p = parse_text("O<square> (écrit à la main)\nG0 X1 (Ø 6 mm) ;µm\n")
    assert p.program_names == ("<square>",)
    assert p.n_blocks == 1


def test_modal_motion_applies_to_blocks_without_g_word():
    p = parse_text("G1 X1 F100\nY2\nZ3\nG0 X0\nY0\n")
    assert p.motion.tolist() == [1, 1, 1, 0, 0]
    np.testing.assert_array_equal(p.end[2, :3], [1, 2, 3])


def test_motion_word_without_axes_is_a_zero_length_move_as_in_rs274():
    p = parse_text("G1 X1 F100\nG1 F200\nS100\n")
    assert p.motion.tolist() == [1, 1, -1]
    np.testing.assert_array_equal(p.end[1], p.end[0])
    assert p.feed.tolist() == [100, 200, 200]


def test_inch_units_and_incremental_distance():
    p = parse_text("G20 G91 G0 X1 A10\nX1 A10\nG90 G21 X1\n")
    np.testing.assert_allclose(p.end[:, 0], [25.4, 50.8, 1.0])
    np.testing.assert_allclose(p.end[:, 3], [10, 20, 20])  # rotary axes are not scaled


def test_inch_feed_is_converted_at_the_move_as_rs274_reads_it():
    p = parse_text("G20 G1 X1 F10\nG21 G1 X2\n")
    assert p.feed.tolist() == [254.0, 10.0]


def test_rotary_values_past_360_are_kept():
    p = parse_text("G0 C-399.81 A725\n")
    assert p.end[0, 5] == -399.81 and p.end[0, 3] == 725


def test_inverse_time_feed_and_feed_reset_by_g94():
    p = parse_text("G1 X1 F300\nG93 G1 X2 F2\nG0 X3\nG1 X4 F4\nG94\nG1 X5 F500\n")
    assert p.feed_mode.tolist() == [94, 93, 93, 93, 94, 94]
    f = p.feed.tolist()
    assert f[0] == 300 and f[1] == 2 and math.isnan(f[2]) and f[3] == 4 and math.isnan(f[4]) and f[5] == 500


def test_dwell_stops_tool_change_spindle_and_m_events():
    p = parse_text("T2 M6\nS1200 M3 M8\nG4 P1.5\nM5\nM1\nM30\n")
    assert p.dwell_s.tolist() == [0, 0, 1.5, 0, 0, 0]
    assert p.tool_change.tolist() == [True, False, False, False, False, False]
    assert p.stop.tolist() == [False, False, False, False, True, True]
    assert p.spindle_dir.tolist() == [0, 1, 1, 0, 0, 0]
    assert p.tool.tolist() == [2] * 6
    assert p.spindle_rpm[1] == 1200
    assert p.m_block.tolist() == [0, 1, 1, 3, 4, 5]
    assert p.m_code.tolist() == [6, 3, 8, 5, 1, 30]
    assert p.m_codes_of_block(1).tolist() == [3, 8]


def test_program_ends_at_m30_like_linuxcnc():
    p = parse_text("G0 X1\nM30\nG0 X5\n")
    assert p.n_blocks == 2 and p.end[-1, 0] == 1


def test_tcp_switches_are_recorded_as_events():
    p = parse_text("G0 X1\nM428\nG0 X2\nG49\nG43.4 H1\nG0 X3\nM429\nG43.5\nG0 X4\n")
    names = [TCP_CODES[c] for c in p.tcp_code]
    assert names == ["", "M428", "", "G49", "G43.4", "", "M429", "G43.5", ""]
    assert p.tcp_state().tolist() == [False, True, True, False, True, True, False, True, True]
    assert p.tcp_state(on_codes=("M428",), off_codes=("M429",)).tolist() == \
        [False, True, True, True, True, True, False, False, False]
    assert p.tcp_state(on_codes=(), off_codes=(), initial=True).all()
    assert p.extra["tcp_h"][4] == 1
    with pytest.raises(ValueError):
        p.tcp_state(on_codes=("G43",))


def test_block_delete_is_kept_and_marked_or_dropped():
    text = "G0 X1\n/G0 X2\nG0 Y1\n"
    p = parse_text(text)
    assert p.block_delete.tolist() == [False, True, False] and p.end[2, 0] == 2
    q = parse_text(text, block_delete=True)
    assert q.n_blocks == 2 and q.end[1, 0] == 1


def test_accepted_codes_that_do_not_change_geometry():
    p = parse_text("G17 G40 G49 G54 G61 G80 G90 G90.1 G94 G97 G98\nG61.1\nG64 P0.02 Q0.01\nG64\nG92.1\n"
                   "M7\nM9\nM0\nM60\nG20 G64 P0.001\n")
    assert p.n_blocks == 10
    tol = p.path_tolerance_mm
    assert math.isnan(tol[0]) and math.isnan(tol[1]) and tol[2] == pytest.approx(0.02) and math.isnan(tol[3])
    assert tol[-1] == pytest.approx(0.0254)


# ---------------------------------------------------------------------------------------------- arcs

def test_arc_ijk_centre_turns_and_helix():
    p = parse_text("G0 X10 Y0 Z0\nG3 X-10 Y0 Z5 I-10 J0 P2 F100\n")
    np.testing.assert_allclose(p.arc_center[1], [0, 0, 0])
    assert p.arc_turns.tolist() == [0, 2] and p.motion[1] == 3
    assert np.isnan(p.arc_center[0]).all()


def test_arc_r_form_both_signs_match_rs274():
    # centres printed by rs274 -g for the same blocks: (0, 0), then (1, 1) for both G2 arcs
    p = parse_text("G0 X1\nG3 X0 Y1 R1 F1\nG2 X1 Y0 R-1\nG2 X0 Y1 R1\n")
    np.testing.assert_allclose(p.arc_center[1:, :2], [[0, 0], [1, 1], [1, 1]], atol=1e-12)


def test_arc_r_semicircle_slightly_short_radius_within_tolerance():
    # rs274 accepts R0.9988 for a 2 mm chord (tolerance 0.00127 mm) and uses the chord's midpoint
    p = parse_text("G0 X1\nG3 X-1 Y0 R0.9988 F1\n")
    np.testing.assert_allclose(p.arc_center[1, :2], [0, 0], atol=1e-12)


def test_arcs_in_g18_and_g19_and_absolute_centres():
    p = parse_text("G18 G0 X1\nG2 X-1 I-1 F1\nG19 G0 Y1 X0\nG2 Y-1 J-1\nG17 G90.1 G0 X5 Y0\nG3 X3 Y2 I3 J0\n")
    np.testing.assert_allclose(p.arc_center[1], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(p.arc_center[3], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(p.arc_center[5], [3, 0, 0], atol=1e-12)
    assert p.plane.tolist() == [18, 18, 19, 19, 17, 17]


def test_arc_radius_mismatch_refused_beyond_linuxcnc_tolerance():
    parse_text("G0 X1\nG3 X-1 Y0 I-1.01 F1\n")  # abs_err 0.02 < 0.0283 mm: rs274 accepts
    check("G0 X1\nG3 X-1 Y0 I-1.02 F1\n", 2, 11, "differs from the radius to the start", "LinuxCNC")


def test_arc_errors():
    check("G0 X1\nG2 X2 Y1 F1\n", 2, 1, "without centre")
    check("G0 X1\nG2 X2 Y1 I1 R1 F1\n", 2, 13, "both R and I J K")
    check("G0 X1\nG2 X2 Y1 I1 K1 F1\n", 2, 13, "K word given for an arc in the G17 plane")
    check("G0 X1\nG2 X-1 Y0 R0.5 F1\n", 2, 11, "too small to reach")
    check("G0 X1\nG2 R1 F1\n", 2, 4, "end point is its start point")
    check("G0 X1\nG2 X-1 I-1 P1.5 F1\n", 2, 12, "not a whole number >= 1")
    check("G0 X1\nG3 X0 Y0 I-1 F1\n", 2, 10, "zero-radius arc")
    check("G1 X1 I1 F1\n", 1, 7, "I word with no G2 or G3")


# ---------------------------------------------------------------------------------------------- errors

@pytest.mark.parametrize("text, line, col, fragment", [
    ("G0 X1 X2\n", 1, 7, "X word appears twice in the block (first at column 4)"),
    ("G1 G0 X1\n", 1, 4, "modal group motion"),
    ("G17 G18\n", 1, 5, "modal group plane"),
    ("M3 M4\n", 1, 4, "modal group spindle"),
    ("G0 X\n", 1, 5, "X word at column 4 has no number"),
    ("G0 X1.2.3\n", 1, 8, "second decimal point"),
    ("G0 X--1\n", 1, 6, "has no number"),
    ("G0 X1-2\n", 1, 6, "without a word letter"),
    ("G0 X1\n5\n", 2, 1, "without a word letter"),
    ("G0 X1\n.5\n", 2, 1, "number '.' without a word letter"),
    ("G0 X+\n", 1, 6, "X word at column 4 has no number"),
    ("G0 X1+\n", 1, 6, "number '+' without a word letter"),
    ("G0 X.5.\n", 1, 7, "second decimal point"),
    ("G0 X+-1\n", 1, 6, "has no number (found '-')"),
    ("-1 G0\n", 1, 1, "number '-' without a word letter"),
    ("G0X1Y\n", 1, 6, "Y word at column 5 has no number"),
    ("G0 U1\n", 1, 4, "U V W axes are not supported"),
    ("G0 X1 Q\n", 1, 8, "Q word at column 7 has no number"),
    ("G0 X1 (open\n", 1, 7, "not closed"),
    ("G0 X1 (a (b) c)\n", 1, 10, "nested comment"),
    ("G0 X[1+2\n", 1, 5, "'[' is not closed"),
    ("#1 = [1/0]\nG0 X#1\n", 1, 8, "division by zero"),
    ("G1 F10 X1\nG0 X#<nope>\n", 2, 5, "#<nope> is not defined"),
    ("G0 X1\no<nosub> call\n", 2, 1, "call of o<nosub>, which is not defined"),
    ("G0 X1\no100 endwhile\n", 2, 1, "o100 endwhile without a matching o100 while"),
    ("o<r> sub\no<r> call\no<r> endsub\no<r> call\nM2\n", 2, 1, "nests more than 10 calls deep"),
    ("o1 if [1]\nG0 X1\n", 1, 1, "o1 if is never closed"),
    ("G0 X[SQRT[-1]]\n", 1, 6, "SQRT[-1] is undefined"),
    ("G0 X1 N10\n", 1, 7, "N word (line number) not at the start"),
    ("N10 G0 X1 X2\n", 1, 11, "X word appears twice in the block (first at column 8)"),  # (columns after N)
    ("N10 G1 G0 X1\n", 1, 8, "modal group motion"),
    ("N5 M3 M4\n", 1, 7, "modal group spindle"),
    ("/N10 G0 X1 X2\n", 1, 12, "X word appears twice in the block (first at column 9)"),
    ("G1 F1\n/G0 X5\nN7 G1 X1 K1\nM2\nX9\n", 3, 10, "K word with no G2 or G3"),  # (N dropped, then the cut)
    ("N1.5 G0 X1\n", 1, 1, "not a whole number"),
    ("X1\n", 1, 1, "axis words without a motion mode"),
    ("G80 X1\n", 1, 1, "G80 cancels the motion mode"),
    ("G0 X1\nG1 Y2\n", 2, 1, "feed motion with no feed rate"),
    ("G1 X1 F0\n", 1, 1, "zero feed rate"),
    ("G1 X1 F100\nG94\nG1 X2\n", 3, 1, "the G93/G94 word on line 2 reset it"),
    ("G1 X1 F-1\n", 1, 7, "negative feed"),
    ("S-5\n", 1, 1, "negative spindle speed"),
    ("T1.5\n", 1, 1, "not a tool number"),
    ("G93 G1 X1\n", 1, 1, "G93 inverse-time feed motion without an F word"),
    ("G1 X1 F1 P3\n", 1, 10, "P word with no G2, G3, G4 or G64"),
    ("G61 Q1\n", 1, 5, "Q word with no G64"),
    ("G0 X1 H1\n", 1, 7, "H word with no G43.4"),
    ("G4\n", 1, 1, "G4 dwell without a P word"),
    ("G4 P-1\n", 1, 1, "negative dwell"),
    ("G1 X1 F100 G4 P1\n", 1, 1, "G4 dwell and a motion in one block"),
    ("G1.55 X1\n", 1, 1, "unknown G code G1.55"),
    ("G12\n", 1, 1, "unknown G code G12"),
    ("G41 D7 X1\n", 1, 5, "tool 7 for G41 is not in the tool table"),
    ("G41.1 G1 X1 F10\n", 1, 1, "G41.1 with no D word"),
    ("G1 X1 F10 D2\n", 1, 11, "D word with no G41, G42, G41.1 or G42.1"),
    ("G42.1 D2 G1 X0.5 F10\n", 1, 13, "entry move is not longer than the tool radius"),
    ("G41.1 D2\nG1 X5 F10\nG18\n", 3, 1, "a plane or units change while cutter radius compensation is on"),
    ("G41.1 D2\nG1 X5 F10\nG40\nG2 X7 R1\n", 4, 1, "arc as the move just after G40"),
    ("G43 H1\n", 1, 1, "tool 1 is not in the tool table"),
    ("G81 X1 R1\n", 1, 1, "G81 canned cycle without a Z word"),
    ("G86 X1 Z-1 R1\n", 1, 1, "G86 is not supported"),
    ("G41.1 D2 G1 X5 F10\nG41 X7\n", 2, 1, "turned on when it is already on"),
    ("G53 G2 X0 I1\n", 1, 1, "G53 with a motion other than G0 or G1"),
    ("G10 L7 P1 X0\n", 1, 5, "G10 L7 is not supported"),
    ("G55 G1 X1 L2\n", 1, 11, "L word with no G10 or canned cycle"),
    ("M100\n", 1, 1, "user-defined M codes"),
    ("M3.5\n", 1, 1, "not a known M code"),
    ("M77\n", 1, 1, "unknown M code M77"),
    ("M428 G49\n", 1, 1, "two TCP switches in one block"),
    ("G0 X1 ;ok\n%\n", 2, 1, "text before the first '%' line"),
    ("%\nG0 X1\n", 2, 1, "no closing '%'"),
    ("G0 X1 \u00e9\n", 1, 7, "U+00E9"),
    ("G0 X1\x00\n", 1, 6, "U+0000"),
    ("G0 X" + "9" * 400 + "\n", 1, 4, "too large"),
    ("G0 X1 / Y2\n", 1, 7, "block delete '/' not at the start"),
    ("G0 X1 )\n", 1, 7, "')' without an opening '('"),
    ("G0 X1 E5\n", 1, 7, "E words are not supported"),
])
def test_errors_name_line_column_and_what_was_expected(text, line, col, fragment):
    e = check(text, line, col, fragment)
    assert "; expected " in str(e)


def test_non_utf8_bytes_refused_with_column():
    check(b"G0 X1\nG0 X2 (caf\xe9)\n", 2, 11, "byte 0xe9 is not UTF-8")


def test_over_long_line_refused():
    text = "G0 X1\nG0 X2 (" + "x" * MAX_LINE_BYTES + ")\n"
    check(text, 2, MAX_LINE_BYTES + 1, f"at most {MAX_LINE_BYTES} bytes")


def test_first_error_in_the_file_is_reported():
    # the fast path and the slow path, and the word-level and block-level checks, all run over the whole
    # program; the reported fault is the earliest one
    e = err("G0 X1\nG1 Y1\nG4\n")
    assert e.line == 2
    e = err("G0 X1 ; c\nG0 X1.2.3\nG0 X1 (c) X2\n")
    assert (e.line, e.col) == (2, 8)


def test_siemens_840d_program_is_refused_clearly():
    path = NCFILES / "siemens840d_spinner-u5_Achskreuz.mpf"
    if not path.exists():
        pytest.skip("../shared/ncfiles is absent")
    with pytest.raises(GCodeError) as info:
        parse_file(path)
    e = info.value
    assert (e.line, e.col) == (3, 5)
    assert "Siemens Sinumerik 840D" in str(e) and "RS274NGC" in str(e)


def test_siemens_assignment_syntax_hint():
    e = check("N10 G0 X=_X_HOME\n", 1, 9, "has no number", "Siemens")
    assert "RS274NGC" in e.expected


def test_missing_file_is_a_gcode_error(tmp_path):
    with pytest.raises(GCodeError) as info:
        parse_file(tmp_path / "nope.ngc")
    assert "cannot read" in str(info.value)


def test_empty_and_comment_only_programs():
    assert parse_text("").n_blocks == 0
    assert parse_text("(nothing)\n;\n\n").n_blocks == 0


def test_columnar_output_types():
    p = parse_file(PROGRAMS / "square-ac.ngc")
    assert p.line.dtype == np.int32 and p.motion.dtype == np.int8 and p.end.shape == (p.n_blocks, 6)
    assert p.feed_mode.dtype == np.int8 and p.plane.dtype == np.int8 and p.tcp_code.dtype == np.int8
    assert p.arc_center.shape == (p.n_blocks, 3) and p.arc_turns.dtype == np.int32
    assert p.stop.dtype == bool and p.tool_change.dtype == bool
    assert p.m_block.dtype == np.int32 and p.m_code.dtype == np.int16


def test_example_program_stays_in_the_xyzac_trt_envelope():
    p = parse_file(PROGRAMS / "square-ac.ngc")
    a = p.end[:, 3]
    assert a.min() >= -100 and a.max() <= 50
    assert np.abs(p.end[:, :3]).max() <= 50
    assert p.tcp_state()[p.motion >= 0].all()
    assert set(p.motion.tolist()) == {-1, 0, 1, 2, 3}
    assert {93, 94} == set(p.feed_mode.tolist()) and p.dwell_s.max() > 0
    assert p.m_code.tolist()[-1] == 30


def test_fast_and_slow_paths_read_the_same_words():
    # a comment sends a line down the slow path; the words must not change
    lines = ["G1 X1.5 Y-2 Z.25 A0. C-399.81 F159", "g0x1y2", "G2 X2 Y2 I.5 J0 F10", "S600 M3", "G4 P0.5"]
    plain = parse_text("\n".join(lines) + "\n")
    commented = parse_text("\n".join(line + " (c)" for line in lines) + "\n")
    for name in ("end", "feed", "motion", "arc_center", "dwell_s", "m_code", "line"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(commented, name))


def test_large_program_makes_no_python_object_per_block():
    import tracemalloc
    text = "G21 G90\n" + "G1 X1.5 Y2 Z3 A4 C5 F100\n" * 50000 + "M30\n"
    tracemalloc.start()
    p = parse_text(text)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert p.n_blocks == 50002
    # ~1.3 MB of text; arrays are tens of bytes per block, a Python object per block would be far more
    assert peak < 40 * len(text)


def test_chunk_boundaries_do_not_change_the_words(monkeypatch):
    # the fast path reads whole lines in chunks and scans for special lines in steps: tiny chunks and
    # steps (every line its own chunk, steps across comment lines) must read the same program and
    # locate the same error
    from cncmotion.gcode import lexer
    lines = ["%", "(head)", "G21 G90 G94", "G1 X1.5 Y-2 Z.25 A0. C-399.81 F159 (c)", "g0x1y2", "",
             "G2 X2 Y2 I.5 J0 F10", "/G1 X3", "S600 M3 ; spindle", "G1 X123456789.0123456 Y1", "G4 P0.5", "%"]
    text = "\n".join(lines) + "\n"
    bad = text.replace("g0x1y2", "g0x1y2.3.")
    ref = parse_text(text)
    with pytest.raises(GCodeError) as ref_err:
        parse_text(bad)
    for chunk, scan in ((1, 1), (7, 13), (40, 5)):
        monkeypatch.setattr(lexer, "CHUNK_BYTES", chunk)
        monkeypatch.setattr(lexer, "SCAN_BYTES", scan)
        p = parse_text(text)
        for name in ("end", "feed", "motion", "arc_center", "dwell_s", "m_code", "line", "block_delete"):
            np.testing.assert_array_equal(getattr(p, name), getattr(ref, name))
        words = lexer.lex(text.encode(), "f.ngc")[0]  # (the strict path's words put in at their place)
        order = np.argsort(words.letter, kind="stable")
        nonempty = np.flatnonzero(words.count > 0)
        block_of_line = np.full(len(words.count), -1)
        block_of_line[nonempty] = np.arange(len(nonempty))
        grouped = [g for g in words.groups if g is not None]  # built chunk by chunk: the stable sort by letter
        np.testing.assert_array_equal(np.concatenate([g[0] for g in grouped]), block_of_line[words.line[order]])
        assert [lt for lt, g in enumerate(words.groups) if g is not None] == sorted(set(words.letter.tolist()))
        strict = []  # the strict path's words, line by line
        for i, line in enumerate(text.splitlines()):
            lexer.lex_line(line, i + 1, "f.ngc", strict, lexer.LineFlags(), i)
        np.testing.assert_array_equal(words.letter, [w[0] for w in strict])
        np.testing.assert_array_equal(words.value, [w[1] for w in strict])  # (rebuilt from the grouped values)
        np.testing.assert_array_equal(np.concatenate([g[1] for g in grouped]), words.value[order])
        with pytest.raises(GCodeError) as err:
            parse_text(bad)
        assert (err.value.line, err.value.col, err.value.what) == \
            (ref_err.value.line, ref_err.value.col, ref_err.value.what)
    assert (ref_err.value.line, ref_err.value.col) == (5, 9)  # the second point of "g0x1y2.3."


def test_chunks_of_lines_with_one_letter_pattern_group_as_any_other(monkeypatch):
    # a chunk whose blocks all hold the same letters in the same order (the usual 5-axis line) is
    # grouped by columns instead of by a sort: the words of each letter, their blocks and the Program
    # must be those of the strict path whatever the chunks (pattern changes, comment lines between,
    # a letter twice in the pattern, a block of another order)
    from cncmotion.gcode import lexer
    rng = np.random.default_rng(7)
    lines = ["G21 G90 G94", "G1 F100"]
    for k in range(300):
        x, y, z, c = rng.normal(0, 50, 4).round(4)
        if k % 37 == 5:
            lines.append(f"( comment {k} )")
        if k % 97 == 50:
            lines.append(f"Y{y} X{x}")  # another order
        elif k % 89 == 20:
            lines.append(f"G1 G91 X{x}" if k % 2 else f"G1 G90 X{x}")  # G twice in the block
        elif k < 150:
            lines.append(f"G1 X{x} Y{y} Z {z} C{c} F{k + 1}")
        else:
            lines.append(f"X{x} Y{y} Z{z}")
    text = "\n".join(lines) + "\n"
    strict = []
    for i, line in enumerate(lines):
        lexer.lex_line(line, i + 1, "f.ngc", strict, lexer.LineFlags(), i)
    nonempty = sorted({w[2] for w in strict})
    block_of_line = {line: b for b, line in enumerate(nonempty)}
    ref = parse_text(text)
    for chunk in (1, 40, 300, 5000, lexer.CHUNK_BYTES):
        monkeypatch.setattr(lexer, "CHUNK_BYTES", chunk)
        words = lexer.lex(text.encode(), "f.ngc")[0]
        for lt in range(26):
            mine = [(w[1], block_of_line[w[2]]) for w in strict if w[0] == lt]
            group = words.groups[lt]
            if not mine:
                assert group is None
                continue
            np.testing.assert_array_equal(group[1], [v for v, _ in mine])
            np.testing.assert_array_equal(group[0], [b for _, b in mine])
        p = parse_text(text)
        for name in ("end", "feed", "motion", "line", "m_code"):
            assert getattr(p, name).tobytes() == getattr(ref, name).tobytes()


@pytest.mark.parametrize("n_alone", [False, True])
def test_n_numbers_read_as_the_same_program_without_them(n_alone):
    # N words are checked and dropped: with every block keeping a word the lexer's letter groups are
    # kept as they are; a line holding only an N word (a block that goes) takes the general path
    rng = np.random.default_rng(3)
    lines = ["G21 G90 G94", "G1 F200"] + [f"G1 X{x:.3f} Y{y:.3f} C{c:.2f}" for x, y, c in rng.normal(0, 40, (400, 3))]
    lines += ["M5", "M30"]
    plain = "\n".join(lines) + "\n"
    numbered = "\n".join(f"N{10 * (k + 1)} {line}" for k, line in enumerate(lines))
    if n_alone:
        numbered = numbered.replace("N100 ", "N100\nN101 ")
    ref, p = parse_text(plain), parse_text(numbered + "\n")
    shift = np.where(ref.line >= 10, 1, 0) if n_alone else 0
    np.testing.assert_array_equal(p.line, ref.line + shift)
    for name in ("end", "feed", "motion", "feed_mode", "m_code", "m_block"):
        assert getattr(p, name).tobytes() == getattr(ref, name).tobytes()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_incremental_words_sum_one_by_one_as_the_interpreter(seed):
    # G91 words add to the previous end point one at a time (the rounding of each sum matters); runs
    # of every length between absolute words, long (vectorized by accumulate) and short (lockstep)
    rng = np.random.default_rng(seed)
    lines, ref, cur, mode = ["G1 F100"], [], {"X": 0.0, "Y": 0.0}, 90
    for run in rng.integers(1, 80, 40):
        for k in range(int(run)):
            if k == 0:
                mode = int(rng.choice([90, 91]))
            words = [f"G{mode}"] if k == 0 else []
            for ax in "XY":
                if ax == "X" or rng.random() < 0.8:  # every line is a block (X), Y in some
                    words.append(f"{ax}{float(rng.choice([-0.0, 0.1, -0.3, 1e-7, 123.456, -0.7])):.7f}")
                    v = float(words[-1][1:])
                    cur[ax] = cur[ax] + v if mode == 91 else v
            lines.append(" ".join(words))
            ref.append([cur["X"], cur["Y"]])
    p = parse_text("\n".join(lines) + "\n")
    got = p.end[1:, :2]
    assert got.tobytes() == np.array(ref).tobytes()  # bit for bit, signs of zeros included


def test_word_buffer_grows_when_the_program_gets_denser(monkeypatch):
    # the fast path sizes its word arrays from the words per byte seen so far: a long comment header
    # then dense motion lines makes it grow several times; the words must not change
    from cncmotion.gcode import lexer
    text = "(a comment line, no words)\n" * 2000 + "G1 F100\n" + "X1.5 Y-2 Z3 A4 C5.25 F6\n" * 3000
    ref = parse_text(text)
    monkeypatch.setattr(lexer, "CHUNK_BYTES", 512)
    p = parse_text(text)
    assert p.n_blocks == 3001 and p.end[-1].tolist() == [1.5, -2.0, 3.0, 4.0, 0.0, 5.25]
    for name in ("end", "feed", "motion", "line"):
        np.testing.assert_array_equal(getattr(p, name), getattr(ref, name))
