"""Smooth interpolators on CAM output (issue 13 item 2): what leaving out the keys within the tolerance buys.

For each case and interpolator the program is planned on a machine (default xyzac-trt) twice where asked:
with the key reduction of ``cncmotion.interpolate.reduce`` (the default) and without it (``--before``:
``pipeline.reduce_and_build`` replaced by the interpolator itself and no junction passable, as before the
reduction existed).  Printed per run: the motion time, the keys left out of the smooth paths, the largest tip
(mm) and tool-axis (deg) distance of a programmed point from the curve over its tolerance, the largest distance
of the curve from the programmed path (tip chords, tool-axis great circles) over the block's tolerance (the
checked points' allowance, 0.9 of it: ``reduce`` module docstring step 3) and in mm, the worst joint
v / a / jerk ratio to its limit (finite differences of the stream at the period; <= 1.002 is within the time
law's tolerance), the mean feed over the programmed feed (G94 blocks: their programmed length over their
planned time, over F; nan for a program all in G93), and the CPU time of the plan.

Cases: ``boat`` (LinuxCNC's boat-xyzac.ngc demo, Hermle output; from the installed linuxcnc-uspace),
``boat491`` (its lines 491-515 alone, started from the pose before line 491), ``impeller``
(../shared/ncfiles/linuxcnc_impeller-7bl-xyzac.ngc) and ``cam`` (``synthetic.cam_block_text``: seeded sub-0.01 mm
blocks between mm blocks under TCP).  A case whose file is absent is skipped with a note.

Usage: ``python benchmarks/bench_reduce.py [--cases boat491,cam] [--interpolators linear,biarc,subdivision]
[--before] [--machine xyzac-trt]``
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cncmotion import pipeline                                         # noqa: E402
from cncmotion.differences import peak_limit_ratios                   # noqa: E402
from cncmotion.gcode import parse_file, parse_text                    # noqa: E402
from cncmotion.blocks.segment import split_runs                    # noqa: E402
from cncmotion.machine import load_machine                            # noqa: E402

IMPELLER = ROOT.parent / "shared" / "ncfiles" / "linuxcnc_impeller-7bl-xyzac.ngc"


def boat_path() -> Path | None:
    """The boat-xyzac.ngc demo of the installed linuxcnc-uspace, or None."""
    try:
        out = subprocess.run(["dpkg", "-L", "linuxcnc-uspace"], capture_output=True, text=True, check=False).stdout
    except OSError:
        return None
    hits = [line for line in out.splitlines() if line.endswith("/boat-xyzac.ngc")]
    return Path(sorted(hits)[0]) if hits else None


def program_section(path: Path, first_line: int, last_line: int):
    """Lines first..last of a program alone: the modal state before them (TCP, G93/G94, F) and a G1 to the
    pose the program is at before ``first_line`` (a rapid: linear, as the programs own rapids), then the lines as
    written."""
    program = parse_file(str(path))
    rows = np.flatnonzero(program.line < first_line)
    before = int(rows[-1])
    x, y, z, a, b, c = program.end[before]
    text = path.read_text().splitlines()
    tcp = any("M428" in t for t in text[:first_line - 1])
    mode = int(program.feed_mode[before])
    head = ["G21 G90 G17", "M428" if tcp else "", "G94 F600",
            f"G0 X{x:.6f} Y{y:.6f} Z{z:.6f} A{a:.6f} C{c:.6f}", "G93" if mode == 93 else ""]
    body = text[first_line - 1:last_line]
    body[0] = "G1 " + body[0]
    tail = ["M429" if tcp else "", "M2"]
    return parse_text("\n".join(t for t in head + body + tail if t) + "\n", f"{path.name}:{first_line}-{last_line}")


def cases(names, machine):
    from cncmotion import synthetic
    boat = boat_path()
    for name in names:
        if name == "boat":
            if boat is None:
                print("boat: linuxcnc-uspace's boat-xyzac.ngc not installed; skipped")
                continue
            yield name, parse_file(str(boat))
        elif name == "boat491":
            if boat is None:
                print("boat491: linuxcnc-uspace's boat-xyzac.ngc not installed; skipped")
                continue
            yield name, program_section(boat, 491, 515)
        elif name == "impeller":
            if not IMPELLER.exists():
                print(f"impeller: {IMPELLER} absent; skipped")
                continue
            yield name, parse_file(str(IMPELLER))
        elif name == "cam":
            yield name, parse_text(synthetic.cam_block_text(machine, seed=1, n_blocks=400), "cam-1.ngc")
        else:
            raise SystemExit(f"unknown case {name!r}")


def reduction_figures(traj) -> dict:
    """Keys left out and the largest errors over the tolerance of every reduced path of a trajectory."""
    reports = [p.report for p in traj.paths if hasattr(p, "report") and hasattr(p, "kept")]
    if not reports:
        return {"dropped": 0, "keys": 0, "tip": 0.0, "axis": 0.0, "polyline": 0.0, "poly_mm": 0.0}
    return {"dropped": sum(r["keys"] - r["kept"] for r in reports), "keys": sum(r["keys"] for r in reports),
            "tip": max(r["max_tip_ratio"] for r in reports), "axis": max(r["max_axis_ratio"] for r in reports),
            "polyline": max(r["max_polyline_ratio"] for r in reports),
            "poly_mm": max(r["max_polyline_mm"] for r in reports)}


def mean_feed_ratio(traj, program, machine) -> float:
    """Programmed XYZ length over the planned time of the G94 feed blocks, over their F (a length-weighted
    mean): 1 means every block ran at its F throughout."""
    blocks = pipeline.motion_blocks(program, machine)
    feed_rows = np.flatnonzero((blocks.motion != 0) & (blocks.feed_mode == 94))
    if not feed_rows.size:
        return float("nan")
    row_of_sample = traj.block
    dt = np.bincount(np.searchsorted(blocks.row, row_of_sample), minlength=blocks.n) * traj.period_s
    length = np.linalg.norm(blocks.end[:, :3] - blocks.start[:, :3], axis=1)
    f = blocks.feed / 60.0
    programmed = np.sum(length[feed_rows] / f[feed_rows])
    return float(programmed / max(np.sum(dt[feed_rows]), 1e-300))


def run(program, machine, interpolator: str, reduce: bool) -> dict:
    original = pipeline.reduce_and_build, pipeline.reduced_runs
    if not reduce:
        pipeline.reduce_and_build = lambda build, keys, options: build(keys, options)
        pipeline.reduced_runs = lambda blocks, machine, corner, interpolator: split_runs(blocks, corner, interpolator)
    try:
        t0 = time.process_time()
        traj = pipeline.plan_motion(program, machine, interpolator)
        cpu = time.process_time() - t0
    finally:
        pipeline.reduce_and_build, pipeline.reduced_runs = original
    v, a, j = peak_limit_ratios(traj.joints, traj.period_s, machine.vmax, machine.amax, machine.jmax)
    out = {"time_s": traj.duration_s, "cpu_s": cpu, "v": float(np.max(v)), "a": float(np.max(a)),
           "j": float(np.max(j)), "feed": mean_feed_ratio(traj, program, machine)}
    out.update(reduction_figures(traj))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="boat491,cam,impeller,boat")
    ap.add_argument("--interpolators", default="linear,biarc,subdivision")
    ap.add_argument("--machine", default="xyzac-trt")
    ap.add_argument("--before", action="store_true", help="also plan without the reduction")
    args = ap.parse_args(argv)
    machine = load_machine(args.machine)
    print(f"machine {machine.name}, tolerance {machine.interpolation.get('tolerance_mm')} mm / "
          f"{machine.interpolation.get('tolerance_deg')} deg")
    print(f"{'case':9} {'interp':12} {'reduce':6} {'motion s':>9} {'dropped':>12} {'tip/tol':>7} {'axis/tol':>8} "
          f"{'poly/all':>8} {'poly mm':>7} {'v':>6} {'a':>6} {'jerk':>6} {'feed/F':>6} {'cpu s':>7}")
    for name, program in cases(args.cases.split(","), machine):
        for interp in args.interpolators.split(","):
            for reduce in ((False, True) if args.before and interp != "linear" else (interp != "linear",)):
                r = run(program, machine, interp, reduce)
                print(f"{name:9} {interp:12} {'yes' if reduce else 'no':6} {r['time_s']:9.2f} "
                      f"{r['dropped']:>5}/{r['keys']:<6} {r['tip']:7.3f} {r['axis']:8.3f} {r['polyline']:8.3f} "
                      f"{r['poly_mm']:7.4f} "
                      f"{r['v']:6.3f} {r['a']:6.3f} {r['j']:6.3f} {r['feed']:6.3f} {r['cpu_s']:7.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
