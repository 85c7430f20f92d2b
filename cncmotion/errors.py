"""One exception hierarchy for everything a user can get wrong.

Only the CLI prints these and chooses exit codes.  Library code raises them; it never prints and
never uses ``assert`` for input validation.
"""

from __future__ import annotations


class CncMotionError(Exception):
    """Base class of every error cncmotion reports to a user."""

    exit_code = 1


class SourceError(CncMotionError):
    """An error located in a text file: ``FILE:LINE:COL: error: WHAT; expected EXPECTED``."""

    def __init__(self, filename: str, line: int, col: int, what: str, expected: str | None = None):
        self.filename = filename
        self.line = int(line)
        self.col = int(col)
        self.what = what
        self.expected = expected
        msg = f"{filename}:{self.line}:{self.col}: error: {what}"
        if expected:
            msg += f"; expected {expected}"
        super().__init__(msg)


class GCodeError(SourceError):
    """The part program cannot be read as written."""


class MachineError(CncMotionError):
    """A machine definition is invalid: names the file, the key path, the value and what is allowed."""

    def __init__(self, filename: str, key_path: str, message: str):
        self.filename = filename
        self.key_path = key_path
        super().__init__(f"{filename}: {key_path}: {message}" if key_path else f"{filename}: {message}")


class KinematicsError(CncMotionError):
    """A pose cannot be reached: outside the joint limits, or no inverse-kinematics solution.

    ``sample``: index of the offending sample where the raiser knows it (``Machine.check_limits``), else None.
    """

    def __init__(self, message: str, sample: int | None = None):
        super().__init__(message)
        self.sample = sample


class MotionError(CncMotionError):
    """The motion cannot be planned as asked (e.g. a limit that cannot be met, a bad interpolator option)."""


class ResourceLimitError(MotionError):
    """The work a program asks for would pass a resource limit (samples, grid points, memory, hours of motion).

    Raised before the memory is allocated, naming the program's line and the limit's option; the limits'
    defaults and the options that override them are documented in the README.
    """


class OutputError(CncMotionError):
    """An output file cannot be written."""


def located(filename: str, line: int, what: str, expected: str | None = None, col: int = 1) -> str:
    """The message of an error at a program line, in ``SourceError``'s form ``FILE:LINE:COL: error: WHAT;
    expected EXPECTED`` (column 1: the block as a whole), for errors of other classes (``MotionError``,
    ``KinematicsError``) that the planner raises at a block."""
    msg = f"{filename}:{int(line)}:{int(col)}: error: {what}"
    return msg + f"; expected {expected}" if expected else msg
