"""What every reader shares: the format record, reader options, size limits and bounded
decompression, so that no header can make a reader allocate more than the file can hold.

A reader never trusts a header's dims: :func:`check_dims` refuses zero, negative and absurd
sizes, and every reader compares the bytes the dims need with the bytes the file has (raw data)
or could expand to (compressed data, :data:`MAX_RATIO`) before it allocates anything.
"""

from __future__ import annotations

import bz2
import json
import logging
import lzma
import math
import mmap
import re
import stat
import warnings
import zlib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, MsppError, MsppWarning

MAX_VOXELS = 2**36
"""More voxels than any volume mspp can render (a 4096^3 volume is 2**36): refused outright."""

MAX_RATIO = 1100
"""Deflate (zlib, gzip) expands at most ~1032:1; compressed data claiming more is refused."""

DTYPES = {
    "uint8": np.uint8,
    "int8": np.int8,
    "uint16": np.uint16,
    "int16": np.int16,
    "uint32": np.uint32,
    "int32": np.int32,
    "float32": np.float32,
    "float64": np.float64,
}
"""The dtype names the raw reader and sidecars accept."""


@dataclass(frozen=True)
class ReadOptions:
    """Options for formats whose files do not describe themselves (raw) and overrides.

    Parameters
    ----------
    dims : tuple of int, optional
        Raw data: voxel counts ``(nx, ny, nz)``.
    dtype : str, optional
        Raw data: one of :data:`DTYPES`.
    endian : {"little", "big"}, optional
        Raw data byte order (default little).
    header_bytes : int, optional
        Raw data: bytes to skip at the start of the file (default 0).
    spacing : tuple of float, optional
        Voxel size ``(sx, sy, sz)``; for raw data the spacing, for any other format an override
        of what the header says.
    max_size, max_bytes : int, optional
        The limits :func:`mspp.io.load` fits the volume into; a reader that decodes a stream
        (:func:`decode_stream`) downsamples while it decodes, so a small file that expands to
        a huge volume never needs the huge volume's memory.
    level : int, optional
        OME-Zarr: the multiscales level to read (default 0, the full resolution).
    missing_chunks : {"error", "fill"}
        Zarr: refuse a store that lacks chunks (default), or read them as the fill value (a
        writer that leaves empty chunks out).
    lazy : bool
        Zarr: read nothing but the metadata now; the volume holds a
        :class:`~mspp.lazy.LazyArray` whose bricks are read from their chunks when drawn
        (``max_bytes`` then bounds the renderer's brick pool, not the read).
    """

    dims: tuple[int, int, int] | None = None
    dtype: str | None = None
    endian: str | None = None
    header_bytes: int | None = None
    spacing: tuple[float, float, float] | None = None
    max_size: int | None = None
    max_bytes: int | None = None
    level: int | None = None
    missing_chunks: str = "error"
    lazy: bool = False

    @property
    def has_layout(self) -> bool:
        """True when the raw layout options (dims, dtype, ...) were given."""
        return any(v is not None for v in (self.dims, self.dtype, self.endian, self.header_bytes))


@dataclass(frozen=True)
class Format:
    """A file format: its name, how to recognise it and its reader.

    Attributes
    ----------
    name : str
        Short name shown by ``mspp info`` (``nrrd``, ``nifti``...).
    description : str
        One line for help texts and the README.
    extensions : tuple of str
        File name endings, lower case, with the dot (``.nii.gz`` included as one ending).
    sniff : callable
        ``sniff(head: bytes) -> bool`` on the first :data:`SNIFF_BYTES` of a file.
    read : callable
        ``read(path, options) -> Volume``.
    """

    name: str
    description: str
    extensions: tuple[str, ...]
    sniff: Callable[[bytes], bool]
    read: Callable
    folder: bool = False


SNIFF_BYTES = 1024


