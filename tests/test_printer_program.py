"""Issue 11's 3-D printer program: XY perimeters and infill of 0.05-2 mm blocks at F1800-F3600, Z layer steps, no
TCP (``cncmotion.synthetic.printer_text``; the issue's 2159-line program reached 23 GB and was killed).  The
generator's shape is checked here, and a small version converts on every shipped machine with every interpolator
within the joint limits and in bounded memory (a child under an address-space limit, ``bounded_child.py``);
``benchmarks/verify_issue11.py`` converts the full 2159 lines through the command line.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.machine import load_machine
from cncmotion.synthetic import printer_text
from test_bounds import CHILD_RSS_KB, INTERPOLATORS, MACHINES, _least_time_s, run_in_child

SMALL_LINES = 200


def _moves(text):
    """(motion (k,), XY length (k,), Z step (k,), feed (k,), line (k,)) of the moves of ``text`` after the first."""
    program = parse_text(text, "printer.ngc")
    end = program.end
    step = np.diff(end[:, :3], axis=0)
    keep = program.motion[1:] >= 0
    return (program.motion[1:][keep], np.linalg.norm(step[:, :2], axis=1)[keep], step[:, 2][keep],
            program.feed[1:][keep], program.end[1:][keep])


def test_the_generated_program_has_the_issues_shape():
    text = printer_text()
    lines = text.splitlines()
    assert len(lines) == 2159 and lines[-1] == "M2"
    assert text == printer_text() and text != printer_text(2)                   # the seed decides
    assert not any(letter in text for letter in "ABCE")                         # no rotary axes, no extruder
    motion, xy, dz, feed, end = _moves(text)
    g1 = (motion == 1) & (xy > 0)
    assert g1.sum() > 2000
    assert xy[g1].min() >= 0.05 - 1e-3 and xy[g1].max() <= 2.0 + 1e-3          # 0.05-2 mm, 3 decimals
    assert set(feed[g1].tolist()) == {1800.0, 2400.0, 3600.0}
    assert np.all(dz[motion == 1] == 0.0)                                       # Z only in the layer steps
    layers = np.flatnonzero(dz != 0)
    z = end[layers, 2]                                      # the start height, then layer k at 0.2 k mm
    assert len(layers) >= 5 and z[0] == 2.0 and np.allclose(z[1:], 0.2 * np.arange(1, len(layers)))
    assert np.all(motion[layers] == 0)
    assert np.abs(end[:, :2]).max() <= 10.0 + 1e-9


@lru_cache(maxsize=None)
def _outcomes():
    text = printer_text(n_lines=SMALL_LINES)
    cases = [{"text": text, "filename": "printer.ngc", "machine": m, "interpolator": i}
             for m in MACHINES for i in INTERPOLATORS]
    return text, {(c["machine"], c["interpolator"]): out for c, out in zip(cases, run_in_child(cases))}


@pytest.mark.parametrize("interpolator", INTERPOLATORS)
@pytest.mark.parametrize("machine_name", MACHINES)
def test_a_small_printer_program_converts_within_the_limits_in_bounded_memory(machine_name, interpolator):
    """Every joint's v, a and jerk within 1.002 of its limit, in range, the child under 1 GiB; the motion no
    shorter than its moves at min(F, the slowest X Y Z joint's vmax), no longer than twice the least time of
    stopping at every block (``test_bounds._least_time_s``: what the issue's planner was 10^4 times over), and
    a smooth interpolator's within 1.5 times the linear one's."""
    text, outcomes = _outcomes()
    out = outcomes[(machine_name, interpolator)]
    assert out["outcome"] == "converted", out["message"]
    assert out["limits_kept"], out
    assert out["maxrss_kb"] < CHILD_RSS_KB
    machine = load_machine(machine_name)
    vmax = float(np.min(machine.vmax[:3]))
    motion, xy, dz, feed, _ = _moves(text)
    speed = np.where(motion == 0, vmax, np.minimum(feed / 60.0, vmax))
    least = float(np.sum(np.hypot(xy, dz) / speed))
    assert least < out["duration_s"] < 2.0 * _least_time_s(text, machine), out["duration_s"]
    assert out["duration_s"] < 1.5 * outcomes[(machine_name, "linear")]["duration_s"]
