"""``cncmotion check STREAM -m MACHINE`` and the stream reader it shares with ``compare --against``.

Round trips (convert -> check, every format, every shipped machine, the same peaks as ``convert --report``),
constructed streams that break a limit at a known sample by a known ratio, LinuxCNC's and halsampler's
layouts, bad text named by line and column, and chunked reading equal to whole reading.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from cncmotion.cli import main
from cncmotion.emit import StreamMeta, read_stream, write_stream
from cncmotion.emit.meta import StreamFormatError
from cncmotion.emit.readers import StreamTextError, open_joint_stream

T = 1e-3
JOINTS = ("x", "y", "z", "a", "c")
UNITS = ("mm", "mm", "mm", "deg", "deg")
MACHINES = ("xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head")
PROGRAM = "G21 G90 G94\nG0 X5 Y5\nG1 X20 F600\nG1 Y15 {r}-10 C45 F900\nG4 P0.05\nG1 X12 {r}5 C-20 F1200\nG0 Z5\nM2\n"


class Result:
    def __init__(self, exit_code, output):
        self.exit_code, self.output = exit_code, output


@pytest.fixture()
def run(capsys):
    """The console entry point (``cncmotion.cli.main``, which chooses the exit status): exit code, stdout + stderr."""
    def invoke(args):
        with pytest.raises(SystemExit) as exc:
            main([str(a) for a in args])
        out = capsys.readouterr()
        return Result(exc.value.code, out.out + out.err)
    return invoke


@pytest.fixture()
def check_json(run):
    def invoke(tmp_path, stream, machine, *extra):
        out = tmp_path / "check.json"
        if out.exists():
            out.unlink()
        r = run(["check", stream, "-m", machine, "--json", out, *extra])
        return r, (json.loads(out.read_text()) if out.exists() else None)
    return invoke


@pytest.mark.parametrize("machine", MACHINES)
def test_convert_then_check_passes_with_the_peaks_of_convert_report(tmp_path, machine, check_json, run):
    rotary = "B" if machine == "xyzbc-trt" else "A"
    prog = tmp_path / "part.ngc"
    prog.write_text(PROGRAM.format(r=rotary))
    for fmt in ("halstreamer", "csv", "npy", "npz"):
        out, rep_path = tmp_path / f"s.{fmt}", tmp_path / f"rep.{fmt}.json"
        r = run(["convert", str(prog), "-m", machine, "-f", fmt, "-o", str(out), "--report", str(rep_path), "-q"])
        assert r.exit_code == 0, r.output
        report = json.loads(rep_path.read_text())
        r, rep = check_json(tmp_path, out, machine)
        assert r.exit_code == 0, r.output
        assert rep["within_limits"] and rep["broken"] == [] and "within every limit" in r.output
        assert rep["kind"] == fmt and rep["written_by_cncmotion"] and rep["period_source"] == "metadata"
        assert rep["samples"] == report["samples"] and rep["period_s"] == report["period_s"]
        for name, conv in report["joints"].items():
            got = rep["joints"][name]
            assert (got["position"]["min"], got["position"]["max"]) == (conv["pos_min"], conv["pos_max"])
            for q in "vaj":                      # exact: the same accumulator on the very doubles written
                assert (got[q]["peak"], got[q]["sample"], got[q]["ratio"]) == \
                       (conv[f"max_{q}"], conv[f"argmax_{q}"], conv[f"ratio_{q}"]), (fmt, name, q)
                assert got[q]["t_s"] == pytest.approx(conv[f"argmax_{q}"] * T)
        assert rep["joints"]["x"]["v"]["peak"] > 9.9          # the program moves: F600 along X


def _write(tmp_path, values, name="s.txt", fmt="halstreamer"):
    path = tmp_path / name
    write_stream(path, fmt, None, values, StreamMeta("xyzac-trt", "constructed", T, JOINTS, UNITS))
    return path


def test_a_velocity_step_is_caught_at_its_sample_with_its_ratio(tmp_path, check_json):
    v = np.zeros((2000, 5))
    v[:, 3] = -10.0
    v[1234:, 1] = 0.03          # y jumps 0.03 mm in one period: v = 30 mm/s = 1.5 vmax at sample 1234
    path = _write(tmp_path, v)
    r, rep = check_json(tmp_path, path, "xyzac-trt")
    assert r.exit_code == 3, r.output
    y = rep["joints"]["y"]
    assert y["v"]["sample"] == 1234 and y["v"]["ratio"] == pytest.approx(1.5, rel=1e-9)
    assert y["v"]["over"] == 1 and y["v"]["t_s"] == pytest.approx(1.234)
    assert y["v"]["line"] == 1234 + 1 + sum(1 for ln in path.read_text().splitlines() if ln.startswith("#"))
    assert y["a"]["sample"] == 1234 and y["a"]["ratio"] == pytest.approx(0.03 / T ** 2 / 300)
    assert y["j"]["sample"] == 1235 and y["j"]["ratio"] == pytest.approx(2 * 0.03 / T ** 3 / 3000)
    broken = {(b["joint"], b["quantity"]) for b in rep["broken"]}
    assert broken == {("y", "v"), ("y", "a"), ("y", "j")}            # no other joint is blamed
    assert all(rep["joints"][j][q]["peak"] == 0 for j in "xzac" for q in "vaj")
    assert "y v 1.5 x at sample 1234" in r.output and "BROKEN" in r.output


def test_a_position_outside_its_range_is_caught(tmp_path, check_json):
    v = np.zeros((50, 5))
    v[:, 3] = np.linspace(0, -100.5, 50)       # A below its minimum -100 deg from some sample on
    first_out = int(np.argmax(v[:, 3] < -100))
    path = _write(tmp_path, v, "p.npz", "npz")
    r, rep = check_json(tmp_path, path, "xyzac-trt", "--rtol", "1e9")    # the ramp's start steps do not count
    assert r.exit_code == 3
    a = rep["joints"]["a"]["position"]
    assert a["min"] == -100.5 and a["sample"] == 49 and a["outside"] == 50 - first_out
    assert a["margin"] == pytest.approx(-0.5) and a["line"] is None
    assert [(b["joint"], b["quantity"]) for b in rep["broken"]] == [("a", "position")]


def test_check_without_json_prints_a_table_and_the_exit_code_is_documented(tmp_path, run):
    v = np.zeros((10, 5))
    path = _write(tmp_path, v, "rest.csv", "csv")
    r = run(["check", str(path), "-m", "xyzac-trt"])
    assert r.exit_code == 0
    assert r.output.splitlines()[2].split()[:4] == ["joint", "quantity", "peak", "limit"]
    from cncmotion.commands.check import EXIT_LIMIT_BROKEN, LimitsBroken
    from cncmotion.timelaw import TOLERANCE
    assert EXIT_LIMIT_BROKEN == LimitsBroken.exit_code == 3
    assert "ratios <= 1 + 0.002" in r.output and TOLERANCE == 0.002


# -- streams cncmotion did not write ---------------------------------------------------------------

def _lcnc_text(values, full=False):
    """A recording in lcnc_run.sh's layout (lcnc_cfg/lcnc_convert.py): header, then tick j0..j4 [world, state]."""
    head = ("# LinuxCNC 2.9 (linuxcnc-uspace) xyzac-trt sim, servo period 1 ms\n# program: imp.ngc\n"
            "# overrun markers: 0, tag gaps: 0\n")
    if full:
        head += ("# tick j0 j1 j2 j3 j4 x y z a c current_vel program_line motion_type "
                 "switchkins_type in_position coord_mode\n")
    else:
        head += "# trimmed: full-file ticks 0..9 (10 ticks = 0.009 s)\n# tick j0 j1 j2 j3 j4   (X Y Z mm, A C deg)\n"
    rows = []
    for k, row in enumerate(values):
        extra = " " + " ".join("%.9f" % (x + 100) for x in row) + " 12.5 33 2 1 0 1" if full else ""
        rows.append(f"{k} " + " ".join("%.9f" % x for x in row) + extra + "\n")
    return head + "".join(rows)


