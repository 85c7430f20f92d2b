"""Where the time law's motion time goes: the same grid planned with one more of its limits at a time.

The time law (``cncmotion.timelaw.plan``) plans x = sdot^2 on a grid under, in turn, the feed and the joint
velocities, the joint accelerations, the speed caps from the path's shape (the jerk of its curvature changes,
``timelaw.curvature``) and of the corners it passes, the FIR filter's acceleration budget (the chain's jerk share
and filter length), and every limit held over the filter's reach; the filter then adds its length to
every chain, and the re-planning rounds what the measured check slows down.  This benchmark plans the grid of one
program and interpolator with each of those added in that order and prints the unfiltered motion time of each
stage (the sum of its grid interval times), the filtered time the stream takes, and the blocks that each stage
costs most, so that a change to the time law can be aimed at the stage that costs most.

Stages (each includes the ones before):

* ``va``: the feed, joint v and joint a (the centripetal share ``profile.BETA`` included): what TOPP-RA solves
  on this grid, with the planning margins;
* ``shape``: + the curvature-jerk caps (``curvature._curvature_jerk_limit``) and the passed corners' limits;
* ``budget``: + each chain's FIR budget min(amax, (1 - share) jmax M T) away from reversals of the path
  acceleration and half of it near them (``timelaw.reversal``: the marks of ``plan.fastest_fir``'s chosen
  length), and the cross-term bound;
* ``eroded``: + each point's limits held over its reach (``sampling.planned_speed``, ``reach.limit_reach``):
  the time law's own unfiltered plan;
* ``stream``: the samples of the planned stream (filtered, re-planned), as ``convert`` writes it.

Usage: ``python benchmarks/bench_time_budget.py PROGRAM [-m MACHINE] [-i INTERPOLATOR]... [--top N]
[--json FILE]``; the per-block times of every stage go to the JSON file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cncmotion.gcode import parse_file, program_options                  # noqa: E402
from cncmotion.interpolate import get_interpolator, validate_interpolator_options   # noqa: E402
from cncmotion.blocks.corners import reduced_runs                                    # noqa: E402
from cncmotion.interpolate.reduce import REDUCED_INTERPOLATORS                       # noqa: E402
from cncmotion.blocks.segment import motion_blocks, split_runs           # noqa: E402
from cncmotion.machine import load_machine                               # noqa: E402
from cncmotion.pipeline import build_measures, path_spans                # noqa: E402
from cncmotion.timelaw.grid import PLAN_MARGIN, _grid_and_chains         # noqa: E402
from cncmotion.timelaw.limits import ResourceLimits                      # noqa: E402
from cncmotion.timelaw.plan import _point_limits, _replan_until_within, exact_chains, fastest_fir   # noqa: E402
from cncmotion.timelaw.profile import bounds, interval_times, passes     # noqa: E402
from cncmotion.timelaw.sampling import _SampleBudget, fir_lengths, lay_out_chains, planned_speed   # noqa: E402

STAGES = ("va", "shape", "budget", "eroded", "stream")
NO_CROSS = 1e30             # a jerk share that makes the cross-term bound vanish


def block_times(grid, chains, x, nb):
    """(nb,) the unfiltered profile's time spent in each block (its grid intervals' times)."""
    dt = interval_times(chains.s, x, chains.end)
    return np.bincount(grid.block, weights=dt, minlength=nb)


def stages(program, machine, interpolator):
    """Per-block times (nb,) of every stage, the blocks, the chains' FIR lengths and jerk shares."""
    build = get_interpolator(interpolator)
    opts = validate_interpolator_options(interpolator, dict(machine.interpolation.get(interpolator) or {}))
    corner = float(machine.interpolation.get("corner_deg", 30.0))
    blocks = motion_blocks(program, machine)
    runs = (reduced_runs(blocks, machine, corner, interpolator) if interpolator in REDUCED_INTERPOLATORS
            else split_runs(blocks, corner, interpolator))
    spans, names = path_spans(blocks, runs)
    measures, spans = build_measures(blocks, spans, names, machine, build, opts, None)
    limits = ResourceLimits()
    grid, feeds, rest, corner_x = _grid_and_chains(measures, spans, blocks, machine, limits, program.filename)
    chains = lay_out_chains(grid, rest)
    limit, jerk_share = _point_limits(grid, chains, corner_x, machine)
    fir = fastest_fir(grid, chains, limit, fir_lengths(grid, chains, limit, jerk_share, machine,
                                                    exact_chains(blocks, rest)), machine)
    nb = blocks.n
    amax = np.broadcast_to(machine.amax * PLAN_MARGIN[1], grid.js.shape)
    out = {}
    for name, lim in (("va", grid.limit), ("shape", limit)):
        cap, up, down = bounds(grid.js, grid.jss, lim, amax)
        out[name] = block_times(grid, chains, passes(chains.s, cap, up, down, chains.start, chains.end), nb)
    no_erosion = replace(fir, taps=np.zeros_like(fir.taps))        # no reach ...
    no_erosion.budget = fir.budget                                  # ... but the filter's own budget
    derate = np.ones(grid.u.shape[0])
    out["budget"] = block_times(grid, chains, planned_speed(grid, chains, limit, no_erosion, machine, derate), nb)
    out["eroded"] = block_times(grid, chains, planned_speed(grid, chains, limit, fir, machine, derate), nb)
    budget = _SampleBudget(blocks, rest, float(machine.period_s), limits, program.filename)
    stream, rounds, _ = _replan_until_within(grid, chains, limit, fir, feeds, measures, blocks, machine,
                                             budget.check, None, program.filename)
    out["stream"] = np.bincount(stream.block, minlength=nb).astype(float) * float(machine.period_s)
    return out, blocks, rest, fir, rounds


