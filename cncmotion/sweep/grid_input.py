"""Grid input of the two-parameter sweep: a grid of key poses (n_i x n_j of x y z a c) from YAML or CSV."""

from __future__ import annotations

import os

import numpy as np

from ..errors import SourceError
from .poses import POSE_COLUMNS, ac_quaternion, csv_records


# ------------------------------------------------------------------ grid input
def read_grid(path: str) -> tuple[np.ndarray, np.ndarray, str]:
    """Grid of key poses from CSV (columns i, j, x, y, z, theta_A, theta_C) or YAML.

    YAML: ``grid:`` a list of rows (index i), each a list of poses [x, y, z, theta_A, theta_C] (index j), angles
    in degrees, the Table 4.1 convention (``poses.py``).  Returns (tip (n_i, n_j, 3), quat (n_i, n_j, 4), path).
    """
    low = os.fspath(path).lower()
    with open(path, encoding="utf-8") as f:
        text = f.read()
    if low.endswith((".yaml", ".yml")):
        rows = _grid_from_yaml(text, os.fspath(path))
    else:
        rows = _grid_from_csv(text, os.fspath(path))
    return rows[..., :3].copy(), ac_quaternion(rows[..., 3], rows[..., 4]), os.fspath(path)


def _grid_from_yaml(text: str, filename: str) -> np.ndarray:
    import yaml

    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise SourceError(filename, (mark.line + 1) if mark else 1, (mark.column + 1) if mark else 1,
                          "not valid YAML", "a mapping with key 'grid'") from None
    if not isinstance(doc, dict) or set(doc) != {"grid"}:
        raise SourceError(filename, 1, 1, "expected exactly one key 'grid'", "grid: [[[x, y, z, A, C], ...], ...]")
    grid = doc["grid"]
    try:
        arr = np.array(grid, dtype=float)
    except (TypeError, ValueError):
        raise SourceError(filename, 1, 1, "grid rows of unequal length or non-numbers",
                          "n_i rows of n_j poses [x, y, z, theta_A, theta_C]") from None
    if arr.ndim != 3 or arr.shape[2] != 5 or arr.shape[0] < 2 or arr.shape[1] < 2:
        raise SourceError(filename, 1, 1, f"grid of shape {arr.shape}", "at least 2 x 2 poses of 5 numbers")
    if not np.all(np.isfinite(arr)):
        raise SourceError(filename, 1, 1, "non-finite number in the grid", "finite numbers")
    return arr


def _grid_from_csv(text: str, filename: str) -> np.ndarray:
    entries = {}
    for line_no, vals in csv_records(text, filename, "grid", index_columns=("i", "j")):
        i, j = vals["i"], vals["j"]
        if i != int(i) or j != int(j) or i < 0 or j < 0:
            raise SourceError(filename, line_no, 1, f"grid index ({i:g}, {j:g})", "non-negative integers i, j")
        if (int(i), int(j)) in entries:
            raise SourceError(filename, line_no, 1, f"grid entry ({int(i)}, {int(j)}) given twice", "each (i, j) once")
        entries[(int(i), int(j))] = [vals[c] for c in POSE_COLUMNS]
    if not entries:
        raise SourceError(filename, 1, 1, "no grid entries", "a header and rows i, j, x, y, z, theta_A, theta_C")
    ni = 1 + max(i for i, _ in entries)
    nj = 1 + max(j for _, j in entries)
    missing = [(i, j) for i in range(ni) for j in range(nj) if (i, j) not in entries]
    if missing:
        raise SourceError(filename, 1, 1, f"grid entry {missing[0]} missing", f"a full {ni} x {nj} grid")
    if ni < 2 or nj < 2:
        raise SourceError(filename, 1, 1, f"grid of {ni} x {nj}", "at least 2 x 2 poses")
    return np.array([[entries[(i, j)] for j in range(nj)] for i in range(ni)])
