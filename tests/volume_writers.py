"""Writers the tests use to make files in every format from a known array (pydicom, tifffile,
nibabel for theirs; VTK XML, legacy VTK and SLC written here as their specs say)."""

from __future__ import annotations

import base64
import zlib
from pathlib import Path

import numpy as np

VTK_TYPES = {
    "u1": "UInt8",
    "i1": "Int8",
    "u2": "UInt16",
    "i2": "Int16",
    "u4": "UInt32",
    "i4": "Int32",
    "f4": "Float32",
    "f8": "Float64",
}


def _vtk_blocks(raw: bytes, header: str, block: int = 1 << 12) -> tuple[bytes, bytes]:
    """zlib-compressed blocks with their header ``[n, block, last, sizes...]``."""
    hdt = np.dtype("<u4" if header == "UInt32" else "<u8")
    chunks = [raw[i : i + block] for i in range(0, len(raw), block)]
    comp = [zlib.compress(c) for c in chunks]
    last = len(chunks[-1]) if len(chunks[-1]) != block else 0
    head = np.array([len(chunks), block, last, *map(len, comp)], dtype=hdt).tobytes()
    return head, b"".join(comp)


def write_vti(path: Path, a: np.ndarray, mode: str, spacing=(1, 1, 1), header="UInt32"):
    """``mode``: ascii, binary, binary-zlib, appended-raw, appended-zlib, appended-base64."""
    a = np.ascontiguousarray(a)
    t = VTK_TYPES[a.dtype.str[1:]]
    nz, ny, nx = a.shape
    ext = f"0 {nx - 1} 0 {ny - 1} 0 {nz - 1}"
    raw = a.astype(a.dtype.newbyteorder("<")).tobytes()
    hdt = np.dtype("<u4" if header == "UInt32" else "<u8")
    comp = "zlib" in mode
    attrs = f'header_type="{header}"' + (' compressor="vtkZLibDataCompressor"' if comp else "")
    appended = b""
    if mode == "ascii":
        body, fmt = " ".join(str(x) for x in a.ravel().tolist()), 'format="ascii"'
    elif mode.startswith("binary"):
        if comp:
            head, data = _vtk_blocks(raw, header)
            body = (base64.b64encode(head) + base64.b64encode(data)).decode()
        else:
            body = (
                base64.b64encode(np.array([len(raw)], hdt).tobytes()) + base64.b64encode(raw)
            ).decode()
        fmt = 'format="binary"'
    else:
        if comp:
            head, data = _vtk_blocks(raw, header)
            blob = head + data
        else:
            blob = np.array([len(raw)], hdt).tobytes() + raw
        body, fmt = "", 'format="appended" offset="0"'
        if mode == "appended-base64":
            appended = b'<AppendedData encoding="base64">_' + base64.b64encode(blob)
        else:
            appended = b'<AppendedData encoding="raw">\n   _' + blob
        appended += b"\n</AppendedData>\n"
    sp = " ".join(map(str, spacing))
    xml = (
        f'<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0"'
        f' byte_order="LittleEndian" {attrs}>\n'
        f'<ImageData WholeExtent="{ext}" Origin="0 0 0" Spacing="{sp}">\n'
        f'<Piece Extent="{ext}"><PointData Scalars="v">\n'
        f'<DataArray type="{t}" Name="v" {fmt}>{body}</DataArray>\n'
        f"</PointData></Piece></ImageData>\n"
    ).encode()
    path.write_bytes(xml + appended + b"</VTKFile>\n")


def write_legacy_vtk(path: Path, a: np.ndarray, binary: bool, spacing=(1, 1, 1)) -> None:
    names = {"u1": "unsigned_char", "i2": "short", "u2": "unsigned_short", "f4": "float"}
    nz, ny, nx = a.shape
    head = (
        f"# vtk DataFile Version 3.0\ntest\n{'BINARY' if binary else 'ASCII'}\n"
        f"DATASET STRUCTURED_POINTS\nDIMENSIONS {nx} {ny} {nz}\n"
        f"SPACING {' '.join(map(str, spacing))}\nORIGIN 0 0 0\nPOINT_DATA {a.size}\n"
        f"SCALARS v {names[a.dtype.str[1:]]} 1\nLOOKUP_TABLE default\n"
    ).encode()
    if binary:
        body = a.astype(a.dtype.newbyteorder(">")).tobytes()
    else:
        body = "\n".join(" ".join(map(str, row)) for row in a.reshape(-1, nx).tolist()).encode()
    path.write_bytes(head + body + b"\n")


