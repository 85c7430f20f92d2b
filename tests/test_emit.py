"""Emitters: header content, column order, exact round trips, halstreamer limits, determinism, atomicity."""

from __future__ import annotations

import json
import os
import re
import time
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncmotion import __version__
from cncmotion.emit import FORMATS, StreamFormatError, StreamMeta, read_stream, write_stream
from cncmotion.emit import halstreamer as hs
from cncmotion.emit import _common
from cncmotion.errors import OutputError

JOINTS = ("x", "y", "z", "a", "c")
UNITS = ("mm", "mm", "mm", "deg", "deg")
EXT = {"halstreamer": "txt", "csv": "csv", "npy": "npy", "npz": "npz"}


def make_meta(n_joints=5, **kw):
    names = JOINTS if n_joints == 5 else tuple(f"j{i}" for i in range(n_joints))
    units = UNITS if n_joints == 5 else ("mm",) * n_joints
    args = dict(machine="xyzac-trt", program="programs/square-ac.ngc", period_s=0.001, joint_names=names,
                units=units, extra={"interpolator": "linear", "corner_deg": 5.0})
    args.update(kw)
    return StreamMeta(**args)


def awkward_values(m=200, seed=7):
    """Smooth curves plus values that print badly: negatives, C past 360, tiny numbers, exact zeros."""
    if m < 14:
        raise ValueError("awkward_values needs m >= 14")
    rng = np.random.default_rng(seed)
    t = np.arange(m) * 0.001
    v = np.column_stack([123.456 + 50 * np.sin(3 * t), -0.1 - 7 * np.cos(2 * t), 3e-7 * np.sin(40 * t),
                         -30 + 20 * np.sin(t), 370 + 1000 * t ** 2])
    v[:8, 2] = [0.0, 1e-12, -1e-12, 5e-29, 0.1, -2.5e-7, 1e-300, 2.0 ** -1074]
    v[8:12] = rng.normal(size=(4, 5)) * 10.0 ** rng.integers(-8, 6, size=(4, 5))
    v[-1] = v[-2]                      # ends at rest on the final pose, as a stream should
    return t, v


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_is_exact_for_every_format(tmp_path, fmt):
    t, v = awkward_values()
    meta = make_meta()
    path = tmp_path / f"out.{EXT[fmt]}"
    write_stream(path, fmt, t, v, meta)
    back = read_stream(path)
    assert back.fmt == fmt
    assert back.values.dtype == np.float64 and back.values.shape == v.shape
    assert np.array_equal(back.values, v)          # bit for bit: %.17g text and binary are exact
    assert np.array_equal(back.t_s, t)
    assert back.meta == meta
    assert back.joint_names == JOINTS
    assert read_stream(path, fmt).fmt == fmt
    other = next(f for f in FORMATS if f != fmt)
    with pytest.raises(StreamFormatError):
        read_stream(path, other)


def test_halstreamer_header_and_lines(tmp_path):
    t, v = awkward_values(m=50)
    path = tmp_path / "s.txt"
    write_stream(path, "halstreamer", t, v, make_meta())
    raw = path.read_bytes()
    assert raw.endswith(b"\n") and not raw.endswith(b"\n\n")
    lines = raw.decode().split("\n")[:-1]
    header = [ln for ln in lines if ln.startswith("#")]
    data = [ln for ln in lines if not ln.startswith("#")]
    assert lines[:len(header)] == header                 # header first, then only data
    text = "\n".join(header)
    assert header[0].startswith(f"# cncmotion {__version__} ")
    for expected in ("# machine: xyzac-trt", "# program: programs/square-ac.ngc", "# period_s: 0.001",
                     "# samples: 50", "# joints: x y z a c", "# units: mm mm mm deg deg",
                     "# number format: %.17g", "cfg=fffff", "# extra.interpolator: linear",
                     "# extra.corner_deg: 5.0"):
        assert expected in text
    meta_line = next(ln for ln in header if ln.startswith(hs.META_PREFIX))
    assert json.loads(meta_line[len(hs.META_PREFIX):])["joint_names"] == list(JOINTS)
    assert len(data) == 50
    number = r"-?[0-9.]+(e[+-][0-9]+)?"
    row = re.compile(rf"{number}( {number}){{4}}\Z")       # single spaces, 5 fields, no time column
    for k, ln in enumerate(data):
        assert row.match(ln), ln
        assert [float(x) for x in ln.split(" ")] == v[k].tolist()    # joint order = columns of values
        assert len(ln) <= hs.MAX_LINE_CHARS
    assert all(len(ln) <= hs.MAX_LINE_CHARS for ln in header)
    assert hs.validate_file(path, 5) == 50


