"""VTK XML ImageData (``.vti``) reader, written with the standard library: the point (or cell)
scalars of every piece, in ``ascii``, ``binary`` (base64) or ``appended`` (raw or base64) form,
uncompressed or compressed with zlib or lzma, UInt32 or UInt64 block headers, either byte order.

The file is memory-mapped. The XML before ``<AppendedData>`` is parsed with ElementTree
(documents with a DOCTYPE are refused, so no entity can expand); appended bytes are read from
the map by offset, raw ones in place. Values are streamed into the result
(:func:`~._base.fill`): compressed blocks are inflated one at a time, never past the size their
header declares, and a volume beyond the memory budget is downsampled while it is read.
"""

from __future__ import annotations

import base64
import binascii
import xml.etree.ElementTree as ET
from collections.abc import Iterator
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
    check_part,
    check_text,
    exact_size,
    fill,
    inflate_block,
    map_file,
    native,
    reading,
    shrink_factor,
    text_values,
)
from ._orient import signed_spacing, to_world_axes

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
B64_CHUNK = 1 << 22
"""Base64 characters decoded at a time (a multiple of 4)."""


def _b64(text, what: str) -> bytes:
    try:
        return base64.b64decode(bytes(text), validate=False)
    except (binascii.Error, ValueError) as exc:
        raise InputError(f"{what}: bad base64 data ({exc})") from None


def _b64_pieces(text, what: str) -> Iterator[bytes]:
    """The decoded bytes of base64 ``text`` (whitespace already removed), a chunk at a time."""
    for i in range(0, len(text), B64_CHUNK):
        yield _b64(text[i : i + B64_CHUNK], what)


