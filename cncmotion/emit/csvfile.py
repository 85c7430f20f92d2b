"""CSV: a header row ``t,<joint names>`` then one row per period (t in seconds, joints in meta units).

Plain enough for a spreadsheet or ``pandas.read_csv`` (no comment lines).  The metadata (machine,
program, period, units, ...) goes to the sidecar ``PATH.json`` with the file's size and SHA-256 (see
``_common.write_with_sidecar``).  Joint values use the same number text as the halstreamer format
(``%.17g`` by default, exact); t uses ``%r``, the shortest text that reads back as the same double.
"""

from __future__ import annotations

from typing import BinaryIO, Callable

import numpy as np

from .meta import StreamFormatError, StreamMeta


def header_row(meta: StreamMeta) -> str:
    return "t," + ",".join(meta.joint_names)


def write(f: BinaryIO, t_s: np.ndarray, values: np.ndarray, meta: StreamMeta, number_format: str,
          chunk_lines: int, progress: Callable[[int], None] | None = None) -> None:
    from ._common import row_chunks
    from .numtext import G, REPR

    n, nj = values.shape
    f.write((header_row(meta) + "\n").encode("ascii"))
    kinds = [REPR] + [G] * nj
    done = 0
    # One chunk of columns at a time, so the (t, joints) copy never holds the whole stream.
    for start in range(0, n, chunk_lines):
        block = np.column_stack((t_s[start:start + chunk_lines], values[start:start + chunk_lines]))
        for text in row_chunks(block, kinds, number_format, b",", chunk_lines):
            f.write(text)
        done = min(n, start + chunk_lines)
        if progress is not None:
            progress(done)


def read(path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(t_s, values, joint names from the header row)."""
    with open(path, encoding="ascii") as f:
        first = f.readline().rstrip("\n")
    names = first.split(",")
    if len(names) < 2 or names[0] != "t":
        raise StreamFormatError(f"{path}: first row {first[:80]!r} is not 't,<joint names>'")
    data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2)
    if data.shape[0] == 0:
        data = data.reshape(0, len(names))
    if data.shape[1] != len(names):
        raise StreamFormatError(f"{path}: {data.shape[1]} columns under a header of {len(names)}")
    return data[:, 0].copy(), data[:, 1:].copy(), names[1:]
