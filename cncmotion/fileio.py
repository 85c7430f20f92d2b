"""Output files written atomically: to a temporary file beside the target, renamed only when complete.

An error or Ctrl-C inside the ``with`` block removes the temporary file and leaves any existing target
untouched, so a truncated joint stream is never left where a controller could run it.  ``-`` means
standard output (nothing to make atomic there: the consumer sees the stream as it comes).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from typing import IO, Iterator

from .errors import OutputError


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, mode: str = "w", *, encoding: str | None = "utf-8",
                  newline: str | None = "\n") -> Iterator[IO]:
    """Open ``path`` for writing so that it appears only complete (``-`` = stdout).

    ``mode`` is ``"w"`` (text) or ``"wb"`` (binary).
    """
    if mode not in ("w", "wb"):
        raise ValueError("mode must be 'w' or 'wb'")
    binary = mode == "wb"
    if str(path) == "-":
        stream = sys.stdout.buffer if binary else sys.stdout
        yield stream
        stream.flush()
        return
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise OutputError(f"{path}: cannot write: directory {directory} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".part", dir=directory)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror}") from exc
    try:
        if binary:
            f = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding=encoding, newline=newline)
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
