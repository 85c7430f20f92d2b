"""Quaternion biarcs (dissertation ch. 3): a C1 piecewise line-symmetric motion through the key poses.

Orientation.  The key quaternions q_i (signs made consistent) are points of the image space.  Each key
interval [u_i, u_{i+1}] of length h is one biarc: two rational quadratic arcs in standard form
(Eqs. 3.22-3.23) with control quaternions (Eqs. 3.28-3.31, alpha = beta)::

    Q0 = q_i,  Q1 = Q0 + alpha T_i,  Q3 = Q4 - alpha T_{i+1},  Q4 = q_{i+1},  Q2 = (Q1 + Q3) / 2

where T_i is the tangent dC/du at key i and alpha = Delta_1 / (2 w1) = Delta_2 / (2 w3) (Eqs. 3.26-3.27).
With per-arc weights w1, w3 the interval is split so that alpha = beta holds:
Delta_1 = h w1 / (w1 + w3), Delta_2 = h w3 / (w1 + w3), hence alpha = h / (2 (w1 + w3)).  Each arc is
evaluated with its local parameter t = (u - u_arc) / Delta (Eq. 3.32).  A weight below 1 gives an
elliptic arc, 1 a parabolic, above 1 a hyperbolic one.  Each arc lies in one hyperplane through the
origin of R^4 (Eq. 3.6), so every piece is a line-symmetric motion.

Continuity, stated exactly.  The homogeneous curve C(u) in R^4 (the rational arcs before any
normalization) passes through every key (C(u_i) = q_i exactly) and is C1 everywhere: at the key and at
the arc junction Q2 both one-sided derivatives are equal (dC/du = T_i at the keys).  The rotation it
describes is the normalized curve q(u) = C(u) / |C(u)|, which is also C1 because the normalization is
smooth away from 0 (|C| > 0 is checked).  At a key its derivative is the part of T_i orthogonal to q_i,
dq/du = T_i - (q_i . T_i) q_i, so the normalized curve does not reproduce T_i itself unless T_i is
orthogonal to q_i (the Eq. 3.4 tangents are; the chord tangents of Fig. 3.3 are not).  Second
derivatives jump at keys and arc junctions (C1, not C2).  ``path(u, order)`` returns derivatives of the
normalized curve (analytic, orders 1 and 2); ``path.homogeneous(u, order)`` those of C(u).

Position.  The tool tip (TCP programs) or the linear joints (joint programs: program X Y Z are joint
coordinates; needs ``keys.kinematics``, else the key tips are used) follow the same biarc
construction in R^3 in the same path parameter u (own weight ``position_weight``, default 1: parabolic,
i.e. piecewise polynomial quadratic), with tangents (p_{i+1} - p_{i-1}) / (u_{i+1} - u_{i-1}) (ends:
the end chords) limited as described below, so position and orientation reach every key at the same u
and stay in step.  A block that only turns the tool keeps its position still (zero chord, zero
tangents at both of its keys).

Parameterization.  ``parameterization: chord`` (default): knot spacing
h_i = sqrt(|p_{i+1} - p_i|^2 + (L theta_i)^2) with theta_i the rotation angle between the keys (rad) and
L = ``angle_scale_mm`` (mm per rad): u is close to tool-tip arc length in mm where the tip moves and
to L times the turned angle where only the orientation changes, which keeps dp/du and dq/du near
constant for the time law.  ``uniform``: h_i = 2 for every key interval, i.e. Delta = 1 per arc as the
dissertation's example (Table 3.1, Figs. 3.4-3.8).  u is geometry only; the time law chooses u(t)
(DESIGN.md trap 5).  Coincident consecutive keys (a zero-length block) are refused: they must not
reach an interpolator.

Tangents.  ``tangent: local`` (Fig. 3.3): direction of q_{i+1} - q_{i-1}, end tangents along the end
chords.  ``tangent: angular_velocity`` (Eq. 3.4): T_i = omega_i q_i / 2 with omega_i (a pure
quaternion, workpiece frame) along the rotation axis from q_{i-1} to q_{i+1} (ends: end chords), or
given per key.  ``tangent: joints``: the image under the machine's forward kinematics of the Fig. 3.3
estimate of the rotary joints' rate (``joint_tangents``): tangent to the head's constraint manifold
(Eq. 3.8) at every key, so a key at the pole is left along the programmed C.  Magnitude
(``tangent_magnitude``):

* ``chord`` (default): the finite-difference estimate |q_{i+1} - q_{i-1}| / (u_{i+1} - u_{i-1})
  (angular_velocity: the rotation angle over the same span) times ``tangent_scale``, then limited so
  that no biarc can loop: |T_i| <= (w1 + w3) c / h for both adjacent intervals (c the chord length,
  h the knot spacing), and T_i = 0 where it points backwards along an adjacent chord (a turn over 90
  degrees: the motion stops at that key instead of looping).  With these limits the control points of
  every biarc project monotonically onto its chord, so by the variation-diminishing property the curve
  does too: no loops, no overshoot along the chord.  The same limiter shapes the position tangents.
* ``constant``: |T_i| = ``angular_velocity_rad_s`` / 2 for every key, the dissertation's choice
  (|dq/dt| = |omega| / 2 by Eq. 3.4; 0.2 rad/s gives the magnitude 0.1 used for Table 3.1).  "Per
  second" is the dissertation's wording: here it is per unit of u.  No limiter (as the dissertation).

Inverse kinematics (``ik``).  ``exact`` (default): the machine's ``kinematics.inverse`` (exact tool
axis).  ``projected``: the dissertation's Eqs. 3.12-3.13 for the positioning head of Eq. 3.7
(D = Rz(C) Rx(90 deg) Rz(A), (w, x, y, z) reading, atan2 and unwrapping: DESIGN.md traps 1-2), the
thesis head kinematics' ``inverse_projected``.  The interpolated quaternion leaves the head's
constraint manifold (Eq. 3.8), so the projected joints realize a tool axis that differs from the
biarc's (trap 4; ``cncmotion.compare.realized_axis_deviation_deg`` measures it).  In TCP programs the
linear joints put the tool tip on the interpolated tip path for the realized angles; in joint programs
they are the position curve either way.

Evaluation.  The arcs' values and u-derivatives, the position curve's speed |C'(u)| (the feed measure's
integrand, ~20 evaluations per grid point of the time law) and the normalized orientation's jets run as
compiled loops over the parameters (``cncmotion.jit``): each u takes the arc of the u before it or the next
one (a walk where u increases), else a binary search over the breaks, and the arc is evaluated there in one
pass with no temporaries.  The time law's hooks (``feed_speed``, ``piece_jets``) form u = u_i + w h and take
the end of a key interval one ulp inside it in one compiled pass too; the exact-axis rates (omega, t', t'',
H and the two damped 2x2 solves) are one compiled pass over the samples, and the linear joints' directional
differences call ``inverse_tcp`` once on their whole stencil.  The numpy formulas these replace are the
oracle of ``tests/test_jit_biarc.py``; results agree to rounding.

Options (``build_biarc(keys, options)``; unknown keys raise ``MotionError`` naming the allowed ones):

==========================  =========================================================  ============
key                         meaning                                                    default
==========================  =========================================================  ============
``weight``                  weight w1 = w3 of every orientation arc (> 0)              1.0
``weights``                 per key interval: list of n-1 weights, or n-1 pairs        (weight)
                            [w1, w3]; overrides ``weight``
``position_weight``         weight of every tool-tip arc (> 0)                         1.0
``tangent``                 ``local`` (Fig. 3.3), ``angular_velocity`` (Eq. 3.4)      local
                            or ``joints`` (on the machine's manifold)
``tangent_magnitude``       ``chord`` (limited, loop-free) or ``constant``             chord
``tangent_scale``           factor on the chord magnitudes (> 0)                       1.0
``angular_velocity_rad_s``  ``constant``: |omega| per unit u, |T| = omega / 2;         0.2
                            ``angular_velocity``: a number, or one [wx, wy, wz]
                            per key (workpiece frame)
``parameterization``        ``chord`` or ``uniform`` (Delta = 1 per arc)               chord
``angle_scale_mm``          L of the chord metric, mm per rad (> 0)                    50.0
``ik``                      ``exact`` or ``projected`` (thesis head only)              exact
==========================  =========================================================  ============

Table 3.1 of the dissertation is reproduced by ``{"weight": 0.5, "parameterization": "uniform",
"tangent_magnitude": "constant", "angular_velocity_rad_s": 0.2}`` (and ``"weight": 2``); with
``"ik": "projected"`` the tool axis of the joints then differs from the biarc's by up to 0.507 deg
(weight 0.5) and 0.170 deg (weight 2), DESIGN.md trap 4.  Beware that with weight 0.5 there
alpha (|T_i| + |T_{i+1}|) = 0.2 exceeds every key chord of Table 3.1 (0.07 .. 0.15), so every biarc
doubles back along its chord around its junction Q2 (kinks in the C-space plot, and a time law must
nearly stop there); the default ``chord`` tangents cannot do that.

For joint programs on the thesis head, ``ik: projected`` also has no trouble at the pole (A = 0, where
the tool axis does not fix C): it reads C from the whole quaternion.  The exact-axis IK must there
turn C to the direction in which the interpolated tool axis leaves the pole, which the program's C
need not match.
"""