@pytest.mark.parametrize("full", [False, True])
def test_a_linuxcnc_recording_is_read_by_its_column_names(tmp_path, full, check_json):
    m = 400
    t = np.arange(m) * T
    v = np.column_stack([5 * np.sin(3 * t), 40 * t ** 2, 0 * t, -5 + t, 30 * t])
    v[200:, 1] += 0.05                       # y: a 50 mm/s step at sample 200, 2.5 x vmax
    path = tmp_path / ("imp.txt.full.txt" if full else "imp.txt")
    path.write_text(_lcnc_text(v, full))
    r, rep = check_json(tmp_path, path, "xyzac-trt")
    assert r.exit_code == 3
    assert rep["kind"] == "lcnc" and not rep["written_by_cncmotion"]
    assert rep["column_names"] == ["j0", "j1", "j2", "j3", "j4"] and rep["columns"] == [2, 3, 4, 5, 6]
    assert rep["time_column"] == "tick" and rep["period_source"] == "metadata" and rep["units_from"] == "machine"
    y = rep["joints"]["y"]["v"]
    assert y["sample"] == 200 and y["line"] == 200 + (6 if not full else 5)
    assert y["ratio"] == pytest.approx((0.05 + 40 * (0.2 ** 2 - 0.199 ** 2)) / T / 20, rel=1e-6)
    assert rep["joints"]["c"]["v"]["ratio"] == pytest.approx(1.0, abs=1e-6)   # 30 deg/s: at the limit, not over
    assert {b["joint"] for b in rep["broken"]} == {"y"}
    # compare --against reads the same file the same way
    from cncmotion.compare import read_joint_stream
    tt, vv = read_joint_stream(str(path), 5, 0.5)
    assert np.allclose(tt, t) and np.allclose(vv, v, atol=1e-9)


