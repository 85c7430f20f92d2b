"""Shared parts of the emitters: input checks, fast row formatting, hashing writer, JSON sidecars.

Number text.  Joint values are written with ``%.17g`` by default: every binary64 value comes back
bit for bit from the text (17 significant digits always suffice), so the controller reads exactly the
double cncmotion computed and the statistics of the written file are those of the trajectory.  A
shorter ``%.{p}g`` (9 <= p <= 17) is available; its rounding is then what the controller sees (at 1 ms,
a 10-digit rounding of a 1000 mm axis adds up to 5e-7 mm per sample, i.e. jerk noise of order
4e3 mm/s^3 in third differences).  Negative zero is written as ``0``.  The time column of CSV files is
written with ``%r`` (Python's shortest exact repr, e.g. ``0.003``).

Speed.  Rows are formatted a chunk at a time by a compiled kernel (``numtext.format_rows``) that writes the
same bytes as ``%.17g`` (or ``%.{p}g``) and ``repr`` and hands the rare values it cannot decide (a digit
string within 1e-7 of a tie, decimal exponents beyond +-24, ``repr`` of 17-digit or tiny values) back to
Python's own formatting.  ``benchmarks/bench_emit.py`` prints the lines/s; the one C-level ``%`` of a
repeated row format on the flattened chunk that it replaced wrote 0.26-0.31 M lines/s of 5 joints.
"""

from __future__ import annotations

import hashlib
import os
from typing import BinaryIO, Callable

import numpy as np

from ..errors import OutputError
from ..fileio import atomic_output
from ..parallel import ordered_iter
from .meta import StreamFormatError, StreamMeta, canonical_json

DEFAULT_CHUNK_LINES = 65536
SIDECAR_SUFFIX = ".json"
SIDECAR_KIND = "cncmotion-stream-sidecar"


def value_format(precision: int | None) -> str:
    """printf format of one joint value: ``%.17g`` (exact) unless ``precision`` digits are asked."""
    if precision is None:
        return "%.17g"
    if isinstance(precision, bool) or not isinstance(precision, (int, np.integer)) or not 9 <= precision <= 17:
        raise OutputError(f"precision must be an integer from 9 to 17 significant digits (got {precision!r})")
    return f"%.{int(precision)}g"


