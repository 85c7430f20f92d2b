"""Hostile machine files (issue 11, item 3): every one is refused with one ``MachineError`` line
``FILE: KEY.PATH: WHAT (got VALUE)``, the value cut to ``schema.SHOWN_CHARS``; never another exception, a hang or
a memory blow-up; ``machines check`` refuses what ``convert`` would refuse, naming the key.

Generated shapes (hypothesis, derandomized and bounded in examples): aliases and alias bombs, deep nesting,
huge / tiny / NaN / infinite numbers and number texts no float holds, wrong types, strings where numbers go,
tags, unknown keys at every level of every shipped machine.  Then the issue's own cases, in process and through
``cncmotion machines check FILE`` in a child process (exit status 1, one line, no traceback, its peak memory).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cncmotion.errors import MachineError
from cncmotion.machine import load_machine, shipped_machines
from cncmotion.machine import schema

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = shipped_machines()
SETTINGS = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])
# Longest message a refusal may print beyond its file name: the key path, what is allowed (the longest list
# of allowed keys or options is about 200 characters) and one value cut to SHOWN_CHARS.
MAX_MESSAGE_CHARS = 420
CHILD_MAX_RSS_MB = 400          # `machines check` of a valid file takes about 110 MB (numpy, numba imported)


def _doc(name: str) -> dict:
    return yaml.safe_load(dict(SHIPPED)[name].read_text())


def _write(tmp_path: Path, text: str, name: str = "hostile.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _refusal(path: Path) -> MachineError:
    with pytest.raises(MachineError) as info:
        load_machine(path)
    return info.value


def _check_message(exc: MachineError, path: Path) -> str:
    """The message is one line ``FILE: [KEY.PATH: ]WHAT`` of bounded length; returns the key path ('' if none)."""
    msg = str(exc)
    assert "\n" not in msg and "\r" not in msg, msg
    assert msg.startswith(f"{path}: "), msg
    assert len(msg) - len(str(path)) <= MAX_MESSAGE_CHARS, msg
    assert exc.filename == str(path)
    return exc.key_path


# --------------------------------------------------------------------------------------------------
# Generated hostile shapes
# --------------------------------------------------------------------------------------------------

def _paths(data, prefix=()):
    """(path tuple, value) of every value in a parsed document, mappings and lists included."""
    yield prefix, data
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, prefix + (i,))


def _key_path(path: tuple) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out


def _set(doc, path: tuple, value):
    target = doc
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = value


RAW = "__raw_fragment__"      # a placeholder scalar replaced by raw YAML text after dumping


def _bomb(levels: int, width: int):
    """A billion-laughs value: ``safe_dump`` writes the shared lists once, with anchors and aliases."""
    value = ["lol"] * width
    for _ in range(levels):
        value = [value] * width
    return value


# Raw YAML fragments that must be refused at the value's own key path: (fragment, words one of which the
# message holds, whether the message prints the fragment (then cut)).
_NESTED = ("nested deeper", "exceeded maximum nesting depth")     # the loader's bound, or libyaml's own
_RAW_REFUSED = st.one_of(
    st.integers(13, 3000).map(lambda n: ("[" * n + "]" * n, _NESTED, False)),
    st.integers(13, 3000).map(lambda n: ("{a: " * n + "1" + "}" * n, _NESTED, False)),
    st.integers(310, 5000).map(lambda n: ("9" * n, ("float can hold" if n <= 1000 else "at most 1000",), True)),
    st.integers(260, 990).map(lambda n: ("-0x" + "f" * n, ("float can hold",), True)),
    st.integers(200, 330).map(lambda n: (":".join(["59"] * n), ("float can hold",), True)),
    st.sampled_from(["!!python/object/apply:os.system ['true']", "!!binary aGVsbG8=", "!!set {a, b}",
                     "!custom 3", "!!str 12", "!!float 1.5", "!<tag:example.com,2000:x> 1"]).map(
        lambda t: (t, ("tags are not allowed",), False)),
    st.sampled_from(["&a 3", "&anchor [1, 2, 3]"]).map(lambda t: (t, ("anchors are not allowed",), False)),
    st.just(("*undefined", ("aliases are not allowed",), False)),
    st.integers(1001, 20000).map(lambda n: ("'" + "x" * n + "'", ("at most 1000 characters",), True)),
)

# Values that a valid file may or may not hold at that place: the loader loads or refuses, nothing else.
_ODD_VALUES = st.one_of(
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -0.0, 1e-300, 5e-324, 1e308, -1e308, 1e9,
                     1e10, 2 ** 63, -(2 ** 63), 10 ** 300, 0, -1, True, False, None, "", "fast", "12", "1,5",
                     "1e5", "0x1F", "\u00e9\u00e8", "a\nb", "\t", [], {}, [1, 2, 3], [0, 0, 0], {"a": 1},
                     [[1], [1, 2]], [float("nan")] * 6, ["G43.4"], ["G1"], "exact", "projected", "trt", "x"]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10 ** 40), 10 ** 40),
    st.text(max_size=300),
    st.lists(st.floats(allow_nan=True), max_size=8),
)


@st.composite
def hostile_machine(draw):
    """(kind, yaml text, key path that must be named or None, words one of which the message holds, whether the
    message must show a cut value '... (N chars)')."""
    name = draw(st.sampled_from([n for n, _ in SHIPPED]))
    doc = _doc(name)
    places = [p for p, _ in _paths(doc) if p]
    mappings = [p for p, v in _paths(doc) if isinstance(v, dict)]
    kind = draw(st.sampled_from(["raw", "odd", "unknown_key", "bomb", "shared", "non_mapping_root"]))
    raw, expect_path, words, cut = None, None, [], False
    if kind == "raw":
        place = draw(st.sampled_from(places))
        raw, words, cut = draw(_RAW_REFUSED)
        _set(doc, place, RAW)
        expect_path = _key_path(place)
    elif kind == "odd":
        _set(doc, draw(st.sampled_from(places)), draw(_ODD_VALUES))
    elif kind == "unknown_key":
        where = draw(st.sampled_from(mappings))
        key = draw(st.sampled_from(["bogus", "vmax_deg_sec", "Joints", "type2", "w_", "tol"]))
        if key in _get(doc, where):
            key += "_x"
        _set(doc, where + (key,), draw(st.sampled_from([3, "x", [1], None, {"k": 1}])))
        expect_path = _key_path(where + (key,))
    elif kind == "bomb":
        place = draw(st.sampled_from(places))
        _set(doc, place, _bomb(draw(st.integers(3, 9)), draw(st.integers(2, 9))))
        expect_path, words = _key_path(place), ["anchors are not allowed"]
    elif kind == "shared":          # one list given at two places: safe_dump writes an anchor and an alias
        shared = [0, 0, 1]
        a, b = draw(st.sampled_from(places)), draw(st.sampled_from(places))
        if a[:len(b)] == b or b[:len(a)] == a:
            b = ("extra_key",)
        _set(doc, a, shared)
        _set(doc, b, shared)
        words = ["anchors are not allowed"]
    else:
        doc = draw(st.sampled_from([[doc], "text", 3, 1.5, [1, 2], True]))
        expect_path, words = "(top level)", ["must be a mapping"]
    text = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=10 ** 6, allow_unicode=True)
    if raw is not None:
        assert text.count(RAW) == 1
        text = text.replace(RAW, raw)
    return kind, text, expect_path, words, cut


def _get(doc, path):
    for part in path:
        doc = doc[part]
    return doc


@SETTINGS
@given(case=hostile_machine())
def test_generated_hostile_machines_are_refused_cleanly(tmp_path, case):
    kind, text, expect_path, words, cut = case
    path = _write(tmp_path, text)
    try:
        load_machine(path)
    except MachineError as exc:
        event(f"{kind}: refused")
        key_path = _check_message(exc, path)
        msg = str(exc)
        if "exceeded maximum nesting depth" in msg:
            assert key_path == "", msg        # libyaml's own limit: a syntax error at a line and column
        elif expect_path is not None:
            assert key_path == expect_path or key_path.startswith(expect_path + "[") \
                or key_path.startswith(expect_path + "."), (expect_path, msg)
        assert not words or any(word in msg for word in words), (words, msg)
        if cut:
            assert re.search(r"\.\.\. \(\d+ chars\)", msg), msg
        return
    event(f"{kind}: loaded")
    # loaded: only the shapes that may be valid (odd values where a valid file could hold them) get here
    assert expect_path is None and not words, f"loaded, expected a refusal at {expect_path}: {text[:300]}"


# --------------------------------------------------------------------------------------------------
# The cases, explicitly
# --------------------------------------------------------------------------------------------------

BASE = (ROOT / "machines" / "xyzac-trt.yaml").read_text()


def _with(old: str, new: str, text: str = BASE) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


BOMB = ("lol: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
        + "".join(f"l{i}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n" for i in range(8)))

# An alias bomb at each of eight values an error prints (the file's own keys after it stay valid YAML).
BOMB_PLACES = [
    ("name: xyzac-trt", "name: *i", "name"),
    ("description: LinuxCNC xyzac-trt-kins sim (A tilt table, C rotary table), limits of its INI",
     "description: *i", "description"),
    ("vmax_mm_s: 20, amax_mm_s2: 300, jmax_mm_s3: 3000}\n  y:",
     "vmax_mm_s: *i, amax_mm_s2: 300, jmax_mm_s3: 3000}\n  y:",
     "joints.x.vmax_mm_s"),
    ("  type: trt", "  type: *i", "kinematics.type"),
    ("  period_ms: 1 ", "  period_ms: *i ", "controller.period_ms"),
    ("  corner_deg: 30", "  corner_deg: *i", "interpolation.corner_deg"),
    ("  biarc: {}", "  biarc: {weight: *i}", "interpolation.biarc.weight"),
    ("  tcp_on_codes: [M428]", "  tcp_on_codes: *i", "program.tcp_on_codes"),
]


def _bomb_text(old, new):
    # the anchors are defined first (as a hostile file would), so the first refusal is the first anchor
    return BOMB + _with(old, new)


DEEP = {
    "flow_list": "name: " + "[" * 5000 + "]" * 5000 + "\n",
    "flow_map": "name: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n",
    "block_list": "name:\n" + "".join("  " * i + "- \n" for i in range(1, 200)),
    "block_map": "joints:\n" + "".join("  " * i + f"k{i}:\n" for i in range(1, 200)),
    "mixed": "kinematics: " + "[{a: " * 1500 + "1" + "}]" * 1500 + "\n",
    "in_interpolator_options": _with("  biarc: {}", "  biarc: {weights: " + "[" * 2000 + "]" * 2000 + "}"),
}

HUGE_INTEGERS = {
    "400_digits": ("  period_ms: 1 ", "  period_ms: " + "9" * 400 + " ", "controller.period_ms"),
    "5000_digits": ("  period_ms: 1 ", "  period_ms: " + "9" * 5000 + " ", "controller.period_ms"),
    "negative": ("min_mm: -200", "min_mm: -" + "1" * 330, "joints.x.min_mm"),
    "hex": ("max_mm: 200", "max_mm: 0x" + "F" * 300, "joints.x.max_mm"),
    "octal": ("rapid_mm_s: 35", "rapid_mm_s: 0" + "7" * 400, "controller.rapid_mm_s"),
    "binary": ("jmax_deg_s3: 3000}\n  c:", "jmax_deg_s3: 0b" + "1" * 1100 + "}\n  c:", "joints.a.jmax_deg_s3"),
    "sexagesimal": ("  corner_deg: 30", "  corner_deg: " + ":".join(["59"] * 300), "interpolation.corner_deg"),
    "underscores": ("tool_length_mm: 0 ", "tool_length_mm: " + "9_" * 320 + "9 ", "kinematics.tool_length_mm"),
    "in_a_vector": ("point_mm: [0, 20, 10]", "point_mm: [0, " + "9" * 400 + ", 10]",
                    "kinematics.table_axes[0].point_mm[1]"),
}

# `machines check` passed these and `convert` refused them (or refused them only when that interpolator ran).
CONVERT_WOULD_REFUSE = {
    "corner_deg_0": (("  corner_deg: 30", "  corner_deg: 0"), "interpolation.corner_deg", "> 0"),
    "biarc_bogus": (("  biarc: {}", "  biarc: {bogus: 3}"), "interpolation.biarc.bogus", "allowed: weight"),
    "biarc_weight": (("  biarc: {}", "  biarc: {weight: -1}"), "interpolation.biarc.weight", "> 0 (got -1)"),
    "biarc_tangent": (("  biarc: {}", "  biarc: {tangent: sideways}"), "interpolation.biarc.tangent", "'sideways'"),
    "biarc_ik": (("  biarc: {}", "  biarc: {ik: 3}"), "interpolation.biarc.ik", "exact, projected"),
    "biarc_ragged": (("  biarc: {}", "  biarc: {angular_velocity_rad_s: [[1], [1, 2]]}"),
                     "interpolation.biarc.angular_velocity_rad_s", "a list of [wx, wy, wz] vectors"),
    "subdivision_w": (("  subdivision: {}", "  subdivision: {w: 0.5}"), "interpolation.subdivision.w", "1/8"),
    "subdivision_level": (("  subdivision: {}", "  subdivision: {max_level: 99}"),
                          "interpolation.subdivision.max_level", "0..22"),
    "subdivision_combination": (("  subdivision: {}",
                                 "  subdivision: {scheme: 4point, ends: double, start_velocity: [0, 0, 0, 0, 0, 0]}"),
                                "interpolation.subdivision", "needs ends: tangent"),
    "subdivision_scheme": (("  subdivision: {}", "  subdivision: {scheme: 5point}"), "interpolation.subdivision.scheme",
                           "4point, 6point"),
    "subdivision_6point_ends": (("  subdivision: {}", "  subdivision: {ends: double}"),
                                "interpolation.subdivision.ends", "add scheme: 4point"),
    "subdivision_4point_level": (("  subdivision: {}", "  subdivision: {scheme: 4point, ends: double, max_level: 99}"),
                                 "interpolation.subdivision.max_level", "0..22"),
    "linear_option": (("  linear: {}", "  linear: {weight: 1}"), "interpolation.linear.weight", "takes none"),
    "interpolator_unknown": (("  linear: {}", "  linear: {}\n  spline: {}"), "interpolation.spline",
                             "allowed keys here: biarc, corner_deg, linear, subdivision"),
}

OTHER_REFUSALS = {
    "root_list": ("- 1\n- 2\n", "(top level)", "must be a mapping"),
    "root_scalar": ("just text\n", "(top level)", "must be a mapping"),
    "root_number": ("42\n", "(top level)", "must be a mapping"),
    "nul_byte": (BASE + "\x00", "", "invalid YAML"),
    "control_character": (_with("name: xyzac-trt", "name: \"a\\x07b\""), "name", "printable"),
    "newline_in_name": (_with("name: xyzac-trt", "name: \"a\\nb\""), "name", "one line"),
    "long_name": (_with("name: xyzac-trt", "name: " + "n" * 500), "name", "... (502 chars)"),
    "long_key": (BASE + "k" * 500 + ": 1\n", "(top level)", "at most 64 characters"),
    "longer_key": (BASE + "k" * 5000 + ": 1\n", "", f"invalid YAML: line {BASE.count(chr(10)) + 1}, column 5001"),   # past libyaml's 1024
    "complex_key": (BASE + "? [a, b]\n: 3\n", "(top level)", "plain names"),
    "duplicate_key": (_with("controller:\n", "controller:\n  period_ms: 2\n"), "controller.period_ms", "duplicate key"),
    "two_documents": (BASE + "---\nname: other\n", "", "another document"),
    "merge_key": (_with("interpolation:\n", "interpolation:\n  <<: {corner_deg: 20}\n"), "interpolation.<<",
                  "unknown key"),
    "too_many_values": ("name: [" + ", ".join(["1"] * 5000) + "]\n", f"name[{schema.MAX_NODES - 3}]",
                        f"at most {schema.MAX_NODES} values"),   # the root, its key 'name' and the list come first
    "nan": (_with("vmax_deg_s: 30, amax_deg_s2: 300, jmax_deg_s3: 3000}\n  c:",
                  "vmax_deg_s: .nan, amax_deg_s2: 300, jmax_deg_s3: 3000}\n  c:"), "joints.a.vmax_deg_s", "finite"),
    "inf": (_with("rapid_mm_s: 35", "rapid_mm_s: -.inf"), "controller.rapid_mm_s", "finite"),
    "yaml12_inf": (_with("rapid_mm_s: 35", "rapid_mm_s: 1e400"), "controller.rapid_mm_s", "finite"),
    "tiny": (_with("rapid_mm_s: 35", "rapid_mm_s: 1.0e-300"), "controller.rapid_mm_s", ">= 1e-09"),
    "huge": (_with("rapid_mm_s: 35", "rapid_mm_s: 1.0e+300"), "controller.rapid_mm_s", "within +-1e+09"),
    "string_for_number": (_with("rapid_mm_s: 35", "rapid_mm_s: fast"), "controller.rapid_mm_s", "'fast'"),
    "quoted_number": (_with("rapid_mm_s: 35", "rapid_mm_s: '35'"), "controller.rapid_mm_s", "'35'"),
    "tag_python": (_with("name: xyzac-trt", "name: !!python/object/apply:os.system ['true']"), "name", "tags"),
    "tag_binary": (_with("name: xyzac-trt", "name: !!binary aGVsbG8="), "name", "tags"),
    "tag_local": (_with("  type: trt", "  type: !trt trt"), "kinematics.type", "tags"),
}


@pytest.mark.parametrize("old, new, key", BOMB_PLACES, ids=[k for *_, k in BOMB_PLACES])
def test_alias_bomb_anywhere_is_refused_at_its_first_anchor(tmp_path, old, new, key):
    path = _write(tmp_path, _bomb_text(old, new))
    exc = _refusal(path)
    assert _check_message(exc, path) == "lol"
    assert "anchors are not allowed" in str(exc) and "&a at line 1" in str(exc)


@pytest.mark.parametrize("old, new, key", BOMB_PLACES, ids=[k for *_, k in BOMB_PLACES])
def test_alias_alone_is_refused_at_its_key(tmp_path, old, new, key):
    path = _write(tmp_path, _with(old, new))       # the alias with no anchor before it
    exc = _refusal(path)
    assert _check_message(exc, path) == key
    assert "aliases are not allowed" in str(exc) and "*i" in str(exc)


@pytest.mark.parametrize("case", sorted(DEEP))
def test_deep_nesting_is_refused_at_the_bound(tmp_path, case):
    path = _write(tmp_path, DEEP[case])
    exc = _refusal(path)
    key = _check_message(exc, path)
    msg = str(exc)
    if "exceeded maximum nesting depth" in msg:
        # libyaml's parser looks ahead up to 1024 characters for a simple key, so a run of more than its own
        # limit of 1000 '[' is refused there, as a syntax error at its line and column, before the loader's
        # depth bound is reached
        assert key == "" and re.search(r"invalid YAML: line \d+, column \d+: ", msg), msg
    else:
        assert f"nested deeper than {schema.MAX_DEPTH} levels" in msg, msg
        assert key.split("[")[0].split(".")[0] in ("name", "joints", "kinematics", "interpolation"), msg


@pytest.mark.parametrize("case", sorted(HUGE_INTEGERS))
def test_huge_integers_are_refused_with_their_key(tmp_path, case):
    old, new, key = HUGE_INTEGERS[case]
    path = _write(tmp_path, _with(old, new))
    exc = _refusal(path)
    assert _check_message(exc, path) == key, str(exc)
    assert re.search(r"\(got \S{40}\.\.\. \(\d+ chars\) at line \d+, column \d+\)$", str(exc)), str(exc)


@pytest.mark.parametrize("case", sorted(CONVERT_WOULD_REFUSE))
def test_machines_check_refuses_what_convert_would(tmp_path, case):
    (old, new), key, words = CONVERT_WOULD_REFUSE[case]
    path = _write(tmp_path, _with(old, new))
    exc = _refusal(path)
    assert _check_message(exc, path) == key, str(exc)
    assert words in str(exc), str(exc)


@pytest.mark.parametrize("case", sorted(OTHER_REFUSALS))
def test_other_hostile_shapes(tmp_path, case):
    text, key, words = OTHER_REFUSALS[case]
    path = _write(tmp_path, text)
    exc = _refusal(path)
    assert _check_message(exc, path) == key, str(exc)
    assert words in str(exc), str(exc)


def test_binary_junk_oversize_and_unreadable_files(tmp_path):
    junk = tmp_path / "junk.yaml"
    junk.write_bytes(bytes(range(256)) * 8)
    assert "not UTF-8 text" in str(_refusal(junk))
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * schema.MAX_FILE_BYTES + "\n" + BASE)
    assert f"over {schema.MAX_FILE_BYTES} bytes" in str(_refusal(big))
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(BASE.replace("name: xyzac-trt", "name: \xe9").encode("latin-1"))
    assert "not UTF-8 text" in str(_refusal(latin))


def test_long_values_in_interpolator_messages_are_cut(tmp_path):
    path = _write(tmp_path, _with("  subdivision: {}", "  subdivision: {start_velocity: ["
                                  + ", ".join(["1"] * 3000) + "]}"))
    exc = _refusal(path)
    assert _check_message(exc, path) == "interpolation.subdivision.start_velocity"
    assert re.search(r"got \[1, 1, .{20,40}\.\.\. \(\d+ chars\)\)$", str(exc)), str(exc)


def test_yaml12_floats_and_the_corner_range_as_split_runs_has_it(tmp_path):
    m = load_machine(_write(tmp_path, _with("rapid_mm_s: 35", "rapid_mm_s: 3.5e1")))
    assert m.rapid_mm_s == 35.0
    from cncmotion.blocks.segment import CORNER_DEG_RANGE
    low, high = CORNER_DEG_RANGE
    assert load_machine(_write(tmp_path, _with("  corner_deg: 30", f"  corner_deg: {high}"))).interpolation[
        "corner_deg"] == high
    assert "must be <= 180" in str(_refusal(_write(tmp_path, _with("  corner_deg: 30", "  corner_deg: 180.5"))))
    assert "must be > 0" in str(_refusal(_write(tmp_path, _with("  corner_deg: 30", f"  corner_deg: {low}"))))


def test_valid_interpolator_options_load_as_written(tmp_path):
    text = _with("  biarc: {}", "  biarc: {weight: 2, tangent: joints, ik: exact}")
    text = _with("  subdivision: {}", "  subdivision: {w: 0.0625, ends: tangent, start_velocity: [0, 0, 0, 1, 0, 0]}",
                 text)
    m = load_machine(_write(tmp_path, text))
    assert m.interpolation["biarc"] == {"weight": 2, "tangent": "joints", "ik": "exact"}
    assert m.interpolation["subdivision"]["start_velocity"] == [0, 0, 0, 1, 0, 0]


@pytest.mark.parametrize("case", ["alias_bomb", "deep", "huge_integer", "tag", "duplicate_key", "valid"])
def test_pure_python_parser_keeps_the_same_bounds(tmp_path, monkeypatch, case):
    """Where libyaml is missing, PyYAML's own parser runs under the same checks."""
    monkeypatch.setattr(schema, "_BoundedLoader", schema._BoundedPyLoader)
    text = {"alias_bomb": _bomb_text(*BOMB_PLACES[2][:2]), "deep": DEEP["block_map"],
            "huge_integer": _with(*HUGE_INTEGERS["400_digits"][:2]), "tag": OTHER_REFUSALS["tag_binary"][0],
            "duplicate_key": OTHER_REFUSALS["duplicate_key"][0], "valid": BASE}[case]
    path = _write(tmp_path, text)
    if case == "valid":
        assert load_machine(path).name == "xyzac-trt"
        return
    exc = _refusal(path)
    expected = {"alias_bomb": ("lol", "anchors"), "deep": ("joints.k1.k2.k3.k4.k5.k6.k7.k8.k9.k10.k11", "deeper"),
                "huge_integer": ("controller.period_ms", "float can hold"), "tag": ("name", "tags"),
                "duplicate_key": ("controller.period_ms", "duplicate key")}[case]
    assert (_check_message(exc, path), expected[1] in str(exc)) == (expected[0], True), str(exc)


