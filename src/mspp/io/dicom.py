"""DICOM series reader (pydicom): a folder of single-frame slices (or one slice of it, which
stands for its series), sorted by position along the slice normal.

- Rescale slope and intercept are applied per slice, so CT comes out in Hounsfield units
  (integer types when slope 1 and integral intercepts allow it, else float32).
- The slice spacing is measured from the positions; uneven spacing (a missing slice), two slices
  at one position, or slices that differ in size, orientation or pixel spacing are refused, and
  so is a folder holding more than one series.
- Patient coordinates are LPS, mspp's frame for patient volumes (:mod:`._orient`).
"""

from __future__ import annotations

import io
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import Format, ReadOptions, check_dims, reading
from ._orient import to_world_axes

_SAME = ("Rows", "Columns", "BitsAllocated", "PixelRepresentation", "SamplesPerPixel")


def is_dicom(path: Path) -> bool:
    """True when ``path`` has the DICOM preamble (``DICM`` at byte 128)."""
    try:
        with open(path, "rb") as f:
            head = f.read(132)
    except OSError:
        return False
    return head[128:132] == b"DICM"


def dicom_files(folder: Path) -> list[Path]:
    """The DICOM files directly in ``folder`` (by content; DICOMDIR left out)."""
    return [
        p
        for p in sorted(folder.iterdir())
        if p.is_file()
        and not p.name.startswith(".")
        and p.name.upper() != "DICOMDIR"
        and is_dicom(p)
    ]


def _floats(ds, key: str, n: int, what: str, name: str) -> np.ndarray | None:
    v = ds.get(key)
    if v is None:
        return None
    try:
        a = np.array([float(x) for x in v], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what}: {name} has a malformed {key}") from None
    if a.size != n or not np.all(np.isfinite(a)):
        raise InputError(f"{what}: {name} has a malformed {key}")
    return a


def _dcmread(path: Path, **kw):
    """pydicom on the file's bytes: an element length beyond the file then reads short, where
    a read from the file itself would first allocate all the bytes the length claims."""
    import pydicom

    return pydicom.dcmread(io.BytesIO(path.read_bytes()), **kw)


def _headers(files: list[Path], what: str) -> list:
    out = []
    for f in files:
        try:
            out.append((f, _dcmread(f, stop_before_pixels=True)))
        except Exception as exc:
            raise InputError(f"{what}: {f.name} is not a readable DICOM file ({exc})") from None
    return out


def _one_series(headers: list, uid: str | None, what: str) -> list:
    series = defaultdict(list)
    for f, ds in headers:
        series[str(ds.get("SeriesInstanceUID", "?"))].append((f, ds))
    if uid is not None:
        return series[uid]
    if len(series) > 1:
        parts = ", ".join(f"{k[-12:]} ({len(v)} files)" for k, v in series.items())
        raise InputError(
            f"{what}: the folder mixes {len(series)} DICOM series ({parts});"
            " give a folder with one series, or one of its files"
        )
    return next(iter(series.values()))


def _geometry(slices: list, what: str):
    """Sort by position along the normal; the axes (columns: world step per index axis)."""
    f0, d0 = slices[0]
    for key in _SAME:
        vals = {str(ds.get(key)) for _, ds in slices}
        if len(vals) > 1:
            raise InputError(f"{what}: slices differ in {key} ({', '.join(sorted(vals))})")
    if int(d0.get("SamplesPerPixel", 1)) != 1:
        raise InputError(f"{what}: colour DICOM images; a volume needs one sample per pixel")
    if int(d0.get("NumberOfFrames", 1) or 1) > 1:
        raise InputError(f"{what}: multi-frame DICOM files are not supported")
    iop = _floats(d0, "ImageOrientationPatient", 6, what, f0.name)
    ps = _floats(d0, "PixelSpacing", 2, what, f0.name)
    for f, ds in slices[1:]:
        for key, ref in (("ImageOrientationPatient", iop), ("PixelSpacing", ps)):
            v = _floats(ds, key, ref.size if ref is not None else 0, what, f.name)
            if (v is None) != (ref is None) or (v is not None and np.abs(v - ref).max() > 1e-4):
                raise InputError(f"{what}: {f.name} differs from {f0.name} in {key}")
    row, col = (iop[:3], iop[3:]) if iop is not None else (np.eye(3)[0], np.eye(3)[1])
    normal = np.cross(row, col)
    if np.linalg.norm(normal) < 1e-6:
        raise InputError(f"{what}: ImageOrientationPatient is degenerate")
    normal /= np.linalg.norm(normal)
    pos = [_floats(ds, "ImagePositionPatient", 3, what, f.name) for f, ds in slices]
    if all(p is not None for p in pos):
        dist = np.array([float(p @ normal) for p in pos])
        order = np.argsort(dist, kind="stable")
        dist = dist[order]
        steps = np.diff(dist)
    else:  # no positions: instance order, spacing from the header
        inst = [int(ds.get("InstanceNumber", i) or i) for i, (_, ds) in enumerate(slices)]
        order = np.argsort(inst, kind="stable")
        steps = np.array([])
    slices = [slices[i] for i in order]
    if steps.size:
        if steps.min() < 1e-3:
            raise InputError(f"{what}: two slices lie at the same position")
        if steps.max() - steps.min() > 0.01 * steps.mean() + 1e-3:
            raise InputError(
                f"{what}: uneven slice spacing ({steps.min():g} to {steps.max():g} mm);"
                " is a slice missing?"
            )
        dz = float(steps.mean())
    else:
        dz = float(d0.get("SpacingBetweenSlices", 0) or d0.get("SliceThickness", 0) or 1.0)
    sy, sx = (float(ps[0]), float(ps[1])) if ps is not None else (1.0, 1.0)
    if not (sx > 0 and sy > 0 and dz > 0):
        raise InputError(f"{what}: pixel spacing must be positive")
    axes = np.stack([row * sx, col * sy, normal * dz], axis=1)
    return slices, axes


