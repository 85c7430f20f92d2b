"""One exception hierarchy for everything a user can get wrong, and the exit status of each.

Only the CLI prints these and chooses exit codes (``cncmotion.cli.main``).  Library code raises them; it
never prints and never uses ``assert`` for input validation.  Each class carries its ``exit_code``; the
table (also in the README, "Exit codes"):

    0    success
    1    EXIT_BAD_INPUT      the program, the machine file or an option value is wrong (GCodeError, SourceError,
                             MachineError, MotionError: e.g. a feed move without F, an unknown interpolator option)
    2    EXIT_USAGE          the command line is wrong (click's usage errors)
    3    EXIT_CANNOT_PLAN    the motion cannot be planned within the machine: a joint range, a limit that no
                             slow-down meets, the pole, an unreachable pose, or a resource limit (LimitError,
                             KinematicsError, ResourceLimitError)
    4    EXIT_IO             a file cannot be read or written: missing directory, full disk, -o naming an input
                             or a directory (OutputError, and any OSError that reaches the CLI)
    70   EXIT_INTERNAL       an internal error (a bug): the message says to rerun with --debug
    128+N                    interrupted by signal N: 130 SIGINT, 129 SIGHUP, 143 SIGTERM (Interrupted)
    141  EXIT_BROKEN_PIPE    the reader of standard output went away (``-o - | head``), as a shell reports SIGPIPE

The one message line a user sees is ``CncMotionError.user_message()``: ``FILE:LINE:COL: error: WHAT; expected
WHAT`` for a program, ``FILE: KEY.PATH: WHAT (got VALUE)`` for a machine, ``cncmotion: error: WHAT`` else.
"""

from __future__ import annotations

import re
import signal

EXIT_BAD_INPUT = 1
EXIT_USAGE = 2
EXIT_CANNOT_PLAN = 3
EXIT_IO = 4
EXIT_INTERNAL = 70
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE


class CncMotionError(Exception):
    """Base class of every error cncmotion reports to a user."""

    exit_code = EXIT_BAD_INPUT

    def user_message(self) -> str:
        """The one line the CLI prints for this error."""
        return f"cncmotion: error: {one_line(str(self))}"


class SourceError(CncMotionError):
    """An error located in a text file: ``FILE:LINE:COL: error: WHAT; expected EXPECTED``."""

    def __init__(self, filename: str, line: int, col: int, what: str, expected: str | None = None):
        self.filename = filename
        self.line = int(line)
        self.col = int(col)
        self.what = what
        self.expected = expected
        super().__init__(located_message(filename, self.line, self.col, what, expected))

    def user_message(self) -> str:
        return one_line(str(self))


class GCodeError(SourceError):
    """The part program cannot be read as written."""


class MachineError(CncMotionError):
    """A machine definition is invalid: names the file, the key path, the value and what is allowed."""

    def __init__(self, filename: str, key_path: str, message: str):
        self.filename = filename
        self.key_path = key_path
        super().__init__(f"{filename}: {key_path}: {message}" if key_path else f"{filename}: {message}")

    def user_message(self) -> str:
        return one_line(str(self))


class PlanningError(CncMotionError):
    """Base of the errors raised while planning a program's motion, located in the program.

    A raiser that knows the program line passes ``line=`` (and ``col=``, ``expected=`` where it knows them);
    ``cncmotion.pipeline.plan_motion`` then calls :meth:`locate` with the program's file name, which makes the
    message ``FILE:LINE:COL: error: WHAT; expected WHAT`` (column 1 when the error concerns the whole block).
    """

    def __init__(self, message: str, *, line: int | None = None, col: int | None = None,
                 expected: str | None = None):
        super().__init__(message)
        self.what = message
        self.filename = None
        self.line = None if line is None else int(line)
        self.col = None if col is None else int(col)
        self.expected = expected

    def locate(self, filename: str) -> "PlanningError":
        """Name ``filename`` and the line in the message (in place; returns self).  The line is ``self.line``,
        else the one a message of the older forms ``line N: WHAT`` / ``FILE:N: WHAT`` / ``FILE:N:C: error: WHAT``
        names; without one the error stays unlocated (``cncmotion: error: WHAT``)."""
        if self.filename is not None:
            return self
        what, line, col = self.what, self.line, self.col
        found = _LINE_PREFIX.match(what)
        if found and found.group("file") in (None, filename):
            what = what[found.end():]
            if line is None:
                line = int(found.group("line") or found.group("file_line"))
            if col is None and found.group("col"):
                col = int(found.group("col"))
        if line is None:
            return self
        self.filename, self.line, self.col, self.what = filename, line, col if col is not None else 1, what
        self.args = (located_message(filename, self.line, self.col, what, self.expected),)
        return self

    def user_message(self) -> str:
        if self.filename is not None:
            return one_line(str(self))
        return super().user_message()


# the location prefixes planner messages were written with before ``line=`` existed
_LINE_PREFIX = re.compile(r"(?:line (?P<line>\d+)|(?P<file>.+?):(?P<file_line>\d+)(?::(?P<col>\d+))?): (?:error: )?")


class KinematicsError(PlanningError):
    """A pose cannot be reached: outside the joint limits, or no inverse-kinematics solution.

    ``sample``: index of the offending sample where the raiser knows it (``Machine.check_limits``), else None.
    """

    exit_code = EXIT_CANNOT_PLAN

    def __init__(self, message: str, sample: int | None = None, **where):
        super().__init__(message, **where)
        self.sample = sample


class MotionError(PlanningError):
    """The motion cannot be planned as asked (e.g. a bad interpolator option, a feed move without F)."""


class LimitError(MotionError):
    """The machine's limits cannot be kept however the motion is run (a joint exceeds its limits at any speed,
    a joint jumps): exit 3."""

    exit_code = EXIT_CANNOT_PLAN


class ResourceLimitError(LimitError):
    """The work a program asks for would pass a resource limit (samples, grid points, memory, hours of motion).

    Raised before the memory is allocated, naming the program's line and the limit's option; the limits'
    defaults and the options that override them are documented in the README.
    """


class OutputError(CncMotionError):
    """An output file cannot be written (or, for ``StreamFormatError``, a stream file cannot be read)."""

    exit_code = EXIT_IO


class Interrupted(BaseException):
    """A signal (SIGINT, SIGTERM, SIGHUP) stopped the command; exit status 128 + the signal's number.

    A BaseException, as KeyboardInterrupt is, so that no ``except Exception`` on the way swallows it and every
    ``finally`` and ``except BaseException`` (the output files' clean-up) runs."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        super().__init__(signal.Signals(self.signum).name)


class PipeClosed(BaseException):
    """The reader of standard output closed it (``cncmotion ... -o - | head -1``): exit 141 with no message,
    as a shell reports a program killed by SIGPIPE."""

    exit_code = EXIT_BROKEN_PIPE


def located_message(filename: str, line: int, col: int, what: str, expected: str | None = None) -> str:
    """``FILE:LINE:COL: error: WHAT; expected EXPECTED`` (without the expected part when there is none)."""
    msg = f"{filename}:{int(line)}:{int(col)}: error: {what}"
    if expected:
        msg += f"; expected {expected}"
    return msg


def one_line(text: str) -> str:
    """``text`` on one line: line breaks become '; ' (a user's terminal and log get one line per error)."""
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())


def located(filename: str, line: int, what: str, expected: str | None = None, col: int = 1) -> str:
    """The message of an error at a program line (``located_message``; column 1: the block as a whole), for a
    raiser that knows the file name; ``PlanningError.locate`` recognizes the form and keeps it."""
    return located_message(filename, line, col, what, expected)
