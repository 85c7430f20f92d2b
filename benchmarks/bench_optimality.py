"""How far cncmotion's motion time is from the time-optimal one on its own paths (issue 13, item 6).

For each program and interpolator (linear, biarc, subdivision) one run of ``cncmotion.pipeline.plan_motion``
gives cncmotion's motion (its ``Trajectory``: the paths it built, the feed it planned per block, the joint
samples), and TOPP-RA (``toppra``, the ``bench`` extra) computes the time-optimal velocity/acceleration time of
THE SAME paths: the joints' vmax and amax (no jerk limit) and the programmed feed as a path-speed limit per
block.  Printed per program x interpolator: cncmotion's time, TOPP-RA's, their ratio, biarc/linear and
subdivision/linear, the worst joint v/a/jerk ratio of cncmotion's stream and the wall time of each.

How the TOPP-RA problem is set up (``toppra_time``):

* The path.  Each of cncmotion's paths (``Trajectory.paths``) is wrapped in a ``PathMeasure`` with the feed
  measure of its blocks (the time law's class: tool tip under TCP, X Y Z joints without, degrees of a
  rotary-only block).  A grid of parameters u per block (equal steps, ``dt_grid_s`` of time at the block's
  feed apart, at least ``MIN_INTERVALS``, plus the path's own breaks; points within rounding of each other
  merged) is turned into s (the measure, by the
  time law's exact quadrature ``PathMeasure.length``) and the joints' derivatives in s,
  J_s = J_u / sigma and J_ss = (J_uu - J_u sigma_u / sigma) / sigma^2, from the path's OWN joint jets
  (``PathMeasure.jets``: analytic where the path has them, central differences of its inverse kinematics
  otherwise).  So TOPP-RA sees the path exactly at its gridpoints (no spline in between: the only error is
  TOPP-RA's own discretization, its constraints held at the gridpoints with constant path acceleration per
  interval, which ``--convergence`` shows by halving ``dt_grid_s``).  ``BlockGrid.jet_mismatch`` checks the
  jets against the joints' differences over each interval: second order in the spacing, so it is largest
  where J_s turns fastest between two gridpoints (where the discretization is coarsest), and an O(1) value
  would be a wrong chain rule or measure.
* The feed.  The measure s is a virtual joint of the TOPP-RA path (q = s, q' = 1, q'' = 0) whose velocity
  limit is the block's feed, through ``toppra.constraint.JointVelocityConstraintVarying``: F per second
  (G94), block length * F / 60 per second (G93, the length of cncmotion's own path; ``Trajectory.block_feed``,
  the feed the time law planned), the machine's rapid speed for G0 (and min(rapid vmax, vmax) per joint).
* Junctions.  A block's points carry that block's jets and feed.  A junction passed at speed is one
  gridpoint (``chain_points``): the earlier block's jets, the lower of the two feeds and a joint velocity limit
  that holds for both sides' J_s; the later block's jets hold from its next point on (an error of one grid
  interval, of the order of TOPP-RA's own).  (Two gridpoints a tiny ds apart, one per side, make TOPP-RA's
  seidel solver fail with "the controllable set can't be computed" at some junctions of the impeller and
  the boat: the row x + 2 ds u of the tiny interval is nearly parallel to the velocity bound.)
* Rests.  Each chain (rest to rest) is its own TOPP-RA problem from rest to rest, between the places
  cncmotion's own stream rests (``stream_rests``: the program's rests, and every junction where the stream's
  joints stand still, which is where cncmotion stopped at a corner it could not pass).  On the exact path a
  v/a-limited motion must stop at every C0 corner as well (turning the velocity in no time is an infinite
  acceleration), so at corners these are the places the time-optimal motion rests anyway; where cncmotion
  stops though the path is tangent, resting costs TOPP-RA time it need not spend.  ``--passed-corners``
  solves the other extreme: rests only where the program demands them (``program_rests``), every corner
  passed with both sides' velocity limits and nothing limiting the turn (the gridpoints' constraints do not
  see a turn between two points): a lower bound that no motion on the exact path reaches.
* Dwells are added to TOPP-RA's time as cncmotion holds them.

Programs: the impeller (``../shared/ncfiles``), LinuxCNC's boat demo (``dpkg -L linuxcnc-uspace``) and a
generated program of short CAM blocks (``cam_blocks_program``: a smooth 5-axis curve sampled at 1-4 mm with
pairs of 0.005-0.01 mm blocks at some junctions, as Hermle and NX posts write), all on xyzac-trt.  A program
whose file is absent is skipped with a note.

Usage::

    python benchmarks/bench_optimality.py [--quick] [--json FILE] [--jerk-scale K] [--accel-scale K]
        [--program impeller|boat|cam]... [-i NAME]... [--dt-grid-ms D] [--convergence] [--passed-corners]
        [--cam-points N] [--per-block]

``--quick``: the generated program only (200 points instead of 400), every interpolator, with the convergence
check (14 s of CPU, 36 s wall on the shared machine at a load of 4-5).  ``--convergence``: the first case's TOPP-RA time again on a grid of half the spacing.
``--passed-corners``: TOPP-RA again with rests only where the program demands them (``program_rests``).
``--per-block``: each block's time in cncmotion's motion and in TOPP-RA's (the JSON's ``per_block``), and the ten
blocks where cncmotion loses most against TOPP-RA.
``--jerk-scale K`` / ``--accel-scale K``: the machine's jerk (acceleration) limits times K, written to a
temporary machine YAML (``scaled_machine``), to show the jerk's share of the gap.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from cncmotion.errors import CncMotionError
from cncmotion.gcode import parse_file, program_options
from cncmotion.blocks.segment import motion_blocks, run_keys
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw import PathMeasure, ratio_components

ROOT = Path(__file__).resolve().parents[1]
IMPELLER = ROOT.parent / "shared" / "ncfiles" / "linuxcnc_impeller-7bl-xyzac.ngc"
MACHINE = ROOT / "machines" / "xyzac-trt.yaml"
INTERPOLATORS = ("linear", "biarc", "subdivision")

DT_GRID_S = 0.004           # TOPP-RA grid spacing in time at the block's feed (converged: see --convergence)
MIN_INTERVALS = 4           # grid intervals per block at least
MAX_INTERVALS = 4000        # ... and at most
MIN_DS_SHARE = 1e-6         # gridpoints closer than this share of their block's length are one
REST_STEP = 1e-3            # a junction where no joint moves more than this share of vmax T per sample is a rest
VIRTUAL_LIMIT = 1e9         # velocity / acceleration limit of the virtual joint where nothing limits it


# -- the machine and the programs ---------------------------------------------------------------------------

def scaled_machine(path: Path, jerk_scale: float = 1.0, accel_scale: float = 1.0, directory: str | None = None):
    """The machine of ``path`` with every joint's jerk (acceleration) limit multiplied, loaded from a temporary
    YAML (a relative tool table made absolute, so the copy finds it).  Returns (Machine, yaml path or None)."""
    if jerk_scale == 1.0 and accel_scale == 1.0:
        return load_machine(str(path)), None
    spec = yaml.safe_load(Path(path).read_text())
    for joint in spec["joints"].values():
        for key in list(joint):
            if key.startswith("jmax_"):
                joint[key] = float(joint[key]) * jerk_scale
            elif key.startswith("amax_"):
                joint[key] = float(joint[key]) * accel_scale
    table = (spec.get("program") or {}).get("tool_table")
    if table and not os.path.isabs(table):
        spec["program"]["tool_table"] = str((Path(path).parent / table).resolve())
    spec["name"] = f"{spec['name']}-j{jerk_scale:g}-a{accel_scale:g}"
    fd, out = tempfile.mkstemp(prefix="bench_optimality_", suffix=".yaml", dir=directory)
    with os.fdopen(fd, "w") as f:
        yaml.safe_dump(spec, f, sort_keys=False)
    return load_machine(out), out


def boat_program() -> Path | None:
    """LinuxCNC's boat demo for xyzac-trt (Hermle CAM output), from the installed package; None if absent."""
    try:
        listing = subprocess.run(["dpkg", "-L", "linuxcnc-uspace"], capture_output=True, text=True, check=False).stdout
    except OSError:
        return None
    found = sorted(p for p in listing.splitlines() if p.endswith("/boat-xyzac.ngc") and os.path.isfile(p))
    return Path(found[0]) if found else None


