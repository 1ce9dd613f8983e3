"""TIFF reader (tifffile): one multi-page stack (``.tif`` / ``.tiff``, pages are z), or a folder
of 2-D slices sorted by the numbers in their names. Spacing comes from ImageJ metadata
(``spacing`` for z, the resolution tags for x and y) where the file has it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import MAX_RATIO, Format, ReadOptions, check_dims, file_size, reading

EXTENSIONS = (".tif", ".tiff")


def _natural(path: Path) -> list:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.name)]


def _check_size(tf, need: int, path: Path, what: str) -> None:
    compressed = any(p.compression != 1 for p in tf.pages[:1])
    limit = file_size(path) * (MAX_RATIO if compressed else 1)
    if need > limit:
        raise InputError(f"{what}: the pages claim {need} bytes but the file holds {limit}")


def _xy_spacing(page, imagej_unit: bool = False) -> tuple[float, float]:
    out = []
    for tag in ("XResolution", "YResolution"):
        t = page.tags.get(tag)
        res = 0.0
        if t is not None:
            num, den = t.value
            res = num / den if den else 0.0
        out.append(1.0 / res if res > 0 else 1.0)
    unit = page.tags.get("ResolutionUnit")
    has_unit = imagej_unit or (unit is not None and unit.value != 1)
    if not has_unit or not all(np.isfinite(out)):
        return 1.0, 1.0  # resolution without a unit says nothing about the voxel's shape
    return out[0], out[1]


def _stack(path: Path, what: str) -> tuple[np.ndarray, tuple[float, float, float]]:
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
        check_dims(shape[::-1], what)
        _check_size(tf, int(np.prod(shape)) * np.dtype(series.dtype).itemsize, path, what)
        data = series.asarray().reshape(shape)
        ij = tf.imagej_metadata or {}
        sx, sy = _xy_spacing(tf.pages[0], imagej_unit=bool(ij.get("unit")))
        sz = 1.0
        if isinstance(ij.get("spacing"), (int, float)) and ij["spacing"] > 0:
            sz = float(ij["spacing"])
    return data, (sx, sy, sz)


def _folder(folder: Path, files: list[Path], what: str) -> tuple[np.ndarray, tuple]:
    import tifffile

    files = sorted(files, key=_natural)
    first = None
    spacing = (1.0, 1.0)
    planes = []
    for f in files:
        with tifffile.TiffFile(f) as tf:
            page = tf.pages[0]
            shape, dtype = tuple(int(s) for s in page.shape), np.dtype(page.dtype)
            if len(shape) != 2:
                raise InputError(f"{what}: {f.name} is not a 2-D grey slice (shape {shape})")
            if first is None:
                first = (shape, dtype)
                check_dims((shape[1], shape[0], len(files)), what)
            elif (shape, dtype) != first:
                raise InputError(
                    f"{what}: {f.name} is {shape[1]} x {shape[0]} {dtype}, the first slice"
                    f" {first[0][1]} x {first[0][0]} {first[1]}"
                )
            _check_size(tf, int(np.prod(shape)) * dtype.itemsize, f, what)
            if not planes:
                spacing = _xy_spacing(page)
            planes.append(page.asarray())
    return np.stack(planes), (*spacing, 1.0)


def tiff_files(folder: Path) -> list[Path]:
    """The TIFF files directly in ``folder`` (by extension)."""
    return [
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in EXTENSIONS and not p.name.startswith(".")
    ]


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a TIFF stack, or a folder of 2-D TIFF slices, as a :class:`Volume`."""
    path = Path(path)
    with reading(f"TIFF {path}"):
        if path.is_dir():
            what = f"cannot read TIFF slices in {path}"
            files = tiff_files(path)
            if not files:
                raise InputError(f"{what}: no .tif/.tiff files")
            data, spacing = _folder(path, files, what)
            meta = {"format": "tiff", "layout": f"{len(files)} slice files"}
        else:
            what = f"cannot read TIFF {path}"
            data, spacing = _stack(path, what)
            meta = {"format": "tiff", "layout": "multi-page stack"}
    return Volume(data, spacing=spacing, name=path.name, meta=meta)


FORMAT = Format(
    name="tiff",
    description="TIFF: a multi-page stack or a folder of 2-D slices (tifffile)",
    extensions=EXTENSIONS,
    sniff=lambda head: head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"),
    read=read,
    folder=True,
)