def check_dims(dims: Sequence[int], what: str) -> tuple[int, ...]:
    """Validate voxel counts from a header: positive integers with a sane product.

    Raises
    ------
    InputError
        Zero, negative or non-integer counts, or more than :data:`MAX_VOXELS` voxels.
    """
    out = []
    for d in dims:
        if isinstance(d, (float, np.floating)) and not float(d).is_integer():
            raise InputError(f"{what}: dims must be integers, got {list(dims)}")
        try:
            out.append(int(d))
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{what}: dims must be integers, got {list(dims)}") from None
    if any(d <= 0 for d in out):
        raise InputError(f"{what}: dims must be positive, got {' x '.join(map(str, out))}")
    n = math.prod(out)
    if n > MAX_VOXELS:
        raise InputError(
            f"{what}: dims {' x '.join(map(str, out))} = {n:.3g} voxels is more than any"
            f" volume mspp can hold ({MAX_VOXELS:.3g})"
        )
    return tuple(out)


def check_fits(need: int, have: int, what: str, compressed: bool = False) -> None:
    """Refuse when the header's dims need more bytes than the data could hold.

    ``have`` is the number of data bytes in the file; compressed data may expand by
    :data:`MAX_RATIO` at most.
    """
    limit = have * MAX_RATIO if compressed else have
    if need > limit:
        kind = "compressed bytes, which cannot expand to" if compressed else "bytes of data, not"
        raise InputError(
            f"{what}: the header's dims need {need} bytes but the file has {have} {kind} that"
        )


def exact_size(need: int, have: int, what: str) -> None:
    """Refuse when the data size differs from what the header's dims need."""
    if need != have:
        raise InputError(
            f"{what}: the header's dims need {need} bytes of data but there are {have}"
        )


MAX_ASPECT = 1e6
"""A box whose longest side is more than this many times its shortest cannot be drawn (the
thin side falls below float32's resolution of the long one): its spacing is not usable."""


