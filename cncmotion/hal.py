"""Play a halstreamer stream through LinuxCNC's HAL and record what the streamer's pins received.

This is the stream's real consumer: ``halrun`` (LinuxCNC 2.9, Debian ``linuxcnc-uspace``) loads a
servo thread, ``streamer`` (the pins a machine's joints would be netted to) and ``sampler``, starts the
thread, feeds the file to ``halstreamer`` and records with ``halsampler``.  Used by the end-to-end test
and by anyone who wants to check a stream on the controller side::

    from cncmotion.hal import play_through_hal
    received = play_through_hal("part.txt", n_joints=5)     # (samples, 5), what the pins held

Alignment.  The sampler runs from ``start``, before halstreamer has put the first line into the FIFO
(measured here: 2-3 ticks), and after the FIFO runs empty the pins keep their last value; neither
the leading zeros nor the held tail can be told from stream content in general (a stream may well
start at 0 and end at rest).  So the alignment does not guess from content: the streamer's own
``empty`` pin, inverted by a ``not``, gates ``sampler.0.enable``, so exactly the ticks on which a
stream line reached the pins are recorded, sample for sample.  The streamer's ``underruns`` counter is
recorded too: its value at the first sample is the number of leading ticks, its growth inside the
stream counts ticks on which the FIFO ran dry mid-stream (a real machine would have held position).

Precision.  halsampler prints floats with ``printf("%f")``: 6 decimals.  With ``exact=True`` each pin
is also recorded through a ``mult2`` by 2**128 (a power of two: the product is exact), whose ``%f``
text pins the double down: for |v| >= 2**-95 (about 2.5e-29) the value is recovered bit for bit, below
that within 2**-148.  ``HalPlayback.printed`` keeps halsampler's own 6-decimal text of the pins.

Running as root, rtapi_app refuses to run unless ``RTAPI_UID`` names a fallback user (65534 here);
``RTAPI_FIFO_PATH`` is the path of its control socket (a file in a private temporary folder, owned by
that user).  Only one HAL session can run on a machine at a time: concurrent calls from cncmotion wait
on a lock file, and a session started by something else (a LinuxCNC run) raises ``HalBusyError``.
On timeout or Ctrl-C the halrun process group is killed and ``halrun -U`` stops the realtime session
this call started (never one it did not start).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from .emit.halstreamer import validate_file
from .errors import CncMotionError

EXACT_SCALE = 2.0 ** 128
MAX_PINS = 21                      # loadrt streamer/sampler refuse a cfg of more than 21 items
FIFO_DEPTH = 16384
FALLBACK_UID = 65534
LOCK_NAME = "cncmotion-halrun.lock"
_BUSY_MARK = "Realtime already running"
_SKIP_MARK = "skipping the line"


class HalError(CncMotionError):
    """LinuxCNC's HAL could not play the stream (missing, failed, timed out, or data lost)."""


class HalBusyError(HalError):
    """Another HAL/LinuxCNC session is running on this machine."""


@dataclass(frozen=True)
class HalPlayback:
    """What the streamer's pins received, one row per stream line.

    values:         (samples, joints) float64: exact doubles with ``exact=True``, else halsampler's text.
    printed:        (samples, joints) str: halsampler's ``%f`` text of the pins (None when there are
                    not enough sampler pins for both copies, i.e. more than 10 joints with ``exact``).
    leading_ticks:  servo ticks before the first line reached the pins.
    gap_ticks:      ticks inside the stream on which the FIFO was empty (pins held; 0 in a clean run).
    hal_file:       the HAL file that was run.
    sampler_lines:  halsampler's output as it printed it (with ``tagged``, each line starts with its sample
                    counter): pins in order, the exact copies (``exact``), then the streamer's underruns.
    """

    values: np.ndarray
    printed: np.ndarray | None
    exact: bool
    leading_ticks: int
    gap_ticks: int
    hal_file: str
    sampler_lines: tuple[str, ...] = ()


def halrun_available() -> bool:
    """True when LinuxCNC's ``halrun`` is on PATH."""
    return shutil.which("halrun") is not None


def play_through_hal(stream_path, n_joints: int, period_ns: int = 1_000_000, *, exact: bool = True,
                     timeout_s: float | None = None) -> np.ndarray:
    """Values the streamer's pins received from ``stream_path``, (samples, n_joints); see ``run_hal_playback``."""
    return run_hal_playback(stream_path, n_joints, period_ns, exact=exact, timeout_s=timeout_s).values


