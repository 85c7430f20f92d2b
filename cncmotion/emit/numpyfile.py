"""Binary streams: ``.npy`` (array + ``PATH.json`` sidecar) and ``.npz`` (array and metadata in one file).

Both hold one float64 array ``data`` of shape (samples, 1 + joints), C order, little-endian: column 0
is t in seconds, then the joints in ``meta.joint_names`` order and ``meta.units``; exact binary values.

- ``npy``: ``np.load(PATH)`` gives ``data``; the metadata is in the sidecar ``PATH.json`` with the
  file's size and SHA-256 (``read_stream`` checks they match).
- ``npz``: an uncompressed zip with members ``data.npy`` and ``meta.npy`` (a 0-d unicode array holding
  the canonical JSON of ``StreamMeta``): ``z = np.load(PATH); z["data"], json.loads(str(z["meta"]))``.
  The zip entries carry a fixed date (1980-01-01), so equal inputs give byte-identical files.

Rows are written a chunk at a time after the header, so the (t, joints) array is never built whole.
"""

from __future__ import annotations

import zipfile
from typing import BinaryIO, Callable

import numpy as np

from .meta import StreamFormatError, StreamMeta

_FIXED_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def write_npy(f: BinaryIO, t_s: np.ndarray, values: np.ndarray, chunk_lines: int,
              progress: Callable[[int], None] | None = None) -> None:
    n, nj = values.shape
    header = {"descr": "<f8", "fortran_order": False, "shape": (n, nj + 1)}
    np.lib.format.write_array_header_1_0(f, header)
    for start in range(0, n, chunk_lines):
        block = np.column_stack((t_s[start:start + chunk_lines], values[start:start + chunk_lines]))
        f.write(np.ascontiguousarray(block, dtype="<f8").tobytes())
        if progress is not None:
            progress(min(n, start + chunk_lines))


def write_npz(f: BinaryIO, t_s: np.ndarray, values: np.ndarray, meta: StreamMeta, chunk_lines: int,
              progress: Callable[[int], None] | None = None) -> None:
    with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        with zf.open(_member("data.npy"), "w", force_zip64=True) as member:
            write_npy(member, t_s, values, chunk_lines, progress)
        with zf.open(_member("meta.npy"), "w") as member:
            np.lib.format.write_array(member, np.array(meta.to_json()), version=(1, 0), allow_pickle=False)


def _member(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_FIXED_ZIP_DATE)
    info.compress_type = zipfile.ZIP_STORED
    info.create_system = 3          # Unix, on every platform, so the bytes do not depend on where it ran
    info.external_attr = 0o644 << 16
    return info


def read_npy(path) -> np.ndarray:
    data = np.load(path, allow_pickle=False)
    return _check_data(data, path)


def read_npz(path) -> tuple[np.ndarray, StreamMeta]:
    with np.load(path, allow_pickle=False) as z:
        if "data" not in z.files or "meta" not in z.files:
            raise StreamFormatError(f"{path}: an npz stream holds 'data' and 'meta' (got {', '.join(z.files)})")
        data = _check_data(z["data"], path)
        meta = StreamMeta.from_json(str(z["meta"][()]), str(path))
    return data, meta


def _check_data(data: np.ndarray, path) -> np.ndarray:
    if data.dtype != np.float64 or data.ndim != 2 or data.shape[1] < 2:
        raise StreamFormatError(f"{path}: stream data must be float64 (samples, 1 + joints); "
                                f"got {data.dtype} {data.shape}")
    return data
