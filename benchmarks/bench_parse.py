"""Parse throughput and peak memory of cncmotion's G-code reader beside LinuxCNC's ``rs274 -g``.

    python benchmarks/bench_parse.py [--lines 1000000] [--repeat 3] [--keep DIR] [--loop 200000]

Writes a 5-axis program (X Y Z A C on every G1, spaces between letter and value, G93 inverse time and
G94 sections, a comment every 50 lines, C unwrapped past 360: the shape of a CAM post such as
LinuxCNC's impeller demo) into a temporary directory, then runs each reader in a fresh child process
and prints lines/s (best and median of the repeats; wall and CPU time, the CPU time split into user
and system time, the system time being mostly page faults of fresh memory) and the child's peak
resident memory (ru_maxrss, the largest of the repeats).  ``rs274``'s
output goes to /dev/null.  Figures, not assertions: the machine may be shared.

Then a program of parameters and an o-word loop (``--loop`` iterations of a 5-axis G1 whose words are
expressions, with a subroutine call every iteration: the executing interpreter's path) is read the same
way and beside rs274, in executed blocks per second.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time


def write_program(path, n_lines, seed=1):
    import numpy as np  # only in the writer child: the parent stays small, so children's ru_maxrss is theirs

    rng = np.random.default_rng(seed)
    n = (n_lines - 8) * 50 // 51  # G1 lines; one comment line every 50 of them
    t = np.linspace(0, 400 * np.pi, n)
    x = 30 * np.cos(t) + rng.normal(0, 0.01, n)
    y = 30 * np.sin(t) + rng.normal(0, 0.01, n)
    z = np.linspace(40, -2, n)
    a = -45 + 30 * np.sin(t / 7)
    c = np.degrees(t) * 0.25
    feed = rng.integers(100, 400, n)
    with open(path, "w") as f:
        f.write("(cncmotion parse benchmark)\nG21 G90 G17 G40 G49 G54\n(no M428: rs274 has no remaps here)\nS600 M3\nG93\n")
        f.write(f"G0 X{x[0]:8.3f} Y{y[0]:8.3f} Z{z[0]:8.3f} A{a[0]:8.3f} C{c[0]:8.3f}\n")
        chunk = 100_000
        for lo in range(1, n, chunk):
            hi = min(n, lo + chunk)
            rows = []
            for k in range(lo, hi):
                if k % 50 == 0:
                    rows.append(f"( pass {k} )")
                rows.append(f"G1 X{x[k]:8.3f} Y{y[k]:8.3f} Z{z[k]:8.3f} A{a[k]:8.3f} C{c[k]:9.3f} F{feed[k]}")
            f.write("\n".join(rows) + "\n")
        f.write("M5\n(end)\nM30\n")
    with open(path, "rb") as f:
        count = sum(1 for _ in f)
    if count < n_lines:  # pad to the exact size with comment lines after the header
        with open(path, "rb") as f:
            text = f.read()
        head, _, rest = text.partition(b"G93\n")
        text = head + b"G93\n" + b"(pad)\n" * (n_lines - count) + rest
        with open(path, "wb") as f:
            f.write(text)
        count = n_lines
    return count


CHILD = textwrap.dedent("""
    import json, resource, sys, time
    import cncmotion.gcode as g
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t0, c0 = time.perf_counter(), time.process_time()
    prog = g.parse_file(sys.argv[1])
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"wall": wall, "cpu": cpu, "blocks": prog.n_blocks, "rss_kb": r1.ru_maxrss,
                      "rss_import_kb": r0.ru_maxrss, "user": r1.ru_utime - r0.ru_utime,
                      "sys": r1.ru_stime - r0.ru_stime, "faults": r1.ru_minflt - r0.ru_minflt}))
""")

CHILD_TRACEMALLOC = textwrap.dedent("""
    import json, sys, tracemalloc
    import cncmotion.gcode as g
    tracemalloc.start()
    prog = g.parse_file(sys.argv[1])
    current, peak = tracemalloc.get_traced_memory()
    print(json.dumps({"peak": peak, "kept": current}))
