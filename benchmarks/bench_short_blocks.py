"""Time and peak memory of programs of very short blocks (0.001-0.05 mm) on each machine and interpolator.

Every block is shorter than the planning grid at its feed (issue 11: such blocks once cost 10-40 M samples
each).  For each (machine, interpolator) a program of ``--blocks`` G1 blocks (``cncmotion.synthetic.
tiny_block_text``: ``--shape line`` passes them at speed along a zigzag line, ``random`` makes each a stop) is
parsed and planned in a child process; the
script prints the samples, the motion's duration, CPU seconds and the child's peak resident memory
(``resource.getrusage``), and bytes per block: memory grows with the program, not with 1/feed.  A refusal
(a resource limit, the time law giving up) prints its message.

Usage: ``python benchmarks/bench_short_blocks.py [--blocks 1000000] [--machines xyzac-trt,...]
[--interpolators linear,biarc,subdivision] [--feed 1000] [--shape line|random] [--max-samples N]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MACHINES = ("xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head")
INTERPOLATORS = ("linear", "biarc", "subdivision")

CHILD = r"""
import json, resource, sys, time
from cncmotion.errors import CncMotionError
from cncmotion.gcode import parse_file
from cncmotion.timelaw.limits import ResourceLimits
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
path, machine_name, interpolator, max_samples = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
machine = load_machine(machine_name)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.process_time()
program = parse_file(path)
t1 = time.process_time()
out = {"parse_s": t1 - t0, "base_kb": before}
try:
    traj = plan_motion(program, machine, interpolator, limits=ResourceLimits(max_samples=max_samples))
    out.update(samples=traj.n_samples, duration_s=traj.duration_s, grid_points=traj.stats["grid_points"])
except CncMotionError as exc:
    out["refused"] = str(exc)
out["plan_s"] = time.process_time() - t1
out["peak_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps(out))
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=1_000_000)
    ap.add_argument("--machines", default=",".join(MACHINES))
    ap.add_argument("--interpolators", default=",".join(INTERPOLATORS))
    ap.add_argument("--feed", type=float, default=1000.0, help="F in mm/min (default 1000)")
    ap.add_argument("--max-samples", type=int, default=200_000_000, help="the child's sample limit")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--shape", choices=("line", "random"), default="line",
                    help="line: blocks passed at speed along a zigzag line; random: every block a stop (about 80 "
                         "samples each at 1 ms)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from cncmotion.machine import load_machine
    from cncmotion.synthetic import tiny_block_text

    print(f"{args.blocks} blocks of 0.001-0.05 mm at F{args.feed:g} ({args.shape}), one child process per row")
    print(f"{'machine':15s} {'interpolator':12s} {'samples':>10s} {'motion s':>9s} {'grid pts':>9s} "
          f"{'parse s':>8s} {'plan s':>8s} {'peak MiB':>9s} {'B/block':>8s}")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.machines.split(","):
            path = Path(tmp) / f"{name}-{args.blocks}.ngc"
            path.write_text(tiny_block_text(load_machine(name), args.seed, n_blocks=args.blocks, feed=args.feed,
                                           shape=args.shape))
            for interpolator in args.interpolators.split(","):
                proc = subprocess.run([sys.executable, "-c", CHILD, str(path), name, interpolator,
                                       str(args.max_samples)], capture_output=True, text=True, env=env)
                if proc.returncode != 0 or not proc.stdout.strip():
                    print(f"{name:15s} {interpolator:12s} CRASHED: {proc.stderr.strip().splitlines()[-1:]}")
                    continue
                r = json.loads(proc.stdout.strip().splitlines()[-1])
                peak = r["peak_kb"] / 1024.0
                per_block = (r["peak_kb"] - r["base_kb"]) * 1024.0 / args.blocks
                if "refused" in r:
                    print(f"{name:15s} {interpolator:12s} refused after {r['plan_s']:.1f} s, peak {peak:.0f} MiB: "
                          f"{r['refused'][:160]}")
                    continue
                print(f"{name:15s} {interpolator:12s} {r['samples']:10d} {r['duration_s']:9.1f} "
                      f"{r['grid_points']:9d} {r['parse_s']:8.1f} {r['plan_s']:8.1f} {peak:9.0f} {per_block:8.0f}",
                      flush=True)


if __name__ == "__main__":
    main()
