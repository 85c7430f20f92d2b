"""Compiled kernels: numba's ``njit`` with the options every loop kernel of cncmotion uses.

The hot loops of a conversion (inverse kinematics of every sample, the rational quadratic arcs' speed and
jets, the profile's sampling and filter, u(s)) run as sequential compiled loops over samples instead of
chains of whole-array numpy operations: one pass over the data, no temporaries, and the sequential steps
(branch continuity, unwrapping, running sums) as plain loops.

* ``cache=True``: a kernel is compiled on its first call and the machine code kept on disk (in the package's
  ``__pycache__`` where writable, else numba's user cache directory, or ``NUMBA_CACHE_DIR``), so an
  installation pays each compile once; ``benchmarks/bench_biarc.py`` prints the cold and warm figures.
* ``fastmath`` stays off and ``error_model="numpy"``: IEEE arithmetic in the order the source gives, division
  by zero giving inf or nan as numpy does (the callers test for them), so a kernel's result is the same on
  every run (byte-identical streams) and agrees with the numpy formula it replaces to rounding; the tests
  hold each kernel against that formula.
* ``nogil=True``: a caller may run kernels from threads.

numba is imported when the first module holding a kernel is (the time law's), not by ``cncmotion.cli``.
"""

from __future__ import annotations

import numba

KERNEL_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False}


def kernel(fn):
    """``numba.njit`` with ``KERNEL_OPTIONS``, compiled lazily for the argument types of each call."""
    return numba.njit(**KERNEL_OPTIONS)(fn)


def inline_kernel(fn):
    """A helper of other kernels, compiled into each kernel that calls it (numba's ``inline="always"``, else the
    ``kernel`` options): LLVM does not inline a call between compiled functions that pass arrays, and such a
    call costs about as much as the arithmetic of a sample."""
    return numba.njit(inline="always", **KERNEL_OPTIONS)(fn)
