"""``cncmotion compare PROGRAM -m MACHINE``: linear, biarc (and subdivision) side by side, one table.

Every interpolator's motion is ``cncmotion.pipeline.plan_motion``'s with the same machine limits and time
law, planned a window of blocks at a time (``cncmotion.streaming``) and spooled to disk; the measures are
``cncmotion.compare.stream_metrics`` on the joints each one emits (realized tool tip and tool axis by forward
kinematics), taken a chunk of samples at a time against a window of the programmed path about the chunk's
blocks (``cncmotion.stream_measures.measure_spool``), the per-block time account kept in temporary files, so
memory grows neither with the run's samples nor with the program's blocks.  (``--against`` and the figures
measure against the whole programmed path, ``ProgramReference``.)  ``--plot`` and
``--html`` read each run a chunk at a time too, keeping a min/max envelope of its curves (``plot_runs``).  ``--against FILE`` adds a recorded joint stream of the
same program (read by ``cncmotion.emit.readers``, as ``cncmotion check`` reads it: LinuxCNC's recordings,
halsampler text, a stream of ours in any format, CSV, NPY/NPZ) as one more column; it has no block index,
so its junctions and feeds are those of the nearest programmed segment.  After the table, each
interpolator's slowest blocks (the most time lost against the programmed time, ``format_slowest``); the
JSON holds every block's account (``block_time`` of each column).
"""

from __future__ import annotations

import importlib.util

import click
import numpy as np

from ..block_time import block_time_account, slowest_blocks
from ..compare import format_table, read_joint_stream, resample
from ..errors import CncMotionError, MotionError
from ..fileio import atomic_output, check_outputs
from ..interpolate import INTERPOLATORS
from ..reference_path import REFERENCE_COLUMNS, ReferenceView, feed_reference, reference_part
from ..stream_measures import SampleSpool, array_chunks, dump_json, measure_chunks, measure_spool
from ..streaming import DEFAULT_WINDOW_BLOCKS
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


class ReferenceBlocks:
    """The motion blocks' columns the measures and figures read, per-block arrays (the program's rows and the
    other columns are not kept): n, row, line, motion, tcp, tolerance_mm, tolerance_deg, feed_mode, feed,
    dwell_before_s."""

    COLUMNS = REFERENCE_COLUMNS

    def __init__(self, columns: dict):
        for name in self.COLUMNS:
            setattr(self, name, columns[name])
        self.n = int(self.row.shape[0])


