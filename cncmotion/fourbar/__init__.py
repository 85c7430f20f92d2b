"""Planar four-bar (4R) coupler motion by constrained subdivision of planar quaternions (dissertation ch. 6).

``planar``: planar quaternion kernels (Eqs. 6.1-6.7).  ``linkage``: the 4R chain, its constraint manifolds,
exact coupler curve and Grashof classification (Eqs. 6.8-6.16).  ``subdivision``: key positions,
constrained 4-point subdivision and the deviation measure (section 6.2-6.3).
"""

from .linkage import Classification, FourBar, LinkageError
from .subdivision import (CouplerMotion, DeviationStats, KeyPositions, constrained_subdivision, deviation,
                          key_positions)

__all__ = ["Classification", "CouplerMotion", "DeviationStats", "FourBar", "KeyPositions", "LinkageError",
           "constrained_subdivision", "deviation", "key_positions"]
