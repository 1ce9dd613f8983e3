"""TIFF reader (tifffile): one multi-page stack (``.tif`` / ``.tiff``, pages are z), or a folder
of 2-D slices sorted by the numbers in their names. Spacing comes from ImageJ metadata
(``spacing`` for z, the resolution tags for x and y) where the file has it.

Uncompressed contiguous stacks are memory-mapped; compressed pages and slice files are decoded
one at a time into the result, downsampled while they are read when the volume exceeds the
memory budget, so a stack of small compressed pages never needs more than the volume shown.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ..resample import Shrinker
from ._base import (
    MAX_RATIO,
    Format,
    ReadOptions,
    announce_shrunk,
    check_dims,
    check_part,
    file_size,
    library_log,
    native,
    reading,
    repair_spacing,
    shrink_factor,
)

EXTENSIONS = (".tif", ".tiff")


def _natural(path: Path) -> list:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.name)]


def _check_size(tf, need: int, path: Path, what: str) -> None:
    compressed = any(p.compression != 1 for p in tf.pages[:1])
    limit = file_size(path) * (MAX_RATIO if compressed else 1)
    if need > limit:
        raise InputError(f"{what}: the pages claim {need} bytes but the file holds {limit}")


def _check_segments(page, size: int, where: str, what: str) -> None:
    """Refuse a page whose strips or tiles lie beyond the end of the file: tifffile would
    first allocate the bytes their counts claim."""
    for offset, count in zip(page.dataoffsets, page.databytecounts, strict=False):
        if offset < 0 or count < 0 or offset + count > size:
            raise InputError(
                f"{what}: {where} has data at bytes {offset}..{offset + count}, beyond the"
                f" {size}-byte file"
            )


def _xy_spacing(page, imagej_unit: bool = False) -> tuple[float, float]:
    """The pixel size from the resolution tags: 1 without a unit (it says nothing about the
    voxel's shape) or without the tag, NaN for a tag that gives no size (0, 0/0)."""
    unit = page.tags.get("ResolutionUnit")
    if not (imagej_unit or (unit is not None and unit.value != 1)):
        return 1.0, 1.0
    out = []
    for tag in ("XResolution", "YResolution"):
        t = page.tags.get(tag)
        if t is None:
            out.append(1.0)
            continue
        try:
            num, den = (float(x) for x in t.value)
        except (TypeError, ValueError):
            num, den = math.nan, 1.0
        res = num / den if den else math.nan
        out.append(1.0 / res if res > 0 else math.nan)
    return out[0], out[1]


def _stack(path: Path, what: str, options) -> tuple[np.ndarray, tuple, int, tuple]:
    """The pages ``[z][y][x]``, the spacing, the factor they were shrunk by while read and
    the dims in the file: uncompressed contiguous pages are memory-mapped, others decoded one
    page at a time."""
    import tifffile

    with tifffile.TiffFile(path) as tf:
        series = tf.series[0]
        shape = tuple(int(s) for s in series.shape)
        if series.dtype is None or np.dtype(series.dtype).kind not in "uif":
            raise InputError(f"{what}: pixel type {series.dtype} is not a scalar number")
        if len(shape) == 4 and shape[-1] in (3, 4):
            raise InputError(f"{what}: colour (RGB) pages; a volume needs one channel")
        while len(shape) > 3 and shape[0] == 1:
            shape = shape[1:]
        if len(shape) == 2:  # one page: a 1-voxel-thin volume
            shape = (1, *shape)
        if len(shape) != 3:
            raise InputError(f"{what}: pages of shape {series.shape}; a volume needs 3-D")
        dims = check_dims(shape[::-1], what)
        dtype = np.dtype(series.dtype)
        _check_size(tf, int(np.prod(shape)) * dtype.itemsize, path, what)
        data, f = _pages(tf, series, path, dims, dtype, options, what)
        ij = tf.imagej_metadata or {}
        sx, sy = _xy_spacing(tf.pages[0], imagej_unit=bool(ij.get("unit")))
        sz = ij.get("spacing", 1.0)
        if isinstance(sz, bool) or not isinstance(sz, (int, float)):
            sz = math.nan
    return data, (sx, sy, float(sz)), f, dims


def _pages(tf, series, path: Path, dims, dtype, options, what) -> tuple[np.ndarray, int]:
    nx, ny, nz = dims
    offset = series.dataoffset  # uncompressed and contiguous: map it
    if offset is not None:
        stored = np.dtype(tf.byteorder + dtype.char)
        return native(np.memmap(path, dtype=stored, mode="r", offset=offset, shape=dims[::-1])), 1
    pages = series.pages
    if len(pages) != nz:
        raise InputError(f"{what}: {len(pages)} pages for {nz} planes of {nx} x {ny}")
    check_part(nx * ny * dtype.itemsize, options, what, f"a page of {nx} x {ny} {dtype}")
    f = shrink_factor(dims, dtype, options)
    sink = Shrinker(dims, dtype, (f, f, f))
    size = file_size(path)
    for i, page in enumerate(pages):
        if page is not None:
            _check_segments(page, size, f"page {i}", what)
        plane = None if page is None else page.asarray()
        if plane is None or plane.size != nx * ny:
            raise InputError(f"{what}: page {i} does not hold {nx} x {ny} pixels")
        sink.feed(native(plane.reshape(-1)).astype(dtype.newbyteorder("="), copy=False))
    return sink.out, f


def _folder(folder: Path, files: list[Path], what: str, options) -> tuple:
    """As :func:`_stack`, for a folder of one slice a file."""
    import tifffile

    files = sorted(files, key=_natural)
    sink = first = None
    spacing = (1.0, 1.0)
    f = 1
    for name in files:
        with tifffile.TiffFile(name) as tf:
            page = tf.pages[0]
            shape, dtype = tuple(int(s) for s in page.shape), np.dtype(page.dtype)
            if len(shape) != 2:
                raise InputError(f"{what}: {name.name} is not a 2-D grey slice (shape {shape})")
            if first is None:
                first = (shape, dtype)
                dims = check_dims((shape[1], shape[0], len(files)), what)
                check_part(math.prod(shape) * dtype.itemsize, options, what, f"{name.name}")
                f = shrink_factor(dims, dtype, options)
                sink = Shrinker(dims, dtype, (f, f, f))
                spacing = _xy_spacing(page)
            elif (shape, dtype) != first:
                raise InputError(
                    f"{what}: {name.name} is {shape[1]} x {shape[0]} {dtype}, the first slice"
                    f" {first[0][1]} x {first[0][0]} {first[1]}"
                )
            _check_size(tf, int(np.prod(shape)) * dtype.itemsize, name, what)
            _check_segments(page, file_size(name), name.name, what)
            sink.feed(native(page.asarray()).reshape(-1))
    return sink.out, (*spacing, 1.0), f, dims


def tiff_files(folder: Path) -> list[Path]:
    """The TIFF files directly in ``folder`` (by extension)."""
    return [
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in EXTENSIONS and not p.name.startswith(".")
    ]


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a TIFF stack, or a folder of 2-D TIFF slices, as a :class:`Volume`; downsampled
    while it is read when it exceeds the memory budget of ``options``."""
    path = Path(path)
    with reading(f"TIFF {path}"), library_log("tifffile", f"{path.name}: tifffile"):
        if path.is_dir():
            what = f"cannot read TIFF slices in {path}"
            files = tiff_files(path)
            if not files:
                raise InputError(f"{what}: no .tif/.tiff files")
            data, spacing, f, dims = _folder(path, files, what, options)
            meta = {"format": "tiff", "layout": f"{len(files)} slice files"}
        else:
            what = f"cannot read TIFF {path}"
            data, spacing, f, dims = _stack(path, what, options)
            meta = {"format": "tiff", "layout": "multi-page stack"}
    spacing, note = repair_spacing(spacing, dims, path.name)  # a zero or NaN size, said
    if note:
        meta["spacing"] = note
    if f > 1:  # the same box, larger voxels
        grow, meta["downsampled"] = announce_shrunk(path.name, dims, data, f, options)
        spacing = tuple(float(x) for x in np.asarray(spacing) * grow)
    return Volume(data, spacing=spacing, name=path.name, meta=meta)


FORMAT = Format(
    name="tiff",
    description="TIFF: a multi-page stack or a folder of 2-D slices (tifffile)",
    extensions=EXTENSIONS,
    sniff=lambda head: head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"),
    read=read,
    folder=True,
)