from __future__ import annotations

import numpy as np

from ..errors import MotionError
from ..geometry.quat import make_signs_consistent, qangle_between, qconj, qlog, qmul, qnormalize, qrotate
from ..jit import inline_kernel, kernel
from .base import MEASURE_ROTARY, KeyPoses, Path, PathPoint

DEFAULT_OPTIONS = {
    "weight": 1.0,
    "weights": None,
    "position_weight": 1.0,
    "tangent": "local",
    "tangent_magnitude": "chord",
    "tangent_scale": 1.0,
    "angular_velocity_rad_s": 0.2,
    "parameterization": "chord",
    "angle_scale_mm": 50.0,
    "ik": "exact",
}

_CHOICES = {
    "tangent": ("local", "angular_velocity", "joints"),
    "tangent_magnitude": ("chord", "constant"),
    "parameterization": ("chord", "uniform"),
    "ik": ("exact", "projected"),
}

# A parameter this far outside [u_start, u_end] (relative to the length of the domain) is clamped onto
# it (rounding in a time law); farther is an error.
_DOMAIN_SLACK = 1e-9

# Smallest |C(u)| accepted on the homogeneous orientation curve before normalizing.
_MIN_HOMOGENEOUS_NORM = 1e-6

# Step of the central differences of the joint-program tip, as a fraction of the arc's parameter interval.
_FD_STEP = 1e-4


# --------------------------------------------------------------------------------------------------
# Rational quadratic splines (any dimension): the kernel under both the orientation and the position
# --------------------------------------------------------------------------------------------------