def cam_blocks_program(seed: int = 13, n_points: int = 400, feed_mm_min: float = 600.0) -> str:
    """Program text of short CAM blocks: a smooth 5-axis curve (tool tip under TCP, M428; the tilt A and the
    turn C swinging slowly) sampled at chords of 1-4 mm, with a pair of 0.005-0.01 mm blocks along the curve
    at about one junction in four, as Hermle and NX posts write them; G94 at ``feed_mm_min``.  The same seed
    gives the same text."""
    rng = np.random.default_rng(seed)

    def pose(w):
        x = 60.0 * np.sin(w / 80.0)
        y = 30.0 * np.sin(w / 55.0 + 0.4)
        z = 20.0 + 6.0 * np.sin(w / 70.0)
        a = -25.0 + 12.0 * np.sin(w / 120.0)
        c = 40.0 * np.sin(w / 150.0)
        return np.stack((x, y, z, a, c), axis=-1)

    chords = rng.uniform(1.0, 4.0, size=n_points)
    tiny = rng.uniform(0.005, 0.01, size=(n_points, 2))
    pair = rng.random(n_points) < 0.25
    pair[-1] = False
    # the curve's parameter at the wanted tool-tip arc lengths, by a dense table of its chord length
    dense = np.linspace(0.0, 1.5 * chords.sum() + 1.0, 400001)
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pose(dense)[:, :3], axis=0), axis=1))))
    at = []
    length = 0.0
    for k in range(n_points):
        length += chords[k]
        at.append(length)
        if pair[k]:
            at += [length + tiny[k, 0], length + tiny[k, 0] + tiny[k, 1]]
            length += tiny[k, 0] + tiny[k, 1]
    points = pose(np.interp(np.array(at), arc, dense))
    lines = ["%", "(short CAM blocks: a smooth 5-axis curve at 1-4 mm with pairs of 0.005-0.01 mm blocks)",
             "G21 G17 G40 G90 G94", "M428", "G0 X%.4f Y%.4f Z30 A0 C0" % tuple(pose(0.0)[:2]),
             "G1 Z%.4f A%.4f C%.4f F%g" % (pose(0.0)[2], pose(0.0)[3], pose(0.0)[4], feed_mm_min)]
    lines += ["X%.4f Y%.4f Z%.4f A%.4f C%.4f" % tuple(p) for p in points]
    lines += ["M429", "M2", "%"]
    return "\n".join(lines) + "\n"


