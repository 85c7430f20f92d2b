"""``cncmotion warmup [-i NAME]... [-m MACHINE]...``: compile and cache the kernels a conversion uses.

numba compiles a kernel on its first call and keeps the machine code in its on-disk cache (``cncmotion.jit``),
so the first conversion after installing spends tens of seconds of CPU compiling (``benchmarks/
bench_first_run.py`` prints the figures) and every later one loads the kernels.  ``warmup`` pays that cost up
front, with a progress line: for each chosen interpolator (default: every one) and each chosen machine
(default: every shipped one) it plans, samples and formats a short program that takes every kind of motion
a part program has (rapids, feeds, a dwell, arcs in inverse time with the rotary axes turning, TCP on and
off), through the same ``plan_motion`` a conversion runs, and discards the motion; then it formats one row
through the text stream writers' kernel (``emit.numtext.format_rows``, which halstreamer and csv output call).
Running it again loads the cached kernels and takes a few seconds.  Kernels are compiled per argument
type, and a few run only on some data (the pole zone's interpolation, for example); a conversion may still
compile such a kernel, which the warmup program has not reached.
"""

from __future__ import annotations

import sys
import time

import click

from ..interpolate import INTERPOLATORS
from .plugin_options import RegistryChoice

# A 40 mm square with rounded corners cut with the tool tilted, after programs/square-ac.ngc; {r1} and {r2} are
# the machine's two rotary axis letters.  TCP (M428) is switched on and off so both kinds of run are planned;
# the slow first side (40 s, longer than timelaw.measure.CHUNK samples at 1 ms) takes the chunked joint
# evaluation and its pole-zone test, which only long runs call.  A lone TCP line block is the linear path's
# (blocks.segment.split_runs): the two blocks after the last dwell are the smooth TCP run that warms those kernels.
WARMUP_PROGRAM = """\
G21 G90 G94 G17 G40 G49 G54 G64 P0.01
G0 Z30 {r1}0 {r2}0
G0 X-20 Y-30 {r1}-10 {r2}5
G1 X-10 Y-30 Z20 F600
M428
G0 Z5
G1 Z-2 F300
G4 P0.1
G1 X20 Y-30 {r1}-20 F60
G93
G3 X30 Y-20 I0 J10 {r2}90 F12
G94
G2 X20 Y-10 I-10 J0 F600
G1 X20 Y0 {r1}-15 {r2}45 F600
G4 P0.01
G1 X20 Y5
G1 X20 Y10
G0 Z30
M429
G0 X0 Y0 {r1}0 {r2}0
M2
"""


def warmup_program_text(machine) -> str:
    """``WARMUP_PROGRAM`` for ``machine``'s rotary axis letters (a machine with fewer than two gets none)."""
    rotary = [axis for axis, is_rot in zip(machine.program_axes, machine.rotary) if is_rot]
    if len(rotary) < 2:
        raise click.UsageError(f"warmup: machine {machine.name} has {len(rotary)} rotary axes; the warmup "
                               f"program needs two")
    return WARMUP_PROGRAM.format(r1=rotary[0].upper(), r2=rotary[1].upper())


def warm(machine, interpolator: str) -> int:
    """Plan and sample the warmup program for ``machine`` through ``interpolator`` (default options), as a
    conversion does, and return the number of samples.  The stream writers' kernel is ``warm_stream_text``'s."""
    from ..gcode import parse_text, program_options
    from ..pipeline import plan_motion

    program = parse_text(warmup_program_text(machine), "<warmup>", **program_options(machine))
    program.check_axes(machine.program_axes, machine.name)
    return plan_motion(program, machine, interpolator, {}).n_samples


def warm_stream_text() -> bytes:
    """Format one row as the halstreamer and csv writers do (``emit.numtext.format_rows``, whose wrapper gives
    every call the same argument types), so its kernel is compiled and cached: about 2.5 s of CPU that a first
    conversion would otherwise pay after warmup."""
    import numpy as np

    from ..emit.numtext import G, REPR, format_rows

    return format_rows(np.array([[0.001, -1.5]]), [REPR, G], 17, b",")


@click.command("warmup")
@click.option("-i", "--interpolator", "interpolators", multiple=True, type=RegistryChoice(INTERPOLATORS),
              help="Interpolator to compile for (repeatable; default: every one).")
@click.option("-m", "--machine", "machine_names", multiple=True,
              help="Machine YAML file or shipped machine name (repeatable; default: every shipped machine).")
@click.option("-q", "--quiet", is_flag=True, help="No progress line (shown on a terminal) and no summary line.")
def warmup(interpolators, machine_names, quiet):
    """Compile and cache the kernels a conversion uses, so the first conversion does not pay for them."""
    from ..machine import load_machine, shipped_machines

    names = list(interpolators) or sorted(INTERPOLATORS)
    machines = [load_machine(m) for m in (machine_names or [name for name, _ in shipped_machines()])]
    jobs = [(machine, name) for machine in machines for name in names]
    started = time.monotonic()
    live = not quiet and sys.stderr.isatty()
    for done, (machine, name) in enumerate(jobs, 1):
        if live:
            click.echo(f"\rcncmotion warmup: [{done}/{len(jobs)}] {name} on {machine.name} "
                       f"({time.monotonic() - started:.0f} s)\033[K", err=True, nl=False)
        warm(machine, name)
    warm_stream_text()
    if not quiet:
        click.echo(f"\rcncmotion warmup: {len(jobs)} conversions ({', '.join(names)} on "
                   f"{len(machines)} machines) compiled in {time.monotonic() - started:.1f} s\033[K", err=True)


__all__ = ["warmup", "warm", "warm_stream_text", "warmup_program_text", "WARMUP_PROGRAM"]
