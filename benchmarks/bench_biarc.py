"""Biarc speed figures of issue 4 (prints figures; asserts nothing).

* ``cncmotion compare`` on the Table 3.1 program (plots excluded): CPU time of planning linear and biarc
  through the shared time law and measuring them (target: well under 0.2 s);
* biarc path build and evaluation throughput on the Table 3.1 keys and on a 20 000-key tool-tip run;
* with ``--impeller``: biarc conversion of the impeller program at 1 ms on xyzac-trt, samples per second of
  CPU and of wall time once parsed (best of two runs after a first; target: at least 1e6 samples/s), the first
  run's time, the compiled kernels' cold compile time (a fresh numba cache), then one more run's CPU time by
  stage (grid, profile sampling, u(s), inverse kinematics, ...).

Usage: ``python benchmarks/bench_biarc.py [--impeller]``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cncmotion.commands.compare import compare_program
from cncmotion.gcode import parse_file
from cncmotion.interpolate.base import KeyPoses
from cncmotion.interpolate.biarc import build_biarc
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion

ROOT = Path(__file__).resolve().parents[1]
TABLE_3_1 = ROOT / "programs" / "thesis-table-3-1.ngc"
IMPELLER = ROOT.parent / "shared" / "ncfiles" / "linuxcnc_impeller-7bl-xyzac.ngc"
THESIS = {"parameterization": "uniform", "tangent_magnitude": "constant", "angular_velocity_rad_s": 0.2}


def cpu(fn, repeat=1):
    best = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t)
    return best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--impeller", action="store_true", help="also convert the impeller program (minutes)")
    args = ap.parse_args()

    head = load_machine("thesis-ac-head")
    program = parse_file(TABLE_3_1)
    opts = {"biarc": {"ik": "projected", "tangent": "joints"}}
    dt, (report, _) = cpu(lambda: compare_program(program, head, ["linear", "biarc"], opts, corner_deg=90.0), 3)
    print(f"compare Table 3.1 (linear + biarc, plots excluded): {dt:.3f} s CPU (best of 3; target < 0.2 s)")
    for name, col in report["columns"].items():
        print(f"  {name}: cycle time {col.get('cycle_time_s', float('nan')):.3f} s")

    traj = plan_motion(program, head, "biarc", opts["biarc"], corner_deg=90.0)
    keys = KeyPoses(tip_mm=traj.key_tip_mm, quat=traj.key_quat, joints=traj.key_joints, tcp=False,
                    kinematics=head.kinematics)
    dt, path = cpu(lambda: build_biarc(keys, {**THESIS, "weight": 0.5, "ik": "projected"}), 50)
    print(f"Table 3.1 biarc build: {dt * 1e6:.0f} us")
    u = np.linspace(path.u_start, path.u_end, 1_000_000)
    for order in (0, 1, 2):
        dt, _ = cpu(lambda: path(u, order))
        print(f"path(u, {order}) 1e6 samples: {1e6 / dt:.3g} samples/s")
    for ik in ("projected", "exact"):
        p = build_biarc(keys, {**THESIS, "weight": 0.5, "ik": ik})
        dt, _ = cpu(lambda: p.joints(u, head.kinematics, keys.joints[0]))
        print(f"joints ({ik} IK) 1e6 samples: {1e6 / dt:.3g} samples/s")

    trt = load_machine("xyzac-trt")
    rng = np.random.default_rng(0)
    n = 20000
    joints = np.zeros((n, 5))
    joints[:, :3] = np.cumsum(rng.normal(size=(n, 3)) * 0.3 + [0.5, 0, 0], axis=0) % 100
    joints[:, 3] = np.radians(-20 + 10 * np.sin(np.arange(n) / 300))
    joints[:, 4] = np.radians(np.arange(n) * 0.05)
    tip, quat = trt.kinematics.forward(joints)
    keys = KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=True, kinematics=trt.kinematics)
    dt, path = cpu(lambda: build_biarc(keys, {}))
    print(f"20000-key biarc build: {dt * 1e3:.1f} ms")
    u = np.linspace(path.u_start, path.u_end, 1_000_000)
    dt, _ = cpu(lambda: path(u))
    print(f"20000-key path(u) 1e6 samples: {1e6 / dt:.3g} samples/s")
    dt, _ = cpu(lambda: path.joints(u, trt.kinematics, joints[0]))
    print(f"20000-key joints (exact IK) 1e6 samples: {1e6 / dt:.3g} samples/s")

    if args.impeller:
        if not IMPELLER.exists():
            print(f"impeller: {IMPELLER} not found, skipped")
            return
        prog = parse_file(IMPELLER)
        print(f"compiled kernels, cold (a fresh numba cache, once per installation): {_cold_kernel_s():.1f} s CPU")
        runs = []
        for _ in range(3):
            wall = time.perf_counter()
            dt, traj = cpu(lambda: plan_motion(prog, trt, "biarc"))
            runs.append((dt, time.perf_counter() - wall))
        (first, first_wall), (best, best_wall) = runs[0], min(runs[1:])
        n = traj.n_samples
        print(f"impeller biarc conversion: {n} samples, cycle time {traj.duration_s:.1f} s; time law {traj.stats}")
        print(f"  once parsed: {best:.2f} s CPU = {n / best:.3g} samples/s, {best_wall:.2f} s wall = "
              f"{n / best_wall:.3g} samples/s (best of 2; target >= 1e6)")
        print(f"  first run in the process (kernels loaded from the cache): {first:.2f} s CPU, {first_wall:.2f} s wall")
        stages = _stage_times(lambda: plan_motion(prog, trt, "biarc"))
        print("  CPU by stage (one more run): " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items()))


def _cold_kernel_s() -> float:
    """CPU seconds a fresh process spends on a small biarc conversion with an empty numba cache (so every
    kernel the conversion uses is compiled) minus the same with the cache filled."""
    import os
    import subprocess
    import sys
    import tempfile

    code = ("import time; t = time.process_time(); from cncmotion.gcode import parse_file; "
            "from cncmotion.machine import load_machine; from cncmotion.pipeline import plan_motion; "
            f"plan_motion(parse_file({str(ROOT / 'programs' / 'square-ac.ngc')!r}), load_machine('xyzac-trt'), 'biarc'); "
            "print(time.process_time() - t)")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times = [float(subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True,
                                      text=True).stdout) for _ in range(2)]
    return times[0] - times[1]


def _stage_times(run) -> dict:
    """CPU seconds of the conversion's stages, by wrapping them for one run (the wrappers are removed after)."""
    import cncmotion.pipeline as pipeline
    import cncmotion.timelaw.plan as plan

    spent = {}
    targets = [(pipeline, "build_measures", "interpolate"), (plan, "_build_grid", "grid"),
               (plan, "_sample_changed", "profile sampling"), (plan, "_locate", "u(s)"),
               (plan, "_path_joints", "inverse kinematics"), (plan, "_check_fresh", "stream check"),
               (pipeline, "_trajectory", "tip and orientation")]
    saved = [(mod, name, getattr(mod, name)) for mod, name, _ in targets]

    def wrap(fn, label):
        def timed(*a, **k):
            t = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[label] = spent.get(label, 0.0) + time.process_time() - t
        return timed

    for (mod, name, label), (_, _, fn) in zip(targets, saved):
        setattr(mod, name, wrap(fn, label))
    try:
        t = time.process_time()
        run()
        total = time.process_time() - t
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)
    spent["other"] = total - sum(spent.values())
    spent["total"] = total
    return spent


if __name__ == "__main__":
    main()
