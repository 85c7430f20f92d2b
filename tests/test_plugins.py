"""A new interpolator and a new output format are one module and one registry line each.

This module is both: it defines a test-only interpolator (``keyline``: straight tip lines and slerp between the
key poses, nothing but the ``base.Path`` contract's required part, so the time law takes its generic route) and a
test-only stream format (``testlines``), registers each with one line, and runs them through ``plan_motion``, the
``convert`` command and ``read_stream`` with no other change anywhere.
"""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import cli
from cncmotion.emit import StreamFormatError, read_stream
from cncmotion.emit.formats import FORMATS, Stream, StreamFormat, register_format
from cncmotion.errors import MotionError, OutputError
from cncmotion.fileio import atomic_output
from cncmotion.gcode import parse_text
from cncmotion.interpolate import (INTERPOLATORS, Interpolator, Option, option_help, register_interpolator,
                                   validate_interpolator_options)
from cncmotion.interpolate.base import KeyPoses, Path, PathPoint, checked_options
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw.plan import TOLERANCE, ratio_components

# -- the test-only interpolator: one module (this one) -------------------------------------------------------

OPTIONS = {"lead": Option(0.0, ">= 0 and < 0.5", "share of each key interval the orientation turns late")}
VALIDATIONS = []


def validate_options(options):
    VALIDATIONS.append(dict(options))
    merged = {**{k: o.default for k, o in OPTIONS.items()}, **options}
    unknown = sorted(set(merged) - set(OPTIONS))
    if unknown:
        raise MotionError(f"unknown keyline option {', '.join(unknown)}; allowed: {', '.join(OPTIONS)}")
    lead = merged["lead"]
    if isinstance(lead, bool) or not isinstance(lead, (int, float)) or not 0.0 <= lead < 0.5:
        raise MotionError(f"keyline option lead must be a number >= 0 and < 0.5 (got {lead!r})")
    return merged


class KeyLine(Path):
    """Tip on the chords, orientation by slerp over the middle (1 - 2 lead) of each key interval."""

    def __init__(self, keys: KeyPoses, lead: float):
        self.knots = np.arange(keys.n, dtype=float)
        self.tip = np.asarray(keys.tip_mm, dtype=float)
        self.quat = np.asarray(keys.quat, dtype=float)
        self.lead = lead

    def _pose(self, u):
        i = np.clip(np.floor(u).astype(int), 0, self.knots.size - 2)
        w = u - i
        s = np.clip((w - self.lead) / (1.0 - 2.0 * self.lead), 0.0, 1.0)
        smooth = s * s * (3.0 - 2.0 * s)
        tip = self.tip[i] + w[:, None] * (self.tip[i + 1] - self.tip[i])
        q0, q1 = self.quat[i], self.quat[i + 1]
        theta = np.arccos(np.clip(np.sum(q0 * q1, axis=1), -1.0, 1.0))
        sin = np.where(theta > 1e-12, np.sin(theta), 1.0)
        a = np.where(theta > 1e-12, np.sin((1 - smooth) * theta) / sin, 1 - smooth)
        b = np.where(theta > 1e-12, np.sin(smooth * theta) / sin, smooth)
        q = a[:, None] * q0 + b[:, None] * q1
        return tip, q / np.linalg.norm(q, axis=1, keepdims=True)

    def __call__(self, u, order: int = 0) -> PathPoint:
        u = np.asarray(u, dtype=float)
        flat = u.reshape(-1)
        if order == 0:
            tip, quat = self._pose(flat)
        else:                                   # differences inside each key interval (the generic route)
            h = 1e-5
            lo = np.floor(np.clip(flat, 0, self.knots[-1] - 1e-12))
            c = np.clip(flat, lo + h, lo + 1 - h)
            (t0, q0), (t1, q1), (t2, q2) = (self._pose(c + k * h) for k in (-1, 0, 1))
            if order == 1:
                tip, quat = (t2 - t0) / (2 * h), (q2 - q0) / (2 * h)
            else:
                tip, quat = (t2 - 2 * t1 + t0) / h ** 2, (q2 - 2 * q1 + q0) / h ** 2
        return PathPoint(tip.reshape(u.shape + (3,)), quat.reshape(u.shape + (4,)))


def build_keyline(keys: KeyPoses, options) -> KeyLine:
    return KeyLine(keys, checked_options(options, "keyline", validate_options)["lead"])


# -- the test-only output format: the same module --------------------------------------------------------

MAGIC = b"TESTLINES\n"


def write_testlines(path, t_s, values, meta, number_format, chunk_lines, progress):
    with atomic_output(path, "wb") as f:
        f.write(MAGIC + f"{meta.period_s!r} {','.join(meta.joint_names)}\n".encode())
        for row in values:
            f.write((" ".join(repr(float(v)) for v in row) + "\n").encode())


def read_testlines(path) -> Stream:
    lines = open(path, "rb").read().decode().splitlines()
    period, names = lines[1].split(" ")
    values = np.array([[float(x) for x in line.split(" ")] for line in lines[2:]])
    return Stream(np.arange(values.shape[0]) * float(period), values, None, "testlines", tuple(names.split(",")))


