"""Spindle heads with two rotary axes (fork heads): both rotary axes carry the tool, the part stays fixed.

Chain from the ram: the first head axis (C on an A/C head) is carried by the ram, an optional fixed rotation F
follows, then the second axis (A), then the spindle.  The tool frame relative to the workpiece (= machine)
frame is

    Q(theta1, theta2) = R(d1, theta1) F R(d2, theta2)

with d1 in the ram frame and d2 in the frame after F (right-hand positive).  The rotary axes meet at the
pivot point, which the linear joints position; the tool tip lies ``pivot_mm + tool_length_mm`` from it,
against the tool direction:  tip = P - (pivot_mm + tool_length_mm) Q tool_direction.  The linear joints of a
tip (``inverse_tcp``) are P = tip + (pivot_mm + tool_length_mm) Q tool_direction, one compiled loop over the
samples (``_tcp_kernel``, Q multiplied out as above, for every head type).

In the terms of ``base`` Eq. (1): u = d1, v = F d2, e = F tool_direction.

YAML (``kinematics:`` section, ``type: head``; ``ac_head`` and ``thesis_head`` are the same with defaults)::

    type: head
    head_axes:                         # ram first
      - {joint: c, direction: [0, 0, 1]}
      - {joint: a, direction: [1, 0, 0]}
    fixed_rotation: {axis: [1, 0, 0], angle_deg: 90}     # optional, between the two axes
    tool_direction: [0, 0, 1]          # tool frame; default
    pivot_mm: 150                      # required
    tool_length_mm: 0                  # default
    pole_deg: 0.02                     # default
"""

from __future__ import annotations

import numpy as np

from ..errors import KinematicsError
from ..geometry.quat import qaxis_angle1, qmul, qmul1, qrotate, qrotate1
from ..jit import kernel
from .base import JointSpec, Kinematics, rotation_quat
from .common import check_five_axis, read_fixed_rotation, read_pole, read_rotary_axis


@kernel
def _tcp_kernel(tip, rotary, ri, li, po, pi, par, joints):
    """``SpindleHead._tcp_into``: joints (m, nj) from tips (m, 3) and rotary angles (m, 2) (outer at column po,
    inner at pi; joint columns ri, li).  par: d1, d2, F (x, y, z, w), tool_direction, pivot_mm + tool_length_mm."""
    for i in range(tip.shape[0]):
        ax, ay, az, aw = qaxis_angle1(par[0], par[1], par[2], rotary[i, po])
        ax, ay, az, aw = qmul1(ax, ay, az, aw, par[6], par[7], par[8], par[9])
        bx, by, bz, bw = qaxis_angle1(par[3], par[4], par[5], rotary[i, pi])
        qx, qy, qz, qw = qmul1(ax, ay, az, aw, bx, by, bz, bw)
        tx, ty, tz = qrotate1(qx, qy, qz, qw, par[10], par[11], par[12])
        joints[i, li[0]] = tip[i, 0] + par[13] * tx
        joints[i, li[1]] = tip[i, 1] + par[13] * ty
        joints[i, li[2]] = tip[i, 2] + par[13] * tz
        joints[i, ri[0]] = rotary[i, 0]
        joints[i, ri[1]] = rotary[i, 1]