def repair_spacing(
    spacing, dims: Sequence[int], name: str
) -> tuple[tuple[float, float, float], str]:
    """A usable spacing from what a file says, and what was changed ("" when nothing was).

    Each axis whose spacing is not a positive finite number (NaN, Inf, 0) takes the median
    of the usable axes (1 when none is); then, while the box ``dims * spacing`` has an aspect
    above :data:`MAX_ASPECT`, the axis furthest from that median takes it. The valid axes are
    kept. A change is announced with one :class:`~mspp.errors.MsppWarning`; the returned note
    is for ``mspp info`` (``meta["spacing"]``).
    """
    sp = [float(x) for x in spacing]
    ok = [math.isfinite(x) and x > 0 for x in sp]
    good = sorted(x for x, k in zip(sp, ok, strict=True) if k)
    med = good[(len(good) - 1) // 2] if good else 1.0
    notes = []
    for i in range(3):
        if not ok[i]:
            notes.append(f"{'xyz'[i]} {sp[i]:g} is not a spacing")
            sp[i] = med
    for _ in range(3):
        top = max(sp)
        ext = [d * (x / top) for d, x in zip(dims, sp, strict=True)]  # no overflow
        if max(ext) <= MAX_ASPECT * min(ext):
            break
        i = max(range(3), key=lambda k: abs(math.log(sp[k]) - math.log(med)))
        if sp[i] == med:
            break
        notes.append(f"{'xyz'[i]} {sp[i]:g} makes a box of aspect over {MAX_ASPECT:g}")
        sp[i] = med
    if not notes:
        return (sp[0], sp[1], sp[2]), ""
    old = ", ".join(f"{x:g}" for x in spacing)
    new = ", ".join(f"{x:g}" for x in sp)
    note = f"repaired: the file says {old} ({'; '.join(notes)}: taken as {med:g})"
    warnings.warn(f"{name}: spacing {new}, {note}", MsppWarning, stacklevel=3)
    return (sp[0], sp[1], sp[2]), note


IN_CHUNK = 1 << 20
OUT_CHUNK = 1 << 21
"""Compressed bytes read, and decompressed bytes produced, at a time by :func:`decode_stream`."""

DECODE_ERRORS = (zlib.error, OSError, EOFError, ValueError, lzma.LZMAError)
"""What the standard library's decompressors raise on corrupt data."""


def _inflate(fh, method: str, what: str) -> Iterator[bytes]:
    """The decompressed bytes of the rest of ``fh``, in pieces of at most :data:`OUT_CHUNK`
    (gzip: every member, one after the other; ``raw``: the bytes as they are)."""
    if method == "raw":
        while piece := fh.read(OUT_CHUNK):
            yield piece
        return
    if method in ("zlib", "gzip"):
        wbits = zlib.MAX_WBITS | (16 if method == "gzip" else 0)
        d, data = zlib.decompressobj(wbits), b""
        while True:
            if not data:
                data = fh.read(IN_CHUNK)
                if not data:
                    return
            out = d.decompress(data, OUT_CHUNK)
            data = d.unconsumed_tail
            if out:
                yield out
            if d.eof:
                # everything after the member (when the member ends exactly at OUT_CHUNK,
                # unconsumed_tail holds the same bytes again: adding it would repeat them)
                data = d.unused_data
                if method != "gzip" or not (data or (data := fh.read(IN_CHUNK))):
                    return
                d = zlib.decompressobj(wbits)
    d = bz2.BZ2Decompressor() if method == "bzip2" else lzma.LZMADecompressor()
    while not d.eof:
        data = fh.read(IN_CHUNK) if d.needs_input else b""
        if d.needs_input and not data:
            return
        out = d.decompress(data, OUT_CHUNK)
        if out:
            yield out


def inflate_block(data, method: str, expected: int) -> Iterator[bytes]:
    """The decompressed bytes of one compressed block ``data`` (``zlib`` or ``xz``), in pieces
    of at most :data:`OUT_CHUNK`, never more than ``expected + 1`` bytes in all (so a caller
    sees a block that expands too far without decoding it)."""
    d = zlib.decompressobj() if method == "zlib" else lzma.LZMADecompressor()
    left = expected + 1
    while left > 0 and not d.eof:
        out = d.decompress(data, min(OUT_CHUNK, left))
        data = d.unconsumed_tail if method == "zlib" else b""
        if not out and (not data if method == "zlib" else d.needs_input):
            return  # truncated: the caller counts the bytes
        left -= len(out)
        yield out


ACC_BYTES = 16
"""Bytes a :class:`~mspp.resample.Shrinker` keeps per voxel of one output slice (its float64
sums and counts)."""


def shrink_factor(dims, dtype, options: ReadOptions | None) -> int:
    """The factor a volume of ``dims`` (x, y, z) and ``dtype`` is block-averaged by while it is
    read, to fit the ``max_size`` and ``max_bytes`` of ``options`` (1: not at all). The
    shrinker's sums for one output slice may take a quarter of ``max_bytes`` at most: for a
    thin volume (one slice of 30000 x 30000) they would be many times the result."""
    from ..resample import fit_factor, texture_bytes_per_voxel

    options = options or ReadOptions()
    per_voxel = texture_bytes_per_voxel(dtype)
    f = fit_factor(dims, per_voxel, options.max_size, options.max_bytes)
    while f > 1 and options.max_bytes is not None and f <= max(dims):
        nx, ny, _ = (-(-d // f) for d in dims)
        if 4 * ACC_BYTES * nx * ny <= options.max_bytes:
            break
        f += 1
    return f


def check_part(nbytes: int, options: ReadOptions | None, what: str, part: str) -> None:
    """Refuse to decode ``part`` (one slice, one page, one piece, which a reader can only
    decode whole) when its ``nbytes`` exceed the memory budget.

    Raises
    ------
    InputError
        Saying how much memory it would take and which option gives it.
    """
    budget = (options or ReadOptions()).max_bytes
    if budget is not None and nbytes > budget:
        need = -(-nbytes // 2**20)
        raise InputError(
            f"{what}: {part} needs {need} MiB to decode, more than the memory budget of"
            f" {budget / 2**20:g} MiB; give --max-memory {need} or more if the machine has it"
        )


def fill(
    pieces: Iterator[bytes],
    dtype: np.dtype,
    dims,
    options: ReadOptions | None,
    what: str,
    *,
    skip: int = 0,
    name: str = "data",
    convert: Callable[[np.ndarray], np.ndarray] | None = None,
    out_dtype: np.dtype | None = None,
    rest: bool = False,
) -> tuple[np.ndarray, int]:
    """Fill the volume ``dims`` (x, y, z; x fastest) from ``pieces`` of bytes holding values of
    ``dtype`` (any byte order), after ``skip`` bytes; downsampled while it is filled to the
    ``max_size`` / ``max_bytes`` of ``options`` (:class:`~mspp.resample.Shrinker`), so memory
    stays at the result and a few megabytes, whatever the pieces add up to.

    ``convert`` maps each run of values to ``out_dtype`` (a rescale) before it is kept. With
    ``rest`` the pieces may go on after the volume (a 4-D file's other volumes): they are not
    read; else more bytes than the dims need are refused.

    Returns the array ``[z][y][x]`` and the factor it was shrunk by (1: not at all).

    Raises
    ------
    InputError
        Corrupt pieces, or pieces adding up to more (unless ``rest``) or fewer bytes than
        ``skip`` plus the dims need.
    """
    from ..resample import Shrinker

    dtype = np.dtype(dtype)
    out_dtype = dtype if out_dtype is None else np.dtype(out_dtype)
    f = shrink_factor(dims, out_dtype, options)
    sink = Shrinker(dims, out_dtype, (f, f, f))
    need = math.prod(dims) * dtype.itemsize
    got, pending = 0, b""
    try:
        for piece in pieces:
            if got + len(piece) > skip + need:
                if not rest:
                    raise InputError(
                        f"{what}: {name} holds more than the {need} bytes the dims need"
                    )
                piece = piece[: skip + need - got]
            start = max(0, skip - got)
            got += len(piece)
            if start < len(piece):
                buf = pending + piece[start:] if pending else piece[start:]
                whole = len(buf) - len(buf) % dtype.itemsize
                pending = bytes(buf[whole:])
                values = native(np.frombuffer(buf, dtype=dtype, count=whole // dtype.itemsize))
                sink.feed(values if convert is None else convert(values))
            if rest and got == skip + need:
                break
    except InputError:  # a ValueError too
        raise
    except DECODE_ERRORS as exc:
        raise InputError(f"{what}: corrupt {name} ({exc})") from None
    if got < skip + need:
        raise InputError(f"{what}: {name} is truncated: {max(0, got - skip)} of {need} bytes")
    return sink.out, f


def decode_stream(
    fh,
    method: str,
    dtype: np.dtype,
    dims,
    skip: int,
    options: ReadOptions | None,
    what: str,
    **kw,
) -> tuple[np.ndarray, int]:
    """Decompress the rest of ``fh`` (``gzip``, ``zlib``, ``bzip2``, ``xz``, or ``raw``: read
    as it is) into the volume ``dims`` (x, y, z) of ``dtype`` after ``skip`` decompressed bytes,
    downsampled while decoding (:func:`fill`, which takes the keywords ``kw``).

    Returns the array ``[z][y][x]`` and the factor it was shrunk by (1: not at all).
    """
    name = "data" if method == "raw" else f"{method} data"
    return fill(_inflate(fh, method, what), dtype, dims, options, what, skip=skip, name=name, **kw)


TEXT_CHUNK = 1 << 22
"""Characters of ASCII data parsed at a time by :func:`text_values`."""

_SPACE = re.compile(r"\s")
_SPACE_B = re.compile(rb"\s")


def check_text(count: int, have: int, what: str) -> None:
    """Refuse ASCII data of ``have`` characters that cannot hold ``count`` numbers (each needs
    a digit and a space), before anything is allocated for them."""
    if have < 2 * count - 1:
        raise InputError(f"{what}: the dims need {count} values but the text has {have} characters")


def _text_chunks(source, what: str) -> Iterator:
    """Pieces of ``source`` (``str``, ``bytes`` or a binary file) of about :data:`TEXT_CHUNK`
    characters, each ending where a word does."""
    if isinstance(source, (str, bytes)):
        space = _SPACE if isinstance(source, str) else _SPACE_B
        pos = 0
        while pos < len(source):
            m = space.search(source, pos + TEXT_CHUNK)
            end = m.start() if m else len(source)
            yield source[pos:end]
            pos = end
        return
    carry = b""
    while block := source.read(TEXT_CHUNK):
        buf = carry + block
        cut = max(buf.rfind(c) for c in (b" ", b"\n", b"\t", b"\r", b"\f", b"\v"))
        if len(buf) - cut > TEXT_CHUNK:  # no word is that long: do not gather it
            raise InputError(f"{what}: a word of over {TEXT_CHUNK} characters is not a number")
        if cut > 0:
            yield buf[:cut]
        carry = buf[max(cut, 0) :]
    if carry:
        yield carry


def text_values(source, dtype, count: int, what: str, exact: bool = False) -> Iterator[bytes]:
    """The first ``count`` numbers of ``source`` (``str``, ``bytes``, or a binary file read from
    where it stands) as bytes of ``dtype`` in native order, a chunk at a time (for
    :func:`fill`): never a Python object per value of the whole text, nor the whole file.

    With ``exact``, words after the ``count`` numbers are refused too (else they are not read).

    Raises
    ------
    InputError
        Fewer than ``count`` numbers, a word that is not a number, or a value that ``dtype``
        cannot hold (a fraction or an out-of-range value for an integer type, a float beyond
        float32 for float32): the data would change quietly.
    """
    dtype = np.dtype(dtype).newbyteorder("=")
    left = count
    for chunk in _text_chunks(source, what):
        words = chunk.split()
        if exact and len(words) > left:
            raise InputError(f"{what}: more values than the {count} the dims need")
        words = words[:left]
        if not words:
            continue
        try:
            v = np.array(words, dtype=np.float64)
        except ValueError:
            bad = next(w for w in words if not _is_number(w))
            raise InputError(f"{what}: {bad[:20]!r} is not a number") from None
        _check_holds(v, dtype, what)
        left -= v.size
        yield v.astype(dtype).tobytes()
        if left == 0 and not exact:
            return
    if left > 0:
        raise InputError(f"{what}: the dims need {count} values but there are {count - left}")


def _is_number(word) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _check_holds(v: np.ndarray, dtype: np.dtype, what: str) -> None:
    """Refuse values that ``dtype`` cannot hold (see :func:`text_values`)."""
    with np.errstate(invalid="ignore"):
        if dtype.kind in "ui":
            info = np.iinfo(dtype)
            bad = ~np.isfinite(v) | (v != np.round(v)) | (v < info.min) | (v > info.max)
        elif dtype.itemsize < 8:
            bad = np.isfinite(v) & (np.abs(v) > np.finfo(dtype).max)
        else:
            return
    if bad.any():
        x = float(v[np.argmax(bad)])
        raise InputError(f"{what}: the value {x:g} does not fit the data type {dtype}")


def announce_shrunk(name: str, dims, data: np.ndarray, f: int, options) -> tuple[np.ndarray, str]:
    """Say that a volume of ``dims`` was downsampled by ``f`` to ``data`` while it was read.

    Returns the factor by which each axis's spacing grows (x, y, z) and ``meta["downsampled"]``.
    """
    from ..resample import LOAD_REASON, announce

    new = data.shape[::-1]
    limits = options or ReadOptions()
    announce(name, dims, new, f, limits.max_size, limits.max_bytes, LOAD_REASON)
    grow = np.asarray(dims, dtype=np.float64) / new
    return grow, f"{' x '.join(map(str, dims))} -> {' x '.join(map(str, new))}, while decoding"


def native(a: np.ndarray) -> np.ndarray:
    """``a`` in native byte order (a copy only when it was not)."""
    if a.dtype.byteorder not in ("=", "|") and a.dtype.byteorder != _NATIVE:
        return a.astype(a.dtype.newbyteorder("="))
    return a


_NATIVE = "<" if np.little_endian else ">"


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def check_regular(path: Path, what: str, folder: bool = False) -> None:
    """Refuse a path that is not a regular file (or, with ``folder``, a folder) before anything
    opens it: opening a FIFO blocks until a writer comes, a device never ends.

    Raises
    ------
    InputError
        A missing path, or a FIFO, device or socket.
    """
    try:
        mode = Path(path).stat().st_mode
    except FileNotFoundError:
        raise InputError(f"{what} not found: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    if stat.S_ISREG(mode) or (folder and stat.S_ISDIR(mode)):
        return
    if stat.S_ISDIR(mode):
        raise InputError(f"{what} {path} is a directory, not a file")
    raise InputError(f"{what} {path} is {_kind(mode)}; give a regular file")


MAX_JSON_BYTES = 16 * 2**20
"""Transfer functions, sidecars and viewer scripts are small; a larger JSON file is refused."""


def read_json(path: Path, what: str):
    """Parse a small JSON file (a transfer function, a raw sidecar, a viewer script).

    Raises
    ------
    InputError
        Not a regular file, larger than :data:`MAX_JSON_BYTES`, not UTF-8, not JSON, or nested
        too deeply for the parser.
    """
    path = Path(path)
    check_regular(path, what)
    size = file_size(path)
    if size > MAX_JSON_BYTES:
        raise InputError(
            f"{what} {path} is {size / 2**20:.0f} MiB; JSON files up to"
            f" {MAX_JSON_BYTES // 2**20} MiB are read"
        )
    try:
        with open(path, "rb") as fh:
            text = fh.read(MAX_JSON_BYTES + 1).decode("utf-8")
        return json.loads(text)
    except RecursionError:
        raise InputError(f"cannot read {what} {path}: JSON nested too deeply") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"cannot read {what} {path}: {exc}") from None


def map_file(path: Path):
    """The file's bytes, memory-mapped read-only (``b""`` for an empty file, which cannot
    be mapped): read in place, never copied whole."""
    with open(path, "rb") as fh:
        try:
            return mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:
            return b""


def file_size(path: Path) -> int:
    """Size of ``path`` in bytes (``InputError`` when it cannot be read)."""
    try:
        return path.stat().st_size
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextmanager
def library_log(logger: str, prefix: str) -> Iterator[None]:
    """What a parser logs about the file it reads (nibabel fixing a zero pixdim, tifffile an
    offset out of the file): one :class:`~mspp.errors.MsppWarning` ``"{prefix}: {message}"``
    each, when the read succeeds, instead of the library's own lines on stderr (when it fails,
    its error says it all)."""
    log = logging.getLogger(logger)
    records, handlers, propagate = _Records(), log.handlers, log.propagate
    log.handlers, log.propagate = [records], False
    try:
        yield
    finally:
        log.handlers, log.propagate = handlers, propagate
    for m in dict.fromkeys(records.messages):
        warnings.warn(f"{prefix}: {m}", MsppWarning, stacklevel=4)


@contextmanager
def reading(what: str) -> Iterator[None]:
    """Turn any failure of a third-party parser into one :class:`InputError` line.

    mspp's own errors pass through unchanged; everything else (the ``ValueError``, ``KeyError``,
    ``struct.error``... that parsers raise on malformed input) becomes ``cannot read {what}``.
    """
    try:
        yield
    except MsppError:
        raise
    except MemoryError:
        raise InputError(f"cannot read {what}: not enough memory") from None
    except Exception as exc:
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"cannot read {what}: {detail}") from None
