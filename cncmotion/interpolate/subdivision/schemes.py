"""The two interpolatory schemes of the subdivision interpolator (option ``scheme``): the dissertation's 4-point
rule (Eqs. 4.2-4.5, ``geometry.fourpoint``; C1) and the Dubuc-Deslauriers 6-point rule (C2), with what the
certified refinement and the C2 evaluation need of each.

The 6-point rule keeps every point and inserts between p_i and p_{i+1}

    p_{i+1/2} = [150 (p_i + p_{i+1}) - 25 (p_{i-1} + p_{i+2}) + 3 (p_{i-2} + p_{i+3})] / 256
              = (300 S_i - 50 T_i + 6 U_i) / 256,

S_i, T_i, U_i the midpoints of (p_i, p_{i+1}), (p_{i-1}, p_{i+2}), (p_{i-2}, p_{i+3}): the dissertation's
construction of Eq. 4.7 (the new dual quaternion an affine combination of midpoint dual quaternions, the
weights summing to 1) with one more pair of neighbours.  It is Weissman's 6-point family
(9/16 + 2 t)(p_i + p_{i+1}) - (1/16 + 3 t)(p_{i-1} + p_{i+2}) + t (p_{i-2} + p_{i+3}) at t = 3/256 (t = 0 is the
4-point rule with w = 1/16); it reproduces quintics and its limit is C2 (Hoelder 2.83: the local subdivision
matrix of a vertex, 9 x 9, has eigenvalues 1, 1/2, 1/4, 0.140625, 1/8, ...).  Its limit derivatives at a vertex
are the left eigenvectors of that matrix for 1/2 and 1/4 (``SIX_TANGENT``, ``SIX_ACCEL``), exact at every level,
so the quintic Hermite evaluation through refined points with those values is C2 and converges to the limit
motion's own second derivative (the 4-point limit has none: its matrix has 1/4 twice).

Certified bound (``subdivision`` module docstring, "Error bound").  A new point moves off the midpoint of its
edge by 3/256 (D2_{i-1} + D2_{i+2}) - 19/256 (D2_i + D2_{i+1}) (D2 the second differences), at most
``move`` = 44/256 of the largest one; one round maps second differences to
3/256 (D2_{j-2} + D2_{j+2}) - 16/256 (D2_{j-1} + D2_{j+1}) + 90/256 D2_j (old points) and
-6/256 (D2_{j-1} + D2_{j+2}) + 38/256 (D2_j + D2_{j+1}) (new points): absolute sums 1/2 and 88/256, so they
contract by at least ``contraction`` = 1/2 per round, and |Q - L| <= move D / (1 - 1/2) = 88/256 D, D the largest
second difference centred within ``d_reach`` = 3 level steps of the interval (the moves of the interval's later
points depend on those within one step, the contraction of each later level's on those within two of its
parent's: 3 steps at a level cover what 3 half-steps need at the next).  For the 4-point rule the same reads
move 2w, contraction 1/2, d_reach 1: the dissertation's 4w D.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import MotionError
from ...geometry.fourpoint import refine as fourpoint_refine


SCHEMES = ("4point", "6point")

SIX_WEIGHTS = np.array([3.0, -25.0, 150.0, 150.0, -25.0, 3.0]) / 256.0    # on p_{i-2} .. p_{i+3}
# Limit derivatives at a vertex p_0 from p_{-4} .. p_4 of its level, per unit of that level's parameter step:
# left eigenvectors of the 9 x 9 local subdivision matrix for 1/2 and 1/4, scaled so that they give 1 and 2 on
# the samples of x and x^2 (and 0 on those of 1, x^2 .. x^5 and 1, x, x^3 .. x^5).
SIX_TANGENT = np.array([-1 / 2920, -16 / 1095, 53 / 365, -272 / 365, 0.0, 272 / 365, -53 / 365, 16 / 1095, 1 / 2920])
SIX_ACCEL = np.array([3 / 560, 4 / 35, -92 / 105, 356 / 105, -295 / 56, 356 / 105, -92 / 105, 4 / 35, 3 / 560])


@dataclass(frozen=True)
class Scheme:
    """What the refinement needs of an interpolatory scheme.

    ``reach``: a new point between p_i and p_{i+1} reads p_{i-reach+1} .. p_{i+reach}; ``margin``: level points
    a window keeps beyond its key interval (the derivative stencils and the bound's second differences read that
    far at the finer level, and the extended polygon holds as many beyond each end); ``bound_factor``: |Q - L| <=
    bound_factor D; ``d_reach``: D's second differences are centred within this many level steps of the
    interval; ``w``: the 4-point shape parameter (unused by the 6-point rule).
    """

    name: str
    reach: int
    margin: int
    bound_factor: float
    d_reach: int
    w: float

    @property
    def six(self) -> bool:
        return self.name == "6point"

    def refine_open(self, points: np.ndarray) -> np.ndarray:
        """One round on an open polygon (n, ...) -> (2n - 1, ...): old points kept, new ones by the rule; the new
        points within ``reach - 1`` of an end read clamped neighbours (wrong: a window cuts them off)."""
        if not self.six:
            return fourpoint_refine(points, self.w)
        p = np.asarray(points, dtype=float)
        n = p.shape[0]
        idx = np.arange(n - 1)
        new = np.zeros((n - 1,) + p.shape[1:])
        for weight, offset in zip(SIX_WEIGHTS, range(-2, 4)):
            new += weight * p[np.clip(idx + offset, 0, n - 1)]
        out = np.empty((2 * n - 1,) + p.shape[1:])
        out[0::2] = p
        out[1::2] = new
        return out


def make_scheme(name: str, w: float) -> Scheme:
    """The ``Scheme`` of option ``scheme`` (``4point`` with shape parameter w, or ``6point``)."""
    if name == "4point":
        return Scheme("4point", reach=2, margin=3, bound_factor=4.0 * w, d_reach=1, w=w)
    if name == "6point":
        return Scheme("6point", reach=3, margin=4, bound_factor=88.0 / 256.0, d_reach=3, w=w)
    raise MotionError(f"subdivision scheme must be one of {', '.join(SCHEMES)} (got {name!r})")