# -- cncmotion's paths as TOPP-RA sees them -------------------------------------------------------------------

@dataclass
class BlockGrid:
    """TOPP-RA's points of every motion block, back to back in program order: the measure s from the block's
    start and the joints' derivatives in s there, from the block's own piece of cncmotion's path."""

    first: np.ndarray         # (nb,) first point of each block
    last: np.ndarray          # (nb,) its last (the block end)
    s_block: np.ndarray       # (G,) measure from the block start (mm, or deg for a rotary-only block)
    joints: np.ndarray        # (G, nj) joints
    js: np.ndarray            # (G, nj) dJ/ds
    jss: np.ndarray           # (G, nj) d2J/ds2
    feed: np.ndarray          # (nb,) feed limit on ds/dt (measure units per s; inf: none)
    vlim: np.ndarray          # (nb, nj) joint velocity limit (vmax, or min(rapid vmax, vmax) in a rapid)

    @property
    def length(self) -> np.ndarray:
        return self.s_block[self.last]

    def jet_mismatch(self) -> tuple[float, int]:
        """How far the jets are from the joints they came from: over every grid interval inside a block, the
        largest |dJ/ds by the joints' difference - the mean of J_s at its ends| (both J_s at the interval's
        middle to second order), relative to each joint's largest |J_s|.  Small (about ds^2 J_sss / J_s)
        where J_s = J_u / sigma and s(u) agree with the joints; a wrong chain rule or measure shows as O(1).
        Returns (that mismatch, the motion block where it is largest)."""
        inside = np.ones(self.s_block.shape[0] - 1, dtype=bool)
        inside[self.last[:-1]] = False
        ds = np.diff(self.s_block)
        rows = np.flatnonzero(inside & (ds > 0))
        if not rows.size:
            return 0.0, 0
        by_difference = (self.joints[rows + 1] - self.joints[rows]) / ds[rows, None]
        by_jets = 0.5 * (self.js[rows + 1] + self.js[rows])
        scale = np.max(np.abs(self.js), axis=0)
        moving = scale > 0
        worst = np.max(np.abs(by_difference - by_jets)[:, moving] / scale[moving], axis=1)
        k = int(np.argmax(worst))
        return float(worst[k]), int(np.searchsorted(self.last, rows[k]))


def path_spans(paths, n_blocks: int) -> list[tuple[int, int]]:
    """The motion blocks [first, stop) of each path: a path has one piece per block, paths in program order."""
    counts = np.array([len(p.knots) - 1 for p in paths], dtype=np.int64)
    if int(counts.sum()) != n_blocks:
        raise RuntimeError(f"the trajectory's {len(paths)} paths have {int(counts.sum())} pieces for {n_blocks} "
                           f"motion blocks: the pipeline no longer builds one piece per block")
    edges = np.concatenate(([0], np.cumsum(counts)))
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def path_measures(traj, blocks, machine) -> tuple[list, list]:
    """A ``PathMeasure`` of each of the trajectory's paths, as the pipeline makes it (the blocks' feed measures,
    the run's first key joints as the inverse kinematics' seed, its TCP state), and the blocks of each."""
    spans = path_spans(traj.paths, blocks.n)
    measures = []
    for path, (f, s) in zip(traj.paths, spans):
        keys = run_keys(blocks, machine, f, s)
        measures.append(PathMeasure(path, blocks.measure[f:s], machine.kinematics, keys.joints[0], keys.tcp))
    return measures, spans


