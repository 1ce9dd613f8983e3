"""VTK SLC (``.slc``) reader: the 8-bit volume format of VolVis, as VTK's vtkSLCReader reads it.

Layout: ``11111``, then ``nx ny nz bits``, ``sx sy sz``, ``unit origin modality compression``
as text, an icon (``w h X`` and three ``w * h`` planes, red, green, blue), then ``nz`` slices,
each either ``nx * ny`` bytes or (compression 1) ``size X`` and ``size`` run-length encoded
bytes: a byte ``c`` with ``c & 0x7f`` = count, then that many literal bytes when ``c & 0x80``,
else one byte repeated count times; a zero count ends the slice.
"""

from __future__ import annotations

import mmap
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Volume
from ..resample import RELEASE_BYTES, Shrinker
from ._base import Format, ReadOptions, check_dims, map_file, reading, shrink_factor
from ._orient import spaced_volume

_NUMBER = re.compile(rb"\s*([-+0-9.eE]+|[-+]?(?:nan|inf(?:inity)?))", re.IGNORECASE)


class _Cursor:
    def __init__(self, blob: bytes, what: str):
        self.blob, self.pos, self.what = blob, 0, what
        self._released = 0

    def number(self, kind=int):
        m = _NUMBER.match(self.blob, self.pos)
        if m is None:
            raise InputError(f"{self.what}: expected a number at byte {self.pos}")
        self.pos = m.end()
        tok = m.group(1)
        try:
            return kind(tok)
        except ValueError:
            raise InputError(f"{self.what}: expected a number, got {tok[:20]!r}") from None

    def release(self) -> None:
        """Let the mapped pages read so far go every :data:`RELEASE_BYTES` (they stay in the
        page cache): the encoded slices do not add to the memory the volume takes."""
        if isinstance(self.blob, mmap.mmap) and self.pos - self._released >= RELEASE_BYTES:
            self.blob.madvise(mmap.MADV_DONTNEED)
            self._released = self.pos

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.blob):
            raise InputError(f"{self.what}: the file is truncated")
        out = self.blob[self.pos : self.pos + n]
        self.pos += n
        return out

    def expect_x(self, where: str) -> None:
        """The literal ``X`` that ends the icon and slice headers (fscanf's ``"%d X"``)."""
        while self.pos < len(self.blob) and self.blob[self.pos : self.pos + 1].isspace():
            self.pos += 1
        if self.blob[self.pos : self.pos + 1] != b"X":
            raise InputError(f"{self.what}: malformed {where} header")
        self.pos += 1


def decode_rle(src: bytes, size: int, what: str) -> np.ndarray:
    """Decode one run-length encoded slice of ``size`` bytes."""
    out = np.empty(size, dtype=np.uint8)
    i = o = 0
    n = len(src)
    while i < n:
        c = src[i]
        i += 1
        count = c & 0x7F
        if count == 0:
            break
        if o + count > size:
            raise InputError(f"{what}: a run-length slice decodes to more than {size} bytes")
        if c & 0x80:
            if i + count > n:
                raise InputError(f"{what}: a run-length slice is truncated")
            out[o : o + count] = np.frombuffer(src, np.uint8, count, i)
            i += count
        else:
            if i >= n:
                raise InputError(f"{what}: a run-length slice is truncated")
            out[o : o + count] = src[i]
            i += 1
        o += count
    if o != size:
        raise InputError(f"{what}: a run-length slice holds {o} of {size} bytes")
    return out


def read(path: Path, options: ReadOptions | None = None) -> Volume:
    """Read a ``.slc`` file as a :class:`Volume` (uint8): uncompressed slices in place (the
    file memory-mapped), run-length encoded ones decoded one at a time into the memory budget
    (downsampled while read when the volume exceeds it)."""
    path = Path(path)
    what = f"cannot read SLC {path}"
    f = 1
    with reading(f"SLC {path}"):
        cur = _Cursor(map_file(path), what)
        if cur.number() != 11111:
            raise InputError(f"{what}: no 11111 magic number")
        dims = nx, ny, nz = check_dims([cur.number() for _ in range(3)], what)
        bits = cur.number()
        if bits != 8:
            raise InputError(f"{what}: {bits} bits per voxel; SLC volumes have 8")
        spacing = [cur.number(float) for _ in range(3)]
        _unit, _origin, _modality, compression = (cur.number() for _ in range(4))
        if compression not in (0, 1):
            raise InputError(f"{what}: unknown compression {compression}")
        iw, ih = cur.number(), cur.number()
        cur.expect_x("icon")
        cur.take(3 * iw * ih)
        plane = nx * ny
        if compression == 0:
            if nz * plane > len(cur.blob) - cur.pos:
                raise InputError(f"{what}: the header's dims need {nz * plane} bytes of slices")
            out = np.frombuffer(cur.blob, np.uint8, nz * plane, cur.pos).reshape(nz, ny, nx)
        else:
            # a run of 2 bytes expands to 127 at most
            if nz * plane * 2 > (len(cur.blob) - cur.pos) * 127:
                raise InputError(f"{what}: the file is too short for {nz} slices of {nx} x {ny}")
            f = shrink_factor(dims, np.uint8, options)
            sink = Shrinker(dims, np.uint8, (f, f, f))
            for z in range(nz):
                size = cur.number()
                cur.expect_x(f"slice {z}")
                sink.feed(decode_rle(cur.take(size), plane, what))
                cur.release()
            out = sink.out
    return spaced_volume(out, spacing, dims, f, options, path.name, {"format": "slc"})


FORMAT = Format(
    name="slc",
    description="VTK SLC (VolVis 8-bit, raw or run-length encoded)",
    extensions=(".slc",),
    sniff=lambda head: head.lstrip().startswith(b"11111"),
    read=read,
)
