"""NIfTI-1/2 reader: ``.nii`` (memory-mapped), ``.nii.gz``, and ``.hdr`` + ``.img`` pairs;
orientation and voxel size from the header's affine, ``scl_slope`` / ``scl_inter`` applied.

nibabel parses the header (and its affine). The voxels are read here, as the NRRD reader reads
them: the size the header declares is checked against the file first, and compressed or
rescaled data is streamed into the result (:func:`~._base.decode_stream`), downsampled while it
is read when it exceeds the memory budget, so that no file makes mspp hold more than the volume
it shows.

NIfTI world coordinates are RAS; mspp shows patient volumes in LPS (:mod:`._orient`), so the
axes are flipped and transposed onto L, P, S. A 4-D file is a time series: :func:`read` gives
its first volume, :func:`read_step` any one of them (``mspp.load_series``), :func:`time_steps`
their count and the time between them (``pixdim[4]`` in the header's time unit).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import (
    Format,
    ReadOptions,
    announce_shrunk,
    check_dims,
    check_fits,
    decode_stream,
    file_size,
    library_log,
    native,
    reading,
    shrink_factor,
)
from ._orient import RAS_TO_LPS, to_world_axes, usable_axes

_MAGIC = {b"\x1f\x8b": "gzip", b"BZh": "bzip2", b"\x28\xb5\x2f\xfd": "zstd"}


def _compression(path: Path) -> str:
    with open(path, "rb") as fh:
        head = fh.read(4)
    return next((m for k, m in _MAGIC.items() if head.startswith(k)), "raw")


def scaled_dtype(dtype: np.dtype) -> np.dtype:
    """The type of ``raw * scl_slope + scl_inter``: float32 for 8- and 16-bit voxels and
    float32 ones (it holds their products with the header's float32 factors as well as the GPU
    texture does), float64 for wider ones."""
    narrow = dtype.itemsize <= 2 or dtype == np.float32
    return np.dtype(np.float32 if narrow else np.float64)


_TIME_UNITS = {
    "sec": "s",
    "msec": "ms",
    "usec": "\u00b5s",
    "hz": "Hz",
    "ppm": "ppm",
    "rads": "rad/s",
}


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a NIfTI file as a :class:`Volume` in LPS axis order (a 4-D file: its first
    volume)."""
    return read_step(path, 0, options)


def open_header(path: Path) -> dict:
    """The file's header, once (what :func:`time_steps` and :func:`read_step` take, so that a
    series reads it, and nibabel repairs and reports it, once)."""
    return _header(Path(path))


def time_steps(path: Path, header: dict | None = None) -> tuple[int, float | None, str | None]:
    """``(count, step, unit)``: the volumes of a 4-D file (1 for a 3-D one) and the time
    between them from ``pixdim[4]`` (None where the header gives none)."""
    h = _header(Path(path)) if header is None else header
    zooms = h["img"].header.get_zooms()
    step = float(zooms[3]) if len(zooms) > 3 and np.isfinite(zooms[3]) and zooms[3] > 0 else None
    unit = h["img"].header.get_xyzt_units()[1]
    return h["extra"], step, _TIME_UNITS.get(unit) if step is not None else None


def _header(path: Path) -> dict:
    """What every volume of the file shares: the header, its affine and where the voxels are."""
    import nibabel as nib

    what = f"cannot read NIfTI {path}"
    with reading(f"NIfTI {path}"):
        # nibabel's header checks divide by the zooms a crafted header may make 0 or NaN
        with (
            library_log("nibabel.global", f"{path.name}: header repaired"),
            np.errstate(all="ignore"),
        ):
            img = nib.load(str(path))
            affine = np.asarray(img.affine, dtype=np.float64)
        if not isinstance(img, (nib.Nifti1Image, nib.Nifti2Image, nib.Nifti1Pair)):
            raise InputError(f"{what}: {type(img).__name__} is not a NIfTI image")
        shape = tuple(int(s) for s in img.header.get_data_shape())
        while len(shape) > 3 and shape[-1] == 1:
            shape = shape[:-1]
        if len(shape) < 3:
            shape = shape + (1,) * (3 - len(shape))
        dims = check_dims(shape[:3], what)
        extra = int(np.prod(shape[3:])) if len(shape) > 3 else 1
        proxy = img.dataobj
        dtype = np.dtype(proxy.dtype)
        if dtype.kind not in "uif" or dtype.shape:
            raise InputError(f"{what}: voxel type {dtype} is not a scalar number")
        need = int(np.prod(dims)) * dtype.itemsize
        data_file = Path(img.file_map["image"].filename or path)
        method = _compression(data_file)
        if method == "zstd":
            raise InputError(f"{what}: zstd-compressed NIfTI is not supported; gunzip or gzip it")
        offset = int(proxy.offset)
        if method == "raw":
            check_fits(need, max(0, file_size(data_file) - offset), what)
        else:  # the offset counts decompressed bytes
            check_fits(offset + need, file_size(data_file), what, compressed=True)
    return dict(
        img=img,
        affine=affine,
        dims=dims,
        extra=extra,
        dtype=dtype,
        need=need,
        what=what,
        data_file=data_file,
        method=method,
        offset=offset,
        proxy=proxy,
    )


