"""Legacy VTK (``.vtk``) reader for ``DATASET STRUCTURED_POINTS``: ``DIMENSIONS``, ``SPACING``
(or the old ``ASPECT_RATIO``), ``ORIGIN`` and the ``POINT_DATA`` scalars, ASCII or BINARY (which
the format defines as big-endian).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import Format, ReadOptions, check_dims, exact_size, file_size, native, reading

TYPES = {
    "unsigned_char": "u1",
    "char": "i1",
    "unsigned_short": "u2",
    "short": "i2",
    "unsigned_int": "u4",
    "int": "i4",
    "unsigned_long": "u8",
    "long": "i8",
    "vtktypeint8": "i1",
    "vtktypeuint8": "u1",
    "vtktypeint16": "i2",
    "vtktypeuint16": "u2",
    "vtktypeint32": "i4",
    "vtktypeuint32": "u4",
    "vtktypeint64": "i8",
    "vtktypeuint64": "u8",
    "float": "f4",
    "double": "f8",
}

MAGIC = b"# vtk DataFile Version"


def _numbers(words: list[bytes], n: int, what: str, key: str, kind=float) -> list:
    try:
        v = [kind(w) for w in words[1 : 1 + n]]
    except ValueError:
        v = []
    if len(v) != n:
        raise InputError(f"{what}: {key} needs {n} numbers")
    return v


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a legacy ``.vtk`` STRUCTURED_POINTS file as a :class:`Volume`."""
    path = Path(path)
    what = f"cannot read legacy VTK {path}"
    with reading(f"legacy VTK {path}"), open(path, "rb") as fh:
        if not fh.readline().startswith(MAGIC):
            raise InputError(f"{what}: no '{MAGIC.decode()}' line")
        fh.readline()  # title
        mode = b""
        for _ in range(8):  # some writers leave blank lines before ASCII / BINARY
            mode = fh.readline().strip().upper()
            if mode:
                break
        if mode not in (b"ASCII", b"BINARY"):
            raise InputError(f"{what}: third line must be ASCII or BINARY, got {mode[:20]!r}")
        dims = spacing = None
        count = dtype = None
        while True:
            line = fh.readline()
            if not line:
                raise InputError(f"{what}: no POINT_DATA scalars found")
            words = line.split()
            if not words:
                continue
            key = words[0].upper()
            if key == b"DATASET" and (len(words) < 2 or words[1].upper() != b"STRUCTURED_POINTS"):
                kind = words[1].decode(errors="replace") if len(words) > 1 else "?"
                raise InputError(f"{what}: dataset {kind} is not STRUCTURED_POINTS")
            if key == b"DIMENSIONS":
                dims = check_dims(_numbers(words, 3, what, "DIMENSIONS", int), what)
            elif key in (b"SPACING", b"ASPECT_RATIO"):
                spacing = _numbers(words, 3, what, key.decode())
            elif key == b"POINT_DATA":
                count = _numbers(words, 1, what, "POINT_DATA", int)[0]
            elif key == b"SCALARS":
                if len(words) < 3 or words[2].decode(errors="replace").lower() not in TYPES:
                    raise InputError(f"{what}: unsupported SCALARS line {line.strip()[:60]!r}")
                if len(words) > 3 and words[3] != b"1":
                    raise InputError(f"{what}: scalars with {words[3].decode()} components")
                dtype = np.dtype(">" + TYPES[words[2].decode().lower()])
                pos = fh.tell()
                if not fh.readline().strip().upper().startswith(b"LOOKUP_TABLE"):
                    fh.seek(pos)
                break
            elif key in (b"CELL_DATA", b"FIELD", b"VECTORS"):
                raise InputError(f"{what}: found {key.decode()} before any POINT_DATA scalars")
        if dims is None:
            raise InputError(f"{what}: no DIMENSIONS line")
        n = int(np.prod(dims))
        if count is not None and count != n:
            raise InputError(f"{what}: POINT_DATA {count} but DIMENSIONS give {n} points")
        if mode == b"BINARY":
            exact_size_min = n * dtype.itemsize
            have = file_size(path) - fh.tell()
            if have < exact_size_min:
                exact_size(exact_size_min, have, what)
            values = native(np.frombuffer(fh.read(exact_size_min), dtype=dtype))
        else:
            text = fh.read()
            values = np.array(text.split()[:n], dtype=np.float64)
            if values.size != n:
                raise InputError(f"{what}: the dims need {n} values but there are {values.size}")
            values = values.astype(dtype.newbyteorder("="))
    sp = tuple(abs(s) or 1.0 for s in spacing) if spacing else (1.0, 1.0, 1.0)
    return Volume(
        values.reshape(dims[::-1]),
        spacing=sp,
        name=path.name,
        meta={"format": "vtk", "encoding": mode.decode().lower()},
    )


FORMAT = Format(
    name="vtk",
    description="legacy VTK STRUCTURED_POINTS (ASCII or BINARY)",
    extensions=(".vtk",),
    sniff=lambda head: head.startswith(MAGIC),
    read=read,
)
