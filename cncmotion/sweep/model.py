"""The swept-surface data model: the cylinder, its features (face, top and bottom planes, circular edges), the
sampled surface, and the unit pose frames of a motion's positions (``cylinder.py`` computes the surface).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MotionError
from ..geometry.dualquat import dq_from_pose, dq_normalize, dq_to_pose
from ..geometry.quat import qto_matrix
from .motion import DiscreteMotion


FEATURES = ("cylinder", "top", "bottom", "top_edge", "bottom_edge")
FEATURE_CODES = {name: i for i, name in enumerate(FEATURES)}
# colours of the dissertation's Fig. 4.5 (yellow face, green top plane, red circular edge) + the bottom ones
FEATURE_RGB = {
    "cylinder": (230, 200, 40),
    "top": (40, 170, 60),
    "bottom": (40, 110, 200),
    "top_edge": (210, 40, 40),
    "bottom_edge": (150, 60, 170),
}


@dataclass(frozen=True)
class Cylinder:
    """A finite cylindrical cutter: radius and height (mm), pose point on the axis at height ``ref`` from the bottom."""

    radius: float
    height: float
    ref: float = 0.0

    def __post_init__(self):
        for name in ("radius", "height"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise MotionError(f"cylinder {name} must be a positive number (got {v!r})")
        if not np.isfinite(self.ref):
            raise MotionError(f"cylinder reference offset must be finite (got {self.ref!r})")

    def frame_dq(self, tool_axis_local=(0.0, 0.0, 1.0)) -> np.ndarray:
        """Dual quaternion (8,) of the cylinder frame in the tool frame of the key poses.

        ``tool_axis_local`` is the tool direction (tip towards spindle) in the tool frame; the cylinder
        axis is put along it and the pose point (the tool frame origin) at height ``ref`` on the axis.
        Right-multiplying the key poses by it does not change the motion (the 4-point scheme is linear).
        """
        a = np.asarray(tool_axis_local, dtype=float)
        a = a / np.linalg.norm(a)
        z = np.array([0.0, 0.0, 1.0])
        c = float(np.dot(z, a))
        axis = np.cross(z, a)
        sn = np.linalg.norm(axis)
        if sn < 1e-12:
            q = np.array([0.0, 0.0, 0.0, 1.0]) if c > 0 else np.array([1.0, 0.0, 0.0, 0.0])
        else:
            ang = np.arctan2(sn, c)
            q = np.concatenate((axis / sn * np.sin(ang / 2), [np.cos(ang / 2)]))
        return dq_from_pose(q, -self.ref * a)


@dataclass
class Feature:
    """Samples of one contributing feature on a (position x sample) grid.

    points: (m, n, 3) workpiece-frame points; valid: (m, n) which samples belong to the swept surface;
    closed: the sample direction wraps around (angles); strips: the sample axis is this many equal strips
    that are not connected to each other (the two branches of the characteristic curve, the two grazing
    arcs of an edge); joins: (m - 1, strips) bool or None, whether each strip continues from one position to
    the next (False where an arc appears, vanishes or splits: the mesh does not bridge it); code: index in
    ``FEATURES``.
    """

    name: str
    points: np.ndarray
    valid: np.ndarray
    closed: bool
    strips: int = 1
    joins: np.ndarray | None = None

    @property
    def code(self) -> int:
        return FEATURE_CODES[self.name]


@dataclass
class SweptSurface:
    """The discrete swept surface: per feature, the points contributed at every position."""

    motion: DiscreteMotion
    cylinder: Cylinder
    features: dict = field(default_factory=dict)

    def point_set(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(points (N, 3), feature code (N,) uint8, position index (N,) int32) of all valid samples."""
        pts, codes, pos = [], [], []
        for f in self.features.values():
            idx = np.nonzero(f.valid)
            pts.append(f.points[idx])
            codes.append(np.full(idx[0].shape, f.code, dtype=np.uint8))
            pos.append(idx[0].astype(np.int32))
        if not pts:
            return np.zeros((0, 3)), np.zeros(0, np.uint8), np.zeros(0, np.int32)
        return np.concatenate(pts), np.concatenate(codes), np.concatenate(pos)

    def count(self) -> dict:
        """Number of valid samples per feature."""
        return {name: int(np.count_nonzero(f.valid)) for name, f in self.features.items()}


@dataclass(frozen=True)
class PoseFrames:
    """Unit pose of every position: dual quaternion q (m, 8), its rotation matrix rot (m, 3, 3) and translation t (m, 3)."""

    q: np.ndarray
    rot: np.ndarray
    t: np.ndarray

    @classmethod
    def of(cls, q: np.ndarray) -> "PoseFrames":
        qu = dq_normalize(q)
        r, t = dq_to_pose(qu)
        return cls(q=qu, rot=qto_matrix(r), t=t)

    def to_local(self, x: np.ndarray) -> np.ndarray:
        """World points (m, n, 3) -> cylinder frame."""
        return np.einsum("mji,mnj->mni", self.rot, x - self.t[:, None, :])

    def to_world(self, p: np.ndarray) -> np.ndarray:
        """Cylinder-frame points (m, n, 3) -> world."""
        return np.einsum("mij,mnj->mni", self.rot, p) + self.t[:, None, :]

    def plane_to_local(self, planes: np.ndarray) -> np.ndarray:
        """World planes (m, k, 4) -> the same planes in the cylinder frame."""
        n_loc = np.einsum("mji,mkj->mki", self.rot, planes[..., :3])
        d_loc = np.einsum("mkj,mj->mk", planes[..., :3], self.t) + planes[..., 3]
        return np.concatenate((n_loc, d_loc[..., None]), axis=-1)
