"""Emitters: the dense joint stream written for a controller or for analysis, and read back.

    write_stream(path, fmt, t_s, values, meta)      # fmt: "halstreamer" | "csv" | "npy" | "npz"
    read_stream(path, fmt=None) -> Stream(t_s, values, meta, fmt)
    StreamMeta(machine, program, period_s, joint_names, units, version=__version__, extra={})
    stats.joint_stats(values, period_s, vmax, amax, jmax)   # finite-difference v, a, j per joint

Formats (details in each module; the registry, ``FORMATS``, is ``formats.py``: one entry per format with its
writer, reader, extension and identifying first bytes, so a new format is one module and one registry line):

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
from typing import Callable

import numpy as np

from ..errors import OutputError
from ._common import DEFAULT_CHUNK_LINES, check_inputs, sidecar_path, value_format
from .formats import FORMATS, Stream, StreamFormat, format_of_content, register_format, stream_format
from .meta import StreamFormatError, StreamMeta

__all__ = ["FORMATS", "Stream", "StreamFormat", "StreamFormatError", "StreamMeta", "read_stream", "register_format",
           "sidecar_of", "write_stream"]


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
    write = stream_format(fmt).write                 # an unknown format first: OutputError naming the known
    t_s, values = check_inputs(fmt, t_s, values, meta)
    number_format = value_format(precision)
    if isinstance(chunk_lines, bool) or not isinstance(chunk_lines, (int, np.integer)) or chunk_lines < 1:
        raise OutputError(f"chunk_lines must be a positive integer (got {chunk_lines!r})")
    write(path, t_s, values, meta, number_format, chunk_lines, progress)


def detect_format(path) -> str:
    """Format of a stream file from its first bytes (not its name)."""
    from .streamsources import first_bytes

    return format_of_content(path, first_bytes(path))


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
    return stream_format(found).read(path)
