"""``cncmotion convert PROGRAM -m MACHINE -o OUT``: a part program -> a dense joint-reference stream.

Parses the program, plans the motion a window of blocks at a time (``cncmotion.streaming``: the samples of
``cncmotion.pipeline.plan_motion``, run splitting, the chosen interpolator, the time law within the machine's
limits, sampling at its period), checks the joint limits, spools the samples and writes the stream atomically
(the format's writer of ``cncmotion.emit``); ``--report`` plans the whole program at once and adds a JSON
summary.  Nothing is written when anything fails.  Several programs (or ``-j N``): ``convert_batch``.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass

import click
import numpy as np

from ..errors import CncMotionError
from ..emit.formats import FORMATS
from ..fileio import atomic_output, check_outputs, commit_outputs
from ..interpolate import INTERPOLATORS
from ..streaming import DEFAULT_WINDOW_BLOCKS
from .plugin_options import InterpolatorOptionsHelp, RegistryChoice, parse_option_words
from .limit_options import resource_limit_options
from .tolerance_options import tolerance_options, with_tolerances

# CLI option -> (interpolator it belongs to, key of that interpolator's option dict)
INTERPOLATOR_OPTIONS = {
    "weight": ("biarc", "weight"),
    "tangent": ("biarc", "tangent"),
    "w": ("subdivision", "w"),
}


class Progress:
    """A one-line progress display on stderr (only when stderr is a terminal and not --quiet)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.last = 0.0
        self.shown = False

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.last < 0.1 and done < total:
            return
        self.last = now
        frac = done / total if total else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{stage:<12} [{bar:<30}] {100 * frac:5.1f}%")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\r" + " " * 60 + "\r")
            sys.stderr.flush()


def interpolator_options(interpolator: str, given: dict) -> dict:
    """The option dict for ``interpolator`` from the CLI values ``given`` (name -> value or None)."""
    out = {}
    for name, value in given.items():
        if value is None:
            continue
        owner, key = INTERPOLATOR_OPTIONS[name]
        if owner != interpolator:
            raise click.UsageError(f"--{name} is an option of the {owner} interpolator; "
                                   f"it cannot be used with --interpolator {interpolator}")
        out[key] = value
    return out


def option_words_for(interpolator: str, words) -> dict:
    """The ``-O INTERP.KEY=VALUE`` words of the chosen interpolator as its option dict; a word naming another
    interpolator is refused (it would silently do nothing)."""
    parsed = parse_option_words(words)
    for name in parsed:
        if name != interpolator:
            raise click.UsageError(f"-O {name}.KEY=VALUE names the {name} interpolator; this conversion uses "
                                   f"--interpolator {interpolator}")
    return parsed.get(interpolator, {})


def report_dict(traj, program_path: str, machine, fmt: str, output: str, options: dict, elapsed_s: float) -> dict:
    """The --report JSON: samples, duration, per-joint max |v| |a| |j| and ratios to the limits, warnings."""
    from ..emit.stats import joint_stats
    scale = machine.output_scale
    stats = joint_stats(traj.joints_out(), traj.period_s, machine.vmax * scale, machine.amax * scale,
                        machine.jmax * scale, joint_names=machine.joint_names)
    return {
        "program": program_path,
        "machine": machine.name,
        "interpolator": traj.interpolator,
        "options": options,
        "format": fmt,
        "output": output,
        "period_s": traj.period_s,
        "samples": traj.n_samples,
        "duration_s": traj.duration_s,
        "units": dict(zip(machine.joint_names, machine.output_units)),
        "joints": stats,
        "warnings": list(traj.warnings),
        "tool_velocity": tool_velocity_summary(traj),
        "time_law": traj.stats,
        "elapsed_s": elapsed_s,
    }


def _block_time(blocks, traj) -> dict:
    """Per motion block: programmed time against the planned one (``cncmotion.block_time.block_time_account``)."""
    from ..block_time import trajectory_block_time
    return trajectory_block_time(blocks, traj.block, traj.period_s)


def _path_deviation(blocks, machine, traj) -> dict:
    """Tip and tool-axis deviations from the programmed path, and against the tolerance in effect
    (``cncmotion.compare.trajectory_path_deviation``, the measures of ``compare``'s table)."""
    from ..compare import trajectory_path_deviation
    return trajectory_path_deviation(blocks, machine, traj.joints, traj.block)


