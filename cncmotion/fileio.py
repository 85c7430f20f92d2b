"""Output files: written to temporaries beside their targets, renamed into place together at one commit point.

    check_outputs({"-o": out, "--report": rep}, inputs=[program, machine])   # before any work: refuse early
    with output_transaction():          # the CLI opens one around every command
        with atomic_output(out, "wb") as f: ...
        with atomic_output(rep, "w") as f: ...
    # leaving the outermost transaction renames every file written in it (or commit_outputs() does, earlier)

What each output guarantees (the README's "Output files" says the same):

- Atomic, all or nothing: each file is written to ``.NAME.XXXXXXXX.part`` in its target's directory, flushed
  and fsynced, and renamed over the target only when every output of the command is complete.  An error, a
  full disk or a signal (SIGINT, SIGTERM, SIGHUP, once the CLI has installed its handlers) removes every
  temporary and leaves every existing target untouched.  The renames run with signals deferred, and a signal
  that arrives after them is ignored: the outputs are complete, so the command finishes normally.
- Modes: a temporary gets the permission bits of the file it replaces (a 0444 or 0600 target keeps its mode,
  and, as root, its owner), else those a new file gets from the umask (0666 & ~umask).
- Symbolic links are followed: ``-o LINK`` writes the file the link points to (the link stays a link).
- A target that exists and is not a regular file (a FIFO a streamer reads, ``/dev/null``) is written directly,
  as standard output is; ``-`` is standard output.  Neither can be made atomic: the reader sees the stream as
  it comes.
- Refused before any work (``check_outputs``): a target that is a directory, a target whose directory does not
  exist or cannot be written, a target that is one of the command's inputs, two outputs naming one file.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from typing import IO, Iterable, Iterator, Mapping

from .errors import Interrupted, OutputError

# -- signals: the CLI's handlers call on_signal(); outputs defer them where a temporary is made or renamed --

_defer_depth = 0
_pending: list[int] = []
_complete = False       # the outermost transaction has renamed its files: nothing left to interrupt
_stopping = False       # an Interrupted was raised, or the command ended: later signals are ignored


def on_signal(signum: int) -> None:
    """What a SIGINT, SIGTERM or SIGHUP does (the CLI's signal handler calls this): raise ``Interrupted``,
    unless a temporary is being made or files renamed (then it is raised right after) or the outputs are
    complete or already being cleaned up (then it is ignored)."""
    if _complete or _stopping:
        return
    if _defer_depth:
        _pending.append(int(signum))
        return
    _interrupt(signum)


def _interrupt(signum: int) -> None:
    global _stopping
    _stopping = True
    raise Interrupted(signum)


@contextlib.contextmanager
def _signals_deferred(deliver: bool = True) -> Iterator[None]:
    """Run the block whole: a signal arriving in it is raised when it ends (``deliver``) or dropped."""
    global _defer_depth
    _defer_depth += 1
    try:
        yield
    finally:
        _defer_depth -= 1
        if not _defer_depth and _pending:
            signum = _pending[0]
            _pending.clear()
            if deliver and not _complete and not _stopping:
                _interrupt(signum)


def ignore_signals() -> None:
    """The command has ended: later signals change nothing (the CLI calls it before it reports and exits)."""
    global _stopping
    _stopping = True


def reset_signal_state() -> None:
    """Forget completed outputs and delivered signals (the CLI calls it when a command starts)."""
    global _complete, _stopping
    _pending.clear()
    _complete = _stopping = False


# -- targets -------------------------------------------------------------------------------------------

def resolve_target(path: str | os.PathLike) -> str:
    """The file an output named ``path`` writes: symbolic links followed, checked writable.

    Raises OutputError (before anything is written) for a directory, a missing or unwritable directory.
    """
    name = os.fspath(path)
    real = os.path.realpath(name)
    if os.path.isdir(real):
        raise OutputError(f"{name}: is a directory; expected a file name to write")
    if os.path.exists(real) and not os.path.isfile(real):
        if not os.access(real, os.W_OK):
            raise OutputError(f"{name}: cannot write: permission denied")
        return real                      # a FIFO or a device: written directly
    directory = os.path.dirname(real)
    if not os.path.isdir(directory):
        raise OutputError(f"{name}: cannot write: directory {directory} does not exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputError(f"{name}: cannot write: directory {directory} is not writable")
    return real


def check_outputs(outputs: Mapping[str, str | os.PathLike | None], inputs: Iterable = ()) -> None:
    """Refuse, before any work, outputs that could not be written or would destroy something.

    ``outputs``: option label -> path (None: not asked for; ``-``: standard output).  ``inputs``: the files
    the command reads (paths; None and names that are no file are ignored).  Refused: every case of
    ``resolve_target``, an output that is one of the inputs, two outputs naming the same file (or both ``-``).
    """
    real_inputs = {}
    for item in inputs:
        if item is not None and os.path.isfile(os.fspath(item)):
            real_inputs[os.path.realpath(os.fspath(item))] = os.fspath(item)
    seen: dict[str, str] = {}
    for label, path in outputs.items():
        if path is None:
            continue
        if os.fspath(path) == "-":
            if "-" in seen:
                raise OutputError(f"{label} and {seen['-']} both write to standard output; expected at most one '-'")
            seen["-"] = label
            continue
        real = resolve_target(path)
        if real in real_inputs:
            raise OutputError(f"{os.fspath(path)}: {label} names the input {real_inputs[real]}; "
                              "expected a new file name (the input would be overwritten)")
        if real in seen:
            raise OutputError(f"{os.fspath(path)}: {label} and {seen[real]} name the same file; "
                              "expected a file name for each")
        seen[real] = label


# -- one commit point ----------------------------------------------------------------------------------

class OutputTransaction:
    """The temporaries of one command's outputs, renamed together by ``commit`` or removed by ``abort``."""

    def __init__(self):
        self._files: list[tuple[str, str]] = []      # (temporary, target), in the order they were completed
        self._open: set[str] = set()                 # temporaries still being written

    def create(self, target: str) -> tuple[int, str]:
        """A new temporary beside ``target`` (a resolved path) with the target's mode: (fd, path)."""
        global _complete
        _complete = False
        if any(t == target for _, t in self._files):
            raise OutputError(f"{target}: written twice by one command; expected one file name per output")
        directory, base = os.path.split(target)
        with _signals_deferred():
            try:
                fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=".part", dir=directory)
            except OSError as exc:
                raise OutputError(f"{target}: cannot write: {exc.strerror}") from None
            self._open.add(tmp)
        try:
            _copy_mode(fd, target)
        except BaseException:
            self.discard(tmp, fd)
            raise
        return fd, tmp

    def completed(self, tmp: str, target: str) -> None:
        self._open.discard(tmp)
        self._files.append((tmp, target))

    def discard(self, tmp: str, fd: int | None = None) -> None:
        """Remove one temporary (its write failed)."""
        with _signals_deferred(deliver=False):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            self._open.discard(tmp)
            self._files = [(t, g) for t, g in self._files if t != tmp]

    def commit(self) -> None:
        """Rename every completed temporary over its target, signals deferred; later signals are ignored."""
        global _complete
        with _signals_deferred():
            directories = []
            while self._files:
                tmp, target = self._files[0]
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise OutputError(f"{target}: cannot replace it: {exc.strerror}") from None
                self._files.pop(0)
                if os.path.dirname(target) not in directories:
                    directories.append(os.path.dirname(target))
            for directory in directories:
                _fsync_directory(directory)
            _complete = True

    def abort(self) -> None:
        """Remove every temporary, completed or still open; targets stay as they were."""
        with _signals_deferred(deliver=False):
            for tmp in [t for t, _ in self._files] + sorted(self._open):
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            self._files.clear()
            self._open.clear()


