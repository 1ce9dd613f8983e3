"""DICOM series reader (pydicom): a folder of single-frame slices (or one slice of it, which
stands for its series), sorted by position along the slice normal.

- Rescale slope and intercept are applied per slice, so CT comes out in Hounsfield units
  (integer types when slope 1 and integral intercepts allow it, else float32).
- The slice spacing is measured from the positions; uneven spacing (a missing slice), two slices
  at one position, or slices that differ in size, orientation or pixel spacing are refused, and
  so is a folder holding more than one series.
- Patient coordinates are LPS, mspp's frame for patient volumes (:mod:`._orient`).
- Several temporal phases (a cardiac cycle, a perfusion run): slices that repeat a position
  are told apart by the first of TemporalPositionIdentifier, TriggerTime, AcquisitionNumber
  that varies, and a folder of series alike in size and slice count is one phase per series
  (ordered by trigger, acquisition time, series number). :func:`phases` gives them to
  :func:`mspp.load_series` (one step a phase, the time step from the trigger or acquisition
  times); :func:`read` reads the first phase. Phases of different slice counts are refused.
"""

from __future__ import annotations

import io
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import (
    MAX_RATIO,
    Format,
    ReadOptions,
    announce_shrunk,
    check_dims,
    check_part,
    file_size,
    reading,
    repair_spacing,
    shrink_factor,
)
from ._orient import to_world_axes

_SAME = ("Rows", "Columns", "BitsAllocated", "PixelRepresentation", "SamplesPerPixel")
_PHASE_KEYS = ("TemporalPositionIdentifier", "TriggerTime", "AcquisitionNumber")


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


def _floats(ds, key: str, n: int, what: str, name: str, finite=True) -> np.ndarray | None:
    """The ``n`` numbers of ``key`` (``None`` when absent); with ``finite``, NaN and Inf are
    malformed too (else they are left for the spacing repair)."""
    v = ds.get(key)
    if v is None:
        return None
    try:
        a = np.array([float(x) for x in v], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what}: {name} has a malformed {key}") from None
    if a.size != n or (finite and not np.all(np.isfinite(a))):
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
        alike = len({len(v) for v in series.values()}) == 1
        raise InputError(
            f"{what}: the folder mixes {len(series)} DICOM series ({parts});"
            " give a folder with one series, or one of its files"
            + ("; as the phases of a time series: --series, mspp.load_series" * alike)
        )
    return next(iter(series.values()))


@dataclass(frozen=True)
class Phases:
    """The temporal phases of a DICOM folder: each phase's slices (file, header), what told
    them apart, and the time between them (None: not given, or uneven)."""

    groups: list
    key: str | None
    time_step: float | None
    time_unit: str | None


