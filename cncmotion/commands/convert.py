"""``cncmotion convert PROGRAM -m MACHINE -o OUT``: a part program -> a dense joint-reference stream.

Parses the program, plans the motion a window of blocks at a time (``cncmotion.streaming``: the samples of
``cncmotion.pipeline.plan_motion``, run splitting, the chosen interpolator, the time law within the machine's
limits, sampling at its period), checks the joint limits, spools the samples and writes the stream atomically
(the format's writer of ``cncmotion.emit``); ``--report`` adds a JSON summary, measured from a spool of the
samples a chunk at a time (``cncmotion.stream_measures``): its memory does not grow with the samples either.  Nothing is written when anything fails.  Several programs (or ``-j N``): ``convert_batch``.
"""

from __future__ import annotations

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


def report_dict(summary, stats: dict, tool_velocity: dict | None, program_path: str, machine, interpolator: str,
                fmt: str, output: str, options: dict, elapsed_s: float) -> dict:
    """The --report JSON: samples, duration, per-joint max |v| |a| |j| and ratios to the limits (``stats``, of
    ``emit.stats.JointStatsAccumulator``), warnings, the tool velocity, the windows' time-law figures."""
    return {
        "program": program_path,
        "machine": machine.name,
        "interpolator": interpolator,
        "options": options,
        "format": fmt,
        "output": output,
        "period_s": summary.period_s,
        "samples": summary.n_samples,
        "duration_s": summary.duration_s,
        "units": dict(zip(machine.joint_names, machine.output_units)),
        "joints": stats,
        "warnings": list(summary.warnings),
        "tool_velocity": tool_velocity,
        "time_law": summary.stats,
        "elapsed_s": elapsed_s,
    }


def tool_velocity_summary(traj) -> dict | None:
    """Angular and tool-tip velocity of the tool at the samples, from the path's dual velocity (App. A).

    Only paths that provide ``dual_velocity(u)`` (``Path.provides_dual_velocity``: the subdivision motion)
    contribute; ``None`` when none does.
    The path gives omega and v0 per unit u; the time law's du/dt (central differences of the samples' u
    within one path) turns them into rad/s and mm/s.  ``tip_check_mm_s`` is the largest difference between the
    tip speed so obtained and the finite-difference speed of the sampled tips: a check of both.
    (``ToolVelocity`` gives the same a window of a streamed conversion at a time.)
    """
    if traj.u is None or traj.path_index is None or not traj.paths:
        return None
    acc = ToolVelocity(traj.period_s)
    acc.add(traj.u, traj.path_index, traj.paths, 0, traj.u.shape[0], False, tips=traj.tip_mm)
    return acc.result()


class ToolVelocity:
    """``tool_velocity_summary`` over a conversion streamed a window at a time: ``window(law, begin, n)`` with
    the window's time law (``streaming``: its u, path and measures) and the samples [begin, n) it writes;
    ``mark`` / ``rewind`` follow the stream's.  The RMS values are sums over the windows (the whole run's
    mean to rounding)."""

    def __init__(self, period_s: float):
        self.period_s = float(period_s)
        self.parts = []

    def mark(self):
        return len(self.parts)

    def rewind(self, mark) -> None:
        del self.parts[mark:]

    def window(self, law, begin: int, n: int) -> None:
        if law.u is None or law.path is None:
            return
        # a window after the first begins at a path's start (or inside a linear path, which has no dual
        # velocity): its first sample's predecessor is on another path in the whole run
        self.add(law.u, law.path, [m.path for m in law.measures], begin, n, begin > 0)

    def add(self, u, index, paths, lo: int, hi: int, first_not_inner: bool, tips=None) -> None:
        from ..timelaw.measure import call_chunked
        rows = [i for i, path in enumerate(paths) if path.provides_dual_velocity]
        if not rows:
            return
        period = self.period_s
        same = (index[2:] == index[1:-1]) & (index[:-2] == index[1:-1])
        inner = np.flatnonzero(same) + 1
        inner = inner[np.isin(index[inner], rows) & (inner >= lo + (1 if first_not_inner else 0)) & (inner < hi)]
        if inner.size == 0:
            return
        du_dt = (u[inner + 1] - u[inner - 1]) / (2.0 * period)
        omega = np.empty((inner.size, 3))
        v0 = np.empty((inner.size, 3))
        for i in rows:
            sel = index[inner] == i
            if np.any(sel):
                omega[sel], v0[sel] = paths[i].dual_velocity(u[inner[sel]])
        if tips is None:                # the path's tips at the inner samples and their neighbours
            need = np.unique(np.concatenate((inner - 1, inner, inner + 1)))
            tip_of = np.empty((need.size, 3))
            for p in np.unique(index[need]).tolist():
                sel = np.flatnonzero(index[need] == p)
                tip_of[sel] = call_chunked(paths[p], u[need[sel]])[0]
            at = lambda k: tip_of[np.searchsorted(need, k)]
        else:
            at = lambda k: tips[k]
        omega *= du_dt[:, None]
        tip_velocity = v0 * du_dt[:, None] + np.cross(omega, at(inner))
        tip_speed = np.linalg.norm(tip_velocity, axis=1)
        fd_speed = np.linalg.norm(at(inner + 1) - at(inner - 1), axis=1) / (2.0 * period)
        angular = np.degrees(np.linalg.norm(omega, axis=1))
        self.parts.append((int(inner.size), float(angular.max()), float(np.sum(angular ** 2)), float(tip_speed.max()),
                           float(np.sum(tip_speed ** 2)), float(np.max(np.abs(tip_speed - fd_speed)))))

    def result(self) -> dict | None:
        if not self.parts:
            return None
        count, ang_max, ang_sq, tip_max, tip_sq, check = zip(*self.parts)
        n = sum(count)
        return {
            "samples": int(n),
            "max_angular_deg_s": max(ang_max),
            "rms_angular_deg_s": float(np.sqrt(sum(ang_sq) / n)),
            "max_tip_mm_s": max(tip_max),
            "rms_tip_mm_s": float(np.sqrt(sum(tip_sq) / n)),
            "tip_check_mm_s": max(check),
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
                   "programmed and planned time, path deviations), measured a chunk of samples at a time.")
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
    from ..gcode import ProgramChunks, program_options
    from ..machine import load_machine

    check_outputs({"-o": output, "the sidecar of -o": sidecar_of(output, job.fmt), "--report": report_path},
                  inputs=[program, job.machine_name])
    started = time.monotonic()
    progress = Progress(enabled=not job.quiet and sys.stderr.isatty())
    try:
        machine = with_tolerances(load_machine(job.machine_name), job.tolerance)
        options = program_options(machine, job.tool_table, job.subroutine_path)
        # read a chunk of lines at a time (every line checked once first, nothing kept)
        prog = ProgramChunks(program, **options)
        prog.validate(machine.program_axes, machine.name)
        done = _convert_streamed(job, prog, machine, program, output, progress, report_path, started)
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


