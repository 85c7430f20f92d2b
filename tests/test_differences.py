"""The one module of joint derivatives by finite differences (``cncmotion.differences``): its chunked per-sample
ratios agree with the whole-stream differences, and its users see the same numbers."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion import differences
from cncmotion.differences import backward_differences, peak_limit_ratios, sample_limit_ratios


def _per_sample_reference(x, period_s, limits):
    """Worst ratio per sample from the whole stream's v, a, j (the entry of sample k: differences ending at k)."""
    out = np.zeros(x.shape[0])
    for order, (d, lim) in enumerate(zip(backward_differences(x, period_s), limits), start=1):
        np.maximum(out[order:], np.max(np.abs(d) / lim, axis=1), out=out[order:])
    return out


@pytest.mark.parametrize("chunk", [1, 2, 3, 7, 10_000])
def test_chunked_sample_ratios_equal_the_whole_stream_differences(monkeypatch, chunk):
    """Differences that straddle a chunk boundary are measured once and at the sample they end at."""
    rng = np.random.default_rng(5)
    period_s = 1e-3
    x = np.cumsum(np.cumsum(rng.normal(size=(53, 3)), axis=0), axis=0) * 1e-6
    limits = (np.array([0.2, 0.3, 0.5]), np.array([40.0, 30.0, 60.0]), np.array([9e4, 7e4, 8e4]))
    monkeypatch.setattr(differences, "CHECK_CHUNK", chunk)
    got = sample_limit_ratios(x, period_s, *limits)
    np.testing.assert_allclose(got, _per_sample_reference(x, period_s, limits), rtol=1e-12, atol=0)
    assert got[0] == 0.0 and got.max() > 0.05
    peaks = peak_limit_ratios(x, period_s, *limits)
    assert max(p.max() for p in peaks) == pytest.approx(got.max(), rel=1e-12)


def test_short_streams_have_zero_ratios():
    assert sample_limit_ratios(np.zeros((1, 2)), 1e-3, 1.0, 1.0, 1.0).tolist() == [0.0]
    v, a, j = peak_limit_ratios(np.array([[0.0, 0.0], [1e-3, 2e-3]]), 1e-3, 1.0, 1.0, 1.0)
    assert v.tolist() == pytest.approx([1.0, 2.0]) and a.tolist() == [0.0, 0.0] and j.tolist() == [0.0, 0.0]