def rle(plane: bytes) -> bytes:
    """SLC run-length encoding of one slice, ending with a zero count."""
    out = bytearray()
    i = 0
    while i < len(plane):
        j = i
        while j < len(plane) and j - i < 127 and plane[j] == plane[i]:
            j += 1
        if j - i >= 3:
            out += bytes([j - i, plane[i]])
            i = j
            continue
        j = i
        while (
            j < len(plane)
            and j - i < 127
            and not (j + 2 < len(plane) and plane[j] == plane[j + 1] == plane[j + 2])
        ):
            j += 1
        j = max(j, i + 1)
        out += bytes([0x80 | (j - i)]) + plane[i:j]
        i = j
    return bytes(out) + b"\x00"


def write_slc(path: Path, a: np.ndarray, compressed: bool, spacing=(1, 1, 1)) -> None:
    nz, ny, nx = a.shape
    head = (
        f"11111\n{nx} {ny} {nz} 8\n{' '.join(f'{s:f}' for s in spacing)}\n"
        f"2 5 0 {int(compressed)}\n4 3 X"
    ).encode()
    body = bytearray(head + bytes(3 * 4 * 3))
    for z in range(nz):
        plane = a[z].astype(np.uint8).tobytes()
        if compressed:
            enc = rle(plane)
            body += f"{len(enc)} X".encode() + enc
        else:
            body += plane
    path.write_bytes(bytes(body))


def write_dicom_series(
    folder: Path,
    a: np.ndarray,
    spacing=(1.0, 1.0, 1.0),
    intercept: float = -1024.0,
    slope: float = 1.0,
    series_uid: str | None = None,
    rng: np.random.Generator | None = None,
    prefix: str = "img",
    extra: dict | None = None,
    stored: str = "<i2",
) -> list[Path]:
    """One CT slice file per z, stored as ``(value - intercept) / slope`` of type ``stored``
    (int16; ``"<u2"``: unsigned, PixelRepresentation 0), file names in
    a shuffled order so that only the positions tell the order; ``extra`` (DICOM keywords to
    values) is set in every slice (a temporal phase's TriggerTime, ...)."""
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import CTImageStorage, ExplicitVRLittleEndian, generate_uid

    folder.mkdir(parents=True, exist_ok=True)
    series_uid = series_uid or generate_uid()
    study = generate_uid()
    nz, ny, nx = a.shape
    names = (rng or np.random.default_rng(1)).permutation(nz)
    paths = []
    for k in range(nz):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = CTImageStorage
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID = CTImageStorage
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.StudyInstanceUID = study
        ds.SeriesInstanceUID = series_uid
        ds.Modality = "CT"
        ds.Rows, ds.Columns = ny, nx
        ds.PixelSpacing = [float(spacing[1]), float(spacing[0])]
        ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
        ds.ImagePositionPatient = [0.0, 0.0, float(k * spacing[2])]
        ds.SliceThickness = float(spacing[2])
        ds.InstanceNumber = k + 1
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.BitsAllocated = ds.BitsStored = 16
        ds.HighBit = 15
        ds.PixelRepresentation = int(np.dtype(stored).kind == "i")
        ds.RescaleSlope = slope
        ds.RescaleIntercept = intercept
        values = np.rint((a[k].astype(np.float64) - intercept) / slope).astype(stored)
        ds.PixelData = values.tobytes()
        for key, value in (extra or {}).items():
            setattr(ds, key, value)
        p = folder / f"{prefix}{names[k]:03d}.dcm"
        ds.save_as(p, enforce_file_format=True)
        paths.append(p)
    return paths


# -- hostile files: small files that declare or expand to large volumes of zeros -----------


