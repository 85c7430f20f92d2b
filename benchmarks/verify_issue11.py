"""Every case issue 11 names, end to end through the CLI in a child process, as a table.

Each case runs ``python -m cncmotion ...`` from the repository root in a fresh temporary directory and prints
one row: case, command (shortened), exit code, the first line of stderr, the files left in the directory
beyond its inputs (hidden ``.part`` files included), the child's peak resident memory (``os.wait4``'s
rusage) and its wall time.  A row also says ``ok`` or ``FAIL`` against the outcome the issue asks for
(exit code, message form, files).  Cases run one at a time (the box is shared).

Usage: ``python benchmarks/verify_issue11.py [--only SUBSTRING] [--quick]`` (``--quick``: one interpolator
per item-1 program instead of three).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
MACHINES = ("xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head")
INTERPOLATORS = ("linear", "biarc", "subdivision")
PROGRAM_ERROR = re.compile(r"^\S+\.ngc:\d+:\d+: error: .+; expected .+")
MACHINE_ERROR = re.compile(r"^\S+\.yaml: .+")   # KEY.PATH: WHAT (got VALUE), or invalid YAML: WHERE: WHAT
CLI_ERROR = re.compile(r"^cncmotion: error: ")

SHORT_BLOCKS = {
    "1a G1 X0.1 F1500": "G21 G90 G94\nG1 X0.1 F1500\nM2\n",
    "1b G1 X0.02 F600": "G21 G90 G94\nG1 X0.02 F600\nM2\n",
    "1c X10 / Y0.02 / X20": "G21 G90 G94\nG1 X10 F600\nG1 Y0.02\nG1 X20\nM2\n",
    "1d ten short 5-axis": "G21 G90 G94\nF600\nG0 A-30\n" + "".join(
        f"G1 X{0.01 * k:.3f} Y{0.005 * k:.3f} Z{-0.003 * k:.3f} A{-30 - 0.01 * k:.3f} C{0.02 * k:.3f}\n"
        for k in range(1, 11)) + "M2\n",
}
# The same blocks at A 0..-0.1 deg: the tool axis within 0.1 deg of the C axis (xyzac-trt's pole), where the
# exact inverse kinematics of biarc and subdivision turns C by up to 180 deg: refused (exit 3, naming the pole).
POLE_BLOCKS = "G21 G90 G94\nF600\n" + "".join(
    f"G1 X{0.01 * k:.3f} Y{0.005 * k:.3f} Z{-0.003 * k:.3f} A{-0.01 * k:.3f} C{0.02 * k:.3f}\n"
    for k in range(1, 11)) + "M2\n"

PRINTER_RSS_MIB = 1024      # the 2159-line printer program once reached 23 GB; it needs about 0.35 GB


def printer_program() -> str:
    """The issue's 2159-line 3-D printer program: XY perimeters and infill of 0.05-2 mm blocks at F1800-F3600, Z
    layer steps, no TCP (``cncmotion.synthetic.printer_text``)."""
    sys.path.insert(0, str(ROOT))
    from cncmotion.synthetic import printer_text
    return printer_text(n_lines=2159)


VALUES = {          # item 2: (program, expected exit)
    "X1e8 (written out)": ("G21 G90 G94\nG1 X100000000 F600\nM2\n", 3),
    "X1e20": ("G21 G90 G94\nG1 X" + "1" + "0" * 20 + " F600\nM2\n", 3),
    "X1e308": ("G21 G90 G94\nG1 X" + "1" + "0" * 308 + " F600\nM2\n", 3),
    "C599999": ("G21 G90 G94\nG1 C599999 F600\nM2\n", 3),
    "F1000000": ("G21 G90 G94\nG1 X10 F1000000\nM2\n", 0),
    "F0.0001": ("G21 G90 G94\nG1 X10 F0.0001\nM2\n", 1),     # bad input: slower than the time law follows
    "G4 P1e300": ("G21 G90 G94\nG1 X1 F600\nG4 P1" + "0" * 300 + "\nM2\n", 3),
    "X100000": ("G21 G90 G94\nG1 X100000 F600\nM2\n", 3),
    "G4 P100000": ("G21 G90 G94\nG1 X1 F600\nG4 P100000\nM2\n", 3),
    "F1e300 valid program": ("G21 G90 G94\nG1 X10 F1" + "0" * 300 + "\nG1 Y5\nM2\n", 0),
}

VALID = "G21 G90 G94\nG1 X10 Y5 F600\nG1 X20 A-10 C30\nM2\n"
LONG = "G21 G90 G94\nG1 X150 F30\nG1 X0\nM2\n"       # 600 s of motion: 0.6 M samples, a few s of writing

BASE_YAML = (ROOT / "machines" / "xyzac-trt.yaml").read_text()
YAML_CASES = {      # item 3: machine files through `machines check` (exit 1, FILE: KEY.PATH: form)
    "alias bomb": BASE_YAML.replace(
        "description: LinuxCNC", "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
        "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
        "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n"
        "g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]\nh: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]\n"
        "description: [*h, *h, *h, *h, *h, *h, *h, *h, *h]\nxdescription: LinuxCNC"),
    "deep nesting": BASE_YAML.replace("corner_deg: 30", "corner_deg: " + "[" * 5000 + "]" * 5000),
    "huge integer": BASE_YAML.replace("vmax_mm_s: 20,", "vmax_mm_s: 1" + "0" * 5000 + ",", 1),
    "corner_deg: 0": BASE_YAML.replace("corner_deg: 30", "corner_deg: 0"),
    "biarc: {bogus: 3}": BASE_YAML.replace("  biarc: {}", "  biarc: {bogus: 3}"),
}


def run(cmd, cwd, *, shell=False, stdin=None, during=None, env=None):
    """Run ``cmd`` in ``cwd``; return (exit code, stderr, peak RSS in MiB, wall s).  ``during(proc)`` runs
    while the child lives (to send signals)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    with open(os.path.join(cwd, ".stderr~"), "w+b") as err, open(os.path.join(cwd, ".stdout~"), "w+b") as out:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, shell=shell, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=err, executable="/bin/bash" if shell else None)
        if during is not None:
            during(proc)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        err.seek(0)
        stderr = err.read().decode("utf-8", "replace")
    os.unlink(os.path.join(cwd, ".stderr~"))
    os.unlink(os.path.join(cwd, ".stdout~"))
    code = proc.returncode if proc.returncode >= 0 else 128 - proc.returncode
    return code, stderr, usage.ru_maxrss / 1024, wall


