"""NRRD reader: attached (``.nrrd``) and detached (``.nhdr`` + data file) headers; raw, gzip,
bzip2, ASCII and hex encodings; every scalar type; spacing and axis directions from
``space directions`` (turned onto LPS, :mod:`._orient`) or ``spacings``.

pynrrd parses the header. The data is read here, so that its size is checked against the header
before anything is allocated and compressed data can never expand past what the dims need; raw
data is memory-mapped.
"""

from __future__ import annotations

from pathlib import Path

import nrrd
import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import (
    Format,
    ReadOptions,
    announce_shrunk,
    check_dims,
    check_fits,
    check_text,
    decode_stream,
    exact_size,
    file_size,
    fill,
    native,
    reading,
    text_values,
)
from ._orient import RAS_TO_LPS, signed_spacing, to_world_axes, usable_axes

_TYPES = {
    np.int8: "signed char, int8, int8_t",
    np.uint8: "uchar, unsigned char, uint8, uint8_t",
    np.int16: "short, short int, signed short, signed short int, int16, int16_t",
    np.uint16: "ushort, unsigned short, unsigned short int, uint16, uint16_t",
    np.int32: "int, signed int, int32, int32_t",
    np.uint32: "uint, unsigned int, uint32, uint32_t",
    np.int64: "longlong, long long, long long int, signed long long, signed long long int,"
    " int64, int64_t",
    np.uint64: "ulonglong, unsigned long long, unsigned long long int, uint64, uint64_t",
    np.float32: "float",
    np.float64: "double",
}
TYPES = {name.strip(): np.dtype(t) for t, names in _TYPES.items() for name in names.split(",")}
"""NRRD type names (the spec's table) -> NumPy dtype."""

# World frames of the ``space`` field, as matrices onto LPS.
_SPACES = {
    "right-anterior-superior": RAS_TO_LPS,
    "ras": RAS_TO_LPS,
    "left-anterior-superior": np.diag([1.0, -1.0, 1.0]),
    "las": np.diag([1.0, -1.0, 1.0]),
}
PATIENT_SPACES = ("left-posterior-superior", "lps", *_SPACES)
"""The ``space`` values that name patient directions: volumes with their directions are shown
in LPS (``meta["axes"]``)."""


def _per_axis(header: dict, key: str, n: int) -> list | None:
    """The entries of ``key`` for the last ``n`` axes (leading 1-long axes were dropped)."""
    v = header.get(key)
    if v is None:
        return None
    v = list(v)
    return v[-n:] if len(v) >= n else None


def geometry(header: dict, dims, name: str) -> tuple[np.ndarray | None, tuple, list[str]]:
    """The world step of each index axis (columns, LPS when the header names a patient space;
    ``None`` when the header gives no usable directions), the spacing and notes.

    ``space directions`` gives both when its three vectors are finite and non-zero; else
    ``spacings`` gives the spacing, a negative one flipping its axis. Values that cannot be
    used are repaired by :func:`~._base.repair_spacing`, which says so.
    """
    notes = []
    dirs = _per_axis(header, "space directions", 3)
    if dirs is not None:
        rows = [np.asarray(r, dtype=float).ravel() for r in dirs]
        if all(r.size == 3 for r in rows):
            axes, spacing, notes = usable_axes(np.stack(rows, 1), dims, name, "space directions")
            if axes is None:
                return None, spacing, notes
            frame = _SPACES.get(str(header.get("space", "")).lower(), np.eye(3))
            return frame @ axes, spacing, notes
    sp = _per_axis(header, "spacings", 3)
    if sp is None:
        return None, (1.0, 1.0, 1.0), notes
    return signed_spacing([float(x) for x in sp], dims, name)


def _space_units(header: dict) -> str:
    """The header's ``space units`` when every axis has the same one (``mm``), else ""."""
    found = {str(u).strip() for u in header.get("space units", ()) or ()}
    return found.pop() if len(found) == 1 and "" not in found else ""


def _dtype(header: dict, what: str) -> np.dtype:
    name = str(header.get("type", "")).strip()
    dt = TYPES.get(name)
    if dt is None:
        raise InputError(f"{what}: unsupported type {name!r}")
    endian = str(header.get("endian", "little")).lower()
    if dt.itemsize > 1:
        if endian not in ("little", "big"):
            raise InputError(f"{what}: endian must be little or big, got {endian!r}")
        dt = dt.newbyteorder("<" if endian == "little" else ">")
    return dt


