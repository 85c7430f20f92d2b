"""Threads within one conversion (``cncmotion.parallel``): results in the parts' order, the streams with one and
two workers byte for byte the same, ``CNCMOTION_WORKERS`` read and checked."""

from __future__ import annotations

import multiprocessing
import threading
from pathlib import Path

import pytest
from click.testing import CliRunner

from cncmotion import parallel
from cncmotion.cli import cli
from cncmotion.gcode import parse_file
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw import measure

PROGRAMS = Path(__file__).resolve().parents[1] / "programs"


def test_workers_default_and_environment(monkeypatch):
    monkeypatch.delenv(parallel.ENV_WORKERS, raising=False)
    assert 1 <= parallel.workers() <= parallel.DEFAULT_MAX_WORKERS
    monkeypatch.setenv(parallel.ENV_WORKERS, "1")
    assert parallel.workers() == 1
    monkeypatch.setenv(parallel.ENV_WORKERS, " 3 ")
    assert parallel.workers() == 3
    for bad in ("0", "-2", "two"):
        monkeypatch.setenv(parallel.ENV_WORKERS, bad)
        with pytest.raises(ValueError, match=parallel.ENV_WORKERS):
            parallel.workers()


def test_ordered_map_keeps_the_order_and_the_first_error(monkeypatch):
    monkeypatch.setenv(parallel.ENV_WORKERS, "2")
    threads = set()

    def slow_square(i):
        threads.add(threading.current_thread().name)
        # the early parts finish last: the order must still be the parts'
        threading.Event().wait(0.002 * (20 - i))
        return i * i
    assert parallel.ordered_map(slow_square, range(20)) == [i * i for i in range(20)]
    assert any(name.startswith("cncmotion") for name in threads)

    def fails(i):
        if i in (3, 7):
            raise KeyError(i)
        return i
    with pytest.raises(KeyError) as info:
        parallel.ordered_map(fails, range(10))
    assert info.value.args == (3,)


def test_nested_calls_run_inside_the_worker(monkeypatch):
    monkeypatch.setenv(parallel.ENV_WORKERS, "2")

    def inner(i):
        return parallel.ordered_map(lambda j: (i, j, threading.current_thread().name), range(3))
    for rows in parallel.ordered_map(inner, range(4)):
        assert len({name for _, _, name in rows}) == 1       # one thread ran every part of a nested call
        assert [(i, j) for i, j, _ in rows] == [(rows[0][0], j) for j in range(3)]


def test_row_ranges_cover_the_rows_in_order(monkeypatch):
    monkeypatch.setenv(parallel.ENV_WORKERS, "2")
    assert parallel.row_ranges(10, 20) == [(0, 10)]
    assert parallel.row_ranges(41, 20) == [(0, 20), (20, 41)]
    monkeypatch.setenv(parallel.ENV_WORKERS, "1")
    assert parallel.row_ranges(10 ** 6, 20) == [(0, 10 ** 6)]


def _plan(monkeypatch, workers, program, interpolator):
    monkeypatch.setenv(parallel.ENV_WORKERS, str(workers))
    traj = plan_motion(parse_file(program), load_machine("xyzac-trt"), interpolator, {})
    return traj.joints.tobytes() + traj.block.tobytes()


@pytest.mark.parametrize("interpolator", ["linear", "biarc", "subdivision"])
def test_one_and_two_workers_plan_the_same_stream(monkeypatch, interpolator):
    # a native path's quadrature split at a few rows already, so that the small program splits it too
    monkeypatch.setattr(measure, "SPLIT_ROWS", 8)
    used = []
    real = parallel.ordered_map

    def spy(fn, items):
        items = list(items)
        used.append(len(items))
        return real(fn, items)
    monkeypatch.setattr(measure, "ordered_map", spy)
    one = _plan(monkeypatch, 1, PROGRAMS / "square-ac.ngc", interpolator)
    assert used and max(used) == 1
    used.clear()
    two = _plan(monkeypatch, 2, PROGRAMS / "square-ac.ngc", interpolator)
    if interpolator == "linear":
        assert max(used) == 2            # the quadrature was split over two workers
    assert one == two
    assert _plan(monkeypatch, 2, PROGRAMS / "square-ac.ngc", interpolator) == two


def test_convert_writes_the_same_bytes_with_one_and_two_workers(tmp_path, monkeypatch):
    outputs = []
    for workers in (1, 2, 2):
        monkeypatch.setenv(parallel.ENV_WORKERS, str(workers))
        out = tmp_path / f"out{len(outputs)}.txt"
        r = CliRunner().invoke(cli, ["convert", str(PROGRAMS / "square-ac.ngc"), "-m", "xyzac-trt",
                                     "-i", "biarc", "-f", "halstreamer", "-o", str(out), "-q"],
                               catch_exceptions=False)
        assert r.exit_code == 0, r.output
        outputs.append(out.read_bytes())
    assert len(outputs[0]) > 0 and outputs[0] == outputs[1] == outputs[2]


def test_ordered_iter_yields_in_order_a_few_ahead(monkeypatch):
    monkeypatch.setenv(parallel.ENV_WORKERS, "2")
    started = []

    def part(i):
        started.append(i)
        threading.Event().wait(0.001 * (i % 3))
        return -i
    got = []
    for value in parallel.ordered_iter(part, range(12)):
        got.append(value)
        assert max(started) <= len(got) + 2          # at most the workers' count ahead of the consumer
    assert got == [-i for i in range(12)]
    monkeypatch.setenv(parallel.ENV_WORKERS, "1")
    assert list(parallel.ordered_iter(part, range(3))) == [0, -1, -2]


def _child_map(send):
    send.send(parallel.ordered_map(lambda i: i + 1, range(4)))


def test_a_forked_child_makes_its_own_pool(monkeypatch):
    monkeypatch.setenv(parallel.ENV_WORKERS, "2")
    assert parallel.ordered_map(lambda i: i, range(4)) == [0, 1, 2, 3]      # the parent's pool exists
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_child_map, args=(send,), daemon=True)
    process.start()
    assert receive.poll(60), "the child's ordered_map did not finish"
    assert receive.recv() == [1, 2, 3, 4]
    process.join(10)
