"""Stream statistics: known finite-difference answers, limit ratios and counts, chunked == whole."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cncmotion.emit.stats import JointStatsAccumulator, joint_stats
from cncmotion.errors import OutputError


def test_cubic_known_answers():
    # x_k = k^3 at T = 1: v_k = 3k^2 - 3k + 1, a_k = 6k - 6, j_k = 6 (all exact in floating point).
    k = np.arange(20.0)
    x = np.column_stack([k ** 3, -(k ** 3), np.zeros(20)])
    r = joint_stats(x, 1.0, vmax=100.0, amax=[50.0, 200.0, 1.0], jmax=6.0, joint_names=("p", "n", "z"))
    p = r["p"]
    assert (p["max_v"], p["argmax_v"]) == (3 * 19 ** 2 - 3 * 19 + 1, 19)
    assert (p["max_a"], p["argmax_a"]) == (6 * 19 - 6, 19)
    assert (p["max_j"], p["argmax_j"]) == (6.0, 3)                 # first occurrence
    assert p["over_v"] == 13                                       # 3k^2 - 3k + 1 > 100.1 for k = 7..19
    assert p["over_a"] == sum(1 for kk in range(2, 20) if 6 * kk - 6 > 50 * 1.001)
    assert p["over_j"] == 0 and p["ratio_j"] == 1.0                # exactly at the limit is not over
    assert r["n"]["max_a"] == p["max_a"] and r["n"]["over_a"] == 0  # |a| of the mirrored joint, higher limit
    assert r["n"]["ratio_a"] == pytest.approx(108 / 200)
    assert (p["pos_min"], p["pos_max"]) == (0.0, 19.0 ** 3)
    z = r["z"]
    assert (z["max_v"], z["argmax_v"], z["max_j"], z["argmax_j"]) == (0.0, 1, 0.0, 3)


def test_period_scaling_and_sine_amplitudes():
    # x = A sin(w t): max |v| ~ A w, |a| ~ A w^2, |j| ~ A w^3 (backward differences, O(T) off).
    T = 1e-3
    t = np.arange(20001) * T
    A, w = 2.0, 7.0
    r = joint_stats((A * np.sin(w * t))[:, None], T, vmax=A * w, amax=A * w ** 2, jmax=A * w ** 3)["j0"]
    assert r["max_v"] == pytest.approx(A * w, rel=1e-5)
    assert r["max_a"] == pytest.approx(A * w ** 2, rel=1e-5)
    assert r["max_j"] == pytest.approx(A * w ** 3, rel=1e-3)
    assert r["ratio_v"] == pytest.approx(1.0, rel=1e-5)
    assert r["over_v"] == 0 and r["over_a"] == 0 and r["over_j"] == 0   # within rtol = 1e-3
    strict = joint_stats((A * np.sin(w * t))[:, None], T, vmax=0.999 * A * w, rtol=0.0)["j0"]
    assert strict["over_v"] > 0


def test_step_is_located():
    x = np.zeros((100, 2))
    x[60:, 1] = 1e-3                       # a 1 um step at sample 60 on the second joint, T = 1 ms
    r = joint_stats(x, 1e-3, vmax=[10.0, 10.0], amax=1e3, jmax=1e6)
    j1 = r["j1"]
    assert j1["argmax_v"] == 60 and j1["max_v"] == pytest.approx(1.0)
    assert j1["argmax_a"] == 60 and j1["max_a"] == pytest.approx(1e3)
    # third differences +1e6, -2e6, +1e6 ending at samples 60, 61, 62: only 61 is over 1e6
    assert j1["argmax_j"] == 61 and j1["max_j"] == pytest.approx(2e6)
    assert j1["over_v"] == 0 and j1["over_a"] == 0 and j1["over_j"] == 1
    assert r["j0"]["max_v"] == 0.0


def test_limits_not_checked():
    x = np.cumsum(np.ones((10, 2)), axis=0)
    r = joint_stats(x, 0.1, vmax=None, amax=[np.inf, 0.0], jmax=None)
    for name in ("j0", "j1"):
        for q in "vaj":
            assert r[name][f"ratio_{q}"] is None and r[name][f"over_{q}"] is None and r[name][f"limit_{q}"] is None
    json.dumps(r)                          # plain Python numbers


def test_short_streams():
    r = joint_stats(np.array([[1.0]]), 1e-3, 1.0, 1.0, 1.0)["j0"]
    assert r["samples"] == 1 and r["max_v"] == 0.0 and r["argmax_v"] is None and r["over_v"] == 0
    r = joint_stats(np.array([[1.0], [2.0], [4.0]]), 1.0, 1.0, 1.0, 1.0)["j0"]
    assert (r["max_v"], r["argmax_v"], r["max_a"], r["argmax_a"], r["argmax_j"]) == (2.0, 2, 1.0, 2, None)


def test_bad_arguments():
    with pytest.raises(OutputError, match="period_s"):
        joint_stats(np.zeros((3, 1)), 0.0)
    with pytest.raises(OutputError, match="limits have shape"):
        joint_stats(np.zeros((3, 2)), 1e-3, vmax=[1.0, 2.0, 3.0])
    with pytest.raises(OutputError, match="not finite"):
        joint_stats(np.array([[0.0], [np.nan]]), 1e-3)
    with pytest.raises(OutputError, match="1 joint names"):
        joint_stats(np.zeros((3, 2)), 1e-3, joint_names=("x",))
    acc = JointStatsAccumulator(1e-3)
    acc.update(np.zeros((2, 3)))
    with pytest.raises(OutputError, match="4 columns; expected 3"):
        acc.update(np.zeros((2, 4)))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), m=st.integers(1, 300),
       cuts=st.lists(st.integers(0, 300), max_size=12))
def test_chunked_equals_whole(seed, m, cuts):
    rng = np.random.default_rng(seed)
    x = np.cumsum(np.cumsum(rng.normal(size=(m, 3)), axis=0), axis=0) * 1e-3
    limits = dict(vmax=[0.5, 1.0, 2.0], amax=[1e3, 2e3, 1e4], jmax=1e6)
    whole = joint_stats(x, 1e-3, **limits, joint_names=("x", "y", "z"))
    acc = JointStatsAccumulator(1e-3, **limits, joint_names=("x", "y", "z"))
    bounds = [0] + sorted(c for c in cuts if c <= m) + [m]
    for a, b in zip(bounds[:-1], bounds[1:]):
        acc.update(x[a:b])                 # includes empty and single-sample chunks
    assert acc.result() == whole           # bit-identical, indices global
