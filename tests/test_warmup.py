"""``cncmotion warmup``: afterwards a conversion of a shipped program needs no kernel specialisation that
warmup did not compile or load.

One child process runs ``warmup`` and then converts ``programs/square-ac.ngc`` through the same interpolator
(``cncmotion convert``, halstreamer and csv streams written, so the writers' kernel counts too),
listing every numba dispatcher of the loaded ``cncmotion`` modules and its signatures in memory (compiled or
loaded from numba's cache) before warmup, after it and after the conversion.  The kernels load from the
worktree's cache after the first test run, so each case costs a few seconds of CPU; ``benchmarks/
bench_first_run.py --warmup`` measures the same thing against an emptied cache.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cncmotion.commands.warmup import warmup_program_text
from cncmotion.machine import load_machine

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys
from numba.core.dispatcher import Dispatcher
from click.testing import CliRunner
from cncmotion.commands.convert import convert
from cncmotion.commands.warmup import warmup

def loaded():
    out = set()
    for name, module in list(sys.modules.items()):
        if name.startswith("cncmotion") and module is not None:
            for attr, value in vars(module).items():
                if isinstance(value, Dispatcher):
                    out.update(f"{name}.{attr}{sig}" for sig in value.signatures)
    return out

interpolator, program, out = sys.argv[1], sys.argv[2], sys.argv[3]
before = loaded()
result = CliRunner().invoke(warmup, ["-i", interpolator, "-m", "xyzac-trt"])
assert result.exit_code == 0, result.output
after_warmup = loaded()
for fmt in ("halstreamer", "csv"):
    done = CliRunner().invoke(convert, [program, "-m", "xyzac-trt", "-i", interpolator, "-f", fmt, "-o",
                                        f"{out}.{fmt}", "-q"])
    assert done.exit_code == 0, done.output
after_conversion = loaded()
print(json.dumps({"output": result.output, "warmed": sorted(after_warmup - before),
                  "new": sorted(after_conversion - after_warmup)}))
"""


def test_warmup_program_uses_the_machines_rotary_letters():
    text = warmup_program_text(load_machine("xyzbc-trt"))
    assert " B-20" in text and " C90" in text and " A" not in text


@pytest.mark.parametrize("interpolator", ["linear", "biarc"])
def test_after_warmup_a_conversion_needs_no_new_kernel(interpolator, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    done = subprocess.run([sys.executable, "-c", CHILD, interpolator, str(ROOT / "programs" / "square-ac.ngc"),
                           str(tmp_path / "square-ac")],
                          env=env, cwd=ROOT, capture_output=True, text=True, check=True)
    seen = json.loads(done.stdout.splitlines()[-1])
    assert f"1 conversions ({interpolator} on 1 machines)" in seen["output"]
    assert len(seen["warmed"]) > 10                         # the listing sees what warmup compiled or loaded
    assert any("_tcp_kernel" in s for s in seen["warmed"])
    assert seen["new"] == []