def cli(*args):
    return [PYTHON, "-m", "cncmotion", *args]


class Table:
    def __init__(self):
        self.rows = []
        self.failures = 0

    def add(self, case, cmd, code, stderr, left, rss, wall, ok, why=""):
        first = stderr.strip().splitlines()[0] if stderr.strip() else ""
        if "Traceback" in stderr:
            ok, why = False, "traceback"
        self.failures += not ok
        command = cmd if isinstance(cmd, str) else " ".join(
            os.path.basename(c) if c == PYTHON else c for c in cmd)
        command = command.replace(f"{PYTHON} -m cncmotion", "cncmotion").replace("python -m cncmotion", "cncmotion")
        row = (case, command[:70], code, first[:150], ",".join(left) or "-", f"{rss:.0f}", f"{wall:.1f}",
               ("ok" if ok else "FAIL " + why))
        self.rows.append(row)
        print(" | ".join(str(c) for c in row), flush=True)


def files_left(directory, inputs):
    return sorted(n for n in os.listdir(directory) if n not in inputs)


def worst_ratio(report_path):
    """The largest v/a/j ratio to its limit over the joints of a ``--report``, and the samples over a limit."""
    import json
    joints = json.loads(Path(report_path).read_text())["joints"].values()
    worst = max(max(j["ratio_v"], j["ratio_a"], j["ratio_j"]) for j in joints)
    return worst, sum(j["over_v"] + j["over_a"] + j["over_j"] for j in joints)


