"""End to end with the real consumer: a stream cncmotion writes, played through LinuxCNC's HAL.

halrun runs a 1 ms servo thread with streamer -> sampler (cncmotion.hal); the pins must hold the
stream's values sample for sample: halsampler's own 6-decimal text equals printf("%f") of the written
values, and the exact copy (pins x 2**128) equals the written doubles bit for bit.  Skipped where
LinuxCNC (Debian package linuxcnc-uspace) is not installed.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from cncmotion.emit import StreamMeta, read_stream, write_stream
from cncmotion.emit.meta import StreamFormatError
from cncmotion.hal import HalBusyError, HalError, hal_file_text, run_hal_playback

needs_hal = pytest.mark.skipif(shutil.which("halrun") is None, reason="LinuxCNC halrun not installed")
JOINTS = ("x", "y", "z", "a", "c")


def synthetic_stream(m=3000):
    """5 joints of smooth motion with awkward values: negatives, C far past 360, tiny numbers,
    full 17-digit doubles, exact zeros; starting at 0 and ending at rest (a stream content alone
    cannot be aligned by)."""
    t = np.arange(m) * 1e-3
    s = np.sin(np.pi * t / t[-1]) ** 2                       # 0 -> 1 -> 0, at rest at both ends
    v = np.column_stack([
        -123.456789 * s + 1e-3 * np.sin(50 * t),
        -0.1 - 7.0 * np.sin(2 * t) ** 3,
        3e-7 * np.sin(40 * t) * s,                              # nanometres
        -30.0 + 20.0 * np.sin(t) - 1e-9 * t,
        370.0 + 1000.0 * t ** 2 + np.pi,                        # unwrapped C past 360 .. 9000 deg
    ])
    v[0] = 0.0
    v[1:9, 2] = [1e-12, -1e-12, 5e-29, 0.1, -2.5e-7, 5e-7, 2.0 ** -60, -(2.0 ** -94)]
    v[-1] = v[-2]
    return t, v


def _play(path, **kw):
    try:
        return run_hal_playback(path, 5, **kw)
    except HalBusyError as exc:                                # another LinuxCNC run holds HAL
        pytest.skip(str(exc))


@pytest.mark.lcnc
@needs_hal
def test_pins_equal_the_stream_sample_for_sample(tmp_path):
    t, v = synthetic_stream()
    path = tmp_path / "stream.txt"
    write_stream(path, "halstreamer", t, v,
                 StreamMeta("synthetic", "test_hal_playback", 1e-3, JOINTS, ("mm", "mm", "mm", "deg", "deg")))
    written = read_stream(path).values
    assert np.array_equal(written, v)                          # %.17g: the text is the double
    pb = _play(path)
    assert pb.values.shape == v.shape
    assert pb.gap_ticks == 0                                   # the FIFO never ran dry mid-stream
    # to the precision halsampler prints (printf "%f"), sample for sample
    assert np.array_equal(pb.printed, np.char.mod("%f", written))
    # and bit for bit through the exact copy: the controller received exactly the doubles written
    k = np.argwhere(pb.values != written)
    assert k.size == 0, f"first difference at sample {k[0][0]}, joint {k[0][1]}"


@pytest.mark.lcnc
@needs_hal
def test_rounded_stream_is_received_as_printed(tmp_path):
    t, v = synthetic_stream(m=1500)
    path = tmp_path / "stream10.txt"
    write_stream(path, "halstreamer", t, v,
                 StreamMeta("synthetic", "p", 1e-3, JOINTS, "mm"), precision=10)
    pb = _play(path)
    as_printed = np.array([[float("%.10g" % x) for x in row] for row in v])
    assert np.array_equal(pb.values, as_printed)               # what the controller sees is the text
    assert not np.array_equal(pb.values, v)


def test_stream_checked_before_hal_runs(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("# header\n1 2 3 4 5\n1 2 3 4\n")
    with pytest.raises(StreamFormatError, match=r"bad.txt:3: 4 fields; expected 5"):
        run_hal_playback(path, 5)
    path.write_text("1 2 3 4 5\n1 2 3 4 nan\n")
    with pytest.raises(StreamFormatError, match="not a finite decimal"):
        run_hal_playback(path, 5)
    path.write_text("1 2 3 4 5")
    with pytest.raises(StreamFormatError, match="no newline"):
        run_hal_playback(path, 5)
    with pytest.raises(HalError, match="n_joints"):
        run_hal_playback(path, 21)


def test_hal_file_gates_the_sampler_on_fresh_stream_data():
    text = hal_file_text(3, 100, 1_000_000, exact=True, direct=True)
    assert "loadrt streamer depth=16384 cfg=fff\n" in text
    assert "loadrt sampler depth=16384 cfg=ffffffs\n" in text           # 3 direct, 3 exact, underruns
    assert "net cncm_fresh cncm_fresh.out => sampler.0.enable\n" in text
    assert "setp cncm_x0.in1 340282366920938463463374607431768211456\n" in text     # 2**128
    order = [ln.split()[1] for ln in text.splitlines() if ln.startswith("addf")]
    assert order[0] == "streamer.0" and order[-1] == "sampler.0"        # same tick, streamer first
    assert text.rstrip().endswith("loadusr -w halsampler -n 100 samples.txt")


@pytest.mark.lcnc
@needs_hal
def test_timeout_stops_the_session_it_started(tmp_path):
    t, v = synthetic_stream(m=3000)
    meta = StreamMeta("synthetic", "p", 1e-3, JOINTS, "mm")
    long_path, short_path = tmp_path / "long.txt", tmp_path / "short.txt"
    write_stream(long_path, "halstreamer", t, v, meta)
    write_stream(short_path, "halstreamer", t[:200], v[:200], meta)
    with pytest.raises(HalError, match="did not finish within 1 s"):
        try:
            run_hal_playback(long_path, 5, timeout_s=1.0)
        except HalBusyError as exc:
            pytest.skip(str(exc))
    pb = _play(short_path)                                     # HAL was cleaned up: a new session runs
    assert np.array_equal(pb.values, v[:200])
