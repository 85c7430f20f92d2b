"""``cncmotion sweep``: the swept surface of a cylindrical cutter under the subdivided dual-quaternion motion."""

from __future__ import annotations

import time

import click
import numpy as np

from ..errors import CncMotionError, MotionError
from ..fileio import check_outputs


def _key_poses_from_program(program_path: str, machine_name: str | None, direct: bool):
    """(pose points (n, 3), quaternions (n, 4), tool axis in the tool frame, notes) of the program's moves."""
    from ..gcode import parse_file

    prog = parse_file(program_path)
    rows = np.flatnonzero(prog.motion >= 0)
    notes = []
    if rows.size == 0:
        raise MotionError(f"{program_path}: no motion blocks")
    if np.any(np.isin(prog.motion[rows], (2, 3))):
        notes.append("G2/G3 blocks are taken by their end points only")
    end = prog.end[rows]
    if direct:
        from ..sweep.poses import ac_quaternion

        tip, quat, axis = end[:, :3], ac_quaternion(end[:, 3], end[:, 5]), (0.0, 0.0, 1.0)
        notes.append("poses taken directly from X Y Z A C (R = Rz(C) Rx(A), cutter axis = z; no machine)")
    else:
        from ..machine import load_machine

        machine = load_machine(machine_name)
        tcp = machine.tcp_state(prog)[rows]
        joints = machine.program_to_joints(end, tcp)
        kin = machine.kinematics
        tip, quat = kin.forward(joints)
        axis = getattr(kin, "tool_direction", None)
        if axis is None:
            from ..geometry.quat import qconj, qrotate

            axis = qrotate(qconj(quat[0]), kin.tool_axis(quat[0]))
        notes.append(f"machine {machine.name}: tool tip and orientation by its forward kinematics")
    keep = np.ones(tip.shape[0], dtype=bool)
    same = (np.all(np.abs(np.diff(tip, axis=0)) < 1e-12, axis=1)
            & (np.abs(np.abs(np.sum(quat[1:] * quat[:-1], axis=1)) - 1.0) < 1e-15))
    keep[1:] = ~same
    if np.count_nonzero(~keep):
        notes.append(f"{np.count_nonzero(~keep)} repeated poses dropped")
    return tip[keep], quat[keep], np.asarray(axis, dtype=float), notes


@click.command("sweep")
@click.argument("program", required=False, type=click.Path(dir_okay=False))
@click.option("-m", "--machine", "machine_name", help="Machine YAML or shipped machine name (with PROGRAM).")
@click.option("--direct", is_flag=True,
              help="Take PROGRAM's X Y Z A C as the cutter pose directly (Table 4.1 convention), no machine.")
@click.option("--poses", "poses_file", type=click.Path(dir_okay=False, exists=True),
              help="CSV of key poses: x, y, z, theta_A, theta_C (deg), as Table 4.1.")
@click.option("--grid", "grid_file", type=click.Path(dir_okay=False, exists=True),
              help="CSV or YAML grid of poses: two-parameter motion (ch. 5).")
@click.option("--radius", type=float, required=True, help="Cutter radius (mm).")
@click.option("--height", type=float, required=True, help="Cutter height (mm).")
@click.option("--ref", type=float, default=0.0, show_default=True,
              help="Height of the pose point (tool tip / pivot) above the cutter's bottom face (mm).")
@click.option("--rounds", type=int, default=4, show_default=True, help="Subdivision rounds.")
@click.option("--w", "w", type=float, default=1.0 / 16.0, show_default="1/16", help="4-point shape parameter, 0 < w < 1/8.")
@click.option("--line", type=click.Choice(["tangent", "midpoint"]), default="tangent", show_default=True,
              help="Screw line at each position: the motion's tangent (Eq. 4.5), or the dissertation's "
                   "midpoint line S_i-Q (Eq. 4.7; not the motion's velocity, see cncmotion.sweep.motion).")
@click.option("--samples", type=int, default=41, show_default=True,
              help="Heights per branch of a characteristic curve (and one fewer uniform angles between); "
                   "each grazing arc of an edge gets 4.5x this many samples.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Triangle mesh to write: .ply (coloured, labelled), .stl or .obj.")
@click.option("--stl", "stl_file", type=click.Path(dir_okay=False), help="Also write a binary STL.")
@click.option("--obj", "obj_file", type=click.Path(dir_okay=False), help="Also write an OBJ.")
@click.option("--points", "points_file", type=click.Path(dir_okay=False),
              help="Also write the point set as CSV (position, u, feature, x, y, z).")
