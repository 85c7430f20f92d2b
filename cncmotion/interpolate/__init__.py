"""Interpolators: the key poses of one run -> a ``Path`` (the contract of ``base``); one registry entry each.

An interpolator is one module (or package) that defines

* ``OPTIONS``: ``{key: Option(default, allowed, meaning)}``, its option schema: the defaults, the allowed values
  as the ``-O`` help and the errors print them, and what each key means;
* ``validate_options(options) -> dict``: the options merged over the defaults and checked (``MotionError``
  naming the key, the value and what is allowed);
* a builder ``build(keys: KeyPoses, options) -> Path`` (named in its entry),

and one line ``register_interpolator(Interpolator(name, module, builder, summary))`` below.  The module is
imported only when the interpolator is used or its options are read, so a slow optional interpolator never
slows the others.  The pipeline validates the options once per program (``validate_interpolator_options``)
and hands the builder the ``ValidatedOptions`` for every run; a builder given a plain dict validates it
itself (tests, scripts).  ``convert`` and ``compare`` take their choices and their ``-O`` help from here, the
machine loader the names of the ``interpolation.<name>`` sections a machine YAML may carry; a loader that
checks those sections' values calls ``validate_interpolator_options`` (one function for every interpolator).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Callable

from ..errors import MotionError
from ..registry import Registry
from .base import Option, ValidatedOptions


@dataclass(frozen=True)
class Interpolator:
    """A registry entry: the interpolator's name, the module that defines it, its builder's name there, and one
    line for the command-line help."""

    name: str
    module: str
    builder: str
    summary: str

    def load(self) -> ModuleType:
        try:
            return importlib.import_module(self.module)
        except ImportError as exc:
            raise MotionError(f"interpolator {self.name!r} is not available: {exc}") from exc

    def build_function(self) -> Callable:
        module = self.load()
        try:
            return getattr(module, self.builder)
        except AttributeError as exc:
            raise MotionError(f"interpolator {self.name!r}: {self.module} has no {self.builder}") from exc

    def options(self) -> dict[str, Option]:
        return dict(self.load().OPTIONS)


INTERPOLATORS = Registry("interpolator", MotionError, origin=lambda entry: entry.module)


def register_interpolator(entry: Interpolator) -> Interpolator:
    """Add ``entry`` under its name (a name registered twice is an error: one module per interpolator)."""
    return INTERPOLATORS.register(entry)


register_interpolator(Interpolator("linear", "cncmotion.interpolate.linear", "build_linear",
                                   "each block on its own in program axis space, as a classic controller"))
register_interpolator(Interpolator("biarc", "cncmotion.interpolate.biarc", "build_biarc",
                                   "quaternion biarcs (ch. 3), C2-blended within the tolerance under G64"))
register_interpolator(Interpolator("subdivision", "cncmotion.interpolate.subdivision", "build_subdivision",
                                   "4-point (C1, ch. 4) or 6-point (C2) dual-quaternion subdivision, certified"))


def interpolator(name: str) -> Interpolator:
    """The registry entry of ``name``; ``MotionError`` naming the known ones otherwise."""
    return INTERPOLATORS.entry(name)


def get_interpolator(name: str) -> Callable:
    """The builder function of interpolator ``name``; MotionError naming the known ones otherwise."""
    return interpolator(name).build_function()


def validate_interpolator_options(name: str, options: dict | None) -> ValidatedOptions:
    """``options`` of interpolator ``name`` merged over its defaults and checked once (``MotionError`` naming the
    key and what is allowed), marked as validated so that its builder does not check them again per run."""
    if isinstance(options, ValidatedOptions) and options.interpolator == name:
        return options
    checked = interpolator(name).load().validate_options(dict(options or {}))
    return ValidatedOptions(name, checked)


def option_help(names=None) -> str:
    """Text of every option of the named interpolators (default: all): ``name.key  allowed (default d): meaning``,
    what ``-O`` accepts."""
    lines = []
    for name in (names or INTERPOLATORS.names()):
        entry = interpolator(name)
        opts = entry.options()
        lines.append(f"{name}: {entry.summary}" + ("" if opts else " (no options)"))
        for key, opt in opts.items():
            lines.append(f"  {name}.{key}  {opt.allowed} (default {opt.default!r}): {opt.meaning}")
    return "\n".join(lines)


__all__ = ["INTERPOLATORS", "Interpolator", "Option", "ValidatedOptions", "get_interpolator", "interpolator",
           "option_help", "register_interpolator", "validate_interpolator_options"]
