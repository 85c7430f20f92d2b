"""Compiled kernels of the orientation solver of ``kinematics.base``: Eq. (1) solved sample by sample.

``_rotary_kernel`` is the inverse kinematics' rotary joints for every kinematics type (each reduces to Eq. (1)
with its own u, v, e; the module docstring of ``base`` describes the branch choice, the unwrapping and the
pole zone); ``_solutions_kernel``, ``_near_pole_kernel`` and ``_tool_axis_jacobian_kernel`` are the same
formulas for ``axis_solutions``, ``near_pole`` and ``tool_axis_jacobian``.  The constants of Eq. (1) come as one
float64 vector (``Kinematics._eq1``, layout ``_G_*``).  Term for term the numpy code of
tests/test_jit_kinematics.py.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry.quat import qaxis_angle1, qrotate1
from ..jit import kernel

TWO_PI = 2.0 * np.pi

# A seed within this joint distance (rad, per rotary joint) of a branch counts as "the previous sample":
# the branch is then continuous with it, and no other branch may be taken at the first sample.
CONTINUITY_RAD = 0.1

# The two solutions of Eq. (1) are continuous functions of the tool axis wherever the discriminant r of
# ``axis_solutions`` is positive, so their labels can only trade places between samples near r = 0 (the pole, or
# the edge of the reachable cone).  Labels are compared between neighbouring samples only where r is below this.
_SWAP_CHECK_R = 0.25

# Tolerance on the reachability discriminant of Eq. (1): values this far below zero are rounding.
_REACH_TOL = 1e-9


# -- compiled kernels ----------------------------------------------------------------------------------
# Layout of Kinematics._eq1, the constants of Eq. (1) as one float64 vector: the frame (u, w', x') by rows,
# u, v, e, the tool direction, k = u . v, v . e, the inner-angle coefficients (a1, a2, b1, b2),
# sin(pole_rad), the rotary limits (outer, inner) widened by 1e-12 below and above.
_G_FRAME, _G_U, _G_V, _G_E, _G_TOOL, _G_K, _G_VE, _G_COEF, _G_SIN_POLE, _G_LO, _G_HI = (
    0, 9, 12, 15, 18, 21, 22, 23, 27, 28, 30)

_NO_TIP = np.zeros((0, 3))
_POSE_ERROR, _REACH_ERROR = 1, 2           # _rotary_kernel's status besides 0
_ERR_NONE, _ERR_POLE, _ERR_ALL = 0, 1, 2   # where _rotary_kernel computes the axis error


@kernel
def _wrap(x):
    """``wrap_angle`` of one angle."""
    return x - TWO_PI * np.rint(x / TWO_PI)


@kernel
def _unit(x, y, z):
    """(x, y, z) / |(x, y, z)|."""
    norm = math.sqrt(x * x + y * y + z * z)
    return x / norm, y / norm, z / norm


@kernel
def _eq1_setup(t0, t1, t2, g):
    """Eq. (1) for one unit tool axis t (Paden-Kahan subproblem 2), from the constants ``g`` (layout ``_G_*``):
    (alpha, beta, tw, tx, sin of the angle to the pole, r^2, r); r^2 below -_REACH_TOL: not reachable.

    t in the orthonormal frame (u, w', x'), w' = u x v / |u x v|, x' = u x w', is (ut, tw, tx); then
    v = k u - |u x v| x'.  The cones about u (through t) and about v (through e) meet at the two points
    c = alpha u + beta v +- r (u x v) (they coincide where r = 0); ``_eq1_solution`` gives the angles of one.
    """
    ut = t0 * g[_G_FRAME] + t1 * g[_G_FRAME + 1] + t2 * g[_G_FRAME + 2]
    tw = t0 * g[_G_FRAME + 3] + t1 * g[_G_FRAME + 4] + t2 * g[_G_FRAME + 5]
    tx = t0 * g[_G_FRAME + 6] + t1 * g[_G_FRAME + 7] + t2 * g[_G_FRAME + 8]
    k = g[_G_K]
    ve = g[_G_VE]
    one_k2 = 1.0 - k * k
    alpha = (ut - k * ve) / one_k2
    beta = (ve - k * ut) / one_k2
    # 1 - alpha^2 - beta^2 - 2 alpha beta k, with 1 = ut^2 + tw^2 + tx^2 so that no 1 - ut^2 cancels near the pole
    sin2 = tw * tw + tx * tx
    r2 = ((ut * ut - alpha * alpha - beta * beta - 2.0 * alpha * beta * k) + sin2) / one_k2
    r = math.sqrt(r2) if r2 > 0.0 else 0.0
    return alpha, beta, tw, tx, math.sqrt(sin2), r2, r


@kernel
def _eq1_solution(alpha, beta, tw, tx, sr, g):
    """(outer, inner) angles, wrapped, of the intersection point c with signed root sr (+r: solution 0, -r:
    solution 1) of ``_eq1_setup``.  Outer: the rotation of c into t about u, from their components (w', x')
    across u, t -> (tw, tx), c -> |u x v| (sr, -beta).  Inner: the rotation of e into c about v,
    sin = c . (v x e), cos = c . (e - v (v . e)), linear in alpha and sr (coefficients a1, a2, b1, b2)."""
    inner = math.atan2(alpha * g[_G_COEF] + sr * g[_G_COEF + 1], alpha * g[_G_COEF + 2] + sr * g[_G_COEF + 3])
    outer = math.atan2(beta * tw + sr * tx, sr * tw - beta * tx)
    return outer, inner


@kernel
def _solutions_kernel(axis, g, out, sin_pole):
    """``Kinematics.axis_solutions`` into out (n, 2, 2) and sin_pole (n,); returns the first unreachable sample
    or -1."""
    for i in range(axis.shape[0]):
        t0, t1, t2 = _unit(axis[i, 0], axis[i, 1], axis[i, 2])
        alpha, beta, tw, tx, sp, r2, r = _eq1_setup(t0, t1, t2, g)
        if not r2 >= -_REACH_TOL:
            return i
        out[i, 0, 0], out[i, 0, 1] = _eq1_solution(alpha, beta, tw, tx, r, g)
        out[i, 1, 0], out[i, 1, 1] = _eq1_solution(alpha, beta, tw, tx, -r, g)
        sin_pole[i] = sp
    return -1


@kernel
def _axis_of(source, i, g):
    """The tool axis of sample i, normalized once (``rotary_from_axis``' axis): from the quaternion
    (q e_tool q*) where ``source`` holds quaternions (n, 4), else the given axis (n, 3)."""
    if source.shape[1] == 4:
        x, y, z = qrotate1(source[i, 0], source[i, 1], source[i, 2], source[i, 3],
                           g[_G_TOOL], g[_G_TOOL + 1], g[_G_TOOL + 2])
    else:
        x, y, z = source[i, 0], source[i, 1], source[i, 2]
    return _unit(x, y, z)


@kernel
def _near_pole_kernel(source, g, out):
    """``Kinematics.near_pole`` into out (n,): the pole-zone test of ``_rotary_kernel`` for each sample of
    ``source`` (quaternions (n, 4) or tool axes (n, 3))."""
    for i in range(source.shape[0]):
        a0, a1, a2 = _axis_of(source, i, g)
        t0, t1, t2 = _unit(a0, a1, a2)
        sin_pole = _eq1_setup(t0, t1, t2, g)[4]
        out[i] = sin_pole < g[_G_SIN_POLE]


@kernel
def _tool_axis_jacobian_kernel(theta_outer, theta_inner, u, v, e, out):
    """``Kinematics.tool_axis_jacobian`` row by row into out (n, 16): q_o, w, t, u x t, R_o (v x w)."""
    for k in range(theta_outer.shape[0]):
        ox, oy, oz, ow = qaxis_angle1(u[0], u[1], u[2], theta_outer[k])
        ix, iy, iz, iw = qaxis_angle1(v[0], v[1], v[2], theta_inner[k])
        w0, w1, w2 = qrotate1(ix, iy, iz, iw, e[0], e[1], e[2])
        t0, t1, t2 = qrotate1(ox, oy, oz, ow, w0, w1, w2)
        c0, c1, c2 = qrotate1(ox, oy, oz, ow, v[1] * w2 - v[2] * w1, v[2] * w0 - v[0] * w2, v[0] * w1 - v[1] * w0)
        row = out[k]
        row[0], row[1], row[2], row[3] = ox, oy, oz, ow
        row[4], row[5], row[6] = w0, w1, w2
        row[7], row[8], row[9] = t0, t1, t2
        row[10], row[11], row[12] = u[1] * t2 - u[2] * t1, u[2] * t0 - u[0] * t2, u[0] * t1 - u[1] * t0
        row[13], row[14], row[15] = c0, c1, c2


@kernel
def _eq1_axis(g, theta_outer, theta_inner):
    """The tool axis of Eq. (1), R(u, theta_outer) R(v, theta_inner) e."""
    qx, qy, qz, qw = qaxis_angle1(g[_G_V], g[_G_V + 1], g[_G_V + 2], theta_inner)
    x, y, z = qrotate1(qx, qy, qz, qw, g[_G_E], g[_G_E + 1], g[_G_E + 2])
    qx, qy, qz, qw = qaxis_angle1(g[_G_U], g[_G_U + 1], g[_G_U + 2], theta_outer)
    return qrotate1(qx, qy, qz, qw, x, y, z)


@kernel
def _axis_error(g, theta_outer, theta_inner, a0, a1, a2):
    """Angle (rad) between the tool axis of the angles and the unit axis a: atan2(|t x a|, t . a)."""
    t0, t1, t2 = _eq1_axis(g, theta_outer, theta_inner)
    c0, c1, c2 = t1 * a2 - t2 * a1, t2 * a0 - t0 * a2, t0 * a1 - t1 * a0
    return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), t0 * a0 + t1 * a1 + t2 * a2)


@kernel
def _best_inner(g, a0, a1, a2, theta_outer):
    """Inner angle bringing the tool axis closest to the unit axis a for a given outer angle: the rotation about
    v taking the projection of e onto that of R(u, -theta_outer) a (subproblem 1; 0 where one vanishes)."""
    qx, qy, qz, qw = qaxis_angle1(g[_G_U], g[_G_U + 1], g[_G_U + 2], -theta_outer)
    b0, b1, b2 = qrotate1(qx, qy, qz, qw, a0, a1, a2)
    v0, v1, v2 = g[_G_V], g[_G_V + 1], g[_G_V + 2]
    e0, e1, e2 = g[_G_E], g[_G_E + 1], g[_G_E + 2]
    s = e0 * v0 + e1 * v1 + e2 * v2
    e0, e1, e2 = e0 - s * v0, e1 - s * v1, e2 - s * v2
    s = b0 * v0 + b1 * v1 + b2 * v2
    b0, b1, b2 = b0 - s * v0, b1 - s * v1, b2 - s * v2
    sin_part = v0 * (e1 * b2 - e2 * b1) + v1 * (e2 * b0 - e0 * b2) + v2 * (e0 * b1 - e1 * b0)
    return math.atan2(sin_part, e0 * b0 + e1 * b1 + e2 * b2)


@kernel
def _interp(x, xa, fa, xb, fb):
    """``np.interp`` at x strictly between the anchors (xa, fa) and (xb, fb), as numpy computes it."""
    slope = (fb - fa) / (xb - xa)
    out = slope * (x - xa) + fa
    if math.isnan(out):
        out = slope * (x - xb) + fb
        if math.isnan(out) and fa == fb:
            out = fa
    return out


@kernel
def _choose_branch(f, seed_o, seed_i, within0, within1):
    """Branch continuous with the seed; where the seed neighbours neither (or both), one within limits, then
    the nearer.  ``f`` holds the first unwrapped sample of both branches (outer_0, inner_0, outer_1, inner_1)."""
    cont0 = abs(f[0] - seed_o) <= CONTINUITY_RAD and abs(f[1] - seed_i) <= CONTINUITY_RAD
    cont1 = abs(f[2] - seed_o) <= CONTINUITY_RAD and abs(f[3] - seed_i) <= CONTINUITY_RAD
    cost0 = (f[0] - seed_o) ** 2 + (f[1] - seed_i) ** 2
    cost1 = (f[2] - seed_o) ** 2 + (f[3] - seed_i) ** 2
    if cont0 != cont1:
        flag0, flag1 = not cont0, not cont1
    else:
        flag0, flag1 = not within0, not within1
    # min over (flag, cost) keys, the first on ties
    return 1 if flag1 < flag0 or (flag1 == flag0 and cost1 < cost0) else 0


@kernel
def _rotary_kernel(source, tip, g, seed_o, seed_i, end_o, has_end, err_mode, rot, po, pi, near, branch, err):
    """The rotary joints of ``Kinematics.inverse`` for the samples of ``source`` (module docstring).

    source: quaternions (n, 4) or tool axes (n, 3); tip: (n, 3) tips checked as poses with quaternions, or
    (0, 3).  Writes rot[:, po] (outer), rot[:, pi] (inner), near (pole zone), branch (-1 in the pole zone)
    and, by ``err_mode``, err.  Returns (status, sample): (0, -1), (_POSE_ERROR, i) for the first sample that
    is not a pose, else (_REACH_ERROR, i) for the first unreachable tool axis.

    Where the first non-pole sample decides the branch (exactly one is continuous with the seed), only that
    branch is unwrapped, and a sample's other solution is computed only where the label test needs it.
    """
    n = source.shape[0]
    quats = source.shape[1] == 4
    check_tip = quats and tip.shape[0] == n
    both_unwrapped = np.empty((n, 4))     # undecided: both branches (outer_0, inner_0, outer_1, inner_1)
    seed = (seed_o, seed_i, seed_o, seed_i)
    first = np.empty(4)                  # first non-pole sample, unwrapped, both branches
    cum = np.zeros(4)                    # running sums of the wrapped steps
    raw = np.empty(4)                    # this sample's solutions by label (0: +r, 1: -r)
    cur = np.empty(4)                    # ... by branch
    prev = np.empty(4)                   # the previous non-pole sample's, by branch
    raw_prev = np.empty(4)               # ... by label, where computed (have_prev: bit per label)
    have_prev = 0
    pa = pb = ptw = ptx = r_prev = 0.0   # ... and its Eq. (1) terms, to compute a missing label
    unreachable = -1
    n_pole = 0
    m = 0
    parity = 0
    decided = False
    b = 0
    within0 = True
    within1 = True
    for i in range(n):
        if quats:
            x, y, z, w = source[i, 0], source[i, 1], source[i, 2], source[i, 3]
            norm2 = x * x + y * y + z * z + w * w
            if not (math.isfinite(norm2) and norm2 > 1e-300):
                return _POSE_ERROR, i
            if check_tip and not (math.isfinite(tip[i, 0]) and math.isfinite(tip[i, 1]) and math.isfinite(tip[i, 2])):
                return _POSE_ERROR, i
        if unreachable >= 0:
            continue
        a0, a1, a2 = _axis_of(source, i, g)
        t0, t1, t2 = _unit(a0, a1, a2)
        alpha, beta, tw, tx, sin_pole, r2, r = _eq1_setup(t0, t1, t2, g)
        if not r2 >= -_REACH_TOL:
            unreachable = i
            continue
        if sin_pole < g[_G_SIN_POLE]:
            near[i] = True
            n_pole += 1
            continue
        check = m > 0 and min(r, r_prev) < _SWAP_CHECK_R
        if m == 0 or check or not decided:
            raw[0], raw[1] = _eq1_solution(alpha, beta, tw, tx, r, g)
            raw[2], raw[3] = _eq1_solution(alpha, beta, tw, tx, -r, g)
            have = 3
        else:
            label = b ^ parity
            raw[2 * label], raw[2 * label + 1] = _eq1_solution(alpha, beta, tw, tx, r if label == 0 else -r, g)
            have = 1 << label
        if check:
            # continuous labels: swap the two solutions where that is closer to the previous sample (r small)
            for label in range(2):
                if not have_prev & (1 << label):
                    sr = r_prev if label == 0 else -r_prev
                    raw_prev[2 * label], raw_prev[2 * label + 1] = _eq1_solution(pa, pb, ptw, ptx, sr, g)
            c00 = _wrap(raw[0] - raw_prev[0]) ** 2 + _wrap(raw[1] - raw_prev[1]) ** 2
            c01 = _wrap(raw[0] - raw_prev[2]) ** 2 + _wrap(raw[1] - raw_prev[3]) ** 2
            c10 = _wrap(raw[2] - raw_prev[0]) ** 2 + _wrap(raw[3] - raw_prev[1]) ** 2
            c11 = _wrap(raw[2] - raw_prev[2]) ** 2 + _wrap(raw[3] - raw_prev[3]) ** 2
            if c01 + c10 < c00 + c11:
                parity = 1 - parity
        for c in range(4):
            raw_prev[c] = raw[c]
            cur[c] = raw[(c + 2 * parity) % 4]
        have_prev, pa, pb, ptw, ptx, r_prev = have, alpha, beta, tw, tx, r
        if m == 0:
            for c in range(4):
                first[c] = seed[c] + _wrap(cur[c] - seed[c])
            cont0 = abs(first[0] - seed_o) <= CONTINUITY_RAD and abs(first[1] - seed_i) <= CONTINUITY_RAD
            cont1 = abs(first[2] - seed_o) <= CONTINUITY_RAD and abs(first[3] - seed_i) <= CONTINUITY_RAD
            decided = cont0 != cont1
            b = 0 if cont0 else 1
        # unwrap (the chosen branch, or both while undecided), anchored at the seed: first + the sum of steps
        lo = 2 * b if decided else 0
        hi = lo + 2 if decided else 4
        for c in range(lo, hi):
            if m > 0:
                cum[c] += _wrap(cur[c] - prev[c])
            prev[c] = cur[c]
        if decided:
            rot[i, po] = first[lo] + cum[lo]
            rot[i, pi] = first[lo + 1] + cum[lo + 1]
            branch[i] = b if parity == 0 else 1 - b
        else:
            for c in range(4):
                value = first[c] + cum[c]
                both_unwrapped[i, c] = value
                inside = g[_G_LO + c % 2] <= value <= g[_G_HI + c % 2]
                if c < 2:
                    within0 = within0 and inside
                else:
                    within1 = within1 and inside
            branch[i] = parity
        m += 1
    if unreachable >= 0:
        return _REACH_ERROR, unreachable
    if m > 0 and not decided:
        b = _choose_branch(first, seed_o, seed_i, within0, within1)
        for i in range(n):
            if not near[i]:
                rot[i, po] = both_unwrapped[i, 2 * b]
                rot[i, pi] = both_unwrapped[i, 2 * b + 1]
                branch[i] = b if branch[i] == 0 else 1 - b
    if err_mode == _ERR_ALL:
        for i in range(n):
            if not near[i]:
                a0, a1, a2 = _axis_of(source, i, g)
                err[i] = _axis_error(g, rot[i, po], rot[i, pi], a0, a1, a2)
    if n_pole > 0:
        _fill_pole_zone(source, g, end_o, has_end, err_mode, rot, po, pi, near, err, seed_o, seed_i)
    return 0, -1


@kernel
def _fill_pole_zone(source, g, end_o, has_end, err_mode, rot, po, pi, near, err, seed_o, seed_i):
    """The pole samples of ``_rotary_kernel``: the outer angle interpolated between the anchors as ``np.interp``
    does (the samples outside the zone; the seed stands before sample 0, and the end's outer angle, if given,
    at the last sample of a batch that ends in the zone, else the last anchor is held), the inner angle the
    best for it (``_best_inner``), unwrapped about the interpolated inner angle."""
    n = source.shape[0]
    xa, fa_o, fa_i = -1.0, seed_o, seed_i
    i = 0
    while i < n:
        if not near[i]:
            xa, fa_o, fa_i = float(i), rot[i, po], rot[i, pi]
            i += 1
            continue
        j = i
        while j < n and near[j]:
            j += 1
        if j < n:
            xb, fb_o, fb_i = float(j), rot[j, po], rot[j, pi]
        elif has_end:
            xb, fb_o, fb_i = float(n - 1), end_o, fa_i
        else:                            # nothing after the zone: the last anchor is held
            xb, fb_o, fb_i = xa, fa_o, fa_i
        for k in range(i, j):
            x = float(k)
            if x < xb:
                th_o = _interp(x, xa, fa_o, xb, fb_o)
                ref_i = _interp(x, xa, fa_i, xb, fb_i)
            else:
                th_o, ref_i = fb_o, fb_i
            a0, a1, a2 = _axis_of(source, k, g)
            th_i = ref_i + _wrap(_best_inner(g, a0, a1, a2, th_o) - ref_i)
            rot[k, po] = th_o
            rot[k, pi] = th_i
            if err_mode != _ERR_NONE:
                err[k] = _axis_error(g, th_o, th_i, a0, a1, a2)
        i = j
