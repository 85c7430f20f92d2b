"""A run that ends in a block 1000 times shorter than the one before it (issue 11, bench_short_blocks' million).

Lines 810490-810520 of ``tiny_block_text(machine, 1, n_blocks=1000000, feed=1000, shape="line")``: the zigzag
line turns back after line 810505, a 31 nm block (what the fold leaves of the block that crosses it) after a
34 um one.  Grading cannot split the 34 um block into parts within a factor 2 of 31 nm (at most 256 parts), so
the subdivision's end tangent, the parabola through the three end points at u = 0, 1, 2, pointed backwards:
the curve ran past the end and back, and the time law refused the kink at line 810506 on three machines with
both schemes.  The end tangent is now the chord-length parabola's there (``subdivision.polygon.
uneven_end_tangents``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.subdivision import build_subdivision
from cncmotion.interpolate.subdivision.polygon import UNEVEN_END_RATIO, uneven_end_tangents
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.synthetic import tiny_block_text
from cncmotion.timelaw.plan import TOLERANCE, ratio_components

MACHINES = ("xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head")
WINDOW = (810490, 810520)


@lru_cache(maxsize=None)
def window_text(machine_name: str, exact_path: bool) -> str:
    text = tiny_block_text(load_machine(machine_name), 1, n_blocks=1_000_000, feed=1000, shape="line", lines=WINDOW)
    return text.replace("G1 F1000", "G61 G1 F1000") if exact_path else text


def test_the_window_holds_the_31_nm_block_before_the_turn():
    text = window_text("xyzac-trt", False).splitlines()
    assert len(text) == 3 + 31 + 1 and text[1].startswith("G0 ")
    rows = [text[1][3:]] + text[3:34]                       # the G0's point, then line 810490 .. 810520
    xyz = np.array([[float(w[1:]) for w in row.split()[:3]] for row in rows])
    length = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    assert 25e-6 < length[15] < 40e-6 and length[14] > 1000 * length[15]      # line 810505 after line 810504
    step = np.diff(xyz, axis=0)
    assert np.dot(step[15], step[16]) < 0                                      # line 810506 turns back


@pytest.mark.parametrize("exact_path", [False, True], ids=["G64", "G61"])
@pytest.mark.parametrize("scheme", ["6point", "4point"])
@pytest.mark.parametrize("machine_name", MACHINES)
def test_a_run_ending_in_a_31_nm_block_plans_within_the_limits(machine_name, scheme, exact_path):
    """Every machine, both schemes, under G64 and G61 (where nothing may be left out): planned, every joint's v,
    a and jerk within the time law's tolerance of its limit, in range, and in a time of the linear
    interpolator's order (it was refused)."""
    machine = load_machine(machine_name)
    program = parse_text(window_text(machine_name, exact_path), f"{machine_name}-window.ngc")
    traj = plan_motion(program, machine, "subdivision", {"scheme": scheme})
    v, a, j = ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1.0 + TOLERANCE
    machine.check_limits(traj.joints)
    linear = plan_motion(program, machine, "linear")
    assert traj.duration_s < 4.0 * linear.duration_s, (traj.duration_s, linear.duration_s)
    np.testing.assert_allclose(traj.joints[-1], linear.joints[-1], atol=1e-7)    # ends where the program does


def _line_keys(lengths):
    """Collinear keys with the given block lengths (mm), orientation fixed."""
    tip = np.concatenate(([0.0], np.cumsum(lengths)))[:, None] * np.array([0.6, 0.8, 0.0])
    return KeyPoses(tip_mm=tip, quat=np.tile([0.0, 0.0, 0.0, 1.0], (tip.shape[0], 1)),
                    joints=np.zeros((tip.shape[0], 5)))


@pytest.mark.parametrize("scheme", ["6point", "4point"])
def test_the_tip_runs_forward_to_a_tiny_end_block_on_a_straight_line(scheme):
    """On a straight line ending (and starting) in a block 1000 times shorter than its neighbour, the tip moves
    forward along the line everywhere, also inside the tiny blocks (with the parabola at u = 0, 1, 2 its speed
    along the line turned negative there), and stays on the line."""
    lengths = [3e-5] + [0.03] * 6 + [3e-5]
    keys = _line_keys(lengths)
    path = build_subdivision(keys, {"scheme": scheme})
    u = np.linspace(path.knots[0], path.knots[-1], 20001)
    direction = np.array([0.6, 0.8, 0.0])
    assert np.all(path(u, 1).tip_mm @ direction > 0.0)
    tip = path(u).tip_mm
    assert np.abs(tip - np.outer(tip @ direction, direction)).max() < 1e-9
    # the same keys without grading (grade 0: the dissertation's scheme, its parabola ends) still turn back
    ungraded = build_subdivision(keys, {"scheme": scheme, "grade": 0})
    assert np.any(ungraded(u[u <= ungraded.knots[-1]], 1).tip_mm @ direction < 0.0)


def test_uneven_end_tangents_leave_even_ends_to_the_parabola_and_reduce_to_it():
    p = np.array([[0.0, 0.0], [1.0, 0.2], [2.5, 0.1], [3.0, 0.0]])
    assert uneven_end_tangents(p, np.array([1.0, 2.0, 1.0])) == (None, None)       # ratios 2 and 2: unchanged
    start, end = uneven_end_tangents(p, np.array([1.0, UNEVEN_END_RATIO * 1.01, 2.0]))
    assert end is None
    # the chord-length parabola's tangent: with h1 = 1, h2 = 2.525 it differs from the uniform one
    h1, h2 = 1.0, UNEVEN_END_RATIO * 1.01
    want = (-(2 * h1 + h2) / (h1 + h2) * p[0] + (h1 + h2) / h2 * p[1] - h1 * h1 / (h2 * (h1 + h2)) * p[2])
    np.testing.assert_allclose(start, want, rtol=1e-15)
    assert not np.allclose(start, 0.5 * (-3 * p[0] + 4 * p[1] - p[2]))