def convert_case(table, name, text, machine, interpolator, expect, tmp_root, extra=(), max_rss_mib=None):
    """Convert ``text``; a success must leave the stream and its report and keep every joint limit (and stay
    within ``max_rss_mib`` of peak memory where given), a refusal must read FILE:LINE:COL: error: and leave
    nothing."""
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:
        Path(d, "p.ngc").write_text(text)
        cmd = cli("convert", "p.ngc", "-m", machine, "-i", interpolator, "-o", "out.txt", "--report", "r.json",
                  "-q", *extra)
        code, err, rss, wall = run(cmd, d)
        left = files_left(d, {"p.ngc"})
        ok = code == expect and (left == (["out.txt", "r.json"] if expect == 0 else []))   # halstreamer: no sidecar
        why = f"expected exit {expect}" if code != expect else ("files" if not ok else "")
        if ok and expect != 0 and not PROGRAM_ERROR.match(err.strip()):
            ok, why = False, "message form"
        if ok and expect == 0:
            worst, over = worst_ratio(Path(d, "r.json"))
            left.append(f"worst v/a/j ratio {worst:.3f}")
            if worst > 1.001 or over:
                ok, why = False, "a joint limit broken"
        if ok and max_rss_mib is not None and rss > max_rss_mib:
            ok, why = False, f"peak memory over {max_rss_mib} MiB"
        table.add(f"{name} [{machine} {interpolator}]", cmd, code, err, left, rss, wall, ok, why)


def wait_for(predicate, timeout=60.0, step=0.005):
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if predicate():
            return True
        time.sleep(step)
    return False


def part_files(d):
    return [n for n in os.listdir(d) if n.endswith(".part")]


def signal_mid_write(table, signum, tmp_root):
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:
        Path(d, "p.ngc").write_text(LONG)
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "out.txt", "-q")
        seen = {}

        def during(proc):
            seen["part"] = wait_for(lambda: any(os.path.getsize(os.path.join(d, n)) > 100_000
                                                for n in part_files(d) if os.path.exists(os.path.join(d, n))))
            proc.send_signal(signum)

        code, err, rss, wall = run(cmd, d, during=during)
        left = files_left(d, {"p.ngc"})
        ok = seen["part"] and code == 128 + signum and not left and CLI_ERROR.match(err)
        table.add(f"4 {signal.Signals(signum).name} mid-write", cmd, code, err, left, rss, wall, bool(ok),
                  "" if seen["part"] else "never saw a .part")


