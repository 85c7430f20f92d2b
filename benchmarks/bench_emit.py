"""Emitter throughput: lines/s written (and read back) per format, and joint_stats samples/s.

    python benchmarks/bench_emit.py                       # 10,000,000 lines of 5 joints, every format
    python benchmarks/bench_emit.py --lines 1000000 --formats halstreamer csv --joints 6

The joint values are smooth full-precision doubles (the worst case for the text formats: 17
significant digits each), written to a temporary folder (``--dir``) that is removed afterwards.
Beside the text formats' figures, the ``%``-formatting of one chunk-joined row format that wrote them before
the compiled number text (``cncmotion.emit.numtext``) is timed on the first ``--percent-lines`` lines (CPU
seconds, in this process), with the check that both give the same bytes.
Figures only: printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from cncmotion.emit import FORMATS, StreamMeta, read_stream, write_stream  # noqa: E402
from cncmotion.emit.stats import JointStatsAccumulator  # noqa: E402

EXT = {"halstreamer": "txt", "csv": "csv", "npy": "npy", "npz": "npz"}


def synthetic(lines: int, joints: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(lines, dtype=np.float64) * 1e-3
    phase = np.arange(joints, dtype=np.float64)
    values = 100.0 * np.sin(t[:, None] * (0.3 + 0.1 * phase) + phase) + 360.0 * phase
    return t, values


def percent_baseline(values: np.ndarray) -> None:
    """CPU time of the previous writer's formatting (``(row_format * m) % flat``, 65536 lines a chunk) against
    ``numtext.format_rows`` on the same lines, and whether their bytes agree."""
    from cncmotion.emit.numtext import G, format_rows

    m, nj = values.shape
    row = " ".join(["%.17g"] * nj) + "\n"
    t0 = time.process_time()
    old = [((row * len(c)) % tuple((c + 0.0).ravel().tolist())).encode("ascii")
           for c in (values[i:i + 65536] for i in range(0, m, 65536))]
    t1 = time.process_time()
    new = [format_rows(values[i:i + 65536] + 0.0, [G] * nj, 17, b" ") for i in range(0, m, 65536)]
    t2 = time.process_time()
    print(f"halstreamer rows, {m:,} lines: previous % formatting {t1 - t0:6.2f} s CPU = {m / (t1 - t0) / 1e6:5.2f} M "
          f"lines/s; numtext {t2 - t1:6.2f} s CPU = {m / (t2 - t1) / 1e6:5.2f} M lines/s; same bytes: {old == new}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=10_000_000)
    parser.add_argument("--joints", type=int, default=5)
    parser.add_argument("--formats", nargs="+", default=list(FORMATS), choices=FORMATS)
    parser.add_argument("--read", action="store_true", help="also time read_stream")
    parser.add_argument("--dir", default=None, help="folder for the temporary files (default: system temp)")
    parser.add_argument("--percent-lines", type=int, default=1_000_000,
                        help="lines formatted the previous way (% of a row format) for comparison; 0: none")
    args = parser.parse_args(argv)

    t, values = synthetic(args.lines, args.joints)
    meta = StreamMeta("bench", "synthetic", 1e-3, tuple(f"j{i}" for i in range(args.joints)), "mm")
    work = tempfile.mkdtemp(prefix="cncmotion-bench-emit-", dir=args.dir)
    print(f"{args.lines:,} lines x {args.joints} joints, {os.cpu_count()} cpus, numpy {np.__version__}")
    try:
        for fmt in args.formats:
            path = os.path.join(work, f"stream.{EXT[fmt]}")
            write_stream(path, fmt, t[:20], values[:20], meta)     # numba's first call (context, cache) not timed
            t0, c0 = time.perf_counter(), time.process_time()
            write_stream(path, fmt, t, values, meta)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            size = os.path.getsize(path)
            line = (f"write {fmt:12s} {dt:8.2f} s  {args.lines / dt / 1e6:6.2f} M lines/s  "
                    f"{size / dt / 1e6:7.1f} MB/s  {size / 1e6:9.1f} MB;  CPU {cpu:6.2f} s = "
                    f"{args.lines / cpu / 1e6:5.2f} M lines/s (load {os.getloadavg()[0]:.1f})")
            if args.read:
                t0 = time.perf_counter()
                back = read_stream(path)
                rt = time.perf_counter() - t0
                same = np.array_equal(back.values, values)
                line += f"   read {rt:7.2f} s  {args.lines / rt / 1e6:6.2f} M lines/s  exact={same}"
            print(line, flush=True)
            os.unlink(path)
            if os.path.exists(path + ".json"):
                os.unlink(path + ".json")
        if args.percent_lines:
            percent_baseline(values[:args.percent_lines])
        acc = JointStatsAccumulator(1e-3, vmax=100.0, amax=1e3, jmax=1e5)
        t0 = time.perf_counter()
        for start in range(0, args.lines, 1 << 20):
            acc.update(values[start:start + (1 << 20)])
        acc.result()
        dt = time.perf_counter() - t0
        print(f"joint_stats  {dt:8.2f} s  {args.lines / dt / 1e6:6.2f} M samples/s (chunks of 2**20)")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
