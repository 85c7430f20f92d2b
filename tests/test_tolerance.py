"""The path tolerance: G64 P / G61 in the program, the machine YAML's default, the CLI's override."""

from __future__ import annotations

import pytest

from cncmotion.commands.tolerance_options import with_tolerances
from cncmotion.errors import CncMotionError
from cncmotion.gcode import parse_text
from cncmotion.blocks.segment import (DEFAULT_TOLERANCE_DEG, DEFAULT_TOLERANCE_MM, key_tolerances,
                                           motion_blocks, run_keys)
from cncmotion.machine import load_machine

PROGRAM = """G21 G90 G94 F600
G1 X1
G1 X2 Y1
G64 P0.05
G1 X3
G1 X4 Y2
G64 P0.02 Q0.005
G1 X5
G61
G1 X6 Y3
G64
G1 X7
M2
"""


@pytest.fixture(scope="module")
def machine():
    return load_machine("xyzac-trt")


def test_tolerance_per_block_follows_g64_and_g61(machine):
    blocks = motion_blocks(parse_text(PROGRAM), machine)
    assert blocks.tolerance_mm.tolist() == [DEFAULT_TOLERANCE_MM, DEFAULT_TOLERANCE_MM, 0.05, 0.05, 0.02, 0.0,
                                            DEFAULT_TOLERANCE_MM]
    assert blocks.naive_tolerance_mm.tolist() == [DEFAULT_TOLERANCE_MM, DEFAULT_TOLERANCE_MM, 0.05, 0.05, 0.005, 0.0,
                                                  DEFAULT_TOLERANCE_MM]
    assert blocks.tolerance_deg.tolist() == [DEFAULT_TOLERANCE_DEG] * 5 + [0.0, DEFAULT_TOLERANCE_DEG]


def test_key_tolerances_are_the_smaller_of_two_blocks_and_zero_at_run_ends(machine):
    blocks = motion_blocks(parse_text(PROGRAM), machine)
    tip, axis = key_tolerances(blocks, 0, blocks.n)
    assert tip.tolist() == [0.0, DEFAULT_TOLERANCE_MM, DEFAULT_TOLERANCE_MM, 0.05, 0.02, 0.0, 0.0, 0.0]
    assert axis[0] == 0 and axis[-1] == 0 and axis[5] == 0 and axis[1] == DEFAULT_TOLERANCE_DEG
    keys = run_keys(blocks, machine, 2, 5)
    assert keys.tolerance_mm.tolist() == [0.0, 0.05, 0.02, 0.0]


def _machine_with(machine, tmp_path, lines: str):
    text = open(machine.path).read().replace("  corner_deg: 30", "  corner_deg: 30\n" + lines)
    text = "\n".join(t for t in text.splitlines() if "tool_table" not in t)
    path = tmp_path / "custom.yaml"
    path.write_text(text)
    return load_machine(str(path))


def test_machine_default_and_cli_override(machine, tmp_path):
    custom = _machine_with(machine, tmp_path, "  tolerance_mm: 0.2\n  tolerance_deg: 0.5")
    blocks = motion_blocks(parse_text(PROGRAM), custom)
    assert blocks.tolerance_mm[0] == 0.2 and blocks.tolerance_mm[2] == 0.05 and blocks.tolerance_deg[0] == 0.5
    overridden = with_tolerances(custom, (0.001, None))
    blocks = motion_blocks(parse_text(PROGRAM), overridden)
    assert blocks.tolerance_mm[0] == 0.001 and blocks.tolerance_mm[2] == 0.05 and blocks.tolerance_deg[0] == 0.5
    assert with_tolerances(custom, (None, None)) is custom


@pytest.mark.parametrize("line", ["  tolerance_mm: -0.1", "  tolerance_deg: 11", "  tolerance_mm: abc"])
def test_machine_tolerance_out_of_range_is_refused_by_key(machine, tmp_path, line):
    with pytest.raises(CncMotionError, match="interpolation.tolerance_"):
        _machine_with(machine, tmp_path, line)