class RationalQuadraticSpline:
    """Piecewise rational quadratic Bezier arcs in standard form (end weights 1, Eqs. 3.22-3.23).

    breaks: (n_arcs + 1,) strictly increasing parameters of the arc ends.
    ctrl:   (n_arcs, 3, dim) control points P0, P1, P2 of each arc.
    weight: (n_arcs,) middle weight of each arc (> 0).

    Evaluation is one compiled pass over the parameters (``_spline_jets``, ``_spline_speed``): each u finds
    its arc (``_arc_index``: the arc of the previous u or the next one, else a binary search; the arc k with
    breaks[k] <= u < breaks[k + 1], the first arc below the domain and the last from its end on, as
    ``searchsorted(breaks, u, side="right") - 1`` clipped) and the arc's value and derivatives are formed
    there without temporaries.
    """

    def __init__(self, breaks: np.ndarray, ctrl: np.ndarray, weight: np.ndarray):
        self.breaks = np.ascontiguousarray(breaks, dtype=float)
        self.ctrl = np.asarray(ctrl, dtype=float)
        self.weight = np.ascontiguousarray(weight, dtype=float)
        self._p0 = np.ascontiguousarray(self.ctrl[:, 0])
        self._wp1 = np.ascontiguousarray(self.ctrl[:, 1] * self.weight[:, None])
        self._p2 = np.ascontiguousarray(self.ctrl[:, 2])

    @property
    def dim(self) -> int:
        return int(self.ctrl.shape[-1])

    def locate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc index and local parameter t in [0, 1] (Eq. 3.32) of flat parameters u (in the domain)."""
        u = _flat(u)
        k = np.empty(u.size, dtype=np.int64)
        t = np.empty(u.size)
        _locate(self.breaks, u, k, t)
        return k, t

    def __call__(self, u, order: int = 0) -> np.ndarray:
        """C(u) or its derivative d^order C / du^order (order 0, 1, 2), shape u.shape + (dim,)."""
        if order not in (0, 1, 2):
            raise ValueError("order must be 0, 1 or 2")
        return self.jets(u, order)[order]

    def jets(self, u, max_order: int = 2) -> list[np.ndarray]:
        """[C(u), C'(u), ...] up to ``max_order`` (<= 2), each u.shape + (dim,), located once."""
        u = np.asarray(u, dtype=float)
        out = np.empty((min(max_order, 2) + 1, u.size, self.dim))
        _spline_jets(self.breaks, self._p0, self._wp1, self._p2, self.weight, _flat(u), out)
        return [v.reshape(u.shape + (self.dim,)) for v in out]

    def unit_jets(self, u, max_order: int = 2) -> tuple[list[np.ndarray], float]:
        """[C/|C|, (C/|C|)', (C/|C|)''] up to ``max_order`` (flat u, each (m, dim)) and the least |C| (nan if
        some |C| is nan, inf for no u): the derivatives of the normalized curve by the quotient rule,
        |C|' = q . C', |C|'' = (|C'|^2 + C . C'' - |C|'^2) / |C|, q' = (C' - q |C|') / |C| and
        q'' = (C'' - 2 q' |C|' - q |C|'') / |C|, in the same pass as C."""
        u = _flat(u)
        out = np.empty((min(max_order, 2) + 1, u.size, self.dim))
        least = _unit_jets(self.breaks, self._p0, self._wp1, self._p2, self.weight, u, out)
        return list(out), least

    def speed(self, u) -> np.ndarray:
        """|C'(u)| (u.shape): the quotient rule's numerator num' W - num W' over W^2 without forming C."""
        u = np.asarray(u, dtype=float)
        out = np.empty(u.size)
        _spline_speed(self.breaks, self._p0, self._wp1, self._p2, self.weight, _flat(u), out)
        return out.reshape(u.shape)


def _flat(u) -> np.ndarray:
    """Parameters as the contiguous float64 vector every kernel takes (one compiled signature)."""
    return np.ascontiguousarray(np.asarray(u, dtype=float).reshape(-1))


@inline_kernel
def _arc_index(breaks, x, hint):
    """searchsorted(breaks, x, side="right") - 1 clipped to the arcs (nan: the last arc), trying first the arc
    ``hint`` and the one after it (increasing parameters walk the arcs in order)."""
    last = breaks.size - 2
    if breaks[hint] <= x and x < breaks[hint + 1]:
        return hint
    if hint < last and breaks[hint + 1] <= x and x < breaks[hint + 2]:
        return hint + 1
    if not x >= breaks[1]:
        return last if x != x else 0
    if x >= breaks[last]:
        return last
    lo, hi = 1, last                      # breaks[lo] <= x < breaks[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if breaks[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@kernel
def _locate(breaks, u, k, t):
    j = 0
    for n in range(u.size):
        j = _arc_index(breaks, u[n], j)
        k[n] = j
        t[n] = (u[n] - breaks[j]) / (breaks[j + 1] - breaks[j])


@inline_kernel
def _arc_jets(breaks, p0, wp1, p2, weight, x, j, out, n):
    """out[o, n] = d^o C / du^o (o < out.shape[0]) at x on arc j: C = (b0 P0 + b1 w P1 + b2 P2) / W with
    b0, b1, b2 = s^2, 2 t s, t^2 (s = 1 - t), W = b0 + b1 w + b2, its t-derivatives by the quotient rule
    (C' = (num' - C W') / W, C'' = (num'' - 2 C' W' - C W'') / W) and du = delta dt."""
    orders = out.shape[0]
    delta = breaks[j + 1] - breaks[j]
    t = (x - breaks[j]) / delta
    s = 1.0 - t
    b0, b1, b2 = s * s, 2.0 * t * s, t * t
    w = weight[j]
    den = b0 + b1 * w + b2
    e0, e1, e2 = -2.0 * s, 2.0 - 4.0 * t, 2.0 * t
    den1 = e0 + e1 * w + e2
    den2 = 2.0 - 4.0 * w + 2.0
    for d in range(p0.shape[1]):
        a, b, c = p0[j, d], wp1[j, d], p2[j, d]
        v = (b0 * a + b1 * b + b2 * c) / den
        out[0, n, d] = v
        if orders > 1:
            v1 = (e0 * a + e1 * b + e2 * c - v * den1) / den
            out[1, n, d] = v1 / delta
            if orders > 2:
                out[2, n, d] = (2.0 * a - 4.0 * b + 2.0 * c - 2.0 * v1 * den1 - v * den2) / den / (delta * delta)


@kernel
def _spline_jets(breaks, p0, wp1, p2, weight, u, out):
    j = 0
    for n in range(u.size):
        j = _arc_index(breaks, u[n], j)
        _arc_jets(breaks, p0, wp1, p2, weight, u[n], j, out, n)


@kernel
def _unit_jets(breaks, p0, wp1, p2, weight, u, out):
    orders = out.shape[0]
    dim = p0.shape[1]
    least = np.inf
    j = 0
    for n in range(u.size):
        j = _arc_index(breaks, u[n], j)
        _arc_jets(breaks, p0, wp1, p2, weight, u[n], j, out, n)
        r = 0.0
        for d in range(dim):
            r += out[0, n, d] * out[0, n, d]
        r = np.sqrt(r)
        if r < least or r != r:
            least = r
        if orders == 1:
            for d in range(dim):
                out[0, n, d] = out[0, n, d] / r
            continue
        r1 = 0.0                                    # d|C|/du = q . C'
        s11 = 0.0
        s02 = 0.0
        for d in range(dim):
            r1 += out[0, n, d] / r * out[1, n, d]
            if orders > 2:
                s11 += out[1, n, d] * out[1, n, d]
                s02 += out[0, n, d] * out[2, n, d]
        r2 = (s11 + s02 - r1 * r1) / r
        for d in range(dim):
            q = out[0, n, d] / r
            q1 = (out[1, n, d] - q * r1) / r
            out[0, n, d] = q
            out[1, n, d] = q1
            if orders > 2:
                out[2, n, d] = (out[2, n, d] - 2.0 * q1 * r1 - q * r2) / r
    return least


@kernel
def _spline_speed(breaks, p0, wp1, p2, weight, u, out):
    """|C'(u)| = |num' W - num W'| / (W^2 delta) with num' W - num W' = p0 (-2 s W - s^2 W')
    + wp1 ((2 - 4t) W - 2ts W') + p2 (2t W - t^2 W')."""
    j = 0
    for n in range(u.size):
        x = u[n]
        j = _arc_index(breaks, x, j)
        delta = breaks[j + 1] - breaks[j]
        t = (x - breaks[j]) / delta
        s = 1.0 - t
        w = weight[j]
        den = s * s + 2.0 * t * s * w + t * t
        den1 = -2.0 * s + (2.0 - 4.0 * t) * w + 2.0 * t
        c0 = -2.0 * s * den - s * s * den1
        c1 = (2.0 - 4.0 * t) * den - 2.0 * t * s * den1
        c2 = 2.0 * t * den - t * t * den1
        acc = 0.0
        for d in range(p0.shape[1]):
            v = c0 * p0[j, d] + c1 * wp1[j, d] + c2 * p2[j, d]
            acc += v * v
        out[n] = np.sqrt(acc) / (den * den * delta)


def biarc_spline(points: np.ndarray, tangents: np.ndarray, knots: np.ndarray,
                 w1: np.ndarray, w3: np.ndarray) -> RationalQuadraticSpline:
    """Biarcs through ``points`` (n, dim) with derivatives ``tangents`` (n, dim) at ``knots`` (n,).

    Key interval i gets the arcs (Q0, Q1, Q2) with weight w1[i] and (Q2, Q3, Q4) with weight w3[i],
    Eqs. 3.28-3.31 with alpha = beta = h / (2 (w1 + w3)) and the interval split in the ratio w1 : w3.
    """
    h = np.diff(knots)
    wsum = w1 + w3
    alpha = (h / (2.0 * wsum))[:, None]
    q0, q4 = points[:-1], points[1:]
    q1 = q0 + alpha * tangents[:-1]
    q3 = q4 - alpha * tangents[1:]
    q2 = 0.5 * (q1 + q3)
    n_seg = h.size
    ctrl = np.empty((2 * n_seg, 3, points.shape[1]))
    ctrl[0::2, 0], ctrl[0::2, 1], ctrl[0::2, 2] = q0, q1, q2
    ctrl[1::2, 0], ctrl[1::2, 1], ctrl[1::2, 2] = q2, q3, q4
    weight = np.empty(2 * n_seg)
    weight[0::2], weight[1::2] = w1, w3
    breaks = np.empty(2 * n_seg + 1)
    breaks[0:-1:2] = knots[:-1]
    breaks[1::2] = knots[:-1] + h * w1 / wsum
    breaks[-1] = knots[-1]
    # Keys exactly on the knots they were given (no rounding from the split arithmetic).
    breaks[2:-1:2] = knots[1:-1]
    return RationalQuadraticSpline(breaks, ctrl, weight)


# --------------------------------------------------------------------------------------------------
# Tangents
# --------------------------------------------------------------------------------------------------

def chord_directions(points: np.ndarray) -> np.ndarray:
    """Fig. 3.3: p_{i+1} - p_{i-1} inside, the end chords at the two ends (not normalized), (n, dim)."""
    d = np.empty_like(points)
    d[1:-1] = points[2:] - points[:-2]
    d[0] = points[1] - points[0]
    d[-1] = points[-1] - points[-2]
    return d


def _spans(knots: np.ndarray) -> np.ndarray:
    """Parameter span u_{i+1} - u_{i-1} of each chord direction of ``chord_directions``."""
    return chord_directions(knots[:, None])[:, 0]


def limit_tangents(tangents: np.ndarray, points: np.ndarray, knots: np.ndarray,
                   weight_sum: np.ndarray) -> np.ndarray:
    """Loop-free tangents: |T_i| <= (w1 + w3) c / h on both adjacent intervals, 0 if pointing backwards.

    Then alpha (|T_i| + |T_{i+1}|) <= c and T . chord >= 0 at both ends of every interval, so the
    control points Q0..Q4 of each biarc project monotonically onto its chord (and so does the curve).
    """
    chords = np.diff(points, axis=0)
    c = np.linalg.norm(chords, axis=1)
    h = np.diff(knots)
    bound_seg = weight_sum * c / h
    bound = np.empty(points.shape[0])
    bound[0], bound[-1] = bound_seg[0], bound_seg[-1]
    bound[1:-1] = np.minimum(bound_seg[:-1], bound_seg[1:])
    mag = np.linalg.norm(tangents, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(mag > bound, bound / np.where(mag > 0, mag, 1.0), 1.0)
    out = tangents * factor[:, None]
    backwards = np.zeros(points.shape[0], dtype=bool)
    backwards[:-1] |= np.einsum("ij,ij->i", out[:-1], chords) < 0.0
    backwards[1:] |= np.einsum("ij,ij->i", out[1:], chords) < 0.0
    out[backwards] = 0.0
    return out


def local_tangents(points: np.ndarray, knots: np.ndarray, magnitude: str, scale: float,
                   constant: float, weight_sum: np.ndarray) -> np.ndarray:
    """Fig. 3.3 tangents of ``points`` (n, dim): chord-estimated and limited, or of constant length."""
    d = chord_directions(points)
    if magnitude == "constant":
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        return np.where(norm > 0, d / np.where(norm > 0, norm, 1.0), 0.0) * constant
    t = d / _spans(knots)[:, None] * scale
    return limit_tangents(t, points, knots, weight_sum)


def angular_velocity_tangents(quat: np.ndarray, knots: np.ndarray, magnitude: str, scale: float,
                              omega, weight_sum: np.ndarray) -> np.ndarray:
    """Eq. 3.4 tangents T_i = omega_i q_i / 2 (omega_i a pure quaternion in the workpiece frame).

    ``omega`` is a number (|omega| for ``constant``; ignored for ``chord``, where |omega_i| is the
    angle from q_{i-1} to q_{i+1} over their parameter span times ``scale``) with the axis of
    q_{i+1} q_{i-1}^* (ends: the end chords), or an (n, 3) array of given angular velocities.
    """
    n = quat.shape[0]
    omega_arr = np.asarray(omega, dtype=float)
    if omega_arr.ndim == 2:
        w = omega_arr
    else:
        before = np.concatenate(([0], np.arange(n - 2), [n - 2]))
        after = np.concatenate(([1], np.arange(2, n), [n - 1]))
        rotvec = qlog(qmul(quat[after], qconj(quat[before])))
        angle = np.linalg.norm(rotvec, axis=1, keepdims=True)
        axis = np.where(angle > 0, rotvec / np.where(angle > 0, angle, 1.0), 0.0)
        if magnitude == "constant":
            w = axis * float(omega_arr)
        else:
            w = rotvec / _spans(knots)[:, None] * scale
    pure = np.concatenate((w, np.zeros((n, 1))), axis=1)
    t = 0.5 * qmul(pure, quat)
    if magnitude == "constant" or omega_arr.ndim == 2:
        return t
    return limit_tangents(t, quat, knots, weight_sum)


def joint_tangents(quat: np.ndarray, joints: np.ndarray, knots: np.ndarray, kinematics, magnitude: str,
                   scale: float, constant: float | None, weight_sum: np.ndarray) -> np.ndarray:
    """Tangents on the machine's orientation manifold: T_i = dq/dtheta theta'_i.

    theta'_i is the Fig. 3.3 estimate of the rotary joints' rate, (theta_{i+1} - theta_{i-1}) /
    (u_{i+1} - u_{i-1}) (ends: end chords); dq/dtheta theta'_i is the directional derivative of the forward
    kinematics' orientation (central differences), signed like the key quaternion.  The biarc is then
    tangent to the constraint manifold (Eq. 3.8 for the thesis head) at every key, and leaves a key at
    the pole (tool along the C axis) along the programmed C.  ``constant``: scaled to that length.
    """
    ri = np.asarray(kinematics.rotary_index)
    rate = chord_directions(joints[:, ri]) / _spans(knots)[:, None]
    step = 1e-6 / np.maximum(np.linalg.norm(rate, axis=1, keepdims=True), 1e-300)
    plus, minus = joints.copy(), joints.copy()
    plus[:, ri] += step * rate
    minus[:, ri] -= step * rate
    q_plus = kinematics.forward(plus)[1]
    q_minus = kinematics.forward(minus)[1]
    sign = np.where(np.sum(kinematics.forward(joints)[1] * quat, axis=1, keepdims=True) < 0, -1.0, 1.0)
    t = sign * (q_plus - q_minus) / (2.0 * step)
    t = np.where(np.linalg.norm(rate, axis=1, keepdims=True) > 0, t, 0.0)
    if magnitude == "constant":
        norm = np.linalg.norm(t, axis=1, keepdims=True)
        return np.where(norm > 0, t / np.where(norm > 0, norm, 1.0), 0.0) * constant
    return limit_tangents(t * scale, quat, knots, weight_sum)


# --------------------------------------------------------------------------------------------------
# The path
# --------------------------------------------------------------------------------------------------

class BiarcPath(Path):
    """C1 quaternion-biarc orientation and a biarc position curve over the same knots.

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
        u = self._domain(_flat(u))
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
        inner = np.concatenate((self.orientation.breaks[1:-1:2], self.position.breaks[1:-1:2]))
        return np.unique(inner)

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
        w = _flat(w)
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
                rot1 = _projected_rates(q, q1, np.zeros_like(q1), kin)[0]
            else:
                rot1 = self.joint_jets(u[rot], self.key_joints[piece[rot[0]]], second=False)[1][:, kin.rotary_index]
            speed[rot] = np.linalg.norm(rot1, axis=-1) * np.degrees(1.0) * k[rot]
        return speed

    def piece_jets(self, piece, w):
        """Joints J and dJ/dw, d2J/dw2 (each (m, nj)) on key intervals ``piece`` at local w (see joint_jets)."""
        piece, u, k = self._piece_u(piece, w)
        if not u.size:
            nj = self.key_joints.shape[1]
            return np.zeros((0, nj)), np.zeros((0, nj)), np.zeros((0, nj))
        j0, j1, j2 = self.joint_jets(u, self.key_joints[piece[0]])
        return j0, j1 * k[:, None], j2 * (k * k)[:, None]

    def joint_jets(self, u, seed_joints, second: bool = True):
        """Joints (m, nj) at u and their first and second u-derivatives, without differences through IK.

        The joints are ``joints(u)`` (one inverse-kinematics call, samples taken in increasing u and
        continuous from ``seed_joints``).  Rotary rates: ``exact``: the tool axis t(u) of q(u) has
        t' = omega x t and t'' = omega' x t + omega x t' (omega = 2 q' q*); the rotary rates solve
        J theta' = t' and J theta'' = t'' - H(theta', theta') with J and the second directional derivative
        H of the forward tool-axis map in closed form (``_axis_derivatives``).  ``projected``:
        the derivatives of Eqs. 3.12-3.13 (atan2) in closed form.  Linear joints: the position curve
        (joint programs), or directional differences of ``inverse_tcp`` along (tip', theta') (TCP).
        Without ``second`` the second derivatives are not computed (returned as NaN).
        """
        kin = self.kinematics
        u = self._domain(_flat(u))
        order = None if np.all(u[1:] >= u[:-1]) else np.argsort(u, kind="stable")   # (nan: not increasing)
        us = u if order is None else u[order]
        q, q1, q2 = self._unit_jets(us, 2)
        tip, tip1, tip2 = self.position.jets(us, 2)
        joints = self._joints_of(tip, q, kin, seed_joints)
        ri, li = np.asarray(kin.rotary_index), np.asarray(kin.linear_index)
        rot = joints[:, ri]
        rot1, rot2 = rotary_rates_by_option(self.ik, q, q1, q2, rot, kin, second)
        d1 = np.empty_like(joints)
        d2 = np.empty_like(joints)
        d1[:, ri], d2[:, ri] = rot1, rot2
        if self.tcp:
            lin1, lin2 = _directional_jets(lambda a, b: kin.inverse_tcp(a, b)[:, li], tip, rot, tip1, rot1, tip2,
                                           rot2, second)
        else:
            lin1, lin2 = tip1, tip2
        d1[:, li], d2[:, li] = lin1, lin2
        if order is None:
            return joints, d1, d2
        inverse = np.empty_like(order)
        inverse[order] = np.arange(order.size)
        return joints[inverse], d1[inverse], d2[inverse]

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


@inline_kernel
def _clip(x, lo, hi):
    """np.clip(x, lo, hi) for one value (nan stays nan)."""
    if x != x:
        return x
    x = x if x >= lo else lo
    return x if x <= hi else hi


@inline_kernel
def _widen(x, u_min, u_max):
    """(u_min, u_max) widened to x, as np.min and np.max (nan once any value is nan)."""
    return (x if x < u_min or x != x else u_min), (x if x > u_max or x != x else u_max)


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
        u_min, u_max = _widen(x, u_min, u_max)
        x = _clip(x, lo, hi)
        u[n] = inside_end[p] if x >= knots[p + 1] else x
    return -1, u_min, u_max


# --------------------------------------------------------------------------------------------------
# Options and construction
# --------------------------------------------------------------------------------------------------

def _positive(options: dict, key: str) -> float:
    value = options[key]
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MotionError(f"biarc option {key} must be a number > 0 (got {value!r})") from None
    if not np.isfinite(v) or v <= 0.0:
        raise MotionError(f"biarc option {key} must be a number > 0 (got {value!r})")
    return v


def validate_options(options: dict | None) -> dict:
    """Options merged over ``DEFAULT_OPTIONS``; unknown keys and bad values raise ``MotionError``."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(DEFAULT_OPTIONS))
    if unknown:
        raise MotionError(f"unknown biarc option {', '.join(unknown)}; allowed: {', '.join(DEFAULT_OPTIONS)}")
    merged = {**DEFAULT_OPTIONS, **options}
    for key, allowed in _CHOICES.items():
        if merged[key] not in allowed:
            raise MotionError(f"biarc option {key} must be one of {', '.join(allowed)} (got {merged[key]!r})")
    for key in ("weight", "position_weight", "tangent_scale", "angle_scale_mm"):
        merged[key] = _positive(merged, key)
    omega = merged["angular_velocity_rad_s"]
    if np.ndim(omega) == 0:
        merged["angular_velocity_rad_s"] = _positive(merged, "angular_velocity_rad_s")
    return merged


def _segment_weights(options: dict, n_seg: int) -> np.ndarray:
    if options["weights"] is None:
        return np.full((n_seg, 2), options["weight"])
    try:
        w = np.asarray(options["weights"], dtype=float)
    except (TypeError, ValueError):
        raise MotionError(f"biarc option weights must be numbers (got {options['weights']!r})") from None
    if w.ndim == 1 and w.size == n_seg:
        w = np.repeat(w[:, None], 2, axis=1)
    if w.shape != (n_seg, 2):
        raise MotionError(f"biarc option weights must list {n_seg} weights or {n_seg} pairs [w1, w3], "
                          f"one per key interval (got shape {w.shape})")
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise MotionError("biarc option weights must all be > 0")
    return w


def biarc_knots(points_mm: np.ndarray, quat: np.ndarray, parameterization: str, angle_scale_mm: float) -> np.ndarray:
    """Knots u_i of the keys: chord length in the combined metric, or 2 per key interval (uniform)."""
    n = points_mm.shape[0]
    dp = np.linalg.norm(np.diff(points_mm, axis=0), axis=1)
    theta = qangle_between(quat[:-1], quat[1:])
    combined = np.hypot(dp, angle_scale_mm * theta)
    scale = max(float(np.max(np.abs(points_mm))), angle_scale_mm, 1.0)
    same = np.flatnonzero(combined <= 1e-12 * scale)
    if same.size:
        i = int(same[0])
        raise MotionError(f"biarc keys {i} and {i + 1} are the same pose (a zero-length block); "
                          "such blocks must be dropped before interpolation")
    if parameterization == "uniform":
        return 2.0 * np.arange(n, dtype=float)
    return np.concatenate(([0.0], np.cumsum(combined)))


def build_biarc(keys: KeyPoses, options: dict) -> BiarcPath:
    """Quaternion-biarc path through the key poses of one run (see the module docstring for options)."""
    opts = validate_options(options)
    n = keys.n
    if n < 2:
        raise MotionError(f"a biarc needs at least 2 key poses (got {n})")
    kinematics = keys.kinematics
    key_joints = np.asarray(keys.joints, dtype=float)
    if keys.tcp or kinematics is None:
        # tool tip in the workpiece frame (without kinematics: the pose-space path of the keys)
        points = np.asarray(keys.tip_mm, dtype=float).reshape(n, 3)
    else:
        # joint program: the linear joints (program X Y Z) follow the position curve
        points = key_joints[:, kinematics.linear_index]
    quat = make_signs_consistent(qnormalize(np.asarray(keys.quat, dtype=float).reshape(n, 4)))
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(quat))):
        raise MotionError("biarc key poses must be finite")
    knots = biarc_knots(points, quat, opts["parameterization"], opts["angle_scale_mm"])
    weights = _segment_weights(opts, n - 1)
    wsum = weights.sum(axis=1)

    omega = opts["angular_velocity_rad_s"]
    if opts["tangent"] == "angular_velocity":
        omega_arr = np.asarray(omega, dtype=float)
        if omega_arr.ndim == 2 and omega_arr.shape != (n, 3):
            raise MotionError(f"biarc option angular_velocity_rad_s must be a number or {n} vectors "
                              f"[wx, wy, wz] (got shape {omega_arr.shape})")
        if omega_arr.ndim not in (0, 2) or not np.all(np.isfinite(omega_arr)):
            raise MotionError("biarc option angular_velocity_rad_s must be a number or one vector per key")
        qt = angular_velocity_tangents(quat, knots, opts["tangent_magnitude"], opts["tangent_scale"],
                                       omega_arr, wsum)
    elif opts["tangent"] == "joints":
        if kinematics is None:
            raise MotionError("biarc option tangent: joints needs the machine kinematics (KeyPoses.kinematics)")
        qt = joint_tangents(quat, key_joints, knots, kinematics, opts["tangent_magnitude"], opts["tangent_scale"],
                            0.5 * float(omega) if np.ndim(omega) == 0 else None, wsum)
    else:
        if np.ndim(omega) != 0:
            raise MotionError("biarc option angular_velocity_rad_s must be a number with tangent: local")
        qt = local_tangents(quat, knots, opts["tangent_magnitude"], opts["tangent_scale"], 0.5 * omega, wsum)
    orientation = biarc_spline(quat, qt, knots, weights[:, 0], weights[:, 1])

    pw = np.full(n - 1, opts["position_weight"])
    tt = local_tangents(points, knots, "chord", 1.0, 0.0, 2.0 * pw)
    position = biarc_spline(points, tt, knots, pw, pw)
    return BiarcPath(knots, orientation, position, quat, points, qt, tt, weights, opts, tcp=keys.tcp,
                     kinematics=kinematics, key_joints=key_joints)


