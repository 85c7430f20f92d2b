"""Reading a machine YAML strictly: every key is read through a ``Section``, and keys nobody read are errors.

A ``Section`` wraps one mapping of the file together with its key path (``kinematics.table_axes[0]``).
Each getter validates type and range and raises ``MachineError(file, key_path, message)`` where the message
names the value and what is allowed; ``finish()`` raises for the keys that were never asked for, so a typo
(``vmax_deg_sec``) is caught instead of silently falling back to a default (as Klipper's ``configfile``).

The YAML is read with a ``yaml.SafeLoader`` subclass that only adds a duplicate-key check (PyYAML keeps the
last of two equal keys without a word); no tags beyond the safe ones are constructed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable

import yaml

from ..errors import MachineError

_MISSING = object()

# Guard against hostile files: a machine definition is a few kilobytes.
MAX_FILE_BYTES = 1_000_000


class _StrictSafeLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: _StrictSafeLoader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable key {key!r}", key_node.start_mark) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                f"while constructing a mapping", node.start_mark,
                f"duplicate key {key!r} (first at line {seen[key] + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_StrictSafeLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_yaml(path: Path) -> Any:
    """Parse a YAML file safely; syntax errors and duplicate keys become ``MachineError``."""
    filename = str(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise MachineError(filename, "", f"file is {size} bytes; a machine file may have at most {MAX_FILE_BYTES}")
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise MachineError(filename, "", f"cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise MachineError(filename, "", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        return yaml.load(text, Loader=_StrictSafeLoader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise MachineError(filename, "", f"invalid YAML: {where}{problem}") from None


def _describe(value: Any) -> str:
    return repr(value) if not isinstance(value, str) else f"'{value}'"


class Section:
    """One mapping of a machine file, read key by key with validation."""

    def __init__(self, filename: str, data: Any, path: str = ""):
        self.filename = filename
        self.path = path
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise MachineError(filename, path or "(top level)",
                               f"must be a mapping of keys to values (got {type(data).__name__} {_describe(data)})")
        for key in data:
            if not isinstance(key, str):
                raise MachineError(filename, path or "(top level)", f"keys must be strings (got {_describe(key)})")
        self.data = data
        self._used: set[str] = set()

    # -- helpers -------------------------------------------------------------------------------------
    def key_path(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str | int | None, message: str) -> MachineError:
        return MachineError(self.filename, self.key_path(key) if key is not None else self.path, message)

    def has(self, key: str) -> bool:
        return key in self.data

    def keys(self) -> list[str]:
        return list(self.data)

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self._used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise self.error(key, "required key is missing")
            return default
        return self.data[key]

    def finish(self) -> None:
        """Raise for the first key that no getter asked for (a typo or an unsupported setting)."""
        unknown = [k for k in self.data if k not in self._used]
        if unknown:
            allowed = ", ".join(sorted(self._used)) or "(none)"
            raise self.error(unknown[0], f"unknown key; allowed keys here: {allowed}")

    # -- typed getters -------------------------------------------------------------------------------
    def section(self, key: str, default: Any = _MISSING) -> "Section":
        return Section(self.filename, self.raw(key, default), self.key_path(key))

    def sections(self, key: str) -> list["Section"]:
        """A list of mappings (e.g. the rotary axes of a chain)."""
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.error(key, f"must be a list of mappings (got {_describe(value)})")
        return [Section(self.filename, item, f"{self.key_path(key)}[{i}]") for i, item in enumerate(value)]

    def string(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"must be a non-empty string (got {_describe(value)})")
        if choices is not None:
            choices = tuple(choices)
            if value not in choices:
                raise self.error(key, f"must be one of {', '.join(choices)} (got {_describe(value)})")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false (got {_describe(value)})")
        return value

    def number(self, key: str, default: Any = _MISSING, *, min_value: float | None = None,
               min_inclusive: bool = True, max_value: float | None = None, allow_none: bool = False) -> float | None:
        """A finite real number, optionally bounded; ``allow_none`` lets ``null`` mean 'not set'."""
        value = self.raw(key, default)
        if value is None and allow_none:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
            raise self.error(key, f"must be a finite number (got {_describe(value)})")
        value = float(value)
        if min_value is not None:
            bad = value < min_value if min_inclusive else value <= min_value
            if bad:
                op = ">=" if min_inclusive else ">"
                raise self.error(key, f"must be {op} {min_value:g} (got {value:g})")
        if max_value is not None and value > max_value:
            raise self.error(key, f"must be <= {max_value:g} (got {value:g})")
        return value

    def positive(self, key: str, default: Any = _MISSING) -> float:
        return self.number(key, default, min_value=0.0, min_inclusive=False)

    def vector(self, key: str, default: Any = _MISSING, *, length: int = 3, unit: bool = False) -> tuple[float, ...]:
        """A list of ``length`` finite numbers; ``unit`` requires a non-zero vector and normalizes it."""
        value = self.raw(key, default)
        if (not isinstance(value, (list, tuple)) or len(value) != length
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v))
                       for v in value)):
            raise self.error(key, f"must be a list of {length} finite numbers (got {_describe(value)})")
        vec = tuple(float(v) for v in value)
        if unit:
            norm = math.sqrt(sum(v * v for v in vec))
            if norm < 1e-9:
                raise self.error(key, f"must be a non-zero direction (got {_describe(value)})")
            vec = tuple(v / norm for v in vec)
        return vec

    def string_list(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> tuple[str, ...]:
        value = self.raw(key, default)
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, (list, tuple)) or any(not isinstance(v, str) or not v for v in value):
            raise self.error(key, f"must be a list of strings (got {_describe(value)})")
        if choices is not None:
            choices = tuple(choices)
            for v in value:
                if v not in choices:
                    raise self.error(key, f"entries must be among {', '.join(choices)} (got {_describe(v)})")
        return tuple(value)

    def mapping(self, key: str, default: Any = _MISSING) -> dict:
        """A mapping passed on unvalidated (its consumer validates its own keys)."""
        value = self.raw(key, default)
        if value is None:
            return {}
        if not isinstance(value, dict) or any(not isinstance(k, str) for k in value):
            raise self.error(key, f"must be a mapping of option names to values (got {_describe(value)})")
        return dict(value)


WORK_SYSTEMS = ("G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3")


def read_gcode_options(sec: Section, yaml_path: str) -> dict:
    """The ``program`` section's keys for the executing G-code interpreter: ``tool_table`` (a LinuxCNC
    tool.tbl, lengths in mm, relative to the YAML), ``subroutine_path`` (directories searched for
    ``NAME.ngc`` by ``o<NAME> call``, relative to the YAML), ``var_file`` (a LinuxCNC parameter file read
    at the start: offsets, stored positions), ``work_offsets`` ({G54..G59.3: [x, y, z, a, b,
    c]} in mm / deg at program start) and ``max_executed_lines`` (the bound on executed lines).  Returns the
    keyword arguments of ``cncmotion.gcode.parse_file`` that were given (paths resolved, not yet read)."""
    base = Path(yaml_path).resolve().parent
    out: dict = {}
    if sec.has("tool_table"):  # (read when a program first asks for a tool: a copied YAML still loads)
        out["tool_table_path"] = str(base / sec.string("tool_table"))
    if sec.has("var_file"):
        out["var_file_path"] = str(base / sec.string("var_file"))
    if sec.has("subroutine_path"):
        out["subroutine_path"] = tuple(str(base / d) for d in sec.string_list("subroutine_path"))
    if sec.has("work_offsets"):
        offsets = sec.section("work_offsets")
        table = {}
        for key in offsets.keys():
            if key.upper() not in WORK_SYSTEMS:
                raise offsets.error(key, f"not a work coordinate system; allowed: {', '.join(WORK_SYSTEMS)}")
            table[WORK_SYSTEMS.index(key.upper()) + 1] = offsets.vector(key, length=6)
        offsets.finish()
        out["work_offsets"] = table
    if sec.has("max_executed_lines"):
        out["max_executed_lines"] = int(sec.number("max_executed_lines", min_value=1, max_value=1e12))
    return out