_current: OutputTransaction | None = None


@contextlib.contextmanager
def output_transaction() -> Iterator[OutputTransaction]:
    """Collect the ``atomic_output`` files written inside; rename them all when the outermost transaction ends
    without an error, remove them all when anything (an error, a signal) leaves it.  Nested: joins the outer."""
    global _current
    if _current is not None:
        yield _current
        return
    transaction = _current = OutputTransaction()
    try:
        yield transaction
        transaction.commit()
    except BaseException:
        transaction.abort()
        raise
    finally:
        _current = None


def commit_outputs() -> None:
    """Rename the files of the current transaction now (a command's last step, before it prints its summary)."""
    if _current is not None:
        _current.commit()


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                  newline: str | None = "\n") -> Iterator[IO]:
    """Open ``path`` for writing so that it appears only complete, at the transaction's commit (``-`` = stdout).

    ``mode`` is ``"w"`` (text) or ``"wb"`` (binary).  An OSError while writing (a full disk) becomes an
    OutputError naming the file; the temporary is removed at once.
    """
    if mode not in ("w", "wb"):
        raise ValueError("mode must be 'w' or 'wb'")
    binary = mode == "wb"
    if os.fspath(path) == "-":
        stream = sys.stdout.buffer if binary else sys.stdout
        yield stream
        stream.flush()
        return
    name = os.fspath(path)
    target = resolve_target(name)
    if os.path.exists(target) and not os.path.isfile(target):
        with _wrap_write_errors(name, atomic=False), _open(target, binary, encoding, newline) as f:
            yield f
        return
    with output_transaction() as transaction:
        fd, tmp = transaction.create(target)
        try:
            with _wrap_write_errors(name), _fdopen(fd, binary, encoding, newline) as f:
                yield f
                f.flush()
                os.fsync(f.fileno())
        except BaseException:
            transaction.discard(tmp)
            raise
        transaction.completed(tmp, target)


@contextlib.contextmanager
def _wrap_write_errors(name: str, atomic: bool = True) -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        if isinstance(exc, BrokenPipeError):
            raise OutputError(f"{name}: cannot write: its reader closed it") from None
        untouched = "; the file was not changed" if atomic else ""
        raise OutputError(f"{name}: cannot write: {exc.strerror or exc}{untouched}") from None


def _fdopen(fd: int, binary: bool, encoding, newline) -> IO:
    return os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding=encoding, newline=newline)


def _open(path: str, binary: bool, encoding, newline) -> IO:
    return open(path, "wb") if binary else open(path, "w", encoding=encoding, newline=newline)


def _copy_mode(fd: int, target: str) -> None:
    """Give the temporary the permission bits (and, as root, the owner) of ``target``, or the umask's."""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        return
    os.fchmod(fd, stat.S_IMODE(st.st_mode) & 0o777)
    if os.geteuid() == 0 and hasattr(os, "fchown"):
        with contextlib.suppress(OSError):
            os.fchown(fd, st.st_uid, st.st_gid)


def _fsync_directory(directory: str) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
