"""Small readers shared by the kinematics modules' ``load_kinematics`` hooks (YAML -> validated values)."""

from __future__ import annotations

import math

import numpy as np

from .base import JointSpec

DEFAULT_POLE_DEG = 0.02


def read_rotary_axis(section, spec: JointSpec, need_point: bool):
    """One rotary axis entry ``{joint, direction, point_mm}`` -> (joint index, unit direction, point).

    ``point_mm`` (a point on the axis line at zero angles, machine frame) is read only where ``need_point``.
    """
    name = section.string("joint")
    if name not in spec.names:
        raise section.error("joint", f"must name one of the joints {', '.join(spec.names)} (got '{name}')")
    index = spec.names.index(name)
    if not spec.rotary[index]:
        raise section.error("joint", f"joint '{name}' is linear; a rotary axis needs a rotary joint")
    direction = np.array(section.vector("direction", unit=True))
    point = np.array(section.vector("point_mm")) if need_point else None
    section.finish()
    return index, direction, point


def read_pole(section) -> float:
    """``pole_deg``: radius of the zone around the singular orientation, returned in rad."""
    return math.radians(section.number("pole_deg", DEFAULT_POLE_DEG, min_value=0.0, max_value=10.0))


def read_fixed_rotation(section, key: str):
    """``{axis: [x, y, z], angle_deg: a}`` -> unit quaternion (4,), identity when the key is absent."""
    if not section.has(key):
        section.raw(key, None)
        return np.array([0.0, 0.0, 0.0, 1.0])
    sub = section.section(key)
    axis = np.array(sub.vector("axis", unit=True))
    angle = math.radians(sub.number("angle_deg"))
    sub.finish()
    return np.concatenate((axis * math.sin(angle / 2.0), [math.cos(angle / 2.0)]))


def check_five_axis(section, spec: JointSpec, type_name: str) -> None:
    """These kinematics drive exactly three linear joints x y z and two rotary joints."""
    linear = [ax for ax, rot in zip(spec.program_axes, spec.rotary) if not rot]
    if sorted(linear) != ["x", "y", "z"] or int(np.sum(spec.rotary)) != 2:
        raise section.error("type", f"'{type_name}' needs linear joints for program axes x, y, z and two rotary "
                            f"joints (got joints {', '.join(spec.names)} on axes {', '.join(spec.program_axes)})")
