"""``cncmotion check`` on LinuxCNC's own joint trajectory, beside the recorded baseline, and check's memory.

    python benchmarks/bench_check_lcnc.py                     # record the impeller through LinuxCNC, then check
    python benchmarks/bench_check_lcnc.py --smoke             # the impeller's first blocks only (about 20 s)
    python benchmarks/bench_check_lcnc.py --recorded OUT.txt  # check a recording made before (OUT.txt.full.txt too)
    python benchmarks/bench_check_lcnc.py --memory 2000000    # check's speed and peak memory, N/10 and N samples

Recording runs ``../shared/lcnc/lcnc_run.sh`` (LinuxCNC 2.9 headless, xyzac-trt sim, tool-tip kinematics, one
row per 1 ms servo tick) in REAL TIME: the impeller takes about 20 minutes (1163 s of motion), so this is a
benchmark and never a test.  Then ``cncmotion check`` (a child process each, its peak RSS from ``wait4``) reads
the trimmed ``OUT.txt`` and the untrimmed ``OUT.txt.full.txt`` against ``machines/xyzac-trt.yaml`` (the INI's
limits) and the per-joint peaks are printed beside ``baselines/impeller_tcp.stats.json`` (made by
``lcnc_cfg/lcnc_analyze.py`` on 2026-12-13: joint v up to 1.83 x, a up to 1.63 x the limits), the ticks over
a limit counted as that script counts them (over 1.0001 x: ``--rtol 1e-4``).  ``--smoke`` records only the
first blocks, whose peaks are the whole program's Y v and Z a (measured: 36.539 mm/s, 489.69 mm/s^2).
Figures only: printed, never asserted.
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LCNC = ROOT.parent / "shared" / "lcnc"
if not LCNC.is_dir():                       # a worktree: ../shared is beside the checkout's parent
    LCNC = ROOT.parents[1] / "shared" / "lcnc"
PROGRAM = LCNC.parent / "ncfiles" / "linuxcnc_impeller-7bl-xyzac.ngc"
BASELINE = LCNC / "baselines" / "impeller_tcp.stats.json"
MACHINE = "xyzac-trt"
SMOKE_LINES = 60
ANALYZE_RTOL = 1e-4          # lcnc_analyze.py counts ticks over 1.0001 x the limit: check counts the same way here


def run_check(path: Path, json_path: Path, *extra: str) -> tuple[int, float, float, str]:
    """(exit status, wall s, peak RSS MB, stderr) of ``cncmotion check`` in a child process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "cncmotion", "check", str(path), "-m", MACHINE, "--json", str(json_path), *extra]
    started = time.monotonic()
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        message = err.read().decode("utf-8", "replace").strip()
    return proc.returncode, time.monotonic() - started, usage.ru_maxrss / 1024.0, message


def record(program: Path, out: Path, run_base: Path) -> None:
    """lcnc_run.sh PROGRAM OUT; its run folders go under ``run_base``, which must be world-traversable: as root,
    rtapi_app runs as the fallback user and binds its socket inside the run folder (a private mktemp folder
    fails with 'bind: Permission denied')."""
    script = LCNC / "lcnc_run.sh"
    print(f"recording {program.name} through LinuxCNC (real time) -> {out}", flush=True)
    run_base.mkdir(parents=True, exist_ok=True)
    run_base.chmod(0o755)
    started = time.monotonic()
    proc = subprocess.run([str(script), str(program), str(out)], capture_output=True, text=True,
                          env=dict(os.environ, LCNC_RUNBASE=str(run_base)))
    print(proc.stdout.strip() or proc.stderr.strip())
    if proc.returncode != 0:
        sys.exit(f"lcnc_run.sh failed (exit {proc.returncode}); see {out}.log")
    print(f"recorded in {time.monotonic() - started:.1f} s wall", flush=True)


