"""``cncmotion machines``: list the shipped machines; ``cncmotion machines check FILE.yaml`` validates one."""

from __future__ import annotations

import click
import numpy as np

from ..machine import load_machine, shipped_machines


def _limits_table(machine) -> list[str]:
    rows = [f"  {'joint':<6} {'axis':<4} {'unit':<4} {'min':>10} {'max':>10} {'vmax/s':>9} {'amax/s2':>9} "
            f"{'jmax/s3':>10} {'rapid/s':>9}"]
    scale = machine.output_scale
    for i, name in enumerate(machine.joint_names):
        def fmt(v, width):
            return f"{v * scale[i]:>{width}.6g}" if np.isfinite(v) else f"{'-':>{width}}"
        rows.append(f"  {name:<6} {machine.program_axes[i]:<4} {machine.output_units[i]:<4} "
                    f"{fmt(machine.pos_min[i], 10)} {fmt(machine.pos_max[i], 10)} {fmt(machine.vmax[i], 9)} "
                    f"{fmt(machine.amax[i], 9)} {fmt(machine.jmax[i], 10)} {fmt(machine.rapid_vmax[i], 9)}")
    return rows


def describe(machine) -> str:
    """Multi-line description of a validated machine (what ``check`` prints)."""
    lines = [f"{machine.path}: ok", f"  {machine.summary()}"]
    if machine.description:
        lines.append(f"  {machine.description}")
    lines.append(f"  rapid {machine.rapid_mm_s:g} mm/s, pole zone {np.degrees(machine.kinematics.pole_rad):g} deg, "
                 f"corner {machine.interpolation['corner_deg']:g} deg")
    lines.extend(_limits_table(machine))
    return "\n".join(lines)


@click.group(invoke_without_command=True)
@click.pass_context
def machines(ctx):
    """List the shipped machines (name, kinematics, joints, file), or check a machine YAML.

    \b
    cncmotion machines                 list the shipped machines
    cncmotion machines check FILE...   validate machine YAMLs (exit 1 with the first error)
    """
    if ctx.invoked_subcommand is not None:
        return
    found = shipped_machines()
    if not found:
        click.echo("no shipped machines found", err=True)
        return
    width = max(len(name) for name, _ in found)
    for name, path in found:
        machine = load_machine(path)
        kin = machine.kinematics
        click.echo(f"{name:<{width}}  {kin.type_name:<11}  {' '.join(machine.joint_names):<10}  "
                   f"{machine.period_s * 1e3:g} ms  {path}")


@machines.command("check")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--quiet", "-q", is_flag=True, help="Print nothing when the files are valid.")
def check(files, quiet):
    """Validate machine YAMLs (paths or shipped names); print a summary of each valid one."""
    for f in files:
        machine = load_machine(f)       # raises MachineError: the CLI prints it and exits 1
        if not quiet:
            click.echo(describe(machine))
