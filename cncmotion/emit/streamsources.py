"""Where ``readers.JointStream`` gets its rows: a text file read in chunks, or a ``.npy`` array (a file or an
npz member) read a block of rows at a time.

``open_source(path)`` looks at the first bytes (not the name) and returns a ``TextSource`` or an
``ArraySource``; each has ``head`` (a ``SourceHead``: kind, column count and names, metadata, declared
samples, a period the file states), ``rows()`` (a generator of ``(rows (k, n_columns) float64, first line
number or None, line numbers or None)``) and ``warnings``.  Text rows are parsed by numpy a chunk at a time
(``np.loadtxt`` on ``CHUNK_BYTES`` of whole lines: no Python object per sample); only when numpy refuses a
chunk, or it holds comments, blank lines or halsampler's ``overrun``, is it gone through line by line, which
also names the first bad field as ``FILE:LINE:COL: error: WHAT; expected WHAT`` (``StreamTextError``).
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from dataclasses import dataclass

import numpy as np

from ..errors import SourceError
from ._common import read_sidecar
from .halstreamer import META_PREFIX
from .meta import StreamFormatError, StreamMeta

CHUNK_BYTES = 1 << 23           # text read at a time (about 90 k lines of 5 joints at %.17g)
CHUNK_ROWS = 65536              # array rows read at a time
MAX_LINE_BYTES = 1 << 20        # a longer line is refused (hostile input must not exhaust memory)
MAX_HEADER_LINES = 10000        # comment lines before the first data row

_FIELD = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")
_LCNC_PERIOD = re.compile(r"servo period ([0-9.]+) ms")


class StreamTextError(SourceError, StreamFormatError):
    """A stream's text is not what it should be: ``FILE:LINE:COL: error: WHAT; expected WHAT``."""


@dataclass
class SourceHead:
    """What the first look at a file gives, before the period and the columns are settled (``readers``)."""

    kind: str
    cncmotion: bool
    n_columns: int
    names: tuple[str, ...] | None = None
    meta: StreamMeta | None = None
    declared: int | None = None
    period_s: float | None = None


def first_bytes(path, n: int = 16) -> bytes:
    """The first ``n`` bytes of a stream file (StreamFormatError when it cannot be read)."""
    try:
        with open(path, "rb") as f:
            return f.read(n)
    except OSError as exc:
        raise StreamFormatError(f"{path}: cannot read the stream: {exc.strerror or exc}") from None


def array_kind(head: bytes) -> str | None:
    """``npy`` or ``npz`` when a file's first bytes are numpy's or a zip's magic, else None (text)."""
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if head.startswith(b"PK\x03\x04"):
        return "npz"
    return None


def open_source(path: str, chunk_bytes: int = CHUNK_BYTES, chunk_rows: int = CHUNK_ROWS):
    """A ``TextSource`` or an ``ArraySource`` for ``path``, by its first bytes."""
    kind = array_kind(first_bytes(path))
    return ArraySource(path, kind, chunk_rows) if kind else TextSource(path, chunk_bytes)


