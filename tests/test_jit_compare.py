"""compare's compiled nearest-candidate search against the numpy distances it replaced (the ORACLE_* below)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from cncmotion.nearest_path import _nearest_candidate


def ORACLE_segment_distance(p, a, b):
    ab = b - a
    den = np.sum(ab * ab, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(den > 0, np.sum((p - a) * ab, axis=-1) / np.where(den > 0, den, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def ORACLE_angle(u, v):
    return 2.0 * np.arctan2(np.linalg.norm(u - v, axis=-1), np.linalg.norm(u + v, axis=-1))


def ORACLE_arc_distance(p, a, b):
    n = np.cross(a, b)
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    end = np.minimum(ORACLE_angle(p, a), ORACLE_angle(p, b))
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where(nn > 1e-15, n / np.where(nn > 0, nn, 1.0), 0.0)
    pn = np.sum(p * n, axis=-1)
    foot = p - pn[..., None] * n
    inside = (np.sum(np.cross(a, foot) * n, axis=-1) >= 0) & (np.sum(np.cross(foot, b) * n, axis=-1) >= 0)
    inside &= nn[..., 0] > 1e-15
    to_plane = np.arcsin(np.clip(np.abs(pn), 0.0, 1.0))
    return np.where(inside, np.minimum(to_plane, end), end)


def ORACLE_nearest_candidate(dist_fn, p, a, b, cand):
    d = dist_fn(p[:, None, :], a[cand], b[cand])
    pick = np.argmin(d, axis=1)
    rows = np.arange(p.shape[0])
    return d[rows, pick], cand[rows, pick]


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 200), st.integers(1, 30), st.integers(1, 8), st.booleans(), st.integers(0, 2**31 - 1))
def test_nearest_candidate_equals_the_oracle(m, n_vertices, k, spherical, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n_vertices + 1, 3))
    p = rng.normal(size=(m, 3))
    if spherical:
        v, p = _unit(v), _unit(p)
        # near-antipodal and repeated vertices: degenerate arcs take the nearer end
        v[rng.random(v.shape[0]) < 0.1] *= -1.0
    repeat = rng.random(n_vertices) < 0.1
    v[1:][repeat] = v[:-1][repeat]                       # zero-length segments
    on = rng.random(m) < 0.1                               # samples on vertices: distance 0
    p[on] = v[rng.integers(0, v.shape[0], int(on.sum()))]
    cand = rng.integers(0, n_vertices, size=(m, k))
    got_d, got_s = _nearest_candidate(p, v[:-1], v[1:], cand, spherical)
    fn = ORACLE_arc_distance if spherical else ORACLE_segment_distance
    want_d, want_s = ORACLE_nearest_candidate(fn, p, v[:-1], v[1:], cand)
    np.testing.assert_allclose(got_d, want_d, rtol=1e-12, atol=1e-14)
    # the segment picked is the oracle's, or one at the same distance to rounding
    d_of_pick = fn(p, v[:-1][got_s], v[1:][got_s])
    np.testing.assert_allclose(d_of_pick, want_d, rtol=1e-12, atol=1e-14)


def test_points_on_the_path_are_at_zero_and_the_first_of_equal_segments_wins():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]])
    p = np.array([[0.5, 0, 0], [1, 0, 0], [1, 0.5, 0], [2, 0.5, 0]])
    d, s = _nearest_candidate(p, v[:-1], v[1:], np.array([[0, 1]] * 4), False)
    np.testing.assert_allclose(d, [0, 0, 0, 1], atol=1e-15)
    assert s.tolist() == [0, 0, 1, 1]
    axes = _unit(np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]))
    q = _unit(np.array([[1.0, 1, 0], [0, 0, 1], [1, 0, 1]]))
    d, s = _nearest_candidate(q, axes[:-1], axes[1:], np.array([[0, 1]] * 3), True)
    np.testing.assert_allclose(d, [0.0, 0.0, np.pi / 4], atol=1e-15)
    assert s.tolist() == [0, 1, 0]
