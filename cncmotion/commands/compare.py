"""``cncmotion compare PROGRAM -m MACHINE``: linear, biarc (and subdivision) side by side, one table.

Every interpolator runs through ``cncmotion.pipeline.plan_motion`` with the same machine limits and time
law; the measures are ``cncmotion.compare.stream_metrics`` on the joints each one emits (realized
tool tip and tool axis by forward kinematics).  ``--against FILE`` adds a recorded joint stream of the
same program (read by ``cncmotion.emit.readers``, as ``cncmotion check`` reads it: LinuxCNC's recordings,
halsampler text, a stream of ours in any format, CSV, NPY/NPZ) as one more column; it has no block index,
so its junctions and feeds are those of the nearest programmed segment.  After the table, each
interpolator's slowest blocks (the most time lost against the programmed time, ``format_slowest``); the
JSON holds every block's account (``block_time`` of each column).
"""

from __future__ import annotations

import importlib.util
import json

import click
import numpy as np

from ..block_time import programmed_block_time_s, slowest_blocks, trajectory_block_time
from ..compare import (
    format_table,
    program_axis_speed,
    read_joint_stream,
    realized_axis_deviation_deg,
    resample,
    stream_metrics,
)
from ..errors import CncMotionError, MotionError
from ..fileio import atomic_output, check_outputs
from ..interpolate import INTERPOLATORS
from ..nearest_path import nearest_path_distance
from ..reference_path import reference_path
from .plugin_options import InterpolatorOptionsHelp, RegistryChoice, parse_option_words
from .limit_options import resource_limit_options
from .tolerance_options import tolerance_options, with_tolerances
from ..comparison_page import write_html
from ..plots import X_AXES, write_figures

DEFAULT_INTERPOLATORS = ("linear", "biarc", "subdivision")


def available_interpolators(names=DEFAULT_INTERPOLATORS) -> list[str]:
    """The default interpolators that are registered and whose module exists (subdivision is optional)."""
    out = []
    for name in names:
        entry = INTERPOLATORS.get(name)
        if entry is not None and importlib.util.find_spec(entry.module) is not None:
            out.append(name)
    return out


class ProgramReference:
    """What every column is measured against: the programmed segments and their feeds (motion blocks)."""

    def __init__(self, program, machine):
        from ..interpolate.base import MEASURE_ROTARY
        from ..blocks.segment import motion_blocks
        from ..pipeline import no_motion_error

        self.blocks = blocks = motion_blocks(program, machine)
        if blocks.n == 0:
            raise no_motion_error()
        self.key_joints = np.vstack((blocks.start_joints[:1], blocks.end_joints))
        # the programmed path: block end points, arcs densified within ``sagitta_mm`` (``reference_path``)
        self.key_tip_mm, self.key_axis, self.segment_block, self.sagitta_mm = reference_path(blocks, machine)
        self.programmed_s = programmed_block_time_s(blocks)
        self.rotary_only = blocks.measure == MEASURE_ROTARY
        # G94: F per minute along LinuxCNC's feed measure (X Y Z length, or the rotary length of a
        # rotary-only block).  G93 (inverse time): the block takes 1/F minutes whatever path runs it, so its
        # feed is the length that path gives the block times F per minute: the chord's for a recorded stream
        # (a controller running the program's lines), the smoothed path's own for cncmotion's (``metrics``).
        # G93 arcs are left out of the chord reference (their length is not the chord's).
        delta = blocks.end - blocks.start
        length = np.where(self.rotary_only, np.linalg.norm(delta[:, 3:], axis=1), np.linalg.norm(delta[:, :3], axis=1))
        self.inverse_time = (blocks.feed_mode == 93) & (blocks.motion != 0)
        per_min = np.where(self.inverse_time, length * blocks.feed, blocks.feed)
        feed = np.where((blocks.motion == 0) | (self.inverse_time & (blocks.motion >= 2)), np.nan, per_min / 60.0)
        self.feed_per_block = feed                       # mm/s or deg/s, NaN for rapids and G93 arcs
        self.machine = machine

    def block_of_rows(self, rows: np.ndarray) -> np.ndarray:
        """Motion-block index of program rows (a trajectory's ``block``)."""
        idx = np.searchsorted(self.blocks.row, rows)
        return np.clip(idx, 0, self.blocks.n - 1)

    def metrics(self, joints: np.ndarray, period_s: float, block: np.ndarray | None,
                planned_feed: np.ndarray | None = None) -> dict:
        """``stream_metrics`` of joints (m, nj) internal units; ``block``: motion block per sample or None;
        ``planned_feed``: the time law's feed per motion block (a cncmotion trajectory's ``block_feed``), the
        reference of its G93 blocks."""
        machine = self.machine
        kin = machine.kinematics
        tip, quat = kin.forward(joints)
        axis = kin.tool_axis(quat)
        if block is None:
            _, segment = nearest_path_distance(tip, self.key_tip_mm, return_segment=True)
            block = self.segment_block[segment]
        tcp = self.blocks.tcp[block]
        program_xyz = np.where(tcp[:, None], tip, joints[:, kin.linear_index])
        rotary_deg = np.degrees(joints[:, kin.rotary_index])
        speed = program_axis_speed(program_xyz, rotary_deg, period_s, self.rotary_only[block])
        # a sample's speed spans it and the previous one: the first sample of a block belongs to both
        feed = self.feed_per_block
        if planned_feed is not None and self.inverse_time.any():
            feed = np.where(self.inverse_time & np.isfinite(planned_feed), planned_feed, feed)
        return stream_metrics(joints, period_s, rotary=machine.rotary, vmax=machine.vmax, amax=machine.amax,
                              jmax=machine.jmax, tip_mm=tip, tool_axis=axis, key_tip_mm=self.key_tip_mm,
                              key_axis=self.key_axis, block=block, feed_speed=speed,
                              feed_ref=feed[block], feed_move=self.blocks.motion[block] != 0,
                              segment_block=self.segment_block,
                              tolerance=(self.blocks.tolerance_mm, self.blocks.tolerance_deg, self.blocks.line))

    def time_account(self, rows: np.ndarray, period_s: float) -> dict:
        """``block_time_account`` of a trajectory whose samples carry program rows ``rows`` (its ``block``)."""
        return trajectory_block_time(self.blocks, rows, period_s, self.programmed_s)


