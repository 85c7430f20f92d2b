"""The subdivision interpolator's 6-point scheme (option ``scheme: 6point``): the rule, its C2 limit, the end ghosts,
the certified bound and the C2 evaluation (``interpolate/subdivision/schemes.py``)."""

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from cncmotion.errors import MotionError
from cncmotion.interpolate import validate_interpolator_options
from cncmotion.interpolate.subdivision import (build_subdivision, extended_polygon, make_scheme, subdivision_curve,
                                               validate_options)
from cncmotion.interpolate.subdivision.schemes import SIX_ACCEL, SIX_TANGENT, SIX_WEIGHTS

from test_subdivision import _vertices, impeller_runs, random_keys, reference_limit, uneven_keys

SIX = {"scheme": "6point", "grade": 0}


def six_rounds(points, rounds):
    """``rounds`` plain rounds of the 6-point rule on the extended polygon; the part over [0, n-1]."""
    sch = make_scheme("6point", 1.0 / 16.0)
    ref = np.asarray(points, dtype=float)
    for _ in range(rounds):
        ref = sch.refine_open(ref)
    return ref


def local_matrix(weights, m=4):
    """The (2m+1) x (2m+1) local subdivision matrix of vertex 0 for a 6-point mask on p_{i-2} .. p_{i+3}."""
    s = np.zeros((2 * m + 1, 2 * m + 1))
    for j in range(-m, m + 1):
        if j % 2 == 0:
            s[j + m, j // 2 + m] = 1.0
        else:
            i = (j - 1) // 2
            for weight, offset in zip(weights, range(-2, 4)):
                s[j + m, i + offset + m] += weight
    return s


# ------------------------------------------------------------------------------------ the rule

def test_a_round_keeps_old_points_and_inserts_by_the_dubuc_deslauriers_weights():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(12, 8))
    q = make_scheme("6point", 1.0 / 16.0).refine_open(p)
    np.testing.assert_array_equal(q[0::2], p)
    i = np.arange(2, 12 - 3)
    want = (3 * (p[i - 2] + p[i + 3]) - 25 * (p[i - 1] + p[i + 2]) + 150 * (p[i] + p[i + 1])) / 256
    np.testing.assert_allclose(q[2 * i + 1], want, atol=1e-14)
    # Eq. 4.7 generalised: an affine combination of the midpoints S, T, U of the three symmetric pairs
    s_mid, t_mid, u_mid = 0.5 * (p[i] + p[i + 1]), 0.5 * (p[i - 1] + p[i + 2]), 0.5 * (p[i - 2] + p[i + 3])
    np.testing.assert_allclose(q[2 * i + 1], (300 * s_mid - 50 * t_mid + 6 * u_mid) / 256, atol=1e-14)
    # Weissman's family at t = 3/256
    t = 3 / 256
    np.testing.assert_allclose(SIX_WEIGHTS, [t, -(1 / 16 + 3 * t), 9 / 16 + 2 * t, 9 / 16 + 2 * t,
                                             -(1 / 16 + 3 * t), t], atol=1e-17)


def test_quintics_are_reproduced_by_a_round():
    x = np.arange(-6.0, 7.0)
    q = make_scheme("6point", 1.0 / 16.0).refine_open(x ** 5 - 2 * x ** 3 + x)
    fine = np.arange(-6.0, 6.5, 0.5)
    inner = slice(6, -6)             # new points whose six neighbours are all given
    np.testing.assert_allclose(q[inner], (fine ** 5 - 2 * fine ** 3 + fine)[inner], rtol=1e-13, atol=1e-10)
    assert abs(q[1] - (fine[1] ** 5 - 2 * fine[1] ** 3 + fine[1])) > 1.0      # the clamped end is wrong, and cut


