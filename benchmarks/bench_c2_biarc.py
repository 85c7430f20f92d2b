"""C1 biarc against its C2 blend (``-O biarc.c2=off`` / ``blend``) on real programs: geometry and, with --plan, time.

Geometry (every biarc run of the program, built as the pipeline builds it): the number of blends, the largest
departure of the C2 path from the C1 biarc (tool tip mm, rotation deg: the rotation angle bounds the tool axis'
angle), the largest departure of either path from the programmed key poses (at the knots), and the worst jump of
the joints' curvature in the feed measure, max |J_ss(u+) - J_ss(u-)| over the knots and every curvature and
quadrature break (one-sided, extrapolated from 1e-6 and 2e-6 of the piece's span away), printed per
joint unit (mm joints in 1/mm, rotary joints in rad/mm^2 of the tip measure).

``--plan`` also plans both (``plan_motion``) and prints the motion time, every joint's peak v, a, jerk as a ratio
to its limit (``emit.stats`` at the period, the measure of ``convert --report``) and the slowest blocks (source
line, programmed and planned time).

Usage: ``python benchmarks/bench_c2_biarc.py [PROGRAM ...] [-m MACHINE] [--plan] [--slowest N]``; without
programs: LinuxCNC's impeller from ../shared/ncfiles and its boat demo (where found), on xyzac-trt.
"""

from __future__ import annotations

import argparse
import glob
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cncmotion.block_time import trajectory_block_time                   # noqa: E402
from cncmotion.emit.stats import joint_stats                             # noqa: E402
from cncmotion.gcode import parse_file                                   # noqa: E402
from cncmotion.interpolate import validate_interpolator_options          # noqa: E402
from cncmotion.interpolate.biarc import build_biarc                      # noqa: E402
from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs   # noqa: E402
from cncmotion.machine import load_machine                               # noqa: E402
from cncmotion.pipeline import plan_motion                               # noqa: E402
from cncmotion.timelaw.measure import PathMeasure                        # noqa: E402

SIDE = 1e-6


def default_programs() -> list[str]:
    found = [str(p) for p in (ROOT.parent / "shared" / "ncfiles", ROOT.parent.parent / "shared" / "ncfiles")
             if (p / "linuxcnc_impeller-7bl-xyzac.ngc").exists()][:1]
    out = [f"{found[0]}/linuxcnc_impeller-7bl-xyzac.ngc"] if found else []
    out += sorted(glob.glob("/usr/share/doc/linuxcnc/examples/**/boat-xyzac.ngc", recursive=True))[:1]
    return out


def jss_jumps(pm: PathMeasure, at: np.ndarray) -> np.ndarray:
    """|J_ss(u+) - J_ss(u-)| (len(at), nj) at parameters ``at`` inside the path (knots included): each side's
    J_ss at SIDE and 2 SIDE of the piece's span away extrapolated linearly to ``at`` (a steep third derivative
    inside a blend is not a jump)."""
    knots = pm.knots
    at = at[(at > knots[0]) & (at < knots[-1])]
    if not at.size:
        return np.zeros((0, pm.kinematics.n_joints))
    right = np.clip(np.searchsorted(knots, at, side="right") - 1, 0, pm.n_pieces - 1)
    left = np.where(np.isin(at, knots), right - 1, right)
    out = []
    for piece, sign in ((left, -1.0), (right, 1.0)):
        step = sign * SIDE * (knots[piece + 1] - knots[piece])
        near, far = (_jss(pm, piece, at + k * step) for k in (1.0, 2.0))
        out.append(2.0 * near - far)
    return np.abs(out[1] - out[0])


def _jss(pm: PathMeasure, piece: np.ndarray, u: np.ndarray) -> np.ndarray:
    """J_ss (m, nj) in the feed measure at u on ``piece`` (the time law's grid formula)."""
    order = np.argsort(u, kind="stable")
    p, uu = piece[order], u[order]
    _, j1, j2 = pm.jets(p, uu)
    sigma, dsigma = pm.speed(p, uu, with_derivative=True)
    sigma = np.maximum(sigma, 1e-12)
    jss = np.empty_like(j2)
    jss[order] = (j2 - j1 * (dsigma / sigma)[:, None]) / (sigma * sigma)[:, None]
    return jss


