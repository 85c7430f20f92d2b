"""The contract between an interpolated path and the time law, and the key poses paths are built from.

A *run* is a stretch of consecutive programmed blocks that is interpolated as one motion (the motion-block
stage splits a program into runs at rapid/feed changes, dwells, stops, M-codes, TCP switches, feed-mode
changes and sharp corners).  Its key poses (``KeyPoses``) are the pose before the first block and the end
pose of every block.  Every interpolator turns the key poses of one run into a ``Path``; the time law
(``cncmotion.timelaw``) then chooses u(t), samples it and turns the samples into joints.  This module is the
whole of what the two sides may assume of each other.

What a ``Path`` is
------------------
* **Geometry.**  A motion of the tool relative to the workpiece over the path parameter u in
  [knots[0], knots[-1]]; ``knots`` (n_keys,) strictly increasing, ``path(knots[i])`` equal to key pose i
  exactly where the key's tolerance (``KeyPoses.tolerance_mm`` / ``_deg``) is 0, within it elsewhere (the linear
  path's G64 corner blends; a smooth path that left keys out within the tolerance, ``block_pieces.BlockPieces``;
  the run's ends always exactly).  Key interval i, [knots[i], knots[i+1]], is the path's *piece* i: programmed
  block i of the run.  u carries no time (DESIGN.md trap 5).
* **Derivative orders.**  ``path(u, order)`` for order 0 (poses), 1 and 2 (d/du, d2/du2 of the tool tip and of
  the unit quaternion curve), one u giving one point, an array of u arrays (leading axes = u's shape);
  ``orientation_at(u)`` the orientation alone (the time law's pole-zone test); ``dual_velocity(u)`` where
  ``provides_dual_velocity`` (the subdivision motion: ``convert --report``'s tool velocity).
* **Breaks.**  Where the evaluation loses smoothness inside a piece: ``curvature_breaks()`` where the second
  derivatives jump (a biarc's arc joints: the time law caps the speed there for the jerk of the jump) and
  ``quadrature_breaks()`` where a higher derivative jumps (a subdivision path's quintic spans: the time law
  puts grid points there and never integrates across one).  Both default to none (a path smooth inside every
  piece); the pieces' ends (the knots) are always breaks.
* **Joints.**  ``joints(u, kinematics, seed_joints)`` (increasing u): the machine joints that realize the path,
  continuous from ``seed_joints`` (the joints of the previous sample).  Default: the machine's inverse
  kinematics (exact tool axis); the linear path overrides it (a classic controller interpolates program axes,
  not poses), the smooth ones choose by their ``ik`` option.

What the time law asks of it
----------------------------
The feed of a block is a rate of its *feed measure* (LinuxCNC's rule, ``MEASURE_XYZ`` or ``MEASURE_ROTARY``
below: the X Y Z length in mm, the tool tip's under TCP, or else the rotary motion in degrees).  The time law
needs, per piece and local parameter w in [0, 1] (u = knots[p] + w (knots[p+1] - knots[p])), the measure's
speed and the joints with their derivatives.  A path
gives them in one of two ways, told by ``native_rates``:

* ``native_rates`` False (the default): the time law differentiates ``joints`` numerically and takes the tip
  speed from ``path(u, 1)``; nothing more is needed of the path.
* ``native_rates`` True: the path computes them itself, exactly and cheaply, through
  ``feed_speed(piece, w, measure)`` (|d measure/dw|, (m,)), ``piece_jets(piece, w)`` (J, dJ/dw, d2J/dw2, each
  (m, nj)) and ``joint_jets(u, seed_joints, second)`` (the same per unit u at increasing u; without ``second``
  the second derivatives are NaN).  A path whose pieces have constant speed (straight lines) may say so in
  ``constant_speed_pieces`` and give exact lengths in ``measure_lengths``; the defaults say "none" and "use
  quadrature".

The time law's guarantees rest on these: every key pose of tolerance 0 (a rest, a run's ends) is reached at
its knot exactly, the others within their tolerance (a G64 blend, a key left out), the derivatives are
those of the evaluated curve (not of another one within a tolerance), and joints at increasing u are
continuous (no branch jump) from the seed.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import MotionError

if TYPE_CHECKING:                                   # the kinematics stage, for the annotations only
    from ..kinematics.base import Kinematics


@dataclass(frozen=True)
class ProgramAxes:
    """A run's blocks in program axis space, as the linear interpolator (and LinuxCNC) moves them.

    program_pts (n, 6): x y z mm, a b c deg of the run's start and every block end.  Of the n - 1 blocks:
    motion (G0 0, G1 1, G2 2, G3 3), arc_center (n-1, 3) mm (NaN for lines), plane (17, 18, 19), arc_turns.
    joint_columns (nj,): the program column of each joint; rotary (nj,) bool: which joints are rotary.
    """

    program_pts: np.ndarray
    motion: np.ndarray
    arc_center: np.ndarray
    plane: np.ndarray
    arc_turns: np.ndarray
    joint_columns: np.ndarray
    rotary: np.ndarray

    @classmethod
    def of(cls, program_pts, motion, arc_center, plane, arc_turns, joint_columns, rotary) -> "ProgramAxes":
        """The arrays as the linear path reads them (dtypes fixed)."""
        return cls(np.asarray(program_pts, dtype=float), np.asarray(motion, dtype=np.int8),
                   np.asarray(arc_center, dtype=float), np.asarray(plane, dtype=np.int16),
                   np.asarray(arc_turns, dtype=np.int32), np.asarray(joint_columns, dtype=int),
                   np.asarray(rotary, dtype=bool))


@dataclass(frozen=True)
class KeyPoses:
    """Key poses of one run, all arrays with the key index on axis 0 (n_keys >= 2).

    tip_mm:     (n, 3) tool-tip position in the workpiece frame, mm.
    quat:       (n, 4) unit tool orientation relative to the workpiece, scalar last, signs made
                consistent (dot of neighbours >= 0).
    joints:     (n, n_joints) machine joint values at the keys (mm for linear joints, rad for rotary),
                rotary joints as programmed (unwrapped, may be past +-2 pi).
    tcp:        True when program X Y Z are tool-tip coordinates (tool-centre-point control on).
    kinematics: the machine's kinematics, or None (tests and pose-only callers): the smooth interpolators
                then work in pose space alone (no joint tangents, no grading by joints, no native rates).
    program:    the blocks in program axis space (``ProgramAxes``), or None: the linear interpolator then
                builds the pose-space polyline.
    tolerance_mm, tolerance_deg: (n,) how far the motion may leave the programmed path near each key, tool
                tip in mm and tool axis in deg (``blocks.segment.key_tolerances``: 0 at the run's ends and under
                G61), or None: the exact path everywhere (the seeds' interpolating constructions).
    block_tolerance_mm, block_tolerance_deg: (n - 1,) each block's own path tolerance (its G64 P, 0 under G61),
                or None: how far the motion between the block's keys may leave its chord and its great-circle
                axis arc (``linear``'s great-circle orientation, ``reduce``'s check of the smooth curve).
    block_feed_rate: (n - 1,) each block's programmed feed in its feed measure per second (G94: F / 60; G93: its
                chord times F / 60), or None: unknown (``linear_blend``'s lopsided corners then ignore it).
    """

    tip_mm: np.ndarray
    quat: np.ndarray
    joints: np.ndarray
    tcp: bool = False
    kinematics: "Kinematics | None" = None
    program: ProgramAxes | None = None
    tolerance_mm: np.ndarray | None = None
    tolerance_deg: np.ndarray | None = None
    block_tolerance_mm: np.ndarray | None = None
    block_tolerance_deg: np.ndarray | None = None
    block_feed_rate: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.tip_mm.shape[0])


@dataclass(frozen=True)
class PathPoint:
    """Values of a path at parameters u (leading axes = shape of u).

    ``tip_mm`` (..., 3) and ``quat`` (..., 4, unit) at order 0; at order k the k-th derivatives with
    respect to u of the same quantities (of the unit quaternion curve).
    """

    tip_mm: np.ndarray
    quat: np.ndarray


# Feed measures of a block (LinuxCNC's feed rule): length of the X Y Z motion, or the rotary motion in deg.
MEASURE_XYZ = 0
MEASURE_ROTARY = 1

_NO_BREAKS = np.zeros(0)


@dataclass(frozen=True)
class Option:
    """One key of an interpolator's option schema (its ``OPTIONS``): the default, the allowed values as text (what
    the ``-O`` help and the errors print) and what it means."""

    default: object
    allowed: str
    meaning: str


# Where the path tolerance forces a smooth interpolator's curve onto the programmed chords (``interpolate.reduce``:
# its check had to insert keys on them), the run takes the chord geometry with G2 corner blends (``chords``) or the
# curve through the inserted keys (``keys``).  One key of both smooth interpolators' schemas.
BAND_FORCED_CHOICES = ("chords", "keys")
BAND_FORCED = Option("chords", " | ".join(BAND_FORCED_CHOICES),
                     "where the tolerance band forces the curve onto the programmed chords (keys inserted on them): "
                     "chords: the run's chords with G2 corner blends (linear's path); keys: the curve through them")


class ValidatedOptions(dict):
    """An interpolator's options as its ``validate_options`` returned them (defaults filled, values checked),
    marked with the interpolator's name: its builder takes them as they are instead of checking them again for
    every run (``interpolate.validate_interpolator_options``)."""

    def __init__(self, interpolator: str, options: dict):
        super().__init__(options)
        self.interpolator = interpolator


def merged_over_defaults(interpolator: str, options: dict | None, defaults: dict) -> tuple[dict, dict]:
    """(the options as given, copied; them merged over ``defaults``), refusing a key ``defaults`` lacks
    (``MotionError`` naming the allowed keys)."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(defaults))
    if unknown:
        raise MotionError(f"unknown {interpolator} option {', '.join(unknown)}; allowed: {', '.join(defaults)}")
    return options, {**defaults, **options}


