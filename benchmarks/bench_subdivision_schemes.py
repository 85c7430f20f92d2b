"""The subdivision interpolator's 4-point and 6-point schemes on a real program: joint-space curvature.

For every run the subdivision interpolator builds, and for each scheme, the joints' second derivative in the feed
measure s (J_ss = (J_uu - J_s sigma') / sigma^2, sigma = ds/du, what the time law's jerk terms read) is evaluated on
both sides of every quintic span joint and key (1e-7 of a key interval away) and at the middle of every span.
Prints per scheme: the peak of max_j |J_ss| and its median (per joint in the machine's internal units: 1/mm for
linear, rad/mm^2 for rotary joints) and the lines of the worst peaks; the speed the steepest change of J_ss between
neighbouring samples allows, v <= (0.25 jmax / J_sss)^(1/3) (the time law's CURVATURE_JERK_SHARE), at the worst
sample and below the 1 % steepest; the worst jump of J_ss across a span joint or key and the speed it allows,
v <= sqrt(0.9 jmax T / dJ_ss) (DESIGN.md, "What real programs taught"; KINK_JERK_SHARE); the tool tip's largest
distance from the programmed straight blocks (16 samples per key interval) and the refined points stored; on the
blocks of ``--lines``, per joint, the largest |J_ss| and |dJ_ss/ds| over 2000 samples.  Motion
times come from ``cncmotion convert --report`` (the README's table gives the commands).  Figures only; nothing
here gates on time.

    python benchmarks/bench_subdivision_schemes.py [PROGRAM] [-m MACHINE] [--lines 246-250]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cncmotion.gcode import parse_file
from cncmotion.interpolate import validate_interpolator_options
from cncmotion.blocks.segment import DEFAULT_CORNER_DEG, motion_blocks, run_keys, split_runs
from cncmotion.interpolate.subdivision import SCHEMES, build_subdivision, tip_deviation_from_polyline
from cncmotion.machine import load_machine
from cncmotion.timelaw.curvature import CURVATURE_JERK_SHARE, KINK_JERK_SHARE
from cncmotion.timelaw.measure import PathMeasure

IMPELLER = Path(__file__).resolve().parents[2] / "shared" / "ncfiles" / "linuxcnc_impeller-7bl-xyzac.ngc"
SIDE = 1e-7          # one-sided evaluation this share of a key interval away from a span joint or key


def joint_curvature(pm: PathMeasure, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """J_ss (m, nj) and sigma = ds/du (m,) at increasing u of one path."""
    piece = np.clip(np.searchsorted(pm.knots, u, side="right") - 1, 0, pm.n_pieces - 1)
    _, j1, j2 = pm.jets(piece, u)
    sigma, dsigma = pm.speed(piece, u, with_derivative=True)
    js = j1 / sigma[:, None]
    return (j2 - js * dsigma[:, None]) / (sigma * sigma)[:, None], sigma


def line_figures(pm: PathMeasure, piece: int, n: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, the largest |J_ss| and |dJ_ss/ds| (differences of n samples) on one key interval of a path."""
    u = np.linspace(pm.knots[piece], pm.knots[piece + 1], n)
    jss, sigma = joint_curvature(pm, u)
    ds = np.diff(u) * 0.5 * (sigma[1:] + sigma[:-1])
    return np.abs(jss).max(axis=0), (np.abs(np.diff(jss, axis=0)) / ds[:, None]).max(axis=0)


