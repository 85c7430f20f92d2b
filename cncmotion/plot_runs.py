"""The figures' runs from a spooled run (``stream_measures.SampleSpool``), a chunk of samples at a time, in a
bounded number of points per run (``compare --plot / --html``).

``spooled_run_view`` gives ``plots.run_view``'s ``RunView`` of a spooled cncmotion run, placed along the program
the same way (each block's travel and samples counted in a first pass over the spool), but holding only:

* for ``ENVELOPE_BINS`` runs of consecutive samples, the samples of the smallest and the largest value of every
  joint, of the program-axis speed and of the time lost (a min/max envelope: every peak survives), the first
  and last samples and every ``CSPACE_POINTS``-th (the C-space figure);
* each joint's velocity, acceleration and jerk (backward differences) as such an envelope (``RunView.derivs``);
* the joints at ``plots.closeup_place``'s grid of progress (``RunView.grid``), so the place where the runs
  differ most is found as from the whole run; ``closeup_run`` then reads every sample of that stretch again
  (``RunView.dense``) for the close-up.

About 2 * ENVELOPE_BINS * (2 nj + 2) points a run whatever its length; the figures draw each curve as the
envelope of those points.
"""

from __future__ import annotations

import numpy as np

from .compare import program_axis_speed
from .differences import backward_differences

ENVELOPE_BINS = 2000        # runs of consecutive samples whose min and max are kept (as plots.envelope's)
CSPACE_POINTS = 20000       # samples kept evenly for the C-space figure (plots: v[::m // 20000])
LEAD = 3                    # samples read before a chunk (the speed's and the derivatives' differences)


def _chunks(spool, size: int):
    """(first sample, joints, rows) of consecutive runs of ``size`` samples, each with the ``LEAD`` samples
    before it (``first`` is the global index of joints[0])."""
    for a in range(0, spool.n, size):
        lo = max(a - LEAD, 0)
        yield lo, a, spool.read("joints", lo, min(a + size, spool.n)), spool.read("rows", lo, min(a + size, spool.n))


class _Placed:
    """Per sample of a chunk: motion block (made non-decreasing over the run), tool tip, program-axis speed."""

    def __init__(self, view, ref, machine, joints, rows, period_s, running_max):
        kin = machine.kinematics
        block = np.clip(ref.block_of_rows(rows), 0, view.width.size - 1)
        self.block = np.maximum.accumulate(np.maximum(block, running_max))
        tip, _ = kin.forward(joints)
        tcp = ref.blocks.tcp[self.block]
        xyz = np.where(tcp[:, None], tip, joints[:, kin.linear_index])
        self.speed = program_axis_speed(xyz, np.degrees(joints[:, kin.rotary_index]), period_s,
                                        view.rotary_only[self.block])


def _travel(speed, k0: int, a: int, period: float, carry: float) -> np.ndarray:
    """Travel along the feed measure at the chunk's own samples, summed on from ``carry`` (as the whole run's
    cumulative sum: the step of sample k is speed_k T, 0 at the run's first sample)."""
    steps = speed[k0:] * period
    if a == 0:
        steps[0] = 0.0
    steps[0] += carry
    return np.cumsum(steps)


