"""Bounded memory for compare, convert --report and blocks --format json (issue 15 item 1): the windowed,
chunk-by-chunk results equal the whole-program ones.

``compare_program`` plans each run a window of blocks at a time into a spool and measures it a chunk of samples
at a time (``cncmotion.stream_measures``); the reference here is the code of before: ``plan_motion`` of the
whole program and ``compare.stream_metrics`` on its whole arrays.  Maxima, lines and the motion time are equal
exactly; the RMS tip deviation and the mean feed ratio are sums in another order (equal to 1e-12 relative).
A small ``window_blocks`` and a small ``MEASURE_CHUNK`` force many windows and chunks.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from cncmotion import stream_measures
from cncmotion.block_time import trajectory_block_time
from cncmotion.cli import main
from cncmotion.commands.compare import ProgramReference, close_streams, compare_program
from cncmotion.compare import realized_axis_deviation_deg, stream_metrics
from cncmotion.compare import program_axis_speed
from cncmotion.gcode import parse_file, parse_text
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion

from test_stream_hashes import IMPELLER, PROGRAMS, PROJECTED, SQUARE, TABLE_31, THESIS, TRT

SUMS = ("tip_dev_rms_mm", "feed_mean_ratio")


def whole_metrics(ref: ProgramReference, traj) -> dict:
    """The measures as compare took them before the windows: the whole trajectory's arrays at once."""
    machine = ref.machine
    kin = machine.kinematics
    block = ref.block_of_rows(traj.block)
    tip, quat = kin.forward(traj.joints)
    program_xyz = np.where(ref.blocks.tcp[block][:, None], tip, traj.joints[:, kin.linear_index])
    speed = program_axis_speed(program_xyz, np.degrees(traj.joints[:, kin.rotary_index]), traj.period_s,
                               ref.rotary_only[block])
    feed = np.where(ref.inverse_time & np.isfinite(traj.block_feed), traj.block_feed, ref.feed_per_block)
    out = stream_metrics(traj.joints, traj.period_s, rotary=machine.rotary, vmax=machine.vmax, amax=machine.amax,
                         jmax=machine.jmax, tip_mm=tip, tool_axis=kin.tool_axis(quat), key_tip_mm=ref.key_tip_mm,
                         key_axis=ref.key_axis, block=block, feed_speed=speed, feed_ref=feed[block],
                         feed_move=ref.blocks.motion[block] != 0, segment_block=ref.segment_block,
                         tolerance=(ref.blocks.tolerance_mm, ref.blocks.tolerance_deg, ref.blocks.line))
    out["ik_axis_dev_max_deg"] = float(np.max(realized_axis_deviation_deg(traj.quat, traj.joints, kin)))
    return out


def assert_same(got: dict, want: dict) -> None:
    for key, value in want.items():
        if key in SUMS:
            assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-300), key
        elif isinstance(value, float) and np.isnan(value):
            assert np.isnan(got[key]), key
        else:
            assert got[key] == value, key


def impeller_slice(lines: int = 260):
    if IMPELLER is None:
        pytest.skip("../shared/ncfiles is not beside this checkout (set CNCMOTION_NCFILES)")
    text = "\n".join(IMPELLER.read_text().splitlines()[:lines]) + "\nM2\n"
    return parse_text(text, filename="impeller-slice.ngc")


CASES = [
    ("square", TRT, "linear", {}, None), ("square", TRT, "biarc", {}, None), ("square", TRT, "subdivision", {}, None),
    ("table31", THESIS, "linear", {}, None), ("table31", THESIS, "biarc", PROJECTED, None),
    ("table31", THESIS, "subdivision", PROJECTED, 90.0),
    ("impeller", TRT, "linear", {}, None), ("impeller", TRT, "biarc", {}, None),
    ("impeller", TRT, "subdivision", {}, None),
]


def load_program(name):
    if name == "square":
        return parse_file(PROGRAMS / SQUARE)
    if name == "table31":
        return parse_file(PROGRAMS / TABLE_31)
    return impeller_slice()


@pytest.mark.parametrize("name,machine_name,interpolator,options,corner_deg", CASES,
                         ids=[f"{c[0]}-{c[2]}" for c in CASES])
