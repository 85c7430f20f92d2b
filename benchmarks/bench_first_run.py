"""First-run figures of issue 15 item 3 (prints figures; asserts nothing).

For each interpolator, with an empty numba kernel cache (``NUMBA_CACHE_DIR`` pointed at a fresh temporary
directory, which numba prefers to the package's ``__pycache__``), times in child processes:

* ``first``: the first ``cncmotion convert`` of ``programs/square-ac.ngc`` on xyzac-trt (compiles what it uses);
* ``warm``: the same conversion again (loads the cached kernels);
* with ``--warmup``, in another fresh cache: ``cncmotion warmup -i NAME`` and then the conversion, which should
  cost what the warm one does;
* with ``--quick-start``, in one more fresh cache: ``cncmotion warmup`` (every interpolator on every shipped
  machine, as the README's first command runs it) once, then each interpolator's first conversion after it.

CPU is the child's user + system time, wall its elapsed time; ``overhead`` is first minus warm.  The machine the
figures come from is named in the output (CPU count, load average), since a loaded machine stretches wall time.

Usage: ``python benchmarks/bench_first_run.py [-i NAME]... [--warmup] [--quick-start]``
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "square-ac.ngc"
MACHINE = ROOT / "machines" / "xyzac-trt.yaml"
INTERPOLATORS = ("linear", "biarc", "subdivision")


def run_child(args, cache_dir):
    """(CPU s, wall s) of one ``python -m cncmotion ARGS`` with the kernel cache in CACHE_DIR."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cncmotion", *args], env=env, check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def convert_args(name, output):
    return ["convert", str(PROGRAM), "-m", str(MACHINE), "-i", name, "-f", "halstreamer", "-o", str(output), "-q"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-i", "--interpolator", action="append", choices=INTERPOLATORS)
    parser.add_argument("--warmup", action="store_true", help="also time `cncmotion warmup -i NAME` then a conversion")
    parser.add_argument("--quick-start", action="store_true",
                        help="also time `cncmotion warmup` (all, as the README's first command) then each conversion")
    args = parser.parse_args()
    names = args.interpolator or list(INTERPOLATORS)
    print(f"machine: {os.cpu_count()} CPUs, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}"
          f" (a shared, loaded machine stretches wall time; CPU is the steadier figure)")
    print(f"program: {PROGRAM.relative_to(ROOT)} on {MACHINE.stem}, numba cache emptied per interpolator")
    header = f"{'interpolator':<13}{'first CPU':>10}{'wall':>8}{'warm CPU':>10}{'wall':>8}{'overhead CPU':>14}{'wall':>8}"
    if args.warmup:
        header += f"{'warmup CPU':>12}{'then CPU':>10}{'wall':>8}"
    print(header)
    with tempfile.TemporaryDirectory(prefix="bench_first_run_") as tmp:
        tmp = Path(tmp)
        for name in names:
            cache = tmp / f"cache-{name}"
            cache.mkdir()
            output = tmp / f"{name}.txt"
            first = run_child(convert_args(name, output), cache)
            warm = run_child(convert_args(name, output), cache)
            line = (f"{name:<13}{first[0]:>9.2f}s{first[1]:>7.2f}s{warm[0]:>9.2f}s{warm[1]:>7.2f}s"
                    f"{first[0] - warm[0]:>13.2f}s{first[1] - warm[1]:>7.2f}s")
            if args.warmup:
                cache = tmp / f"cache-warmup-{name}"
                cache.mkdir()
                warmup = run_child(["warmup", "-i", name], cache)
                then = run_child(convert_args(name, output), cache)
                line += f"{warmup[0]:>11.2f}s{then[0]:>9.2f}s{then[1]:>7.2f}s"
            print(line, flush=True)
        if args.quick_start:
            cache = tmp / "cache-quick-start"
            cache.mkdir()
            cpu, wall = run_child(["warmup", "-q"], cache)
            print(f"quick start: `cncmotion warmup` (every interpolator, every shipped machine) {cpu:.2f}s CPU "
                  f"{wall:.2f}s wall; then the first conversion:", flush=True)
            for name in names:
                cpu, wall = run_child(convert_args(name, tmp / f"{name}.txt"), cache)
                print(f"{name:<13}{cpu:>9.2f}s{wall:>7.2f}s", flush=True)


if __name__ == "__main__":
    main()
