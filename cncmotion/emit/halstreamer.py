"""LinuxCNC ``halstreamer`` text: one line per servo period, the joint values separated by single spaces.

What the consumer accepts (LinuxCNC 2.9 ``src/hal/components/streamer_usr.c``): lines are read with
``fgets`` into a 4000-byte buffer, so a line including its newline must be at most 3999 bytes (longer
lines are split and the remainder is taken as a data line); a line whose first character is ``#`` is a
comment; every field is parsed with ``strtod`` and must be followed by white space, so the last field
needs its newline; a bad line is *skipped* with a message on stderr (the stream then silently loses a
tick), and fields beyond the streamer's pins are ignored.  ``loadrt streamer`` takes at most 21
pins per FIFO (a ``cfg`` of 22 fails with "more than 21 items", checked on 2.9).  This writer
therefore emits only lines that cannot be misread: ``#`` header lines and data lines of exactly one
field per joint, no blank lines, a newline after every line, and it refuses more than 21 joints or
any line over 3998 characters.

The file layout::

    # cncmotion 0.1.0 joint stream for LinuxCNC halstreamer: one line per servo period
    # machine: xyzac-trt
    # program: part.ngc
    # period_s: 0.001
    # samples: 3000
    # duration_s: 2.999
    # joints: x y z a c
    # units: mm mm mm deg deg
    # number format: %.17g (exact binary64 round trip)
    # load with: loadrt streamer depth=4096 cfg=fffff
    # extra.<key>: <value>                      (one line per extra item, sorted by key)
    # cncmotion-meta: {...canonical JSON of StreamMeta...}
    12.5 -3.0000000000000004 40 0 370.25
    ...

There is no time column (the streamer's pins are the joints; sample k plays at tick k).  When the FIFO
runs empty the pins keep their last value, so a stream should end on its final pose.
"""

from __future__ import annotations

import json
import re
from typing import BinaryIO, Callable

import numpy as np

from ..errors import OutputError
from .meta import StreamFormatError, StreamMeta

MAX_FIELDS = 21
MAX_LINE_CHARS = 3998         # characters before the newline: fgets(buf, 4000) keeps 3998 + '\n' + NUL
META_PREFIX = "# cncmotion-meta: "
FIRST_LINE_PREFIX = "# cncmotion "
# Longest text of one value: sign, precision digits, point, "e-308".
_MAX_VALUE_CHARS_EXTRA = 8


def _one_line(text: str) -> str:
    """``text`` with control characters escaped, so a header value can never start a new line."""
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in text):
        return text.encode("unicode_escape").decode("ascii")
    return text


def header_lines(meta: StreamMeta, n_samples: int, number_format: str) -> list[str]:
    """The ``#`` comment lines of the header, without newlines (checked against MAX_LINE_CHARS)."""
    from .. import __version__

    exact = " (exact binary64 round trip)" if number_format == "%.17g" else " (rounded: this is what the controller reads)"
    lines = [
        f"{FIRST_LINE_PREFIX}{_one_line(meta.version or __version__)} joint stream for LinuxCNC halstreamer: "
        "one line per servo period",
        f"# machine: {_one_line(meta.machine)}",
        f"# program: {_one_line(meta.program)}",
        f"# period_s: {meta.period_s!r}",
        f"# samples: {n_samples}",
        f"# duration_s: {(n_samples - 1) * meta.period_s:.12g}",
        f"# joints: {' '.join(meta.joint_names)}",
        f"# units: {' '.join(meta.units)}",
        f"# number format: {number_format}{exact}",
        f"# load with: loadrt streamer depth=4096 cfg={'f' * meta.n_joints}",
    ]
    for key in sorted(meta.extra):
        value = meta.extra[key]
        text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
        lines.append(f"# extra.{_one_line(key)}: {_one_line(text)}")
    lines.append(META_PREFIX + meta.to_json())
    for line in lines:
        if len(line) > MAX_LINE_CHARS:
            raise OutputError(f"halstreamer header line of {len(line)} characters exceeds the "
                              f"{MAX_LINE_CHARS} that halstreamer reads as one line: {line[:60]}...; "
                              "shorten the program name or the extra metadata")
    return lines


