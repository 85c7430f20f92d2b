"""Bounded by construction (issue 11): short blocks are planned, huge and tiny values refused or converted cleanly.

A block shorter than the planning grid between two rests once had no grid point inside, so its profile could
not move and took 2 ds / sqrt(X_FLOOR): 20 M samples for 0.1 mm.  Now it converts on every machine and
interpolator with every joint within its limits and with samples bounded by the least time any motion within
the limits needs (``_least_time_s``).  Hostile values (``X1e8``, ``G4 P1e300``, ``F0.0001`` ...) are refused
before the memory is spent, with the program's line, or converted.  Conversions run in a child process under an
address-space limit (``bounded_child.py``), whose peak memory is asserted.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from cncmotion.errors import ResourceLimitError
from cncmotion.gcode import parse_text
from cncmotion.timelaw.limits import ResourceLimits
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion

ROOT = Path(__file__).resolve().parents[1]
MACHINES = ("xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head")
INTERPOLATORS = ("linear", "biarc", "subdivision")
CHILD_AS_BYTES = 3 << 30            # the child's address space (numba and LLVM reserve some)
CHILD_RSS_KB = 1 << 20              # its peak resident memory must stay under 1 GiB
LOCATED = re.compile(r"^\S+\.ngc:\d+:\d+: error: [^\n]+$")
BIG = {"1e8": "100000000", "1e20": "1" + "0" * 20, "1e300": "1" + "0" * 300, "1e308": "1" + "0" * 308}


def run_in_child(cases) -> list[dict]:
    """Outcomes of ``cases`` planned in one child process (``bounded_child.py``)."""
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "bounded_child.py"), str(CHILD_AS_BYTES)],
                          input=json.dumps(cases), capture_output=True, text=True, timeout=900,
                          cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    lines = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert len(lines) == len(cases), proc.stderr[-2000:]
    return lines


def _least_time_s(text: str, machine) -> float:
    """The least time (s) any motion within the limits needs for a program of G1 blocks that each start and
    end at rest: per block the slowest joint's max(d / vmax, 2 sqrt(d / amax), (32 d / jmax)^(1/3)) (the
    velocity, acceleration and jerk bound of a rest-to-rest move of d) and, for a feed move, the X Y Z distance
    over F."""
    program = parse_text(text, "least.ngc")
    from cncmotion.blocks.segment import motion_blocks
    blocks = motion_blocks(program, machine)
    d = np.abs(blocks.end_joints - blocks.start_joints)
    per_joint = np.maximum.reduce([d / machine.vmax, 2 * np.sqrt(d / machine.amax), np.cbrt(32 * d / machine.jmax)])
    xyz = np.linalg.norm(blocks.end[:, :3] - blocks.start[:, :3], axis=1)
    by_feed = np.where(blocks.motion == 0, 0.0, xyz / np.where(blocks.motion == 0, 1.0, blocks.feed / 60.0))
    return float(np.sum(np.maximum(per_joint.max(axis=1), by_feed)))


SHORT_PROGRAMS = {
    "x0.02": "G1 X0.02 F600\n",
    "x0.1-f1500": "G21 G90 G94\nG1 X0.1 F1500\nM2\n",
    "corner": "G1 X10 F600\nG1 Y0.02\nG1 X20\n",
}


@lru_cache(maxsize=None)
def _short_outcomes():
    cases = [{"text": text, "filename": f"{key}.ngc", "machine": m, "interpolator": i}
             for key, text in SHORT_PROGRAMS.items() for m in MACHINES for i in INTERPOLATORS]
    return {(c["filename"][:-4], c["machine"], c["interpolator"]): out for c, out in zip(cases, run_in_child(cases))}


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
@pytest.mark.parametrize("machine_name", MACHINES)
@pytest.mark.parametrize("key", sorted(SHORT_PROGRAMS))
def test_blocks_shorter_than_the_grid_convert_within_every_limit_in_time_of_their_real_duration(key, machine_name,
                                                                                                 interpolator):
    """'G1 X0.02 F600' alone, 'G1 X0.1 F1500' and a 0.02 mm block between two corners (each block a chain of
    its own, shorter than DT_GRID_S at its feed): converted on every machine and interpolator, every joint's
    v, a, jerk within 1.002 of its limit and its range kept, and the samples within 4 times the least time
    any motion within the limits needs plus 50 periods (they were 4-20 M)."""
    out = _short_outcomes()[(key, machine_name, interpolator)]
    assert out["outcome"] == "converted", out["message"]
    assert out["limits_kept"], out
    machine = load_machine(machine_name)
    bound = 4.0 * _least_time_s(SHORT_PROGRAMS[key], machine) / machine.period_s + 50
    assert out["samples"] <= bound, (out["samples"], bound)
    assert out["maxrss_kb"] < CHILD_RSS_KB


def test_ten_short_five_axis_blocks_convert_on_every_machine_with_the_linear_interpolator():
    """Ten 0.001-0.05 mm blocks moving all five axes (tiny_block_text) on each machine: converted within the
    limits with the linear interpolator; the smoothing interpolators give a clean outcome (converted within
    the limits, or refused naming the file and line)."""
    from cncmotion.synthetic import tiny_block_text
    cases = [{"text": tiny_block_text(load_machine(m), seed, n_blocks=10, feed=1000), "filename": f"ten-{m}.ngc",
              "machine": m, "interpolator": i} for m in MACHINES for i in INTERPOLATORS for seed in (1,)]
    for case, out in zip(cases, run_in_child(cases)):
        assert out["outcome"] in ("converted", "refused"), (case["machine"], case["interpolator"], out["message"])
        if case["interpolator"] == "linear":
            assert out["outcome"] == "converted", out["message"]
        if out["outcome"] == "converted":
            assert out["limits_kept"], out
        else:
            assert LOCATED.match(out["message"]), out["message"]
        assert out["maxrss_kb"] < CHILD_RSS_KB


# (program, machine, expected outcome, line of the refusal, text the refusal contains)
HOSTILE = [
    ("G1 X{1e8} F1000\n", "xyzac-trt", "refused", 1, "above its maximum 200 mm"),
    ("G1 X{1e20} F1000\n", "xyzac-trt", "refused", 1, "above its maximum 200 mm"),
    ("G1 X{1e308} F1000\n", "xyzac-trt", "refused", 1, "above its maximum 200 mm"),
    ("G1 X100000 F1000\n", "ac-head", "refused", 1, "range"),
    ("G1 C599999 F1000\n", "xyzac-trt", "refused", 1, "above its maximum 36000 deg"),
    ("G1 C599999 F1000\n", "thesis-ac-head", "refused", 1, "--max-samples"),      # C is endless there
    ("G1 X10 F1000000\n", "xyzac-trt", "converted", 0, ""),
    ("G1 X10 F{1e300}\nG1 Y10\nG1 X0 A10 C30\n", "xyzac-trt", "converted", 0, ""),
    ("G1 X10 F0.0001\n", "xyzac-trt", "refused", 1, "slower than the time law can follow"),
    ("G1 X0.0005 F0.0001\n", "ac-head", "refused", 1, "slower than the time law can follow"),
    ("G1 X100 F0.01\n", "xyzac-trt", "refused", 1, "--max-motion-hours"),
    ("G1 X0.0005 F0.01\n", "xyzbc-trt", "converted", 0, ""),
    ("G1 X1 F100\nG4 P{1e300}\n", "xyzac-trt", "refused", 2, "--max-motion-hours"),
    ("G1 X1 F100\nG4 P100000\nG1 X2\n", "xyzbc-trt", "refused", 2, "27.8 h"),
    ("G93 G1 X1 F0.0001\n", "ac-head", "refused", 1, "slower than the time law can follow"),
    ("G93 G1 X50 F0.0005\n", "ac-head", "refused", 1, "--max-motion-hours"),
]


def test_huge_and_tiny_values_are_refused_before_their_memory_is_spent_or_converted():
    """Each hostile value of issue 11 gives a clean outcome in a child under a 3 GiB address space: refused with
    'FILE:LINE:1: error: ...' at the right line (a range, the hours or the samples named), or converted within
    the limits; the child's peak memory stays under 1 GiB (X100000 took 3.7 GB, G4 P100000 13 GB before)."""
    cases = [{"text": text.format(**BIG), "filename": f"hostile{k}.ngc", "machine": m}
             for k, (text, m, *_rest) in enumerate(HOSTILE)]
    for k, ((text, m, outcome, line, needle), out) in enumerate(zip(HOSTILE, run_in_child(cases))):
        assert out["outcome"] == outcome, (text[:40], m, out["message"])
        if outcome == "refused":
            assert LOCATED.match(out["message"]), out["message"]
            assert out["message"].startswith(f"hostile{k}.ngc:{line}:1: error: "), out["message"]
            assert needle in out["message"], out["message"]
        else:
            assert out["limits_kept"], out
        assert out["maxrss_kb"] < CHILD_RSS_KB, (text[:40], out["maxrss_kb"])