def _pixels(slices: list, what: str) -> tuple[np.ndarray, str]:
    rows, cols = int(slices[0][1].Rows), int(slices[0][1].Columns)
    check_dims((cols, rows, len(slices)), what)
    planes, slopes, inters = [], [], []
    for f, _ in slices:
        ds = _dcmread(f)
        try:
            a = ds.pixel_array
        except Exception as exc:
            raise InputError(f"{what}: {f.name}: cannot decode its pixels ({exc})") from None
        if a.shape != (rows, cols):
            raise InputError(f"{what}: {f.name} has pixels of shape {a.shape}")
        planes.append(a)
        slopes.append(float(ds.get("RescaleSlope", 1) or 1))
        inters.append(float(ds.get("RescaleIntercept", 0) or 0))
    raw = np.stack(planes)
    slopes, inters = np.array(slopes), np.array(inters)
    if np.all(slopes == 1) and np.all(inters == np.round(inters)):
        lo = int(raw.min()) + int(inters.min())
        hi = int(raw.max()) + int(inters.max())
        small = (np.uint8, np.int8) if raw.dtype.itemsize == 1 else ()
        dt = next(
            t
            for t in (*small, np.int16, np.uint16, np.int32, np.int64)
            if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max
        )
        out = (raw.astype(np.int64) + inters.astype(np.int64)[:, None, None]).astype(dt)
    else:
        out = (raw * slopes[:, None, None] + inters[:, None, None]).astype(np.float32)
    desc = f"slope {slopes[0]:g}, intercept {inters[0]:g}"
    if len(set(slopes)) > 1 or len(set(inters)) > 1:
        desc = "per slice"
    return out, desc


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a DICOM series (a folder, or one file standing for its series) as a
    :class:`Volume` in LPS axis order."""
    path = Path(path)
    what = f"cannot read DICOM series {path}"
    with reading(f"DICOM series {path}"):
        uid = None
        if path.is_dir():
            files = dicom_files(path)
            if not files:
                raise InputError(f"{what}: no DICOM files in the folder")
        else:
            ((_, ds),) = _headers([path], what)
            uid = str(ds.get("SeriesInstanceUID", "?"))
            files = dicom_files(path.parent)
        slices = _one_series(_headers(files, what), uid, what)
        slices, axes = _geometry(slices, what)
        data, rescale = _pixels(slices, what)
        modality = str(slices[0][1].get("Modality", ""))
    data, spacing, note = to_world_axes(data, axes)
    meta = {"format": "dicom", "slices": str(len(slices)), "rescale": rescale, "axes": "LPS"}
    meta["units"] = "mm"  # DICOM's patient coordinates are millimetres
    if modality:
        meta["modality"] = modality + (" (Hounsfield units)" if modality == "CT" else "")
    if note:
        meta["orientation"] = note
    return Volume(data, spacing=spacing, name=path.name, meta=meta)


FORMAT = Format(
    name="dicom",
    description="DICOM series: a folder of slices (pydicom), CT in Hounsfield units",
    extensions=(".dcm", ".dicom"),
    sniff=lambda head: head[128:132] == b"DICM",
    read=read,
    folder=True,
)
