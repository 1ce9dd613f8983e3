"""NIfTI-1/2 reader (nibabel): ``.nii`` (memory-mapped), ``.nii.gz``, and ``.hdr`` + ``.img``
pairs; orientation and voxel size from the header's affine, ``scl_slope`` / ``scl_inter``
applied.

NIfTI world coordinates are RAS; mspp shows patient volumes in LPS (:mod:`._orient`), so the
axes are flipped and transposed onto L, P, S. A 4-D file shows its first volume.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import Format, ReadOptions, check_dims, check_fits, file_size, reading
from ._orient import RAS_TO_LPS, to_world_axes


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a NIfTI file as a :class:`Volume` in LPS axis order."""
    import nibabel as nib

    path = Path(path)
    what = f"cannot read NIfTI {path}"
    with reading(f"NIfTI {path}"):
        img = nib.load(str(path))
        if not isinstance(img, (nib.Nifti1Image, nib.Nifti2Image, nib.Nifti1Pair)):
            raise InputError(f"{what}: {type(img).__name__} is not a NIfTI image")
        shape = tuple(int(s) for s in img.header.get_data_shape())
        while len(shape) > 3 and shape[-1] == 1:
            shape = shape[:-1]
        if len(shape) < 3:
            shape = shape + (1,) * (3 - len(shape))
        dims = check_dims(shape[:3], what)
        extra = int(np.prod(shape[3:])) if len(shape) > 3 else 1
        dtype = img.header.get_data_dtype()
        need = int(np.prod(dims)) * dtype.itemsize
        data_file = Path(img.file_map["image"].filename or path)
        compressed = data_file.name.lower().endswith(".gz")
        offset = int(img.header.get("vox_offset", 0)) if data_file == path else 0
        check_fits(need, max(0, file_size(data_file) - offset), what, compressed=compressed)
        proxy = img.dataobj
        arr = proxy[(slice(None),) * 3 + (0,) * (len(proxy.shape) - 3)] if extra > 1 else proxy
        arr = np.asanyarray(arr).reshape(dims)
        affine = np.asarray(img.affine, dtype=np.float64)
        codes = "".join(nib.aff2axcodes(affine))
        slope = float(getattr(proxy, "slope", 1.0))  # nibabel moves scl_* onto the proxy
        inter = float(getattr(proxy, "inter", 0.0))
        unit = img.header.get_xyzt_units()[0]
    if arr.dtype.kind not in "uif":
        raise InputError(f"{what}: voxel type {arr.dtype} is not a scalar number")
    data, spacing, note = to_world_axes(arr.transpose(2, 1, 0), RAS_TO_LPS @ affine[:3, :3])
    meta = {"format": "nifti", "orientation": f"{codes} in the file, shown as LPS", "axes": "LPS"}
    if unit in ("meter", "mm", "micron"):
        meta["units"] = {"meter": "m", "micron": "\u00b5m"}.get(unit, unit)
    if note:
        meta["orientation"] += f" ({note})"
    if extra > 1:
        meta["volumes"] = f"first of {extra}"
    if (slope, inter) != (1.0, 0.0):
        meta["rescale"] = f"slope {slope:g}, intercept {inter:g}"
    return Volume(data, spacing=spacing, name=path.name, meta=meta)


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
