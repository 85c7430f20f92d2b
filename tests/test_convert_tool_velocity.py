"""The --report's tool velocity from the subdivision motion's dual velocity (Appendix A)."""

import json
from pathlib import Path

from click.testing import CliRunner

from cncmotion.cli import cli

PROGRAM = Path(__file__).resolve().parents[1] / "programs" / "square-ac.ngc"


def run_report(tmp_path, interpolator):
    report = tmp_path / f"{interpolator}.json"
    result = CliRunner().invoke(cli, ["convert", str(PROGRAM), "-m", "xyzac-trt", "-i", interpolator, "-f", "npz",
                                      "-o", str(tmp_path / f"{interpolator}.npz"), "--report", str(report), "-q"])
    assert result.exit_code == 0, result.output
    return json.loads(report.read_text())


def test_subdivision_report_gives_dual_velocity_consistent_with_the_samples(tmp_path):
    tv = run_report(tmp_path, "subdivision")["tool_velocity"]
    assert tv["samples"] > 1000
    # the tip speed from omega and v0 (per u) times du/dt equals the sampled tips' central differences
    assert tv["tip_check_mm_s"] < 1e-6
    # square-ac.ngc's feed moves run at F600 = 10 mm/s: never faster
    assert 9.0 < tv["max_tip_mm_s"] <= 10.0 * (1 + 1e-9)
    assert tv["max_angular_deg_s"] > 0.0


def test_linear_report_has_no_dual_velocity(tmp_path):
    assert run_report(tmp_path, "linear")["tool_velocity"] is None