# --------------------------------------------------------------------------------------------------
# Rates of the inverse kinematics along the path (forward maps only)
# --------------------------------------------------------------------------------------------------

_CURV_STEP = 1e-4         # rad along theta', second directional differences (linear joints under TCP)


def _axis_derivatives(kin, rot: np.ndarray):
    """Tool axis t (m, 3), its Jacobian (m, 3, 2) in the rotary joint order, and a function giving the second
    directional derivative H(r, r) (m, 3) for rates r (m, 2): all in closed form from Eq. (1) of the
    kinematics, t = R(u, theta_outer) R(v, theta_inner) e (``Kinematics.tool_axis_jacobian``: the columns
    u x t and R_o (v x w) = v_o x t, v_o = R_o v the inner axis turned by the outer joint), and
    H(r, r) = r_o^2 u x (u x t) + 2 r_o r_i u x (v_o x t) + r_i^2 v_o x (v_o x t) (``_axis_second``, which the
    kernel of ``_exact_axis_rates`` evaluates sample by sample)."""
    t, jac, v_o = _axis_frame(kin, rot)
    o, i = _outer_inner(kin)

    def second(r):
        out = np.empty((t.shape[0], 3))
        _second_rows(kin.axis_outer, jac, v_o, np.ascontiguousarray(r, dtype=float), o, i, out)
        return out

    return t, jac, second


