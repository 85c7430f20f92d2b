"""The subdivision interpolator's option schema (``OPTIONS``: default, allowed values, meaning per key) and its
check."""

from __future__ import annotations

import math

import numpy as np

from ...errors import MotionError
from ...geometry.fourpoint import W_DEFAULT, check_w
from ..base import BAND_FORCED, BAND_FORCED_CHOICES, Option, check_choices, merged_over_defaults
from .schemes import SCHEMES


_CHOICES = {"scheme": SCHEMES, "ends": ("tangent", "double"), "position": ("auto", "screw", "separate"),
            "ik": ("exact", "projected"), "band_forced": BAND_FORCED_CHOICES}
MAX_LEVEL_LIMIT = 22

OPTIONS = {
    "w": Option(W_DEFAULT, "0 < w < 1/8", "shape parameter of the 4-point scheme (1/16 reproduces cubics; "
                "another value needs scheme: 4point)"),
    "ends": Option("tangent", " | ".join(_CHOICES["ends"]),
                   "tangent: ghost poses giving the end tangents (Eq. 4.5); double: end poses entered twice"),
    "start_velocity": Option(None, "[wx, wy, wz, vx, vy, vz] (ends: tangent)",
                             "angular (rad/u) and tip (mm/u) velocity at the first key; null: parabola estimate"),
    "end_velocity": Option(None, "[wx, wy, wz, vx, vy, vz] (ends: tangent)", "the same at the last key"),
    "position": Option("auto", " | ".join(_CHOICES["position"]),
                       "screw: dual quaternions; separate: tip and orientation apart; auto: separate under TCP"),
    "tol_mm": Option(1e-3, "> 0", "certified bound on the tool-tip distance to the limit motion, mm"),
    "tol_deg": Option(1e-3, "> 0", "certified bound on the orientation angle to the limit motion, deg"),
    "max_level": Option(18, f"integer 0..{MAX_LEVEL_LIMIT}", "most refinement rounds per key interval"),
    "grade": Option(2.0, ">= 1, or 0 (off)", "largest ratio of neighbouring key-interval lengths; longer blocks split"),
    "ik": Option("exact", " | ".join(_CHOICES["ik"]),
                 "inverse kinematics: exact tool axis, or the dissertation's Eqs. 3.12-3.13 (thesis head only)"),
    "scheme": Option("6point", " | ".join(SCHEMES),
                     "6point: Dubuc-Deslauriers, weights (3, -25, 150, 150, -25, 3) / 256, C2; 4point: the "
                     "dissertation's rule (Eq. 4.2), C1, with w and ends: double"),
    "band_forced": BAND_FORCED,
}
DEFAULT_OPTIONS = {key: option.default for key, option in OPTIONS.items()}


def validate_options(options: dict | None) -> dict:
    """Options merged over ``DEFAULT_OPTIONS``; unknown keys and bad values raise ``MotionError``."""
    options, merged = merged_over_defaults("subdivision", options, DEFAULT_OPTIONS)
    try:
        merged["w"] = check_w(merged["w"])
    except (TypeError, ValueError):
        raise MotionError(f"subdivision option w must be a number with 0 < w < 1/8 (got {merged['w']!r})") from None
    check_choices("subdivision", merged, _CHOICES)
    if merged["scheme"] == "6point":
        if merged["w"] != W_DEFAULT:     # (the default itself may stand in a merged option dict: it has no effect)
            raise MotionError("subdivision option w is the 4-point scheme's shape parameter: add scheme: 4point to use "
                              f"it (scheme: 6point has fixed weights; got w: {options['w']!r})")
        if merged["ends"] != "tangent":
            raise MotionError("subdivision option ends must be tangent with scheme: 6point (double ends are the "
                              f"4-point scheme's: add scheme: 4point; got ends: {merged['ends']})")
    for key in ("tol_mm", "tol_deg"):
        try:
            value = float(merged[key])
        except (TypeError, ValueError):
            raise MotionError(f"subdivision option {key} must be a number > 0 (got {merged[key]!r})") from None
        if not (math.isfinite(value) and value > 0.0):
            raise MotionError(f"subdivision option {key} must be a number > 0 (got {merged[key]!r})")
        merged[key] = value
    grade = merged["grade"]
    try:
        grade = float(grade)
    except (TypeError, ValueError):
        grade = float("nan")
    if not (grade == 0.0 or (math.isfinite(grade) and grade >= 1.0)) or isinstance(merged["grade"], bool):
        raise MotionError(f"subdivision option grade must be 0 (off) or a number >= 1 (got {merged['grade']!r})")
    merged["grade"] = grade
    level = merged["max_level"]
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= MAX_LEVEL_LIMIT:
        raise MotionError(f"subdivision option max_level must be an integer in 0..{MAX_LEVEL_LIMIT} (got {level!r})")
    for key in ("start_velocity", "end_velocity"):
        value = merged[key]
        if value is None:
            continue
        if merged["ends"] != "tangent":
            raise MotionError(f"subdivision option {key} needs ends: tangent (got ends: {merged['ends']})")
        try:
            vec = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            vec = None
        if vec is None or vec.shape != (6,) or not np.all(np.isfinite(vec)):
            raise MotionError(f"subdivision option {key} must be 6 numbers [wx, wy, wz, vx, vy, vz] "
                              f"(rad and mm per unit u; got {value!r})")
        merged[key] = vec
    return merged
