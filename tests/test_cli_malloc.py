"""cli.tune_malloc: glibc's malloc kept from unmapping a conversion's large temporaries, unless the user tunes it."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

CODE = "from cncmotion.cli import tune_malloc; print(tune_malloc())"


def _run(extra_env):
    env = {k: v for k, v in os.environ.items() if k != "GLIBC_TUNABLES" and not k.startswith("MALLOC_")}
    env.update(extra_env)
    return subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, env=env,
                          check=True).stdout.strip()


@pytest.mark.skipif(not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
                    reason="glibc's mallopt")
def test_the_settings_are_made_on_glibc():
    assert _run({}) == "True"


@pytest.mark.parametrize("env", [{"MALLOC_ARENA_MAX": "2"}, {"GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"}])
def test_a_user_tuned_malloc_is_left_alone(env):
    assert _run(env) == "False"
