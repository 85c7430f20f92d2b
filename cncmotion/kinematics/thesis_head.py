"""The positioning head of the dissertation's Eq. 3.7: D(A, C) = Rz(C) Rx(90 deg) Rz(A).

Chain: C about the fixed Z axis, a fixed quarter turn about x, then A about the moving z axis (Fig. 3.1).
Multiplied out in Hamilton's product (DESIGN.md trap 1), the unit quaternion in this package's scalar-last
order is

    D = (sqrt 2 / 2) (cos((C - A)/2), sin((C - A)/2), sin((C + A)/2), cos((C + A)/2))      (x, y, z, w)

so the printed (D1, D2, D3, D4) of Eq. 3.7 is (w, x, y, z), and Eqs. 3.8, 3.12, 3.13 read the same way.
The dissertation leaves the tool direction in the moving frame implicit (trap 3); the YAML must state it.
With the tool along the moving y axis the tool axis is (-sin A cos C, -sin A sin C, cos A): A = 0 is the
vertical tool and the pole of C.

Two inverses:

* ``inverse`` (shared with every machine): exact for the tool axis, branch continuous, pole handled.
* ``inverse_projected``: the dissertation's Eqs. 3.12-3.13 in atan2 form (trap 2), which maps any quaternion
  to (A, C) by projecting it onto the constraint manifold (3.8).  For a quaternion off the manifold (an
  interpolated one, trap 4) the tool axis it gives differs from the quaternion's: ``tool_axis_deviation``
  measures by how much.

YAML (``kinematics:`` section)::

    type: thesis_head
    tool_direction: [0, 1, 0]          # required (trap 3)
    pivot_mm: 100                      # required
    c_joint: c                         # default
    a_joint: a                         # default
"""

from __future__ import annotations

import numpy as np

from ..errors import KinematicsError
from .base import JointSpec, wrap_angle
from .common import check_five_axis, read_pole
from .head import SpindleHead

SQRT_HALF = np.sqrt(0.5)
RX90 = np.array([SQRT_HALF, 0.0, 0.0, SQRT_HALF])
Z_AXIS = np.array([0.0, 0.0, 1.0])


def eq37_quat(a_rad, c_rad) -> np.ndarray:
    """Eq. 3.7 in closed form, scalar last: (D2, D3, D4, D1) sqrt(2)/2 (the printed vector is (w, x, y, z))."""
    a = np.asarray(a_rad, dtype=float)
    c = np.asarray(c_rad, dtype=float)
    s, d = 0.5 * (c + a), 0.5 * (c - a)
    return SQRT_HALF * np.stack((np.cos(d), np.sin(d), np.sin(s), np.cos(s)), axis=-1)


def eq312_313(quat) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 3.12-3.13 with atan2 (trap 2), (D1, D2, D3, D4) = (w, x, y, z): wrapped (A, C) in rad."""
    q = np.asarray(quat, dtype=float)
    d1, d2, d3, d4 = q[..., 3], q[..., 0], q[..., 1], q[..., 2]
    half_sum = np.arctan2(d4, d1)
    half_diff = np.arctan2(d3, d2)
    return half_sum - half_diff, half_sum + half_diff


class ThesisHead(SpindleHead):
    """Eq. 3.7 head with an explicit tool direction."""

    type_name = "thesis_head"

    def __init__(self, spec: JointSpec, c_joint: int, a_joint: int, tool_direction, pivot_mm: float,
                 tool_length_mm: float = 0.0, pole_rad: float = 0.0):
        super().__init__(spec, first_joint=c_joint, first_dir=Z_AXIS, second_joint=a_joint, second_dir=Z_AXIS,
                         fixed_rotation=RX90, tool_direction=tool_direction, pivot_mm=pivot_mm,
                         tool_length_mm=tool_length_mm, pole_rad=pole_rad)

    def orientation(self, theta_outer, theta_inner):
        return eq37_quat(theta_inner, theta_outer)

    def inverse_projected(self, tip_mm, quat, seed) -> np.ndarray:
        """Joints (n, nj) by the dissertation's IK (Eqs. 3.12-3.13, atan2), A and C unwrapped from ``seed``.

        The linear joints put the tool tip at ``tip_mm`` for the projected angles.
        """
        tip_mm = np.atleast_2d(np.asarray(tip_mm, dtype=float))
        quat = np.atleast_2d(np.asarray(quat, dtype=float))
        seed = np.asarray(seed, dtype=float).reshape(-1)
        if tip_mm.shape[0] != quat.shape[0] or seed.shape != (self.n_joints,):
            raise KinematicsError(f"inverse_projected needs tips (n, 3), quaternions (n, 4) and a seed of "
                                  f"{self.n_joints} values; got {tip_mm.shape}, {quat.shape}, {seed.shape}")
        a, c = eq312_313(quat)
        angles = {self.inner_joint: a, self.outer_joint: c}
        rotary = np.empty((quat.shape[0], len(self.rotary_index)))
        for col, joint in enumerate(self.rotary_index):
            raw = angles[joint]
            steps = wrap_angle(np.diff(np.concatenate(([seed[joint]], raw))))
            rotary[:, col] = seed[joint] + np.cumsum(steps)
        return self.inverse_tcp(tip_mm, rotary)


def load_kinematics(section, spec: JointSpec) -> ThesisHead:
    """Build from the machine YAML's ``kinematics`` section (``type: thesis_head``)."""
    check_five_axis(section, spec, "thesis_head")
    joints = {}
    for key, default in (("c_joint", "c"), ("a_joint", "a")):
        name = section.string(key, default)
        if name not in spec.names or not spec.rotary[spec.names.index(name)]:
            rot = [n for n, r in zip(spec.names, spec.rotary) if r]
            raise section.error(key, f"must name one of the rotary joints {', '.join(rot)} (got '{name}')")
        joints[key] = spec.names.index(name)
    if joints["c_joint"] == joints["a_joint"]:
        raise section.error("a_joint", "must differ from c_joint")
    tool = section.vector("tool_direction", unit=True)
    pivot = section.number("pivot_mm", min_value=0.0)
    tool_length = section.number("tool_length_mm", 0.0)
    pole = read_pole(section)
    section.finish()
    return ThesisHead(spec, joints["c_joint"], joints["a_joint"], tool, pivot, tool_length, pole)