class ProgramReference:
    """What a recorded column (``--against``) and the figures are measured against: the programmed segments
    and their feeds (motion blocks), of the whole program.  (cncmotion's own runs are measured against a
    window of it at a time, ``stream_measures.measure_spool``.)

    Built a chunk of the program's rows at a time (a parsed ``Program``, or ``gcode.ProgramChunks``): the
    motion blocks of each chunk (``segment.motion_blocks_chunk``, the whole program's value for value) give
    their per-block columns (``ReferenceBlocks``) and their stretch of the programmed path
    (``reference_path.reference_part``; each block's vertices are its own, so the stretches join into the
    whole program's), and are let go."""

    def __init__(self, program, machine):
        from ..blocks.segment import MotionContext, motion_blocks_chunk
        from ..pipeline import no_motion_error, program_chunks

        chunks = program_chunks(program)
        context = MotionContext.at_start(machine)
        parts = []
        for chunk in chunks:
            blocks, context = motion_blocks_chunk(chunk, machine, context)
            if blocks.n:
                parts.append(reference_part(blocks, machine, first=not parts, offset=sum(p["n"] for p in parts)))
        if not parts:
            raise no_motion_error()
        self.sagitta_mm = max(p["sagitta"] for p in parts)
        whole = {}
        for k in [k for k in parts[0] if k not in ("n", "sagitta")]:     # a column at a time: the chunks' copies
            whole[k] = np.concatenate([p.pop(k) for p in parts])        # go as the whole one is made
        del parts
        self.blocks = blocks = ReferenceBlocks(whole)
        self.key_joints = whole["key_joints"]
        # the programmed path: block end points, arcs densified within ``sagitta_mm`` (``reference_path``)
        self.key_tip_mm, self.key_axis, self.segment_block = whole["tip"], whole["axis"], whole["segment_block"]
        self.programmed_s = whole["programmed_s"]
        self.programmed_s[-1] += context.dwell_after_s
        self.width = whole["width"]                      # each block's length along F's measure (``plots``)
        self.rotary_only = whole["rotary_only"]
        self.chord = whole["chord"]
        # mm/s or deg/s, NaN for rapids and G93 arcs; G93 blocks: the chord's length times F (``feed_reference``)
        self.feed_per_block, self.inverse_time = feed_reference(blocks.motion, blocks.feed_mode, blocks.feed,
                                                                self.chord)
        self.machine = machine

    def view(self, planned_feed: np.ndarray | None = None) -> ReferenceView:
        """The whole reference as ``stream_measures.StreamMeasures`` reads it; ``planned_feed``: the G93 blocks'
        feed reference (the time law's, a cncmotion run's ``block_feed``)."""
        b = self.blocks
        cols = {name: getattr(b, name) for name in REFERENCE_COLUMNS}
        cols.update(rotary_only=self.rotary_only, chord=self.chord, key_tip_mm=self.key_tip_mm,
                    key_axis=self.key_axis, segment_block=self.segment_block)
        return ReferenceView(self.machine, 0, cols, planned_feed)

    def block_of_rows(self, rows: np.ndarray) -> np.ndarray:
        """Motion-block index of program rows (a trajectory's ``block``)."""
        idx = np.searchsorted(self.blocks.row, rows)
        return np.clip(idx, 0, self.blocks.n - 1)

    def metrics(self, joints: np.ndarray, period_s: float, block: np.ndarray | None,
                planned_feed: np.ndarray | None = None) -> dict:
        """``stream_metrics`` of joints (m, nj) internal units; ``block``: motion block per sample or None;
        ``planned_feed``: the time law's feed per motion block (a cncmotion trajectory's ``block_feed``), the
        reference of its G93 blocks.  Measured ``MEASURE_CHUNK`` samples at a time against the whole path."""
        joints = np.asarray(joints, dtype=float)
        planned = None if planned_feed is None else np.asarray(planned_feed, dtype=float)[:self.blocks.n]
        if planned is not None and planned.size < self.blocks.n:
            planned = np.concatenate((planned, np.full(self.blocks.n - planned.size, np.nan)))
        acc = measure_chunks(self.view(planned), period_s, array_chunks(joints, block), joints[0], joints[-1])
        return acc.result()

    def time_account(self, rows: np.ndarray, period_s: float) -> dict:
        """``block_time_account`` of a trajectory whose samples carry program rows ``rows`` (its ``block``)."""
        return block_time_account(self.programmed_s, self.block_of_rows(rows), period_s, self.blocks.line)


def compare_program(program, machine, interpolators, options: dict | None = None, corner_deg: float | None = None,
                    against: str | None = None, against_name: str = "recorded", against_period_s: float | None = None,
                    limits=None, window_blocks: int = DEFAULT_WINDOW_BLOCKS):
    """Plan every interpolator and measure it; returns (report dict, {name: spooled run or (t, joints)}).

    Each interpolator's run is planned a window of ``window_blocks`` blocks at a time (``streaming``, the
    samples of ``plan_motion`` byte for byte) into a ``SampleSpool`` and measured from it a chunk of samples at
    a time; ``program`` is a parsed ``Program`` or ``gcode.ProgramChunks`` (then never held whole).  The
    spools are returned open (the figures read them); ``close_streams`` lets go of them.
    An interpolator whose motion cannot be planned (a ``CncMotionError``: the time law gave up, a joint
    leaves its range, ...) gets a column ``{"refused": message}`` and no stream: the comparison is still
    made of the others.  If every column is refused, the first error is raised.
    """
    from ..pipeline import located_in
    from ..streaming import stream_motion

    options = options or {}
    unknown = sorted(set(options) - set(interpolators))
    if unknown:
        raise MotionError(f"options given for {', '.join(unknown)}, which is not compared "
                          f"(comparing {', '.join(interpolators)})")
    columns, streams = {}, {}
    first_error, sagitta_mm = None, None
    for name in interpolators:
        spool = SampleSpool(machine.n_joints, float(machine.period_s), with_poses=True)
        try:
            summary = stream_motion(program, machine, name, spool, options.get(name), corner_deg=corner_deg,
                                    limits=limits, window_blocks=window_blocks)
        except CncMotionError as exc:
            spool.close()
            columns[name] = {"refused": str(exc), "warnings": []}
            first_error = first_error or exc
            continue
        # the measures (against a window of the reference about each chunk of samples, the program read again a
        # chunk at a time); the interpolated orientation against the one the joints realize (the IK's
        # projection, trap 4): ik_axis_dev_max_deg
        with located_in(program.filename):
            columns[name], sagitta_mm = measure_spool(program, machine, spool)
        columns[name]["warnings"] = list(summary.warnings)
        streams[name] = spool
    if against:
        with located_in(program.filename):
            ref = ProgramReference(program, machine)
        sagitta_mm = ref.sagitta_mm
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
        "reference_sagitta_mm": sagitta_mm,
        "columns": columns,
    }
    return report, streams


