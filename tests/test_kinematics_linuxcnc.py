"""xyzac-trt against LinuxCNC 2.9's own xyzac-trt-kins: the joints it commanded at rest after each block.

The known answers below were recorded on 2026-12-13 by running PROGRAM through Debian's linuxcnc-uspace 2.9
on the xyzac-trt sim (``../shared/lcnc/lcnc_run.sh``, 1 ms servo, joint.N.pos-cmd printed with 8 decimals)
and reading the joints during each G4 dwell.  ``test_live_linuxcnc_run`` repeats the run where LinuxCNC is
installed (about 30 s of real time).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from cncmotion.machine import load_machine

PROGRAM = """G21 G90 G94
M428
G1 X10 Y5 Z-5 A-20 C30 F600
G4 P0.3
G1 X-15 Y12 Z8 A-45 C-70
G4 P0.3
G1 X5 Y-10 Z12 A15 C100
G4 P0.3
G1 X0 Y20 Z-10 A-60 C170
G4 P0.3
M429
G1 X3 Y4 Z5 A-10 C10
G4 P0.3
M2
"""
# program end points (x y z a b c) and whether M428 (tool-tip kinematics) is in effect
ENDS = np.array([[10, 5, -5, -20, 0, 30], [-15, 12, 8, -45, 0, -70], [5, -10, 12, 15, 0, 100],
                 [0, 20, -10, -60, 0, 170], [3, 4, 5, -10, 0, 10]], dtype=float)
TCP = np.array([True, True, True, True, False])
# LinuxCNC's joint.0..4.pos-cmd at rest after each block (mm, mm, mm, deg, deg)
LINUXCNC_JOINTS = np.array([
    [6.16025404, 4.84329694, -0.44607783, -20.0, 30.0],
    [6.1460093, 17.31273333, 9.85883954, -45.0, -70.0],
    [8.97983664, 6.59741419, 8.47934032, 15.0, 100.0],
    [-3.47296355, -17.16858561, 34.37787872, -60.0, 170.0],
    [3.0, 4.0, 5.0, -10.0, 10.0],
])
LCNC_RUN = Path(__file__).resolve().parents[2] / "shared" / "lcnc" / "lcnc_run.sh"


def test_program_to_joints_equals_linuxcnc_recorded():
    m = load_machine("xyzac-trt")
    ours = m.joints_to_output(m.program_to_joints(ENDS, TCP))
    assert np.allclose(ours, LINUXCNC_JOINTS, atol=2e-8)          # the recorded 8 decimals
    # and back: the tool tip of LinuxCNC's joints is the programmed point
    tip, _ = m.kinematics.forward(m.joints_from_output(LINUXCNC_JOINTS[TCP]))
    assert np.allclose(tip, ENDS[TCP, :3], atol=2e-8)


def _rest_rows(joints: np.ndarray) -> list[np.ndarray]:
    step = np.abs(np.diff(joints, axis=0)).max(axis=1)
    rest = np.flatnonzero(step < 1e-12)
    runs = np.split(rest, np.flatnonzero(np.diff(rest) > 1) + 1)
    return [joints[r[len(r) // 2]] for r in runs if len(r) > 250]


@pytest.mark.lcnc
@pytest.mark.slow
def test_live_linuxcnc_run():
    if not LCNC_RUN.is_file() or shutil.which("linuxcnc") is None:
        pytest.skip("LinuxCNC (linuxcnc-uspace) or ../shared/lcnc/lcnc_run.sh not available")
    if Path("/tmp/linuxcnc.lock").exists():
        pytest.skip("another LinuxCNC instance is running")
    with tempfile.TemporaryDirectory(prefix="cncmotion-lcnc-", dir="/tmp") as tmp:
        tmp_path = Path(tmp)
        tmp_path.chmod(0o777)      # the realtime helper runs as another user and must reach the run folder
        data = _run_linuxcnc(tmp_path)
    rests = _rest_rows(data[:, 1:6])                # the 0.3 s dwells (the start rest is shorter)
    assert len(rests) == len(ENDS)
    m = load_machine("xyzac-trt")
    ours = m.joints_to_output(m.program_to_joints(ENDS, TCP))
    assert np.allclose(np.array(rests), ours, atol=2e-8)


def _run_linuxcnc(tmp_path: Path) -> np.ndarray:
    ngc = tmp_path / "tcp_check.ngc"
    ngc.write_text(PROGRAM)
    out = tmp_path / "out.txt"
    env = dict(os.environ, LCNC_RUNBASE=str(tmp_path))
    r = subprocess.run([str(LCNC_RUN), str(ngc), str(out)], capture_output=True, text=True, timeout=300, env=env)
    if r.returncode != 0:
        pytest.skip(f"LinuxCNC did not run here: {r.stdout[-300:]}")
    return np.loadtxt(out.with_name(out.name + ".full.txt"))