class _Blocks:
    """Pass 1 over a spool: each block's first and last sample and the travel before and at them, and what
    ``plots.run_view`` derives from them (samples, travel, time lost before the block)."""

    def __init__(self, view, ref, machine, spool, step: int):
        period = spool.period_s
        nb = view.width.size
        first = np.full(nb, -1, dtype=np.int64)
        last = np.full(nb, -1, dtype=np.int64)
        base, end = np.zeros(nb), np.zeros(nb)
        carry, running = 0.0, 0
        self.starts = []                 # (first sample of a chunk, travel and block before it)
        for lo, a, joints, rows in _chunks(spool, step):
            self.starts.append((a, carry, running))
            p = _Placed(view, ref, machine, joints, rows, period, running)
            travel = _travel(p.speed, a - lo, a, period, carry)
            block = p.block[a - lo:]
            idx = a + np.arange(block.size)
            starts = np.flatnonzero(np.concatenate(([True], block[1:] != block[:-1])) & (first[block] < 0))
            before = np.concatenate(([carry], travel[:-1]))
            first[block[starts]] = idx[starts]
            base[block[starts]] = np.where(idx[starts] > 0, before[starts], 0.0)
            ends = np.concatenate((block[1:] != block[:-1], [True]))
            last[block[ends]], end[block[ends]] = idx[ends], travel[ends]
            carry, running = float(travel[-1]), int(block[-1])
        self.first, self.base, self.total = first, base, end - base
        self.count = np.where(first >= 0, last - first + 1, 0).astype(float)
        spent = self.count * period
        excess = np.where(np.isfinite(view.nominal_s), spent - np.nan_to_num(view.nominal_s), 0.0)
        excess = np.where(spent > 0, excess, 0.0)
        self.lost_before = np.concatenate(([0.0], np.cumsum(excess)[:-1]))
        self.nominal = np.where(np.isfinite(view.nominal_s), view.nominal_s, 0.0)

    def place(self, view, ref, machine, period, lo, a, joints, rows, carry, running) -> dict:
        """The chunk's samples [a, ...) placed along the program as ``plots.run_view`` places them."""
        p = _Placed(view, ref, machine, joints, rows, period, running)
        k0 = a - lo
        travel = _travel(p.speed, k0, a, period, carry)
        block = p.block[k0:]
        idx = a + np.arange(block.size)
        total = self.total[block]
        moved = total > 1e-9 * np.maximum(view.width[block], 1e-9)
        by_index = (idx - self.first[block] + 1) / self.count[block]
        frac = np.where(moved, (travel - self.base[block]) / np.where(total > 0, total, 1.0), by_index)
        frac = np.clip(frac, 0.0, 1.0)
        in_block = (idx - self.first[block] + 1) * period
        finite = np.isfinite(view.nominal_s[block])
        return {"idx": idx, "block": block, "out": machine.joints_to_output(joints), "k0": k0,
                "progress": view.key_progress[block] + frac * view.width[block],
                "line": view.key_line[block] + frac * (view.key_line[block + 1] - view.key_line[block]),
                "speed": p.speed[k0:],
                "lag": self.lost_before[block] + np.where(finite, in_block - frac * self.nominal[block], 0.0),
                "carry": float(travel[-1]), "running": int(block[-1])}