def test_halstreamer_field_and_line_limits(tmp_path):
    m = 4
    t = np.arange(m) * 0.001
    v21 = -np.pi * 10.0 ** np.arange(-10, 11)[None, :] * np.ones((m, 1))   # longest %.17g texts
    write_stream(tmp_path / "21.txt", "halstreamer", t, v21, make_meta(21))
    assert hs.validate_file(tmp_path / "21.txt", 21) == m
    assert max(len(ln) for ln in (tmp_path / "21.txt").read_text().splitlines()) <= hs.MAX_LINE_CHARS
    with pytest.raises(OutputError, match="at most 21"):
        write_stream(tmp_path / "22.txt", "halstreamer", t, np.zeros((m, 22)), make_meta(22))
    assert not (tmp_path / "22.txt").exists()
    with pytest.raises(OutputError, match="exceeds"):
        write_stream(tmp_path / "long.txt", "halstreamer", t, np.zeros((m, 5)), make_meta(program="p" * 4000))
    assert os.listdir(tmp_path) == ["21.txt"]
    # csv has no field limit
    write_stream(tmp_path / "22.csv", "csv", t, np.ones((m, 22)), make_meta(22))
    assert read_stream(tmp_path / "22.csv").values.shape == (m, 22)


def test_header_values_cannot_break_lines(tmp_path):
    t, v = awkward_values(m=20)
    path = tmp_path / "s.txt"
    meta = make_meta(program="evil\n1 2 3 4 5\r\n#x", machine="m\x00", extra={"note\nkey": "a\nb"})
    write_stream(path, "halstreamer", t, v, meta)
    assert hs.validate_file(path, 5) == 20             # no injected data line
    assert read_stream(path).meta == meta


def test_precision_option_rounds_and_is_what_is_read_back(tmp_path):
    t, v = awkward_values(m=30)
    path = tmp_path / "s10.txt"
    write_stream(path, "halstreamer", t, v, make_meta(), precision=10)
    back = read_stream(path).values
    expected = np.array([[float("%.10g" % x) for x in row] for row in v])
    assert np.array_equal(back, expected)
    assert "# number format: %.10g" in path.read_text()
    for bad in (8, 18, 10.0, True):
        with pytest.raises(OutputError, match="precision"):
            write_stream(tmp_path / "bad.txt", "halstreamer", t, v, make_meta(), precision=bad)


def test_negative_zero_is_written_as_zero(tmp_path):
    v = np.array([[-0.0, 1.0], [0.0, -0.0]])
    write_stream(tmp_path / "z.txt", "halstreamer", None, v, make_meta(2))
    data = [ln for ln in (tmp_path / "z.txt").read_text().splitlines() if not ln.startswith("#")]
    assert data == ["0 1", "0 0"]


def test_csv_header_row_and_columns(tmp_path):
    t, v = awkward_values(m=20)
    path = tmp_path / "s.csv"
    write_stream(path, "csv", t, v, make_meta())
    lines = path.read_text().splitlines()
    assert lines[0] == "t,x,y,z,a,c"
    assert len(lines) == 21
    for k, ln in enumerate(lines[1:]):
        fields = ln.split(",")
        assert float(fields[0]) == t[k] and fields[0] == repr(float(t[k]))   # shortest exact time text
        assert [float(x) for x in fields[1:]] == v[k].tolist()
    side = json.loads((tmp_path / "s.csv.json").read_text())
    assert side["meta"]["units"] == list(UNITS) and side["samples"] == 20 and side["bytes"] == path.stat().st_size