def test_windowed_compare_equals_the_whole_program_measures(monkeypatch, name, machine_name, interpolator, options,
                                                            corner_deg):
    monkeypatch.setattr(stream_measures, "MEASURE_CHUNK", 1000)
    monkeypatch.setattr(stream_measures.SampleSpool.chunks, "__defaults__", (1000,))
    program = load_program(name)
    machine = load_machine(machine_name)
    report, streams = compare_program(program, machine, [interpolator], {interpolator: options} if options else {},
                                      corner_deg, window_blocks=3)
    try:
        col = report["columns"][interpolator]
        traj = plan_motion(program, machine, interpolator, options, corner_deg=corner_deg)
        assert streams[interpolator].n > 3000          # many chunks
        assert np.array_equal(streams[interpolator].joints, traj.joints)
        ref = ProgramReference(program, machine)
        assert_same(col, whole_metrics(ref, traj))
        account = trajectory_block_time(_whole_blocks(program, machine), traj.block, traj.period_s)
        got = col["block_time"]
        for key in ("line", "planned_s"):
            assert got[key].tolist() == account[key]
        for key in ("programmed_s", "lost_s"):
            assert [None if not np.isfinite(v) else v for v in got[key].tolist()] == account[key]
        for key in ("programmed_total_s", "planned_total_s", "lost_total_s"):
            assert got[key] == account[key]
    finally:
        close_streams(streams)


def _whole_blocks(program, machine):
    from cncmotion.blocks.segment import motion_blocks
    return motion_blocks(program, machine)


def test_the_reference_built_in_chunks_is_the_whole_programs(monkeypatch):
    """The per-block columns and the programmed path of ``ProgramReference``, built 7 rows at a time, are those
    of ``reference_path`` and ``motion_blocks`` of the whole program (arcs included); the programmed block times
    to rounding (an arc's length is its chunk's path's quadrature: the last bit differs where a chunk begins
    with it)."""
    from cncmotion import pipeline
    from cncmotion.block_time import programmed_block_time_s
    from cncmotion.reference_path import reference_path
    text = ("G21 G90 G94 G17\nG0 X1 Y0\nG1 X7 F360\nG3 X17 Y0 I5 J0\nG4 P0.5\nG1 C90 F1800\n"
            "G93 G1 X21 F30\nG94 G2 X25 Y4 I0 J4 F600\n" + "".join(f"G1 X{25 + k} Y{4 + k % 2}\n" for k in range(20))
            + "G4 P0.2\nM2\n")
    program = parse_text(text, "chunks.ngc")
    machine = load_machine(TRT)
    monkeypatch.setattr(pipeline, "DEFAULT_CHUNK_ROWS", 7)
    handed = []
    row_chunks = pipeline.program_row_chunks

    def counted(program, rows=None):
        for chunk in row_chunks(program, rows):
            handed.append(chunk)
            yield chunk

    monkeypatch.setattr(pipeline, "program_row_chunks", counted)
    ref = ProgramReference(program, machine)
    blocks = _whole_blocks(program, machine)
    tip, axis, segment_block, sagitta = reference_path(blocks, machine)
    assert np.array_equal(ref.key_tip_mm, tip) and np.array_equal(ref.key_axis, axis)
    assert np.array_equal(ref.segment_block, segment_block) and ref.sagitta_mm == sagitta
    np.testing.assert_allclose(ref.programmed_s, programmed_block_time_s(blocks), rtol=1e-14, atol=0)
    assert len(handed) >= 5                             # 31 rows, 7 at a time
    for name in ref.blocks.COLUMNS:
        assert np.array_equal(getattr(ref.blocks, name), getattr(blocks, name), equal_nan=True), name


def test_compare_json_keeps_every_blocks_account(tmp_path):
    """The JSON written a slice of blocks at a time is the JSON of the lists (null for a rapid's time)."""
    out = tmp_path / "cmp.json"
    with pytest.raises(SystemExit) as exit_status:
        main(["compare", str(PROGRAMS / SQUARE), "-m", TRT, "-i", "linear", "--json", str(out), "--window-blocks", "2"])
    assert exit_status.value.code == 0
    doc = json.loads(out.read_text())
    account = doc["columns"]["linear"]["block_time"]
    traj = plan_motion(parse_file(PROGRAMS / SQUARE), load_machine(TRT), "linear")
    want = trajectory_block_time(_whole_blocks(parse_file(PROGRAMS / SQUARE), load_machine(TRT)), traj.block,
                                 traj.period_s)
    assert account == json.loads(json.dumps(want))


def test_dump_json_writes_what_json_dump_writes(monkeypatch):
    import io
    monkeypatch.setattr(stream_measures, "JSON_SLICE", 3)
    doc = {"b": {"x": np.array([1.5, np.nan, 3.0, 1e-300, 7.0]), "n": np.arange(4), "e": np.zeros(0)},
           "a": [1, {"y": np.array([2.0])}], "s": "text"}
    plain = {"b": {"x": [1.5, None, 3.0, 1e-300, 7.0], "n": [0, 1, 2, 3], "e": []}, "a": [1, {"y": [2.0]}], "s": "text"}
    for indent, sort_keys in ((1, False), (2, True)):
        f = io.StringIO()
        stream_measures.dump_json(doc, f, indent=indent, sort_keys=sort_keys)
        assert f.getvalue() == json.dumps(plain, indent=indent, sort_keys=sort_keys)


