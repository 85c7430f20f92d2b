"""Speed of constrained subdivision against the exact solution (dissertation 6.3, last paragraph).

Both methods are timed the same way, vectorized with numpy, producing the same number of coupler
positions: the exact solution evaluates Eqs. 6.15 and 6.9 at N equally spaced input angles; subdivision
evaluates its n exact keys the same way and then runs its rounds (the first ones constrained).  Each is
timed with ``timeit``'s auto-ranging and the best of ``repeat`` runs is kept (the least disturbed by other
processes).  Figures only: nothing here gates on wall time.
"""

from __future__ import annotations

import math
import timeit
from dataclasses import dataclass

import numpy as np

from .linkage import FourBar
from .subdivision import KeyPositions, constrained_subdivision


@dataclass(frozen=True)
class SpeedComparison:
    """Seconds per call of each method for ``positions`` coupler positions; ratio = exact / subdivision."""

    positions: int
    subdivision_s: float
    exact_s: float

    @property
    def ratio(self) -> float:
        return self.exact_s / self.subdivision_s


def _best_seconds(func, repeat: int) -> float:
    timer = timeit.Timer(func)
    number, _ = timer.autorange()
    return min(timer.repeat(repeat=repeat, number=number)) / number


def compare_speed(linkage: FourBar, keys: KeyPositions, w: float, rounds: int, constrained_rounds: int,
                  repeat: int = 5) -> SpeedComparison:
    """Time subdivision (exact keys + rounds) against the exact solution for the same number of positions."""
    branch = int(keys.branch[0])
    key_signs = np.sign(np.sum(keys.z * linkage.coupler(keys.theta1, branch), axis=1))
    n = len(keys.theta1)
    positions = n * 2 ** rounds if keys.closed else (n - 1) * 2 ** rounds + 1
    if keys.closed:
        theta_all = keys.theta1[0] + 2.0 * math.pi * np.arange(positions) / positions
    else:
        theta_all = np.linspace(keys.theta1[0], keys.theta1[-1], positions)

    def by_subdivision():
        z = linkage.coupler(keys.theta1, branch) * key_signs[:, None]
        fresh = KeyPositions(theta1=keys.theta1, z=z, branch=keys.branch, closed=keys.closed,
                             wrap_sign=keys.wrap_sign)
        return constrained_subdivision(linkage, fresh, w, rounds, constrained_rounds).z

    def by_exact():
        return linkage.coupler(theta_all, branch)

    return SpeedComparison(positions=positions, subdivision_s=_best_seconds(by_subdivision, repeat),
                           exact_s=_best_seconds(by_exact, repeat))