class SpindleHead(Kinematics):
    """Q = R(d1, theta1) F R(d2, theta2); tip = P - L Q tool_direction."""

    type_name = "head"

    def __init__(self, spec: JointSpec, first_joint: int, first_dir, second_joint: int, second_dir,
                 fixed_rotation=(0.0, 0.0, 0.0, 1.0), tool_direction=(0.0, 0.0, 1.0), pivot_mm: float = 0.0,
                 tool_length_mm: float = 0.0, pole_rad: float = 0.0):
        self.first_dir = np.asarray(first_dir, dtype=float)
        self.second_dir = np.asarray(second_dir, dtype=float)
        self.fixed_rotation = np.asarray(fixed_rotation, dtype=float)
        self.pivot_mm = float(pivot_mm)
        self.tool_length_mm = float(tool_length_mm)
        tool = np.asarray(tool_direction, dtype=float)
        super().__init__(spec, outer_joint=first_joint, inner_joint=second_joint, axis_outer=self.first_dir,
                         axis_inner=qrotate(self.fixed_rotation, self.second_dir),
                         tool_zero=qrotate(self.fixed_rotation, tool), tool_direction=tool, pole_rad=pole_rad)
        self._tcp_par = np.concatenate((self.first_dir, self.second_dir, self.fixed_rotation, self.tool_direction,
                                        [self.reach_mm]))

    @property
    def reach_mm(self) -> float:
        """Distance from the pivot point to the tool tip."""
        return self.pivot_mm + self.tool_length_mm

    def orientation(self, theta_outer, theta_inner):
        q1 = rotation_quat(self.first_dir, theta_outer)
        q2 = rotation_quat(self.second_dir, theta_inner)
        return qmul(qmul(q1, np.broadcast_to(self.fixed_rotation, q1.shape)), q2)

    def tip_from_joints(self, linear, theta_outer, theta_inner):
        axis = qrotate(self.orientation(theta_outer, theta_inner), self.tool_direction)
        return np.asarray(linear, dtype=float) - self.reach_mm * axis

    def _tcp_into(self, tip, rotary, joints):
        _tcp_kernel(tip, rotary, self._ri, self._li, self._po, self._pi, self._tcp_par, joints)


def read_head(section, spec: JointSpec, type_name: str, default_axes=None, default_tool=None):
    """The keys of a head section; ``default_axes`` ((joint, direction), (joint, direction)) where optional."""
    check_five_axis(section, spec, type_name)
    if default_axes is not None and not section.has("head_axes"):
        section.raw("head_axes", None)
        axes = []
        for i, (joint, direction) in enumerate(default_axes):
            if joint not in spec.names:
                raise section.error("head_axes", f"not given, and the default axis {i} names joint '{joint}', which "
                                    f"this machine does not have (joints {', '.join(spec.names)})")
            axes.append((spec.names.index(joint), np.asarray(direction, float), None))
    else:
        entries = section.sections("head_axes")
        if len(entries) != 2:
            raise section.error("head_axes", f"must list exactly 2 head axes, ram first (got {len(entries)})")
        axes = [read_rotary_axis(entry, spec, need_point=False) for entry in entries]
        if axes[0][0] == axes[1][0]:
            raise entries[1].error("joint", f"names the same joint as head_axes[0] ('{spec.names[axes[0][0]]}')")
    fixed = read_fixed_rotation(section, "fixed_rotation")
    if default_tool is None:
        tool = section.vector("tool_direction", unit=True)
    else:
        tool = section.vector("tool_direction", default_tool, unit=True)
    pivot = section.number("pivot_mm", min_value=0.0)
    tool_length = section.number("tool_length_mm", 0.0)
    pole = read_pole(section)
    section.finish()
    return dict(first_joint=axes[0][0], first_dir=axes[0][1], second_joint=axes[1][0], second_dir=axes[1][1],
                fixed_rotation=fixed, tool_direction=tool, pivot_mm=pivot, tool_length_mm=tool_length, pole_rad=pole)


def build(cls, section, spec: JointSpec, kwargs: dict):
    """Construct ``cls(spec, **kwargs)``, turning a geometric impossibility into a located machine error."""
    try:
        return cls(spec, **kwargs)
    except KinematicsError as exc:
        raise section.error("head_axes", str(exc)) from None


def load_kinematics(section, spec: JointSpec) -> SpindleHead:
    """Build from the machine YAML's ``kinematics`` section (``type: head``: every axis stated)."""
    return build(SpindleHead, section, spec, read_head(section, spec, "head", default_tool=[0.0, 0.0, 1.0]))
