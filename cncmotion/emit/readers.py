"""Read a joint stream, whoever wrote it, a chunk at a time: ``open_joint_stream(path, ...)``.

What it reads (the kind is found from the content, never from the file name):

* ``halstreamer``: cncmotion's halstreamer text (``# cncmotion-meta:`` header: period, joint names, units,
  declared sample count, all checked).
* ``csv``: cncmotion's CSV (``t,<joints>`` header row; the ``PATH.json`` sidecar, when present, must describe
  the file) and any other comma-separated table, with or without a header row.
* ``npy`` / ``npz``: cncmotion's arrays (column 0 = t; metadata in the sidecar or inside the npz) and any
  other 2-D numeric array (an npz without ``data`` must hold exactly one array).
* ``lcnc``: what ``../shared/lcnc/lcnc_run.sh`` records of LinuxCNC (``OUT.txt``: ``tick j0 .. j4``, and
  ``OUT.txt.full.txt`` with world positions and state columns after the joints): the ``# tick j0 ...``
  comment names the columns, ``servo period 1 ms`` in the header gives the period.
* ``halsampler``: ``halsampler -t`` text, a leading sample counter then the pins; ``text``: any other
  whitespace-separated numbers (halstreamer input written by another program, ``halsampler`` without
  ``-t``), ``#`` lines being comments.

Columns.  A first column named ``t``/``time``/``t_s``/``time_s`` holds seconds, one named
``tick``/``sample``/``tag`` a sample counter.  Without names, when the file has one column more than the
joints (or ``columns`` leaves column 1 out), column 1 is a counter if it holds integers whose median step
is 1, seconds if it rises, else not a time column.  The joint columns are the others; where there are more,
the columns named ``j0 .. j{n-1}`` (LinuxCNC's joints: its ``x y z a c`` columns are world positions), else
those named like the machine's joints; or ``columns`` chooses them (``"2-6"``, ``"2,3,4,5,6"``,
``"j0,j1,j2,j3,j4"``; numbers count from 1 as ``cut`` does).  A counter must count up by 1 (a gap is lost
samples) and seconds must step by the period within ``STEP_TOL`` of it: derivatives at the period mean
nothing otherwise.

Period.  ``period_s`` (the user's) wins; else the file's metadata (cncmotion's header, sidecar or npz, the
LinuxCNC header); else the time column (its median step over the first chunk, rounded to 9 digits when that
moves it by less than 1e-6 of itself); else ``default_period_s`` (the machine's); ``layout.period_source``
says which.  An explicit period that a time column contradicts is an error; one that differs from the
metadata is used with a warning.

Memory.  The rows come from ``streamsources`` (text: ``CHUNK_BYTES`` of whole lines at a time parsed by
numpy, no Python object per sample; arrays: ``chunk_rows`` rows at a time from their ``.npy`` data).  Only
the chunk in hand is held, so a stream of any length is read in bounded memory.

Errors.  Bad text raises ``StreamTextError``: ``FILE:LINE:COL: error: WHAT; expected WHAT`` (a field that
is not a finite number, a row of the wrong width, a ``#`` inside a data row, halsampler's ``overrun``
marker, a counter gap, a time off the period, a line over ``streamsources.MAX_LINE_BYTES``); other
problems raise ``StreamFormatError`` naming the file (and the sample, for arrays).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from typing import Iterator, Sequence

import numpy as np

from .meta import StreamFormatError, StreamMeta
from .streamsources import CHUNK_BYTES, CHUNK_ROWS, SourceHead, StreamTextError, open_source

STEP_TOL = 0.01                 # a time column's step may differ from the period by this fraction
TIME_NAMES = ("t", "time", "t_s", "time_s")
TICK_NAMES = ("tick", "ticks", "sample", "tag")


@dataclass(frozen=True)
class StreamLayout:
    """What was found in a stream file (or told): where the joints and the time are, and the period.

    kind:           ``halstreamer`` | ``csv`` | ``npy`` | ``npz`` | ``lcnc`` | ``halsampler`` | ``text``.
    written_by_cncmotion: the file carries cncmotion's metadata.
    column_names:   names of the file's columns where it has them (header row, ``#`` line, metadata).
    joint_columns:  0-based columns holding the joints, in joint order.
    joint_names:    the joints' names where the file gives them (else None).
    units:          the joints' units where the file gives them (else None).
    time_column / time_kind: 0-based column and ``"tick"`` or ``"seconds"``, or None.
    period_s / period_source: the sample period and where it came from (``period_ms option``,
                    ``metadata``, ``time column``, ``default``).
    """

    path: str
    kind: str
    written_by_cncmotion: bool
    n_columns: int
    column_names: tuple[str, ...] | None
    joint_columns: tuple[int, ...]
    joint_names: tuple[str, ...] | None
    units: tuple[str, ...] | None
    time_column: int | None
    time_kind: str | None
    period_s: float
    period_source: str
    meta: StreamMeta | None = None
    declared_samples: int | None = None

    @property
    def n_joints(self) -> int:
        return len(self.joint_columns)

    def require_joints(self, joint_names=None, units=None) -> None:
        """Refuse a stream whose metadata names other joints or units than these (None: not checked)."""
        if self.meta is None:
            return
        if joint_names is not None and tuple(self.meta.joint_names) != tuple(joint_names):
            raise StreamFormatError(f"{self.path}: the stream's joints are {' '.join(self.meta.joint_names)}; "
                                    f"expected {' '.join(joint_names)}")
        if units is not None and tuple(self.meta.units) != tuple(units):
            raise StreamFormatError(f"{self.path}: the stream's units are {' '.join(self.meta.units)}; "
                                    f"expected {' '.join(units)}")


class JointStream:
    """One stream file opened for reading: ``layout``, then ``chunks()`` once, in order.

    ``chunks()`` yields the joint values (k, n_joints) float64 in the file's units, consecutive, the
    first holding sample 0.  ``samples`` counts what has been yielded; ``t0_s`` is the time column's
    first value (0 without one); ``warnings`` collects what the reader noticed and the user should know;
    ``line_of_sample(k)`` is the source line of sample k in a text file (None for arrays).
    """

    def __init__(self, path, *, n_joints: int | None = None, joint_names: Sequence[str] | None = None,
                 columns: str | None = None, period_s: float | None = None,
                 default_period_s: float | None = None, chunk_bytes: int = CHUNK_BYTES,
                 chunk_rows: int = CHUNK_ROWS):
        self.path = os.fspath(path)
        self.samples = 0
        self.t0_s = 0.0
        self._line_map: list[tuple[int, int, np.ndarray | None]] = []   # (first sample, first line, lines)
        self._used = False
        for what, p in (("period_s", period_s), ("default_period_s", default_period_s)):
            if p is not None and not (math.isfinite(p) and p > 0):
                raise StreamFormatError(f"{self.path}: {what} must be > 0 and finite (got {p!r})")
        source = open_source(self.path, chunk_bytes, chunk_rows)
        self._binary = source.binary
        self.warnings = source.warnings            # the source adds to it while it is read
        head = source.head
        self._source = source.rows()
        first = next(self._source, None)            # the first chunk settles a counter's kind and the period
        self._pending = first
        self.layout = self._settle(head, first, n_joints, joint_names, columns, period_s, default_period_s)

    # -- public ------------------------------------------------------------------------------------

    def chunks(self) -> Iterator[np.ndarray]:
        if self._used:
            raise StreamFormatError(f"{self.path}: the stream was already read (open it again)")
        self._used = True
        lay = self.layout
        last_time = None
        item = self._pending
        self._pending = None
        while item is not None:
            rows, first_line, lines = item
            if rows.shape[0]:
                if lay.time_column is not None:
                    last_time = self._check_time(rows[:, lay.time_column], last_time, first_line, lines)
                if first_line is not None:
                    self._line_map.append((self.samples, first_line, lines))
                values = np.ascontiguousarray(rows[:, list(lay.joint_columns)], dtype=np.float64)
                self.samples += values.shape[0]
                yield values
            item = next(self._source, None)
        if lay.declared_samples is not None and lay.declared_samples != self.samples:
            raise StreamFormatError(f"{self.path}: the header declares {lay.declared_samples} samples but the "
                                    f"file has {self.samples}: truncated or edited")

    def read_all(self) -> np.ndarray:
        """Every sample, (samples, n_joints): for callers that need the whole stream in memory."""
        parts = list(self.chunks())
        return np.concatenate(parts) if parts else np.zeros((0, self.layout.n_joints))

    def line_of_sample(self, k: int) -> int | None:
        if self._binary or k is None:
            return None
        for first_sample, first_line, lines in reversed(self._line_map):
            if k >= first_sample:
                return int(lines[k - first_sample]) if lines is not None else first_line + (k - first_sample)
        return None

    # -- columns, time and period -----------------------------------------------------------------

    def _settle(self, head: SourceHead, first, n_joints, joint_names, columns, period_s,
                default_period_s) -> StreamLayout:
        rows = first[0] if first is not None else np.zeros((0, head.n_columns))
        if rows.shape[1] != head.n_columns:       # only arrays can get here; text rows are checked per chunk
            raise StreamFormatError(f"{self.path}: {rows.shape[1]} columns; expected {head.n_columns}")
        names = head.names
        meta = head.meta
        time_col, time_kind = None, None
        if meta is not None:
            joint_cols = tuple(range(head.n_columns - meta.n_joints, head.n_columns))
            if head.kind != "halstreamer":
                time_col, time_kind = 0, "seconds"
            if columns:
                raise StreamFormatError(f"{self.path}: a stream cncmotion wrote names its joints "
                                        f"({' '.join(meta.joint_names)}); --columns is for other files")
        else:
            chosen = _parse_columns(columns, names, head.n_columns, self.path) if columns else None
            named_time = names is not None and names[0].lower() in TIME_NAMES + TICK_NAMES
            if named_time and (chosen is None or 0 not in chosen):
                time_col, time_kind = 0, ("seconds" if names[0].lower() in TIME_NAMES else "tick")
            elif names is None and (chosen is not None and 0 not in chosen or chosen is None and n_joints is not None
                                    and head.n_columns == n_joints + 1):
                time_kind = _counter_or_seconds(rows[:, 0])
                time_col = 0 if time_kind else None
            if chosen is not None:
                joint_cols = chosen
            else:
                rest = tuple(i for i in range(head.n_columns) if i != time_col)
                joint_cols = rest
                if n_joints is not None and len(rest) != n_joints:
                    joint_cols = _named_joint_columns(names, joint_names, n_joints)
                    if joint_cols is None:
                        raise StreamFormatError(
                            f"{self.path}: {head.n_columns} columns; expected {n_joints} joint values a row, "
                            "optionally after a tick or time column (choose the joint columns with --columns, "
                            f"e.g. --columns 2-{n_joints + 1})")
            if time_kind == "tick" and head.kind == "text":
                head.kind = "halsampler"
        if n_joints is not None and len(joint_cols) != n_joints:
            raise StreamFormatError(f"{self.path}: {len(joint_cols)} joint columns; the machine has {n_joints} joints")
        # the period
        file_period, file_source = None, None
        if meta is not None:
            file_period, file_source = meta.period_s, "metadata"
        elif head.period_s is not None:
            file_period, file_source = head.period_s, "metadata"
        elif time_kind == "seconds" and rows.shape[0] >= 2:
            file_period, file_source = _typical_step(rows[:, 0]), "time column"
        if period_s is not None:
            period, source = float(period_s), "period_ms option"
            if file_source == "metadata" and not math.isclose(file_period, period, rel_tol=1e-9):
                self.warnings.append(f"{self.path}: the file's metadata gives a period of {file_period * 1000:g} ms; "
                                     f"using {period * 1000:g} ms as asked")
        elif file_period is not None:
            period, source = file_period, file_source
        elif default_period_s is not None:
            period, source = float(default_period_s), "default"
        else:
            raise StreamFormatError(f"{self.path}: the file gives no sample period; give it (--period-ms)")
        self._period = period
        if time_col is not None and rows.shape[0]:
            self.t0_s = float(rows[0, time_col]) * (period if time_kind == "tick" else 1.0)
        units = meta.units if meta is not None else None
        jnames = meta.joint_names if meta is not None else (tuple(names[i] for i in joint_cols) if names else None)
        return StreamLayout(path=self.path, kind=head.kind, written_by_cncmotion=head.cncmotion,
                            n_columns=head.n_columns, column_names=names, joint_columns=tuple(joint_cols),
                            joint_names=jnames, units=units, time_column=time_col, time_kind=time_kind,
                            period_s=period, period_source=source, meta=meta, declared_samples=head.declared)

    def _check_time(self, col: np.ndarray, last: float | None, first_line, lines) -> float:
        ext = col if last is None else np.concatenate(([last], col))
        steps = np.diff(ext)
        if self.layout.time_kind == "tick":
            bad = np.flatnonzero(steps != 1.0)
        else:
            bad = np.flatnonzero(np.abs(steps - self._period) > STEP_TOL * self._period)
        if bad.size:
            i = int(bad[0]) + (0 if last is None else -1) + 1           # row of the chunk that breaks the step
            k = self.samples + i
            line = (int(lines[i]) if lines is not None else first_line + i) if first_line is not None else None
            prev, here = float(ext[bad[0]]), float(ext[bad[0] + 1])
            if self.layout.time_kind == "tick":
                what = f"sample counter {here:.15g} follows {prev:.15g}"
                expected = f"{prev + 1:.15g} (consecutive samples; {here - prev - 1:.15g} lost?)"
            else:
                what = f"time {here!r} s follows {prev!r} s (a step of {(here - prev) * 1000:.6g} ms)"
                expected = f"a step of {self._period * 1000:g} ms (the period, within {STEP_TOL:.0%})"
            if line is None:
                raise StreamFormatError(f"{self.path}: sample {k}: {what}; expected {expected}")
            raise StreamTextError(self.path, line, 1, what, expected)
        return float(col[-1])


def open_joint_stream(path, **kwargs) -> JointStream:
    """Open ``path`` for reading (see ``JointStream`` and the module docstring for the keywords)."""
    return JointStream(path, **kwargs)


def read_joint_stream(path, **kwargs) -> tuple[np.ndarray, StreamLayout, JointStream]:
    """Every sample of ``path`` (samples, n_joints) in the file's units, its layout and the reader."""
    stream = JointStream(path, **kwargs)
    values = stream.read_all()
    return values, stream.layout, stream


