"""``BlockPieces.inner_rows``' compiled pass against the numpy formulas it replaced, bit for bit."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cncmotion.interpolate.block_pieces import BlockPieces


def _numpy_inner_rows(path, piece, w):
    lo, hi = path.knots[piece], path.knots[piece + 1]
    u = lo + w * (hi - lo)
    inner = np.searchsorted(path._inner_knots, u, side="right") - 1
    inner = np.clip(inner, path._first_inner[piece], path._last_inner[piece])
    k0, k1 = path._inner_knots[inner], path._inner_knots[inner + 1]
    return inner, (u - k0) / (k1 - k0), (hi - lo) / (k1 - k0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_inner_rows_equal_the_numpy_formulas(seed):
    rng = np.random.default_rng(seed)
    inner_knots = np.cumsum(np.r_[rng.uniform(-3, 3), rng.uniform(0.01, 2.0, 300)])
    # block knots: the coarse knots (kept keys) and points between them (left-out keys), strictly increasing
    between = inner_knots[:-1] + rng.uniform(0.05, 0.95, 300) * np.diff(inner_knots)
    knots = np.sort(np.concatenate((inner_knots, between[rng.random(300) < 0.6])))
    path = BlockPieces(SimpleNamespace(knots=inner_knots), knots, np.isin(knots, inner_knots))
    nb = knots.size - 1
    piece = rng.integers(0, nb, 100_000)
    w = rng.random(100_000)
    w[:2000] = rng.choice([0.0, 1.0, 1e-16, 1.0 - 1e-16, np.nan], 2000)
    got = path.inner_rows(piece, w)
    want = _numpy_inner_rows(path, piece, w)
    assert np.array_equal(got[0], want[0])
    for g, x in zip(got[1:], want[1:]):
        assert np.array_equal(g.view(np.int64), x.view(np.int64))