def item4(table, tmp_root):
    signal_mid_write(table, signal.SIGTERM, tmp_root)
    signal_mid_write(table, signal.SIGHUP, tmp_root)
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # a full disk: /dev/full
        Path(d, "p.ngc").write_text(VALID)
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "/dev/full", "-q")
        code, err, rss, wall = run(cmd, d)
        left = files_left(d, {"p.ngc"})
        table.add("4 full disk (/dev/full)", cmd, code, err, left, rss, wall,
                  code == 4 and CLI_ERROR.match(err) and not left, "")
    if os.geteuid() == 0 and shutil.which("unshare"):                 # a full disk: a 64 KiB tmpfs
        with tempfile.TemporaryDirectory(dir=tmp_root) as d:
            Path(d, "p.ngc").write_text(LONG)
            Path(d, "mnt").mkdir()
            script = (f"mount -t tmpfs -o size=64k tmpfs {d}/mnt && echo old > {d}/mnt/out.txt && "
                      f"{PYTHON} -m cncmotion convert {d}/p.ngc -m xyzac-trt -o {d}/mnt/out.txt -q; rc=$?; "
                      f"ls -A {d}/mnt > {d}/left; cat {d}/mnt/out.txt > {d}/content; exit $rc")
            cmd = ["unshare", "-m", "bash", "-c", script]
            code, err, rss, wall = run(cmd, d)
            left = Path(d, "left").read_text().split()
            kept = Path(d, "content").read_text() == "old\n"
            table.add("4 full disk (64k tmpfs)", "unshare -m: convert -o tmpfs/out.txt", code, err, left, rss,
                      wall, code == 4 and CLI_ERROR.match(err) and left == ["out.txt"] and kept,
                      "" if kept else "target changed")
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # -o DIR
        Path(d, "p.ngc").write_text(VALID)
        Path(d, "dir").mkdir()
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "dir", "-q")
        code, err, rss, wall = run(cmd, d)
        left = files_left(d, {"p.ngc", "dir"}) + os.listdir(Path(d, "dir"))
        table.add("4 -o DIR", cmd, code, err, left, rss, wall, code == 4 and CLI_ERROR.match(err) and not left)
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # SIGINT just after the rename
        Path(d, "p.ngc").write_text(LONG)
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "out.txt", "-q")

        def during(proc):
            if wait_for(lambda: os.path.exists(os.path.join(d, "out.txt")), step=0.0005):
                proc.send_signal(signal.SIGINT)

        code, err, rss, wall = run(cmd, d, during=during)
        left = files_left(d, {"p.ngc"})
        table.add("4 SIGINT after rename", cmd, code, err, left, rss, wall,
                  code == 0 and left == ["out.txt"] and not err.strip())
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # --report into a missing directory
        Path(d, "p.ngc").write_text(LONG)
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "out.txt", "--report", "nodir/r.json", "-q")
        code, err, rss, wall = run(cmd, d)
        left = files_left(d, {"p.ngc"})
        table.add("4 --report missing dir", cmd, code, err, left, rss, wall,
                  code == 4 and CLI_ERROR.match(err) and not left and wall < 5, "")
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # -o - | head -1
        Path(d, "p.ngc").write_text(LONG)
        cmd = f"{PYTHON} -m cncmotion convert p.ngc -m xyzac-trt -o - -q | head -1 >/dev/null; exit ${{PIPESTATUS[0]}}"
        code, err, rss, wall = run(cmd, d, shell=True)
        left = files_left(d, {"p.ngc"})
        table.add("4 -o - | head -1", cmd, code, err, left, rss, wall, code == 141 and not err.strip() and not left)
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # -o SYMLINK
        Path(d, "p.ngc").write_text(VALID)
        Path(d, "real").mkdir()
        Path(d, "real", "out.txt").write_text("old\n")
        os.symlink("real/out.txt", os.path.join(d, "link.txt"))
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "link.txt", "-q")
        code, err, rss, wall = run(cmd, d)
        left = files_left(d, {"p.ngc", "real"}) + ["real/" + n for n in sorted(os.listdir(Path(d, "real")))]
        still_link = os.path.islink(os.path.join(d, "link.txt"))
        written = Path(d, "real", "out.txt").read_text() != "old\n"
        table.add("4 -o SYMLINK", cmd, code, err, left, rss, wall, code == 0 and still_link and written,
                  "" if still_link else "link replaced")
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # -o PROGRAM
        Path(d, "p.ngc").write_text(VALID)
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "p.ngc", "-q")
        code, err, rss, wall = run(cmd, d)
        left = files_left(d, {"p.ngc"})
        table.add("4 -o PROGRAM", cmd, code, err, left, rss, wall,
                  code == 4 and CLI_ERROR.match(err) and Path(d, "p.ngc").read_text() == VALID and not left)
    for mode in (0o444, 0o600):                                        # modes kept
        with tempfile.TemporaryDirectory(dir=tmp_root) as d:
            Path(d, "p.ngc").write_text(VALID)
            Path(d, "out.txt").write_text("old\n")
            os.chmod(os.path.join(d, "out.txt"), mode)
            cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-o", "out.txt", "-q")
            code, err, rss, wall = run(cmd, d)
            left = files_left(d, {"p.ngc"})
            got = stat.S_IMODE(os.stat(os.path.join(d, "out.txt")).st_mode)
            table.add(f"4 target {mode:04o} keeps mode", cmd, code, err, left + [f"mode {got:04o}"], rss, wall,
                      code == 0 and got == mode, "")


MESSAGES = {        # item 5: (program, expected exit); each must read FILE:LINE:COL: error: WHAT; expected WHAT
    "no motion": ("G21 G90 G94\nM2\n", 1),
    "feed move without F": ("G21 G90 G94\nG1 X10\nM2\n", 1),
    "joint range": ("G21 G90 G94\nG1 X10 F600\nG1 X300\nM2\n", 3),
    "resource limit": ("G21 G90 G94\nG1 X1 F600\nG4 P100000\nM2\n", 3),
    "unknown word": ("G21 G90 G94\nG1 X10 F600 Q\nM2\n", 1),
    "G2 P100000000": ("G21 G90 G94\nG1 X10 F600\nG2 X20 Y0 I5 J0 P100000000\nM2\n", 1),
    "tool-axis pole (ac-head)": ("G21 G90 G94\nG1 X0 F600\nG1 A0 C90\nG1 C-90\nM2\n", None),
}


