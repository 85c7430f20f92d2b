"""``cncmotion blocks PROGRAM``: the blocks of a part program as read, one row per block (CSV or JSON)."""

from __future__ import annotations

import json
import math

import click

from ..fileio import atomic_output, check_outputs
from ..gcode import TCP_CODES, parse_file

_MOTION = {-1: "", 0: "G0", 1: "G1", 2: "G2", 3: "G3"}
_PATH_MODE = {640: "G64", 610: "G61", 611: "G61.1"}


def block_columns(program):
    """(name, per-block values as Python lists) in output order; NaN stays float NaN."""
    axis_index = {ax: k for k, ax in enumerate(("x", "y", "z", "a", "b", "c"))}
    cols = [("line", program.line.tolist()),
            ("motion", [_MOTION[m] for m in program.motion.tolist()])]
    for ax in program.axes_used:
        cols.append((ax, program.end[:, axis_index[ax]].tolist()))
    cols += [
        ("feed", program.feed.tolist()),
        ("feed_mode", ["G93" if m == 93 else "G94" for m in program.feed_mode.tolist()]),
        ("tcp", program.tcp_state().astype(int).tolist()),
        ("tcp_code", [TCP_CODES[c] for c in program.tcp_code.tolist()]),
        ("plane", [f"G{p}" for p in program.plane.tolist()]),
        ("arc_cx", program.arc_center[:, 0].tolist()),
        ("arc_cy", program.arc_center[:, 1].tolist()),
        ("arc_cz", program.arc_center[:, 2].tolist()),
        ("arc_turns", program.arc_turns.tolist()),
        ("dwell_s", program.dwell_s.tolist()),
        ("spindle_rpm", program.spindle_rpm.tolist()),
        ("spindle_dir", program.spindle_dir.tolist()),
        ("tool", program.tool.tolist()),
        ("tool_change", program.tool_change.astype(int).tolist()),
        ("stop", program.stop.astype(int).tolist()),
        ("path_mode", [_PATH_MODE[int(m)] for m in program.path_mode.tolist()]),
        ("path_tolerance_mm", program.path_tolerance_mm.tolist()),
        ("path_naive_tolerance_mm", program.path_naive_tolerance_mm.tolist()),
        ("block_delete", program.block_delete.astype(int).tolist()),
        ("m_codes", _m_codes(program)),
    ]
    return cols


def _m_codes(program):
    out = [""] * program.n_blocks
    for b, code in zip(program.m_block.tolist(), program.m_code.tolist()):
        out[b] = f"{out[b]} M{code}".strip()
    return out


def _csv_cell(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _json_cell(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


@click.command("blocks")
@click.argument("program", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["csv", "json"]), default="csv", show_default=True,
              help="Output format.")
@click.option("-o", "--output", default="-", show_default=True, help="Output file ('-' = standard output).")
@click.option("--block-delete", is_flag=True, help="Block-delete switch on: drop blocks that start with '/'.")
@click.option("--tool-table", type=click.Path(dir_okay=False), default=None,
              help="LinuxCNC tool.tbl (lengths in mm) for G43 H.")
@click.option("--subroutine-path", multiple=True, type=click.Path(file_okay=False),
              help="Directory searched for NAME.ngc by 'o<NAME> call' (repeatable).")
def blocks(program, fmt, output, block_delete, tool_table, subroutine_path):
    """Parse PROGRAM and list its blocks, one row per block.

    Columns: line, motion (G0 G1 G2 G3 or empty), the end point of each axis in use (x y z in mm,
    a b c in degrees, G20/G91 resolved), feed (mm/min; 1/min under G93; empty before any F), feed_mode
    (G94/G93), tcp (1 = tool-tip coordinates in effect: G43.4 G43.5 M428 on, G49 M429 off), tcp_code
    (the switch in the block), plane, arc_cx/cy/cz (absolute arc centre), arc_turns, dwell_s,
    spindle_rpm, spindle_dir (1 M3, -1 M4, 0 off), tool, tool_change, stop, path_mode (G64, G61,
    G61.1), path_tolerance_mm (G64 P) and path_naive_tolerance_mm (G64 Q, P where no Q), block_delete,
    m_codes.  End points are program coordinates plus the G5x/G92 work offsets.

    JSON: {"program": FILE, "axes": [...], "columns": [...], "blocks": [{column: value, ...}, ...]} with
    null for an empty value.  On an error nothing is written (exit status 1 for a program error, 4 when -o
    cannot be written).
    """
    check_outputs({"-o": output}, inputs=[program])
    from ..gcode import ToolTable
    tools = ToolTable.read(tool_table) if tool_table else None
    prog = parse_file(program, block_delete=block_delete, tool_table=tools, subroutine_path=subroutine_path)
    cols = block_columns(prog)
    names = [c[0] for c in cols]
    rows = zip(*[c[1] for c in cols]) if prog.n_blocks else iter(())
    with atomic_output(output, "w") as f:
        if fmt == "csv":
            f.write(",".join(names) + "\n")
            for row in rows:
                f.write(",".join(_csv_cell(v) for v in row) + "\n")
        else:
            doc = {"program": prog.filename, "axes": list(prog.axes_used), "columns": names,
                   "blocks": [dict(zip(names, map(_json_cell, row))) for row in rows]}
            json.dump(doc, f, indent=1, allow_nan=False)
            f.write("\n")


__all__ = ["blocks", "block_columns"]
