"""Hostile input: random bytes and mutated real programs either parse or raise GCodeError with a line
number inside the input; never another exception.  The fast (vectorized) and strict (per-line) paths
must agree on every line."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cncmotion.errors import GCodeError
from cncmotion.gcode import parse_text

from gcode_helpers import NCFILES, PROGRAMS

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _sources():
    paths = sorted(PROGRAMS.glob("*.ngc"))
    if NCFILES.exists():
        paths += sorted(NCFILES.glob("*.ngc")) + sorted(NCFILES.glob("*.mpf"))
    out = []
    for p in paths:
        data = p.read_bytes()
        out.append(data[:20000])  # the head of each program keeps examples small
    return out


SOURCES = _sources()


def _parse_or_located_error(data: bytes):
    n_lines = data.count(b"\n") + 1
    try:
        prog = parse_text(data, "fuzz.ngc")
    except GCodeError as e:
        assert 1 <= e.line <= n_lines, str(e)
        assert e.col >= 1, str(e)
        assert str(e).startswith(f"fuzz.ngc:{e.line}:{e.col}: error: ")
        return None
    assert np.all(prog.line >= 1) and np.all(prog.line <= n_lines)
    assert prog.end.shape == (prog.n_blocks, 6)
    assert not np.isnan(prog.end).any()
    return prog


@SETTINGS
@given(st.binary(max_size=400))
def test_random_bytes(data):
    _parse_or_located_error(data)


_ALPHABET = st.sampled_from(list("GXYZACFIJKRPMNST0123456789.+- \n()%;/#[]Oo\t\r") + ["G1 ", "X1 ", "F100 ",
                            "G2 ", "G93 ", "M30\n", "G20 ", "G91 ", "\xe9", "\x00"])


@SETTINGS
@given(st.lists(_ALPHABET, max_size=120))
def test_random_gcode_like_text(parts):
    _parse_or_located_error("".join(parts).encode("utf-8"))


@pytest.mark.skipif(not SOURCES, reason="no programs to mutate")
@SETTINGS
@given(st.data())
def test_mutated_real_programs(data):
    src = bytearray(data.draw(st.sampled_from(SOURCES)))
    for _ in range(data.draw(st.integers(1, 6))):
        if not src:
            break
        pos = data.draw(st.integers(0, len(src) - 1))
        op = data.draw(st.sampled_from(["flip", "insert", "delete", "dup"]))
        if op == "flip":
            src[pos] = data.draw(st.integers(0, 255))
        elif op == "insert":
            src[pos:pos] = data.draw(st.sampled_from([b"X", b"G2", b"#", b"(", b")", b"\n", b".", b"-", b"%",
                                                      b"G93", b"R-1", b"I1", b"P2", b"9" * 40, b"\xff"]))
        elif op == "delete":
            del src[pos:pos + data.draw(st.integers(1, 8))]
        else:
            src[pos:pos] = src[pos:pos + data.draw(st.integers(1, 40))]
    _parse_or_located_error(bytes(src))


_FAST_LINE = st.lists(st.sampled_from(list("GXYZACFSTMPIJKR0123456789.+- ")), max_size=30).map("".join)


@SETTINGS
@given(st.lists(_FAST_LINE, min_size=1, max_size=6))
def test_fast_and_strict_paths_agree(lines):
    """The same lines with and without a trailing comment (which the fast path drops) give the same
    program or the same error position."""
    plain = "\n".join(lines) + "\n"
    commented = "\n".join(line + "(c)" for line in lines) + "\n"
    results = []
    for text in (plain, commented):
        try:
            p = parse_text(text, "f.ngc")
            results.append(("ok", p.end.tolist(), p.feed.tolist(), p.motion.tolist(), p.line.tolist()))
        except GCodeError as e:
            results.append(("error", e.line, e.col))
    if results[0][0] == "ok" and results[1][0] == "ok":
        np.testing.assert_array_equal(results[0][1], results[1][1])
        np.testing.assert_array_equal(results[0][2], results[1][2])
        assert results[0][3:] == results[1][3:]
    else:
        assert results[0] == results[1]


def test_hostile_sizes_are_bounded():
    # a very long line, deep brackets, a huge number: refused fast with a located error
    for text in ["G0 X1" + " " * 10_000_000 + "\n", "(" * 1_000_000 + "\n", "[" * 100_000 + "\n",
                 "G0 X" + "9" * 4000 + "\n"]:
        with pytest.raises(GCodeError) as info:
            parse_text(text)
        assert info.value.line == 1


_COMMENTS = st.sampled_from(["(c)", "( x ; y )", ";c", "(é)", "(", ")", "(a(b)c)", "(x);y", ";(x", "(x)(y)",
                             "\t( t )\r", "()", "(%)"])


@SETTINGS
@given(st.lists(st.tuples(_FAST_LINE, st.integers(0, 40), _COMMENTS), min_size=1, max_size=6))
def test_comments_blanked_on_the_fast_path_read_as_the_strict_path(lines):
    """A comment anywhere in a line: dropping it on the fast path must give what the strict path
    reads (or the same error position), e.g. ``X1(c)0`` must not become ``X10``; an unclosed, nested or
    stray parenthesis must give the strict path's error."""
    from cncmotion.gcode import lexer

    text = "\n".join(line[:cut] + comment + line[cut:] for line, cut, comment in lines) + "\n"
    results = []
    for blank in (True, False):
        lexer.BLANK_COMMENTS = blank
        try:
            p = parse_text(text, "f.ngc")
            results.append(("ok", p.end.tolist(), p.feed.tolist(), p.motion.tolist(), p.line.tolist()))
        except GCodeError as e:
            results.append(("error", e.line, e.col, e.what))
        finally:
            lexer.BLANK_COMMENTS = True
    assert results[0] == results[1] or (results[0][0] == results[1][0] == "ok" and
                                        np.array_equal(results[0][1], results[1][1], equal_nan=True) and
                                        np.array_equal(results[0][2], results[1][2], equal_nan=True) and
                                        results[0][3:] == results[1][3:])
