"""The quintic Hermite basis on s in [0, 1] of the evaluated curve, as arrays and as the constant tables the
compiled kernels read (``refine_kernels``, ``eval_kernels``).
"""

from __future__ import annotations

import numpy as np


# functions, columns = coefficients of s^0 .. s^5.
_QUINTIC = np.array([
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
])


def _basis_coefficients(order: int) -> np.ndarray:
    """Coefficients (6 basis, 6 - order powers) of s^0, s^1, ... of the basis differentiated ``order`` times."""
    coef = _QUINTIC
    for _ in range(order):
        coef = coef[:, 1:] * np.arange(1, coef.shape[1])
    return coef


def _quintic_basis(s: np.ndarray, order: int) -> np.ndarray:
    """The six basis functions (..., 6) differentiated ``order`` times with respect to s, at s."""
    coef = _basis_coefficients(order)
    powers = np.asarray(s, dtype=float)[..., None] ** np.arange(coef.shape[1])
    return powers @ coef.T


# The same for the evaluation kernels: (order 0..2, basis, power 0..5) zero-padded, read by Horner's rule.
_QUINTIC_JETS = np.zeros((3, 6, 6))
for _order in range(3):
    _QUINTIC_JETS[_order, :, :6 - _order] = _basis_coefficients(_order)


# The basis and its s-derivatives (orders 0..3) at the level points of one piece, s = 0, 1/4, 1/2, 3/4 and 1:
# (4 orders, 5 points, 6 basis functions), what ``_candidate_kernel`` forms the Hermite curve with.
_B_LEVEL = np.stack([_quintic_basis(np.array([0.0, 0.25, 0.5, 0.75, 1.0]), d) for d in range(4)])