def _data_bytes(header: dict, path: Path, fh, what: str) -> tuple[Path, int]:
    """The data file and the offset where data (or its line skip) starts."""
    data_file = header.get("data file", header.get("datafile"))
    if data_file is None:
        if path.suffix.lower() == ".nhdr":
            raise InputError(f"{what}: a detached header needs a 'data file' field")
        return path, fh.tell()
    name = str(data_file).strip()
    if name.upper().startswith("LIST") or len(name.split()) > 1:
        raise InputError(f"{what}: multi-file data ('data file: {name}') is not supported")
    target = Path(name) if Path(name).is_absolute() else path.parent / name
    if not target.is_file():
        raise InputError(f"{what}: data file {target} not found")
    return target, 0


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a ``.nrrd`` or ``.nhdr`` file as a :class:`Volume`.

    Raises
    ------
    InputError
        Not NRRD, an unsupported type or encoding, dims that do not match the data, corrupt
        compressed data.
    """
    path = Path(path)
    what = f"cannot read NRRD {path}"
    with reading(f"NRRD {path}"), open(path, "rb") as fh:
        header = nrrd.read_header(fh)
        sizes = [int(s) for s in header.get("sizes", [])]
        while len(sizes) > 3 and sizes[0] == 1:  # a leading 1-long axis (e.g. one channel)
            sizes = sizes[1:]
        if len(sizes) != 3:
            raise InputError(f"NRRD {path} has {len(sizes)} dimensions; a volume needs 3")
        dims = check_dims(sizes, what)
        dtype = _dtype(header, what)
        need = int(np.prod(dims)) * dtype.itemsize
        data_path, offset = _data_bytes(header, path, fh, what)
        data, f = _read_data(header, data_path, offset, dtype, dims, need, what, options)
    axes, spacing, notes = geometry(header, dims, path.name)
    shrunk = ""
    if f > 1:  # downsampled while decoding: the same box, larger voxels
        grow, shrunk = announce_shrunk(path.name, dims, data, f, options)
        spacing = tuple(float(x) for x in np.asarray(spacing) * grow)
        axes = None if axes is None else axes * grow[None, :]
    note = ""
    if axes is not None:
        data, spacing, note = to_world_axes(data, axes)
    meta = {"format": "nrrd", "encoding": str(header.get("encoding"))}
    if header.get("space"):
        meta["space"] = str(header["space"])
        if axes is not None and meta["space"].lower() in PATIENT_SPACES:
            meta["axes"] = "LPS"
    unit = _space_units(header)
    if unit:
        meta["units"] = unit
    if note:
        meta["orientation"] = note
    if notes:
        meta["spacing"] = "; ".join(notes)
    if shrunk:
        meta["downsampled"] = shrunk
    return Volume(data, spacing=spacing, name=path.name, meta=meta)


def _read_data(header, data_path, offset, dtype, dims, need, what, options) -> tuple:
    """The data ``[z][y][x]`` and the factor it was downsampled by while decoding."""
    shape = dims[::-1]
    encoding = str(header.get("encoding", "")).lower()
    with open(data_path, "rb") as fh:
        fh.seek(offset)
        for _ in range(int(header.get("line skip", header.get("lineskip", 0)))):
            fh.readline()
        byte_skip = int(header.get("byte skip", header.get("byteskip", 0)))
        if byte_skip < -1:
            raise InputError(f"{what}: byte skip must be -1 or more, got {byte_skip}")
        start = fh.tell()
        size = file_size(data_path)
        if encoding == "raw":
            if byte_skip == -1:
                start = size - need
                check_fits(need, size, what)
            else:
                start += byte_skip
                exact_size(need, max(0, size - start), what)
            data = np.memmap(data_path, dtype=dtype, mode="r", offset=start, shape=shape)
            return native(data), 1
        if encoding in ("gzip", "gz", "bzip2", "bz2"):
            if byte_skip == -1:
                raise InputError(f"{what}: byte skip -1 with {encoding} data is not supported")
            check_fits(need + byte_skip, size - start, what, compressed=True)
            method = "gzip" if encoding.startswith("gz") else "bzip2"
            return decode_stream(fh, method, dtype, dims, byte_skip, options, what)
        if encoding in ("ascii", "text", "txt"):  # parsed a chunk at a time, into the budget
            n = need // dtype.itemsize
            check_text(n, size - start, what)
            pieces = text_values(fh, dtype, n, what, exact=True)
            return fill(pieces, dtype.newbyteorder("="), dims, options, what, name="ASCII data")
        if encoding == "hex":
            raw = bytes.fromhex("".join(fh.read().decode("ascii").split()))
            exact_size(need, len(raw), what)
            return native(np.frombuffer(raw, dtype=dtype).reshape(shape)), 1
        raise InputError(f"{what}: unsupported encoding {encoding!r}")


def _sniff(head: bytes) -> bool:
    return head.startswith(b"NRRD000")


FORMAT = Format(
    name="nrrd",
    description="NRRD, attached or detached header (raw, gzip, bzip2, ascii, hex)",
    extensions=(".nrrd", ".nhdr"),
    sniff=_sniff,
    read=read,
)