def test_spectrum_is_that_of_a_c2_scheme_and_the_stencils_are_its_eigenvectors():
    """9 x 9 local matrix: 1, 1/2, 1/4 simple and the rest below 1/4 (the 4-point one has 1/4 twice: not C2);
    SIX_TANGENT and SIX_ACCEL are its left eigenvectors for 1/2 and 1/4, exact on 1, x, ..., x^5."""
    six = local_matrix(SIX_WEIGHTS)
    ev = np.sort(np.abs(np.linalg.eigvals(six)))[::-1]
    np.testing.assert_allclose(ev[:3], [1.0, 0.5, 0.25], atol=1e-12)
    assert ev[3] < 0.25 - 0.1
    four = local_matrix([0.0, -1 / 16, 9 / 16, 9 / 16, -1 / 16, 0.0])
    ev4 = np.sort(np.abs(np.linalg.eigvals(four)))[::-1]
    np.testing.assert_allclose(ev4[2:4], [0.25, 0.25], atol=1e-7)
    np.testing.assert_allclose(SIX_TANGENT @ six, 0.5 * SIX_TANGENT, atol=1e-15)
    np.testing.assert_allclose(SIX_ACCEL @ six, 0.25 * SIX_ACCEL, atol=1e-14)
    x = np.arange(-4, 5)
    for k in range(6):
        # exactly, in rationals
        tangent = sum(Fraction(c).limit_denominator(10 ** 4) * int(v) ** k for c, v in zip(SIX_TANGENT, x))
        accel = sum(Fraction(c).limit_denominator(10 ** 4) * int(v) ** k for c, v in zip(SIX_ACCEL, x))
        assert tangent == (1 if k == 1 else 0) and accel == (2 if k == 2 else 0)


def test_second_differences_of_refined_points_converge_for_6_point_and_not_for_4_point():
    """The numerical C2 check: 4^k times the level-k second differences settle (and neighbouring ones approach each
    other) for the 6-point scheme; for the 4-point one (C1, Hoelder 2-) their maximum grows by about the same
    amount every two rounds and neighbours stay apart."""
    rng = np.random.default_rng(1)
    pts = np.cumsum(rng.normal(size=(9, 2)), axis=0)
    figures = {}
    for name in ("4point", "6point"):
        sch = make_scheme(name, 1.0 / 16.0)
        ext = extended_polygon(pts, 1.0 / 16.0, "tangent", scheme=name)
        rows = []
        for rounds in (6, 8, 10):
            ref = ext
            for _ in range(rounds):
                ref = sch.refine_open(ref)
            first = sch.margin << rounds
            ref = ref[first:first + 8 * (1 << rounds) + 1]
            d2 = (ref[:-2] - 2 * ref[1:-1] + ref[2:]) * 4.0 ** rounds
            rows.append((np.abs(d2).max(), np.abs(np.diff(d2, axis=0)).max()))
        figures[name] = np.array(rows)
    six, four = figures["6point"], figures["4point"]
    assert abs(six[2, 0] - six[1, 0]) < 0.5 * abs(six[1, 0] - six[0, 0])          # settles
    assert six[2, 1] < 0.4 * six[1, 1] < 0.4 ** 2 * six[0, 1] * 1.01                # jumps shrink (2^(-2 * 0.83))
    assert four[2, 0] - four[1, 0] > 0.8 * (four[1, 0] - four[0, 0]) > 0.5          # grows on
    assert four[2, 1] > 0.9 * four[0, 1]                                             # neighbours stay apart


# -------------------------------------------------------------------------------- ends and keys

def test_cubic_with_its_end_tangents_is_reproduced_up_to_the_ends():
    rng = np.random.default_rng(5)
    coef = rng.normal(size=(4, 8))
    cubic = lambda u, d=0: sum(  # noqa: E731
        (np.prod(np.arange(k - d + 1, k + 1)) if d else 1.0) * coef[k] * np.asarray(u)[..., None] ** (k - d)
        for k in range(d, 4))
    for n in (2, 3, 4, 9):
        pts = cubic(np.arange(n, dtype=float))
        curve = subdivision_curve(pts, "6point", tol=1e-3, start_tangent=cubic(0.0, 1), end_tangent=cubic(n - 1.0, 1))
        u = np.linspace(0.0, n - 1, 97)
        np.testing.assert_allclose(curve(u), cubic(u), atol=1e-9)
        np.testing.assert_allclose(curve(u, 1), cubic(u, 1), atol=1e-8)
        np.testing.assert_allclose(curve(u, 2), cubic(u, 2), atol=1e-7)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 11])
def test_end_tangents_are_exact_and_every_key_is_interpolated(n):
    rng = np.random.default_rng(n)
    pts = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    t0, t1 = rng.normal(size=3), rng.normal(size=3)
    ext = extended_polygon(pts, 1.0 / 16.0, "tangent", t0, t1, scheme="6point")
    assert ext.shape == (n + 8, 3)
    np.testing.assert_array_equal(ext[4:4 + n], pts)
    np.testing.assert_allclose(SIX_TANGENT @ ext[0:9], t0, atol=1e-12)
    np.testing.assert_allclose(SIX_TANGENT @ ext[n - 1:n + 8], t1, atol=1e-12)
    curve = subdivision_curve(pts, "6point", tol=1e-6, start_tangent=t0, end_tangent=t1)
    np.testing.assert_array_equal(curve(np.arange(n, dtype=float)), pts)
    np.testing.assert_allclose(curve(np.array([0.0, n - 1.0]), 1), np.stack((t0, t1)), atol=1e-10)


