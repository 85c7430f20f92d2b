"""``cncmotion compare``: one table for linear and biarc through the pipeline, JSON, --against, --plot."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import cli

# Three short blocks on the thesis head: the head turns and X Y move (a joint program), away from the pole.
PROGRAM = "G21 G90 G94\nG0 A10\nG1 X10 A14 C-3 F1200\nX20 Y3 A18 C-5\nX30 A21 C-9\nM2\n"


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    p = tmp_path_factory.mktemp("cmp") / "turns.ngc"
    p.write_text(PROGRAM)
    return p


def run(args):
    return CliRunner().invoke(cli, args, catch_exceptions=False)


@pytest.fixture(scope="module")
def report(program, tmp_path_factory):
    out = tmp_path_factory.mktemp("cmpout") / "cmp.json"
    r = run(["compare", str(program), "-m", "thesis-ac-head", "-i", "linear", "-i", "biarc", "--corner-deg", "90",
             "--json", str(out)])
    assert r.exit_code == 0, r.output
    return r.output, json.loads(out.read_text())


def test_table_and_json_hold_the_same_numbers(report):
    text, rep = report
    assert rep["joint_names"] == ["x", "y", "z", "a", "c"]
    assert set(rep["columns"]) == {"linear", "biarc"}
    header = [line for line in text.splitlines() if line.startswith("measure")][0].split()
    assert header == ["measure", "linear", "biarc"]
    row = [line for line in text.splitlines() if line.startswith("cycle time [s]")][0].split()
    assert float(row[-2]) == pytest.approx(rep["columns"]["linear"]["cycle_time_s"], rel=1e-3)
    assert float(row[-1]) == pytest.approx(rep["columns"]["biarc"]["cycle_time_s"], rel=1e-3)


def test_both_interpolators_stay_within_the_limits_and_near_the_program(report):
    _, rep = report
    for name, col in rep["columns"].items():
        assert max(col["v_ratio"]) <= 1.003, name
        assert max(col["a_ratio"]) <= 1.003, name
        assert col["feed_max_ratio"] <= 1.003, name
    lin, bi = rep["columns"]["linear"], rep["columns"]["biarc"]
    # both stay near the programmed path (a joint program: the tip swings about the head's pivot)
    assert bi["axis_dev_max_deg"] < 1.0 and lin["axis_dev_max_deg"] < 1.0
    assert bi["tip_dev_max_mm"] < 1.0 and lin["tip_dev_max_mm"] < 1.0
    # the linear joint path has corners at the junctions, which the time law passes within the corner
    # allowance 0.25 jmax T^2; the C1 biarc passes them smoothly: both within the measure's bounds for smooth
    # motion (2 jmax T^2 for dv, 6 jmax T for da; thesis-ac-head's jmax in mm/s^3 and deg/s^3, T = 1 ms)
    jmax, T = np.array([50000, 50000, 50000, 6000, 9000]), 1e-3
    for col in (lin, bi):
        assert np.all(np.array(col["junction_v_jump"]) <= 2.25 * jmax * T ** 2)
        assert np.all(np.array(col["junction_a_jump"]) <= 6 * jmax * T)
    assert max(lin["junction_v_jump"]) > 0 and max(bi["junction_v_jump"]) > 0
    assert bi["cycle_time_s"] != lin["cycle_time_s"]
    # exact-axis IK: the joints realize the interpolated tool axis (the linear path's pose is the joints')
    assert bi["ik_axis_dev_max_deg"] < 1e-6 and lin["ik_axis_dev_max_deg"] < 1e-6


def test_against_a_recorded_stream_adds_a_column(program, tmp_path):
    # record "our" linear stream as LinuxCNC's halsampler would: tick j0..j4 in mm / deg, rest ticks around
    from cncmotion.gcode import parse_file
    from cncmotion.machine import load_machine
    from cncmotion.pipeline import plan_motion

    machine = load_machine("thesis-ac-head")
    traj = plan_motion(parse_file(str(program)), machine, "linear")
    values = machine.joints_to_output(traj.joints)
    values = np.vstack((values[:1], values[:1], values, values[-1:], values[-1:]))
    rec = tmp_path / "lcnc.txt"
    rec.write_text("# tick j0 j1 j2 j3 j4\n" + "".join(
        f"{k} " + " ".join(f"{x:.10g}" for x in row) + "\n" for k, row in enumerate(values)))
    out = tmp_path / "c.json"
    r = run(["compare", str(program), "-m", "thesis-ac-head", "-i", "linear", "--against", str(rec),
             "--against-name", "lcnc", "--json", str(out)])
    assert r.exit_code == 0, r.output
    rep = json.loads(out.read_text())
    lin, rec_col = rep["columns"]["linear"], rep["columns"]["lcnc"]
    assert rec_col["cycle_time_s"] == pytest.approx(lin["cycle_time_s"], abs=2e-3)
    # 10 significant digits of the recording: v to ~1e-5, a (a second difference at 1 ms) to ~1e-2
    assert np.allclose(rec_col["v_max"], lin["v_max"], rtol=1e-6, atol=1e-5)
    assert np.allclose(rec_col["a_max"], lin["a_max"], rtol=1e-4, atol=2e-2)
    assert rec_col["tip_dev_max_mm"] == pytest.approx(lin["tip_dev_max_mm"], abs=1e-6)


def test_bad_option_word_and_unknown_interpolator_option(program):
    r = CliRunner().invoke(cli, ["compare", str(program), "-m", "thesis-ac-head", "-O", "weight=2"])
    assert r.exit_code != 0 and "INTERPOLATOR.KEY=VALUE" in r.output
    from cncmotion.cli import main
    with pytest.raises(SystemExit) as exc:
        main(["compare", str(program), "-m", "thesis-ac-head", "-i", "biarc", "-O", "biarc.wieght=2"])
    assert exc.value.code == 1


def test_plots(program, tmp_path):
    pytest.importorskip("matplotlib")
    r = run(["compare", str(program), "-m", "thesis-ac-head", "-i", "linear", "-i", "biarc", "--corner-deg", "90",
             "--plot", str(tmp_path / "figs")])
    assert r.exit_code == 0, r.output
    for stem in ("joints", "cspace", "closeup", "derivatives_a", "derivatives_c"):
        assert (tmp_path / "figs" / f"{stem}.png").stat().st_size > 1000
        assert (tmp_path / "figs" / f"{stem}.svg").exists()


def test_an_interpolator_that_cannot_plan_the_program_is_a_refused_column(program, tmp_path, monkeypatch):
    """One interpolator refusing the program (here forced) leaves the others' comparison standing: its
    column reads 'refused', the reason follows the table, the JSON holds it, and the exit code is 0; when
    every interpolator refuses, compare fails with the first reason."""
    import cncmotion.streaming as streaming
    from cncmotion.errors import MotionError

    real = streaming.stream_motion

    def stream_motion(program, machine, interpolator, *args, **kwargs):
        if interpolator == "biarc":
            raise MotionError("line 3: forced refusal for the test")
        return real(program, machine, interpolator, *args, **kwargs)

    monkeypatch.setattr(streaming, "stream_motion", stream_motion)
    out = tmp_path / "cmp.json"
    r = CliRunner().invoke(cli, ["compare", str(program), "-m", "thesis-ac-head", "-i", "linear", "-i", "biarc",
                                 "--json", str(out)])
    assert r.exit_code == 0, r.output
    assert "refused" in r.output.splitlines()[3]          # the cycle-time row
    assert "refused (biarc): line 3: forced refusal for the test" in r.output
    rep = json.loads(out.read_text())
    assert rep["columns"]["biarc"]["refused"] == "line 3: forced refusal for the test"
    assert rep["columns"]["linear"]["cycle_time_s"] > 0
    r = CliRunner().invoke(cli, ["compare", str(program), "-m", "thesis-ac-head", "-i", "biarc"])
    assert r.exit_code != 0 and isinstance(r.exception, MotionError) and "forced refusal" in str(r.exception)