def check_shape(n_joints: int, number_format: str) -> None:
    """Refuse streams halstreamer cannot take: more than 21 fields, or lines that could be too long."""
    if n_joints > MAX_FIELDS:
        raise OutputError(f"halstreamer takes at most {MAX_FIELDS} values a line; this stream has {n_joints} joints")
    digits = int(number_format[2:-1])
    longest = n_joints * (digits + _MAX_VALUE_CHARS_EXTRA) + (n_joints - 1)
    if longest > MAX_LINE_CHARS:    # unreachable for <= 21 fields; kept so the bound is checked, not assumed
        raise OutputError(f"halstreamer lines could reach {longest} characters (limit {MAX_LINE_CHARS})")


def write(f: BinaryIO, values: np.ndarray, meta: StreamMeta, number_format: str, chunk_lines: int,
          progress: Callable[[int], None] | None = None) -> None:
    from ._common import row_chunks
    from .numtext import G

    n, nj = values.shape
    f.write(("\n".join(header_lines(meta, n, number_format)) + "\n").encode("utf-8"))
    done = 0
    for text in row_chunks(values, [G] * nj, number_format, b" ", chunk_lines):
        f.write(text)
        done = min(n, done + chunk_lines)
        if progress is not None:
            progress(done)


def read(path) -> tuple[np.ndarray, np.ndarray, StreamMeta]:
    """(t_s, values, meta) of a halstreamer file written by cncmotion; t_s = k * period_s."""
    meta = None
    declared = None
    with open(path, "rb") as f:
        for raw in f:
            if not raw.startswith(b"#"):
                break
            line = raw.decode("utf-8").rstrip("\n")
            if line.startswith(META_PREFIX):
                meta = StreamMeta.from_json(line[len(META_PREFIX):], str(path))
            elif line.startswith("# samples: "):
                declared = int(line[len("# samples: "):])
    if meta is None:
        raise StreamFormatError(f"{path}: no '{META_PREFIX.strip()}' header line: not a cncmotion halstreamer stream")
    values = np.loadtxt(path, comments="#", dtype=np.float64, ndmin=2)
    if values.shape[0] == 0:
        values = values.reshape(0, meta.n_joints)
    if values.shape[1] != meta.n_joints:
        raise StreamFormatError(f"{path}: {values.shape[1]} values a line for {meta.n_joints} joints")
    if declared is not None and declared != values.shape[0]:
        raise StreamFormatError(f"{path}: header declares {declared} samples but the file has "
                                f"{values.shape[0]}: truncated or edited")
    return np.arange(values.shape[0], dtype=np.float64) * meta.period_s, values, meta


_FIELD = re.compile(rb"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\Z")


def validate_file(path, n_fields: int) -> int:
    """Check a halstreamer file line by line as ``halstreamer`` will read it; returns the data line count.

    Stricter than halstreamer, which skips bad lines and ignores surplus fields: here every non-comment
    line must hold exactly ``n_fields`` finite decimal numbers, every line must end in a newline and be
    at most MAX_LINE_CHARS long.  Raises StreamFormatError naming the line.
    """
    count = 0
    with open(path, "rb") as f:
        for number, raw in enumerate(f, start=1):
            where = f"{path}:{number}"
            if not raw.endswith(b"\n"):
                raise StreamFormatError(f"{where}: last line has no newline (halstreamer would drop it)")
            if len(raw) - 1 > MAX_LINE_CHARS:
                raise StreamFormatError(f"{where}: line of {len(raw) - 1} characters; halstreamer reads at most "
                                        f"{MAX_LINE_CHARS}")
            if raw.startswith(b"#"):
                continue
            fields = raw.split()
            if len(fields) != n_fields:
                raise StreamFormatError(f"{where}: {len(fields)} fields; expected {n_fields}")
            for field in fields:
                if not _FIELD.match(field):
                    raise StreamFormatError(f"{where}: {field.decode('ascii', 'replace')!r} is not a finite "
                                            "decimal number")
            count += 1
    return count
