"""Every script under benchmarks/ imports against the package as it is (what runs under ``if __name__ == "__main__"`` does not) and says what it measures.

A benchmark that names a function the package has moved or renamed fails here rather than when someone runs it
for its figures (bench_time_budget.py imported ``interpolate.segment`` and ``pipeline._build_paths`` for a while
after both had moved).  The scripts' figures are not computed: that is what running them is for."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("script", BENCHMARKS, ids=[p.name for p in BENCHMARKS])
def test_benchmark_script_imports(script, monkeypatch):
    spec = importlib.util.spec_from_file_location(f"_bench_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.syspath_prepend(str(script.parent))          # scripts import their sibling scripts
    monkeypatch.setitem(sys.modules, spec.name, module)      # dataclasses look their module up there
    spec.loader.exec_module(module)
    assert module.__doc__ and module.__doc__.strip(), f"{script.name} says nothing of what it measures"
