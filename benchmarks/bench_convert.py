"""End-to-end conversion throughput and peak memory: program text -> joint stream file.

    python benchmarks/bench_convert.py [--lines 1000000] [--interpolator linear] [--skip-impeller] [--keep DIR]
    python benchmarks/bench_convert.py --throughput-only [--blocks-lines 200000] [--repeat 1]

``--throughput`` (and ``--throughput-only``, which skips the rest): the impeller converted to halstreamer text
by every interpolator in a child process (after one warm-up conversion of square-ac per interpolator, so the
numba cache is warm), samples/s on the wall clock and per CPU second of the child (user + system from
``resource.getrusage(RUSAGE_CHILDREN)``), and ``cncmotion blocks --format csv`` against ``rs274 -g`` on
bench_parse's generated 5-axis program of ``--blocks-lines`` lines, both end to end in children; each figure is
printed beside the previous ones (``PREVIOUS``) and with the load average, which stretches wall times on the
shared machine.

Two programs, each converted in a fresh child process (``cncmotion convert ... --report``) so that peak
resident memory (ru_maxrss) is the conversion's own:

* a generated ``--lines``-line 3-axis raster finish on the xyzac-trt machine (G94, rows of collinear 0.05 mm
  G1 segments, a step-over and a direction reversal at every row end, a helical arc entry every 100 rows,
  rapids between sections): every block is interpolated and time-parameterized, corners are exact stops;
* the LinuxCNC impeller demo (../shared/ncfiles/linuxcnc_impeller-7bl-xyzac.ngc, 4498 lines, G93, TCP on
  xyzac-trt via M428): its cycle time is printed beside LinuxCNC 2.9's own (1163.0 s,
  ../shared/lcnc/baselines/), with the max joint v/a/j ratios to the limits of both.

Prints samples/s and blocks/s (wall), peak memory, cycle time and the worst ratios; no assertions.
(``benchmarks/bench_parse.py``'s program is G93 at 100-400 1/min over a million 5-axis chords: about
3e5 s of motion, 3e8 samples at 1 ms, more than a joint stream in memory should be; its generator is used
here with ``--parse-program-lines`` lines instead, 3000 by default.)
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SQUARE = ROOT / "programs" / "square-ac.ngc"
# samples/s (wall) end to end on the impeller and blocks lines/s: issue 15's figures, what the code before the
# first throughput work measured here (ed1040d, user + system CPU of the child, load 6-8), what the code before
# the compiled linear / biarc-blend evaluation measured (15cb045, load 1.0-1.8), session 8's figures (whole process,
# warm, medians of paired runs) and the code before session 9's work on the measure's arguments, numba's BLAS probe,
# the %g text and the malloc settings (9991e07, medians of 4 runs paired with that session's code, load about 4),
# and the code before session 10's work on the time law's grid and FIR choice (3f9948d, whole process, medians of
# 5 runs paired with 91a872c's, load 3-8: the same streams in 0.77 / 0.83 / 0.86 x the CPU), for the lines
# printed beside
PREVIOUS = {
    "linear": "issue 15: 0.66 M/s wall quiet, 0.34 M/s loaded; ed1040d (load 7): 107 s wall, 35.2 s CPU = 0.037 M/s "
              "CPU; 15cb045 (load 1.0): 12.07 s wall, 12.58 s CPU = 0.100 M/s CPU; session 8: 8.52 s CPU = 0.148 M/s "
              "CPU; 9991e07: 12.82 s wall, 8.73 s CPU = 0.144 M/s CPU; 3f9948d: 15.85 s wall, 10.11 s CPU = "
              "0.123 M/s CPU",
    "biarc": "issue 15: 0.54 M/s wall quiet, 0.46 M/s loaded; ed1040d (load 7): 89 s wall, 35.2 s CPU = 0.040 M/s "
             "CPU; 15cb045 (load 1.4): 14.31 s wall, 12.81 s CPU = 0.100 M/s CPU; session 8: 9.12 s CPU = 0.139 M/s "
             "CPU; 9991e07: 9.33 s wall, 8.59 s CPU = 0.148 M/s CPU; 3f9948d: 10.56 s wall, 9.07 s CPU = 0.137 M/s "
             "CPU",
    "subdivision": "issue 15: 0.35 M/s wall quiet, 0.18 M/s loaded; ed1040d (load 7): 74 s wall, 25.9 s CPU = "
                   "0.054 M/s CPU; 15cb045 (load 1.8): 15.22 s wall, 9.02 s CPU = 0.142 M/s CPU; session 8: 9.77 s "
                   "CPU = 0.130 M/s CPU; 9991e07: 8.68 s wall, 8.14 s CPU = 0.156 M/s CPU; "
                   "3f9948d: 11.28 s wall, 10.84 s CPU = 0.115 M/s CPU",
    "blocks": "issue 15: 93 k lines/s wall, 1.96 x rs274 -g",
}
IMPELLER = ROOT.parent / "shared" / "ncfiles" / "linuxcnc_impeller-7bl-xyzac.ngc"
LCNC_BASELINE = ROOT.parent / "shared" / "lcnc" / "baselines" / "impeller_tcp.stats.json"
LCNC_CYCLE_S = 1163.0


def write_raster(path: Path, n_lines: int, seg_mm: float = 0.05, row_mm: float = 50.0, feed: float = 1080.0):
    """A raster finish of about ``n_lines`` lines (see the module docstring); returns the line count."""
    per_row = int(round(row_mm / seg_mm))
    rows = max(1, (n_lines - 8) // (per_row + 1))
    lines = ["(cncmotion convert benchmark: raster finish)", "G21 G90 G94 G17", "S8000 M3",
             "G0 X0 Y-50 Z5", f"G1 Z0 F{feed / 3:.0f}", f"F{feed:.0f}"]
    x = 0.0
    step = seg_mm
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
        count = len(lines)
        for r in range(rows):
            y = -50.0 + 0.1 * r
            buf = []
            direction = 1 if r % 2 == 0 else -1
            for k in range(1, per_row + 1):
                buf.append(f"X{(k * step if direction > 0 else row_mm - k * step):.3f}")
            if r % 100 == 99:
                buf.append(f"G2 X{row_mm if direction > 0 else 0:.3f} Y{y + 0.1:.3f} Z-0.1 I0 J0.05")
                buf.append("G1 Z0")
            else:
                buf.append(f"Y{y + 0.1:.3f}")
            f.write("\n".join(buf) + "\n")
            count += len(buf)
        f.write("G0 Z5\nM5\nM30\n")
        count += 3
    del x
    return count


CHILD = """
import json, resource, sys, time
from cncmotion.cli import main
t0 = time.perf_counter()
try:
    main(sys.argv[1:])
