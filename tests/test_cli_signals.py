"""Signals at random (seeded) points of a conversion, the CLI in a child process.

Each run converts a program of about 50 k samples to CSV (stream + sidecar) with a --report, over targets
that already exist, and is sent SIGTERM, SIGHUP or SIGINT at a random moment: anywhere after start-up, or
while a ``.part`` temporary exists (mid-write).  Whatever the moment, the run ends either interrupted (exit
128 + N, one message line, every existing target untouched) or complete (exit 0, no message, every output
equal to an uninterrupted run's): never a ``.part`` file left, never a traceback.  A SIGINT sent right after
the stream was renamed into place must not claim "interrupted" (the outputs are complete).
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = "G21 G90 G94\nG1 X50 F200\nG1 Y30\nG1 X0 C90\nM2\n"
OUTPUTS = ("out.csv", "out.csv.json", "report.json")
OLD = b"an older file that must survive an interrupted conversion\n"
SEED = 20261222
POLL_S = 0.003


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _start(work: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cncmotion", "convert", "part.ngc", "-m", "xyzac-trt", "-f", "csv",
                             "-o", "out.csv", "--report", "report.json", "-q"],
                            cwd=work, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _parts(work: Path) -> list[str]:
    return [name for name in os.listdir(work) if name.endswith(".part")]


def _outputs(work: Path) -> dict[str, bytes]:
    """The outputs' bytes; the report without its wall-clock ``elapsed_s`` (everything else is deterministic)."""
    out = {}
    for name in OUTPUTS:
        data = (work / name).read_bytes()
        if name == "report.json" and data != OLD:
            doc = json.loads(data)
            doc.pop("elapsed_s")
            data = json.dumps(doc, sort_keys=True).encode()
        out[name] = data
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted run: its outputs, when its first temporary appeared, when the stream was renamed into
    place and when the run ended (s from its start)."""
    work = tmp_path_factory.mktemp("reference")
    (work / "part.ngc").write_text(PROGRAM)
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-m", "cncmotion", "--version"], env=_env(), check=True, capture_output=True)
    startup_s = time.monotonic() - t0
    t0 = time.monotonic()
    proc = _start(work)
    first_part = renamed = None
    while proc.poll() is None:
        if first_part is None and _parts(work):
            first_part = time.monotonic() - t0
        if renamed is None and (work / "out.csv").exists():
            renamed = time.monotonic() - t0
        time.sleep(POLL_S)
    done = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr.read()
    assert first_part is not None and renamed is not None, "the write phase was not seen"
    return {"outputs": _outputs(work), "startup_s": startup_s, "first_part_s": first_part, "renamed_s": renamed,
            "done_s": done}


def _prepare(tmp_path: Path) -> Path:
    (tmp_path / "part.ngc").write_text(PROGRAM)
    for name in OUTPUTS:
        (tmp_path / name).write_bytes(OLD)
    return tmp_path


def _check_outcome(work: Path, proc: subprocess.Popen, sig: signal.Signals, reference) -> str:
    err = proc.stderr.read().decode()
    proc.wait()
    assert "Traceback" not in err
    assert _parts(work) == [], f"temporaries left behind: {_parts(work)}"
    outputs = _outputs(work)
    if proc.returncode == 0:
        assert err == ""
        assert outputs == reference["outputs"], "exit 0 but an output is not the complete one"
        return "complete"
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert err == f"cncmotion: error: interrupted by {sig.name}; no output file was written or changed\n"
    assert all(data == OLD for data in outputs.values()), "an interrupted run changed an existing target"
    return "interrupted"


CASES = [(sig, phase) for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT) for phase in ("anywhere", "mid-write")]


@pytest.mark.parametrize("sig, phase", CASES, ids=[f"{s.name}-{p}" for s, p in CASES])
def test_a_signal_at_a_random_point_leaves_old_or_complete_outputs(tmp_path, reference, sig, phase):
    rng = random.Random(f"{SEED}-{sig.name}-{phase}")
    work = _prepare(tmp_path)
    proc = _start(work)
    t0 = time.monotonic()
    if phase == "anywhere":
        # after Python's own start-up (before cncmotion's handlers exist a signal has its default effect, and
        # nothing has been opened yet) and up to the end of an uninterrupted run
        delay = rng.uniform(reference["startup_s"], reference["done_s"])
        while time.monotonic() - t0 < delay and proc.poll() is None:
            time.sleep(POLL_S)
    else:
        while not _parts(work) and proc.poll() is None:
            time.sleep(POLL_S)
        time.sleep(rng.uniform(0.0, max(reference["renamed_s"] - reference["first_part_s"], 0.01)))
    if proc.poll() is None:
        proc.send_signal(sig)
    print(f"{sig.name} {phase}: {_check_outcome(work, proc, sig, reference)}")


def test_sigint_right_after_the_rename_is_not_an_interruption(tmp_path, reference):
    work = _prepare(tmp_path)
    before = os.stat(work / "out.csv").st_ino
    proc = _start(work)
    while os.stat(work / "out.csv").st_ino == before and proc.poll() is None:
        time.sleep(POLL_S / 3)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    assert _check_outcome(work, proc, signal.SIGINT, reference) == "complete"


def test_stdout_into_head_exits_141_without_a_message(tmp_path):
    (tmp_path / "part.ngc").write_text(PROGRAM)
    convert = subprocess.Popen([sys.executable, "-m", "cncmotion", "convert", "part.ngc", "-m", "xyzac-trt", "-o", "-",
                                "-q"], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    head = subprocess.run(["head", "-1"], stdin=convert.stdout, capture_output=True, check=True)
    convert.stdout.close()
    err = convert.stderr.read()
    assert convert.wait() == 141
    assert err == b""
    assert head.stdout.startswith(b"# cncmotion ")
