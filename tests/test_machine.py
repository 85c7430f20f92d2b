"""Machine YAMLs: shipped ones load by name and path, errors name file / key / value, program_to_joints,
limits and rates, and the ``cncmotion machines`` command."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cncmotion.errors import KinematicsError, MachineError
from cncmotion.machine import load_machine, machine_dirs, shipped_machines

ROOT = Path(__file__).resolve().parents[1]
MACHINES = ROOT / "machines"


def test_shipped_by_name_and_by_path_are_the_same():
    names = [n for n, _ in shipped_machines()]
    assert names == sorted(names) and {"xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head"} <= set(names)
    for name, path in shipped_machines():
        by_name = load_machine(name)
        by_path = load_machine(str(path))
        assert by_name.name == by_path.name == name
        assert np.array_equal(by_name.vmax, by_path.vmax)
    assert machine_dirs()[0] == MACHINES



def test_loading_a_machine_imports_only_the_interpolators_whose_sections_have_keys(tmp_path):
    """An empty ``interpolation.<name>`` mapping holds the defaults and imports nothing (a linear conversion then
    does not import biarc or subdivision); one with keys is checked by its interpolator, which is imported."""
    text = (MACHINES / "xyzac-trt.yaml").read_text()
    assert "  biarc: {}" in text and "  subdivision: {}" in text
    weighted = tmp_path / "weighted.yaml"
    weighted.write_text(text.replace("  biarc: {}", "  biarc: {weight: 2}"))
    code = ("import sys\nfrom cncmotion.machine import load_machine\n"
            "for path in sys.argv[1:]:\n"
            "    load_machine(path)\n"
            "    print([m in sys.modules for m in ('cncmotion.interpolate.biarc', 'cncmotion.interpolate.subdivision')])\n")
    out = subprocess.run([sys.executable, "-c", code, str(MACHINES / "xyzac-trt.yaml"), str(weighted)],
                         capture_output=True, text=True, check=True).stdout.splitlines()
    assert out == ["[False, False]", "[True, False]"]
    with pytest.raises(MachineError, match="interpolation.biarc.weight"):
        weighted.write_text(text.replace("  biarc: {}", "  biarc: {weight: -1}"))
        load_machine(str(weighted))

def test_xyzac_trt_is_the_linuxcnc_sim():
    m = load_machine("xyzac-trt")
    assert m.joint_names == ("x", "y", "z", "a", "c") and m.program_axes == m.joint_names
    assert list(m.rotary) == [False, False, False, True, True]
    assert np.allclose(m.pos_min, [-200, -100, -120, np.radians(-100), np.radians(-36000)])
    assert np.allclose(m.pos_max, [200, 100, 120, np.radians(50), np.radians(36000)])
    assert np.allclose(m.vmax, [20, 20, 20, np.radians(30), np.radians(30)])
    assert np.allclose(m.amax, [300, 300, 300, np.radians(300), np.radians(300)])
    assert np.all(m.jmax > 0) and np.allclose(m.rapid_vmax, m.vmax)
    assert m.period_s == 1e-3
    assert m.tcp_on_codes == ("M428",) and m.tcp_off_codes == ("M429",) and m.tcp_default is False
    assert set(m.interpolation) >= {"corner_deg", "biarc", "subdivision"}
    assert isinstance(m.interpolation["biarc"], dict)


# -- errors --------------------------------------------------------------------------------------------

def _write(tmp_path, text_or_data, name="m.yaml"):
    p = tmp_path / name
    p.write_text(text_or_data if isinstance(text_or_data, str) else yaml.safe_dump(text_or_data, sort_keys=False))
    return p


def _base():
    return yaml.safe_load((MACHINES / "xyzac-trt.yaml").read_text())


def _error(tmp_path, data) -> str:
    p = _write(tmp_path, data)
    with pytest.raises(MachineError) as exc:
        load_machine(p)
    msg = str(exc.value)
    assert msg.startswith(str(p) + ": "), msg
    return msg


@pytest.mark.parametrize("mutate, key, words", [
    (lambda d: d["joints"]["a"].__setitem__("vmax_deg_sec", 30), "joints.a.vmax_deg_sec", ["unknown key", "vmax_deg_s"]),
    (lambda d: d.__setitem__("contoller", {}), "contoller", ["unknown key", "controller"]),
    (lambda d: d["kinematics"].__setitem__("pivot_mm", 3), "kinematics.pivot_mm", ["unknown key", "table_axes"]),
    (lambda d: d["kinematics"]["table_axes"][0].__setitem__("dir", [1, 0, 0]), "kinematics.table_axes[0].dir",
     ["unknown key", "direction"]),
    (lambda d: d["joints"]["x"].__setitem__("vmax_deg_s", 3), "joints.x.vmax_deg_s", ["unknown key", "vmax_mm_s"]),
])
def test_unknown_keys_are_errors(tmp_path, mutate, key, words):
    d = _base()
    mutate(d)
    msg = _error(tmp_path, d)
    assert f": {key}: " in msg
    for w in words:
        assert w in msg


@pytest.mark.parametrize("mutate, key, words", [
    (lambda d: d["joints"]["a"].__setitem__("vmax_deg_s", -5), "joints.a.vmax_deg_s", ["> 0", "-5"]),
    (lambda d: d["joints"]["x"].__setitem__("amax_mm_s2", "fast"), "joints.x.amax_mm_s2", ["number", "'fast'"]),
    (lambda d: d["joints"]["x"].__setitem__("max_mm", -300), "joints.x.max_mm", ["greater than min_mm", "-300"]),
    (lambda d: d["controller"].__setitem__("period_ms", 0), "controller.period_ms", [">= 0.01", "got 0"]),
    (lambda d: d["kinematics"].__setitem__("type", "delta"), "kinematics.type", ["one of", "trt", "'delta'"]),
    (lambda d: d["kinematics"]["table_axes"][0].__setitem__("direction", [0, 0, 0]),
     "kinematics.table_axes[0].direction", ["non-zero", "[0, 0, 0]"]),
    (lambda d: d["kinematics"]["table_axes"][1].__setitem__("direction", [2, 0, 0]),
     "kinematics.table_axes", ["parallel"]),
    (lambda d: d["kinematics"]["table_axes"][0].__setitem__("joint", "x"), "kinematics.table_axes[0].joint",
     ["linear"]),
    (lambda d: d["kinematics"]["table_axes"][0].__setitem__("joint", "q"), "kinematics.table_axes[0].joint",
     ["one of the joints", "'q'"]),
    (lambda d: d["program"].__setitem__("tcp_on_codes", ["G43"]), "program.tcp_on_codes", ["'G43'", "G43.4"]),
    (lambda d: d["program"].__setitem__("tcp_default", "yes"), "program.tcp_default", ["true or false", "'yes'"]),
    (lambda d: d["interpolation"].__setitem__("biarc", [1, 2]), "interpolation.biarc", ["mapping", "[1, 2]"]),
    (lambda d: d["interpolation"].__setitem__("corner_deg", 200), "interpolation.corner_deg", ["<= 180", "200"]),
    (lambda d: d["joints"]["c"].__setitem__("program_axis", "a"), "joints.c.program_axis", ["already", "'a'"]),
    (lambda d: d["joints"]["a"].__setitem__("rapid_deg_s", 60), "joints.a.rapid_deg_s", ["<= vmax_deg_s", "60"]),
])
def test_bad_values_name_key_value_and_allowed(tmp_path, mutate, key, words):
    d = _base()
    mutate(d)
    msg = _error(tmp_path, d)
    assert f": {key}: " in msg, msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("mutate, key", [
    (lambda d: d.pop("joints"), "joints"),
    (lambda d: d.pop("kinematics"), "kinematics"),
    (lambda d: d["controller"].pop("rapid_mm_s"), "controller.rapid_mm_s"),
    (lambda d: d["joints"]["y"].pop("jmax_mm_s3"), "joints.y.jmax_mm_s3"),
    (lambda d: d["joints"]["y"].pop("min_mm"), "joints.y.min_mm"),
    (lambda d: d["kinematics"]["table_axes"][1].pop("point_mm"), "kinematics.table_axes[1].point_mm"),
])
def test_missing_keys_are_errors(tmp_path, mutate, key):
    d = _base()
    mutate(d)
    msg = _error(tmp_path, d)
    assert f": {key}: required key is missing" in msg, msg


def test_thesis_head_needs_an_explicit_tool_direction(tmp_path):
    d = yaml.safe_load((MACHINES / "thesis-ac-head.yaml").read_text())
    d["kinematics"].pop("tool_direction")
    assert ": kinematics.tool_direction: required key is missing" in _error(tmp_path, d)


def test_yaml_syntax_duplicates_and_non_mappings(tmp_path):
    text = (MACHINES / "xyzac-trt.yaml").read_text()
    dup = text.replace("controller:\n", "controller:\n  period_ms: 2\n", 1)
    msg = _error(tmp_path, dup)
    assert "duplicate key 'period_ms'" in msg and "line" in msg
    assert "invalid YAML" in _error(tmp_path, "joints: [1, 2\n")
    assert "(top level): must be a mapping" in _error(tmp_path, "- 1\n- 2\n")
    # no arbitrary object construction (safe loading)
    assert "name: tags are not allowed" in _error(tmp_path, "name: !!python/object/apply:os.system ['true']\n")


def test_missing_file_and_unknown_name():
    with pytest.raises(MachineError, match="no such file; shipped machines: .*xyzac-trt"):
        load_machine("/nonexistent/m.yaml")
    with pytest.raises(MachineError, match="no shipped machine of that name"):
        load_machine("xyzac-trtt")


def test_unlimited_rotary_and_defaults(tmp_path):
    d = _base()
    d["joints"]["c"].pop("min_deg")
    d["joints"]["c"].pop("max_deg")
    d.pop("interpolation")
    d.pop("program")
    d["controller"].pop("period_ms")
    m = load_machine(_write(tmp_path, d))
    assert m.pos_min[4] == -np.inf and m.pos_max[4] == np.inf
    assert m.period_s == 1e-3 and m.tcp_default is False and m.tcp_on_codes == ("G43.4", "G43.5")
    assert m.interpolation["corner_deg"] == 30.0 and m.interpolation["biarc"] == {}
    m.check_limits(np.array([[0, 0, 0, 0, 1e6]]))


# -- program coordinates, limits, rates ---------------------------------------------------------------

def test_program_to_joints_joint_mode_and_tcp_mode():
    m = load_machine("xyzbc-trt")
    kin = m.kinematics
    end = np.array([[10.0, 5.0, -3.0, 0.0, -20.0, 390.0],
                    [10.0, 5.0, -3.0, 99.0, -20.0, 390.0]])
    joints = m.program_to_joints(end, np.array([False, True]))
    # joint mode: program b, c (columns 4, 5) are the joints, degrees converted; A is ignored (no such joint)
    assert np.allclose(joints[0], [10, 5, -3, np.radians(-20), np.radians(390)])
    # TCP mode: the rotary joints as programmed, the tool tip where the program says
    assert np.allclose(joints[1, 3:], joints[0, 3:])
    tip, _ = kin.forward(joints[1])
    assert np.allclose(tip, [10, 5, -3])
    assert not np.allclose(joints[1, :3], joints[0, :3])
    with pytest.raises(KinematicsError, match="shape"):
        m.program_to_joints(end[:, :5], False)


def test_check_limits_names_joint_value_limit_and_sample():
    m = load_machine("xyzac-trt")
    j = np.zeros((10, 5))
    m.check_limits(j)
    j[7, 3] = np.radians(55.0)
    with pytest.raises(KinematicsError, match=r"sample 7: joint a = 55 deg is above its maximum 50 deg"):
        m.check_limits(j)
    j[7, 3] = 0
    j[2, 1] = -100.5
    with pytest.raises(KinematicsError, match=r"sample 12: joint y = -100.5 mm is below its minimum -100 mm") as exc:
        m.check_limits(j, first_sample=10)
    assert exc.value.sample == 12
    j[2, 1] = np.nan
    with pytest.raises(KinematicsError, match="joint y is nan"):
        m.check_limits(j)


def test_joint_rates_and_warnings():
    m = load_machine("xyzac-trt")
    t = np.arange(1000) * m.period_s
    j = np.zeros((1000, 5))
    j[:, 0] = 19.0 * t                      # within 20 mm/s
    j[:, 4] = np.radians(45.0) * t          # 45 deg/s > 30
    rates = m.joint_rates(j)
    assert np.allclose(rates[1:, 0], 19.0) and rates[0, 0] == 0
    over = m.rate_exceeded(j)
    assert not over[:, 0].any() and over[1:, 4].all()
    (w,) = m.rate_warnings(j)
    assert w.startswith("joint c: demanded velocity 45 deg/s exceeds its limit 30 deg/s at 999 samples")


def test_output_units_round_trip():
    m = load_machine("ac-head")
    j = np.array([1.0, 2.0, 3.0, np.pi / 2, -np.pi])
    out = m.joints_to_output(j)
    assert np.allclose(out, [1, 2, 3, 90, -180]) and m.output_units == ("mm", "mm", "mm", "deg", "deg")
    assert np.allclose(m.joints_from_output(out), j)


# -- the command ---------------------------------------------------------------------------------------

def _run(*args):
    return subprocess.run([sys.executable, "-m", "cncmotion", "machines", *args], capture_output=True, text=True,
                          timeout=60)


def test_machines_command_lists_and_checks(tmp_path):
    r = _run()
    assert r.returncode == 0, r.stderr
    for name in ("xyzac-trt", "xyzbc-trt", "ac-head", "thesis-ac-head"):
        assert any(line.split()[0] == name for line in r.stdout.splitlines())
    r = _run("check", str(MACHINES / "ac-head.yaml"), "xyzac-trt")
    assert r.returncode == 0 and r.stdout.count(": ok") == 2
    d = _base()
    d["joints"]["a"]["vmax_deg_s"] = -5
    bad = _write(tmp_path, d, "bad.yaml")
    r = _run("check", str(bad))
    assert r.returncode == 1
    assert f"{bad}: joints.a.vmax_deg_s: must be > 0 (got -5)" in r.stderr
    r = _run("check", "-q", str(MACHINES / "xyzac-trt.yaml"))
    assert r.returncode == 0 and r.stdout == ""


def _keys(data, out):
    if isinstance(data, dict):
        for k, v in data.items():
            out.add(k)
            _keys(v, out)
    elif isinstance(data, list):
        for v in data:
            _keys(v, out)
    return out


def test_readme_documents_every_key_the_shipped_machines_use():
    readme = re.sub(r"```.*?```", "", (MACHINES / "README.md").read_text(), flags=re.S)
    documented = set()
    for cell in re.findall(r"`([^`]+)`", readme):
        documented.update(re.findall(r"[a-z_0-9]+", cell))
    for _, path in shipped_machines():
        data = yaml.safe_load(path.read_text())
        keys = _keys(data, set()) - set(data["joints"])       # joint names are the user's
        missing = sorted(k for k in keys if k not in documented)
        assert not missing, f"{path.name}: undocumented keys {missing}"
