"""G2 / G3 arcs: centre from I J K or R, LinuxCNC 2.9's radius checks and tolerances, full turns from P.

``_arcs`` fills the arc centre (absolute program coordinates, mm) and the turns of every arc block, and refuses
what LinuxCNC's ``arc_data_ijk`` / ``arc_data_r`` refuse (``interp_arc.cc``): an offset along the plane normal,
both R and I J K or neither, a zero radius, a start and end radius that differ beyond the tolerance, an R too
small to reach the end, an R-form full circle, P not a whole number of turns.
"""

from __future__ import annotations

import math

import numpy as np

from ..units import MM_PER_INCH
from .word_blocks import _AXIS_LETTERS

# LinuxCNC 2.9 arc tolerances (rs274ngc_interp.hh), in program units
RADIUS_TOLERANCE = {21: 0.00005 * MM_PER_INCH, 20: 0.00005}
SPIRAL_ABS_TOLERANCE = {21: 2 * 0.01 * math.sqrt(2), 20: 2 * 0.001 * math.sqrt(2)}
SPIRAL_REL_TOLERANCE = 0.001
TINY = 1e-12

_PLANE_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
_OFFSET_LETTER = "IJK"


def _arcs(bl, ia, motion, plane, end, scale, units, arc_absolute, vals, arc_center, arc_turns,
          first_start=(0.0,) * 6):
    """Centre, radius checks and turns of the G2/G3 blocks ``ia`` (LinuxCNC's arc_data_ijk / arc_data_r);
    ``first_start``: where the first block starts (the program's origin, or the end the lines before left)."""
    start = np.tile(np.asarray(first_start, dtype=float), (len(ia), 1))
    prev = ia - 1
    start[prev >= 0] = end[prev[prev >= 0]]
    stop = end[ia]
    pl = plane[ia]
    axes = np.array([_PLANE_AXES[int(p)] for p in (17, 18, 19)])
    sel = axes[(pl.astype(np.int64) - 17)]
    a1, a2, an = sel[:, 0], sel[:, 1], sel[:, 2]
    rows = np.arange(len(ia))
    ijk = np.stack([vals["I"][ia], vals["J"][ia], vals["K"][ia]], axis=1)
    r_word = vals["R"][ia]
    off1, off2, offn = ijk[rows, a1], ijk[rows, a2], ijk[rows, an]
    bad = np.flatnonzero(~np.isnan(offn))
    if len(bad):
        j = int(bad[0])
        ch = _OFFSET_LETTER[an[j]]
        bl.fail(int(ia[j]), ch, f"{ch} word given for an arc in the G{int(pl[j])} plane",
                       f"{_OFFSET_LETTER[a1[j]]} and {_OFFSET_LETTER[a2[j]]} (or R) for a G{int(pl[j])} arc")
    has_off = ~np.isnan(off1) | ~np.isnan(off2)
    has_r = ~np.isnan(r_word)
    bad = np.flatnonzero(has_off & has_r)
    if len(bad):
        bl.fail(int(ia[bad[0]]), "R", "arc with both R and I J K", "either R or I J K, not both")
    bad = np.flatnonzero(~has_off & ~has_r)
    if len(bad):
        j = int(bad[0])
        bl.fail(int(ia[j]), "G" + _AXIS_LETTERS, "G2/G3 arc without centre (I J K) or radius (R)",
                       f"{_OFFSET_LETTER[a1[j]]}/{_OFFSET_LETTER[a2[j]]} offsets or R")
    p = vals["P"][ia]
    turns = np.where(np.isnan(p), 1.0, p)
    bad = np.flatnonzero((turns != np.rint(turns)) | (turns < 1) | (turns > 1e6))
    if len(bad):
        bl.fail(int(ia[bad[0]]), "P", f"arc turns P{turns[bad[0]]:g} "
                + ("are more than a million turns" if turns[bad[0]] > 1e6 else "is not a whole number >= 1"),
                "P1, P2, ... up to P1000000 (full turns of the arc)")
    sc = scale[ia]
    u = units[ia]
    rtol = np.where(u == 20, RADIUS_TOLERANCE[20] * MM_PER_INCH, RADIUS_TOLERANCE[21])
    s1, s2 = start[rows, a1], start[rows, a2]
    e1, e2 = stop[rows, a1], stop[rows, a2]
    c1 = np.empty(len(ia))
    c2 = np.empty(len(ia))
    # I J K form
    k = np.flatnonzero(has_off)
    if len(k):
        o1 = np.nan_to_num(off1[k]) * sc[k]
        o2 = np.nan_to_num(off2[k]) * sc[k]
        absolute = arc_absolute[ia[k]]
        c1[k] = np.where(absolute, o1, s1[k] + o1)
        c2[k] = np.where(absolute, o2, s2[k] + o2)
        r1 = np.hypot(c1[k] - s1[k], c2[k] - s2[k])
        r2 = np.hypot(c1[k] - e1[k], c2[k] - e2[k])
        bad = np.flatnonzero((r1 < rtol[k]) | (r2 < rtol[k]))
        if len(bad):
            bl.fail(int(ia[k[bad[0]]]), "IJK", "zero-radius arc (centre on the start or end point)",
                           "a centre away from the start and end points")
        spiral = np.where(u[k] == 20, SPIRAL_ABS_TOLERANCE[20] * MM_PER_INCH, SPIRAL_ABS_TOLERANCE[21])
        abs_err = np.abs(r1 - r2)
        rel_err = abs_err / np.maximum(r1, r2)
        bad = np.flatnonzero((abs_err > spiral * 100) | ((rel_err > SPIRAL_REL_TOLERANCE) & (abs_err > spiral)))
        if len(bad):
            j = bad[0]
            bl.fail(int(ia[k[j]]), "IJK", f"radius to the end of the arc {r2[j]:.4f} mm differs from the "
                           f"radius to the start {r1[j]:.4f} mm by {abs_err[j]:.4g} mm",
                           f"equal radii (within {spiral[j]:.4g} mm or {SPIRAL_REL_TOLERANCE:.1%}, LinuxCNC's "
                           "tolerance)")
    # R form
    k = np.flatnonzero(has_r)
    if len(k):
        radius = r_word[k] * sc[k]
        same = (e1[k] == s1[k]) & (e2[k] == s2[k])
        bad = np.flatnonzero(same)
        if len(bad):
            bl.fail(int(ia[k[bad[0]]]), "R", "R-form arc whose end point is its start point",
                           "I J K to program a full circle")
        abs_r = np.abs(radius)
        mid1 = (e1[k] + s1[k]) / 2
        mid2 = (e2[k] + s2[k]) / 2
        half = np.hypot(mid1 - e1[k], mid2 - e2[k])
        bad = np.flatnonzero((half - abs_r) > rtol[k])
        if len(bad):
            j = bad[0]
            bl.fail(int(ia[k[j]]), "R", f"arc radius R{r_word[k[j]]:g} is too small to reach the end "
                           f"point ({2 * half[j]:.4f} mm away)", f"|R| >= {half[j]:.4f} mm")
        with np.errstate(divide="ignore", invalid="ignore"):
            half = np.where(half / abs_r > 1 - TINY, abs_r, half)
        cw = motion[ia[k]] == 2
        sign = np.where(cw == (radius > 0), -1.0, 1.0)
        theta = np.arctan2(e2[k] - s2[k], e1[k] - s1[k]) + sign * (math.pi / 2)
        offset = abs_r * np.cos(np.arcsin(half / abs_r))
        c1[k] = mid1 + offset * np.cos(theta)
        c2[k] = mid2 + offset * np.sin(theta)
    center = np.empty((len(ia), 3))
    center[rows, a1] = c1
    center[rows, a2] = c2
    center[rows, an] = start[rows, an]
    arc_center[ia] = center
    arc_turns[ia] = turns.astype(np.int32)