def run_hal_playback(stream_path, n_joints: int, period_ns: int = 1_000_000, *, exact: bool = True,
                     timeout_s: float | None = None, busy_wait_s: float = 60.0, tagged: bool = False) -> HalPlayback:
    """Play ``stream_path`` (halstreamer text, ``n_joints`` values a line) on a ``period_ns`` servo thread.

    The file is first checked as halstreamer will read it (``emit.halstreamer.validate_file``), since
    halstreamer itself skips bad lines silently.  ``timeout_s`` defaults to 30 s plus three times the
    stream's duration.  ``busy_wait_s`` bounds the wait for another cncmotion playback to finish.
    ``tagged`` runs ``halsampler -t`` (a sample counter before each line of ``sampler_lines``).
    Raises HalError (HalBusyError when another session holds HAL).
    """
    n_joints = int(n_joints)
    if not 1 <= n_joints <= MAX_PINS - 1:
        raise HalError(f"n_joints must be 1..{MAX_PINS - 1} (one sampler pin records the streamer's underruns)")
    period_ns = int(period_ns)
    if period_ns < 10_000:
        raise HalError(f"period_ns must be >= 10000 (got {period_ns})")
    n_samples = validate_file(stream_path, n_joints)
    if n_samples == 0:
        raise HalError(f"{stream_path}: no samples to play")
    halrun = shutil.which("halrun")
    if halrun is None:
        raise HalError("halrun not found: install LinuxCNC's HAL (Debian/Ubuntu package linuxcnc-uspace)")
    direct = (not exact) or (2 * n_joints + 1 <= MAX_PINS)
    hal_text = hal_file_text(n_joints, n_samples, period_ns, exact=exact, direct=direct, tagged=tagged)
    if timeout_s is None:
        timeout_s = 30.0 + 3.0 * n_samples * period_ns * 1e-9

    deadline = time.monotonic() + busy_wait_s
    with _hal_lock(busy_wait_s):
        while True:
            with _private_dir() as work:
                os.symlink(os.path.abspath(os.fspath(stream_path)), os.path.join(work, "stream.txt"))
                with open(os.path.join(work, "play.hal"), "w") as f:
                    f.write(hal_text)
                try:
                    _run_halrun(halrun, work, timeout_s)
                except HalBusyError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(1.0)
                    continue
                with open(os.path.join(work, "samples.txt")) as f:
                    lines = f.read().splitlines()
            return _parse_samples(lines, n_samples, n_joints, exact, direct, hal_text, tagged)


def hal_file_text(n_joints: int, n_samples: int, period_ns: int, *, exact: bool, direct: bool,
                  tagged: bool = False) -> str:
    """The HAL file: streamer pins -> sampler (direct and/or x 2**128), sampler gated by not(empty)."""
    cols = (n_joints if direct else 0) + (n_joints if exact else 0)
    lines = ["# generated by cncmotion.hal: play stream.txt through streamer -> sampler",
             f"loadrt threads name1=servo period1={period_ns}",
             f"loadrt streamer depth={FIFO_DEPTH} cfg={'f' * n_joints}",
             f"loadrt sampler depth={FIFO_DEPTH} cfg={'f' * cols}s",
             "loadrt not names=cncm_fresh"]
    if exact:
        lines.append("loadrt mult2 names=" + ",".join(f"cncm_x{i}" for i in range(n_joints)))
        lines += [f"setp cncm_x{i}.in1 {int(EXACT_SCALE)}" for i in range(n_joints)]
    scaled_at = n_joints if direct else 0
    for i in range(n_joints):
        readers = ([f"sampler.0.pin.{i}"] if direct else []) + ([f"cncm_x{i}.in0"] if exact else [])
        lines.append(f"net cncm_j{i} streamer.0.pin.{i} => {' '.join(readers)}")
        if exact:
            lines.append(f"net cncm_s{i} cncm_x{i}.out => sampler.0.pin.{scaled_at + i}")
    lines += ["net cncm_empty streamer.0.empty => cncm_fresh.in",
              "net cncm_fresh cncm_fresh.out => sampler.0.enable",
              f"net cncm_underruns streamer.0.underruns => sampler.0.pin.{cols}",
              "addf streamer.0 servo",
              "addf cncm_fresh servo"]
    if exact:
        lines += [f"addf cncm_x{i} servo" for i in range(n_joints)]
    lines += ["addf sampler.0 servo",
              "start",
              "loadusr halstreamer stream.txt",
              f"loadusr -w halsampler {'-t ' if tagged else ''}-n {n_samples} samples.txt"]
    return "\n".join(lines) + "\n"


def _parse_samples(lines: list[str], n_samples: int, n_joints: int, exact: bool, direct: bool,
                   hal_text: str, tagged: bool = False) -> HalPlayback:
    if any(line.strip() == "overrun" for line in lines):
        raise HalError("halsampler reported an overrun: samples were lost (machine too loaded?)")
    if len(lines) != n_samples:
        raise HalError(f"halsampler recorded {len(lines)} samples; the stream has {n_samples}")
    cols = (n_joints if direct else 0) + (n_joints if exact else 0)
    fields = [line.split() for line in lines]
    if tagged:                                         # halsampler -t: the sample counter, then the pins
        if any(not f or not f[0].isdigit() or int(f[0]) != int(fields[0][0]) + k for k, f in enumerate(fields)):
            raise HalError("halsampler's sample counter is not consecutive: samples were lost")
        fields = [f[1:] for f in fields]
    if any(len(f) != cols + 1 for f in fields):
        bad = next(i for i, f in enumerate(fields) if len(f) != cols + 1)
        raise HalError(f"halsampler line {bad + 1} has {len(fields[bad])} fields; expected {cols + 1}")
    table = np.array(fields, dtype=object)
    printed = table[:, :n_joints].astype(str) if direct else None
    if exact:
        start = n_joints if direct else 0
        values = table[:, start:start + n_joints].astype(np.float64) / EXACT_SCALE
        if printed is not None:
            again = np.char.mod("%f", values)
            if not np.array_equal(again, printed):
                k, j = np.argwhere(again != printed)[0]
                raise HalError(f"sample {k} joint {j}: exact copy {values[k, j]!r} prints as {again[k, j]} "
                               f"but the pin printed {printed[k, j]}")
    else:
        values = printed.astype(np.float64)
    underruns = table[:, cols].astype(np.int64)
    return HalPlayback(values=values, printed=printed, exact=exact, leading_ticks=int(underruns[0]),
                       gap_ticks=int(underruns[-1] - underruns[0]), hal_file=hal_text, sampler_lines=tuple(lines))


