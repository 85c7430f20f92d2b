"""Robustness and speed over short random blocks on every shipped machine (prints figures; asserts nothing).

Programs of N short G1 blocks as a CAM post writes for finishing (``cncmotion.synthetic``), with TCP on and off,
are planned by every interpolator at two feeds.  For each (machine, TCP, interpolator) the script prints how many
programs were planned within the limits (the measured check), how many were refused and why, and the samples
per CPU second.  A refusal is the time law giving up (its message names the line); it never writes a stream.

Usage: ``python benchmarks/bench_random_blocks.py [--seeds 6] [--blocks 20] [--corner-deg 30] [--feeds 500,2000]``
"""

from __future__ import annotations

import argparse
import collections
import time

from cncmotion.errors import CncMotionError
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.synthetic import short_block_program
from cncmotion.timelaw.plan import TOLERANCE, ratio_components

MACHINES = ("xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--blocks", type=int, default=20)
    ap.add_argument("--corner-deg", type=float, default=30.0)
    ap.add_argument("--feeds", default="500,2000")
    args = ap.parse_args()
    feeds = [float(f) for f in args.feeds.split(",")]
    print(f"{args.seeds} seeds x {len(feeds)} feeds, {args.blocks} blocks, corner_deg {args.corner_deg:g}")
    print(f"{'machine':15s} {'tcp':5s} {'interpolator':12s} {'ok':>5s} {'refused':>8s} {'samples/s':>10s}")
    refused_total = collections.Counter()
    for name in MACHINES:
        machine = load_machine(name)
        for tcp in (True, False):
            for interpolator in ("linear", "biarc", "subdivision"):
                ok = refused = samples = 0
                cpu = 0.0
                notes = []
                for seed in range(args.seeds):
                    for feed in feeds:
                        program = short_block_program(machine, seed, tcp=tcp, feed=feed, n_blocks=args.blocks)
                        t = time.process_time()
                        try:
                            traj = plan_motion(program, machine, interpolator, corner_deg=args.corner_deg)
                        except CncMotionError as exc:
                            refused += 1
                            notes.append(f"    {program.filename}: {str(exc)[:140]}")
                            continue
                        finally:
                            cpu += time.process_time() - t
                        v, a, j = ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax,
                                                   machine.jmax)
                        if max(v.max(), a.max(), j.max()) > 1 + TOLERANCE:
                            notes.append(f"    {program.filename}: OVER THE LIMITS (the measured check failed)")
                            continue
                        ok += 1
                        samples += traj.n_samples
                refused_total[interpolator] += refused
                rate = samples / cpu if cpu > 0 else float("nan")
                print(f"{name:15s} {str(tcp):5s} {interpolator:12s} {ok:5d} {refused:8d} {rate:10.3g}")
                for line in notes:
                    print(line)
    print("refused in total: " + ", ".join(f"{k} {v}" for k, v in refused_total.items()))


if __name__ == "__main__":
    main()