def item5(table, tmp_root):
    for name, (text, expect) in MESSAGES.items():
        machine = "ac-head" if "ac-head" in name else "xyzac-trt"
        with tempfile.TemporaryDirectory(dir=tmp_root) as d:
            Path(d, "p.ngc").write_text(text)
            cmd = cli("convert", "p.ngc", "-m", machine, "-o", "out.txt", "-q")
            code, err, rss, wall = run(cmd, d)
            left = files_left(d, {"p.ngc"})
            form = bool(PROGRAM_ERROR.match(err.strip())) and err.startswith("p.ngc:")
            ok = (expect is None or code == expect) and (code == 0 or (form and not left))
            if "P100000000" in name and "whole number" in err:
                ok = False
            table.add(f"5 {name}", cmd, code, err, left, rss, wall, ok, "" if form or code == 0 else "form")


def item3(table, tmp_root):
    for name, text in YAML_CASES.items():
        with tempfile.TemporaryDirectory(dir=tmp_root) as d:
            Path(d, "m.yaml").write_text(text)
            cmd = cli("machines", "check", "m.yaml")
            code, err, rss, wall = run(cmd, d)
            left = files_left(d, {"m.yaml"})
            first = err.strip().splitlines()[0] if err.strip() else ""
            ok = code == 1 and MACHINE_ERROR.match(first) and len(first) < 300 and wall < 20
            table.add(f"3 {name}", cmd, code, err, left, rss, wall, bool(ok))
    with tempfile.TemporaryDirectory(dir=tmp_root) as d:              # the -O list traceback seen before
        Path(d, "p.ngc").write_text(VALID)
        cmd = cli("convert", "p.ngc", "-m", "xyzac-trt", "-i", "biarc", "-o", "out.txt", "-q",
                  "-O", "biarc.angular_velocity_rad_s=[[1],[1,2]]")
        code, err, rss, wall = run(cmd, d)
        left = files_left(d, {"p.ngc"})
        table.add("3 -O ragged list", cmd, code, err, left, rss, wall, code in (1, 2) and not left)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="run the items whose number is in this string (e.g. 45)")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    items = args.only or "12345"
    table = Table()
    print("case | command | exit | first line of stderr | files left | peak MiB | wall s | verdict")
    with tempfile.TemporaryDirectory(prefix="verify11-") as tmp_root:
        if "1" in items:
            interps = INTERPOLATORS[:1] if args.quick else INTERPOLATORS
            for name, text in SHORT_BLOCKS.items():
                machines = MACHINES if name.startswith("1b") else ("xyzac-trt",)
                for machine in machines:
                    for interpolator in interps:
                        convert_case(table, name, text, machine, interpolator, 0, tmp_root)
            for interpolator in interps:
                convert_case(table, "1e ten short 5-axis at the pole", POLE_BLOCKS, "xyzac-trt", interpolator,
                             0 if interpolator == "linear" else 3, tmp_root)
            printer = printer_program()
            for machine in MACHINES:
                for interpolator in interps:
                    convert_case(table, "1f 2159-line 3-D printer program", printer, machine, interpolator, 0,
                                 tmp_root, max_rss_mib=PRINTER_RSS_MIB)
        if "2" in items:
            for name, (text, expect) in VALUES.items():
                for interpolator in (INTERPOLATORS[:1] if args.quick else INTERPOLATORS):
                    convert_case(table, f"2 {name}", text, "xyzac-trt", interpolator, expect, tmp_root)
        if "3" in items:
            item3(table, tmp_root)
        if "4" in items:
            item4(table, tmp_root)
        if "5" in items:
            item5(table, tmp_root)
    print(f"\n{len(table.rows)} cases, {table.failures} not as the issue asks")
    return 1 if table.failures else 0


if __name__ == "__main__":
    sys.exit(main())
