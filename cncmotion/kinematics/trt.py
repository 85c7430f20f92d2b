"""Table-rotary-tilting machines (LinuxCNC ``xyzac-trt-kins``, ``xyzbc-trt-kins``): both rotary axes carry the part.

Chain from the machine base: the first table axis (the tilt, A or B) is mounted on the base, the second (the
rotary table, C) rides on it and carries the workpiece.  The spindle does not rotate: the tool points along
``tool_direction`` of the machine frame (+Z).  The linear joints give the spindle's gauge point in the machine
frame; the tool tip is ``tool_length_mm`` below it along the tool direction (LinuxCNC's ``tool-offset`` pin).

With the workpiece pose W = R(d1, theta1) R(d2, theta2) (axis directions d1, d2 of the YAML, right-hand positive,
d2 as seen at theta1 = 0) and axis points p1, p2 (machine frame, at zero angles), a machine point m and the
workpiece point w that sits there are related by

    w = p2 + R(d2, -theta2) (p1 - p2 + R(d1, -theta1) (m - p1))

which, for d1 = X, d2 = Z, p2 = (xr, yr, zr) and p1 = p2 + (0, y_offset, z_offset), is term for term the
``xyzacKinematicsForward`` of LinuxCNC's ``trtfuncs.c`` (and, for d1 = Y, p1 = p2 + (x_offset, 0, z_offset), its
``xyzbcKinematicsForward``), with LinuxCNC's world point minus the tool offset along Z: the tool tip that a
program names under G43 with that tool's length.  The linear joints of a tip (``inverse_tcp``) invert it,
m = p1 + R(d1, theta1) (R(d2, theta2) (w - p2) - (p1 - p2)) (plus the tool length along the tool direction),
one compiled loop over the samples (``_tcp_kernel``).

YAML (``kinematics:`` section)::

    type: trt
    table_axes:                       # base first, then the axis that carries the part
      - {joint: a, direction: [1, 0, 0], point_mm: [0, 20, 10]}
      - {joint: c, direction: [0, 0, 1], point_mm: [0, 0, 0]}
    tool_direction: [0, 0, 1]         # default
    tool_length_mm: 0                 # default
    pole_deg: 0.02                    # default
"""

from __future__ import annotations

import numpy as np

from ..errors import KinematicsError
from ..geometry.quat import qaxis_angle1, qmul, qrotate, qrotate1
from ..jit import kernel
from .base import JointSpec, Kinematics, rotation_quat
from .common import check_five_axis, read_pole, read_rotary_axis


@kernel
def _tcp_kernel(tip, rotary, ri, li, po, pi, par, joints):
    """``TableRotaryTilting._tcp_into``: joints (m, nj) from tips (m, 3) and rotary angles (m, 2) (outer at
    column po, inner at pi; joint columns ri, li).  par: u, v (the axes of Eq. (1), R(d2, -theta2) = R(u,
    theta_outer), R(d1, -theta1) = R(v, theta_inner)), p1, p2, p1 - p2, tool_length * tool_direction."""
    for i in range(tip.shape[0]):
        # invert w = p2 + R2 (p1 - p2 + R1 (m - p1)):  m = p1 + R1^-1 (R2^-1 (w - p2) - (p1 - p2))
        qx, qy, qz, qw = qaxis_angle1(par[0], par[1], par[2], rotary[i, po])
        bx, by, bz = qrotate1(-qx, -qy, -qz, qw, tip[i, 0] - par[9], tip[i, 1] - par[10], tip[i, 2] - par[11])
        qx, qy, qz, qw = qaxis_angle1(par[3], par[4], par[5], rotary[i, pi])
        mx, my, mz = qrotate1(-qx, -qy, -qz, qw, bx - par[12], by - par[13], bz - par[14])
        joints[i, li[0]] = par[6] + mx + par[15]
        joints[i, li[1]] = par[7] + my + par[16]
        joints[i, li[2]] = par[8] + mz + par[17]
        joints[i, ri[0]] = rotary[i, 0]
        joints[i, ri[1]] = rotary[i, 1]


class TableRotaryTilting(Kinematics):
    """Two rotary tables in series (tilt on the base, rotary on the tilt); fixed vertical spindle."""

    type_name = "trt"

    def __init__(self, spec: JointSpec, first_joint: int, first_dir, first_point, second_joint: int, second_dir,
                 second_point, tool_direction=(0.0, 0.0, 1.0), tool_length_mm: float = 0.0, pole_rad: float = 0.0):
        self.first_dir = np.asarray(first_dir, dtype=float)
        self.second_dir = np.asarray(second_dir, dtype=float)
        self.first_point = np.asarray(first_point, dtype=float)
        self.second_point = np.asarray(second_point, dtype=float)
        self.tool_length_mm = float(tool_length_mm)
        tool = np.asarray(tool_direction, dtype=float)
        # tool axis in the workpiece frame: R(d2, -theta2) R(d1, -theta1) tool  ->  Eq. (1) with
        # u = -d2 (outer = the rotary table), v = -d1 (inner = the tilt), e = tool.
        super().__init__(spec, outer_joint=second_joint, inner_joint=first_joint, axis_outer=-self.second_dir,
                         axis_inner=-self.first_dir, tool_zero=tool, tool_direction=tool, pole_rad=pole_rad)
        self._tcp_par = np.concatenate((self.axis_outer, self.axis_inner, self.first_point, self.second_point,
                                        self.first_point - self.second_point,
                                        self.tool_length_mm * self.tool_direction))

    def _rotations(self, theta_outer, theta_inner):
        q_second = rotation_quat(self.axis_outer, theta_outer)   # R(d2, -theta2)
        q_first = rotation_quat(self.axis_inner, theta_inner)    # R(d1, -theta1)
        return q_second, q_first

    def orientation(self, theta_outer, theta_inner):
        q_second, q_first = self._rotations(theta_outer, theta_inner)
        return qmul(q_second, q_first)

    def tip_from_joints(self, linear, theta_outer, theta_inner):
        q_second, q_first = self._rotations(theta_outer, theta_inner)
        tip_machine = np.asarray(linear, dtype=float) - self.tool_length_mm * self.tool_direction
        inner = self.first_point - self.second_point + qrotate(q_first, tip_machine - self.first_point)
        return self.second_point + qrotate(q_second, inner)

    def _tcp_into(self, tip, rotary, joints):
        _tcp_kernel(tip, rotary, self._ri, self._li, self._po, self._pi, self._tcp_par, joints)


def load_kinematics(section, spec: JointSpec) -> TableRotaryTilting:
    """Build from the machine YAML's ``kinematics`` section (``type: trt``)."""
    check_five_axis(section, spec, "trt")
    axes = section.sections("table_axes")
    if len(axes) != 2:
        raise section.error("table_axes", f"must list exactly 2 table axes, base first (got {len(axes)})")
    first = read_rotary_axis(axes[0], spec, need_point=True)
    second = read_rotary_axis(axes[1], spec, need_point=True)
    if first[0] == second[0]:
        raise axes[1].error("joint", f"names the same joint as table_axes[0] ('{spec.names[first[0]]}')")
    tool = section.vector("tool_direction", [0.0, 0.0, 1.0], unit=True)
    tool_length = section.number("tool_length_mm", 0.0)
    pole = read_pole(section)
    section.finish()
    try:
        return TableRotaryTilting(spec, first[0], first[1], first[2], second[0], second[1], second[2],
                                  tool_direction=tool, tool_length_mm=tool_length, pole_rad=pole)
    except KinematicsError as exc:
        raise section.error("table_axes", str(exc)) from None