def nifti_gz_bomb(path: Path, n: int, dtype="uint8") -> None:
    """A ``.nii.gz`` of ``n^3`` zeros: the header, then one gzip member per plane (each plane
    compressed once and repeated)."""
    import gzip

    import nibabel as nib

    hdr = nib.Nifti1Header()
    hdr.set_data_dtype(np.dtype(dtype))
    hdr.set_data_shape((n, n, n))
    hdr["vox_offset"] = 352
    plane = gzip.compress(bytes(n * n * np.dtype(dtype).itemsize), 9)
    path.write_bytes(gzip.compress(hdr.binaryblock + bytes(4), 9) + plane * n)


def tiff_bomb(path: Path, n: int, pages: int | None = None) -> None:
    """A stack of ``pages`` (default ``n``) zlib-compressed ``n x n`` pages of zeros."""
    import tifffile

    plane = np.zeros((n, n), np.uint8)
    with tifffile.TiffWriter(path) as tw:
        for _ in range(n if pages is None else pages):
            tw.write(plane, compression="zlib", photometric="minisblack", metadata=None)


def vti_bomb(path: Path, n: int, block: int = 1 << 20) -> None:
    """A VTI of ``n^3`` zeros in zlib-compressed appended blocks (one block compressed once)."""
    need = n**3
    nb = -(-need // block)
    last = need - (nb - 1) * block
    full, tail = zlib.compress(bytes(block), 9), zlib.compress(bytes(last), 9)
    sizes = [len(full)] * (nb - 1) + [len(tail)]
    head = np.array([nb, block, last if last != block else 0, *sizes], "<u8").tobytes()
    ext = f"0 {n - 1} 0 {n - 1} 0 {n - 1}"
    path.write_bytes(
        b'<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0"'
        b' byte_order="LittleEndian" header_type="UInt64" compressor="vtkZLibDataCompressor">\n'
        + f'<ImageData WholeExtent="{ext}" Origin="0 0 0" Spacing="1 1 1">'
        f'<Piece Extent="{ext}"><PointData Scalars="v">'
        f'<DataArray type="UInt8" Name="v" format="appended" offset="0"/>'.encode()
        + b'</PointData></Piece></ImageData><AppendedData encoding="raw">_'
        + head
        + full * (nb - 1)
        + tail
        + b"</AppendedData></VTKFile>\n"
    )


def npz_bomb(path: Path, n: int) -> None:
    """An ``.npz`` whose one member is ``n^3`` deflated zeros."""
    import zipfile

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        with zf.open("v.npy", "w", force_zip64=True) as f:
            header = {"descr": "|u1", "fortran_order": False, "shape": (n, n, n)}
            np.lib.format.write_array_header_1_0(f, header)
            plane = bytes(n * n)
            for _ in range(n):
                f.write(plane)


def slc_bomb(path: Path, n: int) -> None:
    """A run-length encoded SLC of ``n^3`` zeros (runs of 127)."""
    runs, rest = divmod(n * n, 127)
    plane = b"\x7f\x00" * runs + (bytes([rest, 0]) if rest else b"") + b"\x00"
    head = f"11111\n{n} {n} {n} 8\n1.0 1.0 1.0\n0 0 0 1\n1 1 X".encode() + bytes(3)
    path.write_bytes(head + (f"{len(plane)} X".encode() + plane) * n)


def dicom_rle_series(folder: Path, n: int, size: int) -> list[Path]:
    """``n`` RLE Lossless CT slices of ``size x size`` int16 zeros (a few bytes a row each)."""
    import struct

    from pydicom.encaps import encapsulate
    from pydicom.uid import RLELossless

    runs = size * size // 128  # each segment: runs of 128 zeros, two bytes each
    segment = b"\x81\x00" * runs
    frame = struct.pack("<16L", 2, 64, 64 + len(segment), *[0] * 13) + segment * 2
    paths = write_dicom_series(folder, np.zeros((n, 1, 1), np.int16))
    import pydicom

    for p in paths:
        ds = pydicom.dcmread(p)
        ds.file_meta.TransferSyntaxUID = RLELossless
        ds.Rows = ds.Columns = size
        ds.PixelData = encapsulate([frame])
        ds["PixelData"].VR = "OB"
        ds["PixelData"].is_undefined_length = True
        ds.save_as(p, enforce_file_format=True)
    return paths