""")

RS274_CHILD = textwrap.dedent("""
    import json, resource, subprocess, sys, time
    t0 = time.perf_counter()
    with open("/dev/null", "w") as out:
        rc = subprocess.run([sys.argv[1], "-g", sys.argv[2]], stdin=subprocess.DEVNULL, stdout=out,
                            stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(json.dumps({"wall": wall, "cpu": ru.ru_utime + ru.ru_stime, "rss_kb": ru.ru_maxrss, "rc": rc}))
""")


def run_child(code, *args):
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


LOOP_PROGRAM = """(cncmotion parse benchmark: parameters, expressions, a loop and a subroutine)
G21 G90 G17 G94 F1000
o<step> sub
  #<a> = [#1 * 0.01]
  G1 X[30 * COS[#<a> * 57.29578]] Y[30 * SIN[#<a> * 57.29578]] Z[40 - #1 * 0.0002] A[-45 + 30 * SIN[#1 / 7]] C[#1 * 0.25]
o<step> endsub
#1 = 0
o100 while [#1 LT {n}]
  o<step> call [#1]
  #1 = [#1 + 1]
o100 endwhile
M30
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", help="write the program here instead of a temporary directory")
    ap.add_argument("--loop", type=int, default=200_000, help="iterations of the loop program (0: skip it)")
    ap.add_argument("--write-only", metavar="PATH", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.write_only:
        print(write_program(args.write_only, args.lines))
        return
    tmp = args.keep or tempfile.mkdtemp(prefix="cncmotion-bench-")
    path = os.path.join(tmp, "bench-5axis.ngc")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--lines", str(args.lines),
                          "--write-only", path], capture_output=True, text=True, check=True)
    n_lines = int(out.stdout.split()[-1])
    size = os.path.getsize(path)
    print(f"program: {path}: {n_lines} lines, {size / 1e6:.1f} MB (written in {time.perf_counter() - t0:.1f} s)")
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")

    runs = [run_child(CHILD, path) for _ in range(args.repeat)]
    best = min(runs, key=lambda r: r["wall"])
    best_cpu = min(runs, key=lambda r: r["cpu"])
    mem = run_child(CHILD_TRACEMALLOC, path)
    median_wall = statistics.median(r["wall"] for r in runs)
    median_cpu = statistics.median(r["cpu"] for r in runs)
    print(f"cncmotion.gcode.parse_file: {best['blocks']} blocks; best of {args.repeat}: "
          f"{n_lines / best['wall'] / 1e6:.2f} M lines/s wall ({best['wall']:.2f} s), "
          f"{n_lines / best_cpu['cpu'] / 1e6:.2f} M lines/s CPU ({best_cpu['cpu']:.2f} s = user "
          f"{best_cpu['user']:.2f} + system {best_cpu['sys']:.2f}, {best_cpu['faults'] / 1e3:.0f} k page faults)")
    print(f"  median of {args.repeat}: {n_lines / median_wall / 1e6:.2f} M lines/s wall ({median_wall:.2f} s), "
          f"{n_lines / median_cpu / 1e6:.2f} M lines/s CPU ({median_cpu:.2f} s)")
    print(f"  peak RSS {max(r['rss_kb'] for r in runs) / 1024:.0f} MiB (after importing Python + numpy + "
          f"cncmotion: {best['rss_import_kb'] / 1024:.0f} MiB); tracemalloc peak {mem['peak'] / 2**20:.0f} MiB, "
          f"Program kept {mem['kept'] / 2**20:.0f} MiB = {mem['kept'] / best['blocks']:.0f} bytes/block")

    rs274 = shutil.which("rs274")
    if rs274 is None:
        print("rs274: not installed (Debian package linuxcnc-uspace); skipped")
    else:
        r = run_child(RS274_CHILD, rs274, path)
        status = "" if r["rc"] == 0 else f" (exit status {r['rc']})"
        print(f"LinuxCNC rs274 -g{status}: {n_lines / r['wall'] / 1e6:.2f} M lines/s wall ({r['wall']:.2f} s), "
              f"{n_lines / r['cpu'] / 1e6:.2f} M lines/s CPU ({r['cpu']:.2f} s); peak RSS {r['rss_kb'] / 1024:.0f} MiB")
    if args.loop:
        loop_path = os.path.join(tmp, "bench-loop.ngc")
        with open(loop_path, "w") as f:
            f.write(LOOP_PROGRAM.format(n=args.loop))
        r = run_child(CHILD, loop_path)
        print(f"loop program ({args.loop} iterations, executing interpreter): {r['blocks']} blocks in "
              f"{r['wall']:.2f} s wall = {r['blocks'] / r['wall'] / 1e3:.0f} k blocks/s, {r['cpu']:.2f} s CPU; "
              f"peak RSS {r['rss_kb'] / 1024:.0f} MiB")
        if rs274 is not None:
            r = run_child(RS274_CHILD, rs274, loop_path)
            print(f"LinuxCNC rs274 -g on it: {r['wall']:.2f} s wall, {r['cpu']:.2f} s CPU")
    print(f"machine: load average {os.getloadavg()[0]:.2f} at the end")
    if not args.keep:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