def check_inputs(fmt: str, t_s, values, meta: StreamMeta) -> tuple[np.ndarray, np.ndarray]:
    """Validate everything before a byte is written; returns (t_s, values) as float64 arrays.

    ``fmt`` is the registered format being written (``write_stream`` looks it up in ``formats.FORMATS`` first).

    ``t_s`` may be None (then t = k * period_s); otherwise it must be uniform at ``meta.period_s``
    within 1e-6 of a period, because a halstreamer consumer knows no other time than the tick.
    """
    if not isinstance(meta, StreamMeta):
        raise OutputError(f"meta must be a StreamMeta (got {type(meta).__name__})")
    try:
        values = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise OutputError(f"joint values are not numbers: {exc}") from None
    if values.ndim != 2:
        raise OutputError(f"joint values must be a 2-D array (samples, joints); got shape {values.shape}")
    m, nj = values.shape
    if nj != meta.n_joints:
        raise OutputError(f"joint values have {nj} columns but the metadata names {meta.n_joints} joints "
                          f"({' '.join(meta.joint_names)})")
    if m < 1:
        raise OutputError("a stream needs at least one sample")
    bad = ~np.isfinite(values)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise OutputError(f"joint value {values[k, j]!r} at sample {k} (t = {k * meta.period_s:.9g} s), "
                          f"joint {meta.joint_names[j]}: every value must be finite; nothing was written")
    if t_s is None:
        t_s = np.arange(m, dtype=np.float64) * meta.period_s
    else:
        try:
            t_s = np.asarray(t_s, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise OutputError(f"sample times are not numbers: {exc}") from None
        if t_s.shape != (m,):
            raise OutputError(f"sample times have shape {t_s.shape}; expected ({m},) for {m} samples")
        if not np.isfinite(t_s).all():
            k = int(np.argmin(np.isfinite(t_s)))
            raise OutputError(f"sample time {t_s[k]!r} at sample {k} is not finite; nothing was written")
        if m > 1:
            step_error = np.abs(np.diff(t_s) - meta.period_s)
            k = int(np.argmax(step_error))
            if step_error[k] > 1e-6 * meta.period_s:
                raise OutputError(f"sample times must be uniform at the period {meta.period_s!r} s: samples {k} and "
                                  f"{k + 1} are {t_s[k + 1] - t_s[k]!r} s apart; nothing was written")
    return t_s, values


def row_chunks(columns: np.ndarray, kinds, number_format: str, sep: bytes, chunk_lines: int):
    """Yield the text of ``columns`` (2-D float64) ``chunk_lines`` rows at a time, ASCII bytes: the cells joined by
    ``sep``, a newline after each row; a column of kind ``numtext.G`` as ``number_format`` (``%.{p}g``) gives it,
    one of kind ``numtext.REPR`` as ``repr`` (``numtext.format_rows``: the same bytes, compiled).  The chunks
    after the one yielded are made on ``parallel.workers()`` threads, yielded in order."""
    from .numtext import format_rows

    if chunk_lines < 1:
        raise OutputError(f"chunk_lines must be >= 1 (got {chunk_lines})")
    precision = int(number_format[2:-1])
    m = columns.shape[0]

    def text(start):
        chunk = columns[start:start + chunk_lines] + 0.0     # + 0.0 turns -0.0 into 0.0
        return format_rows(chunk, kinds, precision, sep)
    # the next chunks are read and formatted on the workers while the caller writes this one
    yield from ordered_iter(text, range(0, m, chunk_lines))


class HashingWriter:
    """Binary file wrapper that counts and SHA-256-hashes what goes through it."""

    def __init__(self, f: BinaryIO):
        self._f = f
        self.sha256 = hashlib.sha256()
        self.n_bytes = 0

    def write(self, data) -> int:
        data = memoryview(data).cast("B")
        self.sha256.update(data)
        self.n_bytes += data.nbytes
        return self._f.write(data)

    def flush(self) -> None:
        self._f.flush()


def write_with_sidecar(path, fmt: str, meta: StreamMeta, n_samples: int,
                       write_body: Callable[[HashingWriter], None]) -> None:
    """Write a main file and, beside it, ``PATH.json`` naming its size, SHA-256 and metadata.

    The main file's temporary copy is complete before the sidecar is renamed into place, and the main
    file is renamed right after, so an interrupted write leaves either nothing new or at worst a new
    sidecar beside an old file, which ``read_stream`` detects by the hash.  ``-`` writes the main
    file to stdout without a sidecar.
    """
    with atomic_output(path, "wb") as f:
        writer = HashingWriter(f)
        write_body(writer)
        if str(path) == "-":
            return
        sidecar = {"kind": SIDECAR_KIND, "format": fmt, "file": os.path.basename(os.fspath(path)),
                   "bytes": writer.n_bytes, "sha256": writer.sha256.hexdigest(), "samples": int(n_samples),
                   "meta": meta.to_dict()}
        with atomic_output(sidecar_path(path), "w") as fs:
            fs.write(canonical_json(sidecar) + "\n")


def sidecar_path(path) -> str:
    return os.fspath(path) + SIDECAR_SUFFIX


def read_sidecar(path, fmt: str) -> StreamMeta | None:
    """Metadata from ``PATH.json`` after checking it describes this very file; None if absent."""
    side = sidecar_path(path)
    if not os.path.exists(side):
        return None
    import json

    try:
        with open(side, encoding="utf-8") as f:
            d = json.load(f)
    except (OSError, ValueError) as exc:
        raise StreamFormatError(f"{side}: cannot read the stream sidecar: {exc}") from None
    if not isinstance(d, dict) or d.get("kind") != SIDECAR_KIND or d.get("format") != fmt:
        raise StreamFormatError(f"{side}: not a cncmotion {fmt} sidecar")
    size = os.path.getsize(path)
    if d.get("bytes") != size or d.get("sha256") != file_sha256(path):
        raise StreamFormatError(f"{side}: does not describe {path} (size or SHA-256 differ): "
                                "the file was changed or the write was interrupted")
    return StreamMeta.from_dict(d.get("meta", {}), side)


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