def geometry(blocks, machine, runs, opts_off, opts_on):
    kin = machine.kinematics
    worst = {"off": np.zeros(kin.n_joints), "blend": np.zeros(kin.n_joints)}
    dev_c1 = np.zeros(2)
    dev_keys = {"off": np.zeros(2), "blend": np.zeros(2)}
    n_blends = n_breaks = 0
    for f, s, name in zip(runs.first.tolist(), runs.stop.tolist(), runs.interpolator):
        if name != "biarc":
            continue
        keys = run_keys(blocks, machine, f, s)
        paths = {"off": build_biarc(keys, opts_off), "blend": build_biarc(keys, opts_on)}
        n_blends += paths["blend"].blend_lo.size
        n_breaks += paths["off"].knots.size - 2 + paths["off"].curvature_breaks().size
        for label, path in paths.items():
            pm = PathMeasure(path, blocks.measure[f:s], kin, keys.joints[0], keys.tcp)
            at = np.unique(np.concatenate((path.knots[1:-1], paths["off"].curvature_breaks(),
                                           path.curvature_breaks(), path.quadrature_breaks())))
            jumps = jss_jumps(pm, at)
            if jumps.size:
                worst[label] = np.maximum(worst[label], np.nanmax(jumps, axis=0))
            point = path(path.knots)
            tip = np.linalg.norm(point.tip_mm - keys.tip_mm, axis=1).max()
            rot = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(point.quat * keys.quat, axis=1)), 0, 1))).max()
            dev_keys[label] = np.maximum(dev_keys[label], [tip, rot])
        blended = paths["blend"]
        if blended.blend_lo.size:
            t = np.linspace(0, 1, 65)[1:-1]
            u = (blended.blend_lo[:, None] + t * (blended.blend_hi - blended.blend_lo)[:, None]).reshape(-1)
            a, b = blended(u), paths["off"](u)
            tip = np.linalg.norm(a.tip_mm - b.tip_mm, axis=1).max()
            rot = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(a.quat * b.quat, axis=1)), 0, 1))).max()
            dev_c1 = np.maximum(dev_c1, [tip, rot])
    return worst, dev_c1, dev_keys, n_blends, n_breaks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("programs", nargs="*")
    ap.add_argument("-m", "--machine", default="xyzac-trt")
    ap.add_argument("--plan", action="store_true", help="also plan both and print time, ratios, slowest blocks")
    ap.add_argument("--slowest", type=int, default=5)
    args = ap.parse_args()
    machine = load_machine(args.machine)
    names = [machine.joint_names[j] for j in range(machine.n_joints)]
    for program_file in args.programs or default_programs():
        program = parse_file(program_file)
        blocks = motion_blocks(program, machine)
        runs = split_runs(blocks, float(machine.interpolation.get("corner_deg", 30.0)), "biarc")
        opts = {c: validate_interpolator_options("biarc", {**dict(machine.interpolation.get("biarc") or {}),
                                                          "c2": c}) for c in ("off", "blend")}
        t0 = time.process_time()
        worst, dev_c1, dev_keys, n_blends, n_breaks = geometry(blocks, machine, runs, opts["off"], opts["blend"])
        print(f"\n{Path(program_file).name} on {machine.name}: {n_blends} blends over {n_breaks} curvature breaks "
              f"of the C1 biarc ({time.process_time() - t0:.1f} s CPU for the geometry)")
        tol_mm, tol_deg = float(np.max(blocks.tolerance_mm)), float(np.max(blocks.tolerance_deg))
        print(f"  tolerance (largest of the blocks) {tol_mm:g} mm, {tol_deg:g} deg; the blend may use half")
        print(f"  C2 from C1 biarc: tip {dev_c1[0]:.6f} mm, rotation {dev_c1[1]:.6f} deg")
        for label in ("off", "blend"):
            print(f"  {label:5s} from the programmed keys: tip {dev_keys[label][0]:.6f} mm, "
                  f"rotation {dev_keys[label][1]:.6f} deg")
            jumps = ", ".join(f"{n} {v:.3g}" for n, v in zip(names, worst[label]))
            print(f"  {label:5s} worst |jump of J_ss|: {jumps}")
        if not args.plan:
            continue
        for label in ("off", "blend"):
            t0 = time.process_time()
            traj = plan_motion(program, machine, "biarc", {"c2": label})
            cpu = time.process_time() - t0
            stats = joint_stats(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax,
                                joint_names=names)
            ratios = "  ".join(f"{n} {stats[n]['ratio_v']:.3f}/{stats[n]['ratio_a']:.3f}/{stats[n]['ratio_j']:.3f}"
                               for n in names)
            account = trajectory_block_time(blocks, traj.block, machine.period_s)
            lost = np.array([np.nan if v is None else v for v in account["lost_s"]])
            order = np.argsort(-np.nan_to_num(lost, nan=-np.inf))[:args.slowest]
            print(f"  {label:5s} plan: {traj.n_samples * machine.period_s:.3f} s of motion ({cpu:.1f} s CPU); "
                  f"v/a/jerk ratios {ratios}")
            print("        slowest blocks (line: programmed -> planned s): " + ", ".join(
                f"{account['line'][b]}: {account['programmed_s'][b]:.3f} -> {account['planned_s'][b]:.3f}"
                for b in order))


if __name__ == "__main__":
    main()
