"""The output formats, one registry entry each: writer, reader, file extension and the bytes that identify a file.

A format is a module of its own (``halstreamer.py``, ``csvfile.py``, ``numpyfile.py``) and one
``register_format(StreamFormat(...))`` line here.  ``write_stream`` and ``read_stream`` (``cncmotion.emit``)
dispatch through ``FORMATS``; ``convert`` and ``compare`` take their choices from it.

* ``write(path, t_s, values, meta, number_format, chunk_lines, progress)`` is called after every input check
  (``_common.check_inputs``) and must write atomically (``fileio.atomic_output``): nothing, or the whole file.
* ``read(path) -> Stream`` returns the values exactly as written and the metadata where the file (or its
  sidecar) has it.
* ``magic`` are the first bytes of every file of the format: ``read_stream`` detects a file's format by its
  content, never by its name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import OutputError
from ..fileio import atomic_output
from ..registry import Registry
from . import csvfile, halstreamer, numpyfile
from ._common import read_sidecar, write_with_sidecar
from .meta import StreamFormatError, StreamMeta


@dataclass(frozen=True)
class Stream:
    """A stream read back: ``t_s`` (m,), ``values`` (m, nj), ``meta`` (None for a csv/npy file whose
    sidecar is absent), ``fmt`` the format found, ``joint_names`` (from the file where it has them)."""

    t_s: np.ndarray
    values: np.ndarray
    meta: StreamMeta | None
    fmt: str
    joint_names: tuple[str, ...] | None = None


@dataclass(frozen=True)
class StreamFormat:
    """A registry entry (module docstring): name, file extension, identifying first bytes, writer, reader, and one
    line for the command-line help."""

    name: str
    extension: str
    magic: bytes
    write: Callable
    read: Callable[[str], Stream]
    summary: str


FORMATS = Registry("stream format", OutputError, sort=False)       # listed as registered: halstreamer first


def register_format(entry: StreamFormat) -> StreamFormat:
    """Add ``entry`` under its name (a name or a magic registered twice is an error)."""
    return FORMATS.register(entry, check=_magic_tells_it_apart)


def _magic_tells_it_apart(entry: StreamFormat) -> None:
    """Refuse a format whose first bytes are empty or a prefix of another's (or another's of its)."""
    clash = [f.name for f in FORMATS.values() if f.magic.startswith(entry.magic) or entry.magic.startswith(f.magic)]
    if clash or not entry.magic:
        raise OutputError(f"stream format {entry.name!r}: its first bytes {entry.magic!r} do not tell it from "
                          f"{', '.join(clash) or 'an empty file'}")


def stream_format(name: str) -> StreamFormat:
    """The entry of format ``name``; ``OutputError`` naming the known ones otherwise."""
    return FORMATS.entry(name)


def format_of_content(path, head: bytes) -> str:
    """The format whose first bytes ``head`` (at least 16 bytes of the file, or all of it) begins with."""
    for entry in FORMATS.values():
        if head.startswith(entry.magic):
            return entry.name
    raise StreamFormatError(f"{path}: not a stream file cncmotion writes (starts with {head[:8]!r})")


def check_meta_columns(path, meta: StreamMeta | None, n_columns: int) -> None:
    if meta is not None and meta.n_joints != n_columns:
        raise StreamFormatError(f"{path}: {n_columns} joint columns but the metadata names {meta.n_joints} joints")


# -- the shipped formats: adapters from the registry's signatures to each format's module -------------------

def _write_halstreamer(path, t_s, values, meta, number_format, chunk_lines, progress):
    halstreamer.check_shape(meta.n_joints, number_format)
    halstreamer.header_lines(meta, values.shape[0], number_format)       # raises on a too-long line, before opening
    with atomic_output(path, "wb") as f:
        halstreamer.write(f, values, meta, number_format, chunk_lines, progress)


def _read_halstreamer(path) -> Stream:
    t_s, values, meta = halstreamer.read(path)
    return Stream(t_s, values, meta, "halstreamer", meta.joint_names)


def _write_csv(path, t_s, values, meta, number_format, chunk_lines, progress):
    write_with_sidecar(path, "csv", meta, values.shape[0],
                       lambda f: csvfile.write(f, t_s, values, meta, number_format, chunk_lines, progress))


def _read_csv(path) -> Stream:
    t_s, values, names = csvfile.read(path)
    meta = read_sidecar(path, "csv")
    check_meta_columns(path, meta, values.shape[1])
    if meta is not None and tuple(names) != meta.joint_names:
        raise StreamFormatError(f"{path}: header joints {','.join(names)} differ from the sidecar's "
                                f"{','.join(meta.joint_names)}")
    return Stream(t_s, values, meta, "csv", tuple(names))


def _write_npy(path, t_s, values, meta, number_format, chunk_lines, progress):
    write_with_sidecar(path, "npy", meta, values.shape[0],
                       lambda f: numpyfile.write_npy(f, t_s, values, chunk_lines, progress))


def _read_npy(path) -> Stream:
    data = numpyfile.read_npy(path)
    meta = read_sidecar(path, "npy")
    check_meta_columns(path, meta, data.shape[1] - 1)
    return Stream(data[:, 0].copy(), data[:, 1:].copy(), meta, "npy", meta.joint_names if meta else None)


def _write_npz(path, t_s, values, meta, number_format, chunk_lines, progress):
    with atomic_output(path, "wb") as f:
        numpyfile.write_npz(f, t_s, values, meta, chunk_lines, progress)


def _read_npz(path) -> Stream:
    data, meta = numpyfile.read_npz(path)
    check_meta_columns(path, meta, data.shape[1] - 1)
    return Stream(data[:, 0].copy(), data[:, 1:].copy(), meta, "npz", meta.joint_names)


register_format(StreamFormat("halstreamer", ".txt", b"#", _write_halstreamer, _read_halstreamer,
                             "LinuxCNC's streamer input: # header, one line of joint values per period"))
register_format(StreamFormat("csv", ".csv", b"t,", _write_csv, _read_csv,
                             "t and the joints per row, metadata in PATH.json"))
register_format(StreamFormat("npy", ".npy", b"\x93NUMPY", _write_npy, _read_npy,
                             "float64 array (samples, 1 + joints), metadata in PATH.json"))
register_format(StreamFormat("npz", ".npz", b"PK\x03\x04", _write_npz, _read_npz,
                             "the npy array and its metadata in one zip file"))
