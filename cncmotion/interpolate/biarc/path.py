"""The biarc motion: orientation and position biarcs over one set of knots, and what the time law asks of it.

``BiarcPath(u, order)`` gives the tool tip and the unit orientation q(u) = C(u) / |C(u)| (analytic derivatives of
orders 1 and 2); its ``joints`` are the ``ik`` option's inverse kinematics, and its native rates (``base.Path``)
are the arcs' derivatives pushed through ``kinematics.rates``: no differences through the inverse kinematics.
"""

from __future__ import annotations

import numpy as np

from ...errors import MotionError
from ...jit import kernel
from ...kinematics.rates import inverse_by_option, joint_jets_of_pose, projected_rates
from ...scalar import clip_nan, widen
from ..base import MEASURE_ROTARY, Path, PathPoint, flat_parameters, in_increasing_order, jets_per_local_parameter
from .spline import RationalQuadraticSpline

# A parameter this far outside [u_start, u_end] (relative to the length of the domain) is clamped onto
# it (rounding in a time law); farther is an error.
_DOMAIN_SLACK = 1e-9

# Smallest |C(u)| accepted on the homogeneous orientation curve before normalizing.
_MIN_HOMOGENEOUS_NORM = 1e-6

# Step of the central differences of the joint-program tip, as a fraction of the arc's parameter interval.
_FD_STEP = 1e-4