LCNC_EXCERPT = Path(__file__).parent / "data" / "lcnc_impeller_head_excerpt.txt"


def test_a_real_linuxcnc_recording_breaks_the_limits_the_baseline_names(tmp_path, check_json):
    """LinuxCNC 2.9's own joints on the impeller's first blocks (lcnc_run.sh, excerpt of 200 ticks): check finds
    the peaks ../shared/lcnc/baselines/impeller_tcp.stats.txt gives for the whole program, Y v 36.539 mm/s
    (1.83 x vmax) and Z a 489.69 mm/s^2 (1.63 x amax), at the ticks where they are."""
    r, rep = check_json(tmp_path, LCNC_EXCERPT, "xyzac-trt")
    assert r.exit_code == 3
    assert rep["kind"] == "lcnc" and rep["period_s"] == T and rep["samples"] == 200
    y, z = rep["joints"]["y"]["v"], rep["joints"]["z"]["a"]
    assert y["peak"] == pytest.approx(36.539472, abs=1e-6) and y["ratio"] == pytest.approx(1.827, abs=1e-3)
    assert z["peak"] == pytest.approx(489.686, abs=1e-6) and z["ratio"] == pytest.approx(1.632, abs=1e-3)
    ticks = np.loadtxt(LCNC_EXCERPT, usecols=0)
    assert (ticks[y["sample"]], ticks[z["sample"]]) == (2396, 2400)
    assert LCNC_EXCERPT.read_text().splitlines()[y["line"] - 1].startswith("2396 ")
    broken = {(b["joint"], b["quantity"]) for b in rep["broken"]}
    assert {("y", "v"), ("z", "a")} <= broken and ("x", "v") not in broken
    assert y["t_s"] == pytest.approx(2.396) and z["t_s"] == pytest.approx(2.4)      # the time of the tick column