except SystemExit as e:
    code = e.code
else:
    code = 0
print(json.dumps({"wall": time.perf_counter() - t0, "rc": code,
                  "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def convert(program: Path, machine: str, out: Path, interpolator: str, fmt: str = "npy"):
    report = out.with_suffix(".json.report")
    args = [sys.executable, "-c", CHILD, "convert", str(program), "-m", machine, "-i", interpolator, "-f", fmt,
            "-o", str(out), "--report", str(report), "-q"]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(args, capture_output=True, text=True, env=env)
    if proc.returncode != 0 or not proc.stdout.strip():
        print(proc.stdout, proc.stderr, file=sys.stderr)
        raise SystemExit(f"conversion of {program} failed")
    child = json.loads(proc.stdout.strip().splitlines()[-1])
    if child["rc"] not in (0, None):
        print(proc.stderr, file=sys.stderr)
        raise SystemExit(f"conversion of {program} failed: exit {child['rc']}")
    rep = json.loads(report.read_text())
    return child, rep


def show(title: str, n_blocks: int, child: dict, rep: dict):
    wall = child["wall"]
    ratios = {q: max(j[f"ratio_{q}"] for j in rep["joints"].values()) for q in ("v", "a", "j")}
    print(f"{title}")
    print(f"  blocks {n_blocks}   samples {rep['samples']}   cycle time {rep['duration_s']:.3f} s")
    print(f"  wall {wall:.2f} s   {rep['samples'] / wall:,.0f} samples/s   {n_blocks / wall:,.0f} blocks/s   "
          f"peak RSS {child['rss_kb'] / 1024:.0f} MiB")
    print(f"  max joint ratio to limits: v {ratios['v']:.4f}  a {ratios['a']:.4f}  j {ratios['j']:.4f}   "
          f"time law {rep['time_law']}")
    for w in rep["warnings"]:
        print(f"  warning: {w[:160]}")
    return ratios


def timed_child(args, env=None):
    """(wall s, CPU s of the child: user + system, exit code) of running ``args`` with stdout to /dev/null."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(os.devnull, "wb") as null:
        rc = subprocess.run(args, stdin=subprocess.DEVNULL, stdout=null, stderr=subprocess.PIPE, env=env).returncode
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, rc


def throughput(tmp: Path, machine: str, repeat: int, blocks_lines: int, interpolators) -> None:
    """The ``--throughput`` figures (module docstring)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cli = [sys.executable, "-m", "cncmotion"]
    print(f"throughput: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at start")
    if IMPELLER.exists():
        for name in interpolators:
            out = tmp / f"impeller-{name}.txt"
            timed_child(cli + ["convert", str(SQUARE), "-m", machine, "-i", name, "-o", str(out), "-q"], env)
            best = None
            for _ in range(repeat):
                wall, cpu, rc = timed_child(cli + ["convert", str(IMPELLER), "-m", machine, "-i", name, "-o",
                                                   str(out), "-q"], env)
                if rc != 0:
                    raise SystemExit(f"impeller conversion with {name} failed: exit {rc}")
                best = (wall, cpu) if best is None or cpu < best[1] else best
            with open(out, "rb") as f:
                samples = sum(1 for line in f if not line.startswith(b"#"))
            wall, cpu = best
            print(f"impeller {name:12s} {samples} samples, halstreamer text: wall {wall:6.2f} s = "
                  f"{samples / wall / 1e6:.3f} M samples/s; CPU {cpu:6.2f} s = {samples / cpu / 1e6:.3f} M samples/s "
                  f"(load {os.getloadavg()[0]:.1f})")
            print(f"  previous: {PREVIOUS[name]}")
            out.unlink()
    else:
        print(f"(impeller skipped: {IMPELLER} not found)")
    if not blocks_lines:
        return
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_parse import write_program
    program = tmp / "blocks_bench.ngc"
    write_program(program, blocks_lines)
    n_lines = sum(1 for _ in open(program))
    wall_b, cpu_b, rc = timed_child(cli + ["blocks", str(program), "--format", "csv", "-o", str(tmp / "b.csv")], env)
    if rc != 0:
        raise SystemExit(f"cncmotion blocks failed: exit {rc}")
    line = (f"blocks --format csv, {n_lines} lines (bench_parse's program): wall {wall_b:.2f} s = "
            f"{n_lines / wall_b / 1e3:.0f} k lines/s, CPU {cpu_b:.2f} s = {n_lines / cpu_b / 1e3:.0f} k lines/s")
    rs274 = shutil.which("rs274")
    if rs274:
        wall_r, cpu_r, rc = timed_child([rs274, "-g", str(program)], dict(os.environ, HOME=str(tmp)))
        line += (f"\n  rs274 -g: wall {wall_r:.2f} s, CPU {cpu_r:.2f} s{'' if rc == 0 else f' (exit {rc})'}; "
                 f"blocks is {wall_r / wall_b:.2f} x rs274 -g on the wall clock, {cpu_r / cpu_b:.2f} x in CPU")
    else:
        line += "\n  rs274: not installed (Debian package linuxcnc-uspace)"
    print(line)
    print(f"  previous: {PREVIOUS['blocks']} (load {os.getloadavg()[0]:.1f})")
    (tmp / "b.csv").unlink(missing_ok=True)
    program.unlink()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lines", type=int, default=1_000_000)
    ap.add_argument("--parse-program-lines", type=int, default=3000)
    ap.add_argument("--interpolator", default="linear")
    ap.add_argument("--skip-impeller", action="store_true")
    ap.add_argument("--keep", default=None)
    ap.add_argument("--throughput", action="store_true", help="also the per-interpolator and blocks figures")
    ap.add_argument("--throughput-only", action="store_true", help="only those (module docstring)")
    ap.add_argument("--interpolators", nargs="*", default=["linear", "biarc", "subdivision"])
    ap.add_argument("--repeat", type=int, default=1, help="impeller conversions per interpolator (least CPU kept)")
    ap.add_argument("--blocks-lines", type=int, default=200_000)
    args = ap.parse_args()
    machine = str(ROOT / "machines" / "xyzac-trt.yaml")
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_convert_"))
    tmp.mkdir(parents=True, exist_ok=True)
    if args.throughput or args.throughput_only:
        throughput(tmp, machine, args.repeat, args.blocks_lines, args.interpolators)
        if args.throughput_only:
            if not args.keep:
                shutil.rmtree(tmp)
            return
    sys.path.insert(0, str(ROOT))
    from cncmotion.gcode import parse_file

    raster = tmp / "raster.ngc"
    t0 = time.perf_counter()
    n_lines = write_raster(raster, args.lines)
    print(f"generated {raster} ({n_lines} lines) in {time.perf_counter() - t0:.1f} s")
    n_blocks = parse_file(raster).n_blocks
    child, rep = convert(raster, machine, tmp / "raster.npy", args.interpolator)
    show(f"raster finish, {n_lines} lines, {args.interpolator}, xyzac-trt", n_blocks, child, rep)

    try:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from bench_parse import write_program
    except ImportError:
        write_program = None
    if write_program is not None and args.parse_program_lines:
        helix = tmp / "parse_bench.ngc"
        write_program(helix, args.parse_program_lines)
        n_blocks = parse_file(helix).n_blocks
        child, rep = convert(helix, machine, tmp / "helix.npy", args.interpolator)
        show(f"bench_parse 5-axis G93 program, {args.parse_program_lines} lines, joint coordinates", n_blocks,
             child, rep)

    if not args.skip_impeller:
        if not IMPELLER.exists():
            print(f"(impeller skipped: {IMPELLER} not found)")
            return
        n_blocks = parse_file(IMPELLER).n_blocks
        child, rep = convert(IMPELLER, machine, tmp / "impeller.npy", args.interpolator)
        show(f"impeller (TCP, G93), {args.interpolator}", n_blocks, child, rep)
        lc = f"LinuxCNC 2.9: cycle time {LCNC_CYCLE_S:.1f} s"
        if LCNC_BASELINE.exists():
            lc += f" (baseline file {LCNC_BASELINE.name}; joint v up to 1.83x and a up to 1.63x its INI limits)"
        print(f"  {lc}; cncmotion {rep['duration_s']:.1f} s = {rep['duration_s'] / LCNC_CYCLE_S:.3f} x")
    if not args.keep:
        for p in tmp.iterdir():
            p.unlink()
        tmp.rmdir()


if __name__ == "__main__":
    main()
