"""The tool axis along the great circle: the orientation reference of the path tolerance, made a motion.

The path tolerance measures the tool axis against the programmed orientations' great-circle arcs (``compare``'s
``path_deviations``: the arc between the tool axes at a block's ends).  LinuxCNC moves the rotary joints of a
block linearly (axis-linear, also under TCP), and on a two-rotary machine that tool axis leaves the great circle
where a block turns far: on xyzac-trt a block that turns C by 50.8 deg at A = -70 deg (the impeller's lines 494,
1462, 2430, 2914, ...) passes 1.9 deg from it.  Where the tolerance asks for it, a block's rotary joints are
instead the inverse kinematics of the great-circle axis

    axis(w) = slerp(a0, a1, w) = (sin((1 - w) theta) a0 + sin(w theta) a1) / sin(theta),

at the same fraction w of the block as the tool tip's on its chord, on the solution branch nearest the
axis-linear joints at that w (``rotary_on_great_circle``).  The joints so meet the programmed ones at w = 0 and 1
(up to the solver's rounding), and between them the axis is on the great circle.

``axis_linear_departure`` is how far the axis-linear motion of each block leaves its great circle, from
``DEPARTURE_SAMPLES`` + 1 points of the block; its shape in w is close to a parabola 4 D w (1 - w), whose maximum
the samples miss by at most D / (4 DEPARTURE_SAMPLES^2), 1/4096 of it.
"""

from __future__ import annotations

import numpy as np

DEPARTURE_SAMPLES = 32      # points a block is sampled at to find its axis-linear departure from the great circle


def slerp_axis(a0: np.ndarray, a1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Unit vectors (m, 3) at fractions w (m,) along the shorter great-circle arcs from unit a0 to a1 (m, 3)."""
    a0, a1 = np.asarray(a0, dtype=float), np.asarray(a1, dtype=float)
    w = np.asarray(w, dtype=float)[:, None]
    dot = np.clip(np.sum(a0 * a1, axis=-1, keepdims=True), -1.0, 1.0)
    theta = np.arctan2(np.linalg.norm(np.cross(a0, a1), axis=-1, keepdims=True), dot)
    s = np.sin(theta)
    small = s < 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        c0 = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / np.where(small, 1.0, s))
        c1 = np.where(small, w, np.sin(w * theta) / np.where(small, 1.0, s))
    out = c0 * a0 + c1 * a1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def rotary_on_great_circle(kinematics, axis: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Rotary joints (m, 2) (rad, the kinematics' rotary joint order) that point the tool along the unit axes
    (m, 3): of the two solutions of the orientation equation, the one nearest ``near`` (m, 2) (each angle taken
    to the turn nearest its value in ``near``)."""
    from ..kinematics.rates import outer_inner
    sol, _ = kinematics.axis_solutions(np.ascontiguousarray(axis, dtype=float))     # (m, 2 solutions, outer/inner)
    o, i = outer_inner(kinematics)
    cand = np.empty(sol.shape)
    cand[:, :, o], cand[:, :, i] = sol[:, :, 0], sol[:, :, 1]
    near = np.asarray(near, dtype=float)[:, None, :]
    cand = near + (cand - near + np.pi) % (2.0 * np.pi) - np.pi        # the turn nearest ``near``
    pick = np.argmin(np.sum((cand - near) ** 2, axis=2), axis=1)
    return cand[np.arange(cand.shape[0]), pick]


def axis_linear_departure(kinematics, rotary_start: np.ndarray, rotary_end: np.ndarray) -> np.ndarray:
    """(nb,) rad: the largest angle of the axis-linear tool axis (rotary joints (nb, 2) moving linearly from
    start to end) from the great-circle arc between its end axes (module docstring)."""
    from .path_distance import arc_angle
    from ..kinematics.rates import outer_inner
    nb = rotary_start.shape[0]
    if nb == 0:
        return np.zeros(0)
    o, i = outer_inner(kinematics)
    w = np.linspace(0.0, 1.0, DEPARTURE_SAMPLES + 1)
    rot = rotary_start[:, None, :] + w[None, :, None] * (rotary_end - rotary_start)[:, None, :]
    rot = rot.reshape(-1, 2)
    axis = kinematics.tool_axis(kinematics.orientation(rot[:, o], rot[:, i])).reshape(nb, w.size, 3)
    return arc_angle(axis, axis[:, :1], axis[:, -1:]).max(axis=1)


__all__ = ["DEPARTURE_SAMPLES", "axis_linear_departure", "rotary_on_great_circle", "slerp_axis"]