def _outer_inner(kin) -> tuple[int, int]:
    """Columns of the outer and the inner joint in the rotary joint order."""
    ri = list(kin.rotary_index)
    return ri.index(kin.outer_joint), ri.index(kin.inner_joint)


def _axis_frame(kin, rot: np.ndarray):
    """t (m, 3), the Jacobian (m, 3, 2) and v_o = R_o v (m, 3) at rotary angles rot (m, 2), for the kernels."""
    o, i = _outer_inner(kin)
    q_o, _, t, col_o, col_i = kin.tool_axis_jacobian(rot[:, o], rot[:, i])
    jac = np.empty((rot.shape[0], 3, 2))
    jac[:, :, o], jac[:, :, i] = col_o, col_i
    v_o = qrotate(q_o, kin.axis_inner)
    return np.ascontiguousarray(t, dtype=float), jac, v_o


def _exact_axis_rates(q, q1, q2, rot, kin, second=True):
    """theta', theta'' of the exact-axis IK from q, q', q'' (unit curve) and theta = IK(q): the tool axis
    t has t' = omega x t and t'' = omega' x t + omega x t' (omega = 2 q' q*, omega' = 2 q'' q*, the
    vector parts), and J theta' = t', J theta'' = t'' - H(theta', theta') (``_axis_derivatives``) are solved
    in the damped least squares sense (``_damped_solve``), in one compiled pass (``_axis_rates``).  Without
    ``second`` theta'' is nan."""
    t, jac, v_o = _axis_frame(kin, rot)
    o, i = _outer_inner(kin)
    damping = max(np.sin(float(getattr(kin, "pole_rad", 0.0))) ** 2, 1e-14)
    m = t.shape[0]
    rot1, rot2 = np.empty((m, 2)), np.empty((m, 2))
    _axis_rates(*(np.ascontiguousarray(a, dtype=float) for a in (q, q1, q2)), t, jac, kin.axis_outer, v_o, o, i,
                damping, bool(second), rot1, rot2)
    return rot1, rot2


