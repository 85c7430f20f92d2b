"""Joint rates along a tool motion: theta' and theta'' of the inverse kinematics from the motion's derivatives.

A path gives the tool's pose and its u-derivatives; the time law needs the joints' (their velocity,
acceleration and jerk limits).  Differencing the inverse kinematics would mix its branch logic into the
derivatives, so the rates come from the forward maps only:

* rotary joints, exact tool axis (``exact_axis_rates``): the tool axis t(u) of the unit orientation q(u) has
  t' = omega x t and t'' = omega' x t + omega x t' (omega = 2 q' q*, vector part); with the Jacobian
  J = [u x t, v_o x t] of Eq. (1) of the kinematics and its second directional derivative
  H(r, r) = r_o^2 u x (u x t) + 2 r_o r_i u x (v_o x t) + r_i^2 v_o x (v_o x t) in closed form, the rates solve
  J theta' = t' and J theta'' = t'' - H(theta', theta') in the least-squares sense, damped by sin^2(pole_rad)
  so they stay finite where the pole zone interpolates the outer angle;
* rotary joints, the dissertation's projection (``projected_rates``): Eqs. 3.12-3.13 differentiated (atan2);
* linear joints (``directional_jets``): directional differences of ``inverse_tcp`` along (tip', theta').

``joint_velocity`` is the same system for given tool-tip and tool-axis rates (undamped), behind
``Kinematics.joint_velocity``; ``inverse_by_option`` / ``rotary_rates_by_option`` choose by an interpolator's
``ik`` option.  The compiled loops are in ``rates_kernels``.
"""

from __future__ import annotations

import numpy as np

from ..errors import MotionError
from ..geometry.quat import qrotate
from .rates_kernels import CURV_STEP, _axis_rates, _second_rows, _solve_rows, _stencil, _stencil_jets


def axis_derivatives(kin, rot: np.ndarray):
    """Tool axis t (m, 3), its Jacobian (m, 3, 2) in the rotary joint order, and a function giving the second
    directional derivative H(r, r) (m, 3) for rates r (m, 2): all in closed form from Eq. (1) of the
    kinematics, t = R(u, theta_outer) R(v, theta_inner) e (``Kinematics.tool_axis_jacobian``: the columns
    u x t and R_o (v x w) = v_o x t, v_o = R_o v the inner axis turned by the outer joint), and
    H(r, r) = r_o^2 u x (u x t) + 2 r_o r_i u x (v_o x t) + r_i^2 v_o x (v_o x t) (``_axis_second``, which the
    kernel of ``exact_axis_rates`` evaluates sample by sample)."""
    t, jac, v_o = axis_frame(kin, rot)
    o, i = outer_inner(kin)

    def second(r):
        out = np.empty((t.shape[0], 3))
        _second_rows(kin.axis_outer, jac, v_o, np.ascontiguousarray(r, dtype=float), o, i, out)
        return out

    return t, jac, second


def outer_inner(kin) -> tuple[int, int]:
    """Columns of the outer and the inner joint in the rotary joint order."""
    ri = list(kin.rotary_index)
    return ri.index(kin.outer_joint), ri.index(kin.inner_joint)


def axis_frame(kin, rot: np.ndarray):
    """t (m, 3), the Jacobian (m, 3, 2) and v_o = R_o v (m, 3) at rotary angles rot (m, 2), for the kernels."""
    o, i = outer_inner(kin)
    q_o, _, t, col_o, col_i = kin.tool_axis_jacobian(rot[:, o], rot[:, i])
    jac = np.empty((rot.shape[0], 3, 2))
    jac[:, :, o], jac[:, :, i] = col_o, col_i
    v_o = qrotate(q_o, kin.axis_inner)
    return np.ascontiguousarray(t, dtype=float), jac, v_o


