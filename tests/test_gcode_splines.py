"""G5 / G5.1 splines (gcode.splines): the biarcs LinuxCNC's canon moves along lie on the programmed Bezier,
meet tangentially, end on the programmed point; where rs274 is installed its NURBS_FEED calls and every
other motion come in the same order.  The spline errors are in test_gcode_execute's error table."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.gcode.splines import knot_vector, point, spline_pieces

from gcode_helpers import RS274, assert_same_motions, program_motions, rs274_motions, run_rs274


def bezier(points, t):
    p = np.asarray(points, dtype=float)
    if len(p) == 3:
        return ((1 - t) ** 2)[:, None] * p[0] + (2 * t * (1 - t))[:, None] * p[1] + (t ** 2)[:, None] * p[2]
    return (((1 - t) ** 3)[:, None] * p[0] + (3 * t * (1 - t) ** 2)[:, None] * p[1]
            + (3 * t ** 2 * (1 - t))[:, None] * p[2] + (t ** 3)[:, None] * p[3])


def arc_points(prog):
    """Dense points along the moves of the program's spline rows, and the unit directions at each join."""
    rows = np.flatnonzero(prog.extra["spline"] > 0)
    pts, joins = [], []
    for b in rows:
        s, e = prog.end[b - 1, :2], prog.end[b, :2]
        if prog.motion[b] in (2, 3):
            c = prog.arc_center[b, :2]
            a0, a1 = np.arctan2(*(s - c)[::-1]), np.arctan2(*(e - c)[::-1])
            ccw = prog.motion[b] == 3
            sweep = (a1 - a0) % (2 * np.pi) if ccw else -((a0 - a1) % (2 * np.pi))
            r = np.hypot(*(s - c))
            t = a0 + sweep * np.linspace(0, 1, 20)
            pts.append(c + r * np.stack([np.cos(t), np.sin(t)], axis=1))
            turn = 1 if ccw else -1
            joins.append((turn * np.array([-(s - c)[1], (s - c)[0]]) / r, turn * np.array([-(e - c)[1], (e - c)[0]]) / r))
        else:
            d = (e - s) / np.hypot(*(e - s))
            pts.append(s + np.linspace(0, 1, 20)[:, None] * (e - s))
            joins.append((d, d))
    return np.vstack(pts), joins


@pytest.mark.parametrize("text, control", [
    ("G21 G17\nG0 X1 Y2\nF100\nG5.1 X11 Y2 I4 J6\nM2\n", [(1, 2), (5, 8), (11, 2)]),
    ("G21 G17\nG0 X0 Y0\nF100\nG5 X10 Y0 I2 J5 P-3 Q4\nM2\n", [(0, 0), (2, 5), (7, 4), (10, 0)]),
])
def test_biarcs_follow_the_bezier_and_meet_tangentially(text, control):
    prog = parse_text(text, "t.ngc")
    rows = np.flatnonzero(prog.extra["spline"] > 0)
    assert len(rows) >= 4 * len(control)  # 4 x (control points) steps, one or two moves each
    np.testing.assert_allclose(prog.end[rows[-1], :2], control[-1], atol=1e-12)
    pts, joins = arc_points(prog)
    curve = bezier(control, np.linspace(0, 1, 20001))
    gap = np.min(np.hypot(pts[:, None, 0] - curve[None, :, 0], pts[:, None, 1] - curve[None, :, 1]), axis=1)
    assert gap.max() < 2e-3 * np.ptp(np.asarray(control, float), axis=0).max()
    for (_, end_dir), (start_dir, _) in zip(joins, joins[1:]):
        assert float(np.dot(end_dir, start_dir)) == pytest.approx(1.0, abs=1e-4)
    assert prog.extra["spline_order"][rows[0]] == len(control)


def test_g5_without_i_j_continues_from_the_last_p_q():
    a = parse_text("G17\nG0 X0 Y0\nF100\nG5 X10 Y0 I2 J5 P-3 Q4\nG5 X20 Y0 P-3 Q-4\nM2\n", "t.ngc")
    b = parse_text("G17\nG0 X0 Y0\nF100\nG5 X10 Y0 I2 J5 P-3 Q4\nG5 X20 Y0 I3 J-4 P-3 Q-4\nM2\n", "t.ngc")
    np.testing.assert_array_equal(a.end, b.end)
    np.testing.assert_array_equal(np.nan_to_num(a.arc_center), np.nan_to_num(b.arc_center))


def test_clamped_uniform_knots_and_end_points():
    assert knot_vector(2, 3) == [0, 0, 0, 1, 1, 1]
    assert knot_vector(4, 3) == [0, 0, 0, 1, 2, 3, 3, 3]
    cps = [(0, 0), (1, 2), (3, 2), (4, 0), (6, 1)]
    kv = knot_vector(len(cps) - 1, 3)
    assert point(0.0, 3, cps, kv) == pytest.approx((0, 0))
    assert point(3.0, 3, cps, kv) == pytest.approx((6, 1))
    assert spline_pieces(cps, 3)[-1][1] == (6, 1)


@pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")
def test_nurbs_feeds_and_other_moves_in_rs274s_order(tmp_path):
    text = ("G20 G17 G90\nG0 X0 Y0 Z.1\nG1 Z-.01 F20\nG5.1 X1 Y0 I.5 J.5\nG5.1 X2 Y1 I.5 J-.5\nG1 X2 Y2\n"
            "G5 X3 Y3 I0 J1 P-1 Q0\nG5 X4 Y4 P0 Q-1\nG2 X5 Y3 R1\nG0 Z.1\nM2\n")
    path = tmp_path / "splines.ngc"
    path.write_text(text)
    calls, other = run_rs274(path)
    theirs = rs274_motions(calls)
    assert sum(t[0] == "N" for t in theirs) == 4, other
    assert_same_motions(program_motions(parse_text(text, str(path))), theirs)