class TextSource:
    """A text stream: ``#`` comments, an optional header row, rows of numbers separated by blanks or commas."""

    binary = False

    def __init__(self, path: str, chunk_bytes: int = CHUNK_BYTES):
        self.path = path
        self.warnings: list[str] = []
        self._chunk_bytes = int(chunk_bytes)
        self.head = self._read_head()
        self._n_cols = self.head.n_columns

    def _read_head(self) -> SourceHead:
        comments: list[str] = []
        line_no = 0
        with open(self.path, "rb") as f:
            while True:
                raw = f.readline(MAX_LINE_BYTES + 1)
                if not raw:
                    raise StreamFormatError(f"{self.path}: no data rows (only {line_no} comment or blank lines)")
                line_no += 1
                self._check_line_length(raw, line_no)
                if raw.startswith(b"#"):
                    if len(comments) >= MAX_HEADER_LINES:
                        raise StreamTextError(self.path, line_no, 1, f"more than {MAX_HEADER_LINES} comment lines "
                                              "before the first data row", "data rows of numbers")
                    comments.append(raw.decode("utf-8", "replace").rstrip("\r\n"))
                    continue
                if not raw.strip():
                    continue
                first_row, first_row_line = raw, line_no
                offset_after = f.tell()
                break
        text = first_row.decode("utf-8", "replace").strip()
        self._delimiter = b"," if b"," in first_row else None
        fields = [s.strip() for s in (text.split(",") if self._delimiter else text.split())]
        numeric = [bool(_FIELD.match(s.encode())) for s in fields]
        if any(numeric) and not all(numeric):          # a data row with a bad field (a header holds no number)
            raise self._diagnose(first_row, first_row_line, None, len(fields))
        if not any(numeric):
            if not all(fields) or len(set(fields)) != len(fields):
                raise StreamTextError(self.path, first_row_line, 1,
                                      f"first row {text[:60]!r} is neither numbers nor a header of distinct names",
                                      "a header row of column names or a row of numbers")
            names = tuple(fields)
            self._data_offset, self._data_line = offset_after, first_row_line + 1
        else:
            names = None
            self._data_offset, self._data_line = offset_after - len(first_row), first_row_line
        head = SourceHead(kind="csv" if self._delimiter else "text", cncmotion=False, n_columns=len(fields),
                          names=names)
        meta_lines = [c for c in comments if c.startswith(META_PREFIX)]
        if meta_lines:
            head.meta = StreamMeta.from_json(meta_lines[-1][len(META_PREFIX):], self.path)
            head.kind, head.cncmotion = "halstreamer", True
            for c in comments:
                if c.startswith("# samples: "):
                    try:
                        head.declared = int(c[len("# samples: "):])
                    except ValueError:
                        raise StreamFormatError(f"{self.path}: header line {c!r}: expected an integer") from None
        elif comments and comments[0].startswith("# LinuxCNC"):
            head.kind = "lcnc"
            m = _LCNC_PERIOD.search(comments[0])
            if m:
                head.period_s = float(m.group(1)) / 1000.0
        elif names and names[0] == "t" and self._delimiter:
            sidecar = read_sidecar(self.path, "csv")
            if sidecar is not None:
                head.meta, head.cncmotion = sidecar, True
        if names is None and comments:
            # a '#' line just before the data with one word per column names them (lcnc_run.sh writes one)
            words = comments[-1].lstrip("#").split("(")[0].split()
            if len(words) == head.n_columns and len(set(words)) == len(words):
                head.names = tuple(words)
        if head.meta is not None:
            width = head.n_columns - (1 if head.kind == "csv" else 0)
            if width != head.meta.n_joints:
                raise StreamTextError(self.path, self._data_line, 1,
                                      f"{head.n_columns} values a row but the metadata names {head.meta.n_joints} "
                                      f"joints ({' '.join(head.meta.joint_names)})",
                                      f"{head.meta.n_joints} joint values a row")
            if head.kind == "csv" and names[1:] != head.meta.joint_names:
                raise StreamFormatError(f"{self.path}: header joints {','.join(names[1:])} differ from the "
                                        f"sidecar's {','.join(head.meta.joint_names)}")
        return head

    def _check_line_length(self, raw: bytes, line_no: int) -> None:
        if len(raw) > MAX_LINE_BYTES:
            raise StreamTextError(self.path, line_no, MAX_LINE_BYTES + 1, f"line longer than {MAX_LINE_BYTES} bytes",
                                  "lines of a few numbers")

    def rows(self):
        """Yield (rows (k, n_columns), first line number, line numbers or None) per chunk of text."""
        carry = b""
        line_no = self._data_line
        with open(self.path, "rb") as f:
            f.seek(self._data_offset)
            while True:
                block = f.read(self._chunk_bytes)
                buf = carry + block
                if not buf:
                    return
                if block:
                    cut = buf.rfind(b"\n") + 1
                    if cut == 0:
                        if len(buf) > MAX_LINE_BYTES:
                            self._check_line_length(buf, line_no)
                        carry = buf
                        continue
                    buf, carry = buf[:cut], buf[cut:]
                else:
                    carry = b""
                    if not buf.endswith(b"\n"):
                        self.warnings.append(f"{self.path}: the last line has no newline (halstreamer would drop it)")
                n_lines = buf.count(b"\n") + (0 if buf.endswith(b"\n") else 1)
                rows, lines = self._parse_block(buf, line_no)
                yield rows, line_no, lines
                line_no += n_lines

    def _parse_block(self, buf: bytes, first_line: int) -> tuple[np.ndarray, np.ndarray | None]:
        """Rows of one chunk of whole lines.  Fast path: numpy parses the chunk as it is, each row one line.
        A comment, halsampler's ``overrun``, a blank line (numpy skips it: fewer rows than lines) or any
        failure sends the chunk through the slow path, which drops comments and blank lines line by line,
        keeps each row's line number and names the first bad field."""
        if b"#" not in buf and b"overrun" not in buf:
            try:
                rows = np.loadtxt(io.BytesIO(buf), dtype=np.float64, delimiter=self._delimiter, comments=None,
                                  ndmin=2)
            except ValueError:                  # a bad field, or a blank line in a CSV: the slow path tells
                rows = None
            if (rows is not None and rows.shape == (buf.count(b"\n") + (0 if buf.endswith(b"\n") else 1), self._n_cols)
                    and np.isfinite(rows).all()):
                return rows, None
        kept, numbers = [], []
        for i, raw in enumerate(buf.split(b"\n")):
            if raw.startswith(b"#") or not raw.strip():
                continue
            if raw.strip() == b"overrun":
                raise StreamTextError(self.path, first_line + i, 1, "halsampler's 'overrun' marker: samples "
                                      "were lost here", "a recording without overruns (record again)")
            kept.append(raw)
            numbers.append(first_line + i)
        lines = np.array(numbers, dtype=np.int64)
        if not kept:
            return np.zeros((0, self._n_cols)), lines
        return self._loadtxt(b"\n".join(kept) + b"\n", first_line, lines), lines

    def _loadtxt(self, data: bytes, first_line: int, lines: np.ndarray | None) -> np.ndarray:
        try:
            rows = np.loadtxt(io.BytesIO(data), dtype=np.float64, delimiter=self._delimiter, comments=None, ndmin=2)
        except ValueError:
            raise self._diagnose(data, first_line, lines) from None
        if rows.shape[1] != self._n_cols or not np.isfinite(rows).all():
            raise self._diagnose(data, first_line, lines)
        return rows

    def _diagnose(self, data: bytes, first_line: int, lines: np.ndarray | None,
                  n_columns: int | None = None) -> StreamTextError:
        """The first bad field of a chunk numpy refused, with its line and column (slow; error path only)."""
        n = self._n_cols if n_columns is None else n_columns
        sep = "commas" if self._delimiter else "spaces"
        for i, raw in enumerate(data.split(b"\n")):
            if not raw.strip():
                continue
            line_no = int(lines[i]) if lines is not None else first_line + i
            text = raw.rstrip(b"\r")
            spans = _field_spans(text, self._delimiter)
            for start, field_bytes in spans:
                if field_bytes.startswith(b"#"):
                    return StreamTextError(self.path, line_no, start + 1, "'#' inside a data row (halstreamer "
                                           "would skip the whole line)", "comment lines to start with '#'")
                if not _FIELD.match(field_bytes) or not math.isfinite(float(field_bytes)):
                    shown = field_bytes.decode("utf-8", "replace")[:40]
                    return StreamTextError(self.path, line_no, start + 1, f"{shown!r} is not a finite number",
                                           "a decimal number such as -12.5 or 3e-05")
            if len(spans) != n:
                col = spans[n][0] + 1 if len(spans) > n else len(text) + 1
                return StreamTextError(self.path, line_no, col, f"{len(spans)} values in this row",
                                       f"{n} numbers separated by {sep}, as in the first row")
        return StreamTextError(self.path, first_line, 1, "numpy could not read this chunk",
                               f"{n} numbers a row separated by {sep}")