def _number(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def _split(slices: list, what: str) -> tuple[list, str | None]:
    """``slices`` as phases where positions repeat: grouped by the first of
    :data:`_PHASE_KEYS` that varies, in its order; one phase where none repeat."""
    pos = [ds.get("ImagePositionPatient") for _, ds in slices]
    if any(p is None for p in pos):
        return [slices], None
    if len({tuple(round(_number(x), 3) for x in p) for p in pos}) == len(slices):
        return [slices], None
    for key in _PHASE_KEYS:
        values = [ds.get(key) for _, ds in slices]
        if any(v is None or v == "" for v in values) or len({str(v) for v in values}) < 2:
            continue
        groups = defaultdict(list)
        for item, v in zip(slices, values, strict=True):
            groups[str(v)].append(item)
        order = sorted(groups, key=lambda v: (_number(v), v))
        counts = [len(groups[v]) for v in order]
        if len(set(counts)) > 1:
            listed = ", ".join(f"{v}: {n}" for v, n in zip(order, counts, strict=True))
            raise InputError(
                f"{what}: its {len(order)} phases (by {key}) have different slice counts"
                f" ({listed}); is a slice missing?"
            )
        return [groups[v] for v in order], key
    return [slices], None  # repeated positions and nothing to tell them apart: refused later


def _seconds(tm) -> float:
    """A DICOM TM (``HHMMSS.FFFFFF``) as seconds since midnight (NaN when malformed)."""
    text = str(tm or "").strip().replace(":", "")
    try:
        h, m = int(text[0:2]), int(text[2:4] or 0)
        return h * 3600 + m * 60 + float(text[4:] or 0)
    except ValueError:
        return float("nan")


def _time_step(groups: list) -> tuple[float | None, str | None]:
    """The time between phases from their first slices' TriggerTime (ms), else the header's
    TemporalResolution (ms), else AcquisitionTime (s); None where uneven or not given."""
    if len(groups) < 2:
        return None, None
    firsts = [g[0][1] for g in groups]
    for key, unit, conv in (("TriggerTime", "ms", _number), ("AcquisitionTime", "s", _seconds)):
        t = np.array([conv(ds.get(key)) for ds in firsts])
        if np.all(np.isfinite(t)):
            d = np.diff(t)
            if d.min() > 0 and d.max() - d.min() <= 0.01 * d.mean() + 1e-6:
                return float(d.mean()), unit
            return None, None
        if key == "TriggerTime":
            res = _number(firsts[0].get("TemporalResolution"))
            if np.isfinite(res) and res > 0:
                return res, "ms"
    return None, None


def _as_phases(series: dict, what: str) -> list:
    """Several series as phases, one a series, when they are alike (size and slice count);
    otherwise the folder mixes series (:func:`_one_series` says so)."""
    items = list(series.values())
    alike = {(len(v), str(v[0][1].get("Rows")), str(v[0][1].get("Columns"))) for v in items}
    if len(alike) > 1:
        _one_series([x for v in items for x in v], None, what)  # raises: mixed series

    def when(v):
        ds = v[0][1]
        return (
            _number(ds.get("TriggerTime")),
            _seconds(ds.get("AcquisitionTime")),
            _number(ds.get("SeriesNumber")),
        )

    return sorted(items, key=lambda v: tuple(0.0 if np.isnan(x) else x for x in when(v)))


def _folder(path: Path, what: str) -> tuple[list, str | None]:
    """The DICOM files of ``path`` (a folder, or a file standing for its series) and that
    series' UID (None for a folder)."""
    if path.is_dir():
        files = dicom_files(path)
        if not files:
            raise InputError(f"{what}: no DICOM files in the folder")
        return files, None
    ((_, ds),) = _headers([path], what)
    return dicom_files(path.parent), str(ds.get("SeriesInstanceUID", "?"))


def phases(path: Path) -> Phases:
    """The temporal phases of the DICOM series at ``path`` (one when it has none), for
    :func:`mspp.load_series`; headers only are read."""
    path = Path(path)
    what = f"cannot read DICOM series {path}"
    with reading(f"DICOM series {path}"):
        files, uid = _folder(path, what)
        headers = _headers(files, what)
        series = defaultdict(list)
        for f, ds in headers:
            series[str(ds.get("SeriesInstanceUID", "?"))].append((f, ds))
        if uid is not None or len(series) == 1:
            groups, key = _split(_one_series(headers, uid, what), what)
        else:
            groups, key = _as_phases(series, what), "SeriesInstanceUID"
    return Phases(groups, key, *_time_step(groups))


def read_phase(path: Path, ph: Phases, k: int, options: ReadOptions | None = None) -> Volume:
    """Phase ``k`` of :func:`phases` as a :class:`Volume` (as :func:`read` reads one)."""
    path = Path(path)
    what = f"cannot read DICOM series {path}"
    if len(ph.groups) > 1:
        what += f" (phase {k + 1} of {len(ph.groups)})"
    v = _volume(path, ph.groups[k], options, what)
    if len(ph.groups) > 1:
        v.meta["phase"] = f"{k + 1} of {len(ph.groups)} (by {ph.key})"
    return v


def _geometry(slices: list, what: str):
    """Sort by position along the normal; the axes (columns: world step per index axis) and
    what was repaired in the spacing ("" when nothing was)."""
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
    ps = _floats(d0, "PixelSpacing", 2, what, f0.name, finite=False)
    for f, ds in slices[1:]:
        for key, ref in (("ImageOrientationPatient", iop), ("PixelSpacing", ps)):
            n = ref.size if ref is not None else 0
            v = _floats(ds, key, n, what, f.name, finite=key != "PixelSpacing")
            if (v is None) != (ref is None) or (v is not None and np.abs(v - ref).max() > 1e-4):
                raise InputError(f"{what}: {f.name} differs from {f0.name} in {key}")
    row, col = (iop[:3], iop[3:]) if iop is not None else (np.eye(3)[0], np.eye(3)[1])
    if min(np.linalg.norm(row), np.linalg.norm(col)) < 1e-6:
        raise InputError(f"{what}: ImageOrientationPatient is degenerate")
    normal = np.cross(row / np.linalg.norm(row), col / np.linalg.norm(col))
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
    dims = (int(d0.Columns), int(d0.Rows), len(slices))
    (sx, sy, dz), note = repair_spacing((sx, sy, dz), dims, f0.name)  # said when it repairs
    unit = [v / np.linalg.norm(v) for v in (row, col)]
    axes = np.stack([unit[0] * sx, unit[1] * sy, normal * dz], axis=1)
    return slices, axes, note


def _decode(f: Path, rows: int, cols: int, what: str) -> np.ndarray:
    """The pixels of one slice file, checked against the size its header declares."""
    ds = _dcmread(f)
    try:
        a = ds.pixel_array
    except Exception as exc:
        raise InputError(f"{what}: {f.name}: cannot decode its pixels ({exc})") from None
    if a.shape != (rows, cols):
        raise InputError(f"{what}: {f.name} has pixels of shape {a.shape}")
    return a


def _int_type(lo: int, hi: int, raw: np.dtype) -> np.dtype:
    """The narrowest integer type for rescaled values in ``lo .. hi`` (8-bit only for 8-bit
    raw data)."""
    small = (np.uint8, np.int8) if raw.itemsize == 1 else ()
    return np.dtype(
        next(
            t
            for t in (*small, np.int16, np.uint16, np.int32, np.int64)
            if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max
        )
    )


def _stored_range(ds, bits: int, raw: np.dtype) -> tuple[int, int]:
    """The stored values' range the header allows: ``BitsStored`` bits (else all allocated),
    signed or not as the stored type."""
    stored = min(int(ds.get("BitsStored", bits) or bits), 8 * raw.itemsize)
    if raw.kind == "i":
        return -(2 ** (stored - 1)), 2 ** (stored - 1) - 1
    return 0, 2**stored - 1


def _pixels(slices: list, what: str, options) -> tuple[np.ndarray, str, int]:
    """The rescaled voxels ``[z][y][x]``, the rescale said for ``mspp info``, and the factor
    they were shrunk by while read.

    Slices are decoded one at a time. Within the budget they go into one array of the stored
    type, rescaled in place once the range is known (a second array only when the rescaled
    values need a wider type); beyond it a first pass finds the range and a second one feeds
    the rescaled slices into a :class:`~mspp.resample.Shrinker`, so memory stays at the result
    and one slice. A slice that alone exceeds the budget is refused in one line.
    """
    from ..resample import Shrinker

    d0 = slices[0][1]
    rows, cols, n = int(d0.Rows), int(d0.Columns), len(slices)
    dims = check_dims((cols, rows, n), what)
    bits = int(d0.get("BitsAllocated", 16) or 16)
    raw_t = np.dtype(f"{'i' if int(d0.get('PixelRepresentation', 0) or 0) else 'u'}{-(-bits // 8)}")
    for f, _ in slices:  # compressed pixels expand by MAX_RATIO at most
        if rows * cols * raw_t.itemsize > file_size(f) * MAX_RATIO:
            raise InputError(
                f"{what}: {f.name} declares {cols} x {rows} pixels, more than its"
                f" {file_size(f)} bytes can hold"
            )
    check_part(rows * cols * raw_t.itemsize, options, what, f"one slice of {cols} x {rows}")
    slopes = np.array([float(ds.get("RescaleSlope", 1) or 1) for _, ds in slices])
    inters = np.array([float(ds.get("RescaleIntercept", 0) or 0) for _, ds in slices])
    desc = f"slope {slopes[0]:g}, intercept {inters[0]:g}"
    if len(set(slopes)) > 1 or len(set(inters)) > 1:
        desc = "per slice"
    files = [f for f, _ in slices]
    as_int = bool(np.all(slopes == 1) and np.all(inters == np.round(inters)))
    if not as_int:  # float32, rescaled slice by slice
        shrink = shrink_factor(dims, np.float32, options)
        sink = Shrinker(dims, np.float32, (shrink,) * 3)
        for k, f in enumerate(files):
            a = _decode(f, rows, cols, what)
            sink.feed((a * slopes[k] + inters[k]).astype(np.float32).reshape(-1))
        return sink.out, desc, shrink
    shift = inters.astype(np.int64)
    shrink = shrink_factor(dims, raw_t, options)
    raw, lo, hi = None, None, None
    for k, f in enumerate(files):  # the range; within the budget, the stored values too
        a = _decode(f, rows, cols, what)
        if raw is None and shrink == 1:
            raw = np.empty((n, rows, cols), dtype=a.dtype)
        if raw is not None:
            raw[k] = a
        a_lo, a_hi = int(a.min()) + int(shift[k]), int(a.max()) + int(shift[k])
        lo, hi = (a_lo, a_hi) if lo is None else (min(lo, a_lo), max(hi, a_hi))
    dt = _int_type(lo, hi, raw_t)
    # Where the range the header allows (BitsStored, the intercepts) fits the stored type's
    # size, its type instead: the same for every temporal phase of a series, whatever each
    # phase's own values (a phase of uint16 values all below 32768 is not int16 beside one
    # that is uint16), at no cost in memory
    s_lo, s_hi = _stored_range(d0, bits, raw_t)
    s_lo, s_hi = s_lo + int(shift.min()), s_hi + int(shift.max())
    if s_lo <= lo and hi <= s_hi and _int_type(s_lo, s_hi, raw_t).itemsize <= raw_t.itemsize:
        dt = _int_type(s_lo, s_hi, raw_t)
    # The stored values and intercepts taken modulo 2**bits of dt: their sums are right, since
    # the rescaled values fit dt.
    step = shift.astype(dt)
    if raw is not None and dt.itemsize == raw.dtype.itemsize:  # in place
        out = raw.view(dt)
        for k in range(n):
            out[k] += step[k]
        return out, desc, 1
    sink = Shrinker(dims, dt, (shrink,) * 3)
    for k, f in enumerate(files):
        a = (raw[k] if raw is not None else _decode(f, rows, cols, what)).astype(dt)
        a += step[k]
        sink.feed(a.reshape(-1))
    return sink.out, desc, shrink


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a DICOM series (a folder, or one file standing for its series) as a
    :class:`Volume` in LPS axis order; of several temporal phases, the first."""
    path = Path(path)
    what = f"cannot read DICOM series {path}"
    with reading(f"DICOM series {path}"):
        files, uid = _folder(path, what)
        groups, key = _split(_one_series(_headers(files, what), uid, what), what)
    v = _volume(path, groups[0], options, what)
    if len(groups) > 1:
        v.meta["phases"] = (
            f"{len(groups)} (by {key}); the first read (mspp.load_series, --series: all)"
        )
    return v


def _volume(path: Path, slices: list, options, what: str) -> Volume:
    """One phase's slices (file, header) as a :class:`Volume` in LPS axis order."""
    with reading(f"DICOM series {path}"):
        slices, axes, spacing_note = _geometry(slices, what)
        data, rescale, f = _pixels(slices, what, options)
        modality = str(slices[0][1].get("Modality", ""))
    meta = {"format": "dicom", "slices": str(len(slices)), "rescale": rescale, "axes": "LPS"}
    meta["units"] = "mm"  # DICOM's patient coordinates are millimetres
    if spacing_note:
        meta["spacing"] = spacing_note
    if f > 1:  # the same box, larger voxels
        dims = (int(slices[0][1].Columns), int(slices[0][1].Rows), len(slices))
        grow, meta["downsampled"] = announce_shrunk(path.name, dims, data, f, options)
        axes = axes * grow[None, :]
    data, spacing, note = to_world_axes(data, axes)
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