# --------------------------------------------------------------------------------------------------
# Through the command line, in a child process
# --------------------------------------------------------------------------------------------------

# The child runs the console entry point (as ``python -m cncmotion`` does) and, at exit, writes its own peak
# resident memory (VmHWM) to a file.  Not the rusage of wait4: Linux carries the parent's high-water mark
# across a vfork and exec into the child's ru_maxrss, which in a long pytest run is pytest's.
_CHILD = """
import atexit, os, sys
def _peak():
    with open("/proc/self/status") as status, open(os.environ["PEAK_FILE"], "w") as out:
        out.write(next((line.split()[1] for line in status if line.startswith("VmHWM:")), "0"))
if os.path.exists("/proc/self/status"):
    atexit.register(_peak)
from cncmotion.cli import main
main(sys.argv[1:])
"""


def _machines_check(*files) -> tuple[int, str, str, float | None]:
    """``cncmotion machines check FILES`` in a child: (status, stdout, stderr, its peak memory in MB or None)."""
    with tempfile.TemporaryDirectory() as tmp:
        peak_file = Path(tmp) / "peak_kb"
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               "PEAK_FILE": str(peak_file)}
        r = subprocess.run([sys.executable, "-c", _CHILD, "machines", "check", *map(str, files)],
                           stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env, cwd=ROOT,
                           timeout=120)      # a guard against a hang, not a measure of speed
        peak_mb = int(peak_file.read_text()) / 1024.0 if peak_file.exists() else None
    return r.returncode, r.stdout, r.stderr, peak_mb


