"""The --report's tool velocity from the subdivision motion's dual velocity (Appendix A)."""

import json
import math
from pathlib import Path

from click.testing import CliRunner

from cncmotion.cli import cli

PROGRAM = Path(__file__).resolve().parents[1] / "programs" / "square-ac.ngc"


def curve_program(tmp_path) -> Path:
    """A TCP run of 8 G1 blocks at F600 (10 mm/s) on an arc of radius 5000 mm (sagitta 0.0025 mm: the curve holds
    the 0.01 mm band without keys of its own) while A and C turn: one subdivision path.  square-ac's G1 blocks lie
    alone between its arcs, and a lone TCP line block is the linear path's (``blocks.segment.split_runs``)."""
    lines = ["G21 G90 G94 G17 G40 G49 G54 G64 P0.01", "M428", "G0 Z30 A0 C0", "G0 X0 Y-30 A-20", "G0 Z5",
             "G1 Z-2 F300"]
    radius = 5000.0
    for k in range(1, 9):
        th = k * 10.0 / radius
        lines.append(f"G1 X{radius * math.sin(th):.4f} Y{-30 + radius * (1 - math.cos(th)):.4f} "
                     f"A{-20 - 1.5 * k:.3f} C{4.0 * k:.3f} F600")
    path = tmp_path / "curve.ngc"
    path.write_text("\n".join(lines + ["G0 Z30", "M429", "M2"]) + "\n")
    return path


def run_report(tmp_path, interpolator, program=PROGRAM):
    report = tmp_path / f"{interpolator}.json"
    result = CliRunner().invoke(cli, ["convert", str(program), "-m", "xyzac-trt", "-i", interpolator, "-f", "npz",
                                      "-o", str(tmp_path / f"{interpolator}.npz"), "--report", str(report), "-q"])
    assert result.exit_code == 0, result.output
    return json.loads(report.read_text())


def test_subdivision_report_gives_dual_velocity_consistent_with_the_samples(tmp_path):
    tv = run_report(tmp_path, "subdivision", curve_program(tmp_path))["tool_velocity"]
    assert tv["samples"] > 1000
    # the tip speed from omega and v0 (per u) times du/dt equals the sampled tips' central differences
    assert tv["tip_check_mm_s"] < 1e-6
    # the curve's feed moves run at F600 = 10 mm/s: never faster
    assert 9.0 < tv["max_tip_mm_s"] <= 10.0 * (1 + 1e-9)
    assert tv["max_angular_deg_s"] > 0.0


def test_linear_report_has_no_dual_velocity(tmp_path):
    assert run_report(tmp_path, "linear")["tool_velocity"] is None