def test_halsampler_text_with_a_counter_and_generic_csv(tmp_path, check_json):
    v = np.zeros((30, 5))
    v[:, 0] = np.arange(30) * 0.002          # 2 mm/s at 1 ms, 4 mm/s at 0.5 ms
    hs = tmp_path / "hs.txt"
    hs.write_text("".join(f"{k + 1000} " + " ".join(repr(float(x)) for x in row) + "\n" for k, row in enumerate(v)))
    s = open_joint_stream(hs, n_joints=5, default_period_s=T)
    assert (s.layout.kind, s.layout.time_kind, s.layout.joint_columns) == ("halsampler", "tick", (1, 2, 3, 4, 5))
    assert np.array_equal(s.read_all(), v)
    r, rep = check_json(tmp_path, hs, "xyzac-trt", "--period-ms", "0.5")
    assert rep["period_source"] == "period_ms option" and rep["joints"]["x"]["v"]["peak"] == pytest.approx(4.0)
    csv = tmp_path / "g.csv"                 # a header with a time column and an extra column; no sidecar
    csv.write_text("time,c,a,z,y,x,spindle [rpm]\n" + "".join(
        f"{k * 0.004:.6f},{row[4]},{row[3]},{row[2]},{row[1]},{row[0]},1000\n" for k, row in enumerate(v)))
    s = open_joint_stream(csv, n_joints=5, joint_names=JOINTS, default_period_s=T)
    assert s.layout.period_s == 0.004 and s.layout.period_source == "time column"
    assert s.layout.joint_columns == (5, 4, 3, 2, 1) and np.array_equal(s.read_all(), v)
    bare = tmp_path / "bare.csv"             # no header: five joint columns
    bare.write_text("".join(",".join(repr(float(x)) for x in row) + "\n" for row in v))
    s = open_joint_stream(bare, n_joints=5, default_period_s=T)
    assert s.layout.kind == "csv" and s.layout.period_source == "default" and np.array_equal(s.read_all(), v)
    r, rep = check_json(tmp_path, csv, "xyzac-trt", "--columns", "x,y,z,a,c")
    assert r.exit_code == 0 and rep["columns"] == [6, 5, 4, 3, 2]
    r, rep = check_json(tmp_path, csv, "xyzac-trt", "--columns", "6,5,4,3,2")
    assert r.exit_code == 0 and rep["joints"]["x"]["v"]["peak"] == pytest.approx(0.5)


def test_foreign_arrays(tmp_path):
    v = np.cumsum(np.full((100, 5), 1e-3), axis=0)
    np.save(tmp_path / "plain.npy", v.astype(np.float32))
    s = open_joint_stream(tmp_path / "plain.npy", n_joints=5, default_period_s=T, chunk_rows=7)
    assert s.layout.kind == "npy" and s.layout.time_column is None
    assert np.array_equal(s.read_all(), v.astype(np.float32).astype(np.float64))
    np.savez(tmp_path / "two.npz", a=v, b=v)
    with pytest.raises(StreamFormatError, match="holds 'data'"):
        open_joint_stream(tmp_path / "two.npz", n_joints=5, default_period_s=T)
    bad = v.copy()
    bad[77, 2] = np.nan
    np.save(tmp_path / "nan.npy", bad)
    s = open_joint_stream(tmp_path / "nan.npy", n_joints=5, default_period_s=T, chunk_rows=10)
    with pytest.raises(StreamFormatError, match="sample 77, column 3"):
        s.read_all()


def test_a_stream_of_other_joints_or_units_is_refused(tmp_path, run):
    path = tmp_path / "bc.txt"
    write_stream(path, "halstreamer", None, np.zeros((5, 5)),
                 StreamMeta("xyzbc-trt", "p", T, ("x", "y", "z", "b", "c"), UNITS))
    r = run(["check", str(path), "-m", "xyzac-trt"])
    assert r.exit_code == 1 and "joints are x y z b c" in r.output
    from cncmotion.compare import read_joint_stream
    with pytest.raises(StreamFormatError, match="joints are x y z b c"):
        read_joint_stream(str(path), 5, T, JOINTS, UNITS)


# -- bad text --------------------------------------------------------------------------------------

ROW = "1 2 3 4 5\n"


