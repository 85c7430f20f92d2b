"""The programmed path every stream is measured against: block end points, arcs cut within a sagitta.

``reference_path`` gives the tool tip and tool axis polyline of the motion blocks (a straight block one
segment, an arc block the linear interpolator's own arc in as many pieces as keep each within
``ARC_SAGITTA_MM`` of it) and the block of each segment.
"""

from __future__ import annotations

import numpy as np


def _program_pose(path, piece, blocks, machine, block, w) -> tuple[np.ndarray, np.ndarray]:
    """Programmed tool tip (m, 3) mm and tool axis (m, 3) of motion blocks ``block`` (m,) at fractions w (m,).

    The program axes of the linear interpolator (``blocks_program_path``): with TCP X Y Z are the tip, else
    the joints, whose forward kinematics give the tip.  The rotary axes move linearly in w, so the tool axis is
    the one the programmed (axis-linear) motion has at that fraction."""
    p = path.program_axes(piece[block], w)
    tcp = blocks.tcp[block]
    tip, quat = machine.kinematics.forward(machine.program_to_joints(p, tcp))
    return np.where(tcp[:, None], p[:, :3], tip), machine.kinematics.tool_axis(quat)


def _segment_sagitta(path, piece, blocks, machine, which: np.ndarray, pieces: np.ndarray) -> np.ndarray:
    """Per block of ``which`` cut into ``pieces`` (each (k,)), the largest distance of the programmed tip at a
    piece's middle from that piece's chord."""
    i = np.repeat(np.arange(which.size), pieces)
    b = which[i]
    start = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    k = np.arange(b.size) - start[i]
    w0, w1 = k / pieces[i], (k + 1) / pieces[i]
    p0, _ = _program_pose(path, piece, blocks, machine, b, w0)
    p1, _ = _program_pose(path, piece, blocks, machine, b, w1)
    pm, _ = _program_pose(path, piece, blocks, machine, b, 0.5 * (w0 + w1))
    chord = p1 - p0
    den = np.einsum("ij,ij->i", chord, chord)
    t = np.clip(np.einsum("ij,ij->i", pm - p0, chord) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    dev = np.linalg.norm(pm - p0 - t[:, None] * chord, axis=1)
    worst = np.zeros(which.size)
    np.maximum.at(worst, i, dev)
    return worst


# Arc blocks are measured against a polyline within this distance of the programmed arc (mm)...
ARC_SAGITTA_MM = 1e-6
# ... unless that takes more than this many points, then the tolerance is raised to fit (and reported).
ARC_POINTS_MAX = 2_000_000
# Refinement rounds of the arcs' pieces (one is enough for circles, FK-curved arcs may take a second).
ARC_ROUNDS = 6


def reference_path(blocks, machine, sagitta_mm: float = ARC_SAGITTA_MM):
    """The programmed path every stream is measured against, as vertices and the block of each segment.

    Returns (tip (n, 3) mm, tool axis (n, 3) unit, segment_block (n - 1,), sagitta_mm).  A straight block
    (G0 / G1) is one segment between its end points (its tool axis the great-circle arc between their
    axes).  An arc block (G2 / G3, helical too) is cut into pieces of equal fraction w of the programmed
    arc in program axes (the linear interpolator's own arc, ``blocks_program_path``), as many as keep every
    piece's middle within ``sagitta_mm`` of its chord (the tip path is the arc with TCP, the forward
    kinematics of the joint-space arc without); the tool axes are those at the same fractions.  When the
    arcs would need more than ``ARC_POINTS_MAX`` points the tolerance returned is raised to fit.
    """
    from .blocks.segment import blocks_program_path

    nb = blocks.n
    path, piece = blocks_program_path(blocks)
    arcs = np.flatnonzero(np.isin(blocks.motion, (2, 3)))
    pieces = np.ones(nb, dtype=np.int64)
    tol = float(sagitta_mm)
    if arcs.size:
        p = piece[arcs]
        radius = np.maximum(np.abs(path.arc_r0[p]), np.abs(path.arc_r0[p] + path.arc_dr[p]))
        # a circle's sagitta r (1 - cos(dth / 2)) <= tol first, then refined where the tip path bends more
        # (forward kinematics of a joint-space arc, rotary motion along it)
        step = 2.0 * np.arccos(np.clip(1.0 - tol / np.maximum(radius, tol), -1.0, 1.0))
        n = np.maximum(1, np.ceil(np.abs(path.arc_sweep[p]) / step)).astype(np.int64)
        for _ in range(ARC_ROUNDS):
            if n.sum() > ARC_POINTS_MAX:
                scale = n.sum() / ARC_POINTS_MAX
                n = np.maximum(1, np.ceil(n / scale)).astype(np.int64)
                tol *= scale * scale                     # the sagitta goes with 1 / pieces^2
            worst = _segment_sagitta(path, piece, blocks, machine, arcs, n)
            over = worst > tol
            if not over.any():
                break
            n[over] = np.ceil(n[over] * 1.1 * np.sqrt(worst[over] / tol)).astype(np.int64)
        else:
            tol = max(tol, float(np.max(_segment_sagitta(path, piece, blocks, machine, arcs, n))))
        pieces[arcs] = n
    b = np.repeat(np.arange(nb), pieces)
    start = np.concatenate(([0], np.cumsum(pieces)[:-1]))
    w = (np.arange(b.size) - start[b] + 1) / pieces[b]
    b = np.concatenate(([0], b))
    w = np.concatenate(([0.0], w))
    tip, axis = _program_pose(path, piece, blocks, machine, b, w)
    return tip, axis, b[1:].astype(np.int64), tol