@inline_kernel
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@inline_kernel
def _axis_second(u, jac, v_o, n, o, i, ro, ri):
    """H(r, r) of ``_axis_derivatives`` at row n for the rates (ro, ri) of the outer and the inner joint."""
    co0, co1, co2 = jac[n, 0, o], jac[n, 1, o], jac[n, 2, o]
    ci0, ci1, ci2 = jac[n, 0, i], jac[n, 1, i], jac[n, 2, i]
    a0, a1, a2 = _cross(u[0], u[1], u[2], co0, co1, co2)
    b0, b1, b2 = _cross(u[0], u[1], u[2], ci0, ci1, ci2)
    c0, c1, c2 = _cross(v_o[n, 0], v_o[n, 1], v_o[n, 2], ci0, ci1, ci2)
    hoo, hoi, hii = ro * ro, 2.0 * ro * ri, ri * ri
    return hoo * a0 + hoi * b0 + hii * c0, hoo * a1 + hoi * b1 + hii * c1, hoo * a2 + hoi * b2 + hii * c2


@kernel
def _second_rows(u, jac, v_o, r, o, i, out):
    for n in range(out.shape[0]):
        out[n, 0], out[n, 1], out[n, 2] = _axis_second(u, jac, v_o, n, o, i, r[n, o], r[n, i])


