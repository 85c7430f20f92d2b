"""``cncmotion fourbar``: printed summary, JSON, CSV, figures and errors."""

from __future__ import annotations

import csv
import json
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import main
from cncmotion.commands.fourbar import fourbar
from cncmotion.fourbar import FourBar, deviation

CASE = ["--a1", "100", "--a2", "200", "--g", "300", "--h", "300", "--keys", "8", "--w", "0.0625",
        "--constrained-rounds", "1", "--rounds", "5"]


def _run(args):
    result = CliRunner().invoke(fourbar, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result.output


def test_summary_json_and_csv(tmp_path):
    out = _run(CASE + ["--no-timing", "--json", str(tmp_path / "r.json"), "-o", str(tmp_path / "p.csv")])
    assert "Grashof crank-rocker, crank a1" in out
    assert "256 positions, 16 exact" in out
    assert "max 21.273 %" in out and "max 0.373 %" in out
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["classification"]["kind"] == "crank-rocker"
    assert report["positions"] == 256 and report["curve"] == "closed curve"
    assert report["deviation_slice_pct"]["max"] == pytest.approx(21.2734, rel=1e-4)
    assert report["max_constraint_residual"] < 1e-13
    assert "timing" not in report
    with open(tmp_path / "p.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 256
    z = np.array([[float(r[k]) for k in ("Z1", "Z2", "Z3", "Z4")] for r in rows])
    exact = np.array([r["exact"] == "1" for r in rows])
    assert np.count_nonzero(exact) == 16
    linkage = FourBar(100, 200, 300, 300)
    assert np.abs(linkage.constraint_residuals(z[exact])).max() < 1e-10
    np.testing.assert_allclose([float(r["deviation_slice_pct"]) for r in rows], deviation(linkage, z).per_point,
                               rtol=1e-5, atol=1e-8)
    assert float(rows[0]["deviation_slice_pct"]) == 0.0 and rows[32]["round"] == "0"
    first_pivot = (float(rows[0]["input_pivot_x_mm"]), float(rows[0]["input_pivot_y_mm"]))
    assert np.hypot(first_pivot[0] + 150.0, first_pivot[1]) == pytest.approx(100.0)


def test_timing_is_reported(tmp_path):
    out = _run(CASE[:-2] + ["--rounds", "2", "--json", str(tmp_path / "r.json")])
    assert "timing for 32 positions" in out
    timing = json.loads((tmp_path / "r.json").read_text())["timing"]
    assert timing["positions"] == 32 and timing["exact_s"] > 0 and timing["subdivision_s"] > 0


def test_non_grashof_is_open(tmp_path):
    result = CliRunner().invoke(fourbar, ["--a1", "250", "--a2", "400", "--keys", "8", "--placement",
                                          "arc-length", "--no-timing", "--json", "-"], catch_exceptions=False)
    assert result.exit_code == 0
    assert "non-Grashof rocker-rocker" in result.stderr
    assert "open curve (end points doubled): 225 positions" in result.stderr
    report = json.loads(result.stdout)  # the summary went to stderr: stdout is pure JSON
    assert report["deviation_nearest_pct"]["max"] == pytest.approx(1.8719, rel=1e-3)


def test_plots_are_written(tmp_path):
    pytest.importorskip("matplotlib")
    _run(CASE[:-2] + ["--rounds", "3", "--no-timing", "--plot", str(tmp_path / "fig")])
    for stem in ("fourbar_positions", "fourbar_image_curve"):
        png = (tmp_path / "fig" / f"{stem}.png").read_bytes()
        assert png.startswith(b"\x89PNG") and len(png) > 10000
        assert b"<svg" in (tmp_path / "fig" / f"{stem}.svg").read_bytes()[:2000]


def test_missing_matplotlib_is_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(SystemExit) as exc:
        main(["fourbar", "--no-timing", "--plot", str(tmp_path)])
    assert exc.value.code == 4          # EXIT_IO: an output (the plots) cannot be written
    assert "--plot needs matplotlib" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--a1", "1000"], "cannot be assembled"),
    (["--w", "0.2"], "shape parameter w"),
    (["--constrained-rounds", "6"], "constrained rounds"),
    (["--keys", "2"], "at least 3 key positions"),
    (["--a1", "250", "--a2", "400", "--interval", "1"], "interval 1 does not exist"),
])
def test_errors_exit_1_with_a_message(args, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["fourbar", "--no-timing"] + args)
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("cncmotion: ") and message in err


def test_failed_run_leaves_no_output(tmp_path, capsys):
    target = tmp_path / "r.json"
    with pytest.raises(SystemExit):
        main(["fourbar", "--no-timing", "--w", "0", "--json", str(target)])
    assert not target.exists() and list(tmp_path.iterdir()) == []
