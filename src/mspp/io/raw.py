"""Raw volume reader: headerless voxels whose layout comes from options or a JSON sidecar.

The layout is ``dims`` (x, y, z; x fastest), ``dtype``, ``endian``, ``header_bytes`` and
``spacing``: given on the command line (``--dims 256,256,128 --dtype uint16 ...``), or in a
sidecar next to the file, ``NAME.json`` or ``NAME.raw.json`` for ``NAME.raw``::

    {"dims": [256, 256, 128], "dtype": "uint16", "endian": "little",
     "header_bytes": 0, "spacing": [0.5, 0.5, 1.2]}

Options given override the sidecar's. The data is memory-mapped (``np.memmap``), never read
into Python objects, and the file must hold exactly ``header_bytes + nx * ny * nz * itemsize``
bytes.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import DTYPES, Format, ReadOptions, check_dims, file_size, read_json

EXTENSIONS = (".raw", ".bin", ".dat")


def sidecar_path(path: Path) -> Path | None:
    """The JSON sidecar of ``path`` if there is one (``NAME.raw.json``, then ``NAME.json``)."""
    for candidate in (path.with_name(path.name + ".json"), path.with_suffix(".json")):
        if candidate.is_file() and candidate != path:
            return candidate
    return None


def _from_sidecar(path: Path) -> ReadOptions:
    d = read_json(path, "raw sidecar")
    if not isinstance(d, dict):
        raise InputError(f"raw sidecar {path} must hold a JSON object")
    unknown = set(d) - {"dims", "dtype", "endian", "header_bytes", "spacing"}
    if unknown:
        raise InputError(f"raw sidecar {path}: unknown keys {', '.join(sorted(unknown))}")

    def triple(key, kind):
        v = d.get(key)
        if v is None:
            return None
        if not isinstance(v, list) or len(v) != 3:
            raise InputError(f"raw sidecar {path}: {key} must be a list of 3 numbers")
        try:
            return tuple(kind(x) for x in v)
        except (TypeError, ValueError):
            raise InputError(f"raw sidecar {path}: {key} must be a list of 3 numbers") from None

    hb = d.get("header_bytes")
    if hb is not None and (isinstance(hb, bool) or not isinstance(hb, int)):
        raise InputError(f"raw sidecar {path}: header_bytes must be an integer")
    return ReadOptions(
        dims=triple("dims", int),
        dtype=d.get("dtype"),
        endian=d.get("endian"),
        header_bytes=hb,
        spacing=triple("spacing", float),
    )


def layout(path: Path, options: ReadOptions | None) -> ReadOptions:
    """The options with the sidecar's values filled in where none were given."""
    options = options or ReadOptions()
    car = sidecar_path(path)
    if car is None:
        return options
    side = _from_sidecar(car)
    given = {k: v for k, v in vars(options).items() if v is not None}
    return replace(side, **given)


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Memory-map a raw file as a :class:`Volume`.

    Raises
    ------
    InputError
        No dims (neither options nor sidecar), an unknown dtype, or a file size that does not
        match ``header_bytes + voxels * itemsize``.
    """
    path = Path(path)
    opt = layout(path, options)
    what = f"cannot read raw file {path}"
    if opt.dims is None:
        raise InputError(
            f"raw file {path} needs its layout: --dims X,Y,Z --dtype TYPE"
            f" (or a sidecar {path.name}.json)"
        )
    dims = check_dims(opt.dims, what)
    name = opt.dtype or "uint8"
    if name not in DTYPES:
        raise InputError(f"{what}: dtype must be one of {', '.join(DTYPES)}, got {name!r}")
    endian = opt.endian or "little"
    if endian not in ("little", "big"):
        raise InputError(f"{what}: endian must be little or big, got {endian!r}")
    dt = np.dtype(DTYPES[name]).newbyteorder("<" if endian == "little" else ">")
    header = opt.header_bytes or 0
    if header < 0:
        raise InputError(f"{what}: header bytes must not be negative, got {header}")
    need = int(np.prod(dims)) * dt.itemsize
    have = file_size(path) - header
    if need != have:
        nx, ny, nz = dims
        raise InputError(
            f"{what}: dims {nx} x {ny} x {nz} of {name} need {need} bytes after the"
            f" {header}-byte header, the file has {max(have, 0)}"
        )
    data = np.memmap(path, dtype=dt, mode="r", offset=header, shape=dims[::-1])
    meta = {"format": "raw", "layout": f"{name}, {endian} endian, {header}-byte header"}
    return Volume(data, spacing=opt.spacing or (1.0, 1.0, 1.0), name=path.name, meta=meta)


FORMAT = Format(
    name="raw",
    description="raw voxels with --dims/--dtype/--endian/--header-bytes or a JSON sidecar",
    extensions=EXTENSIONS,
    sniff=lambda head: False,  # no magic: chosen by extension, options or sidecar
    read=read,
)