def report(path: Path, baseline: dict | None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        json_path = Path(tmp) / "check.json"
        code, wall, rss, message = run_check(path, json_path, "--rtol", str(ANALYZE_RTOL))
        if not json_path.exists():
            print(f"{path}: check failed (exit {code}): {message}")
            return
        rep = json.loads(json_path.read_text())
    print(f"\n{path.name}: {rep['kind']}, {rep['samples']} samples at {rep['period_s'] * 1e3:g} ms "
          f"({rep['period_source']}), columns {rep['column_names']}; check exit {code}, {wall:.1f} s wall "
          f"(start-up included), peak RSS {rss:.0f} MB")
    rows = [("joint", "max|v|", "v/vmax", "base |v|", "max|a|", "a/amax", "base |a|", "max|j|", "base |j|",
             "v over", "base", "a over", "base")]
    base = {j["axis"][0].lower(): j for j in baseline["joints"]} if baseline else {}
    for name, e in rep["joints"].items():
        b = base.get(name, {})
        rows.append((name, f"{e['v']['peak']:.3f}", f"{e['v']['ratio']:.3f}", f"{b.get('max_abs_v', float('nan')):.3f}",
                     f"{e['a']['peak']:.2f}", f"{e['a']['ratio']:.3f}", f"{b.get('max_abs_a', float('nan')):.2f}",
                     f"{e['j']['peak']:.4g}", f"{b.get('max_abs_j', float('nan')):.4g}",
                     str(e["v"]["over"]), str(b.get("ticks_v_over_limit", "-")),
                     str(e["a"]["over"]), str(b.get("ticks_a_over_limit", "-"))))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    for r in rows:
        print("  " + "  ".join(x.rjust(w) for x, w in zip(r, widths)))
    worst = {q: max(rep["joints"].items(), key=lambda kv: kv[1][q]["ratio"]) for q in "va"}
    print("  check: " + ", ".join(f"{q} up to {e[q]['ratio']:.3f} x ({name}, sample {e[q]['sample']}, "
                                   f"t {e[q]['t_s']:.3f} s, line {e[q]['line']})" for q, (name, e) in worst.items()))
    if base:
        bv = max(base[n]["max_abs_v"] / rep["joints"][n]["v"]["limit"] for n in base)
        ba = max(base[n]["max_abs_a"] / rep["joints"][n]["a"]["limit"] for n in base)
        same = all(abs(rep["joints"][n]["v"]["peak"] - base[n]["max_abs_v"]) <= 1e-6 * max(1, base[n]["max_abs_v"])
                   and abs(rep["joints"][n]["a"]["peak"] - base[n]["max_abs_a"]) <= 1e-6 * max(1, base[n]["max_abs_a"])
                   for n in base)
        print(f"  baseline (whole impeller): v up to {bv:.3f} x, a up to {ba:.3f} x; every joint's max|v| and "
              f"max|a| {'equal' if same else 'differ from'} the baseline's (within 1e-6)")


def write_synthetic(m: int, path: Path) -> None:
    """A halstreamer stream of m samples of smooth motion within xyzac-trt's limits."""
    import numpy as np

    from cncmotion.emit import StreamMeta, write_stream

    t = np.arange(m) * 1e-3
    values = np.column_stack([10 * np.sin(0.5 * t + k) for k in range(5)])
    write_stream(path, "halstreamer", None, values,
                 StreamMeta(MACHINE, "synthetic", 1e-3, ("x", "y", "z", "a", "c"), ("mm",) * 3 + ("deg",) * 2))


def memory(n: int) -> None:
    """check's wall time and peak RSS on n/10 and n samples.  The files are written by a child process: Linux
    counts the RSS a process had before exec in its child's ru_maxrss, so this process stays small."""
    with tempfile.TemporaryDirectory() as tmp:
        for m in (n // 10, n):
            path = Path(tmp) / f"s{m}.txt"
            subprocess.run([sys.executable, __file__, "--write-synthetic", str(m), str(path)], check=True)
            code, wall, rss, message = run_check(path, Path(tmp) / "c.json")
            size = path.stat().st_size / 1e6
            print(f"check of {m} samples ({size:.0f} MB halstreamer text): exit {code}, {wall:.1f} s wall, "
                  f"{m / wall / 1e6:.2f} M samples/s (start-up included), peak RSS {rss:.0f} MB"
                  + (f" ({message})" if code else ""), flush=True)
            path.unlink()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recorded", type=Path, help="check this recording (lcnc_run.sh's OUT.txt); no new run")
    parser.add_argument("--smoke", action="store_true", help=f"record only the impeller's first {SMOKE_LINES} lines")
    parser.add_argument("--out", type=Path, default=None, help="keep the recording here (default: a temporary folder)")
    parser.add_argument("--memory", type=int, default=None, metavar="N", help="check's memory on N/10 and N samples")
    parser.add_argument("--write-synthetic", nargs=2, metavar=("N", "PATH"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.write_synthetic:
        write_synthetic(int(args.write_synthetic[0]), Path(args.write_synthetic[1]))
        return
    if args.memory:
        memory(args.memory)
        return
    baseline = json.loads(BASELINE.read_text())        # of the whole impeller: a smoke run's peaks can only be lower
    with tempfile.TemporaryDirectory() as tmp:
        os.chmod(tmp, 0o755)
        out = args.recorded
        if out is None:
            out = args.out or Path(tmp) / ("smoke.txt" if args.smoke else "impeller_tcp.txt")
            program = PROGRAM
            if args.smoke:
                program = Path(tmp) / "impeller_head.ngc"
                head = PROGRAM.read_text().splitlines()[:SMOKE_LINES]
                program.write_text("\n".join(head + ["M429", "M30"]) + "\n")
            record(program, out, Path(tmp) / "runs")
        for path in (out, Path(f"{out}.full.txt")):
            if path.exists():
                report(path, baseline)


if __name__ == "__main__":
    main()
