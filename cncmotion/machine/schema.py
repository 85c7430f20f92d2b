"""Reading a machine YAML strictly and within bounds: every key is read through a ``Section``, keys nobody read
are errors, and no file, however hostile, costs more than a bounded amount of time and memory.

A ``Section`` wraps one mapping of the file together with its key path (``kinematics.table_axes[0]``).
Each getter validates type and range and raises ``MachineError(file, key_path, message)`` where the message
names the value (cut to ``SHOWN_CHARS`` characters, see ``shown``) and what is allowed; ``finish()`` raises
for the keys that were never asked for, so a typo (``vmax_deg_sec``) is caught instead of silently falling
back to a default (as Klipper's ``configfile``).

Bounds of ``read_yaml`` (each refusal is a ``MachineError`` naming the key path; a syntax error names its line
and column instead):

- at most ``MAX_FILE_BYTES`` are read (a larger file, or a device that never ends, is refused unread);
- at most ``MAX_DEPTH`` levels of nesting and ``MAX_NODES`` values (scalars, lists, mappings) in all;
- keys are plain scalars of at most ``MAX_KEY_CHARS`` characters, no value is longer than
  ``MAX_SCALAR_CHARS``, an integer must convert to a float (no 400-digit integer reaches ``float()``);
- **no anchors, aliases or tags.**  Aliases are refused rather than counted as they are expanded: with them
  refused the values the loader builds are exactly the nodes of the file, so the node bound above bounds
  the work and memory of everything after it (``repr`` of a value in a message included) and a billion-laughs
  file fails at its first ``&``; every value has one key path, so an error never names a second place that
  shares a bad value; and a machine file (a few dozen keys, written by hand) loses nothing real: the one use
  of anchors, joints sharing limits, is five short lines written out.  Tags (``!!python/object``,
  ``!!binary``, ``!!set``, even ``!!str``) are refused for the same reason: a machine file holds text,
  numbers, true/false, null, lists and mappings, nothing else.
- scalars resolve as YAML 1.1's plain types only: null, true/false (also yes/no/on/off), integers and floats;
  floats with an exponent but without YAML 1.1's dot or exponent sign (``1e5``, ``1.5e3``, YAML 1.2 floats) are
  floats too.  Dates, ``<<`` merge keys and ``=`` stay text, so no value becomes an object nobody asked for.

The loader is PyYAML's safe loader with a mixin (``_Bounds``) that checks these bounds as it composes the node
tree, before any value is constructed, and refuses duplicate keys (PyYAML keeps the last of two equal keys
without a word).  It runs over libyaml's parser where installed (PyYAML's wheels ship it): PyYAML's own
scanner spends time quadratic in a run of ``[`` within its 1024-character look-ahead for a simple key (under a
second before the depth bound refuses such a run, however long; libyaml milliseconds).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Iterable

import yaml

from ..errors import MachineError

_MISSING = object()

# Guards against hostile files: a machine definition is a few kilobytes and about a hundred values.
MAX_FILE_BYTES = 65_536
MAX_DEPTH = 12           # levels of nesting below the top-level mapping (the shipped files use 5)
MAX_NODES = 4_096        # scalars, lists and mappings in the whole file (the shipped files hold about 150)
MAX_KEY_CHARS = 64
MAX_SCALAR_CHARS = 1_000
SHOWN_CHARS = 40         # a value printed in an error is cut to this many characters
MAX_NAME_CHARS = 64      # names and codes read by ``Section.string``
MAX_TEXT_CHARS = 200     # free text (``description``)
MAX_MAGNITUDE = 1e9      # every number, in the unit of its key
MIN_POSITIVE = 1e-9      # smallest value of a key that must be > 0, in its unit

_PLAIN_TAGS = {"tag:yaml.org,2002:" + t for t in ("null", "bool", "int", "float")}
_FLOAT_TAG = "tag:yaml.org,2002:float"
_YAML12_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


def cut(text: str, limit: int = SHOWN_CHARS) -> str:
    """``text`` cut to ``limit`` characters, with an ellipsis and the full length: ``'aaaa... (5000 chars)``."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} chars)"