class _Doc:
    """The parts of a VTKFile that decoding a DataArray needs."""

    def __init__(self, root: ET.Element, blob, start: int | None, encoding: str, what: str):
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
        self.blob, self.start = blob, start  # the file, where appended data starts
        self.appended_base64 = encoding == "base64"

    # -- the binary block layout --------------------------------------------------------------

    def _ints(self, blob, n: int) -> list[int]:
        h = self.header.itemsize
        if len(blob) < n * h:
            kind = "compressed data header" if self.compressor else "data block"
            raise InputError(f"{self.what}: {kind} is truncated")
        return [int(x) for x in np.frombuffer(blob, self.header, count=n)]

    def _blocks(self, head, body, need: int) -> Iterator[bytes]:
        """The decompressed bytes of the blocks in ``body`` that ``head`` describes
        (``[n, block, last, sizes...]``), each inflated no further than its declared size."""
        (nblocks,) = self._ints(head, 1)
        if nblocks > need + 1:
            raise InputError(f"{self.what}: header claims {nblocks} compressed blocks")
        _, block, last, *sizes = self._ints(head, 3 + nblocks)
        total = 0 if nblocks == 0 else block * (nblocks - 1) + (last or block)
        exact_size(need, total, self.what)
        pos = 0
        for i, csize in enumerate(sizes):
            expect = last if i == nblocks - 1 and last else block
            chunk = body[pos : pos + csize]
            check_fits(expect, len(chunk), self.what, compressed=True)
            got = 0
            for piece in inflate_block(chunk, self.compressor, expect):
                got += len(piece)
                yield piece
            if got != expect:
                raise InputError(
                    f"{self.what}: {self.compressor} block {i} holds {got} bytes, not {expect}"
                )
            pos += csize

    def _from_base64(self, text, need: int) -> tuple[Iterator[bytes], int]:
        """The bytes of a base64 DataArray (header, then data, encoded together or each on
        its own) and how many header bytes come first."""
        text = b"".join(bytes(text).split())
        h = self.header.itemsize
        n0 = -(-h // 3) * 4
        if self.compressor is None:
            if len(text) >= n0 and text[n0 - 1 : n0] == b"=":  # header encoded on its own
                (nbytes,) = self._ints(_b64(text[:n0], self.what), 1)
                exact_size(need, nbytes, self.what)
                return _b64_pieces(text[n0:], self.what), 0
            (nbytes,) = self._ints(_b64(text[:n0], self.what), 1)
            exact_size(need, nbytes, self.what)
            return _b64_pieces(text, self.what), h
        (nblocks,) = self._ints(_b64(text[:n0], self.what), 1)
        if nblocks > need + 1:
            raise InputError(f"{self.what}: header claims {nblocks} compressed blocks")
        n = -(-((3 + nblocks) * h) // 3) * 4
        head = _b64(text[:n], self.what)[: (3 + nblocks) * h]
        return self._blocks(head, _b64(text[n:], self.what), need), 0

    def pieces(self, array: ET.Element, count: int) -> tuple[Iterator[bytes], np.dtype, int]:
        """The bytes of one DataArray of ``count`` values, their dtype and the header bytes
        that come first."""
        vtype = array.get("type", "")
        if vtype not in TYPES:
            raise InputError(f"{self.what}: unsupported DataArray type {vtype!r}")
        dt = np.dtype(self.endian + TYPES[vtype])
        need = count * dt.itemsize
        fmt = array.get("format", "ascii")
        if fmt == "ascii":
            check_text(count, len(array.text or ""), self.what)
            return text_values(array.text or "", dt, count, self.what), dt.newbyteorder("="), 0
        if fmt == "binary":
            pieces, skip = self._from_base64((array.text or "").encode("ascii"), need)
        elif fmt == "appended":
            pieces, skip = self._appended(int(array.get("offset", "0")), need)
        else:
            raise InputError(f"{self.what}: unknown DataArray format {fmt!r}")
        return pieces, dt, skip

    def _appended(self, offset: int, need: int) -> tuple[Iterator[bytes], int]:
        if self.start is None:
            raise InputError(f"{self.what}: appended DataArray but no <AppendedData>")
        begin = self.start + offset
        if offset < 0 or begin >= len(self.blob):
            raise InputError(f"{self.what}: appended offset {offset} lies outside the data")
        if self.appended_base64:
            end = self.blob.find(b"<", begin)
            return self._from_base64(self.blob[begin : end if end >= 0 else len(self.blob)], need)
        data = memoryview(self.blob)[begin:]  # in place: no copy of the file
        h = self.header.itemsize
        if self.compressor is None:
            (nbytes,) = self._ints(data, 1)
            exact_size(need, nbytes, self.what)
            exact_size(need, min(need, len(data) - h), self.what)
            return iter([data[h : h + need]]), 0
        (nblocks,) = self._ints(data, 1)
        hlen = (3 + min(nblocks, need + 1)) * h
        return self._blocks(data[:hlen], data[hlen:], need), 0


def _split(blob, what: str) -> tuple[bytes, int | None, str]:
    """The XML text (with ``<AppendedData>`` left out), where the appended bytes start (after
    the ``_`` marker; ``None`` when there are none) and their encoding."""
    i = blob.find(b"<AppendedData")
    xml = bytes(blob[: i if i >= 0 else len(blob)])
    if b"<!DOCTYPE" in xml or b"<!ENTITY" in xml:
        raise InputError(f"{what}: documents with a DOCTYPE are not accepted")
    if i < 0:
        return xml, None, "raw"
    tag_end = blob.find(b">", i)
    start = blob.find(b"_", tag_end)
    if tag_end < 0 or start < 0:
        raise InputError(f"{what}: <AppendedData> without its '_' marker")
    tag = ET.fromstring(bytes(blob[i : tag_end + 1]).rstrip(b"/>") + b"/>")
    return xml + b"</VTKFile>", start + 1, tag.get("encoding", "raw")


def _ints(text: str | None, n: int, what: str, name: str) -> list[int]:
    try:
        v = [int(x) for x in (text or "").split()]
    except ValueError:
        v = []
    if len(v) != n:
        raise InputError(f"{what}: {name} must be {n} integers, got {text!r}")
    return v


def _floats(text: str | None, n: int, default: float) -> np.ndarray:
    """``n`` numbers; ``default`` for each when the attribute is absent, NaN for each when it
    is malformed (then repaired, and said, by :func:`~._orient.signed_spacing`)."""
    if text is None:
        return np.full(n, default)
    try:
        v = np.array(text.split(), dtype=float)
    except ValueError:
        v = np.empty(0)
    return v if v.size == n else np.full(n, np.nan)


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a VTK XML ImageData file as a :class:`Volume` (its active point scalars)."""
    path = Path(path)
    what = f"cannot read VTK ImageData {path}"
    with reading(f"VTK ImageData {path}"):
        blob = map_file(path)
        xml, start, encoding = _split(blob, what)
        root = ET.fromstring(xml)
        if root.tag != "VTKFile" or root.get("type") != "ImageData":
            raise InputError(f"{what}: not a VTKFile of type ImageData")
        doc = _Doc(root, blob, start, encoding, what)
        image = root.find("ImageData")
        if image is None:
            raise InputError(f"{what}: no <ImageData> element")
        whole = _ints(image.get("WholeExtent"), 6, what, "WholeExtent")
        data, cells, f, dims = _assemble(doc, image, whole, what, options)
    meta = {"format": "vti", "compressor": doc.compressor or "none"}
    flips, spacing, notes = signed_spacing(_floats(image.get("Spacing"), 3, 1.0), dims, path.name)
    direction = _floats(image.get("Direction"), 9, np.nan).reshape(3, 3)
    if not np.all(np.isfinite(direction)) or abs(np.linalg.det(direction)) < 1e-6:
        if image.get("Direction") is not None:
            notes.append(f"Direction {image.get('Direction')!r} not usable: axes as stored")
        direction = np.eye(3)
    if f > 1:  # the same box, larger voxels
        grow, meta["downsampled"] = announce_shrunk(path.name, dims, data, f, options)
        spacing = tuple(float(x) for x in np.asarray(spacing) * grow)
    signs = np.ones(3) if flips is None else np.sign(np.diag(flips))
    data, sp, note = to_world_axes(data, direction * (signs * spacing)[None, :])
    if cells:
        meta["values"] = "cell data"
    if note:
        meta["orientation"] = note
    if notes:
        meta["spacing"] = "; ".join(notes)
    return Volume(data, spacing=sp, name=path.name, meta=meta)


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


def _assemble(doc: _Doc, image: ET.Element, whole: list[int], what: str, options):
    """The volume ``[z][y][x]``, whether it is cell data, the factor it was shrunk by and its
    dims in the file. One piece is streamed into the budget; several are put together at full
    size, which must fit the budget."""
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
    if len(found) == 1 and found[0][3] == wdims:
        values, f = _values(doc, found[0][1], wdims, options, what)
        return values, cells, f, wdims
    out = None
    for ext, array, _, pdims in found:
        o = [ext[2 * k] - whole[2 * k] for k in range(3)]
        if any(v < 0 for v in o) or any(o[k] + pdims[k] > wdims[k] for k in range(3)):
            raise InputError(f"{what}: piece extent {ext} lies outside WholeExtent {whole}")
        values, _ = _values(doc, array, pdims, None, what)
        if out is None:
            nbytes = int(np.prod(wdims)) * values.dtype.itemsize
            part = f"a volume of {len(found)} pieces ({' x '.join(map(str, wdims))})"
            check_part(nbytes, options, what, part)
            out = np.zeros(wdims[::-1], dtype=values.dtype)
        out[o[2] : o[2] + pdims[2], o[1] : o[1] + pdims[1], o[0] : o[0] + pdims[0]] = values
    return out, cells, 1, wdims


def _values(doc: _Doc, array: ET.Element, dims, options, what: str):
    """One DataArray as ``[z][y][x]`` and the factor it was shrunk by; raw appended data
    stays in the mapped file (a copy only to put it in native byte order)."""
    count = int(np.prod(dims))
    pieces, dt, skip = doc.pieces(array, count)
    if array.get("format") == "appended" and doc.compressor is None and not doc.appended_base64:
        (block,) = pieces  # in the mapped file: beyond the budget, load() downsamples it
        values = np.frombuffer(block, dtype=dt, count=count).reshape(dims[::-1])
        return (native(values) if shrink_factor(dims, dt, options) == 1 else values), 1
    name = f"{doc.compressor} data" if doc.compressor else "data"
    return fill(pieces, dt, dims, options, what, skip=skip, name=name)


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
