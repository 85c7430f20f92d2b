"""The ``Machine``: joints, limits, controller period, TCP switching and kinematics of one machine YAML.

Limits are float64 arrays (n_joints,) in internal units: mm, mm/s, mm/s^2, mm/s^3 for linear joints and rad,
rad/s, rad/s^2, rad/s^3 for rotary joints.  Degrees exist only in the YAML and in the output units that
``joints_to_output`` converts to.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..differences import velocity
from ..errors import KinematicsError
from ..kinematics.base import Kinematics

PROGRAM_COLUMNS = "xyzabc"   # column order of Program.end


@dataclass(frozen=True, eq=False)
class Machine:
    """One machine definition, validated (build it with ``load_machine``)."""

    name: str
    path: str
    description: str
    joint_names: tuple[str, ...]
    program_axes: tuple[str, ...]
    rotary: np.ndarray
    pos_min: np.ndarray
    pos_max: np.ndarray
    vmax: np.ndarray
    amax: np.ndarray
    jmax: np.ndarray
    rapid_vmax: np.ndarray
    period_s: float
    rapid_mm_s: float
    tcp_on_codes: tuple[str, ...]
    tcp_off_codes: tuple[str, ...]
    tcp_default: bool
    interpolation: dict
    kinematics: Kinematics
    notes: dict = field(default_factory=dict)

    # -- shape and units --------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def output_units(self) -> tuple[str, ...]:
        """Unit of each joint in output streams: 'mm' or 'deg'."""
        return tuple("deg" if r else "mm" for r in self.rotary)

    @property
    def output_scale(self) -> np.ndarray:
        """Factor (nj,) from internal units to output units (1 for mm, 180/pi for rad)."""
        return np.where(self.rotary, 180.0 / np.pi, 1.0)

    def joints_to_output(self, joints) -> np.ndarray:
        """Joint values (..., nj) in internal units (mm, rad) -> output units (mm, deg)."""
        return np.asarray(joints, dtype=float) * self.output_scale

    def joints_from_output(self, values) -> np.ndarray:
        """Joint values (..., nj) in output units (mm, deg) -> internal units (mm, rad)."""
        return np.asarray(values, dtype=float) / self.output_scale

    @property
    def program_columns(self) -> np.ndarray:
        """Column of ``Program.end`` (x y z a b c) that each joint follows."""
        return np.array([PROGRAM_COLUMNS.index(ax) for ax in self.program_axes], dtype=int)

    # -- program coordinates -> joints ------------------------------------------------------------
    def program_to_joints(self, end_xyzabc, tcp) -> np.ndarray:
        """Joints (n, nj) in internal units for program end points (n, 6) in mm / deg.

        Where ``tcp`` (bool (n,) or scalar) is off, each joint takes its program axis value (joint
        coordinates).  Where it is on, X Y Z are the tool tip in the workpiece frame and the rotary joints take
        the program's rotary values: the linear joints come from ``kinematics.inverse_tcp``.
        """
        end = np.asarray(end_xyzabc, dtype=float)
        if end.ndim != 2 or end.shape[1] != 6:
            raise KinematicsError(f"program_to_joints needs end points of shape (n, 6) (x y z a b c); got {end.shape}")
        tcp = np.broadcast_to(np.asarray(tcp, dtype=bool), (end.shape[0],))
        joints = end[:, self.program_columns] / self.output_scale
        if np.any(tcp):
            rows = np.flatnonzero(tcp)
            kin = self.kinematics
            joints[rows] = kin.inverse_tcp(end[rows, :3], joints[np.ix_(rows, kin.rotary_index)])
        return joints

    def tcp_state(self, program) -> np.ndarray:
        """TCP in effect per block of a parsed ``Program``, by this machine's switching codes."""
        return program.tcp_state(on_codes=self.tcp_on_codes, off_codes=self.tcp_off_codes, initial=self.tcp_default)

    # -- limits -----------------------------------------------------------------------------------
    def limit_violations(self, joints, tol: float = 1e-9) -> np.ndarray:
        """Bool (..., nj): joint value outside [pos_min - tol, pos_max + tol] (internal units)."""
        joints = np.asarray(joints, dtype=float)
        return (joints < self.pos_min - tol) | (joints > self.pos_max + tol) | ~np.isfinite(joints)

    def check_limits(self, joints, tol: float = 1e-9, first_sample: int = 0) -> None:
        """Raise ``KinematicsError`` at the first sample whose joints leave the position limits.

        The message names the joint, its value and the limit in output units (mm, deg) and the sample index
        (``first_sample`` is added, for callers checking a slice of a longer stream); the error's ``sample``
        is that index.
        """
        joints = np.atleast_2d(np.asarray(joints, dtype=float))
        bad = self.limit_violations(joints, tol)
        if not bad.any():
            return
        row, col = np.argwhere(bad)[0]
        value = joints[row, col] * self.output_scale[col]
        unit = self.output_units[col]
        lo, hi = self.pos_min[col] * self.output_scale[col], self.pos_max[col] * self.output_scale[col]
        if not np.isfinite(value):
            what = f"is {value}"
        elif value < lo:
            what = f"= {value:.6g} {unit} is below its minimum {lo:.6g} {unit}"
        else:
            what = f"= {value:.6g} {unit} is above its maximum {hi:.6g} {unit}"
        raise KinematicsError(f"machine {self.name}: sample {int(row) + first_sample}: joint "
                              f"{self.joint_names[col]} {what}", sample=int(row) + first_sample,
                              expected=f"{self.joint_names[col]} within [{lo:.6g}, {hi:.6g}] {unit}")

    # -- rates ------------------------------------------------------------------------------------
    def joint_rates(self, joints, period_s: float | None = None) -> np.ndarray:
        """Velocity (n, nj) each joint stream demands, by backward differences at the period (row 0: 0).

        Internal units per second.  Use it to find where a path asks more of C than C can give, e.g. near the
        pole: ``machine.rate_exceeded(joints)``.
        """
        joints = np.atleast_2d(np.asarray(joints, dtype=float))
        dt = self.period_s if period_s is None else float(period_s)
        rates = np.zeros_like(joints)
        rates[1:] = velocity(joints, dt)
        return rates

    def rate_exceeded(self, joints, period_s: float | None = None, rel_tol: float = 1e-3) -> np.ndarray:
        """Bool (n, nj): the demanded joint velocity exceeds ``vmax * (1 + rel_tol)``."""
        return np.abs(self.joint_rates(joints, period_s)) > self.vmax * (1.0 + rel_tol)

    def rate_warnings(self, joints, period_s: float | None = None, rel_tol: float = 1e-3,
                      first_sample: int = 0) -> list[str]:
        """One message per joint whose demanded velocity exceeds its limit: first sample, peak and limit."""
        rates = np.abs(self.joint_rates(joints, period_s))
        over = rates > self.vmax * (1.0 + rel_tol)
        out = []
        for col in np.flatnonzero(over.any(axis=0)):
            rows = np.flatnonzero(over[:, col])
            unit = self.output_units[col] + "/s"
            scale = self.output_scale[col]
            out.append(f"joint {self.joint_names[col]}: demanded velocity {rates[:, col].max() * scale:.6g} {unit} "
                       f"exceeds its limit {self.vmax[col] * scale:.6g} {unit} at {rows.size} samples "
                       f"(first sample {int(rows[0]) + first_sample})")
        return out

    # -- description ------------------------------------------------------------------------------
    def summary(self) -> str:
        """One line for listings: name, kinematics type, joints, period."""
        return (f"{self.name}: {self.kinematics.type_name}, joints {' '.join(self.joint_names)}, "
                f"period {self.period_s * 1e3:g} ms, TCP {'on' if self.tcp_default else 'off'} at start "
                f"(on: {' '.join(self.tcp_on_codes) or '-'}, off: {' '.join(self.tcp_off_codes) or '-'})")