@pytest.mark.parametrize("text", [None, "G21 G90\nG43.4 H0\nG1 X1 F100\nG49\nG0 X2 A10\n(nothing else)\n" * 7,
                                  "(no blocks)\n"], ids=["square-ac", "tcp-switches", "empty"])
def test_blocks_json_written_a_chunk_at_a_time_is_the_whole_document(tmp_path, monkeypatch, text):
    """``blocks --format json`` in chunks of 3 rows writes what ``json.dump`` of the whole program's rows wrote."""
    from cncmotion.commands import blocks as blocks_command
    from cncmotion.commands.blocks import _json_cell, block_columns
    from cncmotion.gcode import chunks as gcode_chunks
    path = PROGRAMS / SQUARE if text is None else tmp_path / "p.ngc"
    if text is not None:
        path.write_text(text)
    monkeypatch.setattr(gcode_chunks, "DEFAULT_CHUNK_BYTES", 40, raising=False)
    monkeypatch.setattr(blocks_command, "JSON_GROUP_ROWS", 2)
    out = tmp_path / "blocks.json"
    with pytest.raises(SystemExit) as exit_status:
        main(["blocks", str(path), "--format", "json", "-o", str(out)])
    assert exit_status.value.code == 0
    prog = parse_file(str(path))
    cols = block_columns(prog)
    names = [c[0] for c in cols]
    rows = zip(*[c[1] for c in cols]) if prog.n_blocks else iter(())
    doc = {"program": prog.filename, "axes": list(prog.axes_used), "columns": names,
           "blocks": [dict(zip(names, map(_json_cell, row))) for row in rows]}
    assert out.read_text() == json.dumps(doc, indent=1, allow_nan=False) + "\n"


REPORT_CASES = [("square", TRT, "linear", {}), ("square", TRT, "subdivision", {}), ("table31", THESIS, "biarc", PROJECTED),
                ("impeller", TRT, "biarc", {})]


@pytest.mark.parametrize("name,machine_name,interpolator,options", REPORT_CASES,
                         ids=[f"{c[0]}-{c[2]}" for c in REPORT_CASES])
def test_streamed_report_equals_the_whole_program_report(tmp_path, monkeypatch, name, machine_name, interpolator,
                                                          options):
    """``convert --report`` streamed in windows of 2 blocks: the per-block account, the path deviations, the
    joint statistics and the tool velocity are the whole program's (``plan_motion``'s trajectory measured
    whole, as the report did before)."""
    from cncmotion.commands.convert import tool_velocity_summary
    from cncmotion.compare import trajectory_path_deviation
    from cncmotion.emit.stats import joint_stats
    monkeypatch.setattr(stream_measures, "MEASURE_CHUNK", 1000)
    monkeypatch.setattr(stream_measures.SampleSpool.chunks, "__defaults__", (1000,))
    if name == "impeller":
        impeller_slice()                    # skips where the impeller is absent
    path = tmp_path / "p.ngc"
    path.write_text(_program_text(name))
    args = ["convert", str(path), "-m", machine_name, "-i", interpolator, "-f", "npy", "-o", str(tmp_path / "o.npy"),
            "--report", str(tmp_path / "r.json"), "--window-blocks", "2", "-q"]
    args += [w for k, v in options.items() for w in ("-O", f"{interpolator}.{k}={v}")]
    with pytest.raises(SystemExit) as exit_status:
        main(args)
    assert exit_status.value.code == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    machine = load_machine(machine_name)
    program = parse_file(path)
    traj = plan_motion(program, machine, interpolator, options)
    blocks = _whole_blocks(program, machine)
    assert rep["block_time"] == json.loads(json.dumps(trajectory_block_time(blocks, traj.block, traj.period_s)))
    assert rep["path_deviation"] == trajectory_path_deviation(blocks, machine, traj.joints, traj.block)
    scale = machine.output_scale
    assert rep["joints"] == json.loads(json.dumps(joint_stats(
        traj.joints_out(), traj.period_s, machine.vmax * scale, machine.amax * scale, machine.jmax * scale,
        joint_names=machine.joint_names)))
    assert rep["samples"] == traj.n_samples and rep["duration_s"] == traj.duration_s
    for key in ("replans", "fir_taps_max", "fir_fallback", "limits_spread"):      # per chain: over every window
        assert rep["time_law"][key] == traj.stats[key], key
    assert rep["time_law"]["windows"] > 1
    assert 0.0 <= rep["time_law"]["budget_whole_share"] <= 1.0      # over the windows' plans, which overlap
    want = tool_velocity_summary(traj)
    got = rep["tool_velocity"]
    assert (got is None) == (want is None)
    if want is not None:
        assert got == pytest.approx(want, rel=1e-12)
        assert {k: got[k] for k in got if not k.startswith("rms")} == {k: want[k] for k in want if not k.startswith("rms")}