@inline_kernel
def _damped_solve(jac, n, r0, r1, r2, damping):
    """Damped least-squares theta of J theta = r for the 3x2 J = jac[n]: (J^T J + damping I) theta = J^T r,
    the 2x2 normal equations by Gaussian elimination with partial pivoting (as LAPACK's gesv).

    At the pole the outer column of J vanishes and the exact rate is unbounded; the inverse
    kinematics interpolates the outer angle across its pole zone instead.  The damping (the square
    of sin(pole_rad)) keeps the rates finite there, of the order of the interpolated ones; outside the
    zone it changes them by less than a factor 2 near its edge and not at all farther away (the time
    law's measured check catches the difference).
    """
    a00 = jac[n, 0, 0] * jac[n, 0, 0] + jac[n, 1, 0] * jac[n, 1, 0] + jac[n, 2, 0] * jac[n, 2, 0] + damping
    a01 = jac[n, 0, 0] * jac[n, 0, 1] + jac[n, 1, 0] * jac[n, 1, 1] + jac[n, 2, 0] * jac[n, 2, 1]
    a11 = jac[n, 0, 1] * jac[n, 0, 1] + jac[n, 1, 1] * jac[n, 1, 1] + jac[n, 2, 1] * jac[n, 2, 1] + damping
    b0 = jac[n, 0, 0] * r0 + jac[n, 1, 0] * r1 + jac[n, 2, 0] * r2
    b1 = jac[n, 0, 1] * r0 + jac[n, 1, 1] * r1 + jac[n, 2, 1] * r2
    if abs(a01) > abs(a00):             # pivot on the second row: [a01 a11; a00 a01] x = [b1; b0]
        f = a00 / a01
        x1 = (b0 - f * b1) / (a01 - f * a11)
        return (b1 - a11 * x1) / a01, x1
    f = a01 / a00
    x1 = (b1 - f * b0) / (a11 - f * a01)
    return (b0 - a01 * x1) / a00, x1


@inline_kernel
def _omega(q, p, n):
    """Vector part of 2 p q* at row n (q* = (-x, -y, -z, w)): the angular velocity of q for p = q'."""
    cx, cy, cz, cw = -q[n, 0], -q[n, 1], -q[n, 2], q[n, 3]
    px, py, pz, pw = p[n, 0], p[n, 1], p[n, 2], p[n, 3]
    return (2.0 * (pw * cx + px * cw + py * cz - pz * cy), 2.0 * (pw * cy - px * cz + py * cw + pz * cx),
            2.0 * (pw * cz + px * cy - py * cx + pz * cw))


@kernel
def _axis_rates(q, q1, q2, t, jac, u, v_o, o, i, damping, second, rot1, rot2):
    for n in range(q.shape[0]):
        wx, wy, wz = _omega(q, q1, n)
        tx, ty, tz = t[n, 0], t[n, 1], t[n, 2]
        t1x, t1y, t1z = _cross(wx, wy, wz, tx, ty, tz)
        rot1[n, 0], rot1[n, 1] = _damped_solve(jac, n, t1x, t1y, t1z, damping)
        if not second:
            rot2[n, 0], rot2[n, 1] = np.nan, np.nan
            continue
        vx, vy, vz = _omega(q, q2, n)
        a0, a1, a2 = _cross(vx, vy, vz, tx, ty, tz)
        b0, b1, b2 = _cross(wx, wy, wz, t1x, t1y, t1z)
        h0, h1, h2 = _axis_second(u, jac, v_o, n, o, i, rot1[n, o], rot1[n, i])
        rot2[n, 0], rot2[n, 1] = _damped_solve(jac, n, a0 + b0 - h0, a1 + b1 - h1, a2 + b2 - h2, damping)