def read_step(
    path: Path, step: int, options: ReadOptions | None = None, header: dict | None = None
) -> Volume:
    """Volume ``step`` (0-based) of a NIfTI file, as :func:`read` reads the first
    (``header``: :func:`open_header`'s, else read here)."""
    import nibabel as nib

    path = Path(path)
    h = _header(path) if header is None else header
    img, affine, dims, extra, what = h["img"], h["affine"], h["dims"], h["extra"], h["what"]
    if not 0 <= step < extra:
        raise InputError(f"{what}: no volume {step}; the file holds {extra}")
    dtype, data_file, method, proxy = h["dtype"], h["data_file"], h["method"], h["proxy"]
    offset = h["offset"] + step * h["need"]
    with reading(f"NIfTI {path}"):
        if step and method == "raw":  # the later volumes must be there too
            check_fits(h["need"], max(0, file_size(data_file) - offset), what)
        slope = float(getattr(proxy, "slope", 1.0))  # nibabel moves scl_* onto the proxy
        inter = float(getattr(proxy, "inter", 0.0))
        unit = img.header.get_xyzt_units()[0]
        codes = "?"
        if np.isfinite(affine).all():
            with np.errstate(all="ignore"):
                codes = "".join(c or "?" for c in nib.aff2axcodes(affine))
        arr, f = _voxels(data_file, method, offset, dtype, dims, (slope, inter), options, what)
    meta = {"format": "nifti", "orientation": f"{codes} in the file, shown as LPS", "axes": "LPS"}
    if unit in ("meter", "mm", "micron"):
        meta["units"] = {"meter": "m", "micron": "\u00b5m"}.get(unit, unit)
    with np.errstate(invalid="ignore"):  # an infinite affine entry times 0
        lps = RAS_TO_LPS @ affine[:3, :3]
    axes, spacing, notes = usable_axes(lps, dims, path.name, "affine")
    if f > 1:  # the same box, larger voxels
        grow, meta["downsampled"] = announce_shrunk(path.name, dims, arr, f, options)
        spacing = tuple(float(x) for x in np.asarray(spacing) * grow)
        axes = None if axes is None else axes * grow[None, :]
    data, note = arr, ""
    if axes is not None:
        data, spacing, note = to_world_axes(arr, axes)
    if note:
        meta["orientation"] += f" ({note})"
    if notes:
        meta["spacing"] = "; ".join(notes)
    if extra > 1:
        meta["volumes"] = f"{'first' if step == 0 else f'number {step + 1}'} of {extra}"
    if (slope, inter) != (1.0, 0.0):
        meta["rescale"] = f"slope {slope:g}, intercept {inter:g}"
    return Volume(data, spacing=spacing, name=path.name, meta=meta)


def _voxels(data_file, method, offset, dtype, dims, scale, options, what) -> tuple:
    """The first volume ``[z][y][x]`` (NIfTI stores x fastest) and the factor it was shrunk
    by: memory-mapped when it is stored raw, unscaled and within the budget, else streamed."""
    slope, inter = scale
    scaled = (slope, inter) != (1.0, 0.0)
    out = scaled_dtype(dtype) if scaled else dtype.newbyteorder("=")
    if method == "raw" and not scaled and shrink_factor(dims, out, options) == 1:
        data = np.memmap(data_file, dtype=dtype, mode="r", offset=offset, shape=dims[::-1])
        return native(data), 1
    convert = None
    if scaled:
        a, b = out.type(slope), out.type(inter)

        def convert(v: np.ndarray) -> np.ndarray:
            v = v.astype(out)
            v *= a
            v += b
            return v

    with open(data_file, "rb") as fh:
        skip = offset
        if method == "raw":
            fh.seek(offset)
            skip = 0
        return decode_stream(
            fh, method, dtype, dims, skip, options, what, convert=convert, out_dtype=out, rest=True
        )


def _sniff(head: bytes) -> bool:
    if len(head) >= 348 and head[344:348] in (b"n+1\x00", b"ni1\x00"):
        return True
    return len(head) >= 8 and head[4:8] in (b"n+2\x00", b"ni2\x00")


FORMAT = Format(
    name="nifti",
    description="NIfTI-1/2 .nii, .nii.gz, .hdr/.img (nibabel), shown in LPS",
    extensions=(".nii", ".nii.gz", ".hdr"),
    sniff=_sniff,
    read=read,
)
