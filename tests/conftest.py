"""Test session set-up: the reference numerics of the pinned stream digests (``tests/test_stream_hashes.py``).

numpy sends its float64 loops of pow, exp, sin and the like to AVX-512 code where the CPU has it, and OpenBLAS
picks its kernels by CPU type; both change the last bits of some results, so a stream planned on an AVX-512
machine differs in some samples' last bits from one planned on an AVX2 machine (each machine's own streams stay
byte-identical from run to run).  The digests were taken with numpy's AVX2 dispatch and OpenBLAS's Haswell
kernels.  Before numpy is first imported, this sets both for the session (and so for the child processes the
tests start) on a CPU that has AVX2 and FMA; where numpy was imported earlier, or the CPU lacks them, the
digest test skips and says why (``reference_numerics_reason``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# numpy 2.4's dispatch targets above X86_V3 (AVX2, FMA), and the AVX-512 ones of older numpy releases
REFERENCE_NUMERICS = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR AVX512F AVX512CD AVX512_KNL AVX512_KNM "
                                "AVX512_SKX AVX512_CLX AVX512_CNL",
    "OPENBLAS_CORETYPE": "Haswell",
}


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    line = next((row for row in text.splitlines() if row.startswith("flags")), "")
    return set(line.partition(":")[2].split())


def _apply_reference_numerics() -> str | None:
    """Set ``REFERENCE_NUMERICS`` in the environment; the reason it could not be, or None."""
    if "numpy" in sys.modules:
        return "numpy was imported before tests/conftest.py could choose its SIMD dispatch"
    if not {"avx2", "fma"} <= _cpu_flags():
        return "this CPU has no AVX2 and FMA, the reference numerics of the pinned digests"
    os.environ.update(REFERENCE_NUMERICS)
    return None


reference_numerics_reason = _apply_reference_numerics()
