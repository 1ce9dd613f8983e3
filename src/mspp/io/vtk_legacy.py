"""Legacy VTK (``.vtk``) reader for ``DATASET STRUCTURED_POINTS``: ``DIMENSIONS``, ``SPACING``
(or the old ``ASPECT_RATIO``), ``ORIGIN`` and the ``POINT_DATA`` scalars, ASCII or BINARY (which
the format defines as big-endian).

The size the header declares is checked against the file before anything is read; BINARY data
is memory-mapped, ASCII data parsed a chunk at a time; a volume beyond the memory budget is
downsampled while it is read. A negative spacing flips its axis, an unusable one is repaired;
both are announced.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import (
    Format,
    ReadOptions,
    check_dims,
    check_text,
    decode_stream,
    exact_size,
    file_size,
    fill,
    native,
    reading,
    shrink_factor,
    text_values,
)
from ._orient import spaced_volume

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
LINE_MAX = 4096
"""The longest header line read (the title line may be 256 characters)."""


def _numbers(words: list[bytes], n: int, what: str, key: str, kind=float) -> list:
    try:
        v = [kind(w) for w in words[1 : 1 + n]]
    except ValueError:
        v = []
    if len(v) != n:
        raise InputError(f"{what}: {key} needs {n} numbers")
    return v


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a legacy ``.vtk`` STRUCTURED_POINTS file as a :class:`Volume`; downsampled while it
    is read when it exceeds the memory budget of ``options``."""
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
            line = fh.readline(LINE_MAX)
            if not line:
                raise InputError(f"{what}: no POINT_DATA scalars found")
            if len(line) == LINE_MAX and not line.endswith(b"\n"):
                raise InputError(f"{what}: a header line longer than {LINE_MAX} bytes")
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
        data, f = _values(path, fh, mode, dtype, dims, options, what)
    meta = {"format": "vtk", "encoding": mode.decode().lower()}
    return spaced_volume(data, spacing or (1, 1, 1), dims, f, options, path.name, meta)


def _values(path: Path, fh, mode: bytes, dtype, dims, options, what: str):
    """The scalars ``[z][y][x]`` from where ``fh`` stands and the factor they were shrunk by:
    BINARY data memory-mapped when it fits the budget, else read a chunk at a time; ASCII
    parsed a chunk at a time (:func:`~._base.text_values`)."""
    if mode == b"ASCII":
        n = math.prod(dims)
        check_text(n, file_size(path) - fh.tell(), what)
        pieces = text_values(fh, dtype, n, what)
        return fill(pieces, dtype.newbyteorder("="), dims, options, what, name="ASCII data")
    need = math.prod(dims) * dtype.itemsize
    start = fh.tell()
    have = file_size(path) - start
    if have < need:
        exact_size(need, have, what)
    if shrink_factor(dims, dtype, options) == 1:
        data = np.memmap(path, dtype=dtype, mode="r", offset=start, shape=dims[::-1])
        return native(data), 1
    return decode_stream(fh, "raw", dtype, dims, 0, options, what, rest=True)


FORMAT = Format(
    name="vtk",
    description="legacy VTK STRUCTURED_POINTS (ASCII or BINARY)",
    extensions=(".vtk",),
    sniff=lambda head: head.startswith(MAGIC),
    read=read,
)
