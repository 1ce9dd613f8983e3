"""Multiscale pyramids: ``mspp pyramid INPUT`` writes an OME-Zarr multiscale store of block
averages beside the data, and the viewer draws its interaction frames from a coarse level of
one (README *Multiscale preview*).

Level ``k`` is the block mean of the full-resolution volume over ``2**k`` voxels a side
(:func:`mspp.resample.downsample`: the last block along an axis averages the voxels it has,
integers rounded to the nearest, NaN left out), each computed from level 0, not from the level
before (means of rounded means would drift). The store is OME-Zarr 0.4 on zarr v2: axes z, y,
x of type space, each level's ``scale`` the spacing that keeps the physical box
(:func:`mspp.resample.shrunk`). It is written into a temporary folder beside the target and
renamed when complete, so an error leaves nothing behind.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .errors import InputError
from .scene import Volume

__all__ = [
    "PREVIEW_MAX",
    "PYRAMID_SUFFIX",
    "cached_pyramid",
    "level_dims",
    "preview_level",
    "write_pyramid",
]

PYRAMID_SUFFIX = ".pyramid.zarr"
"""``mspp pyramid engine.nrrd`` writes ``engine.nrrd.pyramid.zarr`` beside it."""

COARSEST = 64
"""Levels are added until the largest axis has at most this many voxels."""

PREVIEW_MAX = 256
"""The viewer's interaction frames use the finest coarser level whose largest axis has at most
this many voxels (else the coarsest): a few million voxels, a fraction of a full frame's time."""

CHUNK = 64
"""Chunk side of the written arrays."""


def default_output(source: str) -> Path:
    """Where ``mspp pyramid`` writes for ``source`` (a file or store; not a URL)."""
    return Path(str(source).rstrip("/") + PYRAMID_SUFFIX)


def cached_pyramid(source: str) -> Path | None:
    """The pyramid ``mspp pyramid`` cached beside ``source``, if there is one."""
    from .io.zarrstore import is_url

    if is_url(source):
        return None
    path = default_output(source)
    return path if path.is_dir() else None


def level_count(dims, levels: int | None = None) -> int:
    """Levels of a pyramid of a ``dims`` volume: ``levels``, else until the largest axis has
    at most :data:`COARSEST` voxels (one at least)."""
    if levels is not None:
        if levels < 1:
            raise InputError(f"a pyramid needs at least one level, got {levels}")
        return levels
    n = 1
    while -(-max(dims) // 2 ** (n - 1)) > COARSEST:
        n += 1
    return n


def write_pyramid(volume: Volume, out: Path, levels: int | None = None) -> list[tuple]:
    """Write ``volume`` and its block averages as an OME-Zarr multiscale store at ``out``
    (replacing one there); returns each level's dims ``(nx, ny, nz)``."""
    try:
        import zarr
    except ImportError:
        raise InputError("mspp pyramid needs the zarr package: pip install 'mspp[zarr]'") from None
    from .resample import downsample

    out = Path(out)
    n = level_count(volume.dims, levels)
    if 2 ** (n - 1) > max(volume.dims):
        raise InputError(
            f"{n} levels halve a {' x '.join(map(str, volume.dims))} volume below one voxel"
        )
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output folder does not exist: {parent}")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=2)
        datasets, dims = [], []
        for k in range(n):
            f = 2**k
            level = volume if f == 1 else downsample(volume, (f, f, f))
            data = level.data
            shape = tuple(int(s) for s in data.shape)
            chunks = tuple(min(CHUNK, s) for s in shape)
            arr = group.create_array(  # every chunk stored: mspp refuses missing ones
                str(k),
                shape=shape,
                chunks=chunks,
                dtype=data.dtype,
                config={"write_empty_chunks": True},
            )
            step = chunks[0]
            for z0 in range(0, shape[0], step):  # whole chunks at a time
                arr[z0 : z0 + step] = np.asarray(data[z0 : z0 + step])
            sx, sy, sz = level.spacing
            datasets.append(
                {
                    "path": str(k),
                    "coordinateTransformations": [{"type": "scale", "scale": [sz, sy, sx]}],
                }
            )
            dims.append(level.dims)
        unit = volume.meta.get("units")
        axes = [
            {"name": a, "type": "space", **({"unit": unit} if isinstance(unit, str) else {})}
            for a in "zyx"
        ]
        group.attrs["multiscales"] = [
            {
                "version": "0.4",
                "name": volume.name,
                "axes": axes,
                "datasets": datasets,
                "type": "mean",
                "metadata": {"method": "mspp.resample.downsample", "of": "level 0"},
            }
        ]
        if out.is_dir():
            shutil.rmtree(out)
        elif out.exists():
            raise InputError(f"{out} exists and is not a folder")
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dims


def level_dims(source: str) -> list[tuple[int, int, int]]:
    """The dims ``(nx, ny, nz)`` of each level of an OME-Zarr store (one entry for a plain
    array), read from the metadata only."""
    from .io import zarrstore

    node = zarrstore._open(str(source))
    if hasattr(node, "shape"):
        return [tuple(int(s) for s in node.shape[-3:][::-1])]
    mss = zarrstore._multiscales(node.attrs.asdict())
    if not isinstance(mss, list) or not mss or not isinstance(mss[0], dict):
        return []
    out = []
    for ds in mss[0].get("datasets") or []:
        path = ds.get("path") if isinstance(ds, dict) else None
        arr = node.get(path) if isinstance(path, str) else None
        if arr is None or not hasattr(arr, "shape"):
            raise InputError(f"OME-Zarr {source}: a multiscales level's array is not in the store")
        out.append(tuple(int(s) for s in arr.shape[-3:][::-1]))
    return out


def preview_source(source: str, level: int | None = None) -> tuple[str, int] | None:
    """Where the viewer's interaction frames of ``source`` (read at ``level``) come from:
    ``(store, level)`` of a coarser OME-Zarr level of ``source`` itself, or of the pyramid
    cached beside it (:func:`cached_pyramid`, whose level 0 is ``source``); None without."""
    from .io.zarrstore import is_store, is_url

    if is_url(source) or is_store(Path(source)):
        k = preview_level(level_dims(source), level or 0)
        if k is not None:
            return source, k
    cached = cached_pyramid(source)
    if cached is not None and level is None:
        k = preview_level(level_dims(str(cached)), 0)
        if k is not None:
            return str(cached), k
    return None


def load_preview(args) -> Volume | None:
    """The viewer's coarse level for ``mspp view`` / ``serve`` arguments (one input), read
    whole (it is small), or None where there is no pyramid."""
    from .io import load

    source = str(args.input[0])
    found = preview_source(source, getattr(args, "level", None))
    if found is None:
        return None
    store, k = found
    return load(store, level=k, missing_chunks=getattr(args, "missing_chunks", "error"))


def preview_level(dims: list[tuple[int, int, int]], full: int = 0) -> int | None:
    """The level the viewer's interaction frames draw from, coarser than ``full``: the finest
    whose largest axis has at most :data:`PREVIEW_MAX` voxels, else the coarsest; None when
    there is no coarser level."""
    coarser = [k for k in range(full + 1, len(dims))]
    if not coarser:
        return None
    return next((k for k in coarser if max(dims[k]) <= PREVIEW_MAX), coarser[-1])
