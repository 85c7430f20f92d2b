"""compare's feed rows under G93: a block of length L with inverse-time F runs at L * F per minute."""

import pytest

from cncmotion.commands.compare import compare_program
from cncmotion.gcode import parse_text
from cncmotion.machine import load_machine

PROGRAM = """G21 G90 G94
G1 X0 Y0 Z0 F600
G93
G1 X10 F6
G1 X10 Y20 F3
M2
"""


def test_inverse_time_feed_is_length_times_f():
    machine = load_machine("xyzac-trt")
    report, _ = compare_program(parse_text(PROGRAM, "g93.ngc"), machine, ["linear"])
    column = report["columns"]["linear"]
    # 10 mm in 1/6 min and 20 mm in 1/3 min: both 1 mm/s, reached and never exceeded
    assert column["feed_max_ratio"] == pytest.approx(1.0, abs=2e-3)
    assert column["feed_max_ratio"] <= 1.0 + 2e-3
    # ramps of an exact stop at the corner: mean below F, but most of the 30 s run at F
    assert 0.9 < column["feed_mean_ratio"] < 1.0
