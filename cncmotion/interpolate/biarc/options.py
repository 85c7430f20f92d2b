"""The biarc interpolator's option schema (``OPTIONS``: default, allowed values, meaning per key) and its check."""

from __future__ import annotations

import numpy as np

from ...errors import MotionError
from ..base import BAND_FORCED, BAND_FORCED_CHOICES, Option, check_choices, merged_over_defaults

_CHOICES = {
    "tangent": ("local", "angular_velocity", "joints"),
    "tangent_magnitude": ("chord", "constant"),
    "parameterization": ("chord", "uniform"),
    "ik": ("exact", "projected"),
    "c2": ("blend", "off"),
    "band_forced": BAND_FORCED_CHOICES,
}

OPTIONS = {
    "weight": Option(1.0, "> 0", "weight w1 = w3 of every orientation arc (< 1 elliptic, 1 parabolic, > 1 hyperbolic)"),
    "weights": Option(None, "n-1 weights or n-1 pairs [w1, w3], > 0", "per key interval; overrides weight"),
    "position_weight": Option(1.0, "> 0", "weight of every tool-tip (or linear-joint) arc"),
    "tangent": Option("local", " | ".join(_CHOICES["tangent"]),
                      "key tangents: Fig. 3.3 chords, Eq. 3.4 angular velocity, or on the machine's manifold"),
    "tangent_magnitude": Option("chord", " | ".join(_CHOICES["tangent_magnitude"]),
                                "chord: estimated and limited (loop-free); constant: |T| = angular_velocity_rad_s / 2"),
    "tangent_scale": Option(1.0, "> 0", "factor on the chord magnitudes"),
    "angular_velocity_rad_s": Option(0.2, "> 0, or one [wx, wy, wz] per key (tangent: angular_velocity)",
                                     "constant: |omega| per unit u; angular_velocity: given omega (workpiece frame)"),
    "parameterization": Option("chord", " | ".join(_CHOICES["parameterization"]),
                               "knot spacing: combined chord length, or 2 per key interval (Delta = 1 per arc)"),
    "angle_scale_mm": Option(50.0, "> 0", "L of the chord metric, mm per rad of turned angle"),
    "ik": Option("exact", " | ".join(_CHOICES["ik"]),
                 "inverse kinematics: exact tool axis, or the dissertation's Eqs. 3.12-3.13 (thesis head only)"),
    "c2": Option("blend", " | ".join(_CHOICES["c2"]),
                 "blend: quintic Hermite blends over the curvature jumps within the path tolerance (C2; "
                 "none where it is 0, G61); off: the C1 biarc"),
    "c2_share": Option(0.5, "> 0 and <= 1", "share of the tip and axis tolerance a C2 blend may depart from the biarc"),
    "band_forced": BAND_FORCED,
}
DEFAULT_OPTIONS = {key: option.default for key, option in OPTIONS.items()}



def _shown(value, limit: int = 40) -> str:
    """``repr(value)`` cut to ``limit`` characters, as the machine loader cuts the values it prints."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} chars)"


def _positive(options: dict, key: str) -> float:
    value = options[key]
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MotionError(f"biarc option {key} must be a number > 0 (got {value!r})") from None
    if not np.isfinite(v) or v <= 0.0:
        raise MotionError(f"biarc option {key} must be a number > 0 (got {value!r})")
    return v


def validate_options(options: dict | None) -> dict:
    """Options merged over ``DEFAULT_OPTIONS``; unknown keys and bad values raise ``MotionError``."""
    options, merged = merged_over_defaults("biarc", options, DEFAULT_OPTIONS)
    check_choices("biarc", merged, _CHOICES)
    for key in ("weight", "position_weight", "tangent_scale", "angle_scale_mm", "c2_share"):
        merged[key] = _positive(merged, key)
    if merged["c2_share"] > 1.0:
        raise MotionError(f"biarc option c2_share must be a number > 0 and <= 1 (got {options['c2_share']!r})")
    omega = merged["angular_velocity_rad_s"]
    if isinstance(omega, (list, tuple, np.ndarray)):
        try:
            vectors = np.asarray(omega, dtype=float)
        except (TypeError, ValueError):     # a ragged list ([[1], [1, 2]]) or words among the numbers
            vectors = None
        if vectors is None or vectors.ndim != 2 or vectors.shape[1] != 3 or not np.all(np.isfinite(vectors)):
            raise MotionError("biarc option angular_velocity_rad_s must be a number > 0 or a list of "
                              f"[wx, wy, wz] vectors, one per key (got {_shown(omega)})")
    else:
        merged["angular_velocity_rad_s"] = _positive(merged, "angular_velocity_rad_s")
    return merged


def _segment_weights(options: dict, n_seg: int) -> np.ndarray:
    if options["weights"] is None:
        return np.full((n_seg, 2), options["weight"])
    try:
        w = np.asarray(options["weights"], dtype=float)
    except (TypeError, ValueError):
        raise MotionError(f"biarc option weights must be numbers (got {options['weights']!r})") from None
    if w.ndim == 1 and w.size == n_seg:
        w = np.repeat(w[:, None], 2, axis=1)
    if w.shape != (n_seg, 2):
        raise MotionError(f"biarc option weights must list {n_seg} weights or {n_seg} pairs [w1, w3], "
                          f"one per key interval (got shape {w.shape})")
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise MotionError("biarc option weights must all be > 0")
    return w
