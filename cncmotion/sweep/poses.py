"""Key poses given directly (no machine): Table 4.1 and CSV files of x, y, z, theta_A, theta_C.

Convention (Table 4.1 names "the rotations about the x and z axes" and no order): the cutter frame is
rotated first by theta_A about x, then by theta_C about the fixed z axis, R = Rz(theta_C) Rx(theta_A), and
translated to (x, y, z), the pose point (Table 4.1: "the midpoint along the axis of the cylinder", so
``Cylinder.ref = height / 2`` there).  The cylinder axis is the cutter frame's z axis.  This is the usual
A/C head order (C carries A).  Angles in the files are degrees.
"""

from __future__ import annotations

import csv
import io

import numpy as np

from ..errors import SourceError
from ..geometry.quat import qfrom_axis_angle, qmul

# Table 4.1 (dissertation p. 63): columns CC1..CC10, rows x, y, z, theta_A (deg), theta_C (deg)
TABLE_4_1 = np.array([
    [-0.0499, -0.0148, 0.0004, 0.0102, 0.0136, 0.0125, 0.0072, -0.0012, -0.0052, -0.0017],
    [1.1717, -1.1867, -2.7558, -4.1193, -5.2711, -6.2307, -6.7454, -6.4152, -5.5897, -4.6435],
    [4.8600, 5.2681, 5.1969, 4.9501, 4.6330, 4.3285, 4.2291, 4.4644, 4.6232, 4.4840],
    [11.4210, -7.3160, -16.7896, -24.0767, -28.9988, -31.4808, -28.4045, -15.4525, 2.6137, 22.7803],
    [2.7550, -1.1910, 0.0809, 0.3361, 0.3501, 0.2974, 0.2008, 0.0082, 0.9420, 0.0098],
]).T

POSE_COLUMNS = ("x", "y", "z", "theta_a", "theta_c")


def ac_quaternion(theta_a_deg: np.ndarray, theta_c_deg: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of R = Rz(theta_C) Rx(theta_A), angles in degrees."""
    a = np.radians(np.asarray(theta_a_deg, dtype=float))
    c = np.radians(np.asarray(theta_c_deg, dtype=float))
    qa = qfrom_axis_angle(np.array([1.0, 0.0, 0.0]), a)
    qc = qfrom_axis_angle(np.array([0.0, 0.0, 1.0]), c)
    return qmul(qc, qa)


def poses_from_table(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pose points (n, 3), quaternions (n, 4)) from rows of x, y, z, theta_A, theta_C (deg)."""
    rows = np.asarray(rows, dtype=float)
    return rows[:, :3].copy(), ac_quaternion(rows[:, 3], rows[:, 4])


def read_pose_csv(text: str, filename: str = "<string>") -> np.ndarray:
    """Rows (n, 5) of x, y, z, theta_A, theta_C from CSV text with a header naming those columns.

    Header names are case-insensitive; ``a``/``c``, ``theta_a``/``theta_c``, ``thetaa``/``thetac`` and
    ``A``/``C`` with a ``_deg`` suffix are accepted.  Other columns are errors (a typo is caught).
    """
    rows = [[values[c] for c in POSE_COLUMNS] for _, values in csv_records(text, filename, "pose")]
    if len(rows) < 2:
        raise SourceError(filename, 1, 1, "fewer than 2 poses", "a header line and at least 2 pose rows")
    return np.array(rows)


def csv_records(text: str, filename: str, kind: str, index_columns: tuple[str, ...] = ()):
    """Yield (line number, {column: finite float}) for every data row of a pose CSV.

    The first non-blank, non-``#`` line is the header: ``index_columns`` (taken as written, lower case) and
    the pose columns (aliases as ``read_pose_csv``); every one of them must be present.  ``kind`` names the
    file in messages ("pose", "grid").  Every error is a ``SourceError`` at the offending line and column.
    """
    required = tuple(index_columns) + POSE_COLUMNS
    header = None
    for line_no, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = []
            for col, cell in enumerate(row, start=1):
                key = cell.strip().lower()
                header.append(key if key in index_columns else _column_name(cell, filename, line_no, col))
            missing = [c for c in required if c not in header]
            if missing:
                raise SourceError(filename, line_no, 1, f"{kind} CSV header lacks {', '.join(missing)}",
                                  "columns " + ", ".join(required))
            continue
        if len(row) != len(header):
            raise SourceError(filename, line_no, 1, f"{len(row)} fields", f"{len(header)} fields as in the header")
        values = {}
        for col, (key, cell) in enumerate(zip(header, row), start=1):
            try:
                v = float(cell)
            except ValueError:
                raise SourceError(filename, line_no, col, f"not a number: {cell.strip()!r}", "a number") from None
            if not np.isfinite(v):
                raise SourceError(filename, line_no, col, f"not a finite number: {cell.strip()!r}", "a finite number")
            values[key] = v
        yield line_no, values


_ALIASES = {"x": "x", "y": "y", "z": "z", "a": "theta_a", "c": "theta_c", "theta_a": "theta_a",
            "theta_c": "theta_c", "thetaa": "theta_a", "thetac": "theta_c"}


def _column_name(cell: str, filename: str, line_no: int, col: int) -> str:
    key = cell.strip().lower().replace(" ", "_")
    for suffix in ("_deg", "_mm"):
        if key.endswith(suffix):
            key = key[: -len(suffix)]
    if key not in _ALIASES:
        raise SourceError(filename, line_no, col, f"unknown column {cell.strip()!r}",
                          "x, y, z, theta_A, theta_C (or a, c)")
    return _ALIASES[key]
