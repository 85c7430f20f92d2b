"""What a joint stream is: the metadata written beside (or inside) every stream file.

``StreamMeta`` travels with the samples through every format: in the halstreamer header (human lines
plus one machine-readable ``# cncmotion-meta: {json}`` line), inside the ``.npz``, and in the
``PATH.json`` sidecar of ``.csv`` and ``.npy`` files.  Its JSON form is canonical (sorted keys, fixed
separators), so equal metadata gives equal bytes.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from .. import __version__
from ..errors import EXIT_BAD_INPUT, OutputError

# Joint names and units go into a space-separated header line and a comma-separated CSV header.
_TOKEN = re.compile(r"[A-Za-z0-9_.+\-/^*%()\[\]]+\Z")


class StreamFormatError(OutputError):
    """A file is not a stream as cncmotion writes it (or its metadata does not belong to it).

    Bad input, not an I/O failure: its exit status is 1 (``errors.EXIT_BAD_INPUT``), as for a bad program."""

    exit_code = EXIT_BAD_INPUT


def canonical_json(obj: Any) -> str:
    """JSON text of ``obj`` with sorted keys and no insignificant blanks: equal data, equal bytes."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


@dataclass(frozen=True)
class StreamMeta:
    """Metadata of one joint stream.

    machine:      machine name (e.g. ``"xyzac-trt"``).
    program:      program the stream was made from (path or name as the user gave it).
    period_s:     controller period, seconds; sample k is at t = k * period_s.
    joint_names:  joint order of the value columns (e.g. ``("x", "y", "z", "a", "c")``).
    units:        unit of each joint column in the file (e.g. ``("mm", "mm", "mm", "deg", "deg")``);
                  one string applies to every joint.
    version:      cncmotion version that wrote the stream.
    extra:        further JSON-serializable items (interpolator, options, ...), written sorted by key.
    """

    machine: str
    program: str
    period_s: float
    joint_names: tuple[str, ...]
    units: tuple[str, ...]
    version: str = __version__
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = _as_str_tuple(self.joint_names, "joint_names")
        if not names:
            raise OutputError("stream metadata: joint_names must name at least one joint")
        for name in names:
            if not _TOKEN.match(name):
                raise OutputError(f"stream metadata: joint name {name!r} must be one word without "
                                  "blanks or commas (letters, digits, _ . + - / ^ * % ( ) [ ])")
        if len(set(names)) != len(names):
            raise OutputError(f"stream metadata: joint names must be unique (got {' '.join(names)})")
        units = (self.units,) * len(names) if isinstance(self.units, str) else _as_str_tuple(self.units, "units")
        if len(units) != len(names):
            raise OutputError(f"stream metadata: {len(units)} units for {len(names)} joints")
        for unit in units:
            if not _TOKEN.match(unit):
                raise OutputError(f"stream metadata: unit {unit!r} must be one word without blanks or commas")
        try:
            period_s = float(self.period_s)
        except (TypeError, ValueError):
            raise OutputError(f"stream metadata: period_s must be a number (got {self.period_s!r})") from None
        if not (math.isfinite(period_s) and period_s > 0):
            raise OutputError(f"stream metadata: period_s must be > 0 and finite (got {self.period_s!r})")
        extra = dict(self.extra)
        for key in extra:
            if not isinstance(key, str):
                raise OutputError(f"stream metadata: extra keys must be strings (got {key!r})")
        try:
            canonical_json(extra)
        except (TypeError, ValueError) as exc:
            raise OutputError(f"stream metadata: extra must be JSON-serializable without NaN/inf: {exc}") from None
        object.__setattr__(self, "machine", str(self.machine))
        object.__setattr__(self, "program", str(self.program))
        object.__setattr__(self, "version", str(self.version))
        object.__setattr__(self, "period_s", period_s)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "units", units)
        object.__setattr__(self, "extra", extra)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def to_dict(self) -> dict:
        """Plain dict (JSON-serializable) of every field."""
        return {"machine": self.machine, "program": self.program, "period_s": self.period_s,
                "joint_names": list(self.joint_names), "units": list(self.units),
                "version": self.version, "extra": dict(self.extra)}

    def to_json(self) -> str:
        """Canonical one-line JSON (no newline inside: control characters are escaped)."""
        return canonical_json(self.to_dict())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "<metadata>") -> "StreamMeta":
        """Inverse of ``to_dict``; ``source`` names the file in errors."""
        required = ("machine", "program", "period_s", "joint_names", "units")
        missing = [k for k in required if k not in d]
        if missing:
            raise StreamFormatError(f"{source}: stream metadata lacks {', '.join(missing)}")
        unknown = sorted(set(d) - set(required) - {"version", "extra"})
        if unknown:
            raise StreamFormatError(f"{source}: unknown stream metadata keys {', '.join(unknown)}")
        try:
            return cls(machine=d["machine"], program=d["program"], period_s=d["period_s"],
                       joint_names=tuple(d["joint_names"]), units=tuple(d["units"]),
                       version=d.get("version", ""), extra=d.get("extra", {}))
        except OutputError as exc:
            raise StreamFormatError(f"{source}: {exc}") from None

    @classmethod
    def from_json(cls, text: str, source: str = "<metadata>") -> "StreamMeta":
        try:
            d = json.loads(text)
        except ValueError as exc:
            raise StreamFormatError(f"{source}: stream metadata is not valid JSON: {exc}") from None
        if not isinstance(d, dict):
            raise StreamFormatError(f"{source}: stream metadata must be a JSON object")
        return cls.from_dict(d, source)


def _as_str_tuple(seq: Sequence[str], what: str) -> tuple[str, ...]:
    if isinstance(seq, str):
        raise OutputError(f"stream metadata: {what} must be a sequence of strings, not one string {seq!r}")
    try:
        out = tuple(seq)
    except TypeError:
        raise OutputError(f"stream metadata: {what} must be a sequence of strings (got {seq!r})") from None
    for s in out:
        if not isinstance(s, str):
            raise OutputError(f"stream metadata: {what} must hold strings (got {s!r})")
    return out
