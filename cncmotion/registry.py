"""A registry of one kind of plug-in (interpolators, stream formats): its entries by name.

A plug-in is one module and one registration line (``register_interpolator`` in ``cncmotion/interpolate``,
``register_format`` in ``cncmotion/emit/formats.py``); its entry is a frozen dataclass with at least a ``name``.
The registry is a dict (iterated, ``in``, ``.get`` by the command line and the machine loader) that refuses a
name twice and, asked for an unknown name, names the known ones.  Its ``names()`` are the order the command
line lists them in: sorted, or in registration order where that order means something (the default format
first).
"""

from __future__ import annotations

from typing import Callable


class Registry(dict):
    """Entries of one ``kind`` of plug-in by name; errors are ``error(message)``.

    ``sort``: ``names()`` sorted (else in registration order).  ``origin(entry)``: where an entry came from,
    named when a second one of that name is refused."""

    def __init__(self, kind: str, error: type[Exception], sort: bool = True,
                 origin: Callable[[object], str] | None = None):
        super().__init__()
        self.kind = kind
        self.error = error
        self.sort = sort
        self.origin = origin

    def names(self) -> list[str]:
        """The registered names, in the order they are listed."""
        return sorted(self) if self.sort else list(self)

    def register(self, entry, check: Callable[[object], None] | None = None):
        """Add ``entry`` under ``entry.name``: a name registered twice is an error (one module per plug-in), then
        ``check(entry)`` may refuse it for reasons of its kind; returns ``entry``."""
        if entry.name in self:
            by = f" (by {self.origin(self[entry.name])})" if self.origin else ""
            raise self.error(f"{self.kind} {entry.name!r} is registered already{by}")
        if check is not None:
            check(entry)
        self[entry.name] = entry
        return entry

    def entry(self, name: str):
        """The entry registered as ``name``; ``error`` naming the known ones otherwise."""
        found = self.get(name)
        if found is None:
            raise self.error(f"unknown {self.kind} {name!r}; expected one of {', '.join(self.names())}")
        return found


__all__ = ["Registry"]