# -- helpers ----------------------------------------------------------------------------------------

def _counter_or_seconds(col: np.ndarray) -> str | None:
    """A first column without a name: ``tick`` when it holds integers that mostly step by 1 (a gap is then
    reported where it is), ``seconds`` when it rises, else None (not a time column)."""
    if col.size and np.all(col == np.round(col)) and (col.size == 1 or np.median(np.diff(col)) == 1.0):
        return "tick"
    if col.size > 1 and np.all(np.diff(col) > 0):
        return "seconds"
    return None


def _typical_step(col: np.ndarray) -> float:
    """The period a time column shows: the median step of the first chunk, rounded to 9 digits where that
    moves it by less than 1e-6 of itself (text times are often rounded)."""
    step = float(np.median(np.diff(col)))
    nice = float(f"{step:.9g}")
    return nice if abs(nice - step) <= 1e-6 * abs(step) else step


def _named_joint_columns(names, joint_names, n_joints: int):
    """Columns j0 .. j{n-1} (LinuxCNC's recordings, whose x y z a c columns are world positions), else the
    columns named like the machine's joints; None if neither."""
    if names is None:
        return None
    for wanted in (tuple(f"j{i}" for i in range(n_joints)), tuple(joint_names) if joint_names else None):
        if wanted and all(w in names for w in wanted):
            return tuple(names.index(w) for w in wanted)
    return None


def _parse_columns(spec: str, names, n_columns: int, path: str) -> tuple[int, ...]:
    """``--columns``: 1-based numbers and ranges (``2-6``) or column names, comma-separated, in joint order."""
    out = []
    for part in spec.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if m:
            lo = int(m.group(1))
            hi = int(m.group(2) or lo)
            if lo < 1 or hi < lo:
                raise StreamFormatError(f"--columns {spec}: {part!r} is not a column or a rising range of columns")
            out += list(range(lo - 1, hi))
        elif names is not None and part in names:
            out.append(names.index(part))
        else:
            known = f" (the file names {' '.join(names)})" if names else " (the file has no column names)"
            raise StreamFormatError(f"--columns {spec}: {part!r} is not a column number, range or name{known}")
    if any(c >= n_columns for c in out):
        raise StreamFormatError(f"{path}: --columns {spec} asks for column {max(out) + 1}; the file has {n_columns}")
    if len(set(out)) != len(out):
        raise StreamFormatError(f"--columns {spec}: a column is named twice")
    return tuple(out)


__all__ = ["JointStream", "StreamLayout", "StreamTextError", "open_joint_stream", "read_joint_stream",
           "CHUNK_BYTES", "STEP_TOL"]
