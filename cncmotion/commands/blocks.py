"""``cncmotion blocks PROGRAM``: the blocks of a part program as read, one row per block (CSV or JSON)."""

from __future__ import annotations

import json
import math

import click
import numpy as np

from ..fileio import atomic_output, check_outputs
from ..gcode import TCP_CODES, parse_file

_MOTION = {-1: "", 0: "G0", 1: "G1", 2: "G2", 3: "G3"}
_PATH_MODE = {640: "G64", 610: "G61", 611: "G61.1"}


# From this many blocks the CSV rows are written by the compiled kernel; below, numba's import and first call
# (about 2.4 s of CPU) cost more than the cell-by-cell writer's 27 us a row (both measured at load 12).
COMPILED_FROM_BLOCKS = 100_000
# The chunks that checking the program read are kept for the rows while their arrays hold at most this many bytes
# (``ProgramChunks``' keep_bytes: about 134 bytes a block, so some 500 k blocks), instead of reading it again:
# a longer program is read twice, its memory still bounded.
KEEP_PARSED_BYTES = 64 << 20


class TextColumn:
    """A column of texts as small codes (``codes`` (n,) int) into ``texts``."""

    def __init__(self, codes, texts):
        self.codes = np.asarray(codes, dtype=np.int64)
        self.texts = list(texts)

    def tolist(self) -> list[str]:
        return [self.texts[c] for c in self.codes.tolist()]


def _text_column(values, name_of) -> TextColumn:
    """The distinct ``values`` (n,) named by ``name_of(value)``."""
    distinct, codes = np.unique(np.asarray(values), return_inverse=True)
    return TextColumn(codes.reshape(-1), [name_of(v) for v in distinct.tolist()])


def block_arrays(program, axes_used=None, tcp_before: bool = False):
    """(name, values) in output order: values a numpy array (float: NaN is an empty cell; integer or bool) or a
    ``TextColumn``.  A chunk of a program's rows (``gcode.ProgramChunks``): ``axes_used`` the whole program's,
    ``tcp_before`` the TCP state its rows start in."""
    axis_index = {ax: k for k, ax in enumerate(("x", "y", "z", "a", "b", "c"))}
    cols = [("line", program.line), ("motion", _text_column(program.motion, _MOTION.__getitem__))]
    for ax in (program.axes_used if axes_used is None else axes_used):
        cols.append((ax, program.end[:, axis_index[ax]]))
    cols += [
        ("feed", program.feed),
        ("feed_mode", _text_column(program.feed_mode == 93, lambda g93: "G93" if g93 else "G94")),
        ("tcp", program.tcp_state(initial=tcp_before)),
        ("tcp_code", _text_column(program.tcp_code, TCP_CODES.__getitem__)),
        ("plane", _text_column(program.plane, lambda p: f"G{p}")),
        ("arc_cx", program.arc_center[:, 0]),
        ("arc_cy", program.arc_center[:, 1]),
        ("arc_cz", program.arc_center[:, 2]),
        ("arc_turns", program.arc_turns),
        ("dwell_s", program.dwell_s),
        ("spindle_rpm", program.spindle_rpm),
        ("spindle_dir", program.spindle_dir),
        ("tool", program.tool),
        ("tool_change", program.tool_change),
        ("stop", program.stop),
        ("path_mode", _text_column(program.path_mode, lambda m: _PATH_MODE[int(m)])),
        ("path_tolerance_mm", program.path_tolerance_mm),
        ("path_naive_tolerance_mm", program.path_naive_tolerance_mm),
        ("block_delete", program.block_delete),
        ("m_codes", _m_codes(program)),
    ]
    return cols


def block_columns(program):
    """(name, per-block values as Python lists) in output order; NaN stays float NaN; flags are 0 / 1."""
    return _as_lists(block_arrays(program))


def _as_lists(cols):
    return [(name, values.tolist() if isinstance(values, TextColumn) else
             (values.astype(int) if values.dtype == bool else values).tolist()) for name, values in cols]


def _m_codes(program) -> TextColumn:
    texts = {}
    for b, code in zip(program.m_block.tolist(), program.m_code.tolist()):
        texts[b] = f"{texts.get(b, '')} M{code}".strip()
    distinct = [""] + sorted(set(texts.values()))
    code_of = {t: k for k, t in enumerate(distinct)}
    codes = np.zeros(program.n_blocks, dtype=np.int64)
    for b, text in texts.items():
        codes[b] = code_of[text]
    return TextColumn(codes, distinct)


