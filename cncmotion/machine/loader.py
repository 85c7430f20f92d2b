"""Loading machine YAMLs: by path or by the name of a shipped machine (``load_machine("xyzac-trt")``).

``load_machine`` checks everything a conversion would check of the machine, so that ``machines check`` and
``convert`` accept and refuse the same files: the bounded YAML reading and the typed getters of ``schema``,
every range (``interpolation.corner_deg`` in the run splitter's own range), and every
``interpolation.<name>`` mapping with keys through that interpolator's own ``validate_options``
(``_check_interpolator_options``, the one place that calls them; an empty mapping holds the defaults and
imports nothing).

Shipped machines are looked up in two places, first match wins:

1. ``machines/`` at the root of a source checkout (beside the ``cncmotion`` package, recognized by the
   ``pyproject.toml`` next to it): the canonical files, used by editable installs and from a clone;
2. ``cncmotion/machines/`` inside the installed package (package data of a non-editable install).

Every key is documented in ``machines/README.md``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import MachineError, MotionError
from ..kinematics import load_kinematics
from ..kinematics.base import JointSpec
from .machine import PROGRAM_COLUMNS, Machine
from .schema import MAX_TEXT_CHARS, Section, cut, read_gcode_options, read_yaml

# Program codes that switch tool-centre-point control, as the parser reports them (docs/architecture.md, stage gcode).
KNOWN_TCP_CODES = ("G43.4", "G43.5", "G49", "M428", "M429")
DEFAULT_PERIOD_MS = 1.0

_PACKAGE_DIR = Path(__file__).resolve().parents[1]


def machine_dirs() -> list[Path]:
    """Folders searched for shipped machines, in order."""
    dirs = []
    root = _PACKAGE_DIR.parent
    if (root / "pyproject.toml").is_file() and (root / "machines").is_dir():
        dirs.append(root / "machines")
    if (_PACKAGE_DIR / "machines").is_dir():
        dirs.append(_PACKAGE_DIR / "machines")
    return dirs


def shipped_machines() -> list[tuple[str, Path]]:
    """(name, path) of every shipped machine YAML, sorted by name (the name is the file stem)."""
    found: dict[str, Path] = {}
    for d in machine_dirs():
        for path in sorted(d.glob("*.yaml")):
            found.setdefault(path.stem, path)
    return sorted(found.items())


def resolve_machine_path(path_or_name) -> Path:
    """The file a ``--machine`` argument means: an existing path, else a shipped machine's name."""
    text = str(path_or_name)
    path = Path(text)
    if path.is_file():
        return path
    looks_like_path = path.suffix in (".yaml", ".yml") or "/" in text or "\\" in text
    if not looks_like_path:
        for name, shipped in shipped_machines():
            if name == text:
                return shipped
    names = ", ".join(name for name, _ in shipped_machines()) or "(none found)"
    if looks_like_path:
        raise MachineError(text, "", f"no such file; shipped machines: {names}")
    raise MachineError(text, "", f"no such file and no shipped machine of that name; shipped machines: {names}")


def load_machine(path_or_name) -> Machine:
    """Read, validate and build a ``Machine`` from a YAML path or a shipped machine's name."""
    path = resolve_machine_path(path_or_name)
    filename = str(path)
    top = Section(filename, read_yaml(path))
    name = top.string("name", path.stem)
    description = top.string("description", "", max_length=MAX_TEXT_CHARS, allow_empty=True)
    spec, vmax, amax, jmax, rapid_vmax = _read_joints(top.section("joints"), filename)
    kinematics = load_kinematics(top.section("kinematics"), spec)
    tcp_default, on_codes, off_codes, gcode = _read_program(top.section("program", {}), filename)
    period_s, rapid_mm_s = _read_controller(top.section("controller"))
    interpolation = _read_interpolation(top.section("interpolation", {}))
    top.finish()
    for arr in (spec.rotary, spec.pos_min, spec.pos_max, vmax, amax, jmax, rapid_vmax):
        arr.setflags(write=False)       # shared by every stage: nobody edits a machine's limits in place
    return Machine(name=name, path=filename, description=description, joint_names=spec.names,
                   program_axes=spec.program_axes, rotary=spec.rotary, pos_min=spec.pos_min, pos_max=spec.pos_max,
                   vmax=vmax, amax=amax, jmax=jmax, rapid_vmax=rapid_vmax, period_s=period_s, rapid_mm_s=rapid_mm_s,
                   tcp_on_codes=on_codes, tcp_off_codes=off_codes, tcp_default=tcp_default,
                   interpolation=interpolation, kinematics=kinematics, notes={"gcode": gcode})