class ArraySource:
    """A ``.npy`` file, or the ``data`` (or only) array of an ``.npz``, read ``chunk_rows`` rows at a time."""

    binary = True

    def __init__(self, path: str, kind: str, chunk_rows: int = CHUNK_ROWS):
        self.path = path
        self.warnings: list[str] = []
        self._binary = kind
        self._chunk_rows = int(chunk_rows)
        self.head = self._open_npy_head() if kind == "npy" else self._open_npz_head()

    def _open_npy_head(self) -> SourceHead:
        shape, _, _ = _npy_header_of_file(self.path)
        head = SourceHead(kind="npy", cncmotion=False, n_columns=shape[1])
        sidecar = read_sidecar(self.path, "npy")
        if sidecar is not None:
            head.meta, head.cncmotion = sidecar, True
        self._rows_total = shape[0]
        return self._check_array_meta(head)

    def _open_npz_head(self) -> SourceHead:
        try:
            with zipfile.ZipFile(self.path) as zf:
                members = [n[:-4] for n in zf.namelist() if n.endswith(".npy")]
                if "data" in members:
                    self._member = "data.npy"
                elif len(members) == 1:
                    self._member = members[0] + ".npy"
                else:
                    raise StreamFormatError(f"{self.path}: an npz stream holds 'data' (or one array); found "
                                            f"{', '.join(members) or 'none'}")
                with zf.open(self._member) as m:
                    shape, _, _ = _npy_header(m, self.path)
                meta = None
                if "meta" in members and self._member == "data.npy":
                    with zf.open("meta.npy") as m:
                        arr = np.lib.format.read_array(m, allow_pickle=False)
                    meta = StreamMeta.from_json(str(arr[()]), self.path)
        except (zipfile.BadZipFile, OSError, ValueError) as exc:
            raise StreamFormatError(f"{self.path}: not a readable npz file: {exc}") from None
        head = SourceHead(kind="npz", cncmotion=meta is not None, n_columns=shape[1], meta=meta)
        self._rows_total = shape[0]
        return self._check_array_meta(head)

    def _check_array_meta(self, head: SourceHead) -> SourceHead:
        if head.meta is not None:
            if head.n_columns != head.meta.n_joints + 1:
                raise StreamFormatError(f"{self.path}: {head.n_columns - 1} joint columns but the metadata names "
                                        f"{head.meta.n_joints} joints")
            head.names = ("t",) + head.meta.joint_names
        return head

    def rows(self):
        """Yield (rows, None, None) ``chunk_rows`` at a time from the .npy data (file or npz member)."""
        if self._binary == "npy":
            with open(self.path, "rb") as f:
                yield from self._npy_chunks(f)
        else:
            with zipfile.ZipFile(self.path) as zf, zf.open(self._member) as f:
                yield from self._npy_chunks(f)

    def _npy_chunks(self, f):
        shape, dtype, fortran = _npy_header(f, self.path)
        m, c = shape
        if fortran:                                  # column-major: no row chunks; read it whole
            data = np.frombuffer(f.read(), dtype=dtype, count=m * c).reshape((m, c), order="F")
            yield from self._checked_rows(np.asarray(data, dtype=np.float64), 0)
            return
        done = 0
        while done < m:
            k = min(self._chunk_rows, m - done)
            raw = f.read(k * c * dtype.itemsize)
            if len(raw) != k * c * dtype.itemsize:
                raise StreamFormatError(f"{self.path}: the array data ends after {done} of {m} rows: truncated")
            rows = np.frombuffer(raw, dtype=dtype).reshape(k, c).astype(np.float64)
            yield from self._checked_rows(rows, done)
            done += k

    def _checked_rows(self, rows: np.ndarray, first: int):
        bad = ~np.isfinite(rows)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise StreamFormatError(f"{self.path}: sample {first + int(k)}, column {int(j) + 1}: "
                                    f"{rows[k, j]!r} is not a finite number")
        yield rows, None, None


def _field_spans(text: bytes, delimiter: bytes | None) -> list[tuple[int, bytes]]:
    """(0-based start, field) of every field of one line."""
    if delimiter is None:
        return [(m.start(), m.group()) for m in re.finditer(rb"\S+", text)]
    out, start = [], 0
    for part in text.split(delimiter):
        stripped = part.strip()
        out.append((start + (part.find(stripped) if stripped else 0), stripped))
        start += len(part) + 1
    return out


def _npy_header_of_file(path: str):
    try:
        with open(path, "rb") as f:
            return _npy_header(f, path)
    except OSError as exc:
        raise StreamFormatError(f"{path}: cannot read: {exc.strerror or exc}") from None


def _npy_header(f, path: str):
    """(shape (m, c), dtype, fortran_order) of the .npy data at ``f``, which is left at the data."""
    try:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    except ValueError as exc:
        raise StreamFormatError(f"{path}: not a readable .npy array: {exc}") from None
    if dtype.kind not in "fiu" or dtype.fields is not None or len(shape) != 2 or shape[1] < 1:
        raise StreamFormatError(f"{path}: a stream array is 2-D numbers (samples, columns); got {dtype} {shape}")
    return shape, dtype, fortran