def _csv_cell(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _json_cell(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def csv_rows(cols, n_blocks: int, compiled: bool | None = None) -> bytes:
    """The CSV rows (no header) of ``block_arrays``' columns ``cols`` (``n_blocks`` rows): each cell as ``_csv_cell`` writes it (``repr`` of a float,
    empty for NaN, ``str`` of an integer, 0 / 1 for a flag, the text), by the compiled writer
    (``cncmotion.emit.numtext``) for a program of at least ``COMPILED_FROM_BLOCKS`` blocks (below that, numba's
    import would cost more than it saves; ``compiled`` decides for a chunk of a program), else cell by cell."""
    if not (compiled if compiled is not None else n_blocks >= COMPILED_FROM_BLOCKS):
        rows = zip(*[c[1] for c in _as_lists(cols)])
        return "".join(",".join(_csv_cell(v) for v in row) + "\n" for row in rows).encode("ascii")
    from ..emit.numtext import INT, REPR, TEXT, format_rows
    table = np.empty((n_blocks, len(cols)))
    kinds, texts = [], []
    for k, (_, values) in enumerate(cols):
        if isinstance(values, TextColumn):
            kinds.append(TEXT)
            table[:, k] = values.codes + len(texts)
            texts += values.texts
        elif values.dtype.kind == "f":
            kinds.append(REPR)
            table[:, k] = values
        else:
            kinds.append(INT)           # int32 / int16 / int8 / bool: exact as doubles
            table[:, k] = values
    return format_rows(table, kinds, 17, b",", tuple(t.encode("ascii") for t in texts))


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
    from ..gcode import ProgramChunks, ToolTable
    tools = ToolTable.read(tool_table) if tool_table else None
    # a chunk of lines at a time: every line checked first, then the rows written
    options = dict(block_delete=block_delete, tool_table=tools, subroutine_path=subroutine_path)
    src = ProgramChunks(program, keep_bytes=KEEP_PARSED_BYTES, **options)
    src.validate()
    if fmt == "json":
        _write_json(src, output, options)
        return
    compiled = src.n_blocks >= COMPILED_FROM_BLOCKS
    with atomic_output(output, "wb") as f:
        tcp = False
        for k, chunk in enumerate(src.chunks()):
            cols = block_arrays(chunk, src.axes_used, tcp)
            if k == 0:
                f.write((",".join(c[0] for c in cols) + "\n").encode("ascii"))
            f.write(csv_rows(cols, chunk.n_blocks, compiled))
            tcp = _tcp_after(cols)
        if src.n_blocks == 0:
            f.write((",".join(_empty_columns(program, options, src)) + "\n").encode("ascii"))


def _tcp_after(cols) -> bool:
    """The TCP state a chunk's rows leave (the next chunk's ``tcp_before``)."""
    return bool(cols[[c[0] for c in cols].index("tcp")][1][-1])


def _empty_columns(program, options, src) -> list[str]:
    """The column names of a program without blocks (its header parsed with the chunks' own options)."""
    return [c[0] for c in block_arrays(parse_file(program, **options), src.axes_used)]


JSON_GROUP_ROWS = 2000      # rows of a chunk made Python objects and encoded at a time


def _write_json(src, output, options) -> None:
    """The JSON document ``json.dump(doc, f, indent=1)`` writes, its blocks a chunk of rows at a time (no Python
    object per block of the program is held)."""
    with atomic_output(output, "w") as f:
        tcp, head = False, None
        for chunk in src.chunks():
            if not chunk.n_blocks:
                continue
            cols = block_arrays(chunk, src.axes_used, tcp)
            names = [c[0] for c in cols]
            if head is None:
                head = _json_head(src, names)
                f.write(head[:-len("[]\n}")] + "[\n")
            else:
                f.write(",\n")
            for a in range(0, chunk.n_blocks, JSON_GROUP_ROWS):
                group = [(name, TextColumn(v.codes[a:a + JSON_GROUP_ROWS], v.texts) if isinstance(v, TextColumn)
                          else v[a:a + JSON_GROUP_ROWS]) for name, v in cols]
                rows = [dict(zip(names, map(_json_cell, row))) for row in zip(*[c[1] for c in _as_lists(group)])]
                text = json.dumps(rows, indent=1, allow_nan=False)  # "[\n {...},\n {...}\n]", one level shallower
                f.write((",\n" if a else "") + "\n".join(" " + line for line in text[2:-2].split("\n")))
            tcp = _tcp_after(cols)
        if head is None:
            f.write(_json_head(src, _empty_columns(src.filename, options, src)))
        else:
            f.write("\n ]\n}")
        f.write("\n")


def _json_head(src, names) -> str:
    return json.dumps({"program": src.filename, "axes": list(src.axes_used), "columns": names, "blocks": []},
                      indent=1, allow_nan=False)


__all__ = ["blocks", "block_arrays", "block_columns", "csv_rows"]
