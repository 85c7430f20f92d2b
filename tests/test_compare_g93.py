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


def test_inverse_time_feed_of_a_smoothed_path_is_its_own_length_times_f():
    """A biarc through a 12-gon is about 1 % longer than the chords; a G93 block still takes 1/F minutes, so
    the feed row holds the biarc's realized speed against its own block length times F (never above 1)."""
    import numpy as np

    machine = load_machine("xyzac-trt")
    angles = np.radians(np.arange(1, 13) * 30.0)
    lines = ["G21 G90 G94", "G1 X10 Y0 Z0 F600", "G93"]
    lines += ["G1 X%.6f Y%.6f F6" % (10 * np.cos(t), 10 * np.sin(t)) for t in angles]
    lines += ["G94", "M2"]
    report, trajectories = compare_program(parse_text("\n".join(lines) + "\n", "g93-12gon.ngc"), machine,
                                           ["linear", "biarc"], corner_deg=45.0)
    biarc = report["columns"]["biarc"]
    assert biarc["feed_max_ratio"] <= 1.0 + 2e-3
    assert biarc["feed_mean_ratio"] > 0.95
    # the blocks do take 1/F: 12 blocks of 10 s (plus the first G1 and the ramps at the two rests)
    assert 120.0 < trajectories["biarc"].duration_s < 126.0
