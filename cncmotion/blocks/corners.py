"""Corners a smooth interpolator passes: runs not cut where the turn is one of tiny blocks within the path tolerance.

CAM posts round their coordinates, so a tiny block's own direction is mostly rounding and the run-splitting
corner rule (``segment.split_runs``) would cut the run at it.  ``passable_corners`` finds the junctions whose
directions taken over the band (``interpolate.reduce.BAND_FACTOR`` tolerances of path length) turn by less than
the corner angle; ``reduced_runs`` does not cut there, so that the smooth interpolators (``interpolate.reduce``)
see the whole stretch, unless the run's own key reduction keeps the junction's key.
"""

from __future__ import annotations

import numpy as np

from ..interpolate.base import MEASURE_XYZ
from ..interpolate.reduce import (BAND_FACTOR, MAX_ROUNDS, REDUCED_INTERPOLATORS, TOLERANCE_SHARE, band_turns,
                                  kept_keys, segment_distance)
from .segment import run_keys, split_runs


def passable_corners(blocks, corner_deg: float) -> np.ndarray:
    """(nb,) bool: junctions before each block that a smooth interpolator need not treat as a corner, because
    the turn is made by blocks within the path tolerance: the directions into and out of the junction taken
    over the band (from the last key at least ``BAND_FACTOR`` tolerances of polyline length before it, to the
    first one that far after it) turn by less than ``corner_deg``, and the junction lies within
    ``TOLERANCE_SHARE`` of the tolerance from the chord between those two keys (a 0.02 mm jog between two
    corners is a real one).  Only between G1 blocks of the X Y Z
    measure, both with a tip and an axis tolerance above 0; where both blocks are longer than the band these
    are the blocks' own chords, the corner rule as it was.  CAM output rounds the coordinates of its tiny
    blocks, so their own directions are mostly rounding: without this every one would cut the run (a stop)."""
    nb = blocks.n
    out = np.zeros(nb, dtype=bool)
    if nb < 2:
        return out
    key = np.vstack((blocks.start[:1, :3], blocks.end[:, :3]))              # key k: start of block k
    k = np.arange(1, nb)
    tol = np.minimum(blocks.tolerance_mm[k - 1], blocks.tolerance_mm[k])
    band = np.zeros(nb + 1)
    band[k] = BAND_FACTOR * tol
    turn, before, after = band_turns(key, band, with_ends=True)
    off_chord = segment_distance(key[k], key[before[k]], key[after[k]])
    eligible = ((blocks.motion[k - 1] == 1) & (blocks.motion[k] == 1) & (blocks.measure[k - 1] == MEASURE_XYZ)
                & (blocks.measure[k] == MEASURE_XYZ) & (blocks.tcp[k - 1] == blocks.tcp[k])
                & (np.minimum(blocks.tolerance_mm[k - 1], blocks.tolerance_mm[k]) > 0)
                & (np.minimum(blocks.tolerance_deg[k - 1], blocks.tolerance_deg[k]) > 0))
    out[1:] = eligible & (turn[k] < np.radians(corner_deg)) & (off_chord <= TOLERANCE_SHARE * tol)
    return out


def reduced_runs(blocks, machine, corner_deg: float, interpolator: str):
    """``segment.split_runs`` with the junctions of ``passable_corners`` not cut, except where a run's own
    Douglas-Peucker (``kept_keys``) keeps the junction's key: a key the smooth curve passes through is a corner
    again (its blocks turn by more than the corner angle; passed at speed it is a kink), and the run is cut
    there as before.  Repeated (at most ``MAX_ROUNDS`` times) until no run keeps such a key."""
    passable = passable_corners(blocks, corner_deg)
    for _ in range(MAX_ROUNDS):
        runs = split_runs(blocks, corner_deg, interpolator, passable)
        changed = False
        for f, s, name in zip(runs.first.tolist(), runs.stop.tolist(), runs.interpolator):
            if name not in REDUCED_INTERPOLATORS or not passable[f + 1:s].any():
                continue
            kept = kept_keys(run_keys(blocks, machine, f, s))
            junction = f + 1 + np.flatnonzero(passable[f + 1:s] & kept[1:-1])
            if junction.size:
                passable[junction] = False
                changed = True
        if not changed:
            return runs
    return split_runs(blocks, corner_deg, interpolator, passable)


__all__ = ["passable_corners", "reduced_runs"]
