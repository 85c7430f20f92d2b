"""Peak memory of ``cncmotion convert``, ``compare``, ``convert --report`` and ``blocks`` against program length.

    nice python benchmarks/bench_memory.py [--blocks 100000,1000000,10000000] [--report 100000,1000000]
                                           [--compare 100000,1000000] [--blocks-csv 1000000]
                                           [--blocks-json 100000,1000000] [--limit-gb 8] [--keep DIR]

The program is a generated 3-axis "zig" raster finish on the xyzbc-trt machine: rows of 1000 collinear 0.05 mm
G1 blocks in +X at F1200 (20 mm/s, X's velocity limit), each row left by a retract, a rapid back and a plunge
(G0 Z0.5, G0 X0 Y.., G1 Z0), so the machine rests at every row end; rows 0.1 mm apart, 1000 rows a layer, layers
0.01 mm apart in Z.  Each run is a child process (``cncmotion convert ... -f npy`` and the others); its peak
resident memory is the child's ``ru_maxrss``, and the child is stopped when its resident memory passes
``--limit-gb`` (other engineers share the machine).  The machine's own 1 ms period: the 10 M-block raster is
57.9 M samples, 201 s of wall time and 286 MiB on the 2 cores (4e5e3db; before long linear paths were cut,
segment.split_long_linear, it stalled at block 4.19 M, the window growing towards the whole program).

Modes, each for the block counts its option lists:

* ``windows``: ``convert`` (streamed: ``gcode.ProgramChunks`` and ``pipeline.RollingMotion`` hold a buffer of
  the program, ``streaming`` plans a window of blocks at a time);
* ``report``: ``convert --report``, streamed the same way, its measures taken from a spool of the samples a
  chunk at a time (``stream_measures.measure_spool``) against a window of the programmed path about the chunk's
  blocks (``reference_path.ReferenceWindow``), the per-block account in temporary files (``block_time``);
* ``compare``: ``compare -i linear -i biarc --json`` (each run streamed into a spool and measured from it the
  same way);
* ``blocks``: ``blocks --format csv``; ``blocks-json``: ``blocks --format json`` (a chunk of rows at a time).

``compare`` and ``--report`` hold no per-block array of the whole program any more: the reference is read again
a chunk of rows at a time and held for ``NEAR_BLOCKS`` (32768) blocks either side of the samples measured, the
per-block account and planned feed are in temporary files, so their peak does not grow with the program.
Before (3f9948d) they kept about 400 bytes a block (the per-block columns, key joints and programmed path, the
tip path's k-d tree, the account): ``PREVIOUS`` has those figures.  Measured on 08b4fdc (2 cores under a load
of 5 to 9, ``--report 100000,1000000 --compare ''``): ``convert --report`` 288 MiB (100 k blocks) and 303 MiB
(1 M), against 267 and 630 before; the 1 M-block report equal to 3f9948d's but for ``elapsed_s`` and the stream
byte for byte the same.  ``compare`` of 100 k blocks (this benchmark's command, run alone under
``/usr/bin/time``): 377 MiB against 391 MiB on 3f9948d, the JSON the same; of 1 M blocks 379 MiB (647 before),
1389 s of CPU, nearly all of it biarc's planning.

Prints, per program and mode: blocks, samples (rows for ``blocks``), wall time, peak RSS, RSS per block, and
the figure measured before (``PREVIOUS``); no assertions.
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
# blocks-json: the whole-program code (blocks --format json held every row as a dict) as main had it at f0957f2,
# measured by this benchmark's child (report at 100 k blocks then: 465 MiB, the program planned at once)
# report and compare: streamed and spooled, but the reference and the per-block account held for the whole
# program (3f9948d), by this benchmark (report at 100 k measured again on 3f9948d: 267 MiB)
PREVIOUS = {("windows", 1000000): 848, ("blocks", 1000000): 705, ("report", 100000): 267, ("report", 1000000): 630,
            ("compare", 100000): 384, ("compare", 1000000): 647,
            ("blocks-json", 100000): 180, ("blocks-json", 1000000): 1528}
LIMIT_ARGS = ["--max-samples", "1000000000", "--max-motion-hours", "1000", "--max-grid-points", "1000000000"]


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
    if mode in ("blocks", "blocks-json"):
        fmt = "csv" if mode == "blocks" else "json"
        args = [sys.executable, "-c", CHILD, "blocks", str(program), "--format", fmt, "-o", str(out)]
    elif mode == "compare":
        args = [sys.executable, "-c", CHILD, "compare", str(program), "-m", "xyzbc-trt", "-i", "linear", "-i", "biarc",
                "--json", str(out)] + LIMIT_ARGS
    else:
        args = [sys.executable, "-c", CHILD, "convert", str(program), "-m", "xyzbc-trt", "-f", "npy", "-o",
                str(out), "-q"] + LIMIT_ARGS
    if mode == "report":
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
    if mode in ("blocks", "blocks-json"):
        with open(out, "rb") as f:
            child["samples"] = sum(1 for _ in f) - 1 if mode == "blocks" else sum(1 for line in f if line == b"  {\n")
        return child, ""
    if mode == "compare":           # each column's "samples" (the file is not loaded: a million blocks' lists)
        with open(out, "rb") as f:
            found = [line.split(b":")[1].strip(b" ,\n").decode() for line in f if line.lstrip().startswith(b'"samples":')]
        child["samples"] = "/".join(found)
        return child, ""
    import numpy as np
    child["samples"] = int(np.load(out, mmap_mode="r").shape[0])
    return child, ""


MODES = ("windows", "report", "compare", "blocks", "blocks-json")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", default="100000,1000000,10000000", help="block counts converted (streamed)")
    ap.add_argument("--report", default="100000,1000000", help="block counts also converted with --report ('' none)")
    ap.add_argument("--compare", default="100000,1000000", help="block counts also compared, linear vs biarc")
    ap.add_argument("--blocks-csv", default="1000000", help="block counts also listed by `blocks` ('' none)")
    ap.add_argument("--blocks-json", default="100000,1000000", help="block counts also listed as JSON ('' none)")
    ap.add_argument("--limit-gb", type=float, default=8.0)
    ap.add_argument("--keep", default=None)
    args = ap.parse_args()
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_memory_"))
    tmp.mkdir(parents=True, exist_ok=True)
    limit_kb = int(args.limit_gb * 2 ** 20)
    counts = lambda text: [int(n) for n in text.split(",") if n]
    wanted = {"windows": counts(args.blocks), "report": counts(args.report), "compare": counts(args.compare),
              "blocks": counts(args.blocks_csv), "blocks-json": counts(args.blocks_json)}
    print(f"zig raster on xyzbc-trt, rows of {ROW_BLOCKS} x {SEG_MM} mm at F{FEED:.0f}, a rest at every row end")
    print("mode: windows = convert, report = convert --report, compare = compare -i linear -i biarc --json, "
          "blocks(-json) = blocks --format csv (json); samples: rows for blocks, linear/biarc for compare")
    print(f"{'mode':11s} {'blocks':>10s} {'samples':>15s} {'wall s':>8s} {'peak RSS MiB':>13s} {'B/block':>8s} "
          f"{'before MiB':>10s}")
    for n in sorted(set().union(*wanted.values())):
        program = tmp / f"zig_{n}.ngc"
        n_blocks = write_zig_raster(program, n)
        for mode in (m for m in MODES if n in wanted[m]):
            ext = {"blocks": "csv", "blocks-json": "json", "compare": "json"}.get(mode, "npy")
            out = tmp / f"zig_{n}_{mode}.{ext}"
            child, note = convert(program, out, limit_kb, mode)
            before = PREVIOUS.get((mode, n))
            before = f"{before:10d}" if before else f"{'-':>10s}"
            if child is None:
                print(f"{mode:11s} {n_blocks:10d} {'':>15s} {'':>8s} {'':>13s} {'':>8s} {before}  {note}")
            else:
                print(f"{mode:11s} {n_blocks:10d} {child['samples']!s:>15s} {child['wall']:8.1f} "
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