def tool_velocity_summary(traj) -> dict | None:
    """Angular and tool-tip velocity of the tool at the samples, from the path's dual velocity (App. A).

    Only paths that provide ``dual_velocity(u)`` (``Path.provides_dual_velocity``: the subdivision motion)
    contribute; ``None`` when none does.
    The path gives omega and v0 per unit u; the time law's du/dt (central differences of the samples' u
    within one path) turns them into rad/s and mm/s.  ``tip_check_mm_s`` is the largest difference between the
    tip speed so obtained and the finite-difference speed of the sampled tips: a check of both.
    """
    if traj.u is None or traj.path_index is None or not traj.paths:
        return None
    rows = [i for i, path in enumerate(traj.paths) if path.provides_dual_velocity]
    if not rows:
        return None
    u, index, period = traj.u, traj.path_index, traj.period_s
    same = (index[2:] == index[1:-1]) & (index[:-2] == index[1:-1])
    inner = np.flatnonzero(same) + 1
    inner = inner[np.isin(index[inner], rows)]
    if inner.size == 0:
        return None
    du_dt = (u[inner + 1] - u[inner - 1]) / (2.0 * period)
    omega = np.empty((inner.size, 3))
    v0 = np.empty((inner.size, 3))
    for i in rows:
        sel = index[inner] == i
        if np.any(sel):
            omega[sel], v0[sel] = traj.paths[i].dual_velocity(u[inner[sel]])
    omega *= du_dt[:, None]
    tip_velocity = v0 * du_dt[:, None] + np.cross(omega, traj.tip_mm[inner])
    tip_speed = np.linalg.norm(tip_velocity, axis=1)
    fd_speed = np.linalg.norm(traj.tip_mm[inner + 1] - traj.tip_mm[inner - 1], axis=1) / (2.0 * period)
    angular = np.degrees(np.linalg.norm(omega, axis=1))
    return {
        "samples": int(inner.size),
        "max_angular_deg_s": float(angular.max()),
        "rms_angular_deg_s": float(np.sqrt(np.mean(angular ** 2))),
        "max_tip_mm_s": float(tip_speed.max()),
        "rms_tip_mm_s": float(np.sqrt(np.mean(tip_speed ** 2))),
        "tip_check_mm_s": float(np.max(np.abs(tip_speed - fd_speed))),
    }


@click.command("convert", cls=InterpolatorOptionsHelp)
@click.argument("programs", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-m", "--machine", "machine_name", required=True, help="Machine YAML file or shipped machine name.")
@click.option("-i", "--interpolator", type=RegistryChoice(INTERPOLATORS), default="linear", show_default=True,
              help="How the programmed blocks are interpolated.")
@click.option("-f", "--format", "fmt", type=RegistryChoice(FORMATS), default="halstreamer",
              show_default=True,
              help="Output format.")
@click.option("-o", "--output", required=True,
              help="Output file, or - for standard output; with several programs (or -j) an existing directory, "
                   "which gets one stream per program named after it (PROGRAM's stem and the format's extension).")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Convert the programs in this many processes at once (one process per program).")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), default=None,
              help="Write a JSON summary (samples, duration, joint v/a/j maxima and ratios, warnings, per-block "
                   "programmed and planned time); the whole program is then planned in memory at once.")
@click.option("--window-blocks", type=click.IntRange(min=1), default=DEFAULT_WINDOW_BLOCKS, show_default=True,
              help="Motion blocks planned at a time: the stream is planned and spooled a window at a time, cut "
                   "where the machine rests (the samples are those of the whole program's plan).")
@click.option("--corner-deg", type=float, default=None,
              help="Corner angle above which runs are split (default: the machine's interpolation.corner_deg).")
@click.option("--weight", type=float, default=None, help="biarc: weight of every orientation arc (> 0).")
@click.option("--tangent", type=str, default=None, help="biarc: tangent estimation (local | angular_velocity).")
@click.option("--w", "w", type=float, default=None, help="subdivision (scheme 4point): shape parameter, 0 < w < 1/8.")
@click.option("-O", "--option", "option_words", multiple=True, metavar="INTERP.KEY=VALUE",
              help="Option of the chosen interpolator (e.g. -O biarc.ik=projected; every key is listed below); applied "
                   "after --weight, --tangent and --w.")
@click.option("--tool-table", type=click.Path(dir_okay=False), default=None,
              help="LinuxCNC tool.tbl (lengths in mm) for G43 H (default: the machine YAML's program.tool_table).")
@click.option("--subroutine-path", multiple=True, type=click.Path(file_okay=False),
              help="Directory searched for NAME.ngc by 'o<NAME> call' (repeatable; before the machine YAML's).")
@click.option("-q", "--quiet", is_flag=True, help="No progress display and no warnings on stderr.")
@tolerance_options
@resource_limit_options
def convert(programs, machine_name, interpolator, fmt, output, jobs, report_path, window_blocks, corner_deg, weight,
            tangent, w, option_words, tool_table, subroutine_path, quiet, limits, tolerance):
    """Convert PROGRAMS into joint streams for MACHINE, one sample per controller period."""
    options = interpolator_options(interpolator, {"weight": weight, "tangent": tangent, "w": w})
    options.update(option_words_for(interpolator, option_words))
    job = ConversionJob(machine_name=machine_name, interpolator=interpolator, fmt=fmt, corner_deg=corner_deg,
                        options=options, tool_table=tool_table, subroutine_path=subroutine_path, quiet=quiet,
                        limits=limits, tolerance=tolerance, window_blocks=window_blocks)
    if len(programs) > 1 or jobs is not None:
        from .convert_batch import convert_batch
        return convert_batch(job, programs, output, jobs or 1, report_path, convert_program)
    convert_program(job, programs[0], output, report_path)
    return 0


