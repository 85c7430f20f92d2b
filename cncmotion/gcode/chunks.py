"""A program file read a chunk of lines at a time: ``ProgramChunks(path).chunks()`` yields Programs of
consecutive rows whose columns are ``parse_file``'s rows, value for value (the modal state carried from one
chunk to the next, ``interpret.ModalState``), so that a long program is never held whole.

    src = ProgramChunks(path, **parse_options)
    src.validate(machine_axes, machine_name)    # every line read once: the errors parse_file gives, in its order
    for program in src.chunks(): ...            # row numbers run on (Program.rows of the whole program)

``keep_bytes``: ``validate`` keeps the chunks it read while their arrays hold at most that many bytes, and the
first ``chunks()`` after it hands those out (releasing each) instead of reading the file again; a program over
the bound is read twice, as with the default 0 (nothing kept), so memory stays bounded either way.

The lines are the file's (errors name file, line and column as ``parse_file``'s do; a lexer fault with an
interpreter fault on an earlier line of its chunk gives the earlier one, as ``parse_text``'s ``_earlier_fault``
does).  Held whole instead, and handed on in slices of rows (the documented exceptions): a program that needs
the executing interpreter (parameters, expressions, o-word subroutines and labels, offsets, cycles, cutter
compensation: their flow looks back and ahead across the file), and one that opens with ``%`` (its end is the
next ``%`` line).
"""

from __future__ import annotations

import dataclasses
import os

from ..errors import GCodeError
from .interpret import ModalState, interpret
from .lexer import NeedsExecution, lex

DEFAULT_CHUNK_BYTES = 256 << 10         # program text lexed at a time (about 35 k lines of CAM output)
WHOLE_SLICE_ROWS = 100_000              # rows a time of a program held whole