@click.option("--plot", "plot_file", type=click.Path(dir_okay=False), help="Also write a PNG view (matplotlib).")
@click.option("--check", is_flag=True, help="Run the independent envelope check (N . V = 0) and print it.")
def sweep(program, machine_name, direct, poses_file, grid_file, radius, height, ref, rounds, w, line, samples,
          output, stl_file, obj_file, points_file, plot_file, check):
    """Swept surface of a cylindrical cutter (radius, height) moved through the key poses of PROGRAM (with -m
    MACHINE, or --direct), of a --poses CSV, or of a --grid of poses (two-parameter motion).

    The key poses are subdivided as dual quaternions by the 4-point scheme (open ends by doubled end points);
    at every position the characteristic curve of the cylindrical face (wedge products of moved planes),
    the rulings of the top and bottom planes clipped to their discs and the grazing points of the circular
    edges are computed and written as a triangle mesh labelled by feature.

    From a program the key poses are the end poses of its motion blocks (G0-G3; arcs by their end points),
    repeated poses dropped, all as one motion (no run splitting); the start position before the first
    move is not a key pose.
    """
    from ..sweep.model import FEATURES, Cylinder
    from ..sweep.mesh import build_mesh, plot_png, write_mesh, write_points

    check_outputs({"-o": output, "--stl": stl_file, "--obj": obj_file, "--points": points_file, "--plot": plot_file},
                  inputs=[program, machine_name, poses_file, grid_file])

    sources = sum(bool(x) for x in (program, poses_file, grid_file))
    if sources != 1:
        raise click.UsageError("give exactly one of PROGRAM, --poses FILE or --grid FILE")
    if program and not (machine_name or direct):
        raise click.UsageError("PROGRAM needs -m MACHINE (or --direct to read X Y Z A C as poses)")
    if program and machine_name and direct:
        raise click.UsageError("-m and --direct exclude each other")
    if samples < 2:
        raise click.UsageError("--samples must be >= 2")
    cyl = Cylinder(radius, height, ref)
    t0 = time.perf_counter()
    notes = []
    if grid_file:
        from ..sweep.grid_input import read_grid
        from ..sweep.tensor import subdivide_grid_motion, sweep_cylinder_grid

        tip, quat, src = read_grid(grid_file)
        motion = subdivide_grid_motion(tip, quat, cyl, rounds, w, line=line)
        surface = sweep_cylinder_grid(motion, cyl, n_edge=9 * samples)
        key_points = tip
        desc = (f"{src}: {tip.shape[0]} x {tip.shape[1]} key poses, {rounds} rounds -> "
                f"{motion.q.shape[0]} x {motion.q.shape[1]} positions")
    else:
        from ..sweep.cylinder import cylinder_keys, sweep_cylinder
        from ..sweep.motion import subdivide_motion

        if poses_file:
            from ..sweep.poses import poses_from_table, read_pose_csv

            with open(poses_file, encoding="utf-8") as f:
                rows = read_pose_csv(f.read(), poses_file)
            tip, quat = poses_from_table(rows)
            axis = np.array([0.0, 0.0, 1.0])
            src = poses_file
        else:
            tip, quat, axis, notes = _key_poses_from_program(program, machine_name, direct)
            src = program
        if tip.shape[0] < 2:
            raise MotionError(f"{src}: a swept surface needs at least 2 distinct key poses")
        keys = cylinder_keys(tip, quat, cyl, axis)
        motion = subdivide_motion(keys, rounds, w, line=line)
        surface = sweep_cylinder(motion, cyl, n_z=samples, n_edge=9 * samples)
        key_points = tip
        desc = (f"{src}: {motion.n_keys} key poses, {rounds} rounds, w = {motion.w:g} -> {motion.n_positions} "
                f"positions ({motion.n_inbetween} in-between)")
    t_sweep = time.perf_counter() - t0
    mesh = build_mesh(surface)
    comment = (f"cncmotion sweep: {desc}\ncylinder radius {radius:g} height {height:g} ref {ref:g}; "
               f"screw line: {line}")
    write_mesh(output, mesh, comment)
    for path, ext in ((stl_file, ".stl"), (obj_file, ".obj")):
        if path:
            if not path.lower().endswith(ext):
                raise CncMotionError(f"{path}: expected a file name ending in {ext}")
            write_mesh(path, mesh, comment)
    if points_file:
        write_points(points_file, surface)
    if plot_file:
        plot_png(plot_file, mesh, title=desc, key_points=key_points)
    counts = surface.count()
    click.echo(desc, err=True)
    for n in notes:
        click.echo(f"note: {n}", err=True)
    click.echo("samples on the swept surface: " + ", ".join(f"{k} {counts.get(k, 0)}" for k in FEATURES
                                                            if k in counts), err=True)
    click.echo(f"mesh: {mesh.vertices.shape[0]} vertices, {mesh.n_faces} triangles -> {output}", err=True)
    click.echo(f"swept surface computed in {t_sweep * 1000:.1f} ms", err=True)
    if check:
        if grid_file:
            from ..sweep.tensor import envelope_check_grid as run_check
        else:
            from ..sweep.check import envelope_check as run_check
        for text in run_check(surface).lines():
            click.echo(text, err=True)