def block_grid(traj, blocks, machine, dt_grid_s: float = DT_GRID_S) -> BlockGrid:
    """The TOPP-RA grid of every block of the trajectory's paths (see the module docstring)."""
    measures, spans = path_measures(traj, blocks, machine)
    feed = np.asarray(traj.block_feed, dtype=float)
    rapid = blocks.motion == 0
    parts = []
    for pm, (b0, b1) in zip(measures, spans):
        lengths = pm.piece_lengths()
        f = feed[b0:b1]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            n_time = np.ceil(lengths / np.where(np.isfinite(f), f, machine.rapid_mm_s) / dt_grid_s)
        n_sub = np.clip(np.nan_to_num(n_time, nan=1.0, posinf=MAX_INTERVALS), MIN_INTERVALS, MAX_INTERVALS)
        piece, u = _piece_parameters(pm, n_sub.astype(np.int64))
        j0, j1, j2 = pm.jets(piece, u)
        sigma, dsigma = pm.speed(piece, u, with_derivative=True)
        sigma = np.maximum(sigma, 1e-300)
        js = j1 / sigma[:, None]
        jss = (j2 - j1 * (dsigma / sigma)[:, None]) / (sigma * sigma)[:, None]
        ds = np.zeros(piece.shape[0])
        inner = np.flatnonzero(piece[1:] == piece[:-1])
        ds[inner + 1] = pm.length(piece[inner], u[inner], u[inner + 1])
        s_path = np.cumsum(ds)
        keep = _distinct_points(piece, ds, lengths)
        piece, j0, js, jss, s_path = piece[keep], j0[keep], js[keep], jss[keep], s_path[keep]
        start = np.flatnonzero(np.concatenate(([True], piece[1:] != piece[:-1])))
        s_block = s_path - np.repeat(s_path[start], np.diff(np.append(start, piece.shape[0])))
        parts.append((piece + b0, s_block, j0, js, jss))
    block = np.concatenate([p[0] for p in parts])
    first = np.flatnonzero(np.concatenate(([True], block[1:] != block[:-1])))
    last = np.append(first[1:] - 1, block.shape[0] - 1)
    vlim = np.where(rapid[:, None], np.minimum(machine.rapid_vmax, machine.vmax)[None], machine.vmax[None])
    return BlockGrid(first=first, last=last, s_block=np.concatenate([p[1] for p in parts]),
                     joints=np.concatenate([p[2] for p in parts]), js=np.concatenate([p[3] for p in parts]),
                     jss=np.concatenate([p[4] for p in parts]), feed=feed, vlim=vlim)


def _distinct_points(piece, ds, lengths):
    """(G,) bool: the points to keep, each piece's first and last and every other point more than
    ``MIN_DS_SHARE`` of its piece's length past the point before (a break that falls within rounding of a
    uniform point would make an interval of 1e-17 mm: a row of TOPP-RA's problem nearly parallel to the
    velocity bound, and a difference quotient of nothing); of a close pair before a piece's end, the end stays."""
    first = np.concatenate(([True], piece[1:] != piece[:-1]))
    last = np.append(piece[1:] != piece[:-1], True)
    close = ~first & (ds <= MIN_DS_SHARE * lengths[piece])
    keep = ~close
    end_close = np.flatnonzero(close & last)
    keep[end_close] = True
    before = end_close - 1
    keep[before[~first[before]]] = False
    return keep


def _piece_parameters(pm, n_sub):
    """(piece, u) of n_sub[p] equal steps on every piece p, both ends included, and the path's breaks inside a
    piece (a biarc's arc joints, a subdivision path's spans) as points of their own."""
    pieces = np.arange(n_sub.shape[0])
    piece = np.repeat(pieces, n_sub + 1)
    j = np.arange(piece.shape[0]) - np.repeat(np.concatenate(([0], np.cumsum(n_sub + 1)[:-1])), n_sub + 1)
    k0, k1 = pm.knots[piece], pm.knots[piece + 1]
    u = np.where(j == n_sub[piece], k1, k0 + (j / n_sub[piece]) * (k1 - k0))
    breaks = pm.breaks[(pm.breaks > pm.knots[0]) & (pm.breaks < pm.knots[-1])]
    if breaks.size:
        pb = np.clip(np.searchsorted(pm.knots, breaks, side="right") - 1, 0, pieces.shape[0] - 1)
        inside = (breaks > pm.knots[pb]) & (breaks < pm.knots[pb + 1])
        piece = np.concatenate((piece, pb[inside]))
        u = np.concatenate((u, breaks[inside]))
        order = np.lexsort((u, piece))
        piece, u = piece[order], u[order]
        fresh = np.concatenate(([True], (piece[1:] != piece[:-1]) | (u[1:] != u[:-1])))
        piece, u = piece[fresh], u[fresh]
    return piece, u


def stream_rests(traj, blocks, machine) -> np.ndarray:
    """(nb,) bool: the blocks before which cncmotion's stream is at rest: the program's rests (block 0, dwells,
    stops, M-codes, tool changes, TCP switches) and every junction whose last sample before the next block has
    no joint moving more than ``REST_STEP`` of its vmax T in the period before or after it."""
    rest = np.asarray(blocks.rest_before, dtype=bool).copy()
    rest[0] = True
    m = traj.joints.shape[0]
    if blocks.n < 2 or m < 3:
        return rest
    motion_block = np.searchsorted(blocks.row, traj.block)
    step = np.max(np.abs(np.diff(traj.joints, axis=0)) / (machine.vmax * traj.period_s), axis=1)
    k = np.clip(np.searchsorted(motion_block, np.arange(1, blocks.n), side="left") - 1, 1, m - 2)
    rest[1:] |= np.maximum(step[k - 1], step[k]) < REST_STEP
    return rest


