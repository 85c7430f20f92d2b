"""Threads within one conversion: independent parts of the work (the paths of a program's runs, their time-law
grids) run on a small pool of threads, their results taken in the order of the parts.

The hot loops are numba kernels compiled with ``nogil=True`` (``cncmotion.jit``) and numpy's large array
operations, both of which release the GIL, so two threads keep two cores busy for much of a conversion.  Each
part is computed by the same code on the same inputs as in one thread and the results are assembled in a fixed
order, so the stream is byte for byte the one of a single thread (``tests/test_parallel.py``).

``workers()``: the number of threads, ``CNCMOTION_WORKERS`` in the environment (a positive integer; 1 runs
everything in the calling thread) or else min(2, the processors this process may run on).  A call of
``ordered_map`` from inside a worker runs its parts in that worker (no nested waits on the pool).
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
