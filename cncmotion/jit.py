"""Compiled kernels: numba's ``njit`` with the options every loop kernel of cncmotion uses.

The hot loops of a conversion (inverse kinematics of every sample, the rational quadratic arcs' speed and
jets, the profile's sampling and filter, u(s)) run as sequential compiled loops over samples instead of
chains of whole-array numpy operations: one pass over the data, no temporaries, and the sequential steps
(branch continuity, unwrapping, running sums) as plain loops.

* ``cache=True``: a kernel is compiled on its first call and the machine code kept on disk (in the package's
  ``__pycache__`` where writable, else numba's user cache directory, or ``NUMBA_CACHE_DIR``), so an
  installation pays each compile once (``cncmotion warmup``, which the README's Quick start runs, pays them all
  up front); ``benchmarks/bench_first_run.py`` prints the first-run and warm figures and
  ``benchmarks/profile_compile.py`` each kernel's compile time.  A kernel has no eager signature:
  it compiles on its first call for the argument types of that call (a read-only or non-contiguous array is
  another type, and another compile), so a conversion compiles only the kernels its interpolator and
  kinematics call.  Where
  no cache directory is writable (a read-only installation run by a user without a home), kernels are
  compiled in every process instead, with one warning naming ``NUMBA_CACHE_DIR``.
* ``fastmath`` stays off and ``error_model="numpy"``: IEEE arithmetic in the order the source gives, division
  by zero giving inf or nan as numpy does (the callers test for them), so a kernel's result is the same on
  every run (byte-identical streams) and agrees with the numpy formula it replaces to rounding; the tests
  hold each kernel against that formula.
* ``nogil=True``: a caller may run kernels from threads.

numba is imported when the first module holding a kernel is (the time law's), not by ``cncmotion.cli``; with it
numba's array-math lowering, without its import-time probe for scipy's BLAS (``_skip_blas_probe``).  A kernel
found in the cache is loaded without numba's refresh of its compiler contexts (``_LoadWithoutRefresh``: the
refresh imports and registers the typing and lowering of everything numba can compile, about 0.1 s of CPU in
every process, and loading machine code needs only numba's runtime); a kernel that must be compiled is
compiled by numba's compiler, which refreshes the contexts itself.
"""

from __future__ import annotations

import logging

import numba

log = logging.getLogger("cncmotion.jit")


def _skip_blas_probe():
    """Import ``numba.np.arraymath`` (which numba imports anyway when it first compiles a kernel or loads one whose
    cached data names it) with its import-time BLAS probe answered "absent".

    The probe (``_HAVE_BLAS = _check_blas()``) imports scipy.linalg.cython_blas, and with it all of scipy.linalg:
    about 0.25 s of CPU in every process, for an answer numba uses only to choose the inner product of
    ``np.correlate`` / ``np.convolve`` in compiled code, which no kernel here calls.  ``np.dot`` and
    ``np.linalg`` in a kernel still get scipy's BLAS: numba.np.linalg's own ``ensure_blas``, restored here, imports
    it when such a kernel is compiled.  Nothing is changed when arraymath is already imported or numba's
    layout is not the one expected."""
    import sys
    if "numba.np.arraymath" in sys.modules:
        return
    try:
        from numba.np import linalg
    except ImportError:
        return
    real = getattr(linalg, "ensure_blas", None)
    if not callable(real):
        return

    def absent():
        raise ImportError("numba's import-time BLAS probe skipped by cncmotion.jit")

    linalg.ensure_blas = absent
    try:
        from numba.np import arraymath
    finally:
        linalg.ensure_blas = real
    if getattr(arraymath, "ensure_blas", None) is absent:
        arraymath.ensure_blas = real


def _runtime_only(target_context):
    """What loading a cached kernel needs of numba's refresh: its runtime (NRT), which the loaded machine code
    calls to allocate arrays."""
    from numba.core.runtime import rtsys
    rtsys.initialize(target_context)


def _cache_class():
    """numba's ``FunctionCache`` with ``load_overload`` not refreshing the compiler contexts (``_runtime_only``
    instead; on a miss numba's compiler refreshes them before it compiles).  None when numba's layout is not the
    one expected: its own cache is then used as it is."""
    try:
        from numba.core.caching import FunctionCache
        from numba.core.runtime import rtsys
    except ImportError:
        return None
    if not (callable(getattr(FunctionCache, "_load_overload", None)) and callable(getattr(rtsys, "initialize", None))
            and callable(getattr(FunctionCache, "_guard_against_spurious_io_errors", None))):
        return None

    class _LoadWithoutRefresh(FunctionCache):
        def load_overload(self, sig, target_context):
            _runtime_only(target_context)
            data = None                 # (numba's guard may swallow an error: then nothing was loaded)
            with self._guard_against_spurious_io_errors():
                data = self._load_overload(sig, target_context)
            return data

    return _LoadWithoutRefresh


_skip_blas_probe()
_LoadWithoutRefresh = _cache_class()

KERNEL_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False}


_warned_uncached = False


def _njit(fn, **options):
    global _warned_uncached
    try:
        dispatcher = numba.njit(**options)(fn)
    except RuntimeError as exc:
        # numba raises this at decoration when no cache locator can write (or the source has no file)
        if "cannot cache" not in str(exc):
            raise
        if not _warned_uncached:
            log.warning("no writable directory for numba's kernel cache (%s); compiled kernels are compiled in "
                        "every process: set NUMBA_CACHE_DIR to a writable directory", exc)
            _warned_uncached = True
        return numba.njit(**{**options, "cache": False})(fn)
    cache = getattr(dispatcher, "_cache", None)
    if _LoadWithoutRefresh is not None and type(cache) is _LoadWithoutRefresh.__base__:
        cache.__class__ = _LoadWithoutRefresh
    return dispatcher


def kernel(fn):
    """``numba.njit`` with ``KERNEL_OPTIONS``, compiled lazily for the argument types of each call."""
    return _njit(fn, **KERNEL_OPTIONS)


def inline_kernel(fn):
    """A helper of other kernels, compiled into each kernel that calls it (numba's ``inline="always"``, else the
    ``kernel`` options): LLVM does not inline a call between compiled functions that pass arrays, and such a
    call costs about as much as the arithmetic of a sample."""
    return _njit(fn, inline="always", **KERNEL_OPTIONS)