def inverse_by_option(ik: str, kinematics, tip, quat, seed, interpolator: str) -> np.ndarray:
    """Joints for tool tips and orientations by the inverse kinematics an interpolator's ``ik`` option names:
    ``exact`` (the machine's, exact tool axis) or ``projected`` (Eqs. 3.12-3.13, thesis head only)."""
    if ik == "exact":
        return kinematics.inverse(tip, quat, seed)
    inverse_projected = getattr(kinematics, "inverse_projected", None)
    if inverse_projected is None:
        raise MotionError(f"{interpolator} option ik: projected is the dissertation's Eqs. 3.12-3.13 for the head "
                          f"of Eq. 3.7 (machine kinematics type thesis_head); this machine has no such inverse")
    return inverse_projected(tip, quat, seed)


def rotary_rates_by_option(ik: str, q, q1, q2, rot, kinematics, second: bool = True):
    """theta', theta'' of the rotary joints along a unit orientation curve (q, q', q'') for the ``ik`` option:
    ``projected`` in closed form from Eqs. 3.12-3.13, ``exact`` from the tool axis (``_exact_axis_rates``)."""
    if ik == "projected":
        return _projected_rates(q, q1, q2, kinematics)
    return _exact_axis_rates(q, q1, q2, rot, kinematics, second)


def _atan2_rates(y, x, y1, x1, y2, x2):
    r2 = x * x + y * y
    num = x * y1 - y * x1
    d1 = num / r2
    d2 = ((x * y2 - y * x2) * r2 - num * 2.0 * (x * x1 + y * y1)) / (r2 * r2)
    return d1, d2


def _projected_rates(q, q1, q2, kin):
    """A', C', A'', C'' of Eqs. 3.12-3.13 (A = atan2(z, w) - atan2(y, x), C = atan2(z, w) + atan2(y, x))."""
    s1, s2 = _atan2_rates(q[:, 2], q[:, 3], q1[:, 2], q1[:, 3], q2[:, 2], q2[:, 3])
    d1, d2 = _atan2_rates(q[:, 1], q[:, 0], q1[:, 1], q1[:, 0], q2[:, 1], q2[:, 0])
    ri = list(np.asarray(kin.rotary_index))
    rot1 = np.empty((q.shape[0], len(ri)))
    rot2 = np.empty_like(rot1)
    a_col, c_col = ri.index(kin.inner_joint), ri.index(kin.outer_joint)
    rot1[:, a_col], rot2[:, a_col] = s1 - d1, s2 - d2
    rot1[:, c_col], rot2[:, c_col] = s1 + d1, s2 + d2
    return rot1, rot2


def _directional_jets(fn, x, y, x1, y1, x2, y2, second=True):
    """First and second u-derivatives of fn(x(u), y(u)) from the jets of x and y, by directional differences:
    with h = _CURV_STEP / max(|y'| + 0.01 |x'|, 1e-12) (g the same of x'', y''), d1 = (f(+h) - f(-h)) / 2h and
    d2 = (f(+h) - 2 f(0) + f(-h)) / h^2 + (f(+g) - f(-g)) / 2g, f(+-h) = fn(x +- h x', y +- h y').  fn works
    row by row and is called once on all the stencil's rows stacked (``_stencil``, ``_stencil_jets``); without
    ``second`` only the two of d1 (d2 is nan)."""
    x, y, x1, y1, x2, y2 = (np.ascontiguousarray(a, dtype=float) for a in (x, y, x1, y1, x2, y2))
    m = x.shape[0]
    rows = 5 if second else 2
    xs, ys = np.empty((rows * m, x.shape[1])), np.empty((rows * m, y.shape[1]))
    h, g = np.empty(m), np.empty(m)
    _stencil(x, y, x1, y1, x2, y2, xs, ys, h, g)
    f = np.ascontiguousarray(fn(xs, ys), dtype=float)
    d1, d2 = np.empty((m, f.shape[1])), np.empty((m, f.shape[1]))
    _stencil_jets(f, h, g, d1, d2)
    return d1, d2


@inline_kernel
def _step(a, b, n):
    """_CURV_STEP / max(|a[n]| + 0.01 |b[n]|, 1e-12) (nan stays nan, as np.maximum)."""
    sa, sb = 0.0, 0.0
    for d in range(a.shape[1]):
        sa += a[n, d] * a[n, d]
    for d in range(b.shape[1]):
        sb += b[n, d] * b[n, d]
    scale = np.sqrt(sa) + np.sqrt(sb) * 1e-2
    if scale < 1e-12:
        scale = 1e-12
    return _CURV_STEP / scale


@kernel
def _stencil(x, y, x1, y1, x2, y2, xs, ys, h, g):
    """Rows of fn's arguments: +h, -h (and with five blocks of rows: 0, +g, -g) along (x', y') and (x'', y'')."""
    m = x.shape[0]
    second = xs.shape[0] > 2 * m
    for n in range(m):
        h[n] = _step(y1, x1, n)
        g[n] = _step(y2, x2, n) if second else np.nan
        _stencil_rows(x, x1, x2, n, h[n], g[n], second, xs)
        _stencil_rows(y, y1, y2, n, h[n], g[n], second, ys)


@inline_kernel
def _stencil_rows(a, a1, a2, n, h, g, second, rows):
    m = a.shape[0]
    for d in range(a.shape[1]):
        rows[n, d] = a[n, d] + h * a1[n, d]
        rows[m + n, d] = a[n, d] - h * a1[n, d]
        if second:
            rows[2 * m + n, d] = a[n, d]
            rows[3 * m + n, d] = a[n, d] + g * a2[n, d]
            rows[4 * m + n, d] = a[n, d] - g * a2[n, d]


@kernel
def _stencil_jets(f, h, g, d1, d2):
    m = h.size
    second = f.shape[0] > 2 * m
    for n in range(m):
        for c in range(f.shape[1]):
            plus, minus = f[n, c], f[m + n, c]
            d1[n, c] = (plus - minus) / (2.0 * h[n])
            if second:
                d2[n, c] = ((plus - 2.0 * f[2 * m + n, c] + minus) / (h[n] * h[n])
                            + (f[3 * m + n, c] - f[4 * m + n, c]) / (2.0 * g[n]))
            else:
                d2[n, c] = np.nan
