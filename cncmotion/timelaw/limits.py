"""Resource limits of a conversion: the samples, grid points and hours of motion a program may ask for.

Every stage that allocates in proportion to the motion knows, before it allocates, how much it will make, and
refuses with ``ResourceLimitError`` naming the program's line where a limit would be passed:

* before any path is built, a lower bound of the motion's duration from the program's own quantities
  (``check_duration_bound``): every feed move takes at least its straight distance in its feed measure over
  its feed (the time law never exceeds a feed by more than ``timelaw.TOLERANCE``), a G93 block at least 1/F
  minutes, a rapid over X Y Z at least its distance over the rapid rate, and a dwell its P seconds.  The hours
  and the samples at the period that this bound already passes are refused at once (``X1e8 F1000``,
  ``G4 P1e300``, ``F0.0001``);
* the time-law grid (``check_grid``), whose points per block are fixed before it is built (at most
  ``timelaw.grid.MAX_INTERVALS`` intervals per block, whatever the block's length or feed);
* the samples of the planned profile (``check_samples``): the chains' durations are computed from the grid
  before the samples are counted in integers and allocated, in every re-planning round, with the dwells'
  held samples.

The limits and their defaults (``ResourceLimits``) are documented in the README ("Limits"); ``convert`` and
``compare`` override them with ``--max-samples``, ``--max-grid-points`` and ``--max-motion-hours``.  The
samples limit is what bounds a conversion's memory (a few hundred bytes per sample while planning, see the
README), the grid limit the planner's memory per block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ResourceLimitError, located

TOLERANCE = 2e-3            # a stream passes when every measured ratio to its limit is <= 1 + TOLERANCE
DEFAULT_MAX_SAMPLES = 20_000_000        # 5.6 h of motion at a 1 ms period
DEFAULT_MAX_GRID_POINTS = 20_000_000
DEFAULT_MAX_MOTION_HOURS = 24.0


@dataclass(frozen=True)
class ResourceLimits:
    """What one conversion may ask for (module docstring); each limit a positive number."""

    max_samples: int = DEFAULT_MAX_SAMPLES
    max_grid_points: int = DEFAULT_MAX_GRID_POINTS
    max_motion_hours: float = DEFAULT_MAX_MOTION_HOURS

    def __post_init__(self):
        for name in ("max_samples", "max_grid_points", "max_motion_hours"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number (got {value!r})")

    @property
    def max_motion_s(self) -> float:
        return 3600.0 * float(self.max_motion_hours)


def motion_lower_bound_s(blocks, machine) -> np.ndarray:
    """Seconds (nb,) that each motion block takes at least (module docstring); inf where the distance is."""
    from ..interpolate.base import MEASURE_ROTARY

    with np.errstate(over="ignore", invalid="ignore"):
        xyz = np.linalg.norm(blocks.end[:, :3] - blocks.start[:, :3], axis=1)
        rot = np.linalg.norm(blocks.end[:, 3:] - blocks.start[:, 3:], axis=1)
    rotary = blocks.measure == MEASURE_ROTARY
    chord = np.where(rotary, rot, xyz)
    feed = blocks.feed / 60.0
    rapid = blocks.motion == 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(rapid, np.where(rotary, 0.0, chord / machine.rapid_mm_s), chord / feed)
        t = np.where(~rapid & (blocks.feed_mode == 93), 60.0 / blocks.feed, t) / (1.0 + TOLERANCE)
    return np.nan_to_num(t, nan=np.inf)


def check_duration_bound(program, blocks, machine, limits: ResourceLimits, first_row: int = 0,
                         before_s: float = 0.0) -> float:
    """Refuse a program whose motion, by ``motion_lower_bound_s`` and its dwells, already passes the hours or the
    samples limit, naming the line where the running total passes it; returns the running total.  A program read
    a chunk of rows at a time: ``program`` the chunk's rows (numbered from ``first_row`` in ``blocks.row``) and
    ``before_s`` the total of the rows before (the same running sum, added in the same order)."""
    seconds = np.concatenate(([float(before_s)], np.asarray(program.dwell_s, dtype=float)))
    seconds[blocks.row - first_row + 1] += motion_lower_bound_s(blocks, machine)
    with np.errstate(over="ignore", invalid="ignore"):
        running = np.cumsum(seconds)
        total = np.nan_to_num(running[1:], nan=np.inf)
    T = float(machine.period_s)
    over_hours = np.flatnonzero(total > limits.max_motion_s)
    over_samples = np.flatnonzero(total / T > limits.max_samples)
    if not (over_hours.size or over_samples.size):
        return float(running[-1])
    hours_first = over_hours.size and (not over_samples.size or over_hours[0] <= over_samples[0])
    row = int(over_hours[0] if hours_first else over_samples[0])
    line = int(program.line[row])
    if hours_first:
        raise ResourceLimitError(located(
            program.filename, line, f"the motion up to this line lasts at least {_hours(total[row])} (its "
            f"distances, feeds and dwells), more than the limit of {limits.max_motion_hours:g} h",
            "a shorter motion, or a larger --max-motion-hours"))
    raise ResourceLimitError(located(
        program.filename, line, f"the motion up to this line needs at least {_count(total[row] / T)} samples "
        f"at the {1000 * T:g} ms period (its distances, feeds and dwells), more than the limit of "
        f"{limits.max_samples}", "a shorter motion, or a larger --max-samples"))


def check_grid(points_per_block: np.ndarray, blocks, limits: ResourceLimits, filename: str) -> None:
    """Refuse a time-law grid of more than ``max_grid_points`` points (counted per block before it is built)."""
    total = np.cumsum(np.asarray(points_per_block, dtype=np.float64))
    over = np.flatnonzero(total > limits.max_grid_points)
    if over.size:
        b = int(over[0])
        raise ResourceLimitError(located(
            filename, int(blocks.line[b]), f"the time-law grid passes the limit of {limits.max_grid_points} "
            f"points at this line ({_count(total[-1])} points in all)", "fewer or shorter blocks, or a larger "
            "--max-grid-points"))


def check_samples(seconds_per_chain: np.ndarray, samples_per_chain: np.ndarray, chain_line: np.ndarray, period_s,
                  limits: ResourceLimits, filename: str) -> None:
    """Refuse a planned profile whose chains (in program order, ``chain_line`` the line each starts at) last more
    than ``max_motion_hours`` or make more than ``max_samples`` samples; both in float, so a duration of 1e300 s
    or inf is refused, not counted in integers."""
    with np.errstate(over="ignore", invalid="ignore"):
        seconds = np.nan_to_num(np.cumsum(np.asarray(seconds_per_chain, dtype=float)), nan=np.inf)
        samples = np.nan_to_num(np.cumsum(np.asarray(samples_per_chain, dtype=float)), nan=np.inf)
    over_hours = np.flatnonzero(seconds > limits.max_motion_s)
    over_samples = np.flatnonzero(samples > limits.max_samples)
    if over_hours.size and (not over_samples.size or over_hours[0] <= over_samples[0]):
        c = int(over_hours[0])
        raise ResourceLimitError(located(
            filename, int(chain_line[c]), f"the planned motion up to the stretch from this line lasts "
            f"{_hours(seconds[c])}, more than the limit of {limits.max_motion_hours:g} h",
            "a shorter motion, or a larger --max-motion-hours"))
    if over_samples.size:
        c = int(over_samples[0])
        raise ResourceLimitError(located(
            filename, int(chain_line[c]), f"the planned motion up to the stretch from this line needs "
            f"{_count(samples[c])} samples at the {1000 * float(period_s):g} ms period, more than the limit of "
            f"{limits.max_samples}", "a shorter motion, or a larger --max-samples"))


def _hours(seconds: float) -> str:
    return f"{seconds / 3600.0:.3g} h" if np.isfinite(seconds) else "forever"


def _count(n: float) -> str:
    return f"{n:.0f}" if n < 1e15 else (f"{n:.3g}" if np.isfinite(n) else "infinitely many")


__all__ = ["ResourceLimits", "DEFAULT_MAX_SAMPLES", "DEFAULT_MAX_GRID_POINTS", "DEFAULT_MAX_MOTION_HOURS",
           "motion_lower_bound_s", "check_duration_bound", "check_grid", "check_samples"]
