"""cncmotion.jit: the kernel decorator's options and its fallback where numba cannot cache."""

from __future__ import annotations

import logging

import numpy as np

from cncmotion import jit


def _compile_from_source(decorator):
    """A kernel whose source has no file: numba finds no cache locator for it, as for a read-only install."""
    namespace = {"np": np}
    exec("def total(x):\n    s = 0.0\n    for v in x:\n        s += v\n    return s\n", namespace)
    return decorator(namespace["total"])


def test_kernel_without_a_cache_directory_compiles_uncached_and_warns_once(caplog, monkeypatch):
    monkeypatch.setattr(jit, "_warned_uncached", False)
    with caplog.at_level(logging.WARNING, logger="cncmotion.jit"):
        first = _compile_from_source(jit.kernel)
        second = _compile_from_source(jit.inline_kernel)
    assert first(np.arange(5.0)) == 10.0
    assert second(np.arange(4.0)) == 6.0
    warnings = [r for r in caplog.records if "NUMBA_CACHE_DIR" in r.getMessage()]
    assert len(warnings) == 1


def test_kernels_are_cached_and_ieee():
    assert jit.KERNEL_OPTIONS["cache"] is True
    assert jit.KERNEL_OPTIONS["fastmath"] is False
    assert jit.KERNEL_OPTIONS["error_model"] == "numpy"

    @jit.kernel
    def ratio(a, b):
        return a / b

    # numpy's error model: division by zero gives inf / nan, not ZeroDivisionError
    assert ratio(1.0, 0.0) == np.inf
    assert np.isnan(ratio(0.0, 0.0))


def test_a_conversion_process_imports_no_scipy_linalg_and_a_kernel_still_has_blas():
    """numba's import-time BLAS probe is skipped (``jit._skip_blas_probe``): a kernel loaded from the cache does not
    import scipy.linalg, and one that calls np.dot is compiled against scipy's BLAS as before."""
    import subprocess
    import sys
    code = (
        "import sys, numpy as np\n"
        "from cncmotion.timelaw.hermite import hermite_inverse\n"
        "hermite_inverse(0.5, np.zeros(3), np.ones(3), np.ones(3), np.ones(3), np.ones(3), np.zeros(3), np.zeros(3))\n"
        "print('scipy.linalg' in sys.modules)\n"
        "import numba\n"
        "f = numba.njit(lambda a, b: np.dot(a, b))\n"
        "a = np.arange(6.0).reshape(2, 3)\n"
        "print(np.array_equal(f(a, a.T.copy()), a @ a.T), 'scipy.linalg' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "True"]


def test_a_cached_kernel_is_loaded_without_refreshing_numbas_compiler_and_runs():
    """``jit._LoadWithoutRefresh``: a kernel found in the cache is loaded with numba's runtime only, not numba's
    refresh of its compiler contexts (which imports the lowering of everything numba compiles, np.random's among
    them); the loaded kernel gives what a compiled one does.  The first child fills the cache if it is cold."""
    import subprocess
    import sys
    code = (
        "import sys, numpy as np\n"
        "from cncmotion.timelaw.hermite import hermite_inverse\n"
        "r = hermite_inverse(0.5, np.zeros(3), np.ones(3), np.ones(3), np.ones(3), np.ones(3), np.zeros(3),"
        " np.zeros(3))\n"
        "print(repr(np.asarray(r).tolist()), 'numba.np.random.generator_methods' in sys.modules)\n"
    )
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
            for _ in range(2)]
    assert runs[1][-1] == "False"
    assert runs[1][:-1] == runs[0][:-1]
