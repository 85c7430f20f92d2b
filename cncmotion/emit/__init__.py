"""Emitters: the dense joint stream written for a controller or for analysis, and read back.

    write_stream(path, fmt, t_s, values, meta)      # fmt: "halstreamer" | "csv" | "npy" | "npz"
    read_stream(path, fmt=None) -> Stream(t_s, values, meta, fmt)
    StreamMeta(machine, program, period_s, joint_names, units, version=__version__, extra={})
    stats.joint_stats(values, period_s, vmax, amax, jmax)   # finite-difference v, a, j per joint

Formats (details in each module):

- ``halstreamer`` (``halstreamer.py``): LinuxCNC's streamer input: ``#`` header with machine,
  program, period, samples, joint order, units, version and a JSON metadata line; then one line per
  period with the joint values separated by single spaces (no time column); a newline after the last
  line; at most 21 joints; exact ``%.17g`` number text by default.
- ``csv`` (``csvfile.py``): header row ``t,<joint names>``, one row per period; metadata in the
  sidecar ``PATH.json``.
- ``npy`` / ``npz`` (``numpyfile.py``): float64 array (samples, 1 + joints), column 0 = t; ``npy``
  with the sidecar ``PATH.json``, ``npz`` with the metadata inside.

Every write is atomic (``cncmotion.fileio.atomic_output``: temporary file, renamed when complete; a stream
and its sidecar at one commit point): all input checks (shapes, NaN/inf, uniform time, halstreamer limits)
run before anything is opened, and an error or a signal while writing leaves no partial file and any
existing target untouched.
Output is deterministic: equal inputs give byte-identical files (no timestamps anywhere).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import OutputError
from ..fileio import atomic_output
from . import csvfile, halstreamer, numpyfile
from ._common import (DEFAULT_CHUNK_LINES, FORMATS, check_inputs, read_sidecar, sidecar_path, value_format,
                      write_with_sidecar)
from .meta import StreamFormatError, StreamMeta

__all__ = ["FORMATS", "Stream", "StreamFormatError", "StreamMeta", "read_stream", "sidecar_of", "write_stream"]


def sidecar_of(path, fmt: str) -> str | None:
    """The metadata sidecar ``write_stream(path, fmt)`` writes beside the stream (csv, npy), else None."""
    if fmt in ("csv", "npy") and os.fspath(path) != "-":
        return sidecar_path(path)
    return None


def write_stream(path, fmt: str, t_s, values, meta: StreamMeta, *, precision: int | None = None,
                 chunk_lines: int = DEFAULT_CHUNK_LINES, progress: Callable[[int], None] | None = None) -> None:
    """Write the joint stream ``values`` (samples, joints; output units as ``meta.units``) to ``path``.

    ``fmt`` is one of ``FORMATS``; ``path`` ``-`` writes to stdout (no sidecar for csv/npy there).
    ``t_s`` (samples,) must be k * meta.period_s (uniform within 1e-6 of a period) or None.
    ``precision``: significant digits of text formats, 9..17; None (default) writes ``%.17g``, which
    reads back as exactly the same doubles.  Ignored by the binary formats (always exact).
    ``chunk_lines`` rows are formatted and written at a time; ``progress(samples_written)`` is called
    after each chunk.  Raises OutputError before writing anything when an input is invalid.
    """
    t_s, values = check_inputs(fmt, t_s, values, meta)
    number_format = value_format(precision)
    if isinstance(chunk_lines, bool) or not isinstance(chunk_lines, (int, np.integer)) or chunk_lines < 1:
        raise OutputError(f"chunk_lines must be a positive integer (got {chunk_lines!r})")
    n = values.shape[0]
    if fmt == "halstreamer":
        halstreamer.check_shape(meta.n_joints, number_format)
        halstreamer.header_lines(meta, n, number_format)       # raises on a too-long line, before opening
        with atomic_output(path, "wb") as f:
            halstreamer.write(f, values, meta, number_format, chunk_lines, progress)
    elif fmt == "csv":
        write_with_sidecar(path, fmt, meta, n, lambda f: csvfile.write(f, t_s, values, meta, number_format,
                                                                       chunk_lines, progress))
    elif fmt == "npy":
        write_with_sidecar(path, fmt, meta, n, lambda f: numpyfile.write_npy(f, t_s, values, chunk_lines, progress))
    else:
        with atomic_output(path, "wb") as f:
            numpyfile.write_npz(f, t_s, values, meta, chunk_lines, progress)


@dataclass(frozen=True)
class Stream:
    """A stream read back: ``t_s`` (m,), ``values`` (m, nj), ``meta`` (None for a csv/npy file whose
    sidecar is absent), ``fmt`` the format found, ``joint_names`` (from the file where it has them)."""

    t_s: np.ndarray
    values: np.ndarray
    meta: StreamMeta | None
    fmt: str
    joint_names: tuple[str, ...] | None = None


def detect_format(path) -> str:
    """Format of a stream file from its first bytes (not its name)."""
    from .streamsources import array_kind, first_bytes

    head = first_bytes(path)
    if array_kind(head):
        return array_kind(head)
    if head.startswith(b"#"):
        return "halstreamer"
    if head.startswith(b"t,"):
        return "csv"
    raise StreamFormatError(f"{path}: not a stream file cncmotion writes (starts with {head[:8]!r})")


def read_stream(path, fmt: str | None = None) -> Stream:
    """Read a stream written by ``write_stream`` (any format; detected from the content if not given).

    Values come back exactly as written (text formats parse the written digits).  For halstreamer
    files t_s is k * period_s from the header.  csv/npy metadata comes from the sidecar after its
    size and SHA-256 are checked against the file.
    """
    path = os.fspath(path)
    found = detect_format(path)
    if fmt is not None and fmt != found:
        raise StreamFormatError(f"{path}: asked to read {fmt} but the file is {found}")
    if found == "halstreamer":
        t_s, values, meta = halstreamer.read(path)
        return Stream(t_s, values, meta, found, meta.joint_names)
    if found == "csv":
        t_s, values, names = csvfile.read(path)
        meta = read_sidecar(path, found)
        _check_meta_columns(path, meta, values.shape[1])
        if meta is not None and tuple(names) != meta.joint_names:
            raise StreamFormatError(f"{path}: header joints {','.join(names)} differ from the sidecar's "
                                    f"{','.join(meta.joint_names)}")
        return Stream(t_s, values, meta, found, tuple(names))
    if found == "npy":
        data = numpyfile.read_npy(path)
        meta = read_sidecar(path, found)
        _check_meta_columns(path, meta, data.shape[1] - 1)
        return Stream(data[:, 0].copy(), data[:, 1:].copy(), meta, found, meta.joint_names if meta else None)
    data, meta = numpyfile.read_npz(path)
    _check_meta_columns(path, meta, data.shape[1] - 1)
    return Stream(data[:, 0].copy(), data[:, 1:].copy(), meta, found, meta.joint_names)


def _check_meta_columns(path, meta: StreamMeta | None, n_columns: int) -> None:
    if meta is not None and meta.n_joints != n_columns:
        raise StreamFormatError(f"{path}: {n_columns} joint columns but the metadata names {meta.n_joints} joints")
