"""Helpers for the G-code tests: the real-program folder, and LinuxCNC's ``rs274 -g`` as a reference.

``rs274 -g FILE`` (stdin closed, no ini/tool table needed here) prints one canonical call per line,
``   12 N..... STRAIGHT_FEED(1.0000, 0.0000, ...)``, in program units with 4 decimals.
"""

from __future__ import annotations

import atexit
import math
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

NCFILES = Path(__file__).resolve().parents[2] / "shared" / "ncfiles"
PROGRAMS = Path(__file__).resolve().parents[1] / "programs"
RS274 = shutil.which("rs274")
MM_PER_INCH = 25.4

_CANON = re.compile(r"^\s*\d+\s+N\S*\s+([A-Z0-9_]+)\((.*)\)\s*$")


_HOME = []


def _rs274_home():
    """A HOME of this test run's own for rs274: it keeps its tool table in ``$HOME/.tool.mmap`` and truncates
    it on every run, so rs274 runs of other processes sharing one HOME would read each other's tools."""
    if not _HOME:
        _HOME.append(tempfile.mkdtemp(prefix="cncmotion-rs274-home-"))
        atexit.register(shutil.rmtree, _HOME[0], True)
    return _HOME[0]


RS274_RETRIED = []
"""Programs rs274 printed no canonical call for at first and was run again for (under heavy load its output
came back empty now and then)."""


def run_rs274(path: Path, timeout=120) -> tuple[list[tuple[str, str]], str]:
    """Canonical calls printed by ``rs274 -g path`` as (name, argument text), and the other output
    lines (rs274's error messages) joined.  Output without a single canonical call (every run prints
    at least the start-up calls) is taken for a lost run: rs274 runs once more, and the path is kept in
    ``RS274_RETRIED``."""
    calls, other = _rs274_once(path, timeout)
    if not calls:
        RS274_RETRIED.append(str(path))
        calls, other = _rs274_once(path, timeout)
    return calls, other


def _rs274_once(path, timeout):
    proc = subprocess.run([RS274, "-g", str(path)], stdin=subprocess.DEVNULL, capture_output=True,
                          text=True, timeout=timeout, env=dict(os.environ, HOME=_rs274_home()))
    calls, other = [], []
    for line in (proc.stdout + proc.stderr).splitlines():
        m = _CANON.match(line)
        if m:
            calls.append((m.group(1), m.group(2)))
        elif line.strip() and line.strip() != "executing":
            other.append(line)
    return calls, "\n".join(other)


