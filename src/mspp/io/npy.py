"""NumPy ``.npy`` / ``.npz`` reader: the array is taken as ``[z][y][x]`` with unit spacing.

``.npy`` files are memory-mapped; the header of an ``.npz`` member is checked against the
member's size before NumPy allocates the array it claims.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import MAX_RATIO, Format, ReadOptions, check_dims, reading


def _check_member(zf: zipfile.ZipFile, name: str, path: Path) -> None:
    info = zf.getinfo(name)
    with zf.open(name) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    if dtype.hasobject:
        raise InputError(f"{path}: member {name} holds Python objects, not numbers")
    n = int(np.prod(shape, dtype=object)) if shape else 1
    if len(shape) == 3:
        check_dims(shape[::-1], f"cannot read NumPy file {path}")
    need = n * dtype.itemsize
    if need > info.file_size or need > info.compress_size * MAX_RATIO:
        raise InputError(
            f"cannot read NumPy file {path}: member {name} claims shape {shape} but holds"
            f" {info.file_size} bytes"
        )


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a 3-D array from ``.npy`` (or the first array of a ``.npz``)."""
    path = Path(path)
    fmt = "npy"
    with reading(f"NumPy file {path}"):
        if zipfile.is_zipfile(path):
            fmt = "npz"
            with zipfile.ZipFile(path) as zf:
                names = [n for n in zf.namelist() if n.endswith(".npy")]
                if not names:
                    raise InputError(f"{path} holds no arrays")
                _check_member(zf, names[0], path)
            with np.load(path, allow_pickle=False) as npz:
                data = npz[names[0][: -len(".npy")]]
        else:
            data = np.load(path, mmap_mode="r", allow_pickle=False)
    if not isinstance(data, np.ndarray):
        raise InputError(f"cannot read NumPy file {path}: not an array")
    if data.ndim != 3:
        raise InputError(f"{path} holds an array of shape {data.shape}; a volume needs 3-D")
    check_dims(data.shape[::-1], f"cannot read NumPy file {path}")
    return Volume(data, name=path.name, meta={"format": fmt})


FORMAT = Format(
    name="numpy",
    description="NumPy .npy (memory-mapped) or the first array of an .npz, indexed [z][y][x]",
    extensions=(".npy", ".npz"),
    sniff=lambda head: head.startswith(b"\x93NUMPY") or head.startswith(b"PK\x03\x04"),
    read=read,
)
