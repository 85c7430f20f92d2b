"""The time law's reversal-aware jerk budget (issue 13, ``cncmotion.timelaw.reversal``): the whole budget where the
path acceleration does not reverse within a filter length, half of it where it does, and every joint's measured
jerk within jmax in the first plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw.grid import PLAN_MARGIN
from cncmotion.timelaw.limits import TOLERANCE
from cncmotion.timelaw.reversal import reversal_marks

PROGRAMS = Path(__file__).resolve().parents[1] / "programs"
BOAT = Path("/usr/share/doc/linuxcnc/examples/sample-configs/sim/axis/vismach/5axis/table-rotary-tilting/demos/"
            "boat-xyzac.ngc")
HEAD = "G21 G90 G94 G17\nG0 X0 Y0 Z0 A0 C0\n"


def _measured(traj, machine):
    """Each joint's largest |v| / vmax, |a| / amax and |jerk| / jmax of the stream by differences at the period."""
    q, T = traj.joints, machine.period_s
    out = []
    for order, lim in ((1, machine.vmax), (2, machine.amax), (3, machine.jmax)):
        d = np.abs(np.diff(q, n=order, axis=0)) / T ** order
        out.append(np.max(d, axis=0) / lim if d.size else np.zeros(q.shape[1]))
    return out


def _assert_first_plan_within(traj, machine):
    v, a, j = _measured(traj, machine)
    assert traj.stats["replans"] == 0          # the plan itself kept the limits: no re-planning round was needed
    assert v.max() <= 1 + TOLERANCE and a.max() <= 1 + TOLERANCE and j.max() <= 1 + TOLERANCE, (v, a, j)


RAMPS = {
    "rapid Z 8.6": "G0 Z8.6\n",
    "long feed": "G1 X30 F600\n",
    "short feed (reverses at its top speed)": "G1 X2 F600\n",
    "tiny": "G1 X0.05 F600\n",
    "diagonal": "G1 X10 Y5 Z-3 F1200\n",
    "rotary only": "G1 A20 F1000\n",
    "there and back": "G0 X5 Y5\nG0 X0 Y0\nG0 X5 Y5\n",
    "rest to rest without a dwell": "G1 X3 F900\nG1 X3 Y3\nG1 X0 Y0\nG1 X1\n",
}

REVERSALS = {
    # a short slow block between fast ones: a deceleration then an acceleration within one filter length
    "slow short block": "G64 P0.01\nG1 X10 F1200\nX10.3 F100\nX20 F1200\n",
    "feed steps": "G64 P0.01\nG1 X2 F1200\nX2.2 F300\nX2.4 F1200\nX2.6 F300\nX4 F1200\n",
    "tangent arc and line": "G64 P0.01\nG1 X5 F1500\nG2 X10 Y0 I2.5 J0\nG1 X12\nG3 X14 Y0 I1 J0\n",
}


@pytest.mark.parametrize("body", list(RAMPS.values()) + list(REVERSALS.values()),
                         ids=list(RAMPS) + list(REVERSALS))
@pytest.mark.parametrize("interpolator", ["linear", "biarc"])
def test_every_joint_keeps_its_jerk_in_the_first_plan(body, interpolator):
    """A stream planned with the whole budget away from reversals keeps every joint's measured v, a and jerk
    (third differences / T^3) within the limits, and needed no re-planning: on rest-to-rest ramps, rests
    without a dwell between moves, and accelerations that reverse within one filter length."""
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(HEAD + body + "M2\n", "ramps.ngc"), machine, interpolator)
    _assert_first_plan_within(traj, machine)


def test_a_rest_to_rest_move_accelerates_beyond_the_half_budget():
    """A single rest-to-rest move does not reverse its path acceleration within a filter length except at its
    top, so its ramps get the whole budget: its peak acceleration is above jmax M T / 2, the most the half budget
    (1 - share) jmax M T / 2 allowed any point with the filter it runs (could be false: it was 167 of 300 mm/s^2
    on this move, with a jerk of 1441 of 3000), and still within amax."""
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(HEAD + "G0 Z8.6\nM2\n", "rapid.ngc"), machine, "linear")
    _assert_first_plan_within(traj, machine)
    taps = traj.stats["fir_taps_max"]
    _, a, j = _measured(traj, machine)
    half = machine.jmax[2] * PLAN_MARGIN[2] * taps * machine.period_s / 2.0
    peak = a[2] * machine.amax[2]
    assert half < machine.amax[2] * PLAN_MARGIN[1]        # the half budget was not capped by amax
    assert peak > 1.2 * half
    assert j[2] > 0.75                                     # the ramps use most of the jerk limit, not half of it


def _boat_slice(first: int, last: int) -> str:
    lines = BOAT.read_text().splitlines()
    return "\n".join(lines[1:14] + lines[first - 1:last] + ["M2"]) + "\n"


