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


def run_rs274(path: Path, timeout=120) -> tuple[list[tuple[str, str]], str]:
    """Canonical calls printed by ``rs274 -g path`` as (name, argument text), and the other output
    lines (rs274's error messages) joined."""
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
    inverse-time rate rs274 prints, inverse_time flag).  kind is 'T' (traverse), 'F' (feed), 'A' (arc) or 'N'
    (a G5 / G5.1 spline: rs274 prints ``NURBS_FEED(order, ...)`` without its points, so only the order is
    compared; the spline's own moves are tested against their known answers in test_gcode_splines)."""
    inch = False
    feed = math.nan
    inverse = False
    out = []
    for name, args in calls:
        if name == "USE_LENGTH_UNITS":
            inch = "INCHES" in args
        elif name == "SET_FEED_RATE":
            feed = float(args)
        elif name == "COMMENT" and "feed mode set to inverse time" in args:
            inverse = True
        elif name == "COMMENT" and "feed mode set to units per minute" in args:
            inverse = False
        elif name == "NURBS_FEED":
            out.append(("N", np.array([float(args.split(",")[0])]), feed * (MM_PER_INCH if inch else 1.0), inverse,
                        inch))
        elif name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED"):
            nums = [float(x) for x in args.split(",")]
            k = 1.0 if not inch else MM_PER_INCH
            if name == "ARC_FEED":
                # first_end, second_end, first_axis, second_axis, rotation, axis_end, a, b, c
                lin = np.array(nums[:4] + [nums[5]]) * k
                vals = (lin[0], lin[1], lin[2], lin[3], nums[4], lin[4], *nums[6:9])
                kind = "A"
            else:
                vals = tuple(np.array(nums[:3]) * k) + tuple(nums[3:6])
                kind = "T" if name == "STRAIGHT_TRAVERSE" else "F"
            f = feed * k  # under G93 rs274 prints F times the move length, in program units too
            out.append((kind, np.array(vals, dtype=float), f if kind != "T" else math.nan, inverse, inch))
    return out


_PLANE = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}


def program_motions(prog):
    """The same list from a cncmotion Program (feed under G93 converted to rs274's rate: F times the
    XYZ length of the move, or of the rotary move when XYZ stays, at least 0.1)."""
    out = []
    start = np.zeros(6)
    offset = prog.extra.get("work_offset")
    spline = prog.extra.get("spline")
    for i in range(prog.n_blocks):
        end = prog.end[i] - (offset[i] if offset is not None else 0.0)  # program coordinates, as rs274 prints
        m = int(prog.motion[i])
        if spline is not None and spline[i]:  # one 'N' for the moves of one G5 / G5.1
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
            moving = np.array([t[0] != "T" for t in theirs])
            same = ([o[0] for o in ours] == [t[0] for t in theirs] and [o[3] for o in ours] == [t[3] for t in theirs]
                    and bool((np.abs(a - b) <= tol[:, None]).all())
                    and bool((np.abs(fa - fb)[moving] <= tol[moving] + 1e-12).all()))
            if same:
                return
    for k, (o, t) in enumerate(zip(ours, theirs)):
        assert o[0] == t[0], f"motion {k}: kind {o[0]} vs rs274 {t[0]}"
        tol = 0.5e-4 * (MM_PER_INCH if t[4] else 1.0) + 1e-9
        np.testing.assert_allclose(o[1], t[1], rtol=0, atol=tol * 1.01, err_msg=f"motion {k} end point")
        assert o[3] == t[3], f"motion {k}: feed mode"
        if o[0] != "T":
            np.testing.assert_allclose(o[2], t[2], rtol=0, atol=tol * 1.01 + 1e-12,
                                       err_msg=f"motion {k} feed")