def program_rests(blocks) -> np.ndarray:
    """(nb,) bool: the rests the program itself demands (``MotionBlocks.rest_before``, block 0) and the changes
    between rapid and feed motion; every other junction, corners included, is passed at speed.  TOPP-RA on
    these chains (``--passed-corners``) constrains the velocity on both sides of a corner but not the
    acceleration of turning there (an infinite one): a lower bound, not a motion."""
    rest = np.asarray(blocks.rest_before, dtype=bool).copy()
    rest[0] = True
    rapid = blocks.motion == 0
    rest[1:] |= rapid[1:] != rapid[:-1]
    return rest


# -- TOPP-RA --------------------------------------------------------------------------------------------------

def _toppra():
    """The toppra modules (the ``bench`` extra: ``pip install '.[bench]'``)."""
    import toppra
    import toppra.algorithm
    import toppra.constraint
    from toppra.interpolator import AbstractGeometricPath
    return toppra, AbstractGeometricPath


def tabulated_path(s, joints, js, jss):
    """A toppra geometric path known at its gridpoints ``s`` only: the joints and their derivatives in s
    (given), plus s itself as a last, virtual joint (q = s, q' = 1, q'' = 0) that carries the feed limit.
    Evaluated anywhere but at exactly its gridpoints it raises (TOPP-RA never asks for more)."""
    _, AbstractGeometricPath = _toppra()
    ones = np.ones((s.shape[0], 1))
    values = (np.hstack((joints, s[:, None])), np.hstack((js, ones)), np.hstack((jss, 0.0 * ones)))

    class TabulatedPath(AbstractGeometricPath):
        def __call__(self, path_positions, order=0):
            q = np.asarray(path_positions, dtype=float)
            i = np.searchsorted(s, q)
            if np.any(i >= s.shape[0]) or not np.array_equal(s[np.minimum(i, s.shape[0] - 1)], q):
                raise ValueError("the tabulated path is known at its gridpoints only")
            return values[order][i]

        @property
        def dof(self):
            return values[0].shape[1]

        @property
        def path_interval(self):
            return np.array([s[0], s[-1]])

    return TabulatedPath()


@dataclass
class ChainSolution:
    time_s: float             # TOPP-RA's time from rest to rest (inf when it found none)
    s: np.ndarray             # gridpoints
    sd: np.ndarray            # path speed ds/dt at each (nan when it found none)


def toppra_chain(s, joints, js, jss, vlim, feed, amax) -> ChainSolution:
    """The time-optimal rest-to-rest motion along one chain by TOPP-RA (seidel solver, collocation
    discretization: each gridpoint's constraints on its own interval's path acceleration; toppra's default,
    interpolation, fails on many of the impeller's chains with "the controllable set can't be computed"
    near the final rest): ``s`` (n,) increasing gridpoints, ``joints``/``js``/``jss`` (n, nj) the
    joints and their derivatives in s, ``vlim`` (n, nj) joint velocity limits, ``feed`` (n,) the limit on
    ds/dt (inf: none), ``amax`` (nj,) joint accelerations.  The time is that of TOPP-RA's own output,
    constant ds/dt acceleration per interval: sum of 2 ds / (sd_i + sd_i+1)."""
    toppra, _ = _toppra()
    s = np.asarray(s, dtype=float)
    feed = np.where(np.isfinite(feed), feed, VIRTUAL_LIMIT)
    limits = np.empty((s.shape[0], vlim.shape[1] + 1, 2))
    limits[:, :-1, 1] = vlim
    limits[:, -1, 1] = feed
    limits[:, :, 0] = -limits[:, :, 1]

    def vlim_at(position):
        return limits[min(int(np.searchsorted(s, position)), s.shape[0] - 1)]

    path = tabulated_path(s, joints, js, jss)
    velocity = toppra.constraint.JointVelocityConstraintVarying(vlim_at)
    acceleration = toppra.constraint.JointAccelerationConstraint(
        np.append(amax, VIRTUAL_LIMIT), discretization_scheme=toppra.constraint.DiscretizationType.Collocation)
    problem = toppra.algorithm.TOPPRA([velocity, acceleration], path, gridpoints=s, solver_wrapper="seidel")
    _, sd, _ = problem.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        return ChainSolution(math.inf, s, np.full(s.shape[0], np.nan))
    with np.errstate(divide="ignore"):
        dt = 2.0 * np.diff(s) / (sd[1:] + sd[:-1])
    return ChainSolution(float(np.sum(dt)), s, sd)


@dataclass
class ToppraResult:
    time_s: float             # chains plus dwells
    chains: int
    points: int
    failed: list = field(default_factory=list)        # first source line of each chain TOPP-RA found no motion for
    chain_time_s: np.ndarray | None = None


