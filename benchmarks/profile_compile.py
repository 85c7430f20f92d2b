"""Which numba kernels one ``cncmotion convert`` compiles, with an empty cache, and the CPU each compile costs.

    python benchmarks/profile_compile.py [-i linear biarc subdivision] [PROGRAM] [-m MACHINE] [--top N]

Each interpolator's conversion runs in a fresh child process whose ``NUMBA_CACHE_DIR`` is a new empty directory,
with a listener on numba's ``numba:compile`` events (one per dispatcher and signature compiled).  A kernel that
calls another (not inlined) kernel compiles the callee inside its own compile, so each row gives the inclusive
CPU (the whole event) and the exclusive CPU (minus the nested compiles); the exclusive figures add up to the
compile total.  ``LLVM`` is the part of the exclusive CPU spent in llvmlite calls (optimisation and machine code;
the rest is numba's typing and lowering in Python).  Rows are one per kernel, with the number of signatures it was compiled for and those
signatures; ``--signatures`` prints one row per signature instead; ``--after-warmup`` runs ``cncmotion warmup``
in the fresh cache first, so the rows are what a conversion still compiles after it.  The totals line gives the child's whole
CPU, the compile CPU and the rest (imports, the conversion itself, cache writes).  Prints figures; asserts
nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "square-ac.ngc"

CHILD = r"""
import json, sys, time
from numba.core import event

records, stack = [], []
llvm = {"start": None}

class Listener(event.Listener):
    def on_start(self, ev):
        stack.append([time.process_time(), 0.0, 0.0])

    def on_end(self, ev):
        start, nested, in_llvm = stack.pop()
        took = time.process_time() - start
        if stack:
            stack[-1][1] += took
        d = ev.data["dispatcher"]
        fn = d.py_func
        records.append({"kernel": f"{fn.__module__}.{fn.__qualname__}",
                        "signature": ", ".join(str(a) for a in ev.data["args"]),
                        "inclusive": took, "exclusive": took - nested, "llvm": in_llvm,
                        "depth": len(stack)})


class LlvmListener(event.Listener):
    # LLVM's part of a compile (numba's "numba:llvm_lock" events), charged to the innermost compile
    def on_start(self, ev):
        llvm["start"] = time.process_time()

    def on_end(self, ev):
        if stack and llvm["start"] is not None:
            stack[-1][2] += time.process_time() - llvm["start"]
        llvm["start"] = None


event.register("numba:compile", Listener())
event.register("numba:llvm_lock", LlvmListener())
from cncmotion.cli import main
try:
    main(sys.argv[2:])
except SystemExit:
    pass
with open(sys.argv[1], "w") as fh:
    json.dump({"records": records, "cpu": time.process_time()}, fh)
"""


def profile(interpolator, program, machine, tmp, warmup_args=None):
    cache = tmp / f"cache-{interpolator}"
    cache.mkdir()
    out = tmp / f"{interpolator}.json"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    if warmup_args is not None:
        subprocess.run([sys.executable, "-m", "cncmotion", "warmup", *warmup_args, "-q"], env=env, check=True,
                       cwd=ROOT)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", CHILD, str(out), "convert", str(program), "-m", machine,
                    "-i", interpolator, "-f", "halstreamer", "-o", str(tmp / f"{interpolator}.txt"), "-q"],
                   env=env, check=True, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, json.loads(out.read_text())["records"]


def short(name):
    return name.removeprefix("cncmotion.")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("program", nargs="?", default=str(PROGRAM))
    parser.add_argument("-m", "--machine", default="xyzac-trt")
    parser.add_argument("-i", "--interpolator", nargs="+", default=["linear", "biarc", "subdivision"])
    parser.add_argument("--top", type=int, default=0, help="print only the N costliest kernels (0: all)")
    parser.add_argument("--signatures", action="store_true", help="one row per compiled signature")
    parser.add_argument("--after-warmup", nargs="*", metavar="WARMUP_ARG", default=None,
                        help="first run `cncmotion warmup WARMUP_ARG...` in the fresh cache (no arguments: "
                             "`-i INTERPOLATOR -m MACHINE`), then profile what the conversion still compiles")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} CPUs, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory(prefix="profile_compile_") as tmp:
        for name in args.interpolator:
            warmup_args = args.after_warmup
            if warmup_args == []:
                warmup_args = ["-i", name, "-m", args.machine]
            cpu, records = profile(name, args.program, args.machine, Path(tmp), warmup_args)
            compile_cpu = sum(r["exclusive"] for r in records)
            kernels = {}
            for r in records:
                k = kernels.setdefault(r["kernel"], {"exclusive": 0.0, "inclusive": 0.0, "llvm": 0.0, "signatures": []})
                k["llvm"] += r["llvm"]
                k["exclusive"] += r["exclusive"]
                k["inclusive"] += r["inclusive"]
                k["signatures"].append(r["signature"])
            llvm_cpu = sum(r["llvm"] for r in records)
            print(f"\n{name}: {len(records)} compiles of {len(kernels)} kernels; child CPU {cpu:.2f} s, "
                  f"compiling {compile_cpu:.2f} s (in LLVM {llvm_cpu:.2f} s), the rest {cpu - compile_cpu:.2f} s")
            if args.signatures:
                rows = sorted(records, key=lambda r: -r["exclusive"])
                rows = rows[:args.top] if args.top else rows
                for r in rows:
                    print(f"  {r['exclusive']:7.2f} s {r['inclusive']:7.2f} s incl {r['llvm']:6.2f} s LLVM  "
                          f"{short(r['kernel'])}"
                          f"({r['signature']})")
                continue
            rows = sorted(kernels.items(), key=lambda kv: -kv[1]["exclusive"])
            rows = rows[:args.top] if args.top else rows
            print(f"  {'excl CPU':>9} {'incl CPU':>9} {'LLVM':>7} {'sigs':>4}  kernel")
            for kname, k in rows:
                sigs = k["signatures"]
                print(f"  {k['exclusive']:8.2f}s {k['inclusive']:8.2f}s {k['llvm']:6.2f}s {len(sigs):>4}  {short(kname)}")
                if len(sigs) > 1:
                    for s in sigs:
                        print(f"  {'':>32}    ({s})")


if __name__ == "__main__":
    main()