def scheme_figures(program, machine, scheme: str, detail_lines=()) -> dict:
    """Peaks, jumps and the lines of the worst peaks of J_ss over every subdivision run of the program, and the
    figures of ``line_figures`` on the blocks of the program lines ``detail_lines``."""
    blocks = motion_blocks(program, machine)
    corner = float(machine.interpolation.get("corner_deg", DEFAULT_CORNER_DEG))
    runs = split_runs(blocks, corner, "subdivision")
    opts = validate_interpolator_options("subdivision", {**dict(machine.interpolation.get("subdivision") or {}),
                                                         "scheme": scheme})
    peaks, lines, jumps, caps, steep, steep_lines, deviation, points = [], [], [], [], [], [], 0.0, 0
    per_line = {}
    jlim = machine.jmax * KINK_JERK_SHARE * machine.period_s
    t0 = time.perf_counter()
    for f, s, name in zip(runs.first.tolist(), runs.stop.tolist(), runs.interpolator):
        if name != "subdivision":
            continue
        keys = run_keys(blocks, machine, f, s)
        path = build_subdivision(keys, opts)
        deviation = max(deviation, tip_deviation_from_polyline(path, keys, n=16)[0])
        points += path.n_points
        pm = PathMeasure(path, blocks.measure[f:s], machine.kinematics, keys.joints[0], keys.tcp)
        for b in np.flatnonzero(np.isin(blocks.line[f:s], detail_lines)).tolist():
            per_line[int(blocks.line[f + b])] = line_figures(pm, b)
        knots = pm.knots
        joints_u = np.concatenate((path.quadrature_breaks(), knots[1:-1]))
        k = np.diff(knots)[np.clip(np.searchsorted(knots, joints_u, side="right") - 1, 0, knots.size - 2)]
        spans = np.sort(np.concatenate((knots, path.quadrature_breaks())))
        middle = 0.5 * (spans[1:] + spans[:-1])
        u = np.concatenate((joints_u - SIDE * k, joints_u + SIDE * k, middle))
        order = np.argsort(u, kind="stable")
        sorted_jss, sigma = joint_curvature(pm, u[order])
        jss = sorted_jss[np.argsort(order)]
        du = np.diff(u[order])
        apart = du > 1e-4 * np.diff(knots).min()          # not the two sides of one span joint
        # max_j |dJ_ss/ds| / jmax_j between neighbouring samples
        ds = 0.5 * (sigma[1:] + sigma[:-1]) * du
        rate = np.max(np.abs(np.diff(sorted_jss, axis=0)) / machine.jmax, axis=1) / ds
        steep.append(rate[apart])
        steep_lines.append(blocks.line[f + np.clip(np.searchsorted(knots, u[order][1:][apart], side="right") - 1,
                                                   0, knots.size - 2)])
        m = joints_u.size
        jump = np.abs(jss[m:2 * m] - jss[:m])
        peak = np.max(np.abs(jss), axis=1)
        block = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, knots.size - 2)
        peaks.append(peak)
        lines.append(blocks.line[f + block])
        if m:
            jumps.append(np.max(jump, axis=1))
            with np.errstate(divide="ignore"):
                caps.append(np.min(np.sqrt(jlim / np.maximum(jump, 1e-300)), axis=1))
    peak, line = np.concatenate(peaks), np.concatenate(lines)
    jump = np.concatenate(jumps) if jumps else np.zeros(0)
    cap = np.concatenate(caps) if caps else np.full(0, np.inf)
    steep, steep_lines = np.concatenate(steep), np.concatenate(steep_lines)
    worst = np.argsort(-peak)
    seen, top = set(), []
    for i in worst:
        if int(line[i]) not in seen:
            seen.add(int(line[i]))
            top.append((int(line[i]), float(peak[i])))
        if len(top) == 6:
            break
    return {"runs": len(peaks), "samples": int(peak.size), "peak": float(peak.max()), "median": float(np.median(peak)),
            "top": top, "jump": float(jump.max()) if jump.size else 0.0,
            "jump_line": int(line[np.argmax(jump)]) if jump.size else 0,
            "cap_mm_s": float(cap.min()) if cap.size else float("inf"), "deviation_mm": deviation,
            "refined_points": points, "steep_cap_mm_s": float((CURVATURE_JERK_SHARE / steep.max()) ** (1 / 3)),
            "steep_line": int(steep_lines[np.argmax(steep)]),
            "steep_cap_p99_mm_s": float((CURVATURE_JERK_SHARE / np.percentile(steep, 99.0)) ** (1 / 3)),
            "lines": per_line, "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program", nargs="?", default=str(IMPELLER))
    ap.add_argument("-m", "--machine", default="xyzac-trt")
    ap.add_argument("--lines", default="246-250", help="program lines FIRST-LAST whose blocks get the figures of "
                    "line_figures (2000 samples each)")
    args = ap.parse_args()
    first, _, last = args.lines.partition("-")
    lines = np.arange(int(first), int(last or first) + 1)
    program = parse_file(args.program)
    machine = load_machine(args.machine)
    print(f"{Path(args.program).name} on {machine.name}: J_ss = d2 joints / ds2 (1/mm, rad/mm^2)")
    for scheme in SCHEMES:
        r = scheme_figures(program, machine, scheme, lines)
        top = ", ".join(f"{line}: {value:.3g}" for line, value in r["top"])
        print(f"  {scheme}: {r['runs']} runs, {r['samples']} points; peak |J_ss| {r['peak']:.4g}, median "
              f"{r['median']:.3g}; worst peaks (line: value) {top}")
        print(f"  {scheme}: steepest change of J_ss along the path (line {r['steep_line']}) allows "
              f"v <= {r['steep_cap_mm_s']:.3g} mm/s (J_sss v^3 <= {CURVATURE_JERK_SHARE:g} jmax); the 1 % steepest "
              f"samples cap v below {r['steep_cap_p99_mm_s']:.3g} mm/s")
        print(f"  {scheme}: worst jump of J_ss across a span joint or key {r['jump']:.3g} (line {r['jump_line']}), "
              f"allowing v <= {r['cap_mm_s']:.3g} there; tip from the programmed blocks <= {r['deviation_mm']:.3g} mm; "
              f"{r['refined_points']} refined points ({r['seconds']:.1f} s)")
        names = " ".join(machine.joint_names)
        for line, (peak, rate) in sorted(r["lines"].items()):
            print(f"    line {line}: max |J_ss| ({names}) {np.array2string(peak, precision=3)}, max |dJ_ss/ds| "
                  f"{np.array2string(rate, precision=1)}")


if __name__ == "__main__":
    main()