REAL = {
    "square-ac": lambda: (PROGRAMS / "square-ac.ngc").read_text(),
    "boat lines 175-215": lambda: _boat_slice(175, 215),
    "boat lines 318-350 (G93, 5 axes)": lambda: _boat_slice(318, 350),
}


@pytest.mark.parametrize("name", list(REAL))
@pytest.mark.parametrize("interpolator", ["linear", "biarc", "subdivision"])
def test_real_programs_keep_every_joints_jerk_in_the_first_plan(name, interpolator):
    if name.startswith("boat") and not BOAT.is_file():
        pytest.skip(f"{BOAT} absent (linuxcnc-uspace not installed)")
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(REAL[name](), f"{name}.ngc"), machine, interpolator)
    _assert_first_plan_within(traj, machine)
    assert 0.0 < traj.stats["budget_whole_share"] <= 1.0


def test_reversal_marks_find_a_reversal_within_a_filter_length_only():
    """On one chain of a straight line (J_s = 1 for joint 0): an acceleration at the whole budget followed at
    once by a deceleration at it is marked on both sides; the same two separated by a cruise longer than a
    filter length are not, and neither is a pair whose two sides use half the budget each."""
    from types import SimpleNamespace

    T, M, jmax = 1e-3, 20, 1000.0
    tj = M * T
    full = jmax * tj                                      # the whole budget: |a| = jmax Tj

    def profile(cruise_s, accel):
        # x = v^2 over s: up at accel to 1 mm/s ... cruise ... down at accel, sampled every 0.001 mm
        v_top = 1.0
        s_up = v_top ** 2 / (2 * accel)
        s = np.arange(0.0, 2 * s_up + cruise_s * v_top + 1e-12, 1e-4)
        length = s[-1]
        x = np.minimum(np.minimum(2 * accel * s, v_top ** 2), np.maximum(2 * accel * (length - s), 0.0))
        return s, x

    def marks(s, x):
        n = s.shape[0]
        chains = SimpleNamespace(first=np.array([0]), last=np.array([n - 1]), s=s, of_point=np.zeros(n, np.int64),
                                 n=1)
        fir = SimpleNamespace(taps=np.array([M]), period_s=T, jerk_share=np.zeros(n), jmax=np.array([jmax]))
        return reversal_marks(chains, x, np.ones((n, 1)), fir, np.array([0]))

    s, x = profile(0.0, full)
    assert marks(s, x).any()
    s, x = profile(5 * tj, full)                          # a cruise of 5 filter lengths between
    assert not marks(s, x).any()
    s, x = profile(0.0, full / 2 * 0.999)
    assert not marks(s, x).any()


def test_a_rounding_sized_opposite_acceleration_is_no_reversal():
    """Right after a ramp at the whole budget (usage 1), an opposite acceleration of usage 1e-9 (the size of the
    jets' rounding between two plans of one chain) is not a reversal (``NOISE_USE``), one of usage 1e-4 is: the
    two sides then sum to more than the whole budget."""
    from types import SimpleNamespace

    from cncmotion.timelaw.reversal import NOISE_USE

    T, M, jmax = 1e-3, 20, 1000.0
    full = jmax * M * T
    ds = 1e-4

    def marks(opposite_use):
        up = np.arange(0.0, 0.5 / (2 * full) + 1e-15, ds)              # x = 2 a s up to 0.5 (mm/s)^2
        x_up = 2 * full * up
        down = up[-1] + ds * np.arange(1, 40)                         # then decelerating at opposite_use x full
        x_down = x_up[-1] - 2 * opposite_use * full * (down - up[-1])
        s, x = np.concatenate((up, down)), np.concatenate((x_up, x_down))
        n = s.shape[0]
        chains = SimpleNamespace(first=np.array([0]), last=np.array([n - 1]), s=s, of_point=np.zeros(n, np.int64),
                                 n=1)
        fir = SimpleNamespace(taps=np.array([M]), period_s=T, jerk_share=np.zeros(n), jmax=np.array([jmax]))
        return reversal_marks(chains, x, np.ones((n, 1)), fir, np.array([0]))

    assert NOISE_USE < 1e-4
    assert not marks(1e-9).any()
    assert marks(1e-4).any()


def test_the_whole_boat_needs_no_re_planning():
    """LinuxCNC's boat demo, linear (265 chains, most of them one-block rest-to-rest moves): planned within every
    joint's v, a and jerk without a re-planning round (4 s of CPU)."""
    if not BOAT.is_file():
        pytest.skip(f"{BOAT} absent")
    from cncmotion.gcode import parse_file

    machine = load_machine("xyzac-trt")
    _assert_first_plan_within(plan_motion(parse_file(BOAT), machine, "linear"), machine)