def _read_joints(sec: Section, filename: str):
    names = sec.keys()
    if not names:
        raise sec.error(None, "must list the machine's joints (name: {...}) in stream order")
    axes, rotary, lo, hi, vmax, amax, jmax, rapid = [], [], [], [], [], [], [], []
    for name in names:
        if not name.isidentifier():
            raise sec.error(name, "joint names must be letters, digits and '_' (not starting with a digit)")
        j = sec.section(name)
        default_axis = name if name in PROGRAM_COLUMNS else None
        axis = j.string("program_axis", default_axis, choices=PROGRAM_COLUMNS) if default_axis else \
            j.string("program_axis", choices=PROGRAM_COLUMNS)
        if axis in axes:
            raise j.error("program_axis", f"'{axis}' is already the program axis of joint '{names[axes.index(axis)]}'")
        kind = j.string("type", "rotary" if axis in "abc" else "linear", choices=("linear", "rotary"))
        is_rot = kind == "rotary"
        if is_rot:
            unit, scale = "deg", math.pi / 180.0
            lo_v = j.number("min_deg", None, allow_none=True)
            hi_v = j.number("max_deg", None, allow_none=True)
            lo_v = -math.inf if lo_v is None else lo_v * scale
            hi_v = math.inf if hi_v is None else hi_v * scale
        else:
            unit, scale = "mm", 1.0
            lo_v = j.number("min_mm")
            hi_v = j.number("max_mm")
        if not lo_v < hi_v:
            raise j.error(f"max_{unit}", f"must be greater than min_{unit} (got min {lo_v / scale:g}, max {hi_v / scale:g})")
        v = j.positive(f"vmax_{unit}_s") * scale
        a = j.positive(f"amax_{unit}_s2") * scale
        jk = j.positive(f"jmax_{unit}_s3") * scale
        r = j.positive(f"rapid_{unit}_s", v / scale) * scale
        if r > v * (1 + 1e-12):
            raise j.error(f"rapid_{unit}_s", f"must be <= vmax_{unit}_s = {v / scale:g} (got {r / scale:g})")
        j.finish()
        axes.append(axis)
        rotary.append(is_rot)
        lo.append(lo_v)
        hi.append(hi_v)
        vmax.append(v)
        amax.append(a)
        jmax.append(jk)
        rapid.append(r)
    spec = JointSpec(filename=filename, names=tuple(names), program_axes=tuple(axes),
                     rotary=np.array(rotary, dtype=bool), pos_min=np.array(lo), pos_max=np.array(hi))
    return spec, np.array(vmax), np.array(amax), np.array(jmax), np.array(rapid)


def _read_program(sec: Section, filename: str):
    tcp_default = sec.boolean("tcp_default", False)
    gcode = read_gcode_options(sec, filename)  # (tool_table, subroutine_path, work_offsets, max_executed_lines)
    on_codes = tuple(c.upper() for c in sec.string_list("tcp_on_codes", ["G43.4", "G43.5"]))
    off_codes = tuple(c.upper() for c in sec.string_list("tcp_off_codes", ["G49"]))
    for key, codes in (("tcp_on_codes", on_codes), ("tcp_off_codes", off_codes)):
        for code in codes:
            if code not in KNOWN_TCP_CODES:
                raise sec.error(key, f"'{code}' is not a code the parser reports; allowed: {', '.join(KNOWN_TCP_CODES)}")
    both = set(on_codes) & set(off_codes)
    if both:
        raise sec.error("tcp_off_codes", f"'{sorted(both)[0]}' is also in tcp_on_codes")
    sec.finish()
    return tcp_default, on_codes, off_codes, gcode


def _read_controller(sec: Section):
    period_ms = sec.number("period_ms", DEFAULT_PERIOD_MS, min_value=0.01, max_value=1000.0)
    rapid = sec.positive("rapid_mm_s")
    sec.finish()
    return period_ms * 1e-3, rapid


def _read_interpolation(sec: Section) -> dict:
    from ..interpolate import INTERPOLATORS
    from ..blocks.segment import (CORNER_DEG_RANGE, DEFAULT_CORNER_DEG, DEFAULT_TOLERANCE_DEG,
                                  DEFAULT_TOLERANCE_MM, TOLERANCE_DEG_MAX, TOLERANCE_MM_MAX)
    low, high = CORNER_DEG_RANGE
    out = {"corner_deg": sec.number("corner_deg", DEFAULT_CORNER_DEG, min_value=low, min_inclusive=False,
                                    max_value=high),
           "tolerance_mm": sec.number("tolerance_mm", DEFAULT_TOLERANCE_MM, min_value=0.0, max_value=TOLERANCE_MM_MAX),
           "tolerance_deg": sec.number("tolerance_deg", DEFAULT_TOLERANCE_DEG, min_value=0.0,
                                       max_value=TOLERANCE_DEG_MAX)}
    for name in INTERPOLATORS:
        options = sec.mapping(name, {})
        # a section not written, or written empty ({}), holds the defaults: the registry's own, valid; only a
        # section with keys imports its interpolator to check them (a conversion loads only the one it runs)
        if options:
            _check_interpolator_options(sec, name, options)
        out[name] = options         # as written: convert merges -O options over it and validates the whole
    sec.finish()
    return out


def _check_interpolator_options(sec: Section, name: str, options: dict) -> None:
    """Validate ``interpolation.<name>`` through the registry's ``validate_interpolator_options`` (called only here).

    The whole mapping is validated first; where it fails, the first key that fails on its own (the others at
    their defaults) with the whole mapping's message is named in the key path, else the mapping (a key may be
    wrong only beside its defaults: subdivision's ``ends: double`` beside the default ``scheme: 6point``).  The interpolator's message is kept, with the
    value after its last ``got`` cut as values are (``schema.cut``).
    """
    from ..interpolate import validate_interpolator_options

    def failure(opts: dict) -> str | None:
        try:
            validate_interpolator_options(name, opts)
        except MotionError as exc:
            return str(exc)
        except (TypeError, ValueError, OverflowError) as exc:   # a validator's own gap (e.g. a ragged list)
            return f"{name} option value is not valid ({type(exc).__name__}: {cut(str(exc), 80)})"
        return None

    message = failure(options)
    if message is None:
        return
    for key, value in options.items():
        alone = failure({key: value})
        if alone is not None and alone == message:
            raise Section(sec.filename, options, sec.key_path(name)).error(key, _cut_got(alone))
    raise sec.error(name, _cut_got(message))


def _cut_got(message: str) -> str:
    """An interpolator's message on one line, with the value after its last ``got `` cut (``schema.cut``)."""
    message = " ".join(message.split())
    at = message.rfind("got ")
    if at < 0:
        return message
    value = message[at + 4:]
    closing = ")" if value.endswith(")") else ""
    value = value[: len(value) - len(closing)]
    return f"{message[:at + 4]}{cut(value)}{closing}"
