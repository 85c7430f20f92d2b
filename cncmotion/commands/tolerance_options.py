"""The path-tolerance options shared by ``convert`` and ``compare``: the machine's default tolerances, overridden.

The program's own G64 P still holds where it gives one, and G61 / G61.1 still mean the exact path
(``blocks.segment.path_tolerances``); these options replace only the machine YAML's
``interpolation.tolerance_mm`` / ``tolerance_deg``, which hold under G64 without P.
"""

from __future__ import annotations

import dataclasses
import functools

import click

from ..blocks.segment import TOLERANCE_DEG_MAX, TOLERANCE_MM_MAX


def tolerance_options(command):
    """Add ``--tolerance`` and ``--tolerance-deg``; the command receives ``tolerance`` = (mm or None, deg or None)."""
    @click.option("--tolerance", "tolerance_mm", type=click.FloatRange(0, TOLERANCE_MM_MAX), default=None,
                  help="Tool-tip path tolerance in mm under G64 without P (default: the machine's "
                       "interpolation.tolerance_mm); 0 runs the exact path.")
    @click.option("--tolerance-deg", type=click.FloatRange(0, TOLERANCE_DEG_MAX), default=None,
                  help="Tool-axis path tolerance in degrees under G64 (default: the machine's "
                       "interpolation.tolerance_deg).")
    @functools.wraps(command)
    def wrapper(*args, tolerance_mm, tolerance_deg, **kwargs):
        return command(*args, tolerance=(tolerance_mm, tolerance_deg), **kwargs)
    return wrapper


def with_tolerances(machine, tolerance):
    """``machine`` with the defaults of ``tolerance`` = (mm, deg) (None keeps the machine's own) in its
    ``interpolation`` mapping."""
    mm, deg = tolerance
    if mm is None and deg is None:
        return machine
    interpolation = dict(machine.interpolation)
    if mm is not None:
        interpolation["tolerance_mm"] = float(mm)
    if deg is not None:
        interpolation["tolerance_deg"] = float(deg)
    return dataclasses.replace(machine, interpolation=interpolation)