def test_npy_and_npz_are_plain_numpy(tmp_path):
    t, v = awkward_values(m=20)
    write_stream(tmp_path / "s.npy", "npy", t, v, make_meta())
    write_stream(tmp_path / "s.npz", "npz", t, v, make_meta())
    data = np.load(tmp_path / "s.npy")
    assert data.dtype == np.float64 and data.shape == (20, 6)
    assert np.array_equal(data[:, 0], t) and np.array_equal(data[:, 1:], v)
    with np.load(tmp_path / "s.npz") as z:
        assert sorted(z.files) == ["data", "meta"]
        assert np.array_equal(z["data"], data)
        assert json.loads(str(z["meta"]))["machine"] == "xyzac-trt"
    with zipfile.ZipFile(tmp_path / "s.npz") as zf:
        assert all(info.date_time == (1980, 1, 1, 0, 0, 0) for info in zf.infolist())


def test_sidecar_must_belong_to_its_file(tmp_path):
    t, v = awkward_values(m=20)
    for fmt in ("csv", "npy"):
        path = tmp_path / f"s.{EXT[fmt]}"
        write_stream(path, fmt, t, v, make_meta())
        write_stream(tmp_path / "other", fmt, t, v + 1.0, make_meta())
        os.replace(tmp_path / "other", path)               # new data, stale sidecar
        with pytest.raises(StreamFormatError, match="does not describe"):
            read_stream(path)
        os.unlink(str(path) + ".json")
        assert read_stream(path).meta is None              # a file from elsewhere: data without metadata
        assert np.array_equal(read_stream(path).values, v + 1.0)


def test_truncated_halstreamer_file_is_detected(tmp_path):
    t, v = awkward_values(m=20)
    path = tmp_path / "s.txt"
    write_stream(path, "halstreamer", t, v, make_meta())
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:-3]))
    with pytest.raises(StreamFormatError, match="declares 20 samples"):
        read_stream(path)


@pytest.mark.parametrize("fmt", FORMATS)
def test_deterministic_bytes(tmp_path, fmt, monkeypatch):
    t, v = awkward_values()
    a, b = tmp_path / f"a.{EXT[fmt]}", tmp_path / f"b.{EXT[fmt]}"
    write_stream(a, fmt, t, v, make_meta())
    real_time = time.time
    monkeypatch.setattr(time, "time", lambda: real_time() + 86400 * 400)    # a later day and year
    write_stream(b, fmt, t, v, make_meta(), chunk_lines=7)                   # and other chunking
    assert a.read_bytes() == b.read_bytes()
    if fmt in ("csv", "npy"):
        side_a = json.loads((tmp_path / f"a.{EXT[fmt]}.json").read_text())
        side_b = json.loads((tmp_path / f"b.{EXT[fmt]}.json").read_text())
        assert side_a["sha256"] == side_b["sha256"]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_refused_before_writing(tmp_path, fmt, bad):
    t, v = awkward_values(m=100)
    v[57, 3] = bad
    path = tmp_path / f"out.{EXT[fmt]}"
    with pytest.raises(OutputError, match=r"sample 57 .*joint a"):
        write_stream(path, fmt, t, v, make_meta())
    assert os.listdir(tmp_path) == []                    # no target, no temporary file
    path.write_bytes(b"previous stream")
    with pytest.raises(OutputError):
        write_stream(path, fmt, t, v, make_meta())
    assert path.read_bytes() == b"previous stream"
    assert os.listdir(tmp_path) == [path.name]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupt_mid_write_leaves_old_target_and_no_partial_file(tmp_path, fmt, exc, monkeypatch):
    t, v = awkward_values(m=1000)
    path = tmp_path / f"out.{EXT[fmt]}"
    write_stream(path, fmt, t, v, make_meta())
    before = {name: (tmp_path / name).read_bytes() for name in os.listdir(tmp_path)}
    calls = {"n": 0}
    real_stack = np.column_stack
    real_chunks = _common.row_chunks

    def failing_chunks(*args, **kw):                     # text formats: fail after two chunks
        for i, chunk in enumerate(real_chunks(*args, **kw)):
            if i == 2:
                raise exc("interrupted")
            yield chunk

    def failing_stack(*args, **kw):                      # binary formats: fail on the third block
        calls["n"] += 1
        if calls["n"] == 3:
            raise exc("interrupted")
        return real_stack(*args, **kw)

    monkeypatch.setattr(_common, "row_chunks", failing_chunks)
    monkeypatch.setattr(np, "column_stack", failing_stack)
    with pytest.raises(exc):
        write_stream(path, fmt, t, v + 1.0, make_meta(), chunk_lines=100)
    after = {name: (tmp_path / name).read_bytes() for name in os.listdir(tmp_path)}
    assert after == before                               # old file (and sidecar) untouched, no .part
    assert np.array_equal(read_stream(path).values, v)