@pytest.mark.parametrize("text, line, col, what", [
    (ROW + "1 2 x 4 5\n", 2, 5, "'x' is not a finite number; expected a decimal number"),
    (ROW + "1 2 3 4\n", 2, 8, "4 values in this row; expected 5 numbers separated by spaces"),
    (ROW + "1 2 3 4 5 6\n", 2, 11, "6 values in this row; expected 5"),
    (ROW + "nan 2 3 4 5\n", 2, 1, "'nan' is not a finite number"),
    (ROW + "1 2 3 4 1e999\n", 2, 9, "'1e999' is not a finite number"),
    (ROW + "1 2 3 4 5 # note\n", 2, 11, "'#' inside a data row"),
    ("# c\n" + ROW + "\n" + ROW + "1 2 3 4 5a\n", 5, 9, "'5a' is not a finite number"),
    ("0 " + ROW + "1 " + ROW + "overrun\n2 " + ROW, 3, 1, "'overrun' marker"),
    ("0 " + ROW + "1 " + ROW + "2 " + ROW + "4 " + ROW, 4, 1, "sample counter 4 follows 2; expected 3 (consecutive"),
    ("t,x,y,z,a,c\n0.000,1,2,3,4,5\n0.001,1,2,3,4,5\n0.002,1,2,3,4,5\n0.004,1,2,3,4,5\n", 5, 1,
     "time 0.004 s follows 0.002 s (a step of 2 ms); expected a step of 1 ms"),
    ("x,y,z,,c\n", 1, 1, "neither numbers nor a header"),
    ("1 2 x 4 5\n" + ROW, 1, 5, "'x' is not a finite number"),           # a first row is a header only without numbers
])
def test_bad_text_is_named_by_line_and_column(tmp_path, text, line, col, what, run):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(StreamTextError) as exc:
        open_joint_stream(path, n_joints=5, default_period_s=T).read_all()
    msg = str(exc.value)
    assert msg.startswith(f"{path}:{line}:{col}: error: ") and what in msg, msg
    r = run(["check", str(path), "-m", "xyzac-trt"])
    assert r.exit_code == 1 and f"{path}:{line}:{col}: error: " in r.output


def test_errors_and_lines_far_into_a_file_read_in_small_chunks(tmp_path):
    m = 5000
    rows = [" ".join(f"{k * 1e-3 + j:.6f}" for j in range(5)) for k in range(m)]
    rows.insert(3000, "# a comment in the middle")
    text = "# header\n" + "\n".join(rows) + "\n"
    path = tmp_path / "long.txt"
    path.write_text(text)
    whole = open_joint_stream(path, n_joints=5, default_period_s=T).read_all()
    small = open_joint_stream(path, n_joints=5, default_period_s=T, chunk_bytes=997)
    assert np.array_equal(np.concatenate(list(small.chunks())), whole) and whole.shape == (m, 5)
    assert small.line_of_sample(0) == 2 and small.line_of_sample(2999) == 3001
    assert small.line_of_sample(3000) == 3003 and small.line_of_sample(m - 1) == m + 2
    lines = text.splitlines(keepends=True)
    lines[4321] = lines[4321].replace(" ", " 2,", 1)
    path.write_text("".join(lines))
    with pytest.raises(StreamTextError, match=r":4322:10: error: '2,5.31\d+' is not a finite number"):
        open_joint_stream(path, n_joints=5, default_period_s=T, chunk_bytes=997).read_all()


def test_truncated_cncmotion_stream_and_wrong_columns_are_refused(tmp_path, run):
    path = _write(tmp_path, np.zeros((20, 5)))
    text = path.read_text().splitlines(keepends=True)
    path.write_text("".join(text[:-3]))
    r = run(["check", str(path), "-m", "xyzac-trt"])
    assert r.exit_code == 1 and "declares 20 samples but the file has 17" in r.output
    wide = tmp_path / "wide.txt"
    wide.write_text("1 2 3 4 5 6 7\n" * 4)
    r = run(["check", str(wide), "-m", "xyzac-trt"])
    assert r.exit_code == 1 and "--columns" in r.output
    r = run(["check", str(wide), "-m", "xyzac-trt", "--columns", "3-7"])
    assert r.exit_code == 0, r.output
    r = run(["check", str(wide), "-m", "xyzac-trt", "--columns", "4-8"])
    assert r.exit_code == 1 and "asks for column 8; the file has 7" in r.output


def test_read_stream_and_the_reader_agree_on_every_cncmotion_format(tmp_path):
    rng = np.random.default_rng(3)
    v = rng.normal(size=(3001, 5)) * [1, 10, 100, 1e-6, 1e4]
    for fmt in ("halstreamer", "csv", "npy", "npz"):
        path = _write(tmp_path, v, f"r.{fmt}", fmt)
        s = open_joint_stream(path, n_joints=5, chunk_bytes=4096, chunk_rows=333)
        assert np.array_equal(s.read_all(), read_stream(path).values) and s.layout.joint_names == JOINTS