def _run_halrun(halrun: str, work: str, timeout_s: float) -> None:
    env = dict(os.environ)
    if os.geteuid() == 0:
        env.setdefault("RTAPI_UID", str(FALLBACK_UID))
    env["RTAPI_FIFO_PATH"] = os.path.join(work, ".rtapi_fifo")
    out_path, err_path = os.path.join(work, "halrun.out"), os.path.join(work, "halrun.err")
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        proc = subprocess.Popen([halrun, "play.hal"], cwd=work, env=env, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=err, start_new_session=True)
    deadline = time.monotonic() + timeout_s
    try:
        while proc.poll() is None:
            if time.monotonic() > deadline:
                raise HalError(f"halrun did not finish within {timeout_s:.0f} s; stopped it. "
                               f"{_tail(err_path)}")
            if _SKIP_MARK in _read(err_path):
                raise HalError(f"halstreamer rejected a line of the stream: {_tail(err_path)}")
            time.sleep(0.05)
    except BaseException:
        _kill_and_unload(proc, halrun, env, err_path)
        raise
    errors = _read(err_path)
    if _BUSY_MARK in errors:
        raise HalBusyError("another HAL/LinuxCNC session is running on this machine (halrun: "
                           f"'{_BUSY_MARK}'); try again when it has finished")
    if proc.returncode != 0:
        raise HalError(f"halrun failed (exit {proc.returncode}): {_tail(err_path)}")
    if _SKIP_MARK in errors:
        raise HalError(f"halstreamer rejected a line of the stream: {_tail(err_path)}")


def _kill_and_unload(proc: subprocess.Popen, halrun: str, env: dict, err_path: str) -> None:
    """Stop the realtime session our halrun started (``halrun -U``), then its process group.

    ``halrun -U`` first, while our halrun is alive, so that rtapi_app and the user components exit
    through HAL and are reaped by their parents; killing the group first would leave them to init.
    """
    if proc.poll() is None and _BUSY_MARK not in _read(err_path):
        with contextlib.suppress(OSError, subprocess.SubprocessError):
            subprocess.run([halrun, "-U"], env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, timeout=30, start_new_session=True)
    for sig in (None, signal.SIGTERM, signal.SIGKILL):
        if sig is not None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
        try:
            proc.wait(5.0)
            break
        except subprocess.TimeoutExpired:
            continue


@contextlib.contextmanager
def _hal_lock(busy_wait_s: float):
    """One cncmotion playback at a time on this machine (HAL's shared memory is machine-wide)."""
    if os.path.exists("/tmp/linuxcnc.lock"):
        raise HalBusyError("/tmp/linuxcnc.lock exists: a LinuxCNC session is running on this machine")
    path = os.path.join(tempfile.gettempdir(), LOCK_NAME)
    try:                      # open before create: O_CREAT on another user's file in /tmp can be refused
        fd = os.open(path, os.O_RDONLY)                    # (flock works on a read-only descriptor)
    except FileNotFoundError:
        fd = os.open(path, os.O_RDONLY | os.O_CREAT, 0o644)
    try:
        deadline = time.monotonic() + busy_wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise HalBusyError(f"another cncmotion HAL playback holds {path} "
                                       f"for more than {busy_wait_s:.0f} s") from None
                time.sleep(0.2)
        yield
    finally:
        os.close(fd)                             # closing releases the lock


@contextlib.contextmanager
def _private_dir():
    """Temporary folder for the HAL files; owned by the fallback user when running as root, because
    rtapi_app (running as that user) creates its socket there."""
    work = tempfile.mkdtemp(prefix="cncmotion-hal-")
    try:
        if os.geteuid() == 0:
            os.chown(work, int(os.environ.get("RTAPI_UID", FALLBACK_UID)), -1)
            os.chmod(work, 0o755)
        yield work
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _read(path: str) -> str:
    try:
        with open(path, "rb") as f:
            return f.read().decode("utf-8", "replace")
    except OSError:
        return ""


def _tail(path: str, n: int = 8) -> str:
    noise = ("Running with fallback_uid", "Note: Using POSIX non-realtime")
    lines = [ln for ln in _read(path).splitlines() if ln.strip() and not ln.startswith(noise)]
    return " | ".join(lines[-n:]) if lines else "(no message)"