def report(name, interpolator, out, blocks, rest, fir, rounds, top):
    print(f"\n{name}, {interpolator}: {int(rest.sum())} chains, FIR taps median {np.median(fir.taps):.0f} "
          f"(max {fir.taps.max()}), jerk share median {np.median(fir.jerk_share):.3f} (max "
          f"{fir.jerk_share.max():.3f}), {rounds} re-planning round(s)")
    before = None
    for stage in STAGES:
        total = float(out[stage].sum())
        added = f" (+{total - before:.1f})" if before is not None else ""
        print(f"  {stage:7s} {total:9.1f} s{added}")
        before = total
    for a, b in zip(STAGES[:-1], STAGES[1:]):
        cost = out[b] - out[a]
        order = np.argsort(-cost, kind="stable")[:top]
        print(f"  {a} -> {b}: most costly blocks (line: +s): " +
              ", ".join(f"{int(blocks.line[k])}: {cost[k]:+.2f}" for k in order))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program")
    ap.add_argument("-m", "--machine", default=str(ROOT / "machines" / "xyzac-trt.yaml"))
    ap.add_argument("-i", "--interpolator", action="append", choices=("linear", "biarc", "subdivision"))
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--json", metavar="FILE", help="per-block times of every stage")
    args = ap.parse_args(argv)
    machine = load_machine(args.machine)
    program = parse_file(args.program, **program_options(machine))
    result = {}
    for interpolator in args.interpolator or ["linear", "biarc", "subdivision"]:
        wall = time.perf_counter()
        out, blocks, rest, fir, rounds = stages(program, machine, interpolator)
        report(args.program, interpolator, out, blocks, rest, fir, rounds, args.top)
        print(f"  ({time.perf_counter() - wall:.1f} s wall)")
        result[interpolator] = {"line": blocks.line.tolist(), "rest_before": rest.tolist(),
                                **{k: v.tolist() for k, v in out.items()}}
    if args.json:
        Path(args.json).write_text(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