def compare_program(program, machine, interpolators, options: dict | None = None, corner_deg: float | None = None,
                    against: str | None = None, against_name: str = "recorded", against_period_s: float | None = None,
                    limits=None):
    """Plan every interpolator and measure it; returns (report dict, {name: trajectory or (t, joints)}).

    An interpolator whose motion cannot be planned (a ``CncMotionError``: the time law gave up, a joint
    leaves its range, ...) gets a column ``{"refused": message}`` and no stream: the comparison is still
    made of the others.  If every column is refused, the first error is raised.
    """
    from ..pipeline import located_in, plan_motion

    options = options or {}
    unknown = sorted(set(options) - set(interpolators))
    if unknown:
        raise MotionError(f"options given for {', '.join(unknown)}, which is not compared "
                          f"(comparing {', '.join(interpolators)})")
    with located_in(program.filename):
        ref = ProgramReference(program, machine)
    columns, streams = {}, {}
    first_error = None
    for name in interpolators:
        kwargs = {"limits": limits}
        if corner_deg is not None:
            kwargs["corner_deg"] = corner_deg
        try:
            traj = plan_motion(program, machine, name, options.get(name), **kwargs)
        except CncMotionError as exc:
            columns[name] = {"refused": str(exc), "warnings": []}
            first_error = first_error or exc
            continue
        columns[name] = ref.metrics(traj.joints, traj.period_s, ref.block_of_rows(traj.block), traj.block_feed)
        columns[name]["block_time"] = ref.time_account(traj.block, traj.period_s)
        # the interpolated orientation against the one the joints realize (the IK's projection, trap 4)
        ik_dev = realized_axis_deviation_deg(traj.quat, traj.joints, machine.kinematics)
        columns[name]["ik_axis_dev_max_deg"] = float(np.max(ik_dev)) if ik_dev.size else 0.0
        columns[name]["warnings"] = list(traj.warnings)
        streams[name] = traj
    if against:
        period = float(machine.period_s)
        t, values = read_joint_stream(against, machine.n_joints, against_period_s or period, machine.joint_names,
                                      machine.output_units)
        if t.size > 1 and abs((t[1] - t[0]) - period) > 1e-9 * period:
            values = resample(t, values, period)
            t = np.arange(values.shape[0]) * period
        joints = machine.joints_from_output(values)
        columns[against_name] = ref.metrics(joints, period, None)
        streams[against_name] = (t, joints)
    if not streams and first_error is not None:
        raise first_error
    report = {
        "program": program.filename,
        "machine": machine.name,
        "period_s": float(machine.period_s),
        "joint_names": list(machine.joint_names),
        "units": list(machine.output_units),
        "interpolators": list(interpolators),
        "options": options,
        "corner_deg": corner_deg,
        "reference_sagitta_mm": ref.sagitta_mm,
        "columns": columns,
    }
    return report, streams


def _figures(report, streams, ref: ProgramReference, machine, x_axis: str):
    """Every run placed along the program (``cncmotion.plots``) and the figures rendered."""
    from ..plots import program_view, render_figures, run_view

    view = program_view(ref, machine)
    runs = {}
    for name, s in streams.items():
        if isinstance(s, tuple):
            t, joints = s
            runs[name] = run_view(view, ref, machine, t, joints, machine.period_s)
        else:
            runs[name] = run_view(view, ref, machine, s.t_s, s.joints, s.period_s, ref.block_of_rows(s.block))
    return render_figures(view, runs, x_axis, f"{report['program'].rsplit('/', 1)[-1]} on {report['machine']}")


@click.command("compare", cls=InterpolatorOptionsHelp)
@click.argument("program_path", metavar="PROGRAM", type=click.Path(dir_okay=False))
@click.option("-m", "--machine", "machine_name", required=True, help="Machine YAML file or shipped machine name.")
@click.option("-i", "--interpolator", "interpolators", multiple=True, type=RegistryChoice(INTERPOLATORS),
              help="Interpolator to compare (repeat; default: linear, biarc and subdivision where installed).")