class BiarcPath(Path):
    """C1 quaternion-biarc orientation and a biarc position curve over the same knots, or their C2 blend
    (``with_blends``: ``orientation`` and ``position`` are then ``blend.BlendedSpline`` objects over the arcs, and
    ``blend_lo``, ``blend_hi`` (m,) the windows, ``blended_breaks`` the C1 breaks they cover; empty without).

    Attributes: ``knots`` (n,), ``orientation`` (``RationalQuadraticSpline``: the homogeneous quaternion
    curve C(u) in R^4), ``position`` (the tool-tip curve in mm for TCP programs; the linear-joint curve in
    mm for joint programs), ``tcp``, ``key_quat`` (n, 4), ``key_position`` (n, 3) (the points
    ``position`` passes), ``quat_tangents`` (n, 4) and ``position_tangents`` (n, 3) (the T_i),
    ``weights`` (n-1, 2) (w1, w3 per key interval), ``ik``, ``options`` (validated, defaults filled).
    """

    def __init__(self, knots, orientation: RationalQuadraticSpline, position: RationalQuadraticSpline,
                 key_quat, key_position, quat_tangents, position_tangents, weights, options: dict,
                 tcp: bool = True, kinematics=None, key_joints=None):
        self.knots = np.ascontiguousarray(knots, dtype=float)
        self.orientation = orientation
        self.position = position
        self.key_quat = key_quat
        self.key_position = key_position
        self.quat_tangents = quat_tangents
        self.position_tangents = position_tangents
        self.weights = weights
        self.options = options
        self.ik = options["ik"]
        self.tcp = bool(tcp)
        self.kinematics = kinematics
        self.key_joints = key_joints
        self._inside_end = np.nextafter(self.knots[1:], -np.inf)    # one ulp inside each key interval
        self.blend_lo = self.blend_hi = self.blended_breaks = np.zeros(0)

    def with_blends(self, lo, hi, covered) -> "BiarcPath":
        """This path with the windows [lo, hi] (sorted, disjoint) of both curves replaced by quintic Hermite
        blends (``blend.BlendedSpline``; ``covered``: the curvature breaks the windows take away), a new path."""
        from .blend import BlendedSpline

        base_o = getattr(self.orientation, "base", self.orientation)
        base_p = getattr(self.position, "base", self.position)
        path = BiarcPath(self.knots, BlendedSpline(base_o, lo, hi), BlendedSpline(base_p, lo, hi), self.key_quat,
                         self.key_position, self.quat_tangents, self.position_tangents, self.weights, self.options,
                         tcp=self.tcp, kinematics=self.kinematics, key_joints=self.key_joints)
        path.blend_lo = np.asarray(lo, dtype=float)
        path.blend_hi = np.asarray(hi, dtype=float)
        path.blended_breaks = np.asarray(covered, dtype=float)
        return path

    @property
    def control_quaternions(self) -> np.ndarray:
        """(n-1, 5, 4): Q0, Q1, Q2, Q3, Q4 of every biarc (Fig. 3.2)."""
        c = self.orientation.ctrl
        return np.concatenate((c[0::2], c[1::2, 1:]), axis=1)

    def _domain(self, u) -> np.ndarray:
        """u clipped onto [u_start, u_end] (same shape); farther outside than the slack is a ``MotionError``."""
        u = np.asarray(u, dtype=float)
        if u.size:
            self._check_domain(np.min(u), np.max(u))
        return np.clip(u, self.knots[0], self.knots[-1])

    def _check_domain(self, u_min: float, u_max: float) -> None:
        """Refuse parameters (least u_min, largest u_max: nan if any u is) farther outside than the slack."""
        lo, hi = self.knots[0], self.knots[-1]
        slack = _DOMAIN_SLACK * (hi - lo)
        if u_min < lo - slack or u_max > hi + slack:
            raise MotionError(f"biarc path evaluated at u outside [{lo:g}, {hi:g}] (got {u_min:g} .. {u_max:g})")

    def homogeneous(self, u, order: int = 0) -> np.ndarray:
        """The homogeneous quaternion curve C(u) (not normalized) or its derivatives, (..., 4)."""
        return self.orientation(self._domain(u), order)

    def quat(self, u, order: int = 0) -> np.ndarray:
        """The unit orientation q(u) = C(u) / |C(u)| or its derivatives (analytic), (..., 4)."""
        return self.quat_jets(u, order)[order]

    def orientation_at(self, u) -> np.ndarray:
        """q(u) without the position curve (``Path.orientation_at``)."""
        return self.quat(u)

    def quat_jets(self, u, max_order: int = 2) -> list[np.ndarray]:
        """[q, q', q''] of the normalized orientation up to ``max_order``, each u.shape + (4,)
        (``RationalQuadraticSpline.unit_jets``); |C| below ``_MIN_HOMOGENEOUS_NORM`` is a ``MotionError``."""
        shape = np.shape(u)
        return [v.reshape(shape + (4,)) for v in self._unit_jets(self._domain(u), max_order)]

    def _unit_jets(self, u: np.ndarray, max_order: int) -> list[np.ndarray]:
        """``quat_jets`` of flat parameters already in the domain, each (m, 4)."""
        jets, least = self.orientation.unit_jets(u, max_order)
        if least < _MIN_HOMOGENEOUS_NORM:
            raise MotionError("biarc orientation curve passes through 0 in the image space "
                              "(tangents too long for the key spacing; use tangent_magnitude: chord)")
        return jets

    def __call__(self, u, order: int = 0) -> PathPoint:
        """Tool tip and unit orientation (or their u-derivatives).

        TCP programs: the tip is the ``position`` curve (analytic derivatives).  Joint programs: the tip
        the joints put in the workpiece frame, forward kinematics of ``joints`` seeded from the key
        joints (derivatives by central differences inside each arc).
        """
        u = np.asarray(u, dtype=float)
        q = self.quat(u, order)
        if self.tcp or self.kinematics is None:
            return PathPoint(tip_mm=self.position(self._domain(u), order), quat=q)
        flat = self._domain(u).reshape(-1)
        if order == 0:
            tip = self._joint_program_tip(flat)
        else:
            tip = self._joint_program_tip_derivative(flat, order)
        return PathPoint(tip_mm=tip.reshape(u.shape + (3,)), quat=q)

    # -- joints ----------------------------------------------------------------------------------------
    def _rotary_ik(self, tip, quat, kinematics, seed):
        return inverse_by_option(self.ik, kinematics, tip, quat, seed, "biarc")

    def joints(self, u, kinematics, seed_joints: np.ndarray) -> np.ndarray:
        """Joint values (len(u), nj) at increasing u.

        TCP programs: inverse kinematics of (tip, q) (``ik: exact``: exact tool axis; ``projected``:
        Eqs. 3.12-3.13, the linear joints placing the tip for the projected angles).  Joint programs: the
        linear joints are the ``position`` curve, the rotary joints the inverse kinematics of q.
        """
        u = self._domain(flat_parameters(u))
        return self._joints_of(self.position(u), self._unit_jets(u, 0)[0], kinematics, seed_joints)

    def _joints_of(self, position, q, kinematics, seed_joints) -> np.ndarray:
        """``joints`` from the position curve's and the orientation's values at the parameters."""
        if self.tcp:
            return self._rotary_ik(position, q, kinematics, seed_joints)
        joints = self._rotary_ik(np.zeros((q.shape[0], 3)), q, kinematics, seed_joints)
        joints[:, kinematics.linear_index] = position
        return joints

    def curvature_breaks(self) -> np.ndarray:
        """Parameters inside the key intervals where the path is only C1: the common end Q2 of the two arcs
        of every biarc, of the orientation and of the position curve (sorted, unique).  The time law puts
        a curvature jump there, as at a key (the second derivatives jump; the first do not)."""
        inner = np.unique(np.concatenate((self.orientation.breaks[1:-1:2], self.position.breaks[1:-1:2])))
        if self.blended_breaks.size:
            # a C2 blend covers them (``with_blends``)
            j = np.searchsorted(self.blend_lo, inner, side="right") - 1
            covered = (j >= 0) & (inner < self.blend_hi[np.maximum(j, 0)])
            inner = inner[~covered]
        return inner

    def quadrature_breaks(self) -> np.ndarray:
        """The ends of the C2 blends (``with_blends``), where the third derivatives jump (sorted); none without."""
        if not self.blend_lo.size:
            return self.blend_lo
        return np.unique(np.concatenate((self.blend_lo, self.blend_hi)))

    # -- native feed measure and joint jets (used by the time law instead of differences through IK) ----
    @property
    def native_rates(self) -> bool:
        """Feed speed and joint jets from the arcs' derivatives (``base`` module docstring)."""
        return True

    def _piece_u(self, piece, w):
        """u of local w on key interval ``piece``; the interval's end is taken one ulp inside it, so that the
        arc evaluated there is the interval's own (the curve is only C1 at a key: its second derivatives
        from the two sides differ, and the time law reads each side's).  One compiled pass
        (``_piece_parameters``); an interval the path does not have is an ``IndexError``."""
        piece = np.ascontiguousarray(np.asarray(piece).reshape(-1), dtype=np.int64)
        w = flat_parameters(w)
        if piece.size != w.size:
            piece, w = (np.ascontiguousarray(a) for a in np.broadcast_arrays(piece, w))
        u, k = np.empty(w.size), np.empty(w.size)
        bad, u_min, u_max = _piece_parameters(self.knots, self._inside_end, piece, w, u, k)
        if bad >= 0:
            raise IndexError(f"key interval {piece[bad]} of a biarc path with {self.knots.size - 1} intervals")
        self._check_domain(u_min, u_max)
        return piece, u, k

    def feed_speed(self, piece, w, measure) -> np.ndarray:
        """|d(feed measure)/dw| on key interval ``piece`` at local w in [0, 1] (u = u_piece + w h).

        X Y Z measure: the position curve (tool tip with TCP, linear joints without): analytic, no
        inverse kinematics.  Rotary measure: |d(rotary joints)/dw| in deg, by ``joint_jets``.
        """
        piece, u, k = self._piece_u(piece, w)
        measure = np.broadcast_to(np.asarray(measure).reshape(-1), u.shape)
        speed = self.position.speed(u) * k
        rot = np.flatnonzero(measure == MEASURE_ROTARY)
        if rot.size:
            kin = self.kinematics
            if self.ik == "projected":
                # Eqs. 3.12-3.13 in closed form: the rates need no inverse kinematics
                q, q1 = self.quat_jets(u[rot], 1)
                rot1 = projected_rates(q, q1, np.zeros_like(q1), kin)[0]
            else:
                rot1 = self.joint_jets(u[rot], self.key_joints[piece[rot[0]]], second=False)[1][:, kin.rotary_index]
            speed[rot] = np.linalg.norm(rot1, axis=-1) * np.degrees(1.0) * k[rot]
        return speed

    def piece_jets(self, piece, w):
        """Joints J and dJ/dw, d2J/dw2 (each (m, nj)) on key intervals ``piece`` at local w (see joint_jets)."""
        piece, u, k = self._piece_u(piece, w)
        return jets_per_local_parameter(self.joint_jets, self.key_joints, piece, u, k)

    def joint_jets(self, u, seed_joints, second: bool = True):
        """Joints (m, nj) at u and their first and second u-derivatives, without differences through IK.

        The joints are ``joints(u)`` (one inverse-kinematics call, samples taken in increasing u and
        continuous from ``seed_joints``).  Rotary rates: ``exact``: the tool axis t(u) of q(u) has
        t' = omega x t and t'' = omega' x t + omega x t' (omega = 2 q' q*); the rotary rates solve
        J theta' = t' and J theta'' = t'' - H(theta', theta') with J and the second directional derivative
        H of the forward tool-axis map in closed form (``kinematics.rates``).  ``projected``:
        the derivatives of Eqs. 3.12-3.13 (atan2) in closed form.  Linear joints: the position curve
        (joint programs), or directional differences of ``inverse_tcp`` along (tip', theta') (TCP).
        Without ``second`` the second derivatives are not computed (returned as NaN).
        """
        kin = self.kinematics

        def evaluate(us):
            q, q1, q2 = self._unit_jets(us, 2)
            tip, tip1, tip2 = self.position.jets(us, 2)
            joints = self._joints_of(tip, q, kin, seed_joints)
            return (joints,) + joint_jets_of_pose(kin, self.ik, joints, q, q1, q2, tip, tip1, tip2, second, self.tcp)

        return in_increasing_order(self._domain(flat_parameters(u)), evaluate)

    def _joint_program_tip(self, u: np.ndarray) -> np.ndarray:
        """Workpiece-frame tip of the joints at u (any order): IK seeded per key interval from its start key."""
        kin = self.kinematics
        order = np.argsort(u, kind="stable")
        us = u[order]
        seg = np.clip(np.searchsorted(self.knots, us, side="right") - 1, 0, self.knots.size - 2)
        tip = np.empty((u.size, 3))
        bounds = np.flatnonzero(np.diff(seg)) + 1
        for lo, hi in zip(np.concatenate(([0], bounds)), np.concatenate((bounds, [us.size]))):
            joints = self.joints(us[lo:hi], kin, self.key_joints[seg[lo]])
            tip[order[lo:hi]] = kin.forward(joints)[0]
        return tip

    def _joint_program_tip_derivative(self, u: np.ndarray, order: int) -> np.ndarray:
        breaks = self.orientation.breaks
        k = np.clip(np.searchsorted(breaks, u, side="right") - 1, 0, breaks.size - 2)
        h = _FD_STEP * (breaks[k + 1] - breaks[k])
        centre = np.clip(u, breaks[k] + h, breaks[k + 1] - h)
        f = [self._joint_program_tip(centre + s * h) for s in (-1.0, 0.0, 1.0)]
        if order == 1:
            return (f[2] - f[0]) / (2.0 * h[:, None]) + (u - centre)[:, None] * (f[2] - 2 * f[1] + f[0]) / (h * h)[:, None]
        return (f[2] - 2.0 * f[1] + f[0]) / (h * h)[:, None]


@kernel
def _piece_parameters(knots, inside_end, piece, w, u, k):
    """u = knots[p] + w k (k = knots[p + 1] - knots[p]) clipped onto the domain, and taken one ulp inside its
    interval (``inside_end[p]``) at or past the interval's end; returns (the first row whose interval p is not
    one of the path's, else -1; min and max of u before clipping, as np.min and np.max)."""
    lo, hi = knots[0], knots[-1]
    u_min, u_max = np.inf, -np.inf
    for n in range(u.size):
        p = piece[n]
        if p < 0 or p >= knots.size - 1:
            return n, u_min, u_max
        k[n] = knots[p + 1] - knots[p]
        x = knots[p] + w[n] * k[n]
        u_min, u_max = widen(x, u_min, u_max)
        x = clip_nan(x, lo, hi)
        u[n] = inside_end[p] if x >= knots[p + 1] else x
    return -1, u_min, u_max
