"""CPU time per stage of one ``cncmotion convert``, from cProfile with a process-time clock.

    python benchmarks/profile_stages.py [PROGRAM] [-m MACHINE] [-i linear biarc subdivision] [-f halstreamer]
                                        [--top 25]

Each interpolator is converted in a fresh child process (the numba cache warm: run a conversion once before),
under ``cProfile.Profile(time.process_time)``; the cumulative CPU seconds of the functions that make up each
stage are printed (the numba kernels inside a stage show as one frame, so they count towards the stage that
calls them; the indented "of which" rows are parts of the stage above, not added to the rest), then the
``--top`` functions by their own time; beside each stage its figure before session 9's speed work (``PREVIOUS``:
the code at 9991e07, measured the same way) and, on the first line, session 8's breakdown.  cProfile adds its
overhead to many small calls, so the figures are for where the time goes, not for throughput
(``bench_convert.py`` prints that).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMPELLER = ROOT.parent / "shared" / "ncfiles" / "linuxcnc_impeller-7bl-xyzac.ngc"

# stage -> (module path suffix, function name): the stage's cumulative time is the sum over its functions
STAGES = [
    ("parse", [("cncmotion/gcode/__init__.py", "parse_file"), ("cncmotion/gcode/program.py", "parse_file")]),
    ("blocks", [("cncmotion/blocks/segment.py", "motion_blocks")]),
    ("corner runs", [("cncmotion/blocks/corners.py", "reduced_runs")]),
    ("paths (reduction)", [("cncmotion/pipeline.py", "build_measures"), ("cncmotion/pipeline.py", "_build_paths")]),
    ("time law", [("cncmotion/timelaw/plan.py", "plan_time_law")]),      # with the sampling, IK and checks
    ("  of which grid", [("cncmotion/timelaw/grid.py", "_grid_and_chains")]),
    ("  of which FIR choice", [("cncmotion/timelaw/plan.py", "fastest_fir")]),
    ("  of which sampling+checks", [("cncmotion/timelaw/plan.py", "_replan_until_within")]),
    ("emit", [("cncmotion/emit/__init__.py", "write_stream"), ("cncmotion/streaming.py", "write_to")]),
]

# the stage figures (CPU s under cProfile, impeller, xyzac-trt, halstreamer) printed beside this run's: issue 15's
# session 8 breakdown (whole process 8.5-9.8 s CPU without the profiler) and the code before session 9's speed work
# (9991e07: before the compiled measure arguments, the skipped BLAS probe, the faster %g text and the malloc
# settings; load 4-5, so about +-10 % between runs)
PREVIOUS_NOTE = ("session 8: time law 6.5-6.9 s (grid 2.6-3.0, FIR choice 2.5-2.7, sampling + checks 1.0-1.4), "
                 "about 2 s fixed per process (imports 0.9, numba cache load 1.2)")
PREVIOUS = {
    "linear": {"total": 11.90, "paths (reduction)": 0.84, "time law": 5.95, "  of which grid": 2.96,
               "  of which FIR choice": 1.77, "  of which sampling+checks": 1.02, "emit": 0.74,
               "other (imports, ...)": 4.36},
    "biarc": {"total": 13.48, "corner runs": 0.35, "paths (reduction)": 1.70, "time law": 6.41,
              "  of which grid": 2.59, "  of which FIR choice": 2.31, "  of which sampling+checks": 1.23,
              "emit": 0.77, "other (imports, ...)": 4.25},
    "subdivision": {"total": 13.56, "corner runs": 0.34, "paths (reduction)": 2.20, "time law": 5.99,
                    "  of which grid": 2.28, "  of which FIR choice": 2.32, "  of which sampling+checks": 1.13,
                    "emit": 0.75, "other (imports, ...)": 4.28},
}

CHILD = r"""
import cProfile, json, pstats, sys, time
prof = cProfile.Profile(time.process_time)
from cncmotion.cli import main, tune_malloc
tune_malloc()                      # as the console entry does
prof.enable()
try:
    main(sys.argv[2:])
except SystemExit:
    pass
prof.disable()
st = pstats.Stats(prof)
rows = [[f, l, n, cc, nc, tt, ct] for (f, l, n), (cc, nc, tt, ct, _) in st.stats.items()]
with open(sys.argv[1], "w") as fh:
    json.dump({"total": st.total_tt, "rows": rows}, fh)
"""


def profile(program, machine, interpolator, fmt, out_dir):
    dump = out_dir / f"profile-{interpolator}.json"
    out = out_dir / f"stream-{interpolator}.{ 'txt' if fmt == 'halstreamer' else fmt}"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    subprocess.run([sys.executable, "-c", CHILD, str(dump), "convert", str(program), "-m", machine, "-i",
                    interpolator, "-f", fmt, "-o", str(out), "-q"], check=True, env=env)
    data = json.loads(dump.read_text())
    out.unlink(missing_ok=True)
    Path(str(out) + ".json").unlink(missing_ok=True)
    dump.unlink()
    return data


def stage_times(data):
    cum = {}
    for f, _line, name, _cc, _nc, _tt, ct in data["rows"]:
        for stage, funcs in STAGES:
            for suffix, fname in funcs:
                if name == fname and f.endswith(suffix):
                    cum[stage] = cum.get(stage, 0.0) + ct
    return cum


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program", nargs="?", default=str(IMPELLER))
    ap.add_argument("-m", "--machine", default="xyzac-trt")
    ap.add_argument("-i", "--interpolators", nargs="+", default=["linear", "biarc", "subdivision"])
    ap.add_argument("-f", "--format", default="halstreamer")
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args(argv)
    if not Path(args.program).exists():
        raise SystemExit(f"{args.program} not found")
    import tempfile
    print(f"previous: {PREVIOUS_NOTE}")
    with tempfile.TemporaryDirectory(prefix="cncmotion-profile-") as tmp:
        for name in args.interpolators:
            data = profile(args.program, args.machine, name, args.format, Path(tmp))
            cum = stage_times(data)
            print(f"{name}: {data['total']:.2f} s CPU under cProfile ({Path(args.program).name}, {args.machine}, "
                  f"{args.format}); load {os.getloadavg()[0]:.1f}")
            before = PREVIOUS.get(name, {})
            if before:
                print(f"  {'':20s} {'now':>9s}  {'share':>7s}  {'9991e07':>9s}")

            def row(label, value):
                was = f"  {before[label]:7.2f} s" if label in before else ""
                print(f"  {label:20s} {value:7.2f} s  {100 * value / data['total']:5.1f} %{was}")
            row("total", data["total"])
            for stage, _ in STAGES:
                if stage in cum:
                    row(stage, cum[stage])
            rest = data["total"] - sum(v for k, v in cum.items() if not k.startswith(" "))
            row("other (imports, ...)", rest)
            if args.top:
                print(f"  top {args.top} by own time:")
                rows = sorted(data["rows"], key=lambda r: -r[5])[:args.top]
                for f, line, fname, _cc, nc, tt, ct in rows:
                    short = f.split("cncmotion/", 1)[-1] if "cncmotion/" in f else os.path.basename(f)
                    print(f"    {tt:7.2f} s own {ct:7.2f} s cum {nc:8d} calls  {short}:{line}({fname})")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
