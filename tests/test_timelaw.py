"""Time-law kernels: segmented scans, reachability passes, range minimum, the interpolation equation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cncmotion.commands.tolerance_options import with_tolerances
from cncmotion.interpolate.base import MEASURE_XYZ, KeyPoses, Path, PathPoint
from cncmotion.interpolate.linear import build_linear, program_axes
from cncmotion.machine import load_machine
from cncmotion.timelaw.measure import PathMeasure
from cncmotion.timelaw.profile import passes, range_min, sample_filtered


def _segments(rng, n):
    cuts = np.sort(rng.choice(np.arange(1, n), size=min(5, n - 1), replace=False))
    seg = np.zeros(n, dtype=np.int64)
    seg[cuts] = 1
    seg = np.cumsum(seg)
    first = np.concatenate(([0], cuts))
    last = np.append(cuts - 1, n - 1)
    return first[seg], last[seg]


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 300), st.integers(0, 2**31 - 1))
def test_range_min_equals_brute_force(n, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=n)
    lo = rng.integers(0, n, size=n)
    hi = np.minimum(lo + rng.integers(0, 40, size=n), n - 1)
    want = np.array([v[a:b + 1].min() for a, b in zip(lo, hi)])
    np.testing.assert_array_equal(range_min(v, lo, hi), want)


def _passes_reference(s, L, ap, am, start, end):
    n = len(s)
    x = L.copy()
    for i in range(n):
        if start[i] == i or end[i] == i:
            x[i] = 0.0
    for i in range(n - 2, -1, -1):
        if end[i] > i:
            x[i] = min(x[i], x[i + 1] + 2 * (s[i + 1] - s[i]) * min(am[i], am[i + 1]))
    for i in range(1, n):
        if start[i] < i:
            x[i] = min(x[i], x[i - 1] + 2 * (s[i] - s[i - 1]) * min(ap[i - 1], ap[i]))
    return x


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 150), st.integers(0, 2**31 - 1))
def test_passes_equal_the_sequential_reachability_recursion(n, seed):
    rng = np.random.default_rng(seed)
    start, end = _segments(rng, n)
    ds = rng.uniform(0, 1, n)
    ds[rng.random(n) < 0.1] = 0.0                      # duplicate points at junctions
    s = np.cumsum(ds)
    s -= s[start]
    L = rng.uniform(0, 10, n)
    ap, am = rng.uniform(0.1, 5, n), rng.uniform(0.1, 5, n)
    got = passes(s, L, ap, am, start, end)
    want = _passes_reference(s, L, ap, am, start, end)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # what the passes promise: within the limit, at rest at the ends, increments within the bounds
    assert np.all(got <= L + 1e-12)
    same = end[:-1] >= np.arange(1, n)
    dx = np.diff(got)[same]
    dss = np.diff(s)[same]
    assert np.all(dx <= 2 * dss * np.minimum(ap[:-1], ap[1:])[same] + 1e-9)
    assert np.all(-dx <= 2 * dss * np.minimum(am[:-1], am[1:])[same] + 1e-9)


def test_fir_sampling_starts_and_ends_exactly_and_preserves_the_cruise():
    # one chain: rest -> 10 mm/s cruise -> rest over 100 mm, constant acceleration 100 mm/s^2
    s = np.linspace(0, 100, 2001)
    x = np.minimum(np.minimum(2 * 100 * s, 2 * 100 * (100 - s)), 100.0)
    vals, counts, duration = sample_filtered(s, x, np.array([0]), np.array([2000]), np.array([20]), 1e-3)
    assert vals[0] == 0.0 and vals[-1] == 100.0
    assert counts[0] == vals.shape[0]
    v = np.diff(vals) / 1e-3
    assert v.max() <= 10.0 + 1e-9 and v.min() >= -1e-12
    np.testing.assert_allclose(v[len(v) // 2], 10.0, rtol=1e-12)
    a = np.diff(v) / 1e-3
    assert np.abs(a).max() <= 100.0 * (1 + 1e-6)
    j = np.diff(a) / 1e-3
    assert np.abs(j).max() <= 2 * 100.0 / 0.02 * (1 + 1e-6)          # (a+ + a-) / Tj
    np.testing.assert_allclose((counts[0] - 1) * 1e-3, 10.0 + 0.1 + 0.019, atol=2e-3)   # L/v + v/a + (M-1) T


def _arc_measure(machine):
    pts = np.array([[10, 0, 0, 0, 0, 0], [0, 10, 4, 0, 0, 0], [-3, 10, 4, 0, 0, 0]], float)
    joints = machine.program_to_joints(pts, False)
    tip, quat = machine.kinematics.forward(joints)
    program = program_axes(pts, [3, 1], [[0, 0, 0], [np.nan] * 3], [17, 17], [1, 1], machine.program_columns,
                           machine.rotary)
    path = build_linear(KeyPoses(tip, quat, joints, False, kinematics=machine.kinematics, program=program), {})
    return PathMeasure(path, np.array([MEASURE_XYZ, MEASURE_XYZ]), machine.kinematics, joints[0], False)


def test_interpolation_equation_is_solved_to_machine_precision():
    machine = load_machine("xyzac-trt")
    pm = _arc_measure(machine)
    helix = np.hypot(10 * np.pi / 2, 4)
    np.testing.assert_allclose(pm.piece_lengths(), [helix, 3.0], rtol=1e-14)
    np.testing.assert_allclose(pm.length(np.array([0]), np.array([0.0]), np.array([1.0])), [helix], rtol=1e-14)
    rng = np.random.default_rng(7)
    target = rng.uniform(0, helix, 1000)
    piece = np.zeros(1000, dtype=np.int64)
    u = pm.invert(piece, np.zeros(1000), np.ones(1000), target)
    resid = pm.length(piece, np.zeros(1000), u) - target
    assert np.abs(resid).max() <= 1e-12 * helix
    # on the constant-speed helix the answer is known in closed form
    np.testing.assert_allclose(u, target / helix, rtol=0, atol=1e-14)
    # the line piece: closed form, exact
    u2 = pm.invert(np.ones(5, dtype=np.int64), np.ones(5), np.full(5, 2.0), np.linspace(0, 3, 5))
    np.testing.assert_allclose(u2, 1 + np.linspace(0, 1, 5), atol=1e-15)


class _Cubic(Path):
    """A path with non-constant speed: the tip on y = x^3 / 30 over x in [0, 10] (u = x); only what the
    ``base.Path`` contract requires (knots and ``__call__``), so the time law takes its generic route."""

    knots = np.array([0.0, 10.0])

    def __call__(self, u, order=0):
        u = np.asarray(u, float)
        if order == 0:
            tip = np.stack((u, u ** 3 / 30, 0 * u), axis=-1)
        elif order == 1:
            tip = np.stack((1 + 0 * u, u ** 2 / 10, 0 * u), axis=-1)
        else:
            tip = np.stack((0 * u, u / 5, 0 * u), axis=-1)
        return PathPoint(tip, np.broadcast_to([0, 0, 0, 1.0], u.shape + (4,)))


def test_newton_on_a_curved_path_with_quadrature_arc_length():
    machine = load_machine("xyzac-trt")
    pm = PathMeasure(_Cubic(), np.array([MEASURE_XYZ]), machine.kinematics, np.zeros(5), True)
    from scipy.integrate import quad
    total, _ = quad(lambda x: np.hypot(1, x * x / 10), 0, 10, epsabs=1e-12, epsrel=1e-12)
    # 8-point Gauss-Legendre on four panels is exact to ~1e-10 on this smooth speed; finer panels converge
    np.testing.assert_allclose(pm.piece_lengths(panels=64), [total], rtol=1e-13)
    lo = np.linspace(0, 9.5, 20)
    hi = lo + 0.5
    seg = pm.length(np.zeros(20, np.int64), lo, hi)
    target = seg * np.linspace(0.01, 0.99, 20)
    u = pm.invert(np.zeros(20, np.int64), lo, hi, target)
    resid = pm.length(np.zeros(20, np.int64), lo, u) - target
    assert np.abs(resid).max() <= 1e-13
    assert np.all((u > lo) & (u < hi))


def test_hermite_inverse_of_the_arc_length_has_sixth_order_error():
    """u(s) by the quintic Hermite of the inverse map on an interval: the known speed sigma = 1 + 0.3 cos u."""
    from cncmotion.timelaw.hermite import hermite_inverse

    def s_of(u):
        return u + 0.3 * np.sin(u)

    z = np.linspace(0.0, 1.0, 201)
    errors = []
    for h_u in (0.4, 0.2, 0.1):
        u0 = np.full(z.shape, 1.3)
        u1 = u0 + h_u
        h = s_of(u1) - s_of(u0)
        got = hermite_inverse(z, u0, u1, h, 1 + 0.3 * np.cos(u0), 1 + 0.3 * np.cos(u1), -0.3 * np.sin(u0),
                              -0.3 * np.sin(u1))
        errors.append(np.abs(s_of(got) - (s_of(u0) + z * h)).max())
        assert got[0] == u0[0] and got[-1] == u1[0]       # the ends are exact
    assert errors[2] < 1e-9
    for coarse, fine in zip(errors, errors[1:]):
        assert 40 < coarse / fine < 90                       # h^6: 64 when h halves


def test_time_law_samples_solve_the_interpolation_equation_on_a_curved_path():
    """Every sample of the whole time law on a curved (biarc) path lies at the arc length the profile
    planned: the measured length between consecutive samples equals the planned step to 1e-9 mm."""
    import cncmotion.timelaw.plan as plan
    from cncmotion.pipeline import plan_motion

    # the exact path (tolerance 0): the biarc through the keys, which is what this tests the time law on (at the
    # default tolerance its curve is held to the chords by keys inserted between them, reduce.py)
    machine = with_tolerances(load_machine("xyzac-trt"), (0.0, 0.0))
    program = _gentle_tcp_program()
    seen = {}
    original = plan._evaluate

    def spy(values, counts, s, chain_first, chain_last, grid, measures, *args):
        out = original(values, counts, s, chain_first, chain_last, grid, measures, *args)
        seen.update(samples=out[0], measures=measures, grid=grid)
        return out

    plan._evaluate = spy
    try:
        traj = plan_motion(program, machine, "biarc", corner_deg=90.0)
    finally:
        plan._evaluate = original
    assert traj.n_samples > 1000
    smp, grid = seen["samples"], seen["grid"]
    # intervals holding a curvature break of the position curve fall back on Newton's method; most are
    # certified
    inner = np.flatnonzero(grid.block[1:] == grid.block[:-1])
    assert 0.9 < grid.hermite[inner].mean() < 1.0
    same = (smp.chain[1:] == smp.chain[:-1]) & (smp.piece[1:] == smp.piece[:-1]) & (smp.path[1:] == smp.path[:-1])
    k = np.flatnonzero(same)
    pm = seen["measures"][int(smp.path[k[0]])]
    k = k[smp.path[k] == smp.path[k[0]]]
    measured = pm.length(smp.piece[k], smp.u[k], smp.u[k + 1])
    planned = smp.s[k + 1] - smp.s[k]
    assert np.abs(measured - planned).max() <= 2e-9


def _gentle_tcp_program(seed=3, n=12, feed=600):
    from cncmotion.gcode import parse_text

    lines = ["G21 G90 G94 G17", "M428", "G0 X0 Y0 Z20 A-30 C0", f"G1 F{feed} X1 Y0.2 Z20 A-28 C3"]
    rng = np.random.default_rng(seed)
    p = np.array([1.0, 0.2, 20.0, -28.0, 3.0])
    for _ in range(n):
        p = p + [rng.uniform(0.5, 3), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-2, 2), rng.uniform(1, 4)]
        lines.append("X%.4f Y%.4f Z%.4f A%.4f C%.4f" % tuple(p))
    lines += ["M429", "M2"]
    return parse_text("\n".join(lines) + "\n", "curved.ngc")


def _first_plan_near_breaks(program, machine, with_breaks: bool):
    """First-plan ratios of the samples within 5 of a biarc break, the breaks, the grid and the result."""
    import cncmotion.timelaw.checks as checks
    import cncmotion.timelaw.grid as grid
    import cncmotion.timelaw.plan as plan
    from cncmotion.errors import MotionError
    from cncmotion.pipeline import plan_motion

    seen = {}
    orig_grid, orig_assemble, orig_check = grid._build_grid, plan._assemble, checks.check_stream
    orig_breaks = grid._curvature_breaks

    def grid_spy(measures, *args, **kwargs):
        out = orig_grid(measures, *args, **kwargs)
        seen["grid"], seen["measures"] = out[0], measures
        return out

    def assemble_spy(*args, **kwargs):
        out = orig_assemble(*args, **kwargs)
        seen.setdefault("stream", out[0])
        return out

    def check_spy(joints, *args):
        ratio = orig_check(joints, *args)
        seen.setdefault("ratio", ratio)
        return ratio

    def no_breaks(pm, u, offset):
        kink, jss = orig_breaks(pm, u, offset)
        return kink[:0], jss[:0]

    grid._build_grid, plan._assemble, checks.check_stream = grid_spy, assemble_spy, check_spy
    if not with_breaks:
        grid._curvature_breaks = no_breaks
    try:
        traj = plan_motion(program, machine, "biarc", {"c2": "off"}, corner_deg=90.0)    # the C1 biarc's breaks
    except MotionError:
        traj = None          # re-planning gave up (only expected without the caps); the first plan was seen
    finally:
        grid._build_grid, plan._assemble, checks.check_stream = orig_grid, orig_assemble, orig_check
        grid._curvature_breaks = orig_breaks
    stream = seen["stream"]
    index = next(i for i, pm in enumerate(seen["measures"]) if pm.path.curvature_breaks().size)
    breaks = seen["measures"][index].path.curvature_breaks()
    on_path = np.flatnonzero(stream.path == index)
    near = np.zeros(stream.u.shape[0], dtype=bool)
    k = on_path[np.clip(np.searchsorted(stream.u[on_path], breaks), 0, on_path.size - 1)]
    for d in range(-5, 6):
        near[np.clip(k + d, 0, near.size - 1)] = True
    return seen["ratio"][near], breaks, seen["grid"], traj


def test_biarc_inner_arc_joints_are_curvature_breaks_the_time_law_caps():
    """The common point of a biarc's two arcs is only C1: the planner sees the jump of J_ss there and caps the
    speed so that its one-period jerk spike stays within the limit where the feed is steady.  Without the
    caps the first plan exceeds jmax around breaks; with them (almost) never (a break on a feed ramp may
    still be re-planned), and the final stream is within the limits."""
    import cncmotion.timelaw.plan as plan

    machine = with_tolerances(load_machine("xyzac-trt"), (0.0, 0.0))     # the C1 biarc through every key
    program = _gentle_tcp_program(seed=3, n=12, feed=600)
    ratio, breaks, grid, traj = _first_plan_near_breaks(program, machine, True)
    assert 13 <= breaks.size <= 2 * 14 and grid.kink.size == breaks.size
    assert np.all(grid.kink_jss.max(axis=1) > 0)
    ratio_without, _, grid_without, _ = _first_plan_near_breaks(program, machine, False)
    assert grid_without.kink.size == 0
    over_with = int(np.sum(ratio > 1 + plan.TOLERANCE))
    over_without = int(np.sum(ratio_without > 1 + plan.TOLERANCE))
    assert over_without >= 5 and over_with <= over_without // 5
    assert traj is not None
    v, a, j = plan.ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + plan.TOLERANCE


def _random_tcp_keys(machine, seed, n):
    """n key poses of short TCP moves with small tilt and turn steps on ``machine`` (xyzac-trt)."""
    rng = np.random.default_rng(seed)
    joints = np.zeros((n, 5))
    joints[:, 0] = np.cumsum(rng.uniform(1, 3, n))
    joints[:, 1] = rng.uniform(-1, 1, n)
    joints[:, 2] = 20 + rng.uniform(-0.3, 0.3, n)
    joints[:, 3] = np.radians(-30 + rng.uniform(-3, 3, n))
    joints[:, 4] = np.radians(np.cumsum(rng.uniform(1, 4, n)))
    tip, quat = machine.kinematics.forward(joints)
    return KeyPoses(tip_mm=tip, quat=quat, joints=joints, tcp=True, kinematics=machine.kinematics)


def test_arc_length_is_exact_across_a_biarc_joint():
    """The speed of a biarc is only continuous where its two arcs meet: the measure splits its quadrature
    there, so a length across the joint equals scipy's adaptive quadrature told of the break."""
    from scipy.integrate import quad

    from cncmotion.interpolate.biarc import build_biarc

    machine = load_machine("xyzac-trt")
    n = 8
    keys = _random_tcp_keys(machine, 11, n)
    path = build_biarc(keys, {})
    pm = PathMeasure(path, np.full(n - 1, MEASURE_XYZ), machine.kinematics, keys.joints[0], True)
    breaks = path.curvature_breaks()
    assert pm.breaks.size == breaks.size > 0
    piece = np.clip(np.searchsorted(path.knots, breaks, side="right") - 1, 0, n - 2)
    a = np.maximum(breaks - 0.4 * (breaks - path.knots[piece]), path.knots[piece])
    b = np.minimum(breaks + 0.3 * (path.knots[piece + 1] - breaks), path.knots[piece + 1])
    got = pm.length(piece, a, b)
    speed = lambda u: float(np.linalg.norm(path(np.array([u]), 1).tip_mm[0]))
    ref = np.array([quad(speed, lo, hi, points=[br], epsabs=1e-14, epsrel=1e-13)[0] for lo, hi, br in zip(a, b, breaks)])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(pm.length(piece, b, a), -ref, rtol=1e-12, atol=1e-13)    # either direction