@pytest.fixture
def plugins():
    """The two registry lines, undone afterwards so that the shipped registries stay as they are."""
    VALIDATIONS.clear()
    register_interpolator(Interpolator("keyline", __name__, "build_keyline", "chords and slerp (test only)"))
    register_format(StreamFormat("testlines", ".tl", MAGIC, write_testlines, read_testlines, "test only"))
    yield
    del INTERPOLATORS["keyline"], FORMATS["testlines"]


PROGRAM = "G21 G94 G1 X10 Y5 A-10 F600\nX20 Y10 A-20 C30\nX30 Y12 A-15 C60\nG0 Z5\nM2\n"


def test_a_registered_interpolator_plans_within_the_limits_with_options_checked_once(plugins):
    machine = load_machine("xyzac-trt")
    traj = plan_motion(parse_text(PROGRAM, "plugin.ngc"), machine, "keyline", {"lead": 0.2})
    assert traj.interpolator == "keyline"
    assert len(VALIDATIONS) == 1                              # once per program, not once per run
    v, a, j = ratio_components(traj.joints, traj.period_s, machine.vmax, machine.amax, machine.jmax)
    assert max(v.max(), a.max(), j.max()) <= 1 + TOLERANCE
    final = machine.program_to_joints(np.array([[30, 12, 5, -15, 0, 60]], float), False)[0]
    np.testing.assert_allclose(traj.joints[-1], final, atol=1e-9)
    assert "keyline.lead  >= 0 and < 0.5" in option_help(["keyline"])
    with pytest.raises(MotionError, match="keyline option lead must be"):
        validate_interpolator_options("keyline", {"lead": 0.7})


def test_convert_writes_a_registered_format_with_a_registered_interpolator(plugins, tmp_path):
    out = tmp_path / "plugin.tl"
    program = tmp_path / "plugin.ngc"
    program.write_text(PROGRAM)
    result = CliRunner().invoke(cli, ["convert", str(program), "-m", "xyzac-trt", "-i", "keyline",
                                      "-O", "keyline.lead=0.1", "-f", "testlines", "-o", str(out), "-q"])
    assert result.exit_code == 0, result.output
    assert out.read_bytes().startswith(MAGIC)
    stream = read_stream(out)                                  # detected by its first bytes
    assert stream.fmt == "testlines" and stream.joint_names == ("x", "y", "z", "a", "c")
    reference = plan_motion(parse_text(PROGRAM, str(program)), load_machine("xyzac-trt"), "keyline", {"lead": 0.1})
    np.testing.assert_array_equal(stream.values, reference.joints_out())
    help_text = CliRunner().invoke(cli, ["convert", "--help"]).output
    assert "keyline" in help_text and "testlines" in help_text


def test_without_the_registry_lines_neither_exists(tmp_path):
    assert "keyline" not in INTERPOLATORS and "testlines" not in FORMATS
    with pytest.raises(MotionError, match="unknown interpolator 'keyline'"):
        validate_interpolator_options("keyline", {})
    path = tmp_path / "x.tl"
    path.write_bytes(MAGIC + b"0.001 x\n1.0\n")
    with pytest.raises(StreamFormatError, match="not a stream file cncmotion writes"):
        read_stream(path)


def test_both_registries_refuse_a_name_twice_and_list_the_known_names_in_their_order(plugins):
    """One ``registry.Registry`` behind both: a second entry of a name is refused (the interpolator's naming the
    module that has it), a format whose first bytes clash is refused before it is stored, and an unknown name
    lists the known ones (interpolators sorted, formats as registered: halstreamer first)."""
    with pytest.raises(MotionError, match=f"interpolator 'keyline' is registered already \\(by {__name__}\\)"):
        register_interpolator(Interpolator("keyline", "elsewhere", "build", "a second one"))
    assert INTERPOLATORS["keyline"].module == __name__
    with pytest.raises(OutputError, match="stream format 'testlines' is registered already$"):
        register_format(StreamFormat("testlines", ".tl2", b"other", write_testlines, read_testlines, "again"))
    with pytest.raises(OutputError, match="do not tell it from halstreamer"):
        register_format(StreamFormat("hashed", ".h", b"#!", write_testlines, read_testlines, "clashes"))
    assert "hashed" not in FORMATS
    assert INTERPOLATORS.names() == ["biarc", "keyline", "linear", "subdivision"]
    assert FORMATS.names() == ["halstreamer", "csv", "npy", "npz", "testlines"]
    with pytest.raises(MotionError, match="unknown interpolator 'spline'; expected one of biarc, keyline, linear, "
                                          "subdivision$"):
        INTERPOLATORS.entry("spline")
    with pytest.raises(OutputError, match="unknown stream format 'hal'; expected one of halstreamer, csv, npy, npz, "
                                          "testlines$"):
        FORMATS.entry("hal")
