"""NumPy ``.npy`` / ``.npz`` reader: the array is taken as ``[z][y][x]`` with unit spacing.

``.npy`` files are memory-mapped; the header of an ``.npz`` member is checked against the
member's size before anything is allocated, and its bytes are streamed into the result,
downsampled while they are read when the array exceeds the memory budget.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import (
    MAX_RATIO,
    OUT_CHUNK,
    Format,
    ReadOptions,
    announce_shrunk,
    check_dims,
    fill,
    reading,
)


def _member(zf: zipfile.ZipFile, name: str, path: Path, options) -> tuple[np.ndarray, int, tuple]:
    """The array of member ``name`` ``[z][y][x]``, the factor it was shrunk by and its dims
    (x, y, z) in the file: its header
    checked against the member's declared sizes first, then its bytes streamed into the budget
    (:func:`~._base.fill`), never past the size the zip declares."""
    what = f"cannot read NumPy file {path}"
    info = zf.getinfo(name)
    with zf.open(name) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        dtype = _scalar(dtype, f"{path}: member {name}")
        if len(shape) != 3:
            raise InputError(f"{path} holds an array of shape {shape}; a volume needs 3-D")
        dims = check_dims(shape if fortran else shape[::-1], what)
        need = math.prod(shape) * dtype.itemsize
        if need > info.file_size or need > info.compress_size * MAX_RATIO:
            raise InputError(
                f"{what}: member {name} claims shape {shape} but holds {info.file_size} bytes"
            )
        pieces = iter(lambda: f.read(OUT_CHUNK), b"")
        data, factor = fill(pieces, dtype, dims, options, what, name=f"member {name}", rest=True)
    return (data.transpose(2, 1, 0) if fortran else data), factor, tuple(shape[::-1])


def _scalar(dtype: np.dtype, what: str) -> np.dtype:
    """Numbers only (a boolean mask reads as uint8)."""
    if dtype.kind == "b":
        return np.dtype(np.uint8)
    if dtype.kind not in "uif" or dtype.hasobject or dtype.fields or dtype.shape:
        raise InputError(f"{what} holds {dtype}, not scalar numbers")
    return dtype


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a 3-D array from ``.npy`` (or the first array of a ``.npz``)."""
    path = Path(path)
    meta = {"format": "npy"}
    with reading(f"NumPy file {path}"):
        if zipfile.is_zipfile(path):
            meta["format"] = "npz"
            with zipfile.ZipFile(path) as zf:
                names = [n for n in zf.namelist() if n.endswith(".npy")]
                if not names:
                    raise InputError(f"{path} holds no arrays")
                data, f, dims = _member(zf, names[0], path, options)
            if f > 1:
                grow, meta["downsampled"] = announce_shrunk(path.name, dims, data, f, options)
        else:
            data = np.load(path, mmap_mode="r", allow_pickle=False)
            if isinstance(data, np.ndarray):
                _scalar(data.dtype, str(path))
    if not isinstance(data, np.ndarray):
        raise InputError(f"cannot read NumPy file {path}: not an array")
    if data.ndim != 3:
        raise InputError(f"{path} holds an array of shape {data.shape}; a volume needs 3-D")
    check_dims(data.shape[::-1], f"cannot read NumPy file {path}")
    spacing = (1.0, 1.0, 1.0) if "downsampled" not in meta else tuple(float(g) for g in grow)
    return Volume(data, spacing=spacing, name=path.name, meta=meta)


FORMAT = Format(
    name="numpy",
    description="NumPy .npy (memory-mapped) or the first array of an .npz, indexed [z][y][x]",
    extensions=(".npy", ".npz"),
    sniff=lambda head: head.startswith(b"\x93NUMPY") or head.startswith(b"PK\x03\x04"),
    read=read,
)
