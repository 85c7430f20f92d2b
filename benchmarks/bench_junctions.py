"""Where the linear motion's time goes against TOPP-RA's, by junction, and a jerk-limited lower bound (issue 13).

Reads the JSON that ``bench_optimality.py --per-block --json FILE`` writes (each block's time in cncmotion's motion
and in TOPP-RA's), plans the program again with the same interpolator and prints:

* junctions by what they are: ``blended`` (a corner blend or a merged blend of tiny blocks passes it), ``passed``
  (at speed without a blend: tangent), or, where the stream rests (``bench_optimality.stream_rests``), why the
  path stops there: ``program rest`` (dwell, M-code, tool change...), ``G0``, ``arc``, ``feed mode/measure``,
  ``rotary-only``, ``sharp`` (the X Y Z direction turns by more than ``linear_blend.MAX_TURN_DEG``), ``length
  ratio`` (lengths differing more than ``MAX_LENGTH_RATIO`` that no merged or lopsided blend took), ``blend
  refused`` (the tolerance shrank the blend away); with each one's count and its share of the excess time over
  TOPP-RA: a block's excess, half to each of its two junctions;
* rest-to-rest chains by their number of blocks, with cncmotion's and TOPP-RA's time;
* the jerk-limited lower bound: a one-block chain without rotary motion is a straight line in joint space, so its
  shortest rest-to-rest time within the path's v, a and jerk limits (the joints' limits over the joints' share
  of the direction, and the feed) is the symmetric 7-segment profile's (``seven_segment_time``); with those
  chains at that time (or TOPP-RA's, if larger) and every other chain at TOPP-RA's, the sum bounds from below
  any jerk-limited motion that rests where this one does.  Printed with cncmotion's time over it, and the
  one-block chains by length: cncmotion's time over the 7-segment time, how close the time law is to the
  jerk-limited optimum on short rest-to-rest moves.

Usage::

    python benchmarks/bench_optimality.py --program boat -i linear --per-block --json boat.json
    python benchmarks/bench_junctions.py boat.json [--program boat] [-i linear]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_optimality as bo  # noqa: E402
from cncmotion.blocks.segment import motion_blocks  # noqa: E402
from cncmotion.gcode import parse_file, parse_text  # noqa: E402
from cncmotion.interpolate import linear_blend  # noqa: E402
from cncmotion.interpolate.base import MEASURE_ROTARY  # noqa: E402
from cncmotion.machine import load_machine  # noqa: E402
from cncmotion.pipeline import plan_motion  # noqa: E402

LENGTH_BINS_MM = (0.0, 0.05, 1.0, 3.0, 10.0, math.inf)
CHAIN_BINS = ((1, 1), (2, 2), (3, 5), (6, 20), (21, None))


def seven_segment_time(length: float, v: float, a: float, j: float) -> float:
    """The shortest rest-to-rest time over ``length`` with |velocity| <= v, |acceleration| <= a, |jerk| <= j: speed
    up to a peak and down again (each phase 2 sqrt(peak / j) long, or peak / a + a / j once the acceleration
    reaches a; average speed peak / 2), cruising at v in between when the distance allows it."""
    def phase(peak):
        return 2.0 * math.sqrt(peak / j) if peak * j <= a * a else peak / a + a / j

    if v * phase(v) <= length:
        return 2.0 * phase(v) + (length - v * phase(v)) / v
    lo, hi = 0.0, v
    for _ in range(200):            # the distance peak * phase(peak) grows with the peak
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mid * phase(mid) <= length else (lo, mid)
    return 2.0 * phase(lo)


def junction_kinds(traj, blocks, machine) -> tuple[np.ndarray, np.ndarray]:
    """(nb,) what the junction before each block is (module docstring) and (nb,) whether the stream rests there."""
    nb = blocks.n
    rest = bo.stream_rests(traj, blocks, machine)
    blended = np.zeros(nb, dtype=bool)
    for path, (first, _) in zip(traj.paths, bo.path_spans(traj.paths, nb)):
        bl = getattr(path, "blends", None)
        for i in range(bl.n if bl is not None else 0):
            blended[first + bl.key[i]:first + bl.key[i] + bl.inner[i] + 1] = True
    delta = blocks.end - blocks.start
    xyz = np.linalg.norm(delta[:, :3], axis=1)
    kind = np.full(nb, "passed", dtype=object)
    kind[0] = "start"
    for k in range(1, nb):
        a, b = k - 1, k
        if blended[k] or not rest[k]:
            kind[k] = "blended" if blended[k] else "passed"
        elif blocks.rest_before[k]:
            kind[k] = "program rest"
        elif blocks.motion[a] == 0 or blocks.motion[b] == 0:
            kind[k] = "G0"
        elif blocks.motion[a] != 1 or blocks.motion[b] != 1:
            kind[k] = "arc"
        elif blocks.feed_mode[a] != blocks.feed_mode[b] or blocks.measure[a] != blocks.measure[b]:
            kind[k] = "feed mode/measure"
        elif xyz[a] == 0 or xyz[b] == 0:
            kind[k] = "rotary-only"
        elif delta[a, :3] @ delta[b, :3] < np.cos(np.radians(linear_blend.MAX_TURN_DEG)) * xyz[a] * xyz[b]:
            kind[k] = "sharp"
        elif max(xyz[a], xyz[b]) > linear_blend.MAX_LENGTH_RATIO * min(xyz[a], xyz[b]):
            kind[k] = "length ratio"
        else:
            kind[k] = "blend refused"
    return kind, rest


def straight_chain_bound(blocks, machine, b: int) -> float | None:
    """``seven_segment_time`` of block b as a chain of its own, or None where it is no straight joint-space line
    (rotary motion, an arc) or has no length."""
    if blocks.motion[b] not in (0, 1) or not np.array_equal(blocks.start[b, 3:], blocks.end[b, 3:]):
        return None
    length = float(np.linalg.norm(blocks.end[b, :3] - blocks.start[b, :3]))
    if length <= 0.0 or blocks.measure[b] == MEASURE_ROTARY:
        return None
    share = np.abs(blocks.end_joints[b] - blocks.start_joints[b]) / length
    with np.errstate(divide="ignore"):
        v, a, j = (float(np.min(limit / share)) for limit in (machine.vmax, machine.amax, machine.jmax))
    if blocks.motion[b] == 1:
        per_s = blocks.feed[b] / 60.0
        v = min(v, length * per_s if blocks.feed_mode[b] == 93 else per_s)
    else:
        v = min(v, machine.rapid_mm_s)
    return seven_segment_time(length, v, a, j)


def report(per_block: dict, program, machine, interpolator: str) -> None:
    cnc, top = np.asarray(per_block["cncmotion_s"]), np.asarray(per_block["toppra_s"])
    traj = plan_motion(program, machine, interpolator)
    blocks = motion_blocks(program, machine)
    kind, rest = junction_kinds(traj, blocks, machine)
    nb = blocks.n
    excess = cnc - top
    print(f"cncmotion {cnc.sum():.1f} s, TOPP-RA {top.sum():.1f} s ({cnc.sum() / top.sum():.3f} x), "
          f"excess {excess.sum():.1f} s")
    ends = np.append(kind[1:], "end")
    print("| junction | count | excess (s) |\n|---|---|---|")
    for name in sorted(set(kind) | {"end"}, key=lambda n: -(excess[kind == n].sum() + excess[ends == n].sum())):
        share = 0.5 * (excess[kind == name].sum() + excess[ends == name].sum())
        print(f"| {name} | {int(np.sum(kind == name)) + int(name == 'end')} | {share:.1f} |")
    starts = np.flatnonzero(rest)
    stops = np.append(starts[1:], nb)
    sizes = stops - starts
    print(f"rest-to-rest chains: {starts.size}")
    for lo, hi in CHAIN_BINS:
        sel = (sizes >= lo) & ((sizes <= hi) if hi else True)
        c = sum(cnc[a:b].sum() for a, b in zip(starts[sel], stops[sel]))
        t = sum(top[a:b].sum() for a, b in zip(starts[sel], stops[sel]))
        print(f"  {lo}{'-' + str(hi) if hi and hi != lo else ('+' if not hi else '')} blocks: {int(sel.sum())} chains, "
              f"cncmotion {c:.1f} s, TOPP-RA {t:.1f} s")
    bound, rows = 0.0, []
    for a, b in zip(starts, stops):
        t7 = straight_chain_bound(blocks, machine, int(a)) if b - a == 1 else None
        if t7 is None:
            bound += top[a:b].sum()
            continue
        bound += max(t7, top[a])
        rows.append((float(np.linalg.norm(blocks.end[a, :3] - blocks.start[a, :3])), cnc[a], t7, top[a]))
    rows = np.array(rows).reshape(-1, 4)
    print(f"one-block straight chains: {rows.shape[0]}, cncmotion {rows[:, 1].sum():.1f} s, 7-segment "
          f"{rows[:, 2].sum():.1f} s, TOPP-RA {rows[:, 3].sum():.1f} s")
    for lo, hi in zip(LENGTH_BINS_MM[:-1], LENGTH_BINS_MM[1:]):
        sel = (rows[:, 0] >= lo) & (rows[:, 0] < hi)
        if sel.any():
            print(f"  {lo:g}-{hi:g} mm: {int(sel.sum())} chains, cncmotion / 7-segment "
                  f"{rows[sel, 1].sum() / rows[sel, 2].sum():.3f}, 7-segment / TOPP-RA "
                  f"{rows[sel, 2].sum() / rows[sel, 3].sum():.3f}")
    print(f"jerk-limited lower bound at these rests: {bound:.1f} s; cncmotion {cnc.sum():.1f} s = "
          f"{cnc.sum() / bound:.3f} x the bound; the bound is {bound / top.sum():.3f} x TOPP-RA")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json", help="bench_optimality.py --per-block --json output")
    ap.add_argument("--program", default="boat", choices=("impeller", "boat", "cam"))
    ap.add_argument("-i", "--interpolator", default="linear", choices=bo.INTERPOLATORS)
    ap.add_argument("--machine", default=str(bo.MACHINE))
    args = ap.parse_args(argv)
    figures = json.loads(Path(args.json).read_text())
    rows = figures["programs"][args.program]["rows"]
    per_block = next(r["per_block"] for r in rows if r["interpolator"] == args.interpolator)
    machine = load_machine(args.machine)
    if args.program == "cam":
        program = parse_text(bo.cam_blocks_program())
    else:
        program = parse_file(str(bo.boat_program() if args.program == "boat" else bo.IMPELLER))
    report(per_block, program, machine, args.interpolator)


if __name__ == "__main__":
    main()
