"""Peak memory of ``cncmotion convert`` against program length: streamed windows against the whole-program plan.

    nice python benchmarks/bench_memory.py [--blocks 100000,1000000,10000000] [--whole ''] [--blocks-csv 1000000]
                                           [--limit-gb 8] [--keep DIR]

The program is a generated 3-axis "zig" raster finish on the xyzbc-trt machine: rows of 1000 collinear 0.05 mm
G1 blocks in +X at F1200 (20 mm/s, X's velocity limit), each row left by a retract, a rapid back and a plunge
(G0 Z0.5, G0 X0 Y.., G1 Z0), so the machine rests at every row end; rows 0.1 mm apart, 1000 rows a layer, layers
0.01 mm apart in Z.  Each conversion runs in a child process (``cncmotion convert ... -f npy``); its peak
resident memory is the child's ``ru_maxrss``, and the child is stopped when its resident memory passes
``--limit-gb`` (other engineers share the machine).  ``--whole N`` also converts the N-block program with
``--report``, which plans the whole program at once (the memory of the code before the windows);
``--blocks-csv N`` also lists the N-block program's blocks (``cncmotion blocks --format csv``).  The machine's
own 1 ms period: the 10 M-block raster is 59 M samples, 755 s of wall time on the 2 loaded cores.

``convert`` reads the program a chunk of lines at a time (``gcode.ProgramChunks``) and holds a buffer of its
motion blocks (``pipeline.RollingMotion``), so its peak should not grow with the program.

Prints, per program: blocks, samples, wall time, peak RSS, RSS per block, and the figure measured before
(``PREVIOUS``); no assertions.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_convert import CHILD   # the same child process: convert's CLI, its wall time, exit code and ru_maxrss

ROOT = Path(__file__).resolve().parents[1]
ROW_BLOCKS = 1000
SEG_MM = 0.05
FEED = 1200.0
# peak RSS MiB measured before the chunked reading (the Program and the MotionBlocks held whole): windows by
# bench_memory on f4ac554 (the README's figure); blocks by this benchmark's child on 15cb045 (11.8 s wall, the
# same CSV byte for byte); 10 M was never run
PREVIOUS = {("windows", 1000000): 848, ("blocks", 1000000): 705}


def write_zig_raster(path: Path, n_blocks: int) -> int:
    """The raster of about ``n_blocks`` motion blocks (module docstring); returns its motion block count."""
    rows = max(1, n_blocks // (ROW_BLOCKS + 3))
    count = 0
    with open(path, "w") as f:
        f.write("(cncmotion bench_memory: zig raster)\nG21 G90 G94 G17\nS8000 M3\nG0 X0 Y-50 Z0.5\n")
        for r in range(rows):
            layer, row = divmod(r, 1000)
            y = -50.0 + 0.1 * row
            z = -0.01 * layer
            head = f"G0 Z0.5\nG0 X0 Y{y:.3f}\nG1 Z{z:.3f} F{FEED:.0f}\n" if r else f"G1 Z{z:.3f} F{FEED:.0f}\n"
            f.write(head + "\n".join(f"X{k * SEG_MM:.3f}" for k in range(1, ROW_BLOCKS + 1)) + "\n")
            count += ROW_BLOCKS + (3 if r else 1)
        f.write("G0 Z5\nM5\nM30\n")
    return count + 1


def rss_kb(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def convert(program: Path, out: Path, limit_kb: int, mode: str):
    if mode == "blocks":
        args = [sys.executable, "-c", CHILD, "blocks", str(program), "--format", "csv", "-o", str(out)]
    else:
        args = [sys.executable, "-c", CHILD, "convert", str(program), "-m", "xyzbc-trt", "-f", "npy", "-o",
                str(out), "-q", "--max-samples", "1000000000", "--max-motion-hours", "1000", "--max-grid-points",
                "1000000000"]
    if mode == "whole":
        args += ["--report", str(out) + ".report"]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: os.nice(10))
    peak = 0
    while proc.poll() is None:
        peak = max(peak, rss_kb(proc.pid))
        if peak > limit_kb:
            proc.kill()
            proc.wait()
            return None, f"stopped: resident memory passed {limit_kb / 2 ** 20:.1f} GiB"
        time.sleep(0.5)
    out_text, err_text = proc.communicate()
    if proc.returncode != 0 or not out_text.strip():
        return None, f"failed: {err_text.strip()[-300:]}"
    child = json.loads(out_text.strip().splitlines()[-1])
    if child["rc"] not in (0, None):
        return None, f"failed: exit {child['rc']}: {err_text.strip()[-300:]}"
    if mode == "blocks":
        with open(out, "rb") as f:
            child["samples"] = sum(block.count(b"\n") for block in iter(lambda: f.read(1 << 20), b"")) - 1
        return child, ""
    import numpy as np
    child["samples"] = int(np.load(out, mmap_mode="r").shape[0])
    return child, ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", default="100000,1000000,10000000")
    ap.add_argument("--whole", default="", help="comma-separated block counts also planned whole ('' none)")
    ap.add_argument("--blocks-csv", default="1000000", help="block counts also listed by `blocks` ('' none)")
    ap.add_argument("--limit-gb", type=float, default=8.0)
    ap.add_argument("--keep", default=None)
    args = ap.parse_args()
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_memory_"))
    tmp.mkdir(parents=True, exist_ok=True)
    limit_kb = int(args.limit_gb * 2 ** 20)
    whole = {int(n) for n in args.whole.split(",") if n}
    listed = {int(n) for n in args.blocks_csv.split(",") if n}
    print(f"zig raster on xyzbc-trt, rows of {ROW_BLOCKS} x {SEG_MM} mm at F{FEED:.0f}, a rest at every row end")
    print("mode: windows = convert (streamed), whole = convert --report, blocks = blocks --format csv (samples: rows)")
    print(f"{'mode':10s} {'blocks':>10s} {'samples':>11s} {'wall s':>8s} {'peak RSS MiB':>13s} {'B/block':>8s} "
          f"{'before MiB':>10s}")
    for n in [int(v) for v in args.blocks.split(",") if v]:
        program = tmp / f"zig_{n}.ngc"
        n_blocks = write_zig_raster(program, n)
        for mode in (["windows"] + (["whole"] if n in whole else []) + (["blocks"] if n in listed else [])):
            out = tmp / f"zig_{n}_{mode}.{'csv' if mode == 'blocks' else 'npy'}"
            child, note = convert(program, out, limit_kb, mode)
            before = PREVIOUS.get((mode, n))
            before = f"{before:10d}" if before else f"{'-':>10s}"
            if child is None:
                print(f"{mode:10s} {n_blocks:10d} {'':>11s} {'':>8s} {'':>13s} {'':>8s} {before}  {note}")
            else:
                print(f"{mode:10s} {n_blocks:10d} {child['samples']:11d} {child['wall']:8.1f} "
                      f"{child['rss_kb'] / 1024:13.0f} {child['rss_kb'] * 1024 / n_blocks:8.0f} {before}", flush=True)
            for p in (out, Path(str(out) + ".json"), Path(str(out) + ".report")):
                if p.exists():
                    p.unlink()
        if not args.keep:
            program.unlink()
    if not args.keep:
        tmp.rmdir()


if __name__ == "__main__":
    main()