def check_choices(interpolator: str, merged: dict, choices: dict) -> None:
    """Refuse a value of a word-valued option that is not among its ``choices[key]`` (``MotionError``)."""
    for key, allowed in choices.items():
        if merged[key] not in allowed:
            raise MotionError(f"{interpolator} option {key} must be one of {', '.join(allowed)} (got {merged[key]!r})")


def checked_options(options, interpolator: str, validate) -> dict:
    """A builder's options: a copy of ``options`` if they are this interpolator's ``ValidatedOptions``, else
    ``validate(options)`` (a plain dict from a test or a script)."""
    if isinstance(options, ValidatedOptions) and options.interpolator == interpolator:
        return dict(options)
    return validate(options)


def in_increasing_order(u: np.ndarray, evaluate) -> tuple:
    """``evaluate(u)`` (a tuple of arrays, rows per u) for parameters taken in increasing order, as the inverse
    kinematics must take them (continuous from a seed), returned in the order of ``u``."""
    order = None if np.all(u[1:] >= u[:-1]) else np.argsort(u, kind="stable")   # (nan: not increasing)
    out = evaluate(u if order is None else u[order])
    if order is None:
        return out
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    return tuple(a[inverse] for a in out)


def jets_per_local_parameter(joint_jets, key_joints, piece, u, k):
    """``piece_jets`` of a native path from its ``joint_jets``: J, dJ/dw, d2J/dw2 at u = knot + w k on key intervals
    ``piece``, seeded from the key joints of the first piece (empty arrays for no parameter)."""
    if not u.size:
        nj = key_joints.shape[1]
        return np.zeros((0, nj)), np.zeros((0, nj)), np.zeros((0, nj))
    j0, j1, j2 = joint_jets(u, key_joints[piece[0]])
    return j0, j1 * k[:, None], j2 * (k * k)[:, None]