def chain_points(grid: BlockGrid, b0: int, b1: int):
    """The gridpoints of the chain of blocks [b0, b1) (see Junctions in the module docstring): (index into the
    grid (n,), s from the chain's start (n,), joint velocity limit (n, nj), feed limit (n,))."""
    sizes = grid.last[b0:b1] - grid.first[b0:b1] + 1
    block = np.repeat(np.arange(b0, b1), sizes)
    index = np.arange(int(grid.first[b0]), int(grid.last[b1 - 1]) + 1)
    offset = np.concatenate(([0.0], np.cumsum(grid.length[b0:b1 - 1])))
    s = offset[block - b0] + grid.s_block[index]
    vlim = grid.vlim[block].copy()
    feed = grid.feed[block].copy()
    if b1 - b0 > 1:
        left, right = grid.last[b0:b1 - 1], grid.first[b0 + 1:b1]          # the two sides of each junction
        at = left - index[0]
        feed[at] = np.minimum(grid.feed[b0:b1 - 1], grid.feed[b0 + 1:b1])
        js_left, js_right = np.abs(grid.js[left]), np.abs(grid.js[right])
        steeper = np.maximum(js_left, js_right)
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.where(steeper > 0, js_left / steeper, 1.0)
        # |J_s,left| sd <= vlim share  <=>  max(|J_s,left|, |J_s,right|) sd <= vlim (a zero J_s,left: 0 <= 0)
        vlim[at] = np.minimum(grid.vlim[b0:b1 - 1], grid.vlim[b0 + 1:b1]) * share
        keep = np.ones(index.shape[0], dtype=bool)
        keep[right - index[0]] = False
        index, s, vlim, feed = index[keep], s[keep], vlim[keep], feed[keep]
    return index, s, vlim, feed


def toppra_time(grid: BlockGrid, rest: np.ndarray, blocks, machine, keep=None) -> ToppraResult:
    """TOPP-RA's time of the whole program: every chain (blocks from one rest to the next) a rest-to-rest
    problem on ``grid`` (``chain_points``), plus the dwells.  ``keep``: optional callable
    ``keep(chain, solution)`` for each."""
    starts = np.flatnonzero(rest)
    stops = np.append(starts[1:], blocks.n)
    times = np.empty(starts.shape[0])
    failed = []
    for c, (b0, b1) in enumerate(zip(starts.tolist(), stops.tolist())):
        index, s, vlim, feed = chain_points(grid, b0, b1)
        solution = toppra_chain(s, grid.joints[index], grid.js[index], grid.jss[index], vlim, feed, machine.amax)
        times[c] = solution.time_s
        if not math.isfinite(solution.time_s):
            failed.append(int(blocks.line[b0]))
        if keep is not None:
            keep(c, solution)
    dwell = float(np.sum(blocks.dwell_before_s)) + float(blocks.dwell_after_s)
    return ToppraResult(time_s=float(np.sum(times)) + dwell, chains=int(starts.shape[0]),
                        points=int(grid.s_block.shape[0]), failed=failed, chain_time_s=times)


# -- one case: a program, a machine, an interpolator ----------------------------------------------------------

def measure_case(program, machine, interpolator: str, dt_grid_s: float = DT_GRID_S, convergence: bool = False,
                 passed_corners: bool = False, per_block: bool = False):
    """cncmotion's plan and TOPP-RA's time of its paths for one program and interpolator: a dict of figures
    (``refused`` with the message where cncmotion refuses the program).  ``convergence``: TOPP-RA again on a
    grid of half the spacing; ``passed_corners``: TOPP-RA again with rests only where the program demands
    them (``program_rests``); ``per_block``: also each block's time in both motions (``per_block``: source
    line, cncmotion's samples times the period, TOPP-RA's time over the block's grid intervals)."""
    row = {"interpolator": interpolator}
    wall = time.perf_counter()
    try:
        traj = plan_motion(program, machine, interpolator)
    except CncMotionError as exc:
        row["refused"] = str(exc)
        return row
    row["cncmotion_wall_s"] = time.perf_counter() - wall
    blocks = motion_blocks(program, machine)
    row["cncmotion_s"] = traj.duration_s
    v, a, j = ratio_components(traj.joints, traj.period_s, machine.vmax, machine.amax, machine.jmax)
    row["worst_v"], row["worst_a"], row["worst_j"] = float(v.max()), float(a.max()), float(j.max())
    wall = time.perf_counter()
    grid = block_grid(traj, blocks, machine, dt_grid_s)
    rest = stream_rests(traj, blocks, machine)
    mismatch, where = grid.jet_mismatch()
    row.update(jet_mismatch=mismatch, jet_mismatch_line=int(blocks.line[where]))
    row.update(_feed_time(traj, blocks, grid))
    cncmotion_block_s = np.bincount(np.searchsorted(blocks.row, traj.block), minlength=blocks.n) * traj.period_s
    del traj
    toppra_block_s = np.zeros(blocks.n)
    result = toppra_time(grid, rest, blocks, machine,
                         keep=block_times_into(grid, rest, toppra_block_s) if per_block else None)
    if per_block:
        row["per_block"] = {"line": blocks.line.tolist(), "cncmotion_s": cncmotion_block_s.tolist(),
                            "toppra_s": toppra_block_s.tolist()}
    row["toppra_wall_s"] = time.perf_counter() - wall
    row.update(toppra_s=result.time_s, ratio=row["cncmotion_s"] / result.time_s, chains=result.chains,
               gridpoints=result.points, toppra_failed_lines=result.failed[:10],
               toppra_failed=len(result.failed), blocks=int(blocks.n))
    if passed_corners:
        loose = toppra_time(grid, program_rests(blocks), blocks, machine)
        row.update(toppra_passed_corners_s=loose.time_s, chains_passed_corners=loose.chains,
                   toppra_passed_corners_failed=len(loose.failed))
    if convergence:
        finer = block_grid_of(program, machine, interpolator, dt_grid_s / 2.0)
        row["toppra_s_half_grid"] = toppra_time(finer, rest, blocks, machine).time_s
        row["gridpoints_half_grid"] = int(finer.s_block.shape[0])
    return row


