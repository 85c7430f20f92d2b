"""ISO A/C fork head: C about the machine Z axis carried by the ram, A about X carried by C, tool along +Z at A = 0.

Tool frame relative to the workpiece: Q = Rz(C) Rx(A); tool axis (sin A sin C, -sin A cos C, cos A).  A = 0 is
the vertical tool and the pole of C.  The axes meet at the pivot point, positioned by the linear joints; the
tip is ``pivot_mm + tool_length_mm`` below it along the tool axis.  A ``head`` (see ``head.py``) whose axes,
tool direction and fixed rotation default to the ISO ones; every key of ``head`` may be given.

YAML (``kinematics:`` section)::

    type: ac_head
    pivot_mm: 150                      # required
    # head_axes: [{joint: c, direction: [0, 0, 1]}, {joint: a, direction: [1, 0, 0]}]   (default)
    # tool_direction: [0, 0, 1]                                                          (default)
"""

from __future__ import annotations

from .base import JointSpec
from .head import SpindleHead, build, read_head

ISO_AXES = (("c", (0.0, 0.0, 1.0)), ("a", (1.0, 0.0, 0.0)))


class AcHead(SpindleHead):
    type_name = "ac_head"


def load_kinematics(section, spec: JointSpec) -> AcHead:
    """Build from the machine YAML's ``kinematics`` section (``type: ac_head``)."""
    return build(AcHead, section, spec, read_head(section, spec, "ac_head", default_axes=ISO_AXES,
                                                   default_tool=[0.0, 0.0, 1.0]))
