"""The linear path's compiled feed speed (``linear_kernels``) against the numpy formula it replaced, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.interpolate.base import MEASURE_ROTARY
from cncmotion.interpolate.linear import LinearPath
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion

PROGRAM = """G21 G90 G94 G64 P0.05 Q0.05 F600
G0 X0 Y0 Z5 A0 C0
G1 Z0
G1 X10 Y0.3
G1 X20 Y2 C4
G1 X30 Y3 C9 A-2
G1 X30.5 Y3.2 C9.5
G2 X40 Y3.2 I4.75 J0
G1 X50 Y6 C12
G1 X60 Y6.5 C15 A-5
G1 X64 Y8 C15 A-3
G1 X64.001 Y8.0005
G1 X70 Y9 C18
M2
"""


def _numpy_feed_speed(path, piece, w, measure):
    """The formula ``LinearPath.feed_speed`` had before the kernel: ``program_axes``' d/du and its norms."""
    d = path.program_axes(piece, w, 1)
    xyz = np.linalg.norm(d[:, :3], axis=1)
    rot = np.linalg.norm(d[:, 3:], axis=1)
    return np.where(np.asarray(measure) == MEASURE_ROTARY, rot, xyz)


def _paths(monkeypatch, tcp):
    built = []
    init = LinearPath.__init__

    def keep(self, keys):
        init(self, keys)
        built.append(self)

    monkeypatch.setattr(LinearPath, "__init__", keep)
    text = PROGRAM.replace("G21", "G21 M428" if tcp else "G21")
    plan_motion(parse_text(text), load_machine("xyzac-trt"), "linear", {})
    return built


@pytest.mark.parametrize("tcp", [True, False])
def test_feed_speed_is_the_numpy_formula_bit_for_bit(monkeypatch, tcp):
    paths = _paths(monkeypatch, tcp)
    assert any(p.blends.n for p in paths) and any(p.is_arc.any() for p in paths)
    rng = np.random.default_rng(15)
    for path in paths:
        nb = path.motion.shape[0]
        n = 200_000
        piece = rng.integers(0, nb, n)
        w = rng.random(n)
        w[:500], w[500:1000] = 0.0, 1.0
        # at and around where the blends meet their lines, and just past the block ends
        edge = np.where(rng.random(20_000) < 0.5, path.blends.head[piece[1000:21000]],
                        1.0 - path.blends.tail[piece[1000:21000]])
        w[1000:21000] = edge + rng.choice([0.0, 1e-12, -1e-12, 1e-7, -1e-7], 20_000)
        w[21000:21100] = 1.0 + 1e-15
        measure = rng.integers(0, 2, n).astype(np.int8)
        want = _numpy_feed_speed(path, piece, w, measure)
        got = path.feed_speed(piece, w, measure)
        assert np.array_equal(got.view(np.int64), want.view(np.int64))


@pytest.mark.parametrize("tcp", [True, False])
def test_program_axes_are_the_numpy_formulas_bit_for_bit(monkeypatch, tcp):
    paths = _paths(monkeypatch, tcp)
    rng = np.random.default_rng(16)
    for path in paths:
        nb = path.motion.shape[0]
        piece = rng.integers(0, nb, 50_000)
        w = rng.random(50_000)
        w[:300], w[300:600] = 0.0, 1.0
        w[600:5600] = np.where(rng.random(5000) < 0.5, path.blends.head[piece[600:5600]],
                               1.0 - path.blends.tail[piece[600:5600]]) + rng.choice([0.0, 1e-12, -1e-12], 5000)
        w = np.clip(w, 0.0, 1.0)        # a piece's w (``piece_of``): past its ends there is no block to evaluate
        for order in (0, 1, 2):
            want = path._program_axes_numpy(piece, w, order)
            got = path.program_axes(piece, w, order)
            assert np.array_equal(got.view(np.int64), want.view(np.int64)), order


def test_numpy_powers_of_zero_and_one_are_exact():
    """``blend_powers`` leaves out numpy's t ** 0 and t ** 1 (1 and t, bit for bit), and numpy's powers of a
    column are those of the same base in a wider row of exponents."""
    rng = np.random.default_rng(17)
    t = np.concatenate((rng.random(1_000_000), [0.0, 1.0, 5e-324, 1e-310, 0.5, np.nextafter(1.0, 0.0)]))
    for base in (t, 1.0 - t):
        p = base[:, None] ** np.arange(6)
        assert np.all(p[:, 0] == 1.0) and np.array_equal(p[:, 1].view(np.int64), base.view(np.int64))
    from cncmotion.interpolate.linear_kernels import blend_powers
    for degree in (3, 4, 5):
        tp, sp = blend_powers(t, degree)
        assert np.array_equal(tp, (t[:, None] ** np.arange(degree + 1))[:, 2:])
        assert np.array_equal(sp, ((1.0 - t)[:, None] ** np.arange(degree + 1))[:, 2:])
