"""The compiled arguments of a native path's feed speed (``timelaw.measure._native_arguments``) against the numpy
formulas they replaced, kept here as the ORACLE (the path's rows, local w, measure and du/dw of ``PathMeasure.speed``
and the nodes of ``_quadrature``): the speed (with and without its derivative) and the Gauss-Legendre sums of
``length`` bit for bit, on uneven knots, both feed measures, knots themselves and reversed intervals."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.timelaw import measure as M


class _Kinematics:
    linear_index = np.array([0, 1, 2])
    rotary_index = np.array([3, 4])
    n_joints = 5


class _NativePath:
    """A path with native rates whose feed speed is a smooth function of the piece, w and the measure."""

    native_rates = True

    def __init__(self, knots):
        self.knots = knots

    def quadrature_breaks(self):
        return np.zeros(0)

    def curvature_breaks(self):
        return np.zeros(0)

    def measure_lengths(self):
        return None

    def constant_speed_pieces(self, measure):
        n = len(self.knots) - 1
        return np.zeros(n, dtype=bool), np.zeros(n)

    def feed_speed(self, piece, w, measure):
        return 1.0 + np.sin(3.0 * w + piece) ** 2 + 0.25 * measure + w ** 3


def _oracle_arguments(pm, piece, u):
    """piece, w, measure and d u / d w as ``PathMeasure.speed`` computed them in numpy."""
    lo = pm.knots[piece]
    return piece, (u - lo) / (pm.knots[piece + 1] - lo), pm.measure[piece], pm.knots[piece + 1] - pm.knots[piece]


def _oracle_speed(pm, piece, u, with_derivative=False):
    return pm._native_speed(*_oracle_arguments(pm, piece, u), with_derivative)


def _oracle_quadrature(pm, piece, a, b, gx, gw):
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * gx[None]
    sig = _oracle_speed(pm, np.repeat(piece, gx.size), nodes.reshape(-1)).reshape(nodes.shape)
    return half * (sig @ gw)


@pytest.fixture(params=[0, 1, 2])
def case(request):
    rng = np.random.default_rng(request.param)
    knots = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-3, 7.0, 40)))) - 3.0 * request.param
    pm = M.PathMeasure(_NativePath(knots), rng.integers(0, 2, 40).astype(np.int8), _Kinematics(), np.zeros(5),
                       tcp=True)
    m = 5000
    piece = np.sort(rng.integers(0, 40, m))
    lo, span = knots[piece], np.diff(knots)[piece]
    a = lo + rng.uniform(0, 1, m) * span
    b = lo + rng.uniform(0, 1, m) * span
    a[:7] = lo[:7]                                   # the knots themselves, an empty interval
    b[:7] = (lo + span)[:7]
    b[7] = a[7]
    return pm, piece, a, b


def test_speed_is_the_numpy_formulas_bit_for_bit(case):
    pm, piece, a, _ = case
    assert np.array_equal(pm.speed(piece, a), _oracle_speed(pm, piece, a))
    got, want = pm.speed(piece, a, with_derivative=True), _oracle_speed(pm, piece, a, with_derivative=True)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


@pytest.mark.parametrize("rule", [(M._GX, M._GW), (M._GX3, M._GW3)])
def test_quadrature_is_the_numpy_formulas_bit_for_bit(case, rule):
    pm, piece, a, b = case
    gx, gw = rule
    assert np.array_equal(pm._quadrature(piece, a, b, gx, gw), _oracle_quadrature(pm, piece, a, b, gx, gw))
    assert np.array_equal(pm.length(piece, a, b), _oracle_quadrature(pm, piece, a, b, M._GX, M._GW))


def test_empty():
    pm = M.PathMeasure(_NativePath(np.arange(3.0)), np.zeros(2, dtype=np.int8), _Kinematics(), np.zeros(5), True)
    none = np.zeros(0, dtype=np.int64)
    assert pm.speed(none, np.zeros(0)).shape == (0,)
    assert pm.length(none, np.zeros(0), np.zeros(0)).shape == (0,)
