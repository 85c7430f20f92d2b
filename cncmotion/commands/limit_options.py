"""``--max-samples``, ``--max-grid-points``, ``--max-motion-hours``: the resource limits of ``convert`` and
``compare`` on the command line (``cncmotion.timelaw.limits``; the README's "Limits")."""

from __future__ import annotations

import functools

import click

from ..timelaw.limits import DEFAULT_MAX_GRID_POINTS, DEFAULT_MAX_MOTION_HOURS, DEFAULT_MAX_SAMPLES, ResourceLimits


def resource_limit_options(command):
    """Add the three options to a click command; it receives them as one ``limits`` (``ResourceLimits``)."""
    @click.option("--max-samples", type=click.IntRange(min=1), default=DEFAULT_MAX_SAMPLES, show_default=True,
                  help="Refuse a motion of more samples (the planner's memory grows with them).")
    @click.option("--max-grid-points", type=click.IntRange(min=1), default=DEFAULT_MAX_GRID_POINTS,
                  show_default=True, help="Refuse a program whose time-law grid would have more points.")
    @click.option("--max-motion-hours", type=click.FloatRange(min=0, min_open=True, max=1e6),
                  default=DEFAULT_MAX_MOTION_HOURS, show_default=True,
                  help="Refuse a motion (dwells included) lasting longer.")
    @functools.wraps(command)
    def wrapper(*args, max_samples, max_grid_points, max_motion_hours, **kwargs):
        limits = ResourceLimits(max_samples=max_samples, max_grid_points=max_grid_points,
                                max_motion_hours=max_motion_hours)
        return command(*args, limits=limits, **kwargs)
    return wrapper