def block_times_into(grid: BlockGrid, rest: np.ndarray, out: np.ndarray):
    """A ``toppra_time`` ``keep`` that adds each chain's interval times to ``out`` (nb,) by block: an interval
    belongs to the block of its later gridpoint (a junction's point is the earlier block's last)."""
    starts = np.flatnonzero(rest)
    stops = np.append(starts[1:], out.shape[0])

    def keep(chain, solution):
        if not np.all(np.isfinite(solution.sd)):
            return
        index, _, _, _ = chain_points(grid, int(starts[chain]), int(stops[chain]))
        with np.errstate(divide="ignore"):
            dt = 2.0 * np.diff(solution.s) / (solution.sd[1:] + solution.sd[:-1])
        np.add.at(out, np.searchsorted(grid.last, index[1:]), dt)
    return keep


def block_grid_of(program, machine, interpolator, dt_grid_s):
    """``block_grid`` of the program's plan again (the trajectory is not kept between the two grids)."""
    traj = plan_motion(program, machine, interpolator)
    return block_grid(traj, motion_blocks(program, machine), machine, dt_grid_s)


def _feed_time(traj, blocks, grid) -> dict:
    """The programmed time (each block's measure length over its feed, rapids at the machine's rapid speed and
    rotary-only rapids, which have no feed, at none; dwells) and cncmotion's time in the feed blocks against
    their programmed time (the mean feed over F where F is one value)."""
    per_block = grid.length / grid.feed
    dwell = float(np.sum(blocks.dwell_before_s)) + float(blocks.dwell_after_s)
    motion_block = np.searchsorted(blocks.row, traj.block)
    in_feed = blocks.motion[motion_block] != 0
    feed_blocks = blocks.motion != 0
    spent = float(np.count_nonzero(in_feed)) * traj.period_s
    programmed_feed = float(np.sum(per_block[feed_blocks]))
    return {"programmed_s": float(np.sum(per_block)) + dwell,
            "mean_feed_over_F": programmed_feed / spent if spent > 0 else math.nan}


# -- the benchmark --------------------------------------------------------------------------------------------

def programs(names, directory, cam_points: int = 400):
    """(name, path or None, note) of each program asked for; the generated one (``cam_points`` curve points) is
    written to ``directory``."""
    out = []
    for name in names:
        if name == "impeller":
            out.append((name, IMPELLER if IMPELLER.is_file() else None, f"{IMPELLER} absent"))
        elif name == "boat":
            out.append((name, boat_program(), "boat-xyzac.ngc not found by dpkg -L linuxcnc-uspace"))
        elif name == "cam":
            path = Path(directory) / "cam-short-blocks.ngc"
            path.write_text(cam_blocks_program(n_points=cam_points))
            out.append((name, path, ""))
    return out


def _fmt(row, key, spec):
    value = row.get(key)
    return format(value, spec) if isinstance(value, (int, float)) and math.isfinite(value) else "-"