def _program_text(name):
    if name == "square":
        return (PROGRAMS / SQUARE).read_text()
    if name == "table31":
        return (PROGRAMS / TABLE_31).read_text()
    return "\n".join(IMPELLER.read_text().splitlines()[:260]) + "\nM2\n"


def test_a_spooled_run_is_placed_as_the_whole_run_in_bounded_points(monkeypatch):
    """``plot_runs.spooled_run_view`` (bins of 70 samples, C-space every 28th) keeps samples placed exactly as
    ``plots.run_view`` places the whole run, every peak of every curve, the joints on the close-up grid, and the
    close-up's stretch whole."""
    from cncmotion import plot_runs
    from cncmotion.differences import backward_differences
    from cncmotion.plots import _on_grid, closeup_grid, closeup_place, program_view, run_view
    monkeypatch.setattr(plot_runs, "ENVELOPE_BINS", 200)
    monkeypatch.setattr(plot_runs, "CSPACE_POINTS", 500)
    program = parse_file(PROGRAMS / TABLE_31)
    machine = load_machine(THESIS)
    report, streams = compare_program(program, machine, ["linear", "biarc"], {"biarc": PROJECTED}, 90.0,
                                      window_blocks=2)
    try:
        ref = ProgramReference(program, machine)
        view = program_view(ref, machine)
        runs = {}
        for name, s in streams.items():
            whole = run_view(view, ref, machine, s.t_s, s.joints, s.period_s, ref.block_of_rows(s.block))
            r = plot_runs.spooled_run_view(view, ref, machine, s, closeup_grid(view))
            k = np.round(r.t / s.period_s).astype(int)
            assert r.t.size < s.n / 4
            for key in ("joints", "block", "progress", "line", "speed", "lag_s"):
                assert np.array_equal(getattr(r, key), getattr(whole, key)[k]), key
            for key in ("joints", "speed", "lag_s"):
                assert np.array_equal(getattr(r, key).max(axis=0), getattr(whole, key).max(axis=0)), key
                assert np.array_equal(getattr(r, key).min(axis=0), getattr(whole, key).min(axis=0)), key
            for i in range(machine.n_joints):
                for row, d in enumerate(backward_differences(whole.joints[:, i], s.period_s)):
                    assert r.derivs[i][row]["d"].max() == d.max() and r.derivs[i][row]["d"].min() == d.min()
            assert np.array_equal(r.grid[1], _on_grid(view, {name: whole}, closeup_grid(view))[name])
            runs[name] = (whole, r)
        centre, half, _, _ = closeup_place(view, {n: w for n, (w, _) in runs.items()})
        assert (centre, half) == closeup_place(view, {n: r for n, (_, r) in runs.items()})[:2]
        for name, (whole, r) in runs.items():
            dense = plot_runs.closeup_run(view, ref, machine, r, centre - half, centre + half).dense
            k = np.round(dense.t / streams[name].period_s).astype(int)
            assert np.array_equal(np.diff(k), np.ones(k.size - 1, dtype=int))
            inside = np.flatnonzero((whole.progress >= centre - half) & (whole.progress <= centre + half))
            assert k[0] <= inside[0] and k[-1] >= inside[-1]
            assert np.array_equal(dense.progress, whole.progress[k]) and np.array_equal(dense.joints, whole.joints[k])
    finally:
        close_streams(streams)


WINDOW_CASES = [c for c in CASES if c[2] != "subdivision" or c[0] == "square"]


@pytest.mark.parametrize("name,machine_name,interpolator,options,corner_deg", WINDOW_CASES,
                         ids=[f"{c[0]}-{c[2]}" for c in WINDOW_CASES])
