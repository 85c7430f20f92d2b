"""G-code reader: RS274NGC / ISO 6983 part programs as CAM posts and LinuxCNC users write them.

    parse_file(path) -> Program
    parse_text(text: str | bytes, filename="<string>") -> Program
    ProgramChunks(path).chunks() -> Programs of consecutive rows (a long program never held whole)

Everything the reader does not understand is a :class:`~cncmotion.errors.GCodeError`
``FILE:LINE:COL: error: WHAT; expected X``; nothing is skipped silently.  See ``program.Program`` for
the columns, ``codes`` for the accepted and refused G/M codes, ``lexer`` for the tokenizer.
"""

from __future__ import annotations

import os


from ..errors import GCodeError
from .execute import MAX_EXECUTED_LINES, ToolTable, execute_program, read_var_file
from .interpret import interpret
from .lexer import MAX_LINE_BYTES, NeedsExecution, lex
from .program import AXES, TCP_CODES, Program
from .chunks import ProgramChunks  # noqa: E402  (a program read a chunk of lines at a time)

__all__ = ["ProgramChunks", "parse_file", "parse_text", "program_options", "read_var_file", "Program", "TCP_CODES", "AXES",
           "MAX_LINE_BYTES", "MAX_EXECUTED_LINES", "ToolTable"]

MAX_FILE_BYTES = 1 << 30
"""Largest program read (1 GiB, about 17 M lines).  Peak memory of ``parse_text`` is about 5 bytes per byte of
program (the text, per-word and per-block arrays, the Program); the Program kept is about 125 bytes a block.
``ProgramChunks`` reads a plain-words program ``chunks.DEFAULT_CHUNK_BYTES`` at a time instead."""

_SIEMENS_SUFFIXES = (".mpf", ".spf")


def parse_text(text: str | bytes, filename: str = "<string>", *, block_delete: bool = False,
               tool_table: ToolTable | None = None, subroutine_path=(),
               max_executed_lines: int = MAX_EXECUTED_LINES, work_offsets=None, parameters=None) -> Program:
    """Read a program from ``text`` (str, or bytes that must be UTF-8).

    ``block_delete=True`` drops blocks that start with ``/`` (the operator's block-delete switch on);
    by default they run, as rs274's default switch is off, and ``Program.block_delete`` marks them.

    A program of plain words is read by the vectorized path (``lexer``, ``interpret``).  One that uses
    parameters, expressions, o-words, offsets, tool lengths or canned cycles is run by the executing
    interpreter (``execute``) with ``tool_table`` (G43 H), ``subroutine_path`` (directories searched for
    ``name.ngc`` by ``o<name> call``), ``max_executed_lines`` (the bound on the lines executed, loops
    included), ``work_offsets`` ({system 1-9: (x, y, z, a, b, c)}: G54-G59.3 at the start, program units) and
    ``parameters`` ({number: value} at the start, e.g. ``execute.read_var_file`` of a LinuxCNC .var file;
    ``work_offsets`` then override).
    """
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    if len(data) > MAX_FILE_BYTES:
        raise GCodeError(filename, 1, 1, f"program is {len(data)} bytes", f"at most {MAX_FILE_BYTES} bytes")
    try:
        try:
            try:
                words, flags, n_lines, _ = lex(data, filename)
            except NeedsExecution:
                raise
            except GCodeError as exc:
                raise _earlier_fault(data, filename, exc, block_delete) from None
            program = interpret(words, filename, n_lines, flags.block_delete,
                                [name for _, name in flags.program_names], block_delete)
        except NeedsExecution:
            return execute_program(data, filename, tool_table=tool_table, subroutine_path=subroutine_path,
                                   max_executed_lines=max_executed_lines, block_delete=block_delete,
                                   work_offsets=work_offsets, parameters=parameters)
    except GCodeError as exc:
        hinted = siemens_hint(exc)
        if hinted is not exc:
            raise hinted from None
        raise
    return program


def siemens_hint(exc: GCodeError) -> GCodeError:
    """``exc`` with a hint where its file is a Siemens program (.mpf, .spf) read as G-code (else ``exc``)."""
    filename = exc.filename
    if filename.lower().endswith(_SIEMENS_SUFFIXES) and "Siemens" not in str(exc):
        return GCodeError(exc.filename, exc.line, exc.col, exc.what + " (a ." + filename.rsplit(".", 1)[1] +
                          " file is a Siemens Sinumerik program, not RS274NGC / ISO 6983 G-code)", exc.expected)
    return exc


def _earlier_fault(data, filename, exc, block_delete):
    """Errors come in line order: the lexer stops at the first line it cannot read, but a block before it
    may hold a fault only the interpreter sees (a bad M code on line 2 before a bad letter on line 7)."""
    return earlier_fault(data, exc, lambda before: parse_text(before, filename, block_delete=block_delete))


def earlier_fault(data: bytes, exc: GCodeError, read) -> GCodeError:
    """The fault ``read(data's lines before exc's line)`` raises on an earlier line than ``exc``'s, else ``exc``."""
    if exc.line <= 1:
        return exc
    cut = -1
    for _ in range(exc.line - 1):
        cut = data.find(b"\n", cut + 1)
        if cut < 0:
            return exc
    try:
        read(data[:cut + 1])
    except NeedsExecution:
        if not isinstance(exc, NeedsExecution):
            raise
    except GCodeError as earlier:
        if earlier.line < exc.line and "no closing '%'" not in earlier.what:
            return earlier
    return exc


def parse_file(path: str | os.PathLike, *, block_delete: bool = False, **options) -> Program:
    """Read a program file (see :func:`parse_text` for ``options``); the error messages name ``path``."""
    name = os.fspath(path)
    try:
        size = os.path.getsize(name)
        if size > MAX_FILE_BYTES:
            raise GCodeError(name, 1, 1, f"program is {size} bytes", f"at most {MAX_FILE_BYTES} bytes")
        with open(name, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise GCodeError(name, 0, 0, f"cannot read the program: {exc.strerror}", "a readable file") from None
    return parse_text(data, name, block_delete=block_delete, **options)


def program_options(machine=None, tool_table=None, subroutine_path=()) -> dict:
    """Keyword arguments of :func:`parse_file` from a machine's ``program`` section (tool table,
    subroutine path, work offsets, executed-line bound) and the command line, which takes precedence for
    the tool table and comes first on the subroutine path."""
    gcode = dict(machine.notes.get("gcode", {})) if machine is not None else {}
    table_path = tool_table or gcode.pop("tool_table_path", None)
    gcode.pop("tool_table_path", None)
    var_path = gcode.pop("var_file_path", None)
    if var_path:
        gcode["parameters"] = read_var_file(var_path)
    options = {k: v for k, v in gcode.items()}
    if table_path:
        options["tool_table"] = ToolTable.on_demand(table_path)
    paths = tuple(subroutine_path) + tuple(options.get("subroutine_path", ()))
    if paths:
        options["subroutine_path"] = paths
    return options