def print_table(name, rows):
    linear = next((r.get("cncmotion_s") for r in rows if r["interpolator"] == "linear"), None)
    linear_topp = next((r.get("toppra_s") for r in rows if r["interpolator"] == "linear"), None)
    print(f"\n{name}")
    print("| interpolator | cncmotion s | TOPP-RA s | ratio | vs linear | TOPP-RA vs linear | programmed s | "
          "mean feed / F | worst v / a / jerk | chains | gridpoints | wall cncmotion / TOPP-RA s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "refused" in r:
            print(f"| {r['interpolator']} | refused: {r['refused']} |")
            continue
        vs = r["cncmotion_s"] / linear if linear else math.nan
        vs_topp = r["toppra_s"] / linear_topp if linear_topp else math.nan
        print(f"| {r['interpolator']} | {_fmt(r, 'cncmotion_s', '.1f')} | {_fmt(r, 'toppra_s', '.1f')} | "
              f"{_fmt(r, 'ratio', '.3f')} | {vs:.3f} | {vs_topp:.3f} | {_fmt(r, 'programmed_s', '.1f')} | "
              f"{_fmt(r, 'mean_feed_over_F', '.3f')} | {_fmt(r, 'worst_v', '.3f')} / {_fmt(r, 'worst_a', '.3f')} / "
              f"{_fmt(r, 'worst_j', '.3f')} | {r['chains']} | {r['gridpoints']} | "
              f"{_fmt(r, 'cncmotion_wall_s', '.1f')} / {_fmt(r, 'toppra_wall_s', '.1f')} |")
    for r in rows:
        if "jet_mismatch" in r:
            print(f"  {r['interpolator']}: J_s against the joints' differences over each grid interval: "
                  f"{r['jet_mismatch']:.2e} of the joint's largest |J_s| (worst at line {r['jet_mismatch_line']})")
        if r.get("toppra_failed"):
            print(f"  {r['interpolator']}: TOPP-RA found no motion for {r['toppra_failed']} chain(s), first at "
                  f"line(s) {r['toppra_failed_lines']} (their time counted as inf)")
        if "toppra_passed_corners_s" in r:
            print(f"  corners passed at speed ({r['interpolator']}): TOPP-RA {r['toppra_passed_corners_s']:.1f} s "
                  f"on {r['chains_passed_corners']} chains (rests only where the program demands them; the "
                  f"turn at a corner unconstrained: a lower bound), {r['toppra_passed_corners_failed']} failed")
        if "per_block" in r:
            pb = r["per_block"]
            lost = np.array(pb["cncmotion_s"]) - np.array(pb["toppra_s"])
            worst = np.argsort(-lost, kind="stable")[:10]
            print(f"  {r['interpolator']}: blocks losing most against TOPP-RA (line: cncmotion / TOPP-RA s): " +
                  ", ".join(f"{pb['line'][k]}: {pb['cncmotion_s'][k]:.3f} / {pb['toppra_s'][k]:.3f}" for k in worst))
        if "toppra_s_half_grid" in r:
            print(f"  convergence ({r['interpolator']}): TOPP-RA {r['toppra_s']:.3f} s on {r['gridpoints']} "
                  f"gridpoints, {r['toppra_s_half_grid']:.3f} s on {r['gridpoints_half_grid']} (grid halved): "
                  f"{100 * (r['toppra_s'] / r['toppra_s_half_grid'] - 1):+.3f} %")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the generated program only, with the convergence check")
    ap.add_argument("--program", action="append", choices=("impeller", "boat", "cam"), help="default: all three")
    ap.add_argument("-i", "--interpolator", action="append", choices=INTERPOLATORS, help="default: all three")
    ap.add_argument("--jerk-scale", type=float, default=1.0, help="multiply every joint's jerk limit")
    ap.add_argument("--accel-scale", type=float, default=1.0, help="multiply every joint's acceleration limit")
    ap.add_argument("--machine", default=str(MACHINE), help="machine YAML (default: machines/xyzac-trt.yaml)")
    ap.add_argument("--dt-grid-ms", type=float, default=DT_GRID_S * 1e3, help="TOPP-RA grid spacing in time")
    ap.add_argument("--convergence", action="store_true",
                    help="also solve the first case on a grid of half the spacing (default with --quick)")
    ap.add_argument("--passed-corners", action="store_true",
                    help="also TOPP-RA with rests only where the program demands them (a lower bound)")
    ap.add_argument("--cam-points", type=int, help="points of the generated program (default 400, --quick 200)")
    ap.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    ap.add_argument("--per-block", action="store_true",
                    help="each block's time in cncmotion's motion and TOPP-RA's (into --json) and the blocks "
                         "where cncmotion loses most against TOPP-RA")
    args = ap.parse_args(argv)
    try:
        _toppra()
    except ImportError:
        sys.exit("bench_optimality needs toppra: pip install '.[bench]'")
    names = args.program or (["cam"] if args.quick else ["impeller", "boat", "cam"])
    interpolators = args.interpolator or list(INTERPOLATORS)
    report = {"machine": args.machine, "jerk_scale": args.jerk_scale, "accel_scale": args.accel_scale,
              "dt_grid_s": args.dt_grid_ms / 1e3, "programs": {}}
    with tempfile.TemporaryDirectory(prefix="bench_optimality_") as tmp:
        machine, scaled = scaled_machine(Path(args.machine), args.jerk_scale, args.accel_scale, tmp)
        print(f"machine {machine.name}" + (f" (written to {scaled})" if scaled else "") +
              f"; TOPP-RA grid {args.dt_grid_ms:g} ms at the feed; joint v and a limits, feed per block, no jerk")
        convergence = args.convergence or args.quick
        cam_points = args.cam_points or (200 if args.quick else 400)
        for name, path, note in programs(names, tmp, cam_points):
            if path is None:
                print(f"\n{name}: skipped ({note})")
                report["programs"][name] = {"skipped": note}
                continue
            program = parse_file(path, **program_options(machine))
            rows = []
            for interpolator in interpolators:
                rows.append(measure_case(program, machine, interpolator, args.dt_grid_ms / 1e3, convergence,
                                         args.passed_corners, args.per_block))
                convergence = False
            report["programs"][name] = {"path": str(path), "rows": rows}
            print_table(f"{name} ({path})", rows)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
