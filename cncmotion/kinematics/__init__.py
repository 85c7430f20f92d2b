"""Machine kinematics, one module per machine type, chosen by the machine YAML's ``kinematics.type``.

Every module defines ``load_kinematics(section, spec) -> Kinematics`` (the hook Klipper's kinematics modules
end in) and a class implementing ``base.Kinematics``: ``forward``, ``tool_axis``, ``inverse``, ``inverse_tcp``.
Adding a machine type is one module and one line in ``KINEMATICS``.
"""

from __future__ import annotations

import importlib

from .base import InverseInfo, JointSpec, Kinematics

# type name in the YAML -> module defining load_kinematics
KINEMATICS = {
    "trt": "cncmotion.kinematics.trt",
    "head": "cncmotion.kinematics.head",
    "ac_head": "cncmotion.kinematics.ac_head",
    "thesis_head": "cncmotion.kinematics.thesis_head",
}


def load_kinematics(section, spec: JointSpec) -> Kinematics:
    """Build the kinematics the ``kinematics`` section names (validating its keys)."""
    type_name = section.string("type", choices=sorted(KINEMATICS))
    module = importlib.import_module(KINEMATICS[type_name])
    return module.load_kinematics(section, spec)


__all__ = ["KINEMATICS", "InverseInfo", "JointSpec", "Kinematics", "load_kinematics"]