def rs274_motions(calls):
    """From rs274's calls: a list of motions (kind, numbers in mm/deg, feed in effect in mm/min or the
    inverse-time rate rs274 prints, inverse_time flag).  kind is 'T' (traverse), 'F' (feed), 'A' (arc), 'P'
    (a G38.x ``STRAIGHT_PROBE``: its end point and feed) or 'N' (a G5 / G5.1 spline: rs274 prints
    ``NURBS_FEED(order, ...)`` without its points, so only the order is compared; the spline's own moves are
    tested against their known answers in test_gcode_splines).  A feed between ``START_SPEED_FEED_SYNC(K, 0)``
    and ``STOP_SPEED_FEED_SYNCH`` (G33) is timed by the spindle: its feed is K times the spindle speed.  An
    ``ARC_FEED`` whose centre is its start and end point (to the printed precision; the zero-radius arcs
    cutter compensation makes where the tool radius equals the arc's) is the straight feed along its axis."""
    inch = False
    feed = math.nan
    inverse = False
    rpm = 0.0
    pitch = None
    plane = "XY"
    at = np.zeros(6)  # the current point (mm, deg)
    out = []
    for name, args in calls:
        if name == "USE_LENGTH_UNITS":
            inch = "INCHES" in args
        elif name == "SELECT_PLANE":
            plane = args.split("_")[-1]
        elif name == "SET_SPINDLE_SPEED":
            rpm = float(args.split(",")[-1])
        elif name == "START_SPEED_FEED_SYNC":
            pitch = float(args.split(",")[0])
        elif name == "STOP_SPEED_FEED_SYNCH":
            pitch = None
        elif name == "SET_FEED_RATE":
            feed = float(args)
        elif name == "COMMENT" and "feed mode set to inverse time" in args:
            inverse = True
        elif name == "COMMENT" and "feed mode set to units per minute" in args:
            inverse = False
        elif name == "NURBS_FEED":
            k = MM_PER_INCH if inch else 1.0
            out.append(("N", np.array([float(args.split(",")[0])]), feed * k, inverse, inch, 0.5e-4 * k))
        elif name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED", "STRAIGHT_PROBE"):
            nums = [float(x) for x in args.split(",")]
            k = 1.0 if not inch else MM_PER_INCH
            if name == "ARC_FEED":
                # first_end, second_end, first_axis, second_axis, rotation, axis_end, a, b, c
                lin = np.array(nums[:4] + [nums[5]]) * k
                vals = (lin[0], lin[1], lin[2], lin[3], nums[4], lin[4], *nums[6:9])
                first, second, axis = _ARC_AXES[plane]
                end = np.empty(6)
                end[[first, second, axis]] = lin[[0, 1, 4]]
                end[3:] = nums[6:9]
                tol = 0.5e-4 * k * 1.01
                if max(abs(lin[0] - lin[2]), abs(lin[1] - lin[3]), abs(at[first] - lin[2]),
                       abs(at[second] - lin[3])) <= tol:
                    kind, vals = "F", tuple(end)  # a zero-radius arc: the straight feed along its axis
                else:
                    kind = "A"
            else:
                vals = tuple(np.array(nums[:3]) * k) + tuple(nums[3:6])
                end = np.array(vals)
                kind = {"STRAIGHT_TRAVERSE": "T", "STRAIGHT_FEED": "F", "STRAIGHT_PROBE": "P"}[name]
            f = feed * k  # under G93 rs274 prints F times the move length, in program units too
            f_tol = 0.5e-4 * k  # half the printed unit
            if pitch is not None and kind != "T":  # K printed to 6 decimals, S to 4
                f, f_tol = pitch * rpm * k, (0.5e-6 * rpm + 0.5e-4 * abs(pitch)) * k
            out.append((kind, np.array(vals, dtype=float), f if kind != "T" else math.nan, inverse, inch, f_tol))
            at = end
    return out


_PLANE = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
_ARC_AXES = {"XY": (0, 1, 2), "XZ": (2, 0, 1), "YZ": (1, 2, 0)}  # ARC_FEED's (first, second, axis) per plane


def program_motions(prog):
    """The same list from a cncmotion Program (feed under G93 converted to rs274's rate: F times the
    XYZ length of the move, or of the rotary move when XYZ stays, at least 0.1).  A G38.x probe move is a
    'P'; the back-off after it (standalone rs274's model of the probe's trip, which it moves without printing)
    is left out."""
    out = []
    start = np.zeros(6)
    offset = prog.extra.get("work_offset")
    spline = prog.extra.get("spline")
    probe = prog.extra.get("probe")
    for i in range(prog.n_blocks):
        end = prog.end[i] - (offset[i] if offset is not None else 0.0)  # program coordinates, as rs274 prints
        m = int(prog.motion[i])
        if probe is not None and probe[i]:
            if probe[i] == 1:
                out.append(("P", np.array(end, dtype=float), float(prog.feed[i]), False))
        elif spline is not None and spline[i]:  # one 'N' for the moves of one G5 / G5.1
            if i == 0 or spline[i - 1] != spline[i]:
                out.append(("N", np.array([float(prog.extra["spline_order"][i])]), float(prog.feed[i]), False))
        elif m >= 0:
            if m == 2 or m == 3:
                a1, a2, an = _PLANE[int(prog.plane[i])]
                c = prog.arc_center[i] - (offset[i][:3] if offset is not None else 0.0)
                turns = int(prog.arc_turns[i]) * (1 if m == 3 else -1)
                vals = (end[a1], end[a2], c[a1], c[a2], turns, end[an], *end[3:6])
                kind = "A"
            else:
                vals = tuple(end)
                kind = "T" if m == 0 else "F"
            feed = float(prog.feed[i])
            inverse = prog.feed_mode[i] == 93
            if kind != "T" and inverse:
                feed = max(0.1, feed * _move_length(prog, i, start, end))
            out.append((kind, np.array(vals, dtype=float), feed if kind != "T" else math.nan, inverse))
        start = end
    return out