def flat_parameters(u) -> np.ndarray:
    """Parameters as the contiguous float64 vector every path kernel takes (one compiled signature)."""
    return np.ascontiguousarray(np.asarray(u, dtype=float).reshape(-1))


class Path(abc.ABC):
    """A C0 (linear) or C1 (biarc, subdivision) motion of the tool over u in [knots[0], knots[-1]]: the contract
    of the module docstring.  Subclasses set ``knots`` and implement ``__call__``; the rest has defaults."""

    knots: np.ndarray

    @property
    def u_start(self) -> float:
        return float(self.knots[0])

    @property
    def u_end(self) -> float:
        return float(self.knots[-1])

    # -- geometry ------------------------------------------------------------------------------------
    @abc.abstractmethod
    def __call__(self, u, order: int = 0) -> PathPoint:
        """Pose (order 0) or its derivative d^order/du^order (order 1, 2) at u."""

    def orientation_at(self, u) -> np.ndarray:
        """The unit orientation (..., 4) at u alone (``path(u).quat``; a path may do it more cheaply)."""
        return self(u).quat

    def curvature_breaks(self) -> np.ndarray:
        """Parameters strictly inside pieces where the second derivatives jump (sorted); none by default."""
        return _NO_BREAKS

    def quadrature_breaks(self) -> np.ndarray:
        """Parameters strictly inside pieces where a higher derivative jumps (sorted); none by default."""
        return _NO_BREAKS

    # -- joints ----------------------------------------------------------------------------------------
    def joints(self, u, kinematics: "Kinematics", seed_joints: np.ndarray) -> np.ndarray:
        """Joint values (len(u), n_joints) realizing the path at the increasing parameters u.

        Default: the machine's inverse kinematics, exact for the tool axis, branch nearest
        ``seed_joints`` (the joints at the previous sample) and continuous along u.
        """
        point = self(np.asarray(u, dtype=float))
        return kinematics.inverse(point.tip_mm, point.quat, seed_joints)

    # -- the time law's native route (module docstring) ---------------------------------------------------
    @property
    def native_rates(self) -> bool:
        """True when the path gives ``feed_speed``, ``piece_jets`` and ``joint_jets`` itself."""
        return False

    def feed_speed(self, piece, w, measure) -> np.ndarray:
        """|d(feed measure)/dw| (m,) on pieces ``piece`` at local w for the measures ``measure`` (m,)."""
        raise NotImplementedError(f"{type(self).__name__} has no native feed speed (native_rates is False)")

    def piece_jets(self, piece, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joints J and dJ/dw, d2J/dw2 (each (m, nj)) on pieces ``piece`` at local w."""
        raise NotImplementedError(f"{type(self).__name__} has no native joint jets (native_rates is False)")

    def joint_jets(self, u, seed_joints: np.ndarray, second: bool = True):
        """Joints (m, nj) at u and their first and second u-derivatives (NaN without ``second``)."""
        raise NotImplementedError(f"{type(self).__name__} has no native joint jets (native_rates is False)")

    # -- what a report may ask ------------------------------------------------------------------------
    @property
    def provides_dual_velocity(self) -> bool:
        """True when ``dual_velocity(u)`` gives the motion's (omega, v0) per unit u (Appendix A)."""
        return False

    def dual_velocity(self, u) -> tuple[np.ndarray, np.ndarray]:
        """(omega (..., 3) rad/u, v0 (..., 3) mm/u) at u, world frame, where ``provides_dual_velocity``."""
        raise NotImplementedError(f"{type(self).__name__} has no dual velocity")

    def constant_speed_pieces(self, measure) -> tuple[np.ndarray, np.ndarray]:
        """(mask, speed) per piece: pieces of constant |d measure/du| and that speed; none by default."""
        n = self.knots.shape[0] - 1
        return np.zeros(n, dtype=bool), np.zeros(n)

    def measure_lengths(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Exact (X Y Z length mm, rotary length deg) of every piece, or None: the time law integrates."""
        return None
