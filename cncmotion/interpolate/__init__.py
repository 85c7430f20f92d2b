"""Interpolators: key poses of one run -> ``Path`` (see ``base``).

``INTERPOLATORS`` maps each name the CLI accepts to ``"module:function"``; the module is imported only
when that interpolator is used, so a broken or slow optional interpolator never slows the others.
Every builder has the signature ``build_<name>(keys: KeyPoses, options: dict) -> Path``.
"""

from __future__ import annotations

import importlib
from typing import Callable

from ..errors import MotionError

INTERPOLATORS = {
    "linear": "cncmotion.interpolate.linear:build_linear",
    "biarc": "cncmotion.interpolate.biarc:build_biarc",
    "subdivision": "cncmotion.interpolate.subdivision:build_subdivision",
}


def get_interpolator(name: str) -> Callable:
    """The builder function of interpolator ``name``; MotionError naming the known ones otherwise."""
    target = INTERPOLATORS.get(name)
    if target is None:
        raise MotionError(f"unknown interpolator {name!r}; expected one of {', '.join(sorted(INTERPOLATORS))}")
    module_name, attr = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise MotionError(f"interpolator {name!r} is not available: {exc}") from exc
    try:
        return getattr(module, attr)
    except AttributeError as exc:
        raise MotionError(f"interpolator {name!r}: {module_name} has no {attr}") from exc