def _move_length(prog, i, start, end):
    d = end - start  # (a change of offset between the two blocks is not a move: not met under G93 here)
    if int(prog.motion[i]) >= 2:
        a1, a2, an = _PLANE[int(prog.plane[i])]
        offset = prog.extra.get("work_offset")
        c = prog.arc_center[i] - (offset[i][:3] if offset is not None else 0.0)
        r = math.hypot(start[a1] - c[a1], start[a2] - c[a2])
        t0 = math.atan2(start[a2] - c[a2], start[a1] - c[a1])
        t1 = math.atan2(end[a2] - c[a2], end[a1] - c[a1])
        ccw = prog.motion[i] == 3
        sweep = (t1 - t0) % (2 * math.pi) if ccw else (t0 - t1) % (2 * math.pi)
        if sweep == 0:
            sweep = 2 * math.pi
        sweep += 2 * math.pi * (int(prog.arc_turns[i]) - 1)
        return math.hypot(r * sweep, d[an])
    lin = math.sqrt(float(np.sum(d[:3] ** 2)))
    return lin if lin > 0 else math.sqrt(float(np.sum(d[3:] ** 2)))


def assert_error_at(text, line, col, fragment, filename="t.ngc", **parse_kw):
    """cncmotion refuses ``text`` with a GCodeError at ``filename:line:col`` whose message holds ``fragment``."""
    import pytest

    from cncmotion.errors import GCodeError
    from cncmotion.gcode import parse_text

    with pytest.raises(GCodeError) as info:
        parse_text(text, filename, **parse_kw)
    e = info.value
    assert (e.filename, e.line, e.col) == (filename, line, col), str(e)
    assert fragment in str(e)


def assert_reads_as_rs274(text, path, **parse_kw):
    """Write ``text`` to ``path``, run ``rs274 -g`` on it and assert it ends and cncmotion reads it with the
    same motion (``parse_kw`` for ``parse_text``: a tool table, ...)."""
    from cncmotion.gcode import parse_text

    path.write_text(text)
    calls, other = run_rs274(path)
    assert any(n == "PROGRAM_END" for n, _ in calls), other
    assert_same_motions(program_motions(parse_text(text, str(path), **parse_kw)), rs274_motions(calls))


def assert_same_motions(ours, theirs, inch_tol=False):
    """Equal sequences to rs274's printed precision (4 decimals in program units)."""
    assert len(ours) == len(theirs), f"{len(ours)} motions read, rs274 printed {len(theirs)}"
    if ours and all(len(o[1]) == len(t[1]) for o, t in zip(ours, theirs)):  # one array test, then the details
        tol = np.array([0.5e-4 * (MM_PER_INCH if t[4] else 1.0) + 1e-9 for t in theirs]) * 1.01
        width = max(len(o[1]) for o in ours)
        if width:
            a = np.array([np.pad(o[1], (0, width - len(o[1]))) for o in ours])
            b = np.array([np.pad(t[1], (0, width - len(t[1]))) for t in theirs])
            fa = np.array([o[2] for o in ours])
            fb = np.array([t[2] for t in theirs])
            ftol = np.array([t[5] for t in theirs]) * 1.01 + 1e-9
            moving = np.array([t[0] != "T" for t in theirs])
            same = ([o[0] for o in ours] == [t[0] for t in theirs] and [o[3] for o in ours] == [t[3] for t in theirs]
                    and bool((np.abs(a - b) <= tol[:, None]).all())
                    and bool((np.abs(fa - fb)[moving] <= ftol[moving] + 1e-12).all()))
            if same:
                return
    for k, (o, t) in enumerate(zip(ours, theirs)):
        assert o[0] == t[0], f"motion {k}: kind {o[0]} vs rs274 {t[0]}"
        tol = 0.5e-4 * (MM_PER_INCH if t[4] else 1.0) + 1e-9
        np.testing.assert_allclose(o[1], t[1], rtol=0, atol=tol * 1.01, err_msg=f"motion {k} end point")
        assert o[3] == t[3], f"motion {k}: feed mode"
        if o[0] != "T":
            np.testing.assert_allclose(o[2], t[2], rtol=0, atol=t[5] * 1.01 + 1e-9 + 1e-12,
                                       err_msg=f"motion {k} feed")
