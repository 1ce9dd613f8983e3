"""Reading volumes: one reader module per format and :func:`load`, which picks one.

Readers return a :class:`~mspp.scene.Volume` with data ``[z][y][x]`` and spacing ``(sx, sy, sz)``
and raise :class:`~mspp.errors.InputError` for anything they cannot read. :func:`load` chooses
the reader by content first (magic bytes: NRRD, NumPy, NIfTI, TIFF, DICOM, VTK, SLC), then by
extension; raw files have no magic and are chosen by extension, layout options or a sidecar.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ..errors import InputError
from ..scene import Volume
from . import dicom, nifti, npy, nrrd, raw, slc, tiff, vti, vtk_legacy, zarrstore
from ._base import DTYPES, SNIFF_BYTES, Format, ReadOptions, check_regular

FORMATS: dict[str, Format] = {
    f.name: f
    for f in (
        nrrd.FORMAT,
        nifti.FORMAT,
        dicom.FORMAT,
        tiff.FORMAT,
        raw.FORMAT,
        npy.FORMAT,
        vti.FORMAT,
        vtk_legacy.FORMAT,
        slc.FORMAT,
        zarrstore.FORMAT,
    )
}
"""Every format by name, in the order the README lists them."""

READERS: dict[str, Callable[..., Volume]] = {
    ext: f.read for f in FORMATS.values() for ext in f.extensions
}
"""Readers by file extension (lower case): ``READERS[ext](path, options=None)``."""


def _head(path: Path) -> bytes:
    try:
        with open(path, "rb") as fh:
            head = fh.read(SNIFF_BYTES)
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    if head[:2] == b"\x1f\x8b":  # gzip: look inside (NIfTI .nii.gz)
        try:
            return zlib.decompressobj(zlib.MAX_WBITS | 16).decompress(head, SNIFF_BYTES)
        except zlib.error:
            return b""
    return head


def _by_extension(path: Path) -> Format | None:
    name = path.name.lower()
    best = None
    for f in FORMATS.values():
        for ext in f.extensions:
            if name.endswith(ext) and (best is None or len(ext) > len(best[0])):
                best = (ext, f)
    return best[1] if best else None


def detect(path: str | Path, options: ReadOptions | None = None) -> Format:
    """The format of ``path``: by content, then extension, then raw layout options.

    Raises
    ------
    InputError
        A missing path, a folder with no volume, or a file no reader recognises.
    """
    path = Path(path)
    check_regular(path, "input", folder=True)
    if path.is_dir():
        if zarrstore.is_store(path):
            return FORMATS["zarr"]
        if dicom.dicom_files(path):
            return FORMATS["dicom"]
        if tiff.tiff_files(path):
            return FORMATS["tiff"]
        raise InputError(
            f"no volume found in directory {path}: expected a zarr store, DICOM slices or 2-D"
            " TIFF slices"
        )
    if options is not None and options.has_layout:
        return FORMATS["raw"]
    head = _head(path)
    for f in FORMATS.values():
        if head and f.sniff(head):
            return f
    by_ext = _by_extension(path)
    if by_ext is not None:
        return by_ext
    if raw.sidecar_path(path) is not None:
        return FORMATS["raw"]
    exts = ", ".join(ext for f in FORMATS.values() for ext in f.extensions)
    raise InputError(
        f"unknown volume format {path.suffix or '(no extension)'!r} for {path};"
        f" supported: {exts}, DICOM or TIFF folders, raw with --dims"
    )


def load(
    path: str | Path,
    options: ReadOptions | None = None,
    *,
    format: str | None = None,
    max_size: int | None = None,
    max_bytes: int | None = None,
    level: int | None = None,
    missing_chunks: str = "error",
    lazy: bool = False,
) -> Volume:
    """Read a volume file or folder.

    Parameters
    ----------
    path : str or pathlib.Path
        A file of any format in :data:`FORMATS`, a folder of DICOM or TIFF slices, a zarr
        store (folder) or a URL of one (``file://``, ``http(s)://``... through fsspec).
    options : ReadOptions, optional
        Raw layout (dims, dtype, endian, header bytes) and a spacing that overrides the file's.
    format : str, optional
        A name in :data:`FORMATS`, to skip detection.
    max_size, max_bytes : int, optional
        Downsample (announced with a :class:`~mspp.errors.MsppWarning`) until every axis has at
        most ``max_size`` voxels and the GPU texture at most ``max_bytes`` bytes.
    level : int, optional
        OME-Zarr: the multiscales level (default 0, full resolution).
    missing_chunks : {"error", "fill"}
        Zarr: refuse a store lacking chunks, or read them as its fill value.
    lazy : bool
        Zarr: read only the metadata; the Volume holds a :class:`~mspp.lazy.LazyArray` whose
        bricks the renderer reads from the chunks under them when a frame needs them (no
        downsampling to ``max_bytes``: the renderer streams bricks within its budget). A file
        whose voxels the reader maps in place (uncompressed NRRD, NIfTI, NPY, raw, TIFF) is
        read the same way, in blocks of :data:`LAZY_CHUNK` voxels; any other is refused.

    Returns
    -------
    Volume
        ``meta["format"]`` names the reader.

    Raises
    ------
    InputError
        Missing file, unknown format, or data that cannot be read.
    """
    if missing_chunks not in ("error", "fill"):
        raise InputError(f"missing_chunks must be 'error' or 'fill', got {missing_chunks!r}")
    options = replace(
        options or ReadOptions(),
        max_size=max_size,
        max_bytes=max_bytes,
        level=level,
        missing_chunks=missing_chunks,
        lazy=bool(lazy),
    )
    if zarrstore.is_url(path):
        if format not in (None, "zarr"):
            raise InputError(f"a URL is read as a zarr store, not {format}: {path}")
        return _finish(zarrstore.read(str(path), options), zarrstore.FORMAT, options)
    path = Path(path)
    if format is not None:
        if format not in FORMATS:
            raise InputError(f"unknown format {format!r}; choose one of {', '.join(FORMATS)}")
        check_regular(path, "input", folder=True)
        fmt = FORMATS[format]
    else:
        fmt = detect(path, options)
    if path.is_dir() and not fmt.folder:
        raise InputError(f"input is a directory, not a {fmt.name} file: {path}")
    if level is not None and fmt.name != "zarr":
        raise InputError(f"level is for OME-Zarr stores, not {fmt.name}: {path}")
    if lazy and fmt.name != "zarr":
        return _finish(_read_in_place(path, fmt, options), fmt, options)
    return _finish(fmt.read(path, options), fmt, options)


LAZY_CHUNK = 64
"""The chunk side (voxels) a lazily read file is read by: a brick's reads touch the pages of
these blocks only."""


def _read_in_place(path: Path, fmt: Format, options: ReadOptions) -> Volume:
    """``lazy=True`` for a file: its voxels memory-mapped where the reader maps them (raw NRRD,
    uncompressed NIfTI, NPY, raw, TIFF, legacy VTK: the data read in place), as a lazy volume
    whose bricks are read from the file where they lie, when drawn."""
    import warnings

    from ..lazy import LazyArray

    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        volume = fmt.read(path, options)
    if not _file_backed(volume.data):
        raise InputError(
            f"lazy reading is for zarr stores and files whose voxels can be read in place"
            f" (uncompressed NRRD, NIfTI, NPY, raw, TIFF); this {fmt.name} file is not: {path};"
            f" leave out --lazy, or write it as an OME-Zarr store (mspp pyramid {path})"
        )
    for w in said:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    data = LazyArray(volume.data, chunks=(LAZY_CHUNK,) * 3, label=volume.name)
    meta = {**volume.meta, "read": "lazily: each brick from the file where it lies, when drawn"}
    return replace(volume, data=data, meta=meta)


def _file_backed(array) -> bool:
    """Whether ``array`` is (a view of) a memory-mapped file."""
    import mmap

    import numpy as np

    seen = 0
    while array is not None and seen < 16:
        if isinstance(array, np.memmap | mmap.mmap):
            return True
        array, seen = getattr(array, "base", None), seen + 1
    return False


def _finish(volume: Volume, fmt: Format, options: ReadOptions) -> Volume:
    from ..resample import LOAD_REASON, fit

    max_size, max_bytes = options.max_size, options.max_bytes
    if options.spacing is not None and fmt.name != "raw":
        meta = {**volume.meta, "spacing": f"given (the file says {_fmt(volume.spacing)})"}
        volume = replace(volume, spacing=tuple(options.spacing), meta=meta)
    if options.lazy:  # its bricks stream through the renderer's pool within the budget
        max_bytes = None
    if max_size is not None or max_bytes is not None:
        volume = fit(volume, max_size, max_bytes, reason=LOAD_REASON)
    return volume


def finish_step(volume: Volume, format_name: str, options: ReadOptions) -> Volume:
    """A time series' step as :func:`load` finishes a volume (the spacing given, the
    announced downsampling); ``options`` holds load's keywords (:mod:`mspp.series`)."""
    return _finish(volume, FORMATS[format_name], options)


def _fmt(v) -> str:
    return ", ".join(f"{x:g}" for x in v)


__all__ = [
    "DTYPES",
    "FORMATS",
    "READERS",
    "Format",
    "ReadOptions",
    "detect",
    "finish_step",
    "load",
]
