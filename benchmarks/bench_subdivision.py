"""Speed of the dual-quaternion subdivision interpolator on a 1000-key run.

Prints, per tolerance and mode: build time, refinement levels, stored points, evaluation speed
(poses/s at order 0, 1, 2 for 2x10^5 sorted random u, as a time law samples), and the tool-tip
deviation from the programmed polyline (trap 6).  Figures only; nothing here gates on time.

    python benchmarks/bench_subdivision.py [--keys 1000] [--samples 1000000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cncmotion.geometry.quat import qfrom_axis_angle, qmul
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.subdivision import build_subdivision, tip_deviation_from_polyline


def five_axis_run(n: int, seed: int = 0) -> KeyPoses:
    """A CAM-like run: tip on a wavy spiral, about 1 mm per block, tool tilting up to 30 deg."""
    rng = np.random.default_rng(seed)
    s = np.arange(n, dtype=float)
    radius = 60.0 + 10.0 * np.sin(s / 80.0)
    ang = s / radius  # about 1 mm of arc per block
    tip = np.stack([radius * np.cos(ang) + 150.0, radius * np.sin(ang) - 80.0, 5.0 * np.sin(s / 45.0) - 30.0], -1)
    tip += rng.normal(scale=0.01, size=tip.shape)          # CAM rounding of the points
    tilt = np.radians(30.0) * np.sin(s / 120.0)
    lead = np.radians(15.0) * np.cos(s / 70.0)
    quat = qmul(qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), ang),
                qmul(qfrom_axis_angle(np.array([1.0, 0.0, 0.0]), tilt), qfrom_axis_angle(np.array([0.0, 1.0, 0.0]), lead)))
    return KeyPoses(tip_mm=tip, quat=quat, joints=np.zeros((n, 5)), tcp=True)


def best_time(fn, repeat: int = 2) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keys", type=int, default=1000)
    ap.add_argument("--samples", type=int, default=200_000)
    args = ap.parse_args()
    keys = five_axis_run(args.keys)
    u = np.sort(np.random.default_rng(1).uniform(0.0, args.keys - 1.0, args.samples))
    print(f"{args.keys} keys, {args.samples} evaluations per figure (best of 2)")
    print(f"{'tol mm/deg':>10} {'ends':>7} {'position':>8} {'build s':>8} {'levels':>7} {'points':>8} "
          f"{'order0 pose/s':>14} {'order1':>10} {'order2':>10} {'max bound mm':>12} {'dev max mm':>10} "
          f"{'dev rms mm':>10}")
    for tol in (1e-2, 1e-3, 1e-4):
        for ends in ("tangent", "double"):
            for position in ("screw", "separate"):
                options = {"tol_mm": tol, "tol_deg": tol, "ends": ends, "position": position}
                path = None

                def build():
                    nonlocal path
                    path = build_subdivision(keys, options)

                t_build = best_time(build, 1)
                rates = [args.samples / best_time(lambda o=order: path(u, o)) for order in (0, 1, 2)]
                dev_max, dev_rms = tip_deviation_from_polyline(path, keys, n=16)
                print(f"{tol:>10g} {ends:>7} {position:>8} {t_build:8.3f} "
                      f"{int(path.levels.min()):>3}-{int(path.levels.max()):<3} {path.n_points:>8d} "
                      f"{rates[0]:14.3e} {rates[1]:10.3e} {rates[2]:10.3e} {path.bound_mm.max():12.2e} "
                      f"{dev_max:10.4f} {dev_rms:10.4f}")


if __name__ == "__main__":
    main()