def test_the_planned_samples_are_checked_before_they_are_allocated():
    """A limit between the duration bound (1998 samples) and the planned motion (about 2400 samples) passes the
    check before the grid and is refused by the one before sampling, naming the stretch's line."""
    text = SHORT_PROGRAMS["corner"]
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(text, "corner.ngc"), machine)
    assert traj.n_samples > 2200
    with pytest.raises(ResourceLimitError, match=r"^corner\.ngc:\d:1: error: the planned motion .* needs \d+ "
                                                 r"samples .* more than the limit of 2200; .*--max-samples"):
        plan_motion(parse_text(text, "corner.ngc"), machine, limits=ResourceLimits(max_samples=2200))
    with pytest.raises(ResourceLimitError, match=r"^corner\.ngc:\d:1: error: the planned motion .* lasts .* "
                                                 r"more than the limit of 0.00064 h"):
        plan_motion(parse_text(text, "corner.ngc"), machine, limits=ResourceLimits(max_motion_hours=0.00064))


def test_the_grid_is_counted_before_it_is_built():
    """The grid's points per block are known before it is built: a limit below them is refused at the line
    where the running count passes it; a limit at the count converts."""
    text = "G1 X10 F600\nG1 Y10\nG1 X20\nG1 Y0\n"
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(text, "grid.ngc"), machine)
    points = traj.stats["grid_points"]
    with pytest.raises(ResourceLimitError, match=r"^grid\.ngc:[34]:1: error: the time-law grid passes the limit "
                                                 rf"of {points - 260} points"):
        plan_motion(parse_text(text, "grid.ngc"), machine, limits=ResourceLimits(max_grid_points=points - 260))
    again = plan_motion(parse_text(text, "grid.ngc"), machine, limits=ResourceLimits(max_grid_points=points))
    assert again.n_samples == traj.n_samples