def shown(value: Any, limit: int = SHOWN_CHARS) -> str:
    """A value as an error prints it: ``repr`` (one line, strings quoted), cut by ``cut``."""
    return cut(repr(value), limit)


def _key_segment(key_text: str) -> str:
    """A key as it reads in a key path: as written when printable, else quoted; cut like a value."""
    return cut(key_text if key_text.isprintable() and key_text else repr(key_text))


class _Bounds:
    """The bounds of the module docstring, mixed into a YAML loader before its Composer and SafeConstructor.

    Checked as each node is composed (before any value is built): aliases, anchors, tags, non-scalar keys,
    key and value lengths, node count and depth.  Also: plain scalars resolve only to null, bool, int and
    float (and YAML 1.2 floats), integers must fit a float, and duplicate keys are refused.
    """

    yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag in _PLAIN_TAGS]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def _start(self, filename: str) -> None:
        self.filename = filename
        self._paths: list[str] = []     # key path of every node being composed, outermost first
        self._nodes = 0

    @property
    def current_path(self) -> str:
        return self._paths[-1] if self._paths else ""

    def _refuse(self, path: str, what: str, got: str, mark) -> MachineError:
        return MachineError(self.filename, path or "(top level)",
                            f"{what} (got {cut(got)} at line {mark.line + 1}, column {mark.column + 1})")

    def compose_node(self, parent, index):
        event = self.peek_event()
        parent_path = self.current_path
        is_key = isinstance(parent, yaml.MappingNode) and index is None
        if parent is None:
            path = ""
        elif isinstance(parent, yaml.SequenceNode):
            path = f"{parent_path}[{index}]"
        elif is_key:
            path = parent_path
        else:
            segment = _key_segment(index.value)
            path = f"{parent_path}.{segment}" if parent_path else segment
        mark = event.start_mark
        if isinstance(event, yaml.AliasEvent):
            raise self._refuse(path, "aliases are not allowed in a machine file; write the value out",
                               f"*{event.anchor}", mark)
        if event.anchor is not None:
            raise self._refuse(path, "anchors are not allowed in a machine file; write the values out",
                               f"&{event.anchor}", mark)
        if event.tag not in (None, "!"):
            written = "!!" + event.tag[len("tag:yaml.org,2002:"):] if event.tag.startswith("tag:yaml.org,2002:") \
                else event.tag
            raise self._refuse(path, "tags are not allowed in a machine file", written, mark)
        if is_key and not isinstance(event, yaml.ScalarEvent):
            raise self._refuse(path, "keys must be plain names, not lists or mappings",
                               "[" if isinstance(event, yaml.SequenceStartEvent) else "{", mark)
        if isinstance(event, yaml.ScalarEvent):
            limit = MAX_KEY_CHARS if is_key else MAX_SCALAR_CHARS
            if len(event.value) > limit:
                what = "key" if is_key else "value"
                raise self._refuse(path, f"a {what} may have at most {limit} characters", repr(event.value), mark)
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise self._refuse(path, f"a machine file may hold at most {MAX_NODES} values",
                               f"value {self._nodes}", mark)
        if len(self._paths) > MAX_DEPTH:
            raise self._refuse(path, f"nested deeper than {MAX_DEPTH} levels", f"level {len(self._paths)}", mark)
        self._paths.append(path)
        try:
            node = super().compose_node(parent, index)
        finally:
            self._paths.pop()
        node.key_path = path
        return node

    def resolve(self, kind, value, implicit):
        tag = super().resolve(kind, value, implicit)
        if kind is yaml.ScalarNode and implicit[0] and tag == self.DEFAULT_SCALAR_TAG \
                and _YAML12_FLOAT.match(value):
            return _FLOAT_TAG
        return tag

    def construct_yaml_int(self, node):
        try:
            value = super().construct_yaml_int(node)
            float(value)
        except (ValueError, OverflowError, yaml.YAMLError):
            raise self._refuse(node.key_path, "not a number a float can hold", node.value,
                               node.start_mark) from None
        return value

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                segment = _key_segment(key_node.value)
                path = f"{node.key_path}.{segment}" if node.key_path else segment
                raise self._refuse(path, f"duplicate key '{segment}', first at line {seen[key] + 1}",
                                   "a second", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


_Bounds.yaml_constructors = {**yaml.SafeLoader.yaml_constructors, "tag:yaml.org,2002:int": _Bounds.construct_yaml_int}


class _BoundedPyLoader(_Bounds, yaml.SafeLoader):
    """The bounds over PyYAML's pure-Python scanner and parser (where libyaml is not installed)."""

    def __init__(self, text: str, filename: str):
        self._start(filename)
        yaml.SafeLoader.__init__(self, text)


if getattr(yaml, "__with_libyaml__", False):
    class _BoundedCLoader(_Bounds, yaml.composer.Composer, yaml.cyaml.CParser, yaml.constructor.SafeConstructor,
                          yaml.resolver.Resolver):
        """The bounds over libyaml's scanner and parser, composed in Python (so every node passes the checks)."""

        def __init__(self, text: str, filename: str):
            self._start(filename)
            yaml.cyaml.CParser.__init__(self, text)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)

    _BoundedLoader = _BoundedCLoader
