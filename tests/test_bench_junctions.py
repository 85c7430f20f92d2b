"""benchmarks/bench_junctions.py's 7-segment time on cases with a known answer, and its junction kinds on a small
program (each kind where the program puts it)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_junctions import junction_kinds, seven_segment_time  # noqa: E402
from cncmotion.blocks.segment import motion_blocks  # noqa: E402
from cncmotion.gcode import parse_text  # noqa: E402
from cncmotion.machine import load_machine  # noqa: E402
from cncmotion.pipeline import plan_motion  # noqa: E402
from test_linear_blend import TINY_BLOCKS  # noqa: E402


def _simulated_time(length, v, a, j, dt=1e-5):
    """Time of the bang-bang jerk profile that reaches the peak speed of ``seven_segment_time`` (found by
    bisection on the simulated distance), integrated in steps of dt: an independent check of the closed form."""
    def run(peak):
        t_j = min(a / j, math.sqrt(peak / j))
        t_a = max(0.0, peak / (j * t_j) - t_j)               # time at constant acceleration
        ramp = [(j, t_j), (0.0, t_a), (-j, t_j)]
        total_ramp = 2 * t_j + t_a
        distance = peak * total_ramp                          # accel + decel (average speed peak / 2 each)
        cruise = max(0.0, (length - distance) / peak)
        return 2 * total_ramp + cruise, ramp, cruise

    lo, hi = 0.0, v
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        t, _, _ = run(mid)
        lo, hi = (mid, hi) if mid * (t - run(mid)[2]) / 2 <= length else (lo, mid)
    total, ramp, cruise = run(lo)
    phases = ramp + [(0.0, cruise)] + [(-jj, tt) for jj, tt in ramp]
    x = vel = acc = 0.0
    for jerk, duration in phases:
        n = max(1, int(round(duration / dt)))
        h = duration / n
        for _ in range(n):
            x += vel * h + acc * h * h / 2 + jerk * h ** 3 / 6
            vel += acc * h + jerk * h * h / 2
            acc += jerk * h
    return total, x, vel


@pytest.mark.parametrize("length,v,a,j", [(0.007, 10.0, 300.0, 3000.0), (2.0, 10.0, 300.0, 3000.0),
                                          (60.0, 20.0, 300.0, 3000.0), (5.0, 100.0, 300.0, 3000.0)])
def test_seven_segment_time_covers_the_distance_and_is_at_least_the_trapezoid(length, v, a, j):
    t = seven_segment_time(length, v, a, j)
    total, x, vel = _simulated_time(length, v, a, j)
    assert math.isclose(t, total, rel_tol=1e-9)
    assert math.isclose(x, length, rel_tol=1e-6) and abs(vel) < 1e-9 * max(1.0, v)
    trapezoid = 2 * math.sqrt(length / a) if length <= v * v / a else length / v + v / a
    assert t >= trapezoid


def test_seven_segment_time_of_the_jerk_only_case():
    """Short enough that neither a nor v binds: four jerk phases of tau, length = 2 j tau^3."""
    j, tau = 3000.0, 0.01
    assert math.isclose(seven_segment_time(2 * j * tau ** 3, 1e3, 1e6, j), 4 * tau, rel_tol=1e-9)


# test_linear_blend's program of tiny blocks up to its first tiny block's outgoing line, then a 90 deg turn, a dwell
PROGRAM = "\n".join(TINY_BLOCKS.splitlines()[:7]) + "\nG1 X5.5 Y5\nG4 P0.1\nG1 X9 Y5\nM2\n"


def test_junction_kinds_of_a_small_program():
    machine = load_machine("xyzac-trt")
    program = parse_text(PROGRAM)
    traj = plan_motion(program, machine, "linear")
    kind, rest = junction_kinds(traj, motion_blocks(program, machine), machine)
    # blocks: G0, Z plunge, X3, the tiny block, X5.5, Y5 (turns 90 deg), after the dwell X9
    assert list(kind) == ["start", "G0", "sharp", "blended", "blended", "sharp", "program rest"]
    assert np.array_equal(rest, [True, True, True, False, False, True, True])