CLI_CASES = {
    "alias_bomb": _bomb_text(*BOMB_PLACES[0][:2]),
    "deep_nesting": DEEP["flow_list"],
    "huge_integer": _with(*HUGE_INTEGERS["5000_digits"][:2]),
    "corner_deg_0": _with(*CONVERT_WOULD_REFUSE["corner_deg_0"][0]),
    "biarc_bogus": _with(*CONVERT_WOULD_REFUSE["biarc_bogus"][0]),
    "non_mapping_root": OTHER_REFUSALS["root_list"][0],
    "tag": OTHER_REFUSALS["tag_python"][0],
    "nul_byte": OTHER_REFUSALS["nul_byte"][0],
}


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_machines_check_in_a_child_exits_1_with_one_line(tmp_path, case):
    path = _write(tmp_path, CLI_CASES[case], f"{case}.yaml")
    status, out, err, peak_mb = _machines_check(path)
    assert status == 1, (status, err)
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{path}: "), err
    assert peak_mb is None or peak_mb < CHILD_MAX_RSS_MB, peak_mb


def test_every_shipped_machine_passes_machines_check():
    status, out, err, _ = _machines_check(*(p for _, p in SHIPPED))
    assert status == 0, err
    assert out.count(": ok") == len(SHIPPED) >= 4


def test_readme_states_the_bounds_the_code_has():
    readme = (ROOT / "machines" / "README.md").read_text()
    for figure in (f"{schema.MAX_FILE_BYTES // 1024} KiB", f"{schema.MAX_DEPTH} levels", f"{schema.MAX_NODES} values",
                   f"{schema.MAX_KEY_CHARS} characters", f"{schema.MAX_SCALAR_CHARS} characters",
                   f"{schema.SHOWN_CHARS} characters", f"{schema.MAX_NAME_CHARS} characters",
                   f"{schema.MAX_TEXT_CHARS} characters", f"{schema.MAX_MAGNITUDE:g}", f"{schema.MIN_POSITIVE:g}"):
        assert figure in readme, figure
    assert "aliases" in readme and "anchors" in readme and "machines check" in readme
