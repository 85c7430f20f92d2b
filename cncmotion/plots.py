"""The comparison figures and the HTML page of ``cncmotion compare --plot DIR / --html FILE``.

Every run is drawn against one x axis (``X_AXES``):

* ``progress`` (the default): how far along the program the run is, as the programmed path length along
  F's measure (LinuxCNC's feed rule: the X Y Z length of a block, arcs as arcs; the rotary length in deg of
  a rotary-only block), summed over the motion blocks.  A sample of block b sits at the start of b plus the
  fraction of b's travel (the run's own feed-measure travel in b) it has covered, so runs of different
  lengths and speeds meet at the same x at the same place of the program, and the programmed keys (block
  ends) sit at the same x for every run.
* ``line``: the source line, block b running from the previous motion block's line to its own.
* ``time``: seconds from the start of each run.

Figures (each written as PNG and SVG): ``joints`` (displacements, keys marked), ``cspace`` (the two rotary
joints against each other, where there are two), ``closeup`` (around the place where the runs differ most: the
largest difference between any two runs at the same progress, each joint scaled by the largest range of the
joints of its unit; with one run, where it is furthest from the keys joined joint-linearly: that joint, and
each run's difference from the first, against progress or line), ``feed``
(the programmed feed and each run's program-axis speed; below it, the time each run has lost against the
programmed feed so far, block by block) and ``derivatives_<joint>`` (velocity, acceleration and jerk as
backward differences at the period, with the machine's limits +-vmax, amax, jmax drawn).
Streams are in output units (mm, deg).  Each curve is drawn as a min/max envelope of at most ``PLOT_POINTS``
points (``envelope``: every peak survives), as its caption says; a spooled run (``compare``'s) is placed a
chunk of samples at a time and kept as such an envelope (``plot_runs``), so the figures' memory does not grow
with the run.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass

import numpy as np

from .compare import program_axis_speed
from .differences import backward_differences
from .nearest_path import nearest_path_distance
from .errors import OutputError
from .fileio import atomic_output

X_AXES = ("progress", "line", "time")

PLOT_POINTS = 4000
ENVELOPE_NOTE = (f"; each curve drawn as a min/max envelope of at most {PLOT_POINTS} points a run (every peak kept; "
                 "a long run is read a chunk at a time and kept as such an envelope)")


def _pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise OutputError("--plot needs matplotlib (pip install 'cncmotion[plot]')") from exc
    return plt


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = PLOT_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` points of (t, y) keeping each bin's min and max, in order (spikes survive)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    if n <= max_points:
        return t, y
    bins = max(1, max_points // 2)
    size = -(-n // bins)
    padded = np.concatenate((y, np.full(bins * size - n, y[-1])))
    blocks = padded.reshape(bins, size)
    base = np.arange(bins) * size
    pair = np.stack((base + blocks.argmin(axis=1), base + blocks.argmax(axis=1)), axis=1)
    idx = np.minimum(np.sort(pair, axis=1).ravel(), n - 1)
    return t[idx], y[idx]



# ------------------------------------------------------------------------------------------------
# What the figures are drawn from: the program's keys and feeds, each run against program progress
# ------------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ProgramView:
    """The program as the figures see it (nb motion blocks, nk = nb + 1 keys), output units."""

    joint_names: tuple
    units: tuple
    rotary: np.ndarray          # (nj,) bool
    limits: dict                # "v" / "a" / "j" -> (nj,) machine limits in output units per s, s^2, s^3
    key_joints: np.ndarray      # (nk, nj) programmed joints at the block ends (and the start)
    key_progress: np.ndarray    # (nk,) program progress at the keys (0 at the start)
    key_line: np.ndarray        # (nk,) source line of the keys
    width: np.ndarray           # (nb,) each block's length along F's measure (mm, deg if rotary-only)
    rotary_only: np.ndarray     # (nb,) bool
    feed: np.ndarray            # (nb,) programmed feed in mm/s (deg/s if rotary-only), NaN for rapids
    nominal_s: np.ndarray       # (nb,) the block's time at its programmed feed plus its dwell, NaN for rapids


@dataclass(frozen=True, eq=False)
class RunView:
    """One run (m samples) as the figures see it."""

    t: np.ndarray               # (m,) s from the run's start
    joints: np.ndarray          # (m, nj) output units
    block: np.ndarray           # (m,) motion block of each sample, non-decreasing
    progress: np.ndarray        # (m,) program progress (module docstring)
    line: np.ndarray            # (m,) source line position
    speed: np.ndarray           # (m,) program-axis speed, mm/s (deg/s in rotary-only blocks)
    lag_s: np.ndarray           # (m,) time lost so far against the programmed feeds (rapids count none)
    # a run placed a chunk at a time (``plot_runs.spooled_run_view``): the arrays above hold only the samples of
    # a min/max envelope; derivs[joint][order]: that joint's v, a, j envelope ({"t", "progress", "line", "d"});
    # grid: (progress values, joints there) for ``closeup_place``; dense: every sample of the close-up's stretch
    derivs: list | None = None
    grid: tuple | None = None
    dense: "RunView | None" = None
    source: tuple | None = None

    def x(self, axis: str) -> np.ndarray:
        return {"progress": self.progress, "line": self.line, "time": self.t}[axis]


def program_view(ref, machine) -> ProgramView:
    """The ProgramView of ``ref`` (a ``commands.compare.ProgramReference``) on ``machine``."""
    blocks = ref.blocks
    width = ref.width                                   # ``block_time.block_feed_lengths`` of the blocks
    feed = np.asarray(ref.feed_per_block, dtype=float)
    nominal = np.where(np.isfinite(feed) & (feed > 0), width / np.where(feed > 0, feed, 1.0), np.nan)
    g93 = (blocks.feed_mode == 93) & (blocks.motion != 0) & (blocks.feed > 0)
    nominal = np.where(g93, 60.0 / np.where(g93, blocks.feed, 1.0), nominal)      # G93: 1/F minutes
    feed = np.where(g93, width / nominal, feed)
    nominal = nominal + blocks.dwell_before_s
    scale = machine.output_scale
    line = np.asarray(blocks.line, dtype=float)
    return ProgramView(
        joint_names=tuple(machine.joint_names), units=tuple(machine.output_units),
        rotary=np.asarray(machine.rotary, dtype=bool),
        limits={"v": machine.vmax * scale, "a": machine.amax * scale, "j": machine.jmax * scale},
        key_joints=machine.joints_to_output(ref.key_joints),
        key_progress=np.concatenate(([0.0], np.cumsum(width))),
        key_line=np.concatenate((line[:1] - 1, line)),
        width=width, rotary_only=np.asarray(ref.rotary_only, dtype=bool), feed=feed, nominal_s=nominal)


def run_view(view: ProgramView, ref, machine, t: np.ndarray, joints: np.ndarray, period_s: float,
             block: np.ndarray | None = None) -> RunView:
    """A run (t (m,), joints (m, nj) internal units) placed along the program.  ``block``: its motion block
    per sample (a cncmotion trajectory's); None for a recorded stream: the nearest programmed segment of
    the tool tip, never going back."""
    kin = machine.kinematics
    t = np.asarray(t, dtype=float)
    m = t.size
    tip, _ = kin.forward(joints)
    if block is None:
        _, segment = nearest_path_distance(tip, ref.key_tip_mm, return_segment=True)
        block = ref.segment_block[segment]           # the reference's dense segments (arcs) -> motion blocks
    block = np.maximum.accumulate(np.clip(np.asarray(block, dtype=np.int64), 0, view.width.size - 1))
    tcp = ref.blocks.tcp[block]
    program_xyz = np.where(tcp[:, None], tip, joints[:, kin.linear_index])
    speed = program_axis_speed(program_xyz, np.degrees(joints[:, kin.rotary_index]), period_s,
                               view.rotary_only[block])
    step = np.concatenate(([0.0], speed[1:] * period_s)) if m else speed
    # each block's samples are one run of equal ``block``: their first index, last index and travel
    first = np.concatenate(([0], np.flatnonzero(np.diff(block)) + 1)) if m else np.zeros(0, dtype=int)
    last = np.concatenate((first[1:] - 1, [m - 1])) if m else first
    seg = np.repeat(np.arange(first.size), np.diff(np.concatenate((first, [m]))))
    travel = np.cumsum(step)
    base = np.where(first > 0, travel[np.maximum(first - 1, 0)], 0.0)
    total = travel[last] - base
    count = (last - first + 1).astype(float)
    by_index = (np.arange(m) - first[seg] + 1) / count[seg]
    moved = total[seg] > 1e-9 * np.maximum(view.width[block], 1e-9)
    frac = np.where(moved, (travel - base[seg]) / np.where(total[seg] > 0, total[seg], 1.0), by_index)
    frac = np.clip(frac, 0.0, 1.0)
    progress = view.key_progress[block] + frac * view.width[block]
    line = view.key_line[block] + frac * (view.key_line[block + 1] - view.key_line[block])
    # time lost: each feed block's time in the run minus its programmed time, spread over its samples
    spent = np.zeros(view.width.size)
    np.add.at(spent, block[first], count * period_s)
    excess = np.where(np.isfinite(view.nominal_s), spent - np.nan_to_num(view.nominal_s), 0.0)
    excess = np.where(spent > 0, excess, 0.0)
    before = np.concatenate(([0.0], np.cumsum(excess)[:-1]))
    in_block = (np.arange(m) - first[seg] + 1) * period_s
    nominal = np.where(np.isfinite(view.nominal_s), view.nominal_s, 0.0)
    lag = before[block] + np.where(np.isfinite(view.nominal_s[block]), in_block - frac * nominal[block], 0.0)
    return RunView(t=t - (t[0] if m else 0.0), joints=machine.joints_to_output(joints), block=block,
                   progress=progress, line=line, speed=speed, lag_s=lag)


# ------------------------------------------------------------------------------------------------
# The figures
# ------------------------------------------------------------------------------------------------

_STYLES = ("-", "--", "-.", ":")
_KEYS = dict(ls="none", marker="o", ms=3.5, mfc="none", mec="0.2", mew=0.8)
_KEYS_LABEL = "programmed keys (block ends)"
_LIMIT = dict(color="tab:red", lw=0.9, ls=(0, (6, 3)), alpha=0.8)
CLOSEUP_GRID = 4000
MARKED_KEYS = 300        # up to this many keys are marked in the overview figures (all in the close-up)
LIMIT_IN_VIEW = 10.0      # a limit line is drawn when within this factor of the curves' peak


def _x_label(view: ProgramView, axis: str) -> str:
    if axis == "time":
        return "t [s]"
    if axis == "line":
        return "source line"
    return f"program progress: path length along F [{_feed_unit(view)}]"


def _feed_unit(view: ProgramView, per: str = "") -> str:
    moving = view.width > 0
    if np.all(view.rotary_only[moving]):
        return "deg" + per
    if not np.any(view.rotary_only[moving]):
        return "mm" + per
    return f"mm{per}; deg{per} in rotary-only blocks"


def _key_x(view: ProgramView, run: RunView, axis: str) -> np.ndarray:
    if axis == "progress":
        return view.key_progress
    if axis == "line":
        return view.key_line
    return np.interp(view.key_progress, run.progress, run.t)


def _style(s: int) -> dict:
    return dict(color=f"C{s % 10}", ls=_STYLES[s % len(_STYLES)])


def _moving_joints(runs: dict[str, RunView], nj: int) -> list[int]:
    return [i for i in range(nj) if any(np.ptp(r.joints[:, i]) > 1e-9 for r in runs.values())] or list(range(nj))


def _on_grid(view: ProgramView, runs: dict[str, RunView], grid: np.ndarray) -> dict[str, np.ndarray]:
    """name -> (grid, nj) joints of each run at the progress values ``grid``; with one run, the keys joined
    joint-linearly along the progress as a second curve ("keys, joint-linear")."""
    nj = view.key_joints.shape[1]

    def at_grid(r: RunView) -> np.ndarray:
        if r.grid is not None and r.grid[0].shape == grid.shape and np.array_equal(r.grid[0], grid):
            return r.grid[1]                 # found a chunk at a time from every sample
        r = r.dense if r.dense is not None else r
        return np.stack([np.interp(grid, r.progress, r.joints[:, i]) for i in range(nj)], 1)
    out = {name: at_grid(r) for name, r in runs.items()}
    if len(out) < 2:
        keys = np.stack([np.interp(grid, view.key_progress, view.key_joints[:, i]) for i in range(nj)], 1)
        out = {"keys, joint-linear": keys, **out}
    return out


def closeup_grid(view: ProgramView) -> np.ndarray:
    """The progress values ``closeup_place`` compares the runs at."""
    end = float(view.key_progress[-1])
    return np.linspace(0.0, end, CLOSEUP_GRID) if end > 0 else np.zeros(1)


def closeup_place(view: ProgramView, runs: dict[str, RunView]) -> tuple[float, float, int, float]:
    """Where the runs differ most: (centre progress, half width of the close-up, joint, largest difference
    in that joint's units).  Differences are compared across joints scaled by the largest range of the
    joints of the same unit (a joint that hardly moves does not count for more); the
    close-up spans the stretch where the difference stays above a quarter of its peak, three times over."""
    grid = closeup_grid(view)
    stack = np.stack(list(_on_grid(view, runs, grid).values()))          # (curves, grid, nj)
    nj = stack.shape[2]
    span = np.ptp(np.concatenate([stack.reshape(-1, nj), view.key_joints]), axis=0)
    units = np.array(view.units)
    span = np.array([span[units == u].max() for u in units])          # one scale per unit (mm, deg)
    spread = np.ptp(stack, axis=0)                                        # (grid, nj)
    scaled = spread / np.where(span > 0, span, 1.0)
    k = int(np.argmax(scaled.max(axis=1)))
    joint = int(np.argmax(scaled[k]))
    above = scaled[:, joint] >= 0.25 * scaled[k, joint]
    lo = k
    while lo > 0 and above[lo - 1]:
        lo -= 1
    hi = k
    while hi < grid.size - 1 and above[hi + 1]:
        hi += 1
    step = grid[1] - grid[0] if grid.size > 1 else 1.0
    half = max(1.5 * (grid[hi] - grid[lo]), 10 * step, 1e-9)
    return float(grid[k]), float(half), joint, float(spread[k, joint])


def _closeup_figure(plt, view: ProgramView, runs: dict[str, RunView], x_axis: str, suffix: str, moving):
    centre, half, c, peak = closeup_place(view, runs)
    kp = view.key_progress
    grid = np.linspace(max(centre - half, 0.0), min(centre + half, kp[-1]), 800)
    curves = _on_grid(view, runs, grid)
    names = list(curves)
    to_x = (lambda p: p) if x_axis == "progress" else (lambda p: np.interp(p, kp, view.key_line))
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.2), sharex=True)
    unit = view.units[c]
    for s, name in enumerate(names):
        style = _style(s) if name in runs else dict(color="0.45", ls=":")
        axes[0].plot(to_x(grid), curves[name][:, c], lw=1.4, label=name, **style)
        if s:
            axes[1].plot(to_x(grid), curves[name][:, c] - curves[names[0]][:, c], lw=1.4,
                         label=f"{name} - {names[0]}", **style)
    inside = np.abs(kp - centre) <= half
    axes[0].plot(to_x(kp[inside]), view.key_joints[inside, c], label=_KEYS_LABEL, **_KEYS)
    for ax in axes:
        ax.axvline(float(to_x(centre)), color="0.6", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel(f"{view.joint_names[c]} [{unit}]")
    axes[1].set_ylabel(f"difference [{unit}]")
    axes[1].set_xlabel(_x_label(view, x_axis))
    line = float(np.interp(centre, kp, view.key_line))
    what = "the runs differ most" if len(runs) > 1 else "the run is furthest from its keys"
    axes[0].set_title(f"Close-up where {what}: {view.joint_names[c]} by {peak:.3g} {unit} near line {line:.0f}"
                      + suffix, fontsize=10)
    return "closeup", f"Close-up where {what}: joint {view.joint_names[c]}, {peak:.3g} {unit} apart near " \
                      f"source line {line:.0f} (progress {centre:.4g})", fig


def comparison_figures(view: ProgramView, runs: dict[str, RunView], x_axis: str = "progress", title: str = ""):
    """Yield (stem, caption, matplotlib figure) of every comparison figure (module docstring)."""
    if x_axis not in X_AXES:
        raise ValueError(f"x axis {x_axis!r}: expected one of {', '.join(X_AXES)}")
    plt = _pyplot()
    names = list(runs)
    nj = len(view.joint_names)
    suffix = f" - {title}" if title else ""
    xlabel = _x_label(view, x_axis)
    moving = _moving_joints(runs, nj)
    too_many_keys = view.key_progress.size > MARKED_KEYS

    def keys(ax, col):
        """The keys of the first run (one place for every run along the program; each run's times on a
        time axis, drawn in its colour); past ``MARKED_KEYS`` only a legend entry (they would hide the lines)."""
        if too_many_keys:
            ax.plot([], [], label=f"{view.key_progress.size} keys: too many to mark here, see the close-up",
                    **_KEYS)
            return
        for s, name in enumerate(names if x_axis == "time" else names[:1]):
            style = dict(_KEYS, mec=f"C{s % 10}") if x_axis == "time" else _KEYS
            ax.plot(_key_x(view, runs[name], x_axis), view.key_joints[:, col], label=_KEYS_LABEL if s == 0 else None,
                    **style)

    # joint displacements
    fig, axes = plt.subplots(len(moving), 1, figsize=(9, 2.0 * len(moving) + 0.8), sharex=True, squeeze=False)
    for row, i in enumerate(moving):
        ax = axes[row, 0]
        for s, name in enumerate(names):
            r = runs[name]
            ax.plot(*envelope(r.x(x_axis), r.joints[:, i]), lw=1.2, label=name, **_style(s))
        keys(ax, i)
        ax.set_ylabel(f"{view.joint_names[i]} [{view.units[i]}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title("Joint displacements" + suffix)
    yield "joints", "Joint displacements against " + xlabel.split(":")[0].split(" [")[0] + ENVELOPE_NOTE, fig

    # C-space of the two rotary joints
    rot = np.flatnonzero(view.rotary)
    if rot.size >= 2:
        i, j = rot[0], rot[1]
        fig, ax = plt.subplots(figsize=(6.5, 6))
        for s, name in enumerate(names):
            v = runs[name].joints
            step = max(1, v.shape[0] // 20000)
            ax.plot(v[::step, j], v[::step, i], lw=1.2, label=name, **_style(s))
        if too_many_keys:
            keys(ax, i)
        else:
            ax.plot(view.key_joints[:, j], view.key_joints[:, i], label=_KEYS_LABEL, **_KEYS)
        ax.set_xlabel(f"{view.joint_names[j]} [{view.units[j]}]")
        ax.set_ylabel(f"{view.joint_names[i]} [{view.units[i]}]")
        ax.set_title("C-space" + suffix)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        yield "cspace", "The rotary joints against each other (C-space)", fig

    # close-up where the runs differ most: the joint that differs most, and the difference itself
    yield _closeup_figure(plt, view, runs, "line" if x_axis == "line" else "progress", suffix, moving)

    # programmed feed and each run's feed; time lost against the programmed feed
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.2), sharex=True)
    ax = axes[0]
    for s, name in enumerate(names):
        r = runs[name]
        ax.plot(*envelope(r.x(x_axis), r.speed), lw=1.0, label=name, **_style(s))
    if x_axis != "time":
        kx = _key_x(view, runs[names[0]], x_axis)
        fx = np.repeat(kx, 2)[1:-1]
        fy = np.repeat(view.feed, 2)
        ax.plot(fx, fy, color="0.55", lw=5, alpha=0.45, solid_capstyle="butt", label="programmed F", zorder=1)
    else:
        for s, name in enumerate(names):
            r = runs[name]
            ax.plot(r.t, view.feed[r.block], color="0.55", lw=5, alpha=0.45,
                    label="programmed F (per run)" if s == 0 else None, zorder=1)
    unit = _feed_unit(view, "/s")
    ax.set_ylabel(f"feed [{unit}]" if len(unit) < 12 else f"feed\n[{unit}]", fontsize=9 if len(unit) >= 12 else None)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Feed: programmed F and each run's program-axis speed" + suffix, fontsize=10)
    ax = axes[1]
    for s, name in enumerate(names):
        r = runs[name]
        ax.plot(*envelope(r.x(x_axis), r.lag_s), lw=1.2, label=f"{name} ({r.lag_s[-1]:+.3g} s)", **_style(s))
    ax.set_ylabel("time lost against F [s]")
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="at the end", title_fontsize=8)
    yield "feed", ("Programmed feed against each run's feed, and the time lost block by block (rapids excluded)"
                   + ENVELOPE_NOTE), fig

    # velocity, acceleration, jerk per joint, with the machine's limits
    for i in moving:
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        peaks = np.zeros(3)
        for s, name in enumerate(names):
            r = runs[name]
            for row, (x, d) in enumerate(_derivatives(r, i, x_axis)):
                axes[row].plot(*envelope(x, d), lw=1.0, label=name, **_style(s))
                if d.size:
                    peaks[row] = max(peaks[row], float(np.max(np.abs(d))))
        for row, (q, p) in enumerate((("v", "/s"), ("a", "/s^2"), ("j", "/s^3"))):
            ax = axes[row]
            limit = float(view.limits[q][i])
            text = f"limit \u00b1{limit:.4g} {view.units[i]}{p}"
            if limit <= LIMIT_IN_VIEW * max(peaks[row], 1e-300):
                ax.axhline(limit, **_LIMIT)
                ax.axhline(-limit, **_LIMIT)
                ax.annotate(text, (1.0, limit), xycoords=("axes fraction", "data"), xytext=(-4, -3),
                            textcoords="offset points", ha="right", va="top", fontsize=7, color=_LIMIT["color"])
            else:                   # far off the curves: say so rather than flatten them
                ax.annotate(text + f" (off scale: {limit / peaks[row]:.0f} x the peak)", (0.99, 0.96),
                            xycoords="axes fraction", ha="right", va="top", fontsize=7, color=_LIMIT["color"])
            ax.set_ylabel(f"{q} [{view.units[i]}{p}]")
            ax.grid(alpha=0.3)
        axes[0].plot([], [], label="machine limit \u00b1vmax, amax, jmax", **_LIMIT)
        fig.subplots_adjust(top=0.9)
        fig.suptitle(f"{view.joint_names[i]}: velocity, acceleration, jerk" + suffix, y=0.985)
        fig.legend(*axes[0].get_legend_handles_labels(), fontsize=8, loc="upper center", ncol=len(names) + 1,
                   bbox_to_anchor=(0.5, 0.955), frameon=False)
        axes[-1].set_xlabel(xlabel)
        yield (f"derivatives_{view.joint_names[i]}", f"{view.joint_names[i]}: velocity, acceleration and jerk"
               + ENVELOPE_NOTE, fig)


def _derivatives(r: RunView, i: int, x_axis: str):
    """(x, value) of joint i's velocity, acceleration and jerk: backward differences of the run's samples, each
    at the sample it ends at, or a spooled run's envelopes of them (``RunView.derivs``)."""
    if r.derivs is not None:
        return [(e[x_axis if x_axis != "time" else "t"], e["d"]) for e in r.derivs[i]]
    dt = r.t[1] - r.t[0] if r.t.size > 1 else 1.0
    return [(r.x(x_axis)[row + 1:row + 1 + d.shape[0]], d[:, 0])
            for row, d in enumerate(backward_differences(r.joints[:, i:i + 1], dt))]


def render_figures(view: ProgramView, runs: dict[str, RunView], x_axis: str = "progress", title: str = ""):
    """[(stem, caption, {"png": bytes, "svg": bytes})] of every figure, rendered in memory."""
    plt = _pyplot()
    out = []
    for stem, caption, fig in comparison_figures(view, runs, x_axis, title):
        images = {}
        for ext in ("png", "svg"):
            buf = io.BytesIO()
            fig.savefig(buf, format=ext, dpi=110 if ext == "png" else None, bbox_inches="tight")
            images[ext] = buf.getvalue()
        plt.close(fig)
        out.append((stem, caption, images))
    return out


def write_figures(out_dir: str, figures) -> list[str]:
    """Write rendered figures as ``DIR/STEM.png`` and ``.svg`` (atomic outputs); returns the paths."""
    if not os.path.isdir(out_dir):
        try:
            os.makedirs(out_dir, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{out_dir}: cannot create the plot directory: {exc.strerror}") from exc
    paths = []
    for stem, _, images in figures:
        for ext in ("png", "svg"):
            p = os.path.join(out_dir, f"{stem}.{ext}")
            with atomic_output(p, "wb") as f:
                f.write(images[ext])
            paths.append(p)
    return paths


def plot_comparison(out_dir: str, view: ProgramView, runs: dict[str, RunView], x_axis: str = "progress",
                    title: str = "") -> list[str]:
    """Render every figure and write it into ``out_dir`` as PNG and SVG; returns the paths written."""
    return write_figures(out_dir, render_figures(view, runs, x_axis, title))
