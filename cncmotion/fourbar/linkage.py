"""The planar 4R closed chain as the intersection of two 2R constraint manifolds (dissertation 6.1.2).

Frames (Fig. 6.2): the fixed frame F sits at the midpoint of the ground link, the fixed pivots at
(-g/2, 0) (input side) and (g/2, 0) (output side); the moving frame M sits at the midpoint of the coupler,
the moving pivots at (-h/2, 0) and (h/2, 0) of M.  The input link a1 joins (-g/2, 0) to the left moving
pivot at angle theta1 from the ground line; phi1 is the coupler's angle relative to the input link, so the
coupler angle is alpha = theta1 + phi1.  The output link a2 joins (g/2, 0) to the right moving pivot.

    Y(theta1, phi1) = G1(g) Z(theta1) X(a1) Z(phi1) H1(h)                            (Eq. 6.8)

is the coupler's planar quaternion (Eq. 6.9, with tau = (g - h)/4, sigma = (g + h)/4, Eq. 6.10).  The two
dyads constrain Y to the manifolds

    ((Y1 + tau Y4)^2 + (Y2 - sigma Y3)^2) / (Y3^2 + Y4^2) = a1^2 / 4                  (Eq. 6.11)
    ((Y1 - tau Y4)^2 + (Y2 + sigma Y3)^2) / (Y3^2 + Y4^2) = a2^2 / 4                  (Eq. 6.12)

which, for fixed (Y3, Y4) (a fixed coupler orientation), are two circles in the (Y1, Y2) plane: centres
c1 = (-tau Y4, sigma Y3) and c2 = -c1, radii a1 w / 2 and a2 w / 2 (w = sqrt(Y3^2 + Y4^2)).  Their two
intersections are the two positions of the coupler with that orientation; ``slice_side`` tells them
apart (+1 left of the directed line c1 -> c2, -1 right of it).

The coupler curve by the input angle solves A cos phi1 + B sin phi1 + C = 0 (Eq. 6.16):

    phi1 = 2 arctan((-B +- sqrt(Delta)) / (C - A)),  Delta = A^2 + B^2 - C^2            (Eq. 6.15)

Here it is evaluated as phi1 = atan2(B, A) - branch * arccos(-C / sqrt(A^2 + B^2)), which is the same
angle (branch = +1 is the "+" root of Eq. 6.15, branch = -1 the "-" root) without the singularity at
C = A.  Along one branch, dF/dphi1 = -A sin phi1 + B cos phi1 = branch * sqrt(Delta) (``assembly_branch``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import MotionError
from .planar import pq_mul, pq_rotation, pq_transform_points, pq_translation

# Relative slack for "on the boundary" tests (Delta ~ 0 at a limit position, tangent circles).
_EDGE_TOL = 1e-12

KINDS = ("crank-rocker", "double-crank", "double-rocker", "rocker-rocker")


class LinkageError(MotionError):
    """The four-bar linkage cannot be built or moved as asked."""


@dataclass(frozen=True)
class Classification:
    """Grashof type of a four-bar linkage.

    ``kind`` is one of ``KINDS``: crank-rocker (the shortest link is a side link and turns fully),
    double-crank (the shortest link is the ground), double-rocker (Grashof, the shortest link is the
    coupler) or rocker-rocker (non-Grashof: no link turns fully; the dissertation's "non-Grashof
    rocker-rocker").  ``change_point`` marks s + l = p + q, where the linkage can fold flat and its
    branches meet.  ``input_rotates`` says whether a1 turns through a full circle.
    """

    grashof: bool
    change_point: bool
    kind: str
    crank: str | None
    input_rotates: bool

    def describe(self) -> str:
        name = f"Grashof {self.kind}" if self.grashof else "non-Grashof rocker-rocker (triple rocker)"
        if self.crank:
            name += f", crank {self.crank}"
        if self.change_point:
            name += " (change point: s + l = p + q, branches meet at a flat position)"
        return name


@dataclass(frozen=True)
class FourBar:
    """A planar 4R chain: input link a1, output link a2, ground g, coupler h (lengths in mm)."""

    a1: float
    a2: float
    g: float
    h: float

    def __post_init__(self):
        for name in ("a1", "a2", "g", "h"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise LinkageError(f"four-bar link length {name} must be a number (got {value!r})") from None
            if not math.isfinite(value) or value <= 0.0:
                raise LinkageError(f"four-bar link length {name} must be finite and > 0 (got {value!r})")
            object.__setattr__(self, name, value)
        lengths = sorted((self.a1, self.a2, self.g, self.h))
        if lengths[3] >= lengths[0] + lengths[1] + lengths[2]:
            raise LinkageError(
                f"four-bar with a1={self.a1:g}, a2={self.a2:g}, g={self.g:g}, h={self.h:g} cannot be assembled: "
                f"the longest link ({lengths[3]:g}) must be shorter than the sum of the other three "
                f"({lengths[0] + lengths[1] + lengths[2]:g})")

    # Eq. 6.10
    @property
    def tau(self) -> float:
        return 0.25 * (self.g - self.h)

    @property
    def sigma(self) -> float:
        return 0.25 * (self.g + self.h)

    def classify(self) -> Classification:
        """Grashof classification (s + l vs p + q) and which link is the crank."""
        named = {"a1": self.a1, "a2": self.a2, "g": self.g, "h": self.h}
        lengths = sorted(named.values())
        s, p, q, l = lengths
        total = s + l - (p + q)
        scale = l
        change_point = abs(total) <= 1e-12 * scale
        grashof = total <= 1e-12 * scale
        crank = None
        if not grashof:
            kind = "rocker-rocker"
        else:
            shortest = [name for name, value in named.items() if value <= s * (1.0 + 1e-12)]
            if "g" in shortest:
                kind = "double-crank"
            elif "a1" in shortest or "a2" in shortest:
                kind = "crank-rocker"
                crank = "a1" if "a1" in shortest else "a2"
            else:
                kind = "double-rocker"
        lo, hi = self._input_cos_bounds()
        input_rotates = lo <= -1.0 and hi >= 1.0
        return Classification(grashof, change_point, kind, crank, input_rotates)

    def _input_cos_bounds(self) -> tuple[float, float]:
        # The left moving pivot is at distance d from the right fixed pivot, d^2 = a1^2 + g^2 - 2 a1 g cos(theta1);
        # the output dyad reaches it iff |h - a2| <= d <= h + a2.
        two_a1_g = 2.0 * self.a1 * self.g
        base = self.a1 ** 2 + self.g ** 2
        cos_lo = (base - (self.h + self.a2) ** 2) / two_a1_g
        cos_hi = (base - (self.h - self.a2) ** 2) / two_a1_g
        return cos_lo, cos_hi

    def input_range(self) -> list[tuple[float, float]]:
        """Intervals (lo, hi) of the input angle theta1 (rad, lo < hi) where the chain can be assembled.

        One interval (0, 2 pi) when a1 turns fully; otherwise one interval (a non-Grashof linkage, whose
        input rocks about 0 or pi) or two mirror-image intervals (a Grashof linkage whose input rocks:
        one per circuit).  Each limited interval ends at limit positions where Delta = 0 and the two
        branches of Eq. 6.15 meet.
        """
        cos_lo, cos_hi = self._input_cos_bounds()
        t_small = math.acos(min(cos_hi, 1.0)) if cos_hi < 1.0 else 0.0
        t_large = math.acos(max(cos_lo, -1.0)) if cos_lo > -1.0 else math.pi
        if t_small == 0.0 and t_large == math.pi:
            return [(0.0, 2.0 * math.pi)]
        if t_small == 0.0:
            return [(-t_large, t_large)]
        if t_large == math.pi:
            return [(t_small, 2.0 * math.pi - t_small)]
        return [(t_small, t_large), (-t_large, -t_small)]

    # ---- exact coupler curve ------------------------------------------------------------------
    def _abc(self, theta1: np.ndarray):
        # Eq. 6.16
        c = np.cos(theta1)
        big_a = 2.0 * self.h * self.a1 - 2.0 * self.g * self.h * c
        big_b = 2.0 * self.g * self.h * np.sin(theta1)
        big_c = self.g ** 2 + self.h ** 2 + self.a1 ** 2 - self.a2 ** 2 - 2.0 * self.a1 * self.g * c
        return big_a, big_b, big_c

    def coupler_angle_phi1(self, theta1: np.ndarray, branch: int = 1) -> np.ndarray:
        """phi1(theta1) of Eq. 6.15 on ``branch`` (+1 = "+" root, -1 = "-" root); rad, same shape as theta1.

        Raises LinkageError where theta1 lies outside ``input_range()`` (Delta < 0).
        """
        branch = _check_branch(branch)
        theta1 = np.asarray(theta1, dtype=float)
        big_a, big_b, big_c = self._abc(theta1)
        r = np.hypot(big_a, big_b)
        ratio = -big_c / r
        bad = ~(np.abs(ratio) <= 1.0 + 1e-9)
        if np.any(bad):
            where = np.flatnonzero(np.atleast_1d(bad))[0]
            value = float(np.atleast_1d(theta1)[where])
            ranges = ", ".join(f"[{math.degrees(lo):.6g}, {math.degrees(hi):.6g}] deg" for lo, hi in self.input_range())
            raise LinkageError(f"input angle theta1 = {math.degrees(value):.6g} deg is outside the input range "
                               f"of this four-bar ({ranges})")
        return np.arctan2(big_b, big_a) - branch * np.arccos(np.clip(ratio, -1.0, 1.0))

    def coupler(self, theta1: np.ndarray, branch: int = 1) -> np.ndarray:
        """Exact coupler planar quaternions (unit, (..., 4)) at input angles ``theta1``: Eqs. 6.9 and 6.15."""
        theta1 = np.asarray(theta1, dtype=float)
        phi1 = self.coupler_angle_phi1(theta1, branch)
        return self.dyad_quaternion(theta1, phi1)

    def dyad_quaternion(self, theta1: np.ndarray, phi1: np.ndarray) -> np.ndarray:
        """Y(theta1, phi1) of the input dyad written out (Eq. 6.9)."""
        theta1 = np.asarray(theta1, dtype=float)
        phi1 = np.asarray(phi1, dtype=float)
        half_diff = 0.5 * (theta1 - phi1)
        half_sum = 0.5 * (theta1 + phi1)
        s = np.sin(half_sum)
        c = np.cos(half_sum)
        half_a1 = 0.5 * self.a1
        return np.stack((half_a1 * np.cos(half_diff) - self.tau * c,
                         half_a1 * np.sin(half_diff) + self.sigma * s,
                         s, c), axis=-1)

    def dyad_product(self, theta1: np.ndarray, phi1: np.ndarray) -> np.ndarray:
        """Y(theta1, phi1) as the product G1(g) Z(theta1) X(a1) Z(phi1) H1(h) of Eq. 6.8."""
        theta1 = np.asarray(theta1, dtype=float)
        phi1 = np.asarray(phi1, dtype=float)
        zeros = np.zeros(np.broadcast(theta1, phi1).shape)
        g1 = pq_translation(np.stack((zeros - 0.5 * self.g, zeros), axis=-1))
        x = pq_translation(np.stack((zeros + self.a1, zeros), axis=-1))
        h1 = pq_translation(np.stack((zeros + 0.5 * self.h, zeros), axis=-1))
        return pq_mul(g1, pq_mul(pq_rotation(theta1), pq_mul(x, pq_mul(pq_rotation(phi1), h1))))

    # ---- geometry of a position ---------------------------------------------------------------
    def fixed_pivots(self) -> np.ndarray:
        """(2, 2): input-side and output-side fixed pivots in F."""
        return np.array([[-0.5 * self.g, 0.0], [0.5 * self.g, 0.0]])

    def moving_pivots(self, z: np.ndarray) -> np.ndarray:
        """(..., 2, 2): input-side and output-side moving pivots in F of the coupler positions ``z``."""
        z = np.asarray(z, dtype=float)
        local = np.array([[-0.5 * self.h, 0.0], [0.5 * self.h, 0.0]])
        return pq_transform_points(z[..., None, :], local)

    def input_angle(self, z: np.ndarray) -> np.ndarray:
        """theta1 (rad, (-pi, pi]) of coupler positions ``z``: direction of the input link."""
        left = self.moving_pivots(z)[..., 0, :]
        return np.arctan2(left[..., 1], left[..., 0] + 0.5 * self.g)

    def output_angle(self, z: np.ndarray) -> np.ndarray:
        """theta2 (rad, (-pi, pi]) of coupler positions ``z``: direction of the output link from (g/2, 0)."""
        right = self.moving_pivots(z)[..., 1, :]
        return np.arctan2(right[..., 1], right[..., 0] - 0.5 * self.g)

    def assembly_branch(self, z: np.ndarray) -> np.ndarray:
        """Branch of Eq. 6.15 (+1, -1; 0 at a limit position) that exact positions ``z`` lie on."""
        z = np.asarray(z, dtype=float)
        theta1 = self.input_angle(z)
        alpha = 2.0 * np.arctan2(z[..., 2], z[..., 3])
        phi1 = alpha - theta1
        big_a, big_b, _ = self._abc(theta1)
        return np.sign(-big_a * np.sin(phi1) + big_b * np.cos(phi1)).astype(int)

    # ---- constraint manifolds -----------------------------------------------------------------
    def constraint_residuals(self, z: np.ndarray) -> np.ndarray:
        """(..., 2): relative residuals of Eqs. 6.11 and 6.12, (left side) / (a_i^2 / 4) - 1."""
        z = np.asarray(z, dtype=float)
        z1, z2, z3, z4 = (z[..., i] for i in range(4))
        ww = z3 * z3 + z4 * z4
        left = ((z1 + self.tau * z4) ** 2 + (z2 - self.sigma * z3) ** 2) / ww
        right = ((z1 - self.tau * z4) ** 2 + (z2 + self.sigma * z3) ** 2) / ww
        return np.stack((left / (0.25 * self.a1 ** 2) - 1.0, right / (0.25 * self.a2 ** 2) - 1.0), axis=-1)

    def slice_side(self, z: np.ndarray) -> np.ndarray:
        """Side (+1 / -1) of (Z1, Z2) relative to the directed line of circle centres of its own slice."""
        z = np.asarray(z, dtype=float)
        return np.sign(self.tau * z[..., 3] * z[..., 1] + self.sigma * z[..., 2] * z[..., 0]).astype(int)

    def slice_solutions(self, z3: np.ndarray, z4: np.ndarray):
        """The two coupler positions with orientation (Z3, Z4): intersections of the circles 6.11, 6.12.

        Returns (plus, minus, reachable): ``plus``/``minus`` are (..., 2) values of (Z1, Z2) on side +1 / -1
        of the line of centres (equal where the circles touch), at the homogeneous scale of (Z3, Z4);
        ``reachable`` is False where the circles do not meet (the coupler cannot take that orientation);
        there both solutions are the tangent-point approximation on the line of centres.
        """
        z3 = np.asarray(z3, dtype=float)
        z4 = np.asarray(z4, dtype=float)
        ww = np.hypot(z3, z4)
        c1x = -self.tau * z4
        c1y = self.sigma * z3
        r1 = 0.5 * self.a1 * ww
        r2 = 0.5 * self.a2 * ww
        dist = 2.0 * np.hypot(c1x, c1y)
        with np.errstate(divide="ignore", invalid="ignore"):
            ux = np.where(dist > 0.0, -2.0 * c1x / dist, 1.0)
            uy = np.where(dist > 0.0, -2.0 * c1y / dist, 0.0)
            along = np.where(dist > 0.0, (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist), 0.0)
        across2 = r1 * r1 - along * along
        reachable = (dist > 0.0) & (across2 >= -_EDGE_TOL * r1 * r1)
        across = np.sqrt(np.maximum(across2, 0.0))
        bx = c1x + along * ux
        by = c1y + along * uy
        plus = np.stack((bx - across * uy, by + across * ux), axis=-1)
        minus = np.stack((bx + across * uy, by - across * ux), axis=-1)
        return plus, minus, reachable


def _check_branch(branch) -> int:
    if branch not in (1, -1):
        raise LinkageError(f"assembly branch must be +1 or -1 (got {branch!r})")
    return int(branch)

