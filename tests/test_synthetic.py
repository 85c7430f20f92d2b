"""The synthetic short-block programs used by the robustness sweep (benchmarks/bench_random_blocks.py)."""

import numpy as np
import pytest

from cncmotion.machine import load_machine
from cncmotion.synthetic import short_block_program


@pytest.mark.parametrize("name, letters, tilt", [("xyzac-trt", "ac", -30.0), ("xyzbc-trt", "bc", -30.0),
                                                 ("ac-head", "ac", 30.0)])
def test_short_block_program_uses_the_machines_axes_and_tcp_switch(name, letters, tilt):
    machine = load_machine(name)
    program = short_block_program(machine, 7, tcp=True, feed=900, n_blocks=12)
    again = short_block_program(machine, 7, tcp=True, feed=900, n_blocks=12)
    np.testing.assert_array_equal(program.end, again.end)
    tcp = machine.tcp_state(program)
    assert tcp.any() and not tcp[0]                      # the machine's own switch turns TCP on after the G0
    assert set(program.axes_used) == set("xyz" + letters)
    moves = np.flatnonzero(program.motion == 1)[1:]           # after the 'G1 F' block, which moves nothing
    assert moves.size == 12
    steps = np.diff(program.end[moves], axis=0)
    assert np.all((steps[:, 0] >= 0.3) & (steps[:, 0] <= 3.0))
    tilt_col = "xyzabc".index(letters[0])
    assert np.all(np.abs(program.end[moves, tilt_col] - tilt) < 2.0 * 12)    # near the start tilt, away from 0