@click.option("-O", "--option", "option_words", multiple=True, metavar="INTERP.KEY=VALUE",
              help="Interpolator option, e.g. -O biarc.weight=2 -O biarc.tangent_magnitude=constant (every key is "
                   "listed below).")
@click.option("--corner-deg", type=float, default=None,
              help="Split runs at corners sharper than this (default: the machine's interpolation.corner_deg).")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Also write the numbers as JSON ('-' for stdout).")
@click.option("--against", "against_path", type=click.Path(exists=True, dir_okay=False), default=None,
              help="A recorded joint stream of the same program (any stream `cncmotion check` reads).")
@click.option("--against-name", default="recorded", show_default=True, help="Column name of --against.")
@click.option("--against-period-ms", type=float, default=None,
              help="Sample period of --against when it has no time column (default: the machine's).")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False), default=None,
              help="Write PNG and SVG figures into this directory (needs matplotlib).")
@click.option("--html", "html_path", type=click.Path(dir_okay=False), default=None,
              help="Write one self-contained HTML page with the table and the figures (needs matplotlib).")
@click.option("--x-axis", type=click.Choice(X_AXES), default="progress", show_default=True,
              help="What the figures draw against: program progress (path length along F), source line, time.")
@click.option("--tool-table", type=click.Path(dir_okay=False), default=None,
              help="LinuxCNC tool.tbl (lengths in mm) for G43 H (default: the machine YAML's program.tool_table).")
@click.option("--subroutine-path", multiple=True, type=click.Path(file_okay=False),
              help="Directory searched for NAME.ngc by 'o<NAME> call' (repeatable; before the machine YAML's).")
@tolerance_options
@resource_limit_options
def compare(program_path, machine_name, interpolators, option_words, corner_deg, json_path, against_path,
            against_name, against_period_ms, plot_dir, html_path, x_axis, tool_table, subroutine_path, limits,
            tolerance):
    """Compare linear, biarc and subdivision joint trajectories of PROGRAM on MACHINE in one table."""
    from ..gcode import parse_file, program_options
    from ..machine import load_machine

    check_outputs({"--json": json_path, "--html": html_path}, inputs=[program_path, machine_name, against_path])
    machine = with_tolerances(load_machine(machine_name), tolerance)
    program = parse_file(program_path, **program_options(machine, tool_table, subroutine_path))
    program.check_axes(machine.program_axes, machine.name)
    names = list(interpolators) or available_interpolators()
    options = parse_option_words(option_words)
    period_s = against_period_ms / 1000.0 if against_period_ms else None
    if against_name in names:
        raise click.BadParameter(f"{against_name!r} is already an interpolator column", param_hint="--against-name")
    report, streams = compare_program(program, machine, names, options, corner_deg, against_path, against_name,
                                      period_s, limits)
    click.echo(f"{program.filename} on {machine.name} (period {machine.period_s * 1000:g} ms)")
    table = format_table(report["columns"], report["joint_names"], report["units"])
    click.echo(table, nl=False)
    click.echo(format_slowest(report["columns"]), nl=False)
    notes = []
    for name, col in report["columns"].items():
        notes += [f"warning ({name}): {w}" for w in col.get("warnings", [])]
        notes += [f"refused ({name}): {col['refused']}"] if col.get("refused") else []
    for note in notes:
        click.echo(note, err=True)
    if json_path:
        with atomic_output(json_path) as f:
            json.dump(report, f, indent=1, default=_json_default)
            f.write("\n")
    if plot_dir or html_path:
        figures = _figures(report, streams, ProgramReference(program, machine), machine, x_axis)
        if plot_dir:
            written = write_figures(plot_dir, figures)
            click.echo(f"wrote {len(written)} figures to {plot_dir}", err=True)
        if html_path:
            write_html(html_path, f"{program.filename} on {machine.name} (period {machine.period_s * 1000:g} ms)",
                       table, figures, notes)
            click.echo(f"wrote {html_path}", err=True)


SLOWEST_BLOCKS = 10


def format_slowest(columns: dict[str, dict], n: int = SLOWEST_BLOCKS) -> str:
    """Per interpolator column, the n feed blocks that lose the most time against their programmed time."""
    lines = []
    for name, col in columns.items():
        account = col.get("block_time")
        if not account:
            continue
        lines.append(f"slowest blocks ({name}): {account['planned_total_s']:.4g} s planned for "
                     f"{account['programmed_total_s']:.4g} s programmed (feed blocks)")
        lines.append(f"  {'line':>7}  {'programmed [s]':>14}  {'planned [s]':>11}  {'lost [s]':>9}")
        for line, programmed, planned, lost in slowest_blocks(account, n):
            lines.append(f"  {line:>7}  {programmed:>14.4g}  {planned:>11.4g}  {lost:>9.4g}")
    return "\n".join(lines) + "\n" if lines else ""


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


__all__ = ["compare", "compare_program", "ProgramReference", "available_interpolators", "parse_option_words"]
