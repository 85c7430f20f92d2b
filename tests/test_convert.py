"""``cncmotion convert``: formats, report, options checked against the interpolator, no output on error."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import cli
from cncmotion.emit import read_stream

PROGRAM = "G21 G90 G94\nG0 X5 Y5\nG1 X20 F600\nG1 Y15 C45\nG4 P0.1\nG0 Z5\nM2\n"


@pytest.fixture()
def program(tmp_path):
    p = tmp_path / "part.ngc"
    p.write_text(PROGRAM)
    return p


def run(args):
    return CliRunner().invoke(cli, args, catch_exceptions=False)


@pytest.mark.parametrize("fmt", ["halstreamer", "csv", "npy"])
def test_convert_writes_the_stream_and_the_report(tmp_path, program, fmt):
    out = tmp_path / f"out.{fmt}"
    rep = tmp_path / "rep.json"
    r = run(["convert", str(program), "-m", "xyzac-trt", "-f", fmt, "-o", str(out), "--report", str(rep), "-q"])
    assert r.exit_code == 0, r.output
    stream = read_stream(str(out), fmt)
    report = json.loads(rep.read_text())
    assert stream.values.shape == (report["samples"], 5)
    np.testing.assert_allclose(stream.values[-1], [20, 15, 5, 0, 45], atol=1e-12)
    assert report["duration_s"] == pytest.approx((report["samples"] - 1) * 1e-3)
    for joint in ("x", "y", "z", "a", "c"):
        j = report["joints"][joint]
        assert j["ratio_v"] <= 1.002 and j["ratio_a"] <= 1.002 and j["ratio_j"] <= 1.002
    assert report["joints"]["x"]["max_v"] > 9.9        # F600 = 10 mm/s along X


def test_two_runs_are_byte_identical(tmp_path, program):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    for out in (a, b):
        assert run(["convert", str(program), "-m", "xyzac-trt", "-o", str(out), "-q"]).exit_code == 0
    assert a.read_bytes() == b.read_bytes()


def test_stdout_output(program):
    r = run(["convert", str(program), "-m", "xyzac-trt", "-f", "csv", "-o", "-", "-q"])
    assert r.exit_code == 0
    assert r.output.splitlines()[0] == "t,x,y,z,a,c"


def test_option_of_another_interpolator_is_refused(tmp_path, program):
    out = tmp_path / "o.txt"
    r = CliRunner().invoke(cli, ["convert", str(program), "-m", "xyzac-trt", "-o", str(out), "--weight", "2"])
    assert r.exit_code != 0
    assert "--weight is an option of the biarc interpolator" in r.output
    assert not out.exists()


def test_errors_leave_no_output(tmp_path):
    bad = tmp_path / "bad.ngc"
    bad.write_text("G21 G94 F100\nG1 A80\nM2\n")         # A beyond its +50 deg limit
    out = tmp_path / "o.txt"
    from cncmotion.cli import main
    with pytest.raises(SystemExit) as exc:
        main(["convert", str(bad), "-m", "xyzac-trt", "-o", str(out), "-q"])
    assert exc.value.code == 3          # EXIT_CANNOT_PLAN: a joint range cannot be kept
    assert not out.exists()


def test_dash_o_options_reach_the_interpolator_and_others_are_refused(tmp_path):
    """``-O biarc.ik=projected`` plans Table 4.1 on the thesis head, which the exact IK refuses at its start at
    the pole (the refusal names the option); ``-O`` for an interpolator not chosen is a usage error."""
    from pathlib import Path

    table = Path(__file__).resolve().parents[1] / "programs" / "thesis-table-4-1.ngc"
    out = tmp_path / "t41.npy"
    base = ["convert", str(table), "-m", "thesis-ac-head", "-i", "biarc", "-f", "npy", "-o", str(out), "-q"]
    refused = CliRunner().invoke(cli, base)
    assert refused.exit_code != 0 and "-O biarc.ik=projected" in str(refused.exception) and not out.exists()
    r = run(base + ["-O", "biarc.ik=projected", "--report", str(tmp_path / "r.json")])
    assert r.exit_code == 0, r.output
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["options"] == {"ik": "projected"}
    assert all(j["ratio_j"] <= 1.002 for j in report["joints"].values())
    other = CliRunner().invoke(cli, base + ["-O", "subdivision.w=0.05"])
    assert other.exit_code != 0 and "names the subdivision interpolator" in other.output