def exact_axis_rates(q, q1, q2, rot, kin, second=True):
    """theta', theta'' of the exact-axis IK from q, q', q'' (unit curve) and theta = IK(q): the tool axis
    t has t' = omega x t and t'' = omega' x t + omega x t' (omega = 2 q' q*, omega' = 2 q'' q*, the
    vector parts), and J theta' = t', J theta'' = t'' - H(theta', theta') (``axis_derivatives``) are solved
    in the damped least squares sense (``_damped_solve``), in one compiled pass (``_axis_rates``).  Without
    ``second`` theta'' is nan."""
    t, jac, v_o = axis_frame(kin, rot)
    o, i = outer_inner(kin)
    damping = max(np.sin(float(kin.pole_rad)) ** 2, 1e-14)
    m = t.shape[0]
    rot1, rot2 = np.empty((m, 2)), np.empty((m, 2))
    _axis_rates(*(np.ascontiguousarray(a, dtype=float) for a in (q, q1, q2)), t, jac, kin.axis_outer, v_o, o, i,
                damping, bool(second), rot1, rot2)
    return rot1, rot2


def inverse_by_option(ik: str, kinematics, tip, quat, seed, interpolator: str) -> np.ndarray:
    """Joints for tool tips and orientations by the inverse kinematics an interpolator's ``ik`` option names:
    ``exact`` (the machine's, exact tool axis) or ``projected`` (Eqs. 3.12-3.13, thesis head only)."""
    if ik == "exact":
        return kinematics.inverse(tip, quat, seed)
    inverse_projected = getattr(kinematics, "inverse_projected", None)
    if inverse_projected is None:
        raise MotionError(f"{interpolator} option ik: projected is the dissertation's Eqs. 3.12-3.13 for the head "
                          f"of Eq. 3.7 (machine kinematics type thesis_head); this machine has no such inverse")
    return inverse_projected(tip, quat, seed)


def rotary_rates_by_option(ik: str, q, q1, q2, rot, kinematics, second: bool = True):
    """theta', theta'' of the rotary joints along a unit orientation curve (q, q', q'') for the ``ik`` option:
    ``projected`` in closed form from Eqs. 3.12-3.13, ``exact`` from the tool axis (``exact_axis_rates``)."""
    if ik == "projected":
        return projected_rates(q, q1, q2, kinematics)
    return exact_axis_rates(q, q1, q2, rot, kinematics, second)


def _atan2_rates(y, x, y1, x1, y2, x2):
    r2 = x * x + y * y
    num = x * y1 - y * x1
    d1 = num / r2
    d2 = ((x * y2 - y * x2) * r2 - num * 2.0 * (x * x1 + y * y1)) / (r2 * r2)
    return d1, d2


def projected_rates(q, q1, q2, kin):
    """A', C', A'', C'' of Eqs. 3.12-3.13 (A = atan2(z, w) - atan2(y, x), C = atan2(z, w) + atan2(y, x))."""
    s1, s2 = _atan2_rates(q[:, 2], q[:, 3], q1[:, 2], q1[:, 3], q2[:, 2], q2[:, 3])
    d1, d2 = _atan2_rates(q[:, 1], q[:, 0], q1[:, 1], q1[:, 0], q2[:, 1], q2[:, 0])
    ri = list(np.asarray(kin.rotary_index))
    rot1 = np.empty((q.shape[0], len(ri)))
    rot2 = np.empty_like(rot1)
    a_col, c_col = ri.index(kin.inner_joint), ri.index(kin.outer_joint)
    rot1[:, a_col], rot2[:, a_col] = s1 - d1, s2 - d2
    rot1[:, c_col], rot2[:, c_col] = s1 + d1, s2 + d2
    return rot1, rot2


