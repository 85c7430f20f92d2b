"""The compiled key reduction (``interpolate.reduce_kernels``) against the numpy loop it replaced: the same
kept keys on generated CAM runs (tool axes), on quaternion keys without kinematics, on the impeller's runs, and
with NaN and degenerate (repeated) keys."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cncmotion import synthetic
from cncmotion.commands.tolerance_options import with_tolerances
from cncmotion.gcode import parse_file, parse_text
from cncmotion.interpolate.reduce import (kept_keys, orientation_points, reducible, reduction_metric,
                                          synchronized_excess)
from cncmotion.interpolate.reduce_kernels import kept_keys_kernel
from cncmotion.blocks.segment import motion_blocks, run_keys, split_runs
from cncmotion.machine import load_machine

ROOT = Path(__file__).resolve().parents[1]
NCFILES = [Path(p) for p in filter(None, [os.environ.get("CNCMOTION_NCFILES")])] + [
    ROOT.parent / "shared" / "ncfiles", ROOT.parent.parent / "shared" / "ncfiles"]
IMPELLER = next((d / "linuxcnc_impeller-7bl-xyzac.ngc" for d in NCFILES
                 if (d / "linuxcnc_impeller-7bl-xyzac.ngc").exists()), None)


def oracle_kept(tip, ori, inv_mm, inv_rad, free):
    """The numpy loop of ``reduce.kept_keys`` before it was compiled (its two steps, unchanged)."""
    n = tip.shape[0]
    kept = np.zeros(n, dtype=bool)

    def excess(i, j):
        k = slice(i + 1, j)
        with np.errstate(invalid="ignore"):
            e = synchronized_excess(tip[k], ori[k], tip[i], ori[i], tip[j], ori[j], inv_mm[k], inv_rad[k])
        return np.nan_to_num(e, nan=np.inf)

    def pair(k, other):
        d_tip = np.linalg.norm(tip[k] - tip[other]) * inv_mm[k]
        dot = np.sum(ori[k] * ori[other])
        d_ori = float(np.arctan2(np.linalg.norm(ori[k] - dot * ori[other]), dot)) * inv_rad[k]
        return float(np.nan_to_num(max(d_tip, d_ori), nan=np.inf))

    must = np.flatnonzero(~free)
    for i, j in zip(must[:-1].tolist(), must[1:].tolist()):
        kept[i] = kept[j] = True
        stack = [(i, j)]
        while stack:
            a, b = stack.pop()
            if b - a < 2:
                continue
            e = excess(a, b)
            worst = int(np.argmax(e))
            if e[worst] > 1.0:
                m = a + 1 + worst
                kept[m] = True
                stack.append((m, b))
                stack.append((a, m))
    idx = np.flatnonzero(kept)
    pos = 1
    while pos < idx.size - 1:
        prev, k, nxt = idx[pos - 1], idx[pos], idx[pos + 1]
        close = min(pair(k, prev), pair(k, nxt))
        if free[k] and close <= 1.0 and np.all(excess(int(prev), int(nxt)) <= 1.0):
            kept[k] = False
            idx = np.delete(idx, pos)
        else:
            pos += 1
    return kept


def runs_of(program, machine):
    blocks = motion_blocks(program, machine)
    runs = split_runs(blocks, 30.0, "biarc")
    for f, s in zip(runs.first.tolist(), runs.stop.tolist()):
        keys = run_keys(blocks, machine, f, s)
        if reducible(keys):
            yield keys


def assert_same(keys):
    args = reduction_metric(keys)
    got = kept_keys_kernel(*args)
    expected = oracle_kept(*args)
    assert np.array_equal(got, expected), np.flatnonzero(got != expected)[:10]
    return got


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("tolerance_mm", [0.001, 0.01, 0.05])
def test_generated_cam_runs(seed, tolerance_mm):
    machine = load_machine("xyzac-trt")
    text = synthetic.cam_block_text(machine, seed, n_blocks=200)
    checked = left_out = 0
    for keys in runs_of(parse_text(text), with_tolerances(machine, (tolerance_mm, None))):
        kept = assert_same(keys)
        assert np.array_equal(kept, kept_keys(keys))
        checked += 1
        left_out += int((~kept).sum())
    assert checked and left_out


def test_quaternion_keys_without_kinematics_and_nan_and_repeated_keys():
    machine = load_machine("xyzac-trt")
    keys = next(runs_of(parse_text(synthetic.cam_block_text(machine, 7, n_blocks=200)), machine))
    plain = replace(keys, kinematics=None)
    assert orientation_points(plain, plain.quat)[0].shape[1] == 4
    assert_same(plain)
    tip = np.array(keys.tip_mm, dtype=float)
    tip[5] = np.nan                                    # a NaN distance: kept (it wins the arg-max)
    tip[10:14] = tip[10]                               # repeated keys: a degenerate chord
    kept = assert_same(replace(keys, tip_mm=tip))
    assert kept[5]


@pytest.mark.skipif(IMPELLER is None, reason="../shared/ncfiles not present")
def test_impeller_runs():
    machine = load_machine("xyzac-trt")
    counts = [assert_same(keys).sum() for keys in runs_of(parse_file(IMPELLER), machine)]
    assert counts and sum(counts) > 0