@pytest.mark.parametrize("position", ["screw", "separate"])
def test_pose_path_passes_through_keys_with_the_end_velocities(position):
    keys = random_keys(1)
    start = np.array([0.1, -0.2, 0.3, 5.0, -1.0, 2.0])
    end = np.array([-0.3, 0.0, 0.2, 1.0, 4.0, -3.0])
    path = build_subdivision(keys, {**SIX, "position": position, "start_velocity": start, "end_velocity": end})
    point = path(path.knots)
    np.testing.assert_array_equal(point.tip_mm, keys.tip_mm)
    np.testing.assert_array_equal(point.quat, keys.quat)
    for u, want in ((0.0, start), (keys.n - 1.0, end)):
        omega, _ = path.dual_velocity(u)
        np.testing.assert_allclose(omega, want[:3], atol=1e-9)
        np.testing.assert_allclose(path(u, 1).tip_mm, want[3:], atol=1e-8)


# ---------------------------------------------------------------------------------- the bound

def test_component_bound_holds_on_a_wiggly_curve():
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(14, 2)) * np.array([1.0, 30.0])
    for tol in (1e-3, 1e-6):
        curve = subdivision_curve(pts, "6point", tol=tol)
        rounds = int(curve.levels.max()) + 3
        ref = six_rounds(extended_polygon(pts, 1.0 / 16.0, "tangent", scheme="6point"), rounds)
        first = 4 << rounds
        ref = ref[first:first + 13 * (1 << rounds) + 1]
        u = np.arange(ref.shape[0]) / float(1 << rounds)
        span = np.minimum(np.floor(u).astype(int), 12)
        err = np.linalg.norm(curve(u) - ref, axis=1)
        assert np.all(err <= curve.bounds[span, 0] + 1e-12) and np.all(curve.bounds[:, 0] <= tol)


# ------------------------------------------------------------------------------ C2 evaluation

@pytest.mark.parametrize("position", ["screw", "separate"])
def test_evaluated_second_derivative_at_the_refined_points_is_the_limit_s(position):
    """C2 across span joints and keys: test_subdivision.test_second_derivative_continuous_at_refined_points_and_keys.
    Here: the second derivative the curve takes at its points is the limit's, which finer second differences
    approach (the 4-point scheme has none to approach)."""
    keys = uneven_keys()
    path = build_subdivision(keys, {**SIX, "position": position})
    v = _vertices(path)
    scale = np.abs(path(np.linspace(0, 6, 601), 2).tip_mm).max()
    nodes = v[v < keys.n - 1]
    at = path(nodes, 2).tip_mm
    errors = []
    for rounds in (int(path.levels.max()) + 4, int(path.levels.max()) + 6):
        _, ref_tip, _ = reference_limit(keys, {**SIX, "position": position}, rounds)
        j = np.round(nodes * (1 << rounds)).astype(int)
        d2 = (ref_tip[j - 1] - 2 * ref_tip[j] + ref_tip[j + 1]) * 4.0 ** rounds
        errors.append(np.abs(at - d2).max())
    assert errors[1] < 0.5 * errors[0] and errors[1] < 1e-2 * scale


def test_joint_curvature_is_continuous_and_lower_than_the_4_point_one_on_the_impeller():
    """The real program: J_ss (joints' second derivative in the feed measure) on both sides of every span joint and
    key of the run holding line 248, and its steepest change (what the jerk limit reads), 4-point against 6-point."""
    from cncmotion.blocks.segment import run_keys
    from cncmotion.timelaw.measure import PathMeasure

    machine, blocks, runs = impeller_runs()
    b = int(np.flatnonzero(blocks.line == 248)[0])
    r = int(np.flatnonzero((runs.first <= b) & (runs.stop > b))[0])
    f, s = int(runs.first[r]), int(runs.stop[r])
    keys = run_keys(blocks, machine, f, s)
    steepest = {}
    for name in ("4point", "6point"):
        path = build_subdivision(keys, {"scheme": name})
        pm = PathMeasure(path, blocks.measure[f:s], machine.kinematics, keys.joints[0], keys.tcp)
        lo, hi = pm.knots[b - f - 3], pm.knots[b - f + 4]

        def jss(u):
            piece = np.clip(np.searchsorted(pm.knots, u, side="right") - 1, 0, pm.n_pieces - 1)
            _, j1, j2 = pm.jets(piece, u)
            sigma, dsigma = pm.speed(piece, u, with_derivative=True)
            return (j2 - j1 / sigma[:, None] * dsigma[:, None]) / (sigma * sigma)[:, None], sigma

        joints_u = np.concatenate((path.quadrature_breaks(), pm.knots))
        joints_u = joints_u[(joints_u > lo) & (joints_u < hi)]
        left, _ = jss(joints_u - 1e-7)
        right, _ = jss(joints_u + 1e-7)
        u = np.linspace(lo, hi, 3001)
        dense, sigma = jss(u)
        peak = np.abs(dense).max()
        if name == "6point":
            assert np.abs(left - right).max() < 1e-3 * peak
        ds = np.diff(u) * 0.5 * (sigma[1:] + sigma[:-1])
        steepest[name] = (np.abs(np.diff(dense, axis=0)) / ds[:, None]).max()
    assert steepest["6point"] < 0.2 * steepest["4point"]      # measured: about 180 against 3000 (joint Z, 1/mm^2)