def test_a_block_between_two_stops_is_two_grid_intervals_and_no_other_block_changes():
    """The short block between two corners gets two intervals (its chain needs a point inside); the long
    blocks keep their ceil(time / DT_GRID_S) intervals."""
    from cncmotion.timelaw import grid as grid_module
    machine = load_machine("xyzac-trt")
    seen = {}
    real = grid_module._build_grid

    def spy(measures, path_blocks, blocks, machine_, n_sub, *more, **named):
        seen["n_sub"] = n_sub.copy()
        return real(measures, path_blocks, blocks, machine_, n_sub, *more, **named)

    grid_module._build_grid = spy
    try:
        plan_motion(parse_text(SHORT_PROGRAMS["corner"], "corner.ngc"), machine)
    finally:
        grid_module._build_grid = real
    # 10 mm at 10 mm/s is 1 s: 250 intervals of 4 ms; 0.02 mm takes 2 ms: one interval, made two
    assert seen["n_sub"].tolist() == [250, 2, 250]


def test_the_command_line_overrides_a_limit_and_refuses_in_one_located_line(tmp_path):
    """convert --max-samples below the motion: a non-zero exit, one message line 'FILE:LINE:1: error: ...'
    naming the option, and no output file; the default limits convert it."""
    program = tmp_path / "corner.ngc"
    program.write_text(SHORT_PROGRAMS["corner"])
    out = tmp_path / "out.txt"
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    r = subprocess.run([sys.executable, "-m", "cncmotion", "convert", str(program), "-m", "xyzac-trt", "-o", str(out),
                        "--max-samples", "1000"], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(rf"{re.escape(str(program))}:3:1: error: .*--max-samples", lines[0]), r.stderr
    assert not out.exists()
    r = subprocess.run([sys.executable, "-m", "cncmotion", "convert", str(program), "-m", "xyzac-trt", "-o", str(out),
                        "-q"], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0 and out.exists(), r.stderr


def test_resource_limits_refuse_nonsense():
    for bad in ({"max_samples": 0}, {"max_grid_points": -1}, {"max_motion_hours": float("nan")},
                {"max_motion_hours": float("inf")}):
        with pytest.raises(ValueError):
            ResourceLimits(**bad)


def _mostly(usual, rare, one_in: int):
    """``usual``, except one draw in ``one_in`` from ``rare``."""
    return st.integers(0, one_in - 1).flatmap(lambda k: rare if k == 0 else usual)


_coordinate = _mostly(st.floats(-0.05, 0.05, allow_nan=False).map(lambda v: f"{v:.4f}"),
                      st.sampled_from(["0.0005", "-0.001", BIG["1e8"], BIG["1e20"], "100000"]), 20)
_feed = _mostly(st.sampled_from(["300", "600", "1500", "5000"]),
                st.sampled_from(["0.0001", "1", "1000000", BIG["1e300"]]), 4)
_dwell = _mostly(st.just(None), st.sampled_from(["0.0001", "0.5", "100000", BIG["1e300"]]), 6)


@st.composite
def _hostile_program(draw):
    """Program text of 1-10 short blocks (sub-0.05 mm X Y Z steps, small steps of the turning axis) with
    occasional huge or tiny coordinates, feeds and dwells; ``{T}`` and ``{R}`` stand for the machine's tilting
    and turning axis letters."""
    lines = ["G21 G90 G94 G0 {T}-20", "G91", f"G1 F{draw(_feed)}"]        # then every step incremental
    for _ in range(draw(st.integers(1, 10))):
        words = [f"{axis}{draw(_coordinate)}" for axis in sorted(draw(st.sets(st.sampled_from("XYZ"), min_size=1)))]
        if draw(st.booleans()):
            words.append(f"{{R}}{draw(st.floats(-0.05, 0.05)):.4f}")
        lines.append("G1 " + " ".join(words))
        dwell = draw(_dwell)
        if dwell is not None:
            lines.append(f"G4 P{dwell}")
        if draw(st.integers(0, 5)) == 0:
            lines.append(f"F{draw(_feed)}")
    return "\n".join(lines) + "\nM2\n"


def _rotary_letters(machine_name):
    machine = load_machine(machine_name)
    return [n.upper() for n, r in zip(machine.joint_names, machine.rotary) if r]


@settings(max_examples=4, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.lists(_hostile_program(), min_size=2, max_size=2))
def test_fuzz_short_blocks_and_huge_values_end_cleanly_in_bounded_memory(texts):
    """Every generated program, on every shipped machine with every interpolator, ends cleanly in a child
    under a 3 GiB address space: converted with every limit kept, or refused in one line
    'FILE:LINE:COL: error: ...'; never a traceback, MemoryError or hang (the child's timeout), and the
    child's peak memory under 1 GiB."""
    cases = []
    for k, text in enumerate(texts):
        for m in MACHINES:
            tilt, turn = _rotary_letters(m)
            cases += [{"text": text.format(T=tilt, R=turn), "filename": f"fuzz{k}.ngc", "machine": m,
                       "interpolator": i} for i in INTERPOLATORS]
    for case, out in zip(cases, run_in_child(cases)):
        assert out["outcome"] in ("converted", "refused"), (case, out["message"])
        if out["outcome"] == "converted":
            assert out["limits_kept"], (case, out)
        else:
            assert LOCATED.match(out["message"]), (case, out["message"])
        assert out["maxrss_kb"] < CHILD_RSS_KB, (case, out["maxrss_kb"])