@pytest.mark.parametrize("seed", [2, 3, 6])
def test_biarc_over_random_tcp_blocks_is_planned_within_the_limits(seed):
    """Short TCP blocks with small turns of A and C, smoothed across every corner (corner_deg 90) at F1500:
    the biarc motion is planned, every joint within its limits (before the quadrature split at the arc
    joints, Newton's u jumped there by ~1e-7 mm and the re-planning gave up on most such programs)."""
    import cncmotion.timelaw.plan as plan
    from cncmotion.pipeline import plan_motion

    machine = load_machine("xyzac-trt")
    traj = plan_motion(_gentle_tcp_program(seed=seed, n=20, feed=1500), machine, "biarc", corner_deg=90.0)
    v, a, j = plan.ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + plan.TOLERANCE
    np.testing.assert_allclose(traj.joints[-1], traj.key_joints[-1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("machine_name, seed, tcp, interpolator", [
    ("xyzac-trt", 3, False, "subdivision"),       # quadrature across the subdivision's quintic spans
    ("ac-head", 3, False, "subdivision"),
    ("ac-head", 1, True, "biarc"),                # the second derivatives at a key read from the wrong arc
    ("thesis-ac-head", 3, False, "biarc"),
])
def test_short_random_blocks_at_f2000_are_planned_within_the_limits(machine_name, seed, tcp, interpolator):
    """Programs on which re-planning once gave up ('however slowly the path is run'): each was a jump of
    the sampled u at a grid point (quadrature across a span break) or a curvature jump at a key the planner
    did not see (both sides of a key evaluated on the next arc)."""
    import cncmotion.timelaw.plan as plan
    from cncmotion.pipeline import plan_motion

    from cncmotion.synthetic import short_block_program

    machine = load_machine(machine_name)
    traj = plan_motion(short_block_program(machine, seed, tcp=tcp, feed=2000), machine, interpolator, corner_deg=30.0)
    v, a, j = plan.ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + plan.TOLERANCE


def test_biarc_piece_end_jets_are_the_pieces_own():
    """At a key the biarc is C1 only: piece p's jets at w = 1 are the left limits (piece p's last arc), piece
    p + 1's at w = 0 the right ones; the second derivatives differ, the first agree."""
    from cncmotion.interpolate.biarc import build_biarc

    machine = load_machine("xyzac-trt")
    n = 6
    path = build_biarc(_random_tcp_keys(machine, 4, n), {})
    p = np.arange(n - 2)
    end = path.piece_jets(p, np.ones(n - 2))
    near_end = path.piece_jets(p, np.full(n - 2, 1 - 1e-7))
    start_next = path.piece_jets(p + 1, np.zeros(n - 2))
    np.testing.assert_allclose(end[0], start_next[0], atol=1e-9)
    h = np.diff(path.knots)
    np.testing.assert_allclose(end[1] / h[p, None], start_next[1] / h[p + 1, None], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(end[2], near_end[2], rtol=1e-4, atol=1e-9)
    jump = np.abs(end[2] / h[p, None] ** 2 - start_next[2] / h[p + 1, None] ** 2).max(axis=1)
    assert np.all(jump > 1e-3 * np.abs(end[2] / h[p, None] ** 2).max(axis=1))


def test_arc_length_is_exact_across_subdivision_spans():
    """A subdivision path is C2 where its quintic spans meet (its third derivative jumps): the measure's
    quadrature is split there, and a length across several spans equals scipy's adaptive quadrature."""
    from scipy.integrate import quad

    from cncmotion.interpolate.subdivision import build_subdivision

    machine = load_machine("xyzac-trt")
    n = 6
    keys = _random_tcp_keys(machine, 12, n)
    path = build_subdivision(keys, {})
    pm = PathMeasure(path, np.full(len(path.knots) - 1, MEASURE_XYZ), machine.kinematics, keys.joints[0], True)
    breaks = path.quadrature_breaks()
    assert pm.breaks.size == breaks.size > 2 * (n - 1)
    piece = np.array([0, 1, 2])
    a = path.knots[piece] + 0.13 * np.diff(path.knots)[piece]
    b = path.knots[piece] + 0.91 * np.diff(path.knots)[piece]
    speed = lambda u: float(np.linalg.norm(path(np.array([u]), 1).tip_mm[0]))
    ref = [quad(speed, lo, hi, points=breaks[(breaks > lo) & (breaks < hi)], epsabs=1e-14, epsrel=1e-13, limit=200)[0]
           for lo, hi in zip(a, b)]
    np.testing.assert_allclose(pm.length(piece, a, b), ref, rtol=1e-12, atol=1e-13)


def test_replanned_stream_is_the_paths_own_joints_sample_by_sample():
    """After re-planning (rounds that keep the unchanged part of each chain and recompute from the first
    sample that moved), every sample's joints are the inverse kinematics of the path at that sample's u, and
    every chain's samples run forward along the path: the spliced stream is one consistent motion."""
    import cncmotion.timelaw.grid as grid
    import cncmotion.timelaw.plan as plan
    from cncmotion.pipeline import plan_motion

    machine = load_machine("xyzac-trt")
    original = grid._curvature_breaks

    def no_breaks(pm, u, offset):            # without the break caps the first plan exceeds jmax: re-plans
        kink, jss = original(pm, u, offset)
        return kink[:0], jss[:0]

    grid._curvature_breaks = no_breaks
    try:
        traj = plan_motion(_gentle_tcp_program(seed=3, n=12, feed=450), machine, "biarc", {"c2": "off", "band_forced": "keys"},
                           corner_deg=90.0)    # the C1 biarc (keys, not the blended chords, where the band forces
                                               # the curve onto them): its curvature breaks are what the caps are for
    finally:
        grid._curvature_breaks = original
    assert traj.stats["replans"] > 0 and traj.stats["replan_added_s"] > 0
    v, a, j = plan.ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + plan.TOLERANCE
    for p in np.unique(traj.path_index).tolist():
        sel = np.flatnonzero(traj.path_index == p)
        assert np.all(np.diff(traj.u[sel]) >= 0)
        again = traj.paths[p].joints(traj.u[sel], machine.kinematics, traj.joints[sel[0]])
        np.testing.assert_allclose(traj.joints[sel], again, rtol=0, atol=1e-9)


def test_hermite_certification_sees_a_miss_that_is_zero_at_the_midpoint():
    """A quintic Hermite inverse whose miss is antisymmetric (zero at the interval's middle, largest near its
    thirds) is not certified: s(u) = u + e w^3 (1 - w)^3 (1 - 2 w) on [0, 1] has unit speed and no speed
    change at both ends, so the Hermite inverse is u = s, exact at the midpoint and e * 0.0033 off at the
    quarter points.  With e = 0 it is certified."""
    from cncmotion.timelaw.grid import HERMITE_TOL_ABS, _hermite_certified

    class _Wobble:
        def __init__(self, e):
            self.e = e

        def length(self, piece, u_a, u_b):
            s = lambda w: w + self.e * w ** 3 * (1 - w) ** 3 * (1 - 2 * w)
            return s(np.asarray(u_b)) - s(np.asarray(u_a))

        short_length = length                  # exact either way

    one = np.ones(1)
    args = (np.zeros(1, np.int64), 0 * one, one, 0 * one, one, one, one, 0 * one, 0 * one,
            np.full(1, np.inf))
    e = 1000 * HERMITE_TOL_ABS
    assert abs(_Wobble(e).length(0, 0.0, 0.5) - 0.5) < 1e-15 < abs(_Wobble(e).length(0, 0.0, 0.25) - 0.25)
    assert not _hermite_certified(_Wobble(e), *args)[0]
    assert _hermite_certified(_Wobble(0.0), *args)[0]


@pytest.mark.parametrize("program,machine_name,interpolator,options", [
    ("square-ac.ngc", "xyzac-trt", "linear", {}),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "biarc", {"ik": "projected"}),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected"}),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected", "scheme": "4point"}),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "linear", {}),
])
def test_hermite_screen_decides_as_the_eight_point_rule(monkeypatch, program, machine_name, interpolator, options):
    """The grid's Hermite certification, screened by the 3-point quadrature (``grid.HERMITE_SCREEN``), certifies
    exactly the intervals that the 8-point rule alone does (a negative screen sends every check to it), on
    programs of the pinned digests (tests/test_stream_hashes.py)."""
    from pathlib import Path as FilePath

    import cncmotion.timelaw.grid as grid
    from cncmotion.gcode import parse_file
    from cncmotion.pipeline import build_measures, prepare_motion

    machine = load_machine(machine_name)
    prog = parse_file(FilePath(__file__).resolve().parents[1] / "programs" / program)
    prep = prepare_motion(prog, machine, interpolator, options, None, None)
    measures, spans = build_measures(prep.blocks, prep.spans, prep.span_names, machine, prep.build, prep.opts,
                                     None)

    def certified():
        return grid._grid_and_chains(measures, spans, prep.blocks, machine, prep.limits, program)[0].hermite

    screened = certified()
    monkeypatch.setattr(grid, "HERMITE_SCREEN", -1.0)
    eight_point = certified()
    np.testing.assert_array_equal(screened, eight_point)
    assert eight_point.sum() > 0.5 * eight_point.size


