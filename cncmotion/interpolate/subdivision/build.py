"""Building the subdivision motion of a run (``build_subdivision``), the same machinery for any point set
(``fourpoint_curve``), and the tip's distance from the programmed blocks (trap 6).
"""

from __future__ import annotations

import numpy as np

from ...errors import MotionError
from ...geometry.fourpoint import W_DEFAULT, check_w
from ..base import KeyPoses, Path, checked_options
from .curve import HermiteCurve
from .grading import grade_counts, graded_keys, interval_lengths
from .options import _CHOICES, validate_options
from .path import SubdivisionPath
from .polygon import _tangent_from_velocity, extended_polygon, key_points, uneven_end_tangents
from .refine import _pose_bounds, _refine_spans
from .schemes import make_scheme


def build_subdivision(keys: KeyPoses, options: dict | None = None) -> SubdivisionPath:
    """The subdivision motion (4-point or 6-point scheme) through the key poses of one run (module docstring)."""
    opts = checked_options(options, "subdivision", validate_options)
    n = keys.n
    if n < 2:
        raise MotionError(f"subdivision needs at least 2 key poses (got {n})")
    tip = np.asarray(keys.tip_mm, dtype=float)
    quat = np.asarray(keys.quat, dtype=float)
    if tip.shape != (n, 3) or quat.shape != (n, 4):
        raise MotionError(f"subdivision key poses must be tip_mm (n, 3) and quat (n, 4) (got {tip.shape}, {quat.shape})")
    if not (np.all(np.isfinite(tip)) and np.all(np.isfinite(quat))):
        raise MotionError("subdivision key poses must be finite")
    if np.any(np.abs(np.linalg.norm(quat, axis=-1) - 1.0) > 1e-6):
        raise MotionError("subdivision key quaternions must be unit")
    counts = grade_counts(keys, opts["grade"])
    knots = np.concatenate(([0.0], np.cumsum(counts))).astype(float)
    if np.any(counts > 1):
        keys = graded_keys(keys, counts)
        n = keys.n
        tip = np.asarray(keys.tip_mm, dtype=float)
    if opts["position"] == "auto":
        opts["position"] = "separate" if keys.tcp else "screw"
    position = opts["position"]
    points = key_points(keys, position)
    # where grading could not even out an end interval (a block far shorter than its neighbour's 256 parts),
    # the chord-length end tangent; grade 0 is the dissertation's scheme on the keys, its parabola ends included
    start_tangent, end_tangent = (uneven_end_tangents(points, interval_lengths(keys))
                                  if opts["ends"] == "tangent" and opts["grade"] > 0 else (None, None))
    if opts["start_velocity"] is not None:
        start_tangent = _tangent_from_velocity(points[0], opts["start_velocity"], position)
    if opts["end_velocity"] is not None:
        end_tangent = _tangent_from_velocity(points[-1], opts["end_velocity"], position)
    scheme = make_scheme(opts["scheme"], opts["w"])
    ext = extended_polygon(points, opts["w"], opts["ends"], start_tangent, end_tangent, scheme.name)
    frames = tip[:-1].copy() if position == "screw" else None
    parts = (slice(0, 4), slice(4, 8)) if position == "screw" else (slice(0, 3), slice(3, 7))
    tol_mm, tol_deg = opts["tol_mm"], opts["tol_deg"]

    def accept(bounds):
        mm, deg = _pose_bounds(bounds, position)
        return (mm <= tol_mm) & (deg <= tol_deg), (mm, deg)

    spans = _refine_spans(ext, n, scheme, opts["ends"] == "double", int(opts["max_level"]), frames, parts, accept,
                          (" mm", " deg"))
    return SubdivisionPath(keys, opts, spans, frames, knots)


def fourpoint_curve(points, w: float = W_DEFAULT, ends: str = "tangent", tol: float = 1e-9,
                    start_tangent=None, end_tangent=None, max_level: int = 18) -> HermiteCurve:
    """The 4-point limit curve of arbitrary points (n, C), evaluable at any u in [0, n-1] within ``tol``
    (``subdivision_curve`` with ``scheme="4point"``)."""
    return subdivision_curve(points, "4point", w, ends, tol, start_tangent, end_tangent, max_level)


def subdivision_curve(points, scheme: str = "6point", w: float = W_DEFAULT, ends: str = "tangent", tol: float = 1e-9,
                      start_tangent=None, end_tangent=None, max_level: int = 18) -> HermiteCurve:
    """The limit curve of the 4-point or 6-point scheme through arbitrary points (n, C), evaluable at any u in
    [0, n-1] within ``tol``.

    Component-wise, homogeneous, no normalization: the machinery of ``build_subdivision`` for any
    point set (R^3 points, quaternions, dual quaternions, planar quaternions).  ``tol`` bounds the
    Euclidean distance to the limit curve (the component bound e of the module docstring);
    ``start_tangent`` / ``end_tangent`` are dP/du at the ends (``tangent`` ends only); ``w`` and ``double``
    ends are the 4-point scheme's.
    """
    sch = make_scheme(scheme, check_w(w))
    if ends not in _CHOICES["ends"]:
        raise MotionError(f"ends must be one of {', '.join(_CHOICES['ends'])} (got {ends!r})")
    if ends == "double" and (start_tangent is not None or end_tangent is not None):
        raise MotionError("end tangents need ends='tangent'")
    if ends == "double" and sch.six:
        raise MotionError("double ends are the 4-point scheme's; the 6-point scheme needs ends='tangent'")
    if not (float(tol) > 0.0):
        raise MotionError(f"tol must be > 0 (got {tol!r})")
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[0] < 2 or not np.all(np.isfinite(p)):
        raise MotionError(f"subdivision_curve needs finite points of shape (n >= 2, C) (got {p.shape})")
    ext = extended_polygon(p, sch.w, ends, start_tangent, end_tangent, sch.name)

    def accept(bounds):
        e = bounds[0][0]
        return e <= tol, (e,)

    spans = _refine_spans(ext, p.shape[0], sch, ends == "double", int(max_level), None, (slice(0, p.shape[1]),),
                          accept)
    return HermiteCurve(spans)


def tip_deviation_from_polyline(path: Path, keys: KeyPoses, n: int = 32) -> tuple[float, float]:
    """(max, rms) distance in mm of the path's tool tip from the programmed straight blocks.

    On key interval i (u in [knots[i], knots[i+1]]) the tip is compared with the programmed segment
    from keys.tip_mm[i] to keys.tip_mm[i+1]: the straight line a program's G1 block means (DESIGN.md
    trap 6).  ``n`` samples per interval, uniform in u, both ends included; works for any ``Path``.
    """
    if int(n) < 2:
        raise MotionError(f"tip_deviation_from_polyline needs n >= 2 samples per interval (got {n!r})")
    knots = np.asarray(path.knots, dtype=float)
    s = np.linspace(0.0, 1.0, int(n))
    u = knots[:-1, None] + s[None, :] * np.diff(knots)[:, None]
    tip = path(u.ravel()).tip_mm.reshape(u.shape + (3,))
    key = np.asarray(keys.tip_mm, dtype=float)
    a = key[:-1, None, :]
    d = (key[1:] - key[:-1])[:, None, :]
    dd = np.sum(d * d, axis=-1)
    t = np.clip(np.sum((tip - a) * d, axis=-1) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(tip - (a + t[..., None] * d), axis=-1)
    return float(dist.max()), float(np.sqrt(np.mean(dist * dist)))