# ----------------------------------------------------------------------------------- options

def test_scheme_option_is_checked_and_reaches_the_machine_and_cli_schemas():
    assert validate_options({"scheme": "6point"})["scheme"] == "6point"
    assert validate_interpolator_options("subdivision", {"scheme": "4point"})["scheme"] == "4point"
    with pytest.raises(MotionError, match="scheme must be one of 4point, 6point"):
        validate_options({"scheme": "8point"})
    assert validate_options({"scheme": "6point", "w": 1.0 / 16.0})["scheme"] == "6point"   # the default: no effect
    with pytest.raises(MotionError, match="w is the 4-point scheme's.*scheme: 4point"):
        validate_options({"scheme": "6point", "w": 0.05})
    with pytest.raises(MotionError, match="ends must be tangent with scheme: 6point"):
        validate_options({"scheme": "6point", "ends": "double"})
    with pytest.raises(MotionError, match="double ends are the 4-point scheme's"):
        subdivision_curve(np.zeros((4, 2)), "6point", ends="double")


def test_scheme_from_the_command_line_and_the_machine_yaml_reaches_the_motion(tmp_path):
    """-O subdivision.scheme=4point and interpolation.subdivision.scheme in a machine YAML select the scheme (the
    streams differ from the default 6-point one's), the report names it, a bad value is refused with no output."""
    import json

    from click.testing import CliRunner

    from cncmotion.cli import cli
    from cncmotion.emit import read_stream

    program = tmp_path / "part.ngc"
    program.write_text("G21 G90 G94\nG0 X0 Y0 Z0\nG1 X5 Y1 F900\nG1 X9 Y4 C20\nG1 X12 Y9 C35\nG1 X13 Y15 C60\nM2\n")
    machine = (Path(__file__).resolve().parents[1] / "machines" / "xyzac-trt.yaml").read_text()
    assert "  subdivision: {}" in machine
    yaml_4point = tmp_path / "four.yaml"
    yaml_4point.write_text(machine.replace("  subdivision: {}", "  subdivision: {scheme: 4point}"))

    def convert(out, *extra):
        r = CliRunner().invoke(cli, ["convert", str(program), "-i", "subdivision", "-f", "csv", "-o", str(out),
                                     "--report", str(out) + ".report", "-q", *extra])
        return r, (read_stream(str(out), "csv").values if r.exit_code == 0 else None)

    r6, six = convert(tmp_path / "six.csv", "-m", "xyzac-trt")
    r4, four = convert(tmp_path / "four.csv", "-m", "xyzac-trt", "-O", "subdivision.scheme=4point")
    ry, from_yaml = convert(tmp_path / "yaml.csv", "-m", str(yaml_4point))
    assert r6.exit_code == r4.exit_code == ry.exit_code == 0, (r6.output, r4.output, ry.output)
    assert json.loads((tmp_path / "four.csv.report").read_text())["options"] == {"scheme": "4point"}
    np.testing.assert_array_equal(four, from_yaml)
    assert four.shape != six.shape or np.abs(four - six).max() > 1e-6
    np.testing.assert_allclose(six[-1], four[-1], atol=1e-9)                  # both end on the programmed pose
    bad, _ = convert(tmp_path / "bad.csv", "-m", "xyzac-trt", "-O", "subdivision.scheme=5point")
    assert bad.exit_code != 0 and "4point, 6point" in str(bad.exception) and not (tmp_path / "bad.csv").exists()