def directional_jets(fn, x, y, x1, y1, x2, y2, second=True):
    """First and second u-derivatives of fn(x(u), y(u)) from the jets of x and y, by directional differences:
    with h = CURV_STEP / max(|y'| + 0.01 |x'|, 1e-12) (g the same of x'', y''), d1 = (f(+h) - f(-h)) / 2h and
    d2 = (f(+h) - 2 f(0) + f(-h)) / h^2 + (f(+g) - f(-g)) / 2g, f(+-h) = fn(x +- h x', y +- h y').  fn works
    row by row and is called once on all the stencil's rows stacked (``_stencil``, ``_stencil_jets``); without
    ``second`` only the two of d1 (d2 is nan)."""
    x, y, x1, y1, x2, y2 = (np.ascontiguousarray(a, dtype=float) for a in (x, y, x1, y1, x2, y2))
    m = x.shape[0]
    rows = 5 if second else 2
    xs, ys = np.empty((rows * m, x.shape[1])), np.empty((rows * m, y.shape[1]))
    h, g = np.empty(m), np.empty(m)
    _stencil(x, y, x1, y1, x2, y2, xs, ys, h, g)
    f = np.ascontiguousarray(fn(xs, ys), dtype=float)
    d1, d2 = np.empty((m, f.shape[1])), np.empty((m, f.shape[1]))
    _stencil_jets(f, h, g, d1, d2)
    return d1, d2


def joint_jets_of_pose(kin, ik: str, joints, q, q1, q2, tip, tip1, tip2, second: bool = True, tcp: bool = True):
    """dJ/du and d2J/du2 (each (m, nj)) of the joints ``joints`` (m, nj) realizing a tool motion with the unit
    orientation jets q, q', q'' (m, 4) and the tip (TCP) or linear-joint (``tcp`` False) jets: rotary rates by
    ``rotary_rates_by_option``, linear ones by ``directional_jets`` of ``inverse_tcp`` (TCP) or as given."""
    ri, li = np.asarray(kin.rotary_index), np.asarray(kin.linear_index)
    rot = joints[:, ri]
    rot1, rot2 = rotary_rates_by_option(ik, q, q1, q2, rot, kin, second)
    d1 = np.empty_like(joints)
    d2 = np.empty_like(joints)
    d1[:, ri], d2[:, ri] = rot1, rot2
    if tcp:
        lin1, lin2 = directional_jets(lambda a, b: kin.inverse_tcp(a, b)[:, li], tip, rot, tip1, rot1, tip2, rot2,
                                      second)
    else:
        lin1, lin2 = tip1, tip2
    d1[:, li], d2[:, li] = lin1, lin2
    return d1, d2


def joint_velocity(kin, joints, tip_rate, axis_rate) -> np.ndarray:
    """Joint rates (n, nj) that move the tool tip at ``tip_rate`` (n, 3) and its unit axis at ``axis_rate`` (n, 3):
    the rotary rates solve J r = axis_rate in the least-squares sense (undamped: the outer rate grows as
    1 / sin(angle to the pole) near it), the linear ones are ``directional_jets`` of ``inverse_tcp`` along
    (tip_rate, r).  NaN where J is singular (at the pole itself)."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    tip_rate = np.ascontiguousarray(np.atleast_2d(np.asarray(tip_rate, dtype=float)))
    axis_rate = np.ascontiguousarray(np.atleast_2d(np.asarray(axis_rate, dtype=float)))
    ri, li = np.asarray(kin.rotary_index), np.asarray(kin.linear_index)
    rot = joints[:, ri]
    _, jac, _ = axis_frame(kin, rot)
    rot1 = np.empty((rot.shape[0], 2))
    _solve_rows(jac, axis_rate, 0.0, rot1)
    tip = kin.forward(joints)[0]
    zeros3, zeros2 = np.zeros_like(tip), np.zeros_like(rot1)
    lin1, _ = directional_jets(lambda a, b: kin.inverse_tcp(a, b)[:, li], tip, rot, tip_rate,
                               np.nan_to_num(rot1, nan=0.0, posinf=0.0, neginf=0.0), zeros3, zeros2, second=False)
    out = np.empty(joints.shape)
    out[:, ri], out[:, li] = rot1, lin1
    out[~np.all(np.isfinite(rot1), axis=1)] = np.nan
    return out


__all__ = ["CURV_STEP", "axis_derivatives", "axis_frame", "directional_jets", "exact_axis_rates",
           "inverse_by_option", "joint_jets_of_pose", "joint_velocity", "outer_inner", "projected_rates",
           "rotary_rates_by_option"]