@pytest.mark.lcnc
@pytest.mark.skipif(shutil.which("halrun") is None, reason="LinuxCNC halrun not installed")
def test_halsampler_text_of_a_real_hal_run(tmp_path, check_json):
    """A stream played through LinuxCNC's HAL (streamer -> sampler, ``halsampler -t``, 1.5 s of real time) and
    checked from halsampler's own text: the counter column, the pins' 6 decimals, the break where it was put."""
    from cncmotion.hal import HalBusyError, run_hal_playback

    t = np.arange(1500) * T
    v = np.column_stack([3 * np.sin(2 * np.pi * t / 1.5), 0 * t, 1 + 0 * t, -10 + 0 * t, 20 * t])
    v[700:, 1] = 0.03                         # 30 mm/s for one period: 1.5 x vmax at sample 700
    path = _write(tmp_path, v)
    try:
        pb = run_hal_playback(path, 5, exact=False, tagged=True)
    except HalBusyError as exc:
        pytest.skip(str(exc))
    rec = tmp_path / "sampled.txt"
    rec.write_text("\n".join(pb.sampler_lines) + "\n")     # counter, 5 pins, the streamer's underruns
    assert len(pb.sampler_lines[0].split()) == 7
    r, rep = check_json(tmp_path, rec, "xyzac-trt", "--columns", "2-6")
    assert r.exit_code == 3, r.output
    assert rep["kind"] == "halsampler" and rep["time_column"] == "tick" and rep["samples"] == 1500
    y = rep["joints"]["y"]["v"]
    assert (y["sample"], y["line"]) == (700, 701) and y["ratio"] == pytest.approx(1.5, rel=1e-9)
    r0, exact = check_json(tmp_path, path, "xyzac-trt")
    for q, tol in (("v", 2e-6 / T), ("a", 4e-6 / T ** 2)):   # 6 decimals of halsampler's %f
        assert rep["joints"]["x"][q]["peak"] == pytest.approx(exact["joints"]["x"][q]["peak"], abs=tol)
    assert [(b["joint"], b["quantity"], b["sample"]) for b in rep["broken"]] == [("y", "v", 700), ("y", "a", 700),
                                                                                 ("y", "j", 701)]


@pytest.mark.parametrize("sep", [" ", ","])
def test_blank_lines_are_skipped_and_lines_still_counted(tmp_path, sep):
    rows = [sep.join(str(k + j) for j in range(5)) for k in range(6)]
    path = tmp_path / "blank.txt"
    path.write_text(rows[0] + "\n\n" + rows[1] + "\n  \t\n" + "\n".join(rows[2:]) + "\n")
    s = open_joint_stream(path, n_joints=5, default_period_s=T)
    assert s.read_all()[:, 0].tolist() == [0, 1, 2, 3, 4, 5]
    assert [s.line_of_sample(k) for k in range(6)] == [1, 3, 5, 6, 7, 8]


def test_chunked_reading_gives_the_statistics_of_the_whole_stream(tmp_path):
    """What check computes a chunk at a time (reader chunks of ~40 rows into the accumulator) equals
    joint_stats on the whole array: peaks, their samples, counts over the limits, position extremes."""
    from cncmotion.emit.stats import JointStatsAccumulator, joint_stats

    rng = np.random.default_rng(11)
    v = np.cumsum(np.cumsum(rng.normal(size=(4000, 5)) * 1e-4, axis=0), axis=0)
    v[2345, 2] += 0.05                                    # a spike that lands inside some chunk
    limits = dict(vmax=[20] * 5, amax=[300] * 5, jmax=[3000] * 5)
    for fmt in ("halstreamer", "npy"):
        path = _write(tmp_path, v, f"c.{fmt}", fmt)
        s = open_joint_stream(path, n_joints=5, chunk_bytes=2000, chunk_rows=37)
        acc = JointStatsAccumulator(T, **limits, joint_names=JOINTS)
        sizes = []
        for chunk in s.chunks():
            acc.update(chunk)
            sizes.append(chunk.shape[0])
        assert len(sizes) > 50 and sum(sizes) == 4000
        assert acc.result() == joint_stats(v, T, **limits, joint_names=JOINTS)