def spooled_run_view(view, ref, machine, spool, grid: np.ndarray):
    """The ``RunView`` of a spooled run in bounded points (module docstring); ``grid``: the progress values of
    ``plots.closeup_place`` (``plots.closeup_grid(view)``)."""
    from .plots import RunView
    m, period = spool.n, spool.period_s
    size = max(1, -(-m // ENVELOPE_BINS))               # samples a bin
    step = size * max(1, 65536 // size)                 # chunks of whole bins
    placed = _Blocks(view, ref, machine, spool, step)
    nj = view.key_joints.shape[1]
    kept = {k: [] for k in ("idx", "out", "block", "progress", "line", "speed", "lag")}
    derivs = [[[], [], []] for _ in range(nj)]
    on_grid = np.empty((grid.size, nj))
    stride = max(1, m // CSPACE_POINTS)
    prev = None
    for (lo, a, joints, rows), (_, carry, running) in zip(_chunks(spool, step), placed.starts):
        c = placed.place(view, ref, machine, period, lo, a, joints, rows, carry, running)
        idx, out, k0 = c["idx"], c["out"], c["k0"]
        bins = (idx - a) // size
        picks = [np.flatnonzero(idx % stride == 0), [0, idx.size - 1]]
        picks += [_bin_extremes(y, bins) for y in [out[k0:, i] for i in range(nj)] + [c["speed"], c["lag"]]]
        picks = np.unique(np.concatenate(picks).astype(np.int64))
        for key in kept:
            kept[key].append((out[k0:] if key == "out" else c[key])[picks])
        for order, d in enumerate(backward_differences(out, period)):
            at = np.arange(d.shape[0]) + order + 1 + lo          # the sample each difference ends at
            mine = at >= a
            for i in range(nj):
                sel = _bin_extremes(d[mine, i], (at[mine] - a) // size)
                local = at[mine][sel] - a
                derivs[i][order].append((at[mine][sel], d[mine, i][sel], c["progress"][local], c["line"][local]))
        # the joints at the grid's progress values (np.interp over this chunk and the sample before it)
        progress = c["progress"]
        ext_p = progress if prev is None else np.concatenate(([prev[0]], progress))
        ext_j = out[k0:] if prev is None else np.vstack((prev[1], out[k0:]))
        if prev is None:
            on_grid[:] = ext_j[0]
        on_grid[grid > ext_p[-1]] = ext_j[-1]
        inside = (grid >= ext_p[0]) & (grid <= ext_p[-1])
        for i in range(nj):
            on_grid[inside, i] = np.interp(grid[inside], ext_p, ext_j[:, i])
        prev = (progress[-1], out[-1])
    run = {k: np.concatenate(v) for k, v in kept.items()}
    return RunView(t=run["idx"] * period, joints=run["out"], block=run["block"], progress=run["progress"],
                   line=run["line"], speed=run["speed"], lag_s=run["lag"],
                   derivs=[[_merge(parts, period) for parts in rows] for rows in derivs], grid=(grid, on_grid),
                   source=(spool, placed, step))


DENSE_MAX = 400_000         # samples of a close-up read at most (around the place where the runs differ most)


def closeup_run(view, ref, machine, run, lo: float, hi: float):
    """``run`` (a ``spooled_run_view``) with ``dense``: every sample whose progress lies in [lo, hi] and the one
    on each side (at most ``DENSE_MAX``, those nearest the middle), placed as ``run`` places them."""
    from dataclasses import replace
    from .plots import RunView
    spool, placed, step = run.source
    k = np.searchsorted(run.progress, [lo, hi])
    a = int(round(run.t[max(int(k[0]) - 1, 0)] / spool.period_s))
    b = int(round(run.t[min(int(k[1]), run.t.size - 1)] / spool.period_s)) + 1
    if b - a > DENSE_MAX:
        middle = (a + b) // 2
        a, b = middle - DENSE_MAX // 2, middle + DENSE_MAX // 2
    parts = {key: [] for key in ("idx", "out", "block", "progress", "line", "speed", "lag")}
    for c0, carry, running in placed.starts:
        if c0 + step <= a or c0 >= b:
            continue
        c_lo = max(c0 - LEAD, 0)
        c_hi = min(c0 + step, spool.n)
        c = placed.place(view, ref, machine, spool.period_s, c_lo, c0, spool.read("joints", c_lo, c_hi),
                         spool.read("rows", c_lo, c_hi), carry, running)
        sel = (c["idx"] >= a) & (c["idx"] < b)
        for key in parts:
            parts[key].append((c["out"][c["k0"]:] if key == "out" else c[key])[sel])
    d = {key: np.concatenate(v) for key, v in parts.items()}
    dense = RunView(t=d["idx"] * spool.period_s, joints=d["out"], block=d["block"], progress=d["progress"],
                    line=d["line"], speed=d["speed"], lag_s=d["lag"])
    return replace(run, dense=dense)


def _bin_extremes(y: np.ndarray, bins: np.ndarray) -> np.ndarray:
    """Indices of the smallest and the largest y of each bin (bins (k,) non-decreasing), first occurrences."""
    if not y.size:
        return np.zeros(0, dtype=np.int64)
    starts = np.flatnonzero(np.concatenate(([True], bins[1:] != bins[:-1])))
    out = []
    for reduce_at in (np.minimum, np.maximum):
        extreme = reduce_at.reduceat(y, starts)
        width = np.diff(np.concatenate((starts, [y.size])))
        hit = y == np.repeat(extreme, width)
        # the first hit of each bin
        first_hit = np.minimum.reduceat(np.where(hit, np.arange(y.size), y.size), starts)
        out.append(first_hit)
    return np.concatenate(out)


def _merge(parts, period: float) -> dict:
    """A derivative's kept samples of every chunk, in sample order: {"t", "progress", "line", "d"}."""
    if not parts:
        return {"t": np.zeros(0), "progress": np.zeros(0), "line": np.zeros(0), "d": np.zeros(0)}
    at, d, progress, line = (np.concatenate([p[k] for p in parts]) for k in range(4))
    order = np.argsort(at, kind="stable")
    return {"t": at[order] * period, "progress": progress[order], "line": line[order], "d": d[order]}


__all__ = ["CSPACE_POINTS", "ENVELOPE_BINS", "closeup_run", "spooled_run_view"]