def test_bad_inputs_refused(tmp_path):
    t, v = awkward_values(m=20)
    meta = make_meta()
    cases = [
        (dict(fmt="hal"), "unknown stream format"),
        (dict(values=v[:, :4]), "4 columns"),
        (dict(values=v[:, 0]), "2-D"),
        (dict(values=v[:0]), "at least one sample"),
        (dict(t_s=t[:-1]), "shape"),
        (dict(t_s=t * 2), "uniform"),
        (dict(t_s=np.where(np.arange(20) == 4, np.nan, t)), "not finite"),
        (dict(values=[["a"] * 5] * 20), "not numbers"),
        (dict(chunk_lines=0), "chunk_lines"),
    ]
    for override, message in cases:
        args = dict(path=tmp_path / "x.txt", fmt="halstreamer", t_s=t, values=v, meta=meta)
        args.update(override)
        with pytest.raises(OutputError, match=message):
            write_stream(**args)
    with pytest.raises(OutputError, match="StreamMeta"):
        write_stream(tmp_path / "x.txt", "halstreamer", t, v, {"machine": "m"})
    with pytest.raises(OutputError, match="directory"):
        write_stream(tmp_path / "missing" / "x.txt", "halstreamer", t, v, meta)
    assert os.listdir(tmp_path) == []


def test_stream_meta_validation():
    with pytest.raises(OutputError, match="one word"):
        make_meta(joint_names=("x", "y y", "z", "a", "c"))
    with pytest.raises(OutputError, match="unique"):
        make_meta(joint_names=("x", "x", "z", "a", "c"))
    with pytest.raises(OutputError, match="units for"):
        make_meta(units=("mm", "mm"))
    with pytest.raises(OutputError, match="period_s"):
        make_meta(period_s=0)
    with pytest.raises(OutputError, match="JSON"):
        make_meta(extra={"x": float("nan")})
    assert make_meta(units="mm").units == ("mm",) * 5
    meta = make_meta()
    assert StreamMeta.from_json(meta.to_json()) == meta


def test_stdout(tmp_path, capsysbinary):
    t, v = awkward_values(m=20)
    write_stream("-", "halstreamer", t, v, make_meta())
    out = capsysbinary.readouterr().out
    path = tmp_path / "s.txt"
    write_stream(path, "halstreamer", t, v, make_meta())
    assert out == path.read_bytes()


def test_progress_reports_samples_written(tmp_path):
    t, v = awkward_values(m=250)
    for fmt in FORMATS:
        seen = []
        write_stream(tmp_path / f"p.{EXT[fmt]}", fmt, t, v, make_meta(), chunk_lines=100, progress=seen.append)
        assert seen == [100, 200, 250]


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(finite, min_size=3, max_size=3), min_size=1, max_size=20))
def test_text_round_trip_of_any_double(tmp_path_factory, rows):
    v = np.array(rows, dtype=np.float64)
    meta = make_meta(3)
    d = tmp_path_factory.mktemp("h")
    for fmt in ("halstreamer", "csv"):
        path = d / f"s.{EXT[fmt]}"
        write_stream(path, fmt, None, v, meta)
        assert np.array_equal(read_stream(path).values, v)
    assert hs.validate_file(d / "s.txt", 3) == len(rows)