@dataclass(frozen=True)
class ConversionJob:
    """What ``convert`` does to each of its programs (the options of the command line)."""

    machine_name: str
    interpolator: str
    fmt: str
    corner_deg: float | None
    options: dict
    tool_table: str | None
    subroutine_path: tuple
    quiet: bool
    limits: object
    tolerance: object
    window_blocks: int = DEFAULT_WINDOW_BLOCKS


def convert_program(job: ConversionJob, program: str, output: str, report_path: str | None = None,
                    label: str | None = None) -> None:
    """Convert one program into ``output`` (atomically, with its sidecar and report, or nothing); ``label``
    names the program in the summary line (a batch's)."""
    from ..emit import sidecar_of
    from ..gcode import ProgramChunks, parse_file, program_options
    from ..machine import load_machine

    check_outputs({"-o": output, "the sidecar of -o": sidecar_of(output, job.fmt), "--report": report_path},
                  inputs=[program, job.machine_name])
    started = time.monotonic()
    progress = Progress(enabled=not job.quiet and sys.stderr.isatty())
    try:
        machine = with_tolerances(load_machine(job.machine_name), job.tolerance)
        options = program_options(machine, job.tool_table, job.subroutine_path)
        if report_path:
            prog = parse_file(program, **options)
            prog.check_axes(machine.program_axes, machine.name)
            done = _convert_whole(job, prog, machine, program, output, report_path, progress, started)
        else:       # read a chunk of lines at a time (every line checked once first, nothing kept)
            prog = ProgramChunks(program, **options)
            prog.validate(machine.program_axes, machine.name)
            done = _convert_streamed(job, prog, machine, program, output, progress)
    finally:
        progress.close()
    commit_outputs()                    # the stream, its sidecar and the report appear together, or none
    if not job.quiet:
        n_samples, duration_s, warnings = done
        for warning in warnings:
            click.echo(f"cncmotion: warning: {label + ': ' if label else ''}{warning}", err=True)
        click.echo(f"cncmotion: {label + ': ' if label else ''}{n_samples} samples, {duration_s:.3f} s of motion at "
                   f"{1000 * float(machine.period_s):g} ms ({job.interpolator})", err=True)


def _stream_meta(job, machine, program: str, duration_s: float):
    from ..emit import StreamMeta
    return StreamMeta(machine=machine.name, program=program, period_s=float(machine.period_s),
                      joint_names=machine.joint_names, units=machine.output_units,
                      extra={"interpolator": job.interpolator, "options": job.options, "duration_s": duration_s})


def _convert_streamed(job, prog, machine, program, output, progress):
    """Plan and spool a window at a time (``cncmotion.streaming``), then write the stream file."""
    from ..streaming import SpooledStream, stream_motion
    spool = SpooledStream(machine, directory=_spool_directory(output))
    try:
        summary = stream_motion(prog, machine, job.interpolator, spool, job.options, progress=progress,
                                corner_deg=job.corner_deg, limits=job.limits, window_blocks=job.window_blocks)
        meta = _stream_meta(job, machine, program, summary.duration_s)

        def written(n):
            progress("write", n, summary.n_samples)

        spool.write_to(output, job.fmt, meta, progress=written)
    finally:
        spool.close()
    return summary.n_samples, summary.duration_s, summary.warnings


def _spool_directory(output: str) -> str | None:
    """The output's directory for a regular file (the spool then takes the space the stream will), else None."""
    import os
    if output == "-" or (os.path.exists(output) and not os.path.isfile(output)):
        return None
    return os.path.dirname(os.path.abspath(output))


def _convert_whole(job, prog, machine, program, output, report_path, progress, started):
    """The whole program planned at once (``pipeline.plan_motion``), for the report's per-block accounts."""
    from ..emit import write_stream
    from ..pipeline import plan_motion
    traj = plan_motion(prog, machine, job.interpolator, job.options, progress=progress, corner_deg=job.corner_deg,
                       limits=job.limits)
    meta = _stream_meta(job, machine, program, traj.duration_s)
    total = traj.n_samples

    def written(n):
        progress("write", n, total)

    write_stream(output, job.fmt, traj.t_s, traj.joints_out(), meta, progress=written)
    rep = report_dict(traj, program, machine, job.fmt, output, job.options, time.monotonic() - started)
    from ..blocks.segment import motion_blocks
    blocks = motion_blocks(prog, machine)
    rep["block_time"] = _block_time(blocks, traj)
    rep["path_deviation"] = _path_deviation(blocks, machine, traj)
    with atomic_output(report_path, "w") as f:
        json.dump(rep, f, indent=2, sort_keys=True, allow_nan=False)
        f.write("\n")
    return traj.n_samples, traj.duration_s, traj.warnings


__all__ = ["ConversionJob", "convert", "convert_program", "report_dict", "interpolator_options", "option_words_for", "CncMotionError"]