else:   # pragma: no cover - PyYAML wheels ship libyaml
    _BoundedLoader = _BoundedPyLoader


def _read_bounded(path: Path, filename: str) -> str:
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise MachineError(filename, "", f"cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise MachineError(filename, "", f"file is over {MAX_FILE_BYTES} bytes; a machine file is a few kilobytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MachineError(filename, "", f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def read_yaml(path: Path) -> Any:
    """Parse a machine file within the module's bounds; every failure is a ``MachineError``."""
    filename = str(path)
    text = _read_bounded(Path(path), filename)
    loader = None
    try:
        loader = _BoundedLoader(text, filename)     # checks every character is printable first
        return loader.get_single_data()
    except yaml.reader.ReaderError as exc:
        char = exc.character if isinstance(exc.character, int) else ord(exc.character)
        raise MachineError(filename, "", f"invalid YAML: character #x{char:04x} at position {exc.position}: "
                                         f"{_one_line(exc.reason)}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        # no key path: a syntax error is found where the parser looks ahead, which may be past the key it is in
        raise MachineError(filename, "", f"invalid YAML: {where}{cut(_one_line(problem), 120)}") from None
    finally:
        if loader is not None:
            loader.dispose()


class Section:
    """One mapping of a machine file, read key by key with validation."""

    def __init__(self, filename: str, data: Any, path: str = ""):
        self.filename = filename
        self.path = path
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise MachineError(filename, path or "(top level)",
                               f"must be a mapping of keys to values (got {type(data).__name__} {shown(data)})")
        for key in data:
            if not isinstance(key, str):
                raise MachineError(filename, path or "(top level)", f"keys must be strings (got {shown(key)})")
        self.data = data
        self._used: set[str] = set()

    # -- helpers -------------------------------------------------------------------------------------
    def key_path(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        segment = _key_segment(key)
        return f"{self.path}.{segment}" if self.path else segment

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
            raise self.error(key, f"must be a list of mappings (got {shown(value)})")
        return [Section(self.filename, item, f"{self.key_path(key)}[{i}]") for i, item in enumerate(value)]

    def string(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None, *,
               max_length: int = MAX_NAME_CHARS, allow_empty: bool = False) -> str:
        """Printable text on one line of at most ``max_length`` characters (a name or code unless told)."""
        value = self.raw(key, default)
        if not _is_text(value, max_length, allow_empty):
            raise self.error(key, f"must be {_text_kind(max_length, allow_empty)} (got {shown(value)})")
        if choices is not None:
            choices = tuple(choices)
            if value not in choices:
                raise self.error(key, f"must be one of {', '.join(choices)} (got {shown(value)})")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false (got {shown(value)})")
        return value

    def number(self, key: str, default: Any = _MISSING, *, min_value: float | None = None,
               min_inclusive: bool = True, max_value: float | None = None, allow_none: bool = False) -> float | None:
        """A finite real number within +-``MAX_MAGNITUDE``, optionally bounded; ``allow_none``: ``null`` = not set."""
        value = self.raw(key, default)
        if value is None and allow_none:
            return None
        number = _finite(value)
        if number is None:
            raise self.error(key, f"must be a finite number (got {shown(value)})")
        if min_value is not None:
            bad = number < min_value if min_inclusive else number <= min_value
            if bad:
                op = ">=" if min_inclusive else ">"
                raise self.error(key, f"must be {op} {min_value:g} (got {number:g})")
        if max_value is not None and number > max_value:
            raise self.error(key, f"must be <= {max_value:g} (got {number:g})")
        if abs(number) > MAX_MAGNITUDE:
            raise self.error(key, f"must be within +-{MAX_MAGNITUDE:g} (got {number:g})")
        return number

    def positive(self, key: str, default: Any = _MISSING) -> float:
        """A number > 0, at least ``MIN_POSITIVE`` (a limit's products and quotients then stay normal floats)."""
        number = self.number(key, default, min_value=0.0, min_inclusive=False)
        if number < MIN_POSITIVE:
            raise self.error(key, f"must be >= {MIN_POSITIVE:g} (got {number:g})")
        return number

    def vector(self, key: str, default: Any = _MISSING, *, length: int = 3, unit: bool = False) -> tuple[float, ...]:
        """A list of ``length`` finite numbers; ``unit`` requires a non-zero vector and normalizes it."""
        value = self.raw(key, default)
        numbers = [_finite(v) for v in value] if isinstance(value, list) and len(value) == length else None
        if numbers is None or any(v is None or abs(v) > MAX_MAGNITUDE for v in numbers):
            raise self.error(key, f"must be a list of {length} finite numbers within +-{MAX_MAGNITUDE:g} "
                                  f"(got {shown(value)})")
        vec = tuple(numbers)
        if unit:
            norm = math.sqrt(sum(v * v for v in vec))
            if norm < 1e-9:
                raise self.error(key, f"must be a non-zero direction (got {shown(value)})")
            vec = tuple(v / norm for v in vec)
        return vec

    def string_list(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> tuple[str, ...]:
        value = self.raw(key, default)
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or any(not _is_text(v, MAX_NAME_CHARS, False) for v in value):
            raise self.error(key, f"must be a list of names of at most {MAX_NAME_CHARS} characters "
                                  f"(got {shown(value)})")
        if choices is not None:
            choices = tuple(choices)
            for v in value:
                if v not in choices:
                    raise self.error(key, f"entries must be among {', '.join(choices)} (got {shown(v)})")
        return tuple(value)

    def mapping(self, key: str, default: Any = _MISSING) -> dict:
        """A mapping of string keys, passed on as it is (its consumer validates its keys and values)."""
        value = self.raw(key, default)
        if value is None:
            return {}
        if not isinstance(value, dict) or any(not isinstance(k, str) for k in value):
            raise self.error(key, f"must be a mapping of option names to values (got {shown(value)})")
        return dict(value)


def _finite(value: Any) -> float | None:
    """``value`` as a finite float, or None where it is not a number (bools are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _is_text(value: Any, max_length: int, allow_empty: bool) -> bool:
    return (isinstance(value, str) and (allow_empty or bool(value)) and len(value) <= max_length
            and value.isprintable())


def _text_kind(max_length: int, allow_empty: bool) -> str:
    empty = "" if allow_empty else "non-empty "
    return f"{empty}printable text on one line of at most {max_length} characters"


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
        out["tool_table_path"] = str(base / sec.string("tool_table", max_length=MAX_TEXT_CHARS))
    if sec.has("var_file"):
        out["var_file_path"] = str(base / sec.string("var_file", max_length=MAX_TEXT_CHARS))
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