class ProgramChunks:
    def __init__(self, path, chunk_bytes: int | None = None, block_delete: bool = False, keep_bytes: int = 0,
                 **options):
        self.filename = os.fspath(path)
        self.chunk_bytes = int(chunk_bytes or DEFAULT_CHUNK_BYTES)
        self.keep_bytes = int(keep_bytes)
        self._kept = None               # the chunks ``validate`` read, when within keep_bytes
        self.block_delete = block_delete
        self.options = options
        self.whole = None               # the Program, where it is held whole (module docstring)
        self.validated = False
        self.axes_used, self.n_blocks = (), 0   # the whole program's (``validate``)
        self.stats = {"chunks": 0, "whole": False}

    def validate(self, machine_axes=None, machine_name: str = "the machine") -> None:
        """Read every line once (nothing kept): raise what ``parse_file`` would raise, then what
        ``Program.check_axes`` would.  Decides whether the program is held whole."""
        axes_error = None
        used, self.n_blocks = set(), 0
        kept, kept_bytes = ([] if self.keep_bytes > 0 else None), 0
        for program in self._chunks():
            used.update(program.axes_used)
            self.n_blocks += program.n_blocks
            if kept is not None:
                kept_bytes += _array_bytes(program)
                if kept_bytes <= self.keep_bytes:
                    kept.append(program)
                else:
                    kept = None         # over the bound: chunks() reads the file again
            if machine_axes is not None and axes_error is None:
                try:
                    program.check_axes(machine_axes, machine_name)
                except GCodeError as exc:
                    axes_error = exc
        self.validated = True
        if self.whole is not None:      # (the chunks read before it needed executing were counted too)
            self.n_blocks = self.whole.n_blocks
            kept = None                 # its slices are handed out without reading the file again anyway
        self._kept = kept[::-1] if kept is not None else None
        from .program import AXES
        self.axes_used = tuple(ax for ax in AXES if ax in used)
        if axes_error is not None:
            raise axes_error

    def chunks(self):
        """The Programs of consecutive rows (``validate`` first, once)."""
        if not self.validated:
            self.validate()
        if self._kept is not None:
            kept, self._kept = self._kept, None
            return _handed_out(kept)
        return self._chunks()

    def _chunks(self):
        if self.whole is None and not self._opens_with_percent():
            try:
                yield from self._read_chunks()
                return
            except NeedsExecution:
                if self.validated:
                    raise
        if self.whole is None:
            from . import parse_file
            self.whole = parse_file(self.filename, block_delete=self.block_delete, **self.options)
            self.stats["whole"] = True
        n = self.whole.n_blocks
        for a in range(0, n, WHOLE_SLICE_ROWS):
            yield self.whole.rows(a, min(a + WHOLE_SLICE_ROWS, n))

    def _opens_with_percent(self) -> bool:
        try:
            with open(self.filename, "rb") as f:
                head = f.read(1 << 16)
        except OSError:
            return True         # parse_file names the error
        head = head[3:] if head.startswith(b"\xef\xbb\xbf") else head
        stripped = head.lstrip()
        return not stripped or stripped[:1] == b"%"

    def _read_chunks(self):
        from . import MAX_FILE_BYTES
        name = self.filename
        try:
            size = os.path.getsize(name)
            f = open(name, "rb")
        except OSError as exc:
            raise GCodeError(name, 0, 0, f"cannot read the program: {exc.strerror}", "a readable file") from None
        if size > MAX_FILE_BYTES:
            f.close()
            raise GCodeError(name, 1, 1, f"program is {size} bytes", f"at most {MAX_FILE_BYTES} bytes")
        state = ModalState()
        lines_before = 0
        rest = b""
        with f:
            while True:
                data = f.read(self.chunk_bytes)
                text = rest + data
                if not data:
                    rest = b""
                elif b"\n" in text:
                    cut = text.rindex(b"\n") + 1
                    text, rest = text[:cut], text[cut:]
                else:
                    rest = text
                    continue
                if not text:
                    return
                program, state, n_lines = self._chunk(text, lines_before, state)
                lines_before += n_lines
                if program is not None and program.n_blocks:
                    self.stats["chunks"] += 1
                    yield program
                if not data:
                    return

    def _chunk(self, text: bytes, lines_before: int, state: ModalState):
        """The Program of one chunk of whole lines after ``lines_before`` lines (None after an M2 / M30: the
        lines are only lexed, as ``parse_text`` lexes the whole file first) and the state after it."""
        name = self.filename
        if lines_before and (text.lstrip()[:1] == b"%" or text.startswith(b"\xef\xbb\xbf")):
            # the lexer would read a chunk's first '%' (or a byte-order mark) as the file's own
            raise NeedsExecution(name, lines_before + 1, 1, "a '%' line after the first lines")
        try:
            try:
                words, flags, n_lines, _ = lex(text, name)
            except NeedsExecution:
                raise
            except GCodeError as exc:
                raise self._earlier_fault(text, exc, state) from None
            if state.ended:
                return None, state, n_lines
            program = interpret(words, name, n_lines, flags.block_delete, [p for _, p in flags.program_names],
                                self.block_delete, state)
        except NeedsExecution:
            raise
        except GCodeError as exc:
            raise _shifted(exc, lines_before) from None
        program.line[:] += lines_before
        program.axis_first.update({ax: (line + lines_before, col) for ax, (line, col) in program.axis_first.items()})
        return program, state.after, n_lines

    def _earlier_fault(self, text, exc, state):
        """As ``parse_text``'s ``_earlier_fault``, from the chunk's modal state."""
        from . import earlier_fault

        def read(before):
            words, flags, n_lines, _ = lex(before, self.filename)
            if not state.ended:
                interpret(words, self.filename, n_lines, flags.block_delete, [], self.block_delete,
                          dataclasses.replace(state, after=None))
        return earlier_fault(text, exc, read)


def _array_bytes(program) -> int:
    """Bytes of a Program's arrays (what keeping it costs; its few other fields are small)."""
    return sum(v.nbytes for v in vars(program).values() if hasattr(v, "nbytes"))


def _handed_out(reversed_programs: list):
    """The kept Programs in order, each released as it is handed out."""
    while reversed_programs:
        yield reversed_programs.pop()


def _shifted(exc: GCodeError, lines: int) -> GCodeError:
    from . import siemens_hint
    moved = GCodeError(exc.filename, exc.line + lines if exc.line > 0 else exc.line, exc.col, exc.what, exc.expected)
    return siemens_hint(moved)


__all__ = ["DEFAULT_CHUNK_BYTES", "ProgramChunks"]