def test_uneven_short_blocks_on_a_line_solve_the_interpolation_equation_in_the_first_plan():
    """21 blocks of 0.01-0.05 mm along one straight joint-space line (``tiny_block_text``'s ``line``, lines
    5120-5140 of the program ``bench_short_blocks.py --shape line`` was refused on): the subdivision path's
    speed dq/du changes 1.5-3 x between the uneven blocks, and a grid interval whose Hermite inverse was right
    at its midpoint only put samples 2e-6 mm off their planned arc length, a jerk of 2.6 x jmax in x that
    re-planning then chased for three rounds.  Now every sample lies on its planned length and the first plan
    keeps every limit."""
    import cncmotion.timelaw.plan as plan
    from cncmotion.gcode import parse_text
    from cncmotion.pipeline import plan_motion
    from cncmotion.synthetic import tiny_block_text

    machine = load_machine("xyzac-trt")
    lines = tiny_block_text(machine, 1, n_blocks=5140, feed=1000.0, shape="line").splitlines()
    text = "\n".join(lines[:2] + [f"G1 {lines[5118]} F1000"] + lines[5119:5140] + ["M2"]) + "\n"
    seen = {}
    original = plan._evaluate

    def spy(values, counts, s, chain_first, chain_last, grid, measures, *args):
        out = original(values, counts, s, chain_first, chain_last, grid, measures, *args)
        seen.setdefault("samples", out[0])
        seen.setdefault("measures", measures)
        return out

    plan._evaluate = spy
    try:
        traj = plan_motion(parse_text(text, "line.ngc"), machine, "subdivision")
    finally:
        plan._evaluate = original
    smp = seen["samples"]
    same = (smp.chain[1:] == smp.chain[:-1]) & (smp.piece[1:] == smp.piece[:-1]) & (smp.path[1:] == smp.path[:-1])
    worst = 0.0
    for p in np.unique(smp.path).tolist():
        k = np.flatnonzero(same & (smp.path[:-1] == p))
        measured = seen["measures"][p].length(smp.piece[k], smp.u[k], smp.u[k + 1])
        worst = max(worst, float(np.abs(measured - (smp.s[k + 1] - smp.s[k])).max(initial=0.0)))
    assert worst <= 2e-9
    assert traj.stats["replans"] == 0
    v, a, j = plan.ratio_components(traj.joints, machine.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + plan.TOLERANCE


def _machine_with_jerk_times(tmp_path, factor):
    """xyzac-trt with every jmax ``factor`` times larger (its FIR filter then a few periods long)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "machines"
    text = re.sub(r"(jmax_(?:mm|deg)_s3: )(\d+)", lambda m: f"{m.group(1)}{int(m.group(2)) * factor}",
                  (root / "xyzac-trt.yaml").read_text())
    (tmp_path / "linuxcnc-sim.tbl").write_text((root / "linuxcnc-sim.tbl").read_text())
    (tmp_path / "fast.yaml").write_text(text.replace("name: xyzac-trt", "name: xyzac-trt-jerk"))
    return load_machine(tmp_path / "fast.yaml")


@pytest.mark.parametrize("interpolator", ["linear", "biarc"])
def test_first_plan_keeps_a_feed_that_rises_at_a_g93_junction(tmp_path, interpolator):
    """G93 blocks of one F and different lengths have different feeds; where the feed rises at a junction
    passed at speed, the first plan keeps the slower block's feed for every step that touches it.  With
    jmax 100 x (a 3-period FIR) the filter carried the speed reached inside the first grid interval of the
    faster block back over the junction: 16 % above F in the first plan (15-25 % on the impeller), then
    re-planned.  The samples keep it at once now."""
    import cncmotion.timelaw.plan as plan
    from cncmotion.gcode import parse_text
    from cncmotion.pipeline import plan_motion

    machine = _machine_with_jerk_times(tmp_path, 100)
    text = ("G21 G90 G94 G17\nG0 X0 Y0 Z20 A-30 C0\nG93\nG1 X0.3 Y0.1 F159\nG1 X1.2 Y0.4 F159\n"
            "G1 X1.5 Y0.5 F159\nG1 X3.0 Y1.0 F159\nG94\nM2\n")
    first = []
    original = plan._feed_ratio

    def spy(*args):
        ratio = original(*args)
        first.append(float(ratio.max(initial=0.0)))
        return ratio

    plan._feed_ratio = spy
    try:
        traj = plan_motion(parse_text(text, "g93.ngc"), machine, interpolator)
    finally:
        plan._feed_ratio = original
    assert first[0] <= 1 + plan.TOLERANCE
    assert first[0] > 0.99                     # the feed is reached: the test measures something
    assert traj.stats["replans"] == 0 and traj.stats["replan_added_s"] == 0.0


def test_feed_check_holds_a_step_to_a_short_block_it_passes_whole():
    """A step from block 0 to block 2 passes block 1 whole: block 1's lower feed holds for it."""
    from types import SimpleNamespace

    from cncmotion.timelaw.checks import _feed_ratio

    values = np.array([0.0, 0.005, 0.010])            # 5 mm/s at 1 ms
    samples = SimpleNamespace(chain=np.zeros(3, np.int64), block=np.array([0, 0, 2]))
    ratio = _feed_ratio(values, samples, np.array([10.0, 1.0, 10.0]), 0.001)
    np.testing.assert_allclose(ratio, [0.0, 0.5, 5.0])


def test_a_round_plans_the_changed_chains_as_the_whole_grid_would():
    """``planned_speed_changed`` plans only the chains whose derate changed and keeps the others' x: the
    result equals ``planned_speed`` over the whole grid, bit for bit (a chain's profile is its own)."""
    import cncmotion.timelaw.plan as plan
    from cncmotion.pipeline import plan_motion
    from cncmotion.timelaw.sampling import planned_speed, planned_speed_changed

    seen = {}
    original = plan.planned_speed_changed

    def spy(grid, chains, limit, fir, machine, derate, x, changed):
        seen.setdefault("args", (grid, chains, limit, fir, machine))
        return original(grid, chains, limit, fir, machine, derate, x, changed)

    plan.planned_speed_changed = spy
    try:
        plan_motion(_gentle_tcp_program(seed=5, n=16, feed=900), load_machine("xyzac-trt"), "linear")
    finally:
        plan.planned_speed_changed = original
    grid, chains, limit, fir, machine = seen["args"]
    assert chains.n >= 4
    derate = np.ones(grid.u.shape[0])
    x0 = planned_speed(grid, chains, limit, fir, machine, derate)
    rng = np.random.default_rng(2)
    changed = np.zeros(chains.n, dtype=bool)
    changed[rng.choice(chains.n, size=2, replace=False)] = True
    changed[-1] = True
    for c in np.flatnonzero(changed).tolist():
        a, b = int(chains.first[c]), int(chains.last[c])
        derate[a:b + 1] *= rng.uniform(0.5, 1.0, size=b - a + 1)
    got = planned_speed_changed(grid, chains, limit, fir, machine, derate, x0, changed)
    want = planned_speed(grid, chains, limit, fir, machine, derate)
    assert np.array_equal(got, want)
    assert not np.array_equal(got, x0)


def test_a_late_re_planning_round_still_slows_down_locally():
    """After ``REPLAN_LOCAL`` rounds a violation is slowed by at least 0.7 over a window that grows 4 x per
    round, not over its whole chain (which cost 50-200 s of the impeller's 1200 s with jmax x 100)."""
    from types import SimpleNamespace

    from cncmotion.timelaw.plan import REPLAN_LOCAL, _slow_down

    n_grid, n_samples = 2001, 100_001
    s_grid = np.linspace(0.0, 100.0, n_grid)          # one chain of 100 mm passed at 100 mm/s
    chains = SimpleNamespace(s_key=s_grid, key_offset=np.zeros(1), of_point=np.zeros(n_grid, np.int64), n=1)
    values = np.linspace(0.0, 100.0, n_samples)
    ratio = np.zeros(n_samples)
    ratio[50_000] = 1.5                                 # one sample over, at s = 50 mm
    fir = SimpleNamespace(taps=np.array([10]))
    owner = np.arange(n_samples)
    for rounds, widest_mm in ((1, 2.0), (REPLAN_LOCAL + 1, 8.0)):
        derate = np.ones(n_grid)
        changed = _slow_down(derate, rounds, ratio, np.zeros(n_samples), None, owner, values,
                             np.array([n_samples]), chains, fir, 1e-3)
        lowered = s_grid[derate < 1.0]
        assert changed.tolist() == [True]
        assert lowered.min() > 50.0 - widest_mm and lowered.max() < 50.0 + widest_mm
    assert derate.min() <= 0.7
