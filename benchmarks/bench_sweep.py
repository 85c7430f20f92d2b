"""Swept-surface timings: Table 4.1 (the dissertation's C++ took 6.5 min) and a two-parameter patch.

    python benchmarks/bench_sweep.py [--repeat N]

Prints the number of positions, the median wall time of each stage over N runs, and the envelope-check
distances.  Never gates on time (DESIGN/STYLE: benchmarks print, tests assert).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import numpy as np

from cncmotion.sweep.check import envelope_check
from cncmotion.sweep.cylinder import Cylinder, cylinder_keys, sweep_cylinder
from cncmotion.sweep.mesh import build_mesh, ply_bytes, stl_bytes
from cncmotion.sweep.motion import subdivide_motion
from cncmotion.sweep.poses import TABLE_4_1, ac_quaternion, poses_from_table
from cncmotion.sweep.tensor import envelope_check_grid, subdivide_grid_motion, sweep_cylinder_grid


def timed(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times), min(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--radius", type=float, default=0.25)
    args = ap.parse_args()
    rep = max(1, args.repeat)

    cyl = Cylinder(radius=args.radius, height=1.0, ref=0.5)
    tip, quat = poses_from_table(TABLE_4_1)
    keys = cylinder_keys(tip, quat, cyl)
    print(f"Table 4.1: 10 key poses, unit-height cutter (radius {args.radius:g}), w = 1/16, 4 rounds")
    motion, t_sub, _ = timed(lambda: subdivide_motion(keys, rounds=4, w=1 / 16), rep)
    print(f"  positions: {motion.n_positions} ({motion.n_inbetween} in-between; the dissertation reports 135)")
    surf, t_sw, t_sw_min = timed(lambda: sweep_cylinder(motion, cyl), rep)
    both, t_all, t_all_min = timed(lambda: sweep_cylinder(subdivide_motion(keys, rounds=4), cyl), rep)
    mesh, t_mesh, _ = timed(lambda: build_mesh(surf), rep)
    _, t_ply, _ = timed(lambda: ply_bytes(mesh), rep)
    _, t_stl, _ = timed(lambda: stl_bytes(mesh), rep)
    print(f"  subdivision            {t_sub * 1e3:9.2f} ms (median of {rep})")
    print(f"  swept surface          {t_sw * 1e3:9.2f} ms (min {t_sw_min * 1e3:.2f})")
    print(f"  subdivision + surface  {t_all * 1e3:9.2f} ms (min {t_all_min * 1e3:.2f}); dissertation: 6.5 min "
          f"= {390 / max(t_all, 1e-9):.0f}x")
    print(f"  mesh                   {t_mesh * 1e3:9.2f} ms ({mesh.vertices.shape[0]} vertices, {mesh.n_faces} triangles)")
    print(f"  PLY / STL bytes        {t_ply * 1e3:9.2f} / {t_stl * 1e3:.2f} ms")
    counts = surf.count()
    print("  samples: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    check, t_check, _ = timed(lambda: envelope_check(surf), 1)
    print(f"  envelope check         {t_check * 1e3:9.2f} ms")
    for line in check.lines():
        print("  " + line)
    mid = subdivide_motion(keys, rounds=4, line="midpoint")
    check_mid = envelope_check(sweep_cylinder(mid, cyl))
    print(f"  dissertation's midpoint line (Eq. 4.7): characteristic curve off the envelope by up to "
          f"{check_mid.max_distance['cylinder']:.3f} (mean {check_mid.mean_distance['cylinder']:.4f}) "
          f"on a cutter of radius {args.radius:g}")

    print("Two-parameter patch: 4 x 5 key poses, 3 rounds")
    i, j = np.meshgrid(np.arange(4), np.arange(5), indexing="ij")
    gtip = np.stack((3.0 * i, 3.0 * j, 0.3 * (i - 1.5) ** 2 + 0.2 * np.sin(j)), axis=-1)
    gquat = ac_quaternion(40.0 * (i - 1.5), 60.0 * (j - 2))
    gcyl = Cylinder(radius=1.0, height=4.0, ref=-3.0)
    gm, t_gsub, _ = timed(lambda: subdivide_grid_motion(gtip, gquat, gcyl, 3), rep)
    gs, t_gsw, _ = timed(lambda: sweep_cylinder_grid(gm, gcyl), rep)
    print(f"  positions: {gm.shape[0]} x {gm.shape[1]}; subdivision {t_gsub * 1e3:.2f} ms, swept surface "
          f"{t_gsw * 1e3:.2f} ms")
    print("  samples: " + ", ".join(f"{k} {v}" for k, v in gs.count().items()))
    gcheck, t_gcheck, _ = timed(lambda: envelope_check_grid(gs), 1)
    print(f"  envelope check {t_gcheck * 1e3:.2f} ms")
    for line in gcheck.lines():
        print("  " + line)
    print(f"(cpus: {os.cpu_count()}, load average {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory():
        main()
