"""What ``convert`` and ``compare`` share about the registries: ``-O INTERP.KEY=VALUE`` words and their help.

The choices of ``--interpolator`` and ``--format`` and the ``-O`` help come from the registries
(``cncmotion.interpolate.INTERPOLATORS``, ``cncmotion.emit.formats.FORMATS``), so a new interpolator or format
appears on the command line without an edit here.
"""

from __future__ import annotations

import click
import yaml

from ..registry import Registry


def parse_option_words(words) -> dict[str, dict]:
    """``INTERPOLATOR.KEY=VALUE`` words (values read as YAML scalars / lists) -> {interpolator: {key: value}}."""
    out: dict[str, dict] = {}
    for word in words:
        name, sep, value = word.partition("=")
        interp, dot, key = name.partition(".")
        if not sep or not dot or not interp or not key:
            raise click.BadParameter(f"{word!r}: expected INTERPOLATOR.KEY=VALUE, e.g. biarc.weight=2",
                                     param_hint="-O/--option")
        try:
            out.setdefault(interp, {})[key] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise click.BadParameter(f"{word!r}: cannot read the value ({exc})", param_hint="-O/--option") from None
    return out


class RegistryChoice(click.Choice):
    """``click.Choice`` over the names of a ``registry.Registry`` in its order, read when the command line is
    parsed, so that an entry registered after import (a plug-in module, a test) is a choice too."""

    def __init__(self, registry: Registry):
        self.registry = registry
        super().__init__(())

    @property
    def choices(self):
        return tuple(self.registry.names())

    @choices.setter
    def choices(self, value) -> None:        # click.Choice.__init__ assigns; the registry is the truth
        pass


class InterpolatorOptionsHelp(click.Command):
    """A command whose ``--help`` ends with every registered interpolator's ``-O`` keys (read from the registry
    only when help is shown: listing them imports the interpolators)."""

    def format_epilog(self, ctx, formatter) -> None:
        super().format_epilog(ctx, formatter)
        from ..interpolate import option_help

        with formatter.section("Interpolator options (-O INTERP.KEY=VALUE)"):
            for line in option_help().splitlines():
                formatter.write_text(line)


__all__ = ["InterpolatorOptionsHelp", "RegistryChoice", "parse_option_words"]
