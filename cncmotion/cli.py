"""Command line: ``cncmotion COMMAND ...``.  Only this module prints errors and chooses exit codes."""

from __future__ import annotations

import importlib
import sys

import click

from . import __version__
from .errors import CncMotionError

# command name -> (module, attribute, one-line help).  Commands are imported only when run, so that
# ``cncmotion --help`` and a single command stay fast.
COMMANDS = {
    "blocks": ("cncmotion.commands.blocks", "blocks", "Parse a part program and list its blocks (CSV or JSON)."),
    "convert": ("cncmotion.commands.convert", "convert", "Convert a part program into a dense joint-reference stream."),
    "machines": ("cncmotion.commands.machines", "machines", "List the shipped machines, or check a machine YAML."),
    "compare": ("cncmotion.commands.compare", "compare", "Compare linear, biarc and subdivision joint trajectories."),
    "check": ("cncmotion.commands.check", "check", "Check any joint stream against a machine's limits."),
    "sweep": ("cncmotion.commands.sweep", "sweep", "Swept surface of a cylindrical cutter under the subdivided motion."),
    "fourbar": ("cncmotion.commands.fourbar", "fourbar", "Planar four-bar coupler motion by constrained subdivision."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        module_name, attr, _ = COMMANDS[name]
        return getattr(importlib.import_module(module_name), attr)

    def format_commands(self, ctx, formatter):
        rows = [(name, COMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="cncmotion")
def cli():
    """cncmotion: 5-axis NC programs to dense joint-reference streams, with C1 quaternion motion."""


def main(argv=None):
    """Console entry point: runs the CLI and turns cncmotion errors into a message and exit status."""
    try:
        cli.main(args=argv, prog_name="cncmotion", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("cncmotion: interrupted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except CncMotionError as exc:
        click.echo(f"cncmotion: {exc}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("cncmotion: interrupted", err=True)
        sys.exit(130)
    except BrokenPipeError:
        sys.exit(141)
    sys.exit(0)


if __name__ == "__main__":
    main()