def _convert_streamed(job, prog, machine, program, output, progress, report_path=None, started=0.0):
    """Plan and spool a window at a time (``cncmotion.streaming``), then write the stream file; with a report,
    the samples are also spooled for its measures (``_ReportSink``), taken a chunk at a time."""
    from ..streaming import SpooledStream, stream_motion
    spool = SpooledStream(machine, directory=_spool_directory(output))
    sink = _ReportSink(spool, machine) if report_path else spool
    try:
        summary = stream_motion(prog, machine, job.interpolator, sink, job.options, progress=progress,
                                corner_deg=job.corner_deg, limits=job.limits, window_blocks=job.window_blocks)
        meta = _stream_meta(job, machine, program, summary.duration_s)

        def written(n):
            progress("write", n, summary.n_samples)

        spool.write_to(output, job.fmt, meta, progress=written)
        if report_path:
            _write_report(job, prog, machine, program, output, report_path, summary, sink, started)
    finally:
        if report_path:
            sink.samples.close()
        spool.close()
    return summary.n_samples, summary.duration_s, summary.warnings


class _ReportSink:
    """The stream's spool and, for the report, the samples' joints and rows (``stream_measures.SampleSpool``)
    and the tool velocity (``ToolVelocity``), rewound together."""

    def __init__(self, spool, machine):
        from ..stream_measures import SampleSpool
        self.spool, self.samples = spool, SampleSpool(machine.n_joints, float(machine.period_s),
                                                      directory=None)
        self.velocity = ToolVelocity(float(machine.period_s))

    def mark(self):
        return self.spool.mark(), self.samples.mark(), self.velocity.mark()

    def rewind(self, mark) -> None:
        for part, m in zip((self.spool, self.samples, self.velocity), mark):
            part.rewind(m)

    def window(self, law, begin: int, n: int) -> None:
        self.velocity.window(law, begin, n)

    def write(self, joints, rows) -> None:
        self.spool.write(joints, rows)
        self.samples.write(joints, rows)


REPORT_CHUNK = 65536        # samples of the stream read back at a time for the report's joint statistics


def _write_report(job, prog, machine, program, output, report_path, summary, sink, started) -> None:
    """The report of a streamed conversion: joint statistics of the stream as written, the per-block time account
    and the path deviations (``stream_measures.measure_spool``'s, a chunk of samples at a time against a window
    of the programmed path)."""
    from ..emit.stats import JointStatsAccumulator
    from ..stream_measures import dump_json, measure_spool
    scale = machine.output_scale
    stats = JointStatsAccumulator(float(machine.period_s), machine.vmax * scale, machine.amax * scale,
                                  machine.jmax * scale, joint_names=machine.joint_names)
    values = sink.spool.rows_view()
    for a in range(0, values.shape[0], REPORT_CHUNK):
        stats.update(values[a:min(a + REPORT_CHUNK, values.shape[0])])
    rep = report_dict(summary, stats.result(), sink.velocity.result(), program, machine, job.interpolator, job.fmt,
                      output, job.options, time.monotonic() - started)
    measured, _ = measure_spool(prog, machine, sink.samples, path_only=True)
    rep["block_time"] = measured.pop("block_time")
    rep["path_deviation"] = measured
    with atomic_output(report_path, "w") as f:
        dump_json(rep, f, indent=2, sort_keys=True, allow_nan=False)
        f.write("\n")


def _spool_directory(output: str) -> str | None:
    """The output's directory for a regular file (the spool then takes the space the stream will), else None."""
    import os
    if output == "-" or (os.path.exists(output) and not os.path.isfile(output)):
        return None
    return os.path.dirname(os.path.abspath(output))


__all__ = ["ConversionJob", "convert", "convert_program", "report_dict", "interpolator_options", "option_words_for", "CncMotionError"]
