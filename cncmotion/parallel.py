"""Threads within one conversion: independent parts of the work run on a small pool of threads, their results
taken in the order of the parts.  The parts: the paths of a window's runs (``pipeline.build_measures``), each
path's part of the time-law grid (``timelaw.grid._build_grid``), the node speeds of a linear path's quadrature
in two row ranges (``timelaw.measure.PathMeasure``), the trial filter lengths' first plans
(``timelaw.plan.fastest_fir``), and the text of the next chunks of a halstreamer stream while the one before is
written (``emit._common.row_chunks``; the CSV writer hands it one chunk at a time, so it gains nothing there).

The hot loops are numba kernels compiled with ``nogil=True`` (``cncmotion.jit``) and numpy's large array
operations, both of which release the GIL, so two threads keep two cores busy for much of a conversion.  Each
part is computed by the same code on the same inputs as in one thread and the results are assembled in a fixed
order, so the stream is byte for byte the one of a single thread (``tests/test_parallel.py``).

``workers()``: the number of threads, ``CNCMOTION_WORKERS`` in the environment (a positive integer; 1 runs
everything in the calling thread) or else min(2, the processors this process may run on).  A call of
``ordered_map`` from inside a worker runs its parts in that worker (no nested waits on the pool).  A forked
child makes its own pool; ``convert -j N`` (N > 1) runs each program on one thread unless the variable is set.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

ENV_WORKERS = "CNCMOTION_WORKERS"
DEFAULT_MAX_WORKERS = 2

_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_lock = threading.Lock()
_inside = threading.local()


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def workers() -> int:
    """Threads a conversion uses (module docstring); an unusable ``CNCMOTION_WORKERS`` is a ValueError."""
    text = os.environ.get(ENV_WORKERS, "").strip()
    if not text:
        return max(1, min(DEFAULT_MAX_WORKERS, _cpus()))
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{ENV_WORKERS} must be a positive integer (got {text!r})")
    return n


def _executor(n: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _pool_lock:
        if _pool is None or _pool_size != n:
            if _pool is not None:
                _pool.shutdown(wait=True)
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="cncmotion",
                                       initializer=_mark_worker)
            _pool_size = n
        return _pool


def _mark_worker() -> None:
    _inside.worker = True


def _forget_pool() -> None:
    """In a forked child (``convert -j N``): the parent's threads are not there, so a new pool is made."""
    global _pool, _pool_size, _pool_lock
    _pool, _pool_size, _pool_lock = None, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def ordered_map(fn, items) -> list:
    """[fn(item) for item in items], the items spread over ``workers()`` threads, the results in the items'
    order; the first item's exception (in that order) is raised, as in one thread."""
    items = list(items)
    n = workers()
    if n < 2 or len(items) < 2 or getattr(_inside, "worker", False):
        return [fn(item) for item in items]
    return list(_executor(n).map(fn, items))


def row_ranges(n: int, least: int) -> list:
    """[a, b) ranges that cover rows 0 .. n in order: one per worker where each gets at least ``least`` rows,
    else the one range (0, n).  For work that is row by row (each row's result its own): the parts of
    ``ordered_map`` over these ranges, concatenated, are the rows of one call."""
    k = max(1, min(workers(), n // max(1, least)))
    cuts = [n * i // k for i in range(k + 1)]
    return list(zip(cuts[:-1], cuts[1:]))


def ordered_iter(fn, items):
    """The results fn(item) for item in items, yielded in the items' order while the ``workers()`` threads
    compute the next ones (at most that many ahead of the consumer: the memory of a few results): for a
    consumer that writes result k while k + 1 is made.  One worker, or a call from inside a worker: one at
    a time in the calling thread."""
    n = workers()
    if n < 2 or getattr(_inside, "worker", False):
        for item in items:
            yield fn(item)
        return
    pool = _executor(n)
    pending = []
    try:
        for item in items:
            pending.append(pool.submit(fn, item))
            if len(pending) > n:
                yield pending.pop(0).result()
        while pending:
            yield pending.pop(0).result()
    finally:
        for future in pending:
            future.cancel()