def test_a_window_of_the_reference_gives_the_whole_references_measures(monkeypatch, name, machine_name,
                                                                       interpolator, options, corner_deg):
    """The reference read 3 rows at a time and held 2 blocks either side of each chunk of 1000 samples (less than
    the program: chunks are let go of as the samples go on): the measures and the per-block account are those
    of the whole arrays against the whole path."""
    from cncmotion import pipeline, reference_path
    monkeypatch.setattr(stream_measures, "MEASURE_CHUNK", 1000)
    monkeypatch.setattr(stream_measures.SampleSpool.chunks, "__defaults__", (1000,))
    monkeypatch.setattr(pipeline, "DEFAULT_CHUNK_ROWS", 3)
    monkeypatch.setattr(reference_path, "NEAR_BLOCKS", 2)
    held, let_go = [], reference_path.ReferenceWindow._let_go

    def counting_let_go(self):
        held.append(sum(p["n"] for _, p, _ in self.parts))
        let_go(self)
    monkeypatch.setattr(reference_path.ReferenceWindow, "_let_go", counting_let_go)
    program = load_program(name)
    machine = load_machine(machine_name)
    report, streams = compare_program(program, machine, [interpolator], {interpolator: options} if options else {},
                                      corner_deg, window_blocks=3)
    try:
        traj = plan_motion(program, machine, interpolator, options, corner_deg=corner_deg)
        ref = ProgramReference(program, machine)
        assert len(held) > 3 and max(held) < ref.blocks.n                    # windows, not the whole program
        col = report["columns"][interpolator]
        assert_same(col, whole_metrics(ref, traj))
        assert report["reference_sagitta_mm"] == ref.sagitta_mm
        account = trajectory_block_time(_whole_blocks(program, machine), traj.block, traj.period_s)
        got = col["block_time"]
        assert got["line"].tolist() == account["line"] and got["planned_s"].tolist() == account["planned_s"]
        assert got["planned_total_s"] == account["planned_total_s"]
        # an arc's programmed length, measured in a chunk of 3 rows, can differ from the whole program's in the
        # last bit (``block_feed_lengths``; the reference's default chunks hold 32768 rows)
        want = np.array(account["programmed_s"], dtype=float)
        assert np.asarray(got["programmed_s"]) == pytest.approx(want, rel=1e-14, nan_ok=True)
        for key in ("programmed_total_s", "lost_total_s"):
            assert got[key] == pytest.approx(account[key], rel=1e-14), key
    finally:
        close_streams(streams)


def test_the_spooled_account_is_the_whole_arrays(monkeypatch):
    """``BlockAccount`` given 7 blocks at a time and read 128 at a time: the columns, the totals (numpy's pairwise
    sum replayed: equal, not to rounding) and the slowest blocks (ties in block order) are the whole arrays'."""
    from cncmotion import block_time
    from cncmotion.block_time import BlockAccount, block_time_of_counts, slowest_blocks
    monkeypatch.setattr(block_time, "SLICE_BLOCKS", 128)
    rng = np.random.default_rng(7)
    n = 5000
    programmed = rng.uniform(0.001, 0.1, n) * 10.0 ** rng.integers(-3, 3, n)
    programmed[rng.random(n) < 0.2] = np.nan                               # rapids
    counts = rng.integers(0, 60, n)
    counts[100:140] = counts[100]                                          # equal losses
    programmed[100:140] = programmed[100] if np.isfinite(programmed[100]) else 0.05
    line = np.arange(n) * 2 + 11
    acc = BlockAccount()
    for a in range(0, n, 7):
        acc.add(line[a:a + 7], programmed[a:a + 7], counts[a:a + 7])
    got = acc.result(0.001)
    want = block_time_of_counts(programmed, counts, 0.001, line)
    for key in ("line", "programmed_s", "planned_s", "lost_s"):
        assert np.array_equal(np.asarray(got[key]), want[key], equal_nan=True), key
    for key in ("programmed_total_s", "planned_total_s", "lost_total_s"):
        assert got[key] == want[key], key
    plain = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in want.items()}
    assert slowest_blocks(got, 50) == slowest_blocks(plain, 50)
    monkeypatch.setattr(block_time, "SLICE_BLOCKS", 1 << 20)
    assert slowest_blocks(got, 50) == slowest_blocks(plain, 50)


def test_dump_json_writes_a_spooled_column_as_its_list(monkeypatch):
    import io
    from cncmotion.block_time import SpooledColumn
    monkeypatch.setattr(stream_measures, "JSON_SLICE", 2)
    col = SpooledColumn(np.float64)
    col.append([1.5, np.nan])
    col.append([3.0, 0.25, -1e-300])
    f = io.StringIO()
    stream_measures.dump_json({"c": col, "k": 1}, f, indent=1)
    assert f.getvalue() == json.dumps({"c": [1.5, None, 3.0, 0.25, -1e-300], "k": 1}, indent=1)
