"""The one interface every interpolated motion implements, and the key poses they are built from.

A *run* is a stretch of consecutive programmed blocks that is interpolated as one motion (the pipeline
splits a program into runs at rapid/feed changes, dwells, stops, M-codes, TCP switches, feed-mode changes
and sharp corners).  Its key poses are the pose before the first block and the end pose of every block.

Every interpolator turns the key poses of one run into a ``Path``: a motion of the tool relative to the
workpiece over the path parameter u in [knots[0], knots[-1]], with ``path(knots[i])`` equal to key pose i
exactly.  Geometry only: the path parameter u carries no time (DESIGN.md trap 5); the time law chooses
u(t) afterwards.  Linear, biarc and subdivision share the time law, the sampler and the tests through it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class KeyPoses:
    """Key poses of one run, all arrays with the key index on axis 0 (n_keys >= 2).

    tip_mm:    (n, 3) tool-tip position in the workpiece frame, mm.
    quat:      (n, 4) unit tool orientation relative to the workpiece, scalar last, signs made
               consistent (dot of neighbours >= 0).
    joints:    (n, n_joints) machine joint values at the keys (mm for linear joints, rad for rotary),
               rotary joints as programmed (unwrapped, may be past +-2 pi).
    tcp:       True when program X Y Z are tool-tip coordinates (tool-centre-point control on).
    """

    tip_mm: np.ndarray
    quat: np.ndarray
    joints: np.ndarray
    tcp: bool = False
    extra: dict = field(default_factory=dict)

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


class Path(abc.ABC):
    """A C0 (linear) or C1 (biarc, subdivision) motion of the tool over u in [knots[0], knots[-1]].

    Subclasses set ``knots`` ((n_keys,), strictly increasing; the u of each key pose) and implement
    ``__call__``.  One u gives one point, an array of u gives arrays (leading axes = u's shape).
    """

    knots: np.ndarray

    @property
    def u_start(self) -> float:
        return float(self.knots[0])

    @property
    def u_end(self) -> float:
        return float(self.knots[-1])

    @abc.abstractmethod
    def __call__(self, u, order: int = 0) -> PathPoint:
        """Pose (order 0) or its derivative d^order/du^order (order 1, 2) at u."""

    def joints(self, u, kinematics, seed_joints: np.ndarray) -> np.ndarray:
        """Joint values (len(u), n_joints) realizing the path at the increasing parameters u.

        Default: the machine's inverse kinematics, exact for the tool axis, branch nearest
        ``seed_joints`` (the joints at the previous sample) and continuous along u.  The linear path
        overrides this, because a classic controller interpolates program axes, not poses.
        """
        point = self(np.asarray(u, dtype=float))
        return kinematics.inverse(point.tip_mm, point.quat, seed_joints)
