"""Shrinking volumes that are too large for the GPU: integer block averaging, announced.

A volume whose largest axis exceeds the 3-D texture limit (``GL_MAX_3D_TEXTURE_SIZE``), a
``--max-size``, or whose texture would exceed a memory budget is averaged over blocks of
``f`` voxels per axis (finite values only, so NaN/Inf stay masked) and keeps its physical box:
the spacing grows by ``dims / new dims``. Integer data is rounded back to its type. The caller
is warned (:class:`~mspp.errors.MsppWarning`) with what was done.
"""

from __future__ import annotations

import math
import mmap
import os
import warnings
from dataclasses import replace

import numpy as np

from .errors import InputError, MsppWarning
from .scene import Volume


def _strided_sum(a: np.ndarray, f: int, dtype) -> np.ndarray:
    """Sums of ``f`` consecutive columns of the 2-D ``a`` (the last block may be shorter), as
    ``f`` strided vector adds: far faster than ``np.add.reduceat`` over short blocks."""
    out = a[:, ::f].astype(dtype)
    for j in range(1, f):
        part = a[:, j::f]
        out[:, : part.shape[1]] += part
    return out


class Shrinker:
    """Block averaging of a volume fed as a stream of voxels in file order (x fastest, then y,
    then z), so a reader can downsample while it decodes: memory is the output array and a few
    rows, never the whole input.

    ``feed`` takes flat pieces of any length; :attr:`out` is complete once ``nx * ny * nz``
    values have been fed. With factors 1 the values are copied into :attr:`out` unchanged.
    Blocks average their finite values only (a block with none stays NaN); integer data is
    rounded back to its type, float data comes out as float32 when shrunk.
    """

    ROWS = 1 << 21
    """Values converted to float64 at a time."""

    def __init__(self, dims, dtype, factors=(1, 1, 1)):
        self.dims = nx, ny, nz = tuple(int(d) for d in dims)
        self.dtype = np.dtype(dtype).newbyteorder("=")
        self.factors = fx, fy, fz = tuple(int(f) for f in factors)
        if min(fx, fy, fz) < 1:
            raise InputError(f"downsampling factors must be positive, got {factors}")
        self.shape = (-(-nz // fz), -(-ny // fy), -(-nx // fx))
        self.identity = (fx, fy, fz) == (1, 1, 1)
        self.is_float = self.dtype.kind == "f"
        out_dtype = self.dtype if self.identity or not self.is_float else np.dtype(np.float32)
        self.out = np.empty(self.shape, dtype=out_dtype)
        self.done = 0  # values fed
        self._row = 0  # complete rows consumed
        if not self.identity:
            self._flat = None
            self._rest = np.empty(0, dtype=self.dtype)
            self._acc = np.zeros(self.shape[1:])
            self._cnt = np.zeros(self.shape[1:])
        else:
            self._flat = self.out.reshape(-1)

    @property
    def total(self) -> int:
        return math.prod(self.dims)

    def feed(self, values: np.ndarray) -> None:
        """Append ``values`` (1-D, the volume's dtype) to the stream."""
        n = values.size
        if self.done + n > self.total:
            raise InputError(f"more than the {self.total} voxels of the volume")
        if self._flat is not None:
            self._flat[self.done : self.done + n] = values
            self.done += n
            return
        nx = self.dims[0]
        if self._rest.size:
            values = np.concatenate([self._rest, values])
        whole = values.size - values.size % nx
        step = max(nx, self.ROWS - self.ROWS % nx)
        for i in range(0, whole, step):
            self._rows(values[i : min(i + step, whole)].reshape(-1, nx))
        self._rest = values[whole:].copy()
        self.done += n

    def _rows(self, rows: np.ndarray) -> None:
        _, ny, nz = self.dims
        fx, fy, fz = self.factors
        r = self._row  # the volume's row index of rows[0]
        while rows.shape[0]:
            z, y0 = divmod(r, ny)
            piece, rows = rows[: ny - y0], rows[ny - y0 :]
            if self.is_float:
                v = piece.astype(np.float64)
                ok = np.isfinite(v)
                v[~ok] = 0.0
                sources = ((v, self._acc), (ok, self._cnt))
            else:  # exact integer sums; the counts follow from the block sizes (_emit)
                sources = ((piece, self._acc),)
            for src, acc in sources:
                xs = _strided_sum(src, fx, np.float64 if src.dtype.kind == "f" else np.int64)
                # piece row i belongs to output row (y0 + i) // fy
                p = y0 % fy
                for j in range(fy):
                    i0 = (j - p) % fy
                    part = xs[i0::fy]
                    first = (y0 + i0) // fy
                    acc[first : first + part.shape[0]] += part
            r += piece.shape[0]
            if y0 + piece.shape[0] == ny and ((z + 1) % fz == 0 or z == nz - 1):
                self._emit(z // fz)
        self._row = r

    def _emit(self, k: int) -> None:
        if not self.is_float:
            (nx, ny, nz), (fx, fy, fz) = self.dims, self.factors
            wx = np.minimum(fx, nx - np.arange(0, nx, fx))
            wy = np.minimum(fy, ny - np.arange(0, ny, fy))
            self._cnt[:] = min(fz, nz - k * fz) * wy[:, None] * wx[None, :]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(self._cnt > 0, self._acc / np.maximum(self._cnt, 1), np.nan)
        self.out[k] = mean if self.is_float else np.rint(mean).astype(self.out.dtype)
        self._acc[:] = 0.0
        self._cnt[:] = 0.0


def downsample(volume: Volume, factors: tuple[int, int, int]) -> Volume:
    """Average ``volume`` over blocks of ``factors = (fx, fy, fz)`` voxels.

    The last block on an axis may be shorter; it averages the voxels it has. Non-finite values
    are left out of the averages (a block with none finite stays NaN).
    """
    data = volume.data
    shrink = Shrinker(volume.dims, data.dtype, factors)
    if shrink.identity:
        return volume
    nz, ny, nx = data.shape
    per = max(1, Shrinker.ROWS // (nx * ny))
    mapped = _file_map(data)
    # z slabs of a view whose z stride is the largest lie together in the file: their pages
    # are let go every RELEASE_BYTES; any other view's slab may touch the whole file
    st = [abs(x) for x in getattr(data, "strides", (0, 0, 0))]  # a lazy array: read by slabs
    every = RELEASE_BYTES if st[0] >= st[1] >= st[2] else 0
    read = 0
    if hasattr(data, "slabs"):  # a lazy array: whole chunks along z at a time
        for _, _, slab in data.slabs():
            for k in range(0, slab.shape[0], per):
                shrink.feed(np.asarray(slab[k : k + per], dtype=shrink.dtype).reshape(-1))
        return shrunk(volume, shrink.out)
    for k in range(0, nz, per):  # slabs: memory stays at a few rows in float64
        shrink.feed(np.asarray(data[k : k + per], dtype=shrink.dtype).reshape(-1))
        read += per * ny * nx * data.dtype.itemsize
        if mapped is not None and read >= every:  # out of this process, still in the cache
            mapped.madvise(mmap.MADV_DONTNEED)
            read = 0
    return shrunk(volume, shrink.out)


RELEASE_BYTES = 32 * 2**20
"""Bytes of a memory-mapped file read between letting its pages go (:func:`downsample`)."""


def _file_map(a: np.ndarray) -> mmap.mmap | None:
    """The read-only file mapping under ``a`` (a memory-mapped file's data, or a view of it),
    whose pages can be dropped once read; ``None`` when there is none."""
    while a is not None:
        m = a if isinstance(a, mmap.mmap) else getattr(a, "_mmap", None)
        if isinstance(m, mmap.mmap):
            readonly = getattr(a, "mode", "r") == "r" or isinstance(a, mmap.mmap)
            return m if readonly and hasattr(m, "madvise") and not m.closed else None
        a = getattr(a, "base", None) if not isinstance(a, memoryview) else a.obj
    return None


def shrunk(volume: Volume, data: np.ndarray, how: str = "") -> Volume:
    """``volume`` with ``data``, a block average of its own, keeping its physical box: the
    spacing grows by ``dims / new dims``; ``meta["downsampled"]`` says what was done."""
    old = np.asarray(volume.dims, dtype=np.float64)
    new = np.array(data.shape[::-1], dtype=np.float64)
    spacing = tuple(float(s) for s in np.asarray(volume.spacing) * old / new)
    meta = dict(volume.meta)
    meta["downsampled"] = f"{_dims(volume.dims)} -> {_dims(data.shape[::-1])}{how}"
    return replace(volume, data=data, spacing=spacing, meta=meta)


def _dims(d) -> str:
    return " x ".join(map(str, d))


def texture_bytes_per_voxel(dtype: np.dtype) -> int:
    """GPU bytes per voxel for data of ``dtype`` (see :func:`mspp.gpu.upload.plan_upload`)."""
    return 1 if np.dtype(dtype).itemsize == 1 else 2 if np.dtype(dtype).itemsize == 2 else 4


LOAD_REASON = "--max-size / memory budget"
"""What a volume downsampled while it is read exceeds (:func:`mspp.io.load`)."""


def fit_factor(
    dims, per_voxel: int, max_size: int | None = None, max_bytes: int | None = None
) -> int:
    """The smallest integer factor that brings every axis of ``dims`` to at most ``max_size``
    voxels and ``per_voxel`` bytes a voxel to at most ``max_bytes``."""
    f = 1
    while True:
        shape = [-(-d // f) for d in dims]
        too_big = max_size is not None and max(shape) > max_size
        too_heavy = max_bytes is not None and math.prod(shape) * per_voxel > max_bytes
        if not (too_big or too_heavy):
            return f
        f += 1
        if f > max(dims):
            raise InputError(f"cannot fit a volume of {_dims(dims)} into {max_bytes} bytes")


def announce(name: str, dims, new_dims, f: int, max_size, max_bytes, reason: str) -> None:
    """The one warning line that says a volume was downsampled, and why."""
    limits = []
    if max_size is not None:
        limits.append(f"{max_size} voxels per axis")
    if max_bytes is not None:
        limits.append(f"{max_bytes / 2**20:g} MiB")
    warnings.warn(
        f"{name}: {_dims(dims)} voxels exceed {reason or 'the limit'}"
        f" ({' and '.join(limits)}): downsampled by {f} to {_dims(new_dims)}",
        MsppWarning,
        stacklevel=3,
    )


def machine_budget() -> int:
    """The default memory budget, in bytes, for a volume read by the CLI: the render setting's
    default (``--max-memory``, 4096 MiB), at most half this machine's memory and half the
    address space a resource limit allows."""
    from .scene import RenderSettings

    budget = RenderSettings.max_volume_mib * 2**20
    try:
        budget = min(budget, os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2)
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        pass
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            budget = min(budget, soft // 2)
    except (ImportError, OSError, ValueError):  # pragma: no cover - not POSIX
        pass
    return max(budget, 2**20)


def fit(
    volume: Volume,
    max_size: int | None = None,
    max_bytes: int | None = None,
    reason: str = "",
) -> Volume:
    """``volume``, downsampled by the smallest integer factor that brings every axis to at
    most ``max_size`` voxels and its texture to at most ``max_bytes``; warns when it shrinks.
    """
    dims = volume.dims
    per_voxel = texture_bytes_per_voxel(volume.data.dtype)
    data = volume.data
    stats = getattr(data, "stats", None)  # a lazy array: its one pass counted them
    if data.dtype.kind == "f" and (
        stats().nan + stats().inf > 0 if stats else not np.isfinite(data).all()
    ):
        per_voxel = 8  # masked: value and validity (plan_upload)
    try:
        f = fit_factor(dims, per_voxel, max_size, max_bytes)
    except InputError:
        raise InputError(f"cannot fit volume {volume.name} into {max_bytes} bytes") from None
    if f == 1:
        return volume
    out = downsample(volume, (f, f, f))
    announce(volume.name, dims, out.dims, f, max_size, max_bytes, reason)
    return out
