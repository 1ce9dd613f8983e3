"""VTK XML ImageData (``.vti``) reader, written with the standard library: the point (or cell)
scalars of every piece, in ``ascii``, ``binary`` (base64) or ``appended`` (raw or base64) form,
uncompressed or compressed with zlib or lzma, UInt32 or UInt64 block headers, either byte order.

The XML before ``<AppendedData>`` is parsed with ElementTree (documents with a DOCTYPE are
refused, so no entity can expand); appended bytes are sliced from the file by offset.
"""

from __future__ import annotations

import base64
import binascii
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ._base import (
    Format,
    ReadOptions,
    check_dims,
    check_fits,
    decompress,
    exact_size,
    native,
    reading,
)
from ._orient import to_world_axes

TYPES = {
    "Int8": "i1",
    "UInt8": "u1",
    "Int16": "i2",
    "UInt16": "u2",
    "Int32": "i4",
    "UInt32": "u4",
    "Int64": "i8",
    "UInt64": "u8",
    "Float32": "f4",
    "Float64": "f8",
}
_COMPRESSORS = {"vtkZLibDataCompressor": "zlib", "vtkLZMADataCompressor": "xz"}


class _Doc:
    """The parts of a VTKFile that decoding a DataArray needs."""

    def __init__(self, root: ET.Element, appended: bytes | None, encoding: str, what: str):
        self.what = what
        order = root.get("byte_order", "LittleEndian")
        if order not in ("LittleEndian", "BigEndian"):
            raise InputError(f"{what}: unknown byte_order {order!r}")
        self.endian = "<" if order == "LittleEndian" else ">"
        header = root.get("header_type", "UInt32")
        if header not in ("UInt32", "UInt64"):
            raise InputError(f"{what}: unknown header_type {header!r}")
        self.header = np.dtype(self.endian + ("u4" if header == "UInt32" else "u8"))
        comp = root.get("compressor")
        if comp and comp not in _COMPRESSORS:
            raise InputError(f"{what}: compressor {comp} is not supported (zlib and lzma are)")
        self.compressor = _COMPRESSORS.get(comp) if comp else None
        self.appended = appended
        self.appended_base64 = encoding == "base64"

    # -- the binary block layout --------------------------------------------------------------

    def _uncompressed(self, blob: bytes, need: int) -> bytes:
        h = self.header.itemsize
        if len(blob) < h:
            raise InputError(f"{self.what}: data block is truncated")
        nbytes = int(np.frombuffer(blob[:h], self.header)[0])
        exact_size(need, nbytes, self.what)
        exact_size(need, len(blob) - h, self.what)
        return blob[h:]

    def _compressed(self, read, need: int) -> bytes:
        """``read(start, count)`` gives bytes of the (decoded) stream."""
        h = self.header
        first = read(0, h.itemsize)
        if len(first) < h.itemsize:
            raise InputError(f"{self.what}: compressed data header is truncated")
        nblocks = int(np.frombuffer(first, h)[0])
        if nblocks > need + 1:
            raise InputError(f"{self.what}: header claims {nblocks} compressed blocks")
        blob = read(0, (3 + nblocks) * h.itemsize)
        if len(blob) < (3 + nblocks) * h.itemsize:
            raise InputError(f"{self.what}: compressed data header is truncated")
        head = np.frombuffer(blob, h).astype(object)
        block, last = int(head[1]), int(head[2])
        sizes = [int(x) for x in head[3:]]
        total = 0 if nblocks == 0 else block * (nblocks - 1) + (last or block)
        exact_size(need, total, self.what)
        pos = (3 + nblocks) * h.itemsize
        parts = []
        for i, csize in enumerate(sizes):
            expect = last if i == nblocks - 1 and last else block
            chunk = read(pos, csize)
            check_fits(expect, len(chunk), self.what, compressed=True)
            parts.append(decompress(chunk, self.compressor, expect, self.what))
            pos += csize
        return b"".join(parts)

    def _from_base64(self, text: bytes, need: int) -> bytes:
        text = b"".join(text.split())
        try:
            if self.compressor is None:
                h = self.header.itemsize
                n = -(-h // 3) * 4
                if len(text) >= n and text[n - 1 : n] == b"=":  # header encoded on its own
                    return self._uncompressed(
                        base64.b64decode(text[:n]) + base64.b64decode(text[n:]), need
                    )
                return self._uncompressed(base64.b64decode(text), need)
            h = self.header.itemsize
            n0 = -(-h // 3) * 4
            nblocks = int(np.frombuffer(base64.b64decode(text[:n0])[:h], self.header)[0])
            if nblocks > need + 1:
                raise InputError(f"{self.what}: header claims {nblocks} compressed blocks")
            hlen = (3 + nblocks) * h
            n = -(-hlen // 3) * 4
            head = base64.b64decode(text[:n])[:hlen]
            body = base64.b64decode(text[n:])
            blob = head + body
        except (binascii.Error, ValueError) as exc:
            raise InputError(f"{self.what}: bad base64 data ({exc})") from None
        return self._compressed(lambda s, c: blob[s : s + c], need)

    def data(self, array: ET.Element, count: int) -> np.ndarray:
        """The values of one DataArray as a flat array of ``count`` elements."""
        vtype = array.get("type", "")
        if vtype not in TYPES:
            raise InputError(f"{self.what}: unsupported DataArray type {vtype!r}")
        dt = np.dtype(self.endian + TYPES[vtype])
        need = count * dt.itemsize
        fmt = array.get("format", "ascii")
        if fmt == "ascii":
            values = np.array((array.text or "").split(), dtype=np.float64)
            if values.size != count:
                raise InputError(
                    f"{self.what}: the extent needs {count} values but there are {values.size}"
                )
            return values.astype(dt.newbyteorder("="))
        if fmt == "binary":
            raw = self._from_base64((array.text or "").encode("ascii"), need)
        elif fmt == "appended":
            raw = self._appended(int(array.get("offset", "0")), need)
        else:
            raise InputError(f"{self.what}: unknown DataArray format {fmt!r}")
        return native(np.frombuffer(raw, dtype=dt))

    def _appended(self, offset: int, need: int) -> bytes:
        if self.appended is None:
            raise InputError(f"{self.what}: appended DataArray but no <AppendedData>")
        if offset < 0 or offset >= len(self.appended):
            raise InputError(f"{self.what}: appended offset {offset} lies outside the data")
        data = self.appended[offset:]
        if self.appended_base64:
            end = data.find(b"<")
            return self._from_base64(data[: end if end >= 0 else len(data)], need)
        if self.compressor is None:
            h = self.header.itemsize
            return self._uncompressed(data[: h + need], need)
        return self._compressed(lambda s, c: data[s : s + c], need)


def _split(blob: bytes, what: str) -> tuple[bytes, bytes | None, str]:
    """The XML text (with ``<AppendedData>`` left out) and the appended bytes after ``_``."""
    if b"<!DOCTYPE" in blob[:4096] or b"<!ENTITY" in blob[:4096]:
        raise InputError(f"{what}: documents with a DOCTYPE are not accepted")
    i = blob.find(b"<AppendedData")
    if i < 0:
        return blob, None, "raw"
    tag_end = blob.find(b">", i)
    start = blob.find(b"_", tag_end)
    if tag_end < 0 or start < 0:
        raise InputError(f"{what}: <AppendedData> without its '_' marker")
    tag = ET.fromstring(blob[i : tag_end + 1].rstrip(b"/>") + b"/>")
    return blob[:i] + b"</VTKFile>", blob[start + 1 :], tag.get("encoding", "raw")


def _ints(text: str | None, n: int, what: str, name: str) -> list[int]:
    try:
        v = [int(x) for x in (text or "").split()]
    except ValueError:
        v = []
    if len(v) != n:
        raise InputError(f"{what}: {name} must be {n} integers, got {text!r}")
    return v


def _floats(text: str | None, n: int, default: list[float]) -> np.ndarray:
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        v = np.array(text.split(), dtype=float)
    except ValueError:
        return np.asarray(default, dtype=float)
    return v if v.size == n and np.all(np.isfinite(v)) else np.asarray(default, dtype=float)


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a VTK XML ImageData file as a :class:`Volume` (its active point scalars)."""
    path = Path(path)
    what = f"cannot read VTK ImageData {path}"
    with reading(f"VTK ImageData {path}"):
        xml, appended, encoding = _split(path.read_bytes(), what)
        root = ET.fromstring(xml)
        if root.tag != "VTKFile" or root.get("type") != "ImageData":
            raise InputError(f"{what}: not a VTKFile of type ImageData")
        doc = _Doc(root, appended, encoding, what)
        image = root.find("ImageData")
        if image is None:
            raise InputError(f"{what}: no <ImageData> element")
        whole = _ints(image.get("WholeExtent"), 6, what, "WholeExtent")
        data, cells = _assemble(doc, image, whole, what)
    spacing = _floats(image.get("Spacing"), 3, [1, 1, 1])
    direction = _floats(image.get("Direction"), 9, [1, 0, 0, 0, 1, 0, 0, 0, 1]).reshape(3, 3)
    data, sp, note = to_world_axes(data, direction * np.abs(spacing)[None, :])
    meta = {"format": "vti", "compressor": doc.compressor or "none"}
    if cells:
        meta["values"] = "cell data"
    if note:
        meta["orientation"] = note
    return Volume(data, spacing=tuple(s or 1.0 for s in sp), name=path.name, meta=meta)


def _pick_array(piece: ET.Element) -> tuple[ET.Element | None, bool]:
    for section, cells in (("PointData", False), ("CellData", True)):
        node = piece.find(section)
        if node is None:
            continue
        arrays = node.findall("DataArray")
        if not arrays:
            continue
        active = node.get("Scalars")
        chosen = next((a for a in arrays if a.get("Name") == active), arrays[0])
        return chosen, cells
    return None, False


def _assemble(doc: _Doc, image: ET.Element, whole: list[int], what: str):
    pieces = image.findall("Piece")
    if not pieces:
        raise InputError(f"{what}: no <Piece> in <ImageData>")
    found = []
    for piece in pieces:
        ext = _ints(piece.get("Extent"), 6, what, "Extent")
        array, cells = _pick_array(piece)
        if array is None:
            raise InputError(f"{what}: a piece has no point or cell data arrays")
        comps = int(array.get("NumberOfComponents", "1"))
        if comps != 1:
            raise InputError(f"{what}: {array.get('Name')} has {comps} components; need 1")
        sub = 0 if cells else 1
        dims = check_dims([ext[2 * k + 1] - ext[2 * k] + sub for k in range(3)], what)
        found.append((ext, array, cells, dims))
    cells = found[0][2]
    sub = 0 if cells else 1
    wdims = check_dims([whole[2 * k + 1] - whole[2 * k] + sub for k in range(3)], what)
    # Pieces tile the whole extent: check that before allocating it.
    if sum(int(np.prod(d)) for *_, d in found) != int(np.prod(wdims)):
        raise InputError(f"{what}: the pieces do not fill WholeExtent {whole}")
    out = None
    for ext, array, _, pdims in found:
        values = doc.data(array, int(np.prod(pdims))).reshape(pdims[::-1])
        if len(found) == 1 and pdims == wdims:
            return values, cells
        if out is None:
            out = np.zeros(wdims[::-1], dtype=values.dtype)
        o = [ext[2 * k] - whole[2 * k] for k in range(3)]
        if any(v < 0 for v in o) or any(o[k] + pdims[k] > wdims[k] for k in range(3)):
            raise InputError(f"{what}: piece extent {ext} lies outside WholeExtent {whole}")
        out[o[2] : o[2] + pdims[2], o[1] : o[1] + pdims[1], o[0] : o[0] + pdims[0]] = values
    return out, cells


def _sniff(head: bytes) -> bool:
    s = head.lstrip()
    return (s.startswith(b"<?xml") or s.startswith(b"<VTKFile")) and b'"ImageData"' in head


FORMAT = Format(
    name="vti",
    description="VTK XML ImageData (ascii, binary, appended; zlib or lzma compressed)",
    extensions=(".vti",),
    sniff=_sniff,
    read=read,
)