def close_streams(streams: dict) -> None:
    """Let go of ``compare_program``'s spooled runs."""
    for s in streams.values():
        if isinstance(s, SampleSpool):
            s.close()


def _figures(report, streams, ref: ProgramReference, machine, x_axis: str):
    """Every run placed along the program (``cncmotion.plots``) and the figures rendered.  A spooled run is read a
    chunk at a time and kept as a min/max envelope of its samples (``plot_runs``): the place where the runs
    differ most is found from every sample, and that stretch read again whole for the close-up."""
    from ..plot_runs import closeup_run, spooled_run_view
    from ..plots import closeup_grid, closeup_place, program_view, render_figures, run_view

    view = program_view(ref, machine)
    runs = {}
    for name, s in streams.items():
        if isinstance(s, tuple):
            t, joints = s
            runs[name] = run_view(view, ref, machine, t, joints, machine.period_s)
        else:
            runs[name] = spooled_run_view(view, ref, machine, s, closeup_grid(view))
    centre, half, _, _ = closeup_place(view, runs)
    lo, hi = max(centre - half, 0.0), min(centre + half, float(view.key_progress[-1]))
    runs = {name: closeup_run(view, ref, machine, r, lo, hi) if r.source is not None else r for name, r in runs.items()}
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
@click.option("--window-blocks", type=click.IntRange(min=1), default=DEFAULT_WINDOW_BLOCKS, show_default=True,
              help="Motion blocks planned at a time (as convert's; the samples are those of the whole program's "
                   "plan, measured a chunk at a time).")
@click.option("--tool-table", type=click.Path(dir_okay=False), default=None,
              help="LinuxCNC tool.tbl (lengths in mm) for G43 H (default: the machine YAML's program.tool_table).")
@click.option("--subroutine-path", multiple=True, type=click.Path(file_okay=False),
              help="Directory searched for NAME.ngc by 'o<NAME> call' (repeatable; before the machine YAML's).")
@tolerance_options
@resource_limit_options
def compare(program_path, machine_name, interpolators, option_words, corner_deg, json_path, against_path,
            against_name, against_period_ms, plot_dir, html_path, x_axis, window_blocks, tool_table, subroutine_path,
            limits, tolerance):
    """Compare linear, biarc and subdivision joint trajectories of PROGRAM on MACHINE in one table."""
    from ..gcode import ProgramChunks, program_options
    from ..machine import load_machine

    check_outputs({"--json": json_path, "--html": html_path}, inputs=[program_path, machine_name, against_path])
    machine = with_tolerances(load_machine(machine_name), tolerance)
    # read a chunk of lines at a time (every line checked once first, nothing kept), by each run and the reference
    program = ProgramChunks(program_path, **program_options(machine, tool_table, subroutine_path))
    program.validate(machine.program_axes, machine.name)
    names = list(interpolators) or available_interpolators()
    options = parse_option_words(option_words)
    period_s = against_period_ms / 1000.0 if against_period_ms else None
    if against_name in names:
        raise click.BadParameter(f"{against_name!r} is already an interpolator column", param_hint="--against-name")
    report, streams = compare_program(program, machine, names, options, corner_deg, against_path, against_name,
                                      period_s, limits, window_blocks)
    try:
        _write_outputs(report, streams, program, machine, json_path, plot_dir, html_path, x_axis)
    finally:
        close_streams(streams)


def _write_outputs(report, streams, program, machine, json_path, plot_dir, html_path, x_axis):
    """The table and the slowest blocks on stdout, the warnings on stderr, the JSON, the figures and the page."""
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
            dump_json(report, f, indent=1, default=_json_default)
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


__all__ = ["compare", "compare_program", "close_streams", "ProgramReference", "available_interpolators", "parse_option_words"]
