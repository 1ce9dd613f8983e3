"""Lazy volumes: a chunked array (zarr, dask, an xarray DataArray over either) read only where
a frame needs it (ALGORITHMS.md §9, README *Bricks*).

A :class:`LazyArray` is a read-only ``[z][y][x]`` view of such an array that a
:class:`~mspp.scene.Volume` holds instead of a NumPy array. The renderer bricks a lazy volume
always; the executor cuts each brick it makes resident from the chunks under it
(:meth:`LazyArray.read`, through a cache of decoded chunks bounded in bytes), so bricks the
transfer function leaves empty are never read for drawing.

What planning needs about the whole volume, the value range, the NaN / Inf count, the sample
the ``auto`` window is chosen from and the empty-space grid's per-block min / max
(:func:`mspp.emptyspace.block_min_max`), comes from one pass over the array, z slab by z slab
of whole chunks (:meth:`LazyArray.stats`): every chunk is read once, there, with memory of
one slab (at most :data:`SLAB_BYTES`) and the small block grid. That pass is exact; a coarse
pyramid level cannot stand in for it, since a block average hides the extremes the occupancy
needs (a thin bright feature averaged away would leave its blocks "empty").

Neither zarr nor dask is imported here: the source only needs ``shape``, ``dtype``, ``chunks``
and NumPy basic indexing that returns something ``numpy.asarray`` takes.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InputError

__all__ = ["LazyArray", "LazyBricks", "LazyStats", "is_lazy", "lazy_volume"]

SLAB_BYTES = 64 * 2**20
"""Bytes of input the statistics pass reads at a time at most (whole chunks along z, at least
one chunk's height)."""

PIECE_BYTES = 4 * 2**20
"""Bytes of a slab the block min / max look at together (their padded copies and sliding
minima are a few times that)."""

CACHE_BYTES = 128 * 2**20
"""Decoded chunks a :class:`LazyArray` keeps for brick reads (a brick's ghost voxels lie in
its neighbours' chunks, which the next bricks read again)."""

SAMPLE_VOXELS = 4e6
"""The ``auto`` window's sample: every k-th voxel along each axis, about this many
(:meth:`mspp.scene.Volume._sample`)."""


def is_lazy(data) -> bool:
    """Whether ``data`` is a :class:`LazyArray`."""
    return isinstance(data, LazyArray)


def sample_step(size: int) -> int:
    """The stride of the ``auto`` window's sample of ``size`` voxels."""
    return max(1, round((size / SAMPLE_VOXELS) ** (1 / 3)))


@dataclass(frozen=True)
class LazyStats:
    """What one pass over a lazy array found (:meth:`LazyArray.stats`)."""

    range: tuple[float, float]  # finite min, max; (nan, nan) when none is finite
    nan: int
    inf: int
    sample: np.ndarray  # data[::k, ::k, ::k], k = sample_step(size)
    block_min: np.ndarray  # per grown block, float64, non-finite voxels as 0 (unrounded)
    block_max: np.ndarray


def _edges(chunks, n: int) -> np.ndarray:
    """Chunk boundaries along an axis of ``n`` voxels from a chunk size or dask's sizes."""
    if isinstance(chunks, int | np.integer):
        c = max(int(chunks), 1)
        return np.unique(np.append(np.arange(0, n, c), n))
    sizes = [int(x) for x in chunks]
    return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


class LazyArray:
    """A read-only ``[z][y][x]`` view of a chunked array, read region by region.

    Parameters
    ----------
    source : zarr.Array, dask.array.Array or array-like
        The array; indexed with tuples of slices and integers.
    axes : (int, int, int)
        The source's axes holding z, y and x.
    fixed : dict of int to int, optional
        An index for every other axis (each of size 1: a t or c axis).
    flip : (bool, bool, bool)
        Reverse z, y or x (an xarray coordinate that decreases).
    chunks : sequence, optional
        Chunk sizes per source axis (an int, or a sequence of sizes as dask gives them);
        default ``source.chunks``, else one chunk.
    cache_bytes : int
        Bytes of decoded chunks kept for brick reads (:data:`CACHE_BYTES`).
    label : str
        What the progress bar of the statistics pass names.
    """

    def __init__(
        self,
        source,
        axes: Sequence[int] = (0, 1, 2),
        fixed: dict | None = None,
        flip: Sequence[bool] = (False, False, False),
        chunks=None,
        cache_bytes: int = CACHE_BYTES,
        label: str = "volume",
    ) -> None:
        self.source, self.label = source, label
        self.axes = tuple(int(a) for a in axes)
        self.fixed = dict(fixed or {})
        self.flip = tuple(bool(f) for f in flip)
        shape = tuple(int(n) for n in source.shape)
        self.shape = tuple(shape[a] for a in self.axes)
        dtype = np.dtype(source.dtype)
        self.dtype = np.dtype(np.uint8) if dtype.kind == "b" else dtype
        chunks = getattr(source, "chunks", None) if chunks is None else chunks
        if chunks is None:
            chunks = shape
        self.edges = tuple(_edges(chunks[a], shape[a]) for a in self.axes)  # z, y, x
        self.cache_bytes = int(cache_bytes)
        self._cache: OrderedDict = OrderedDict()
        self._cached = 0
        self._stats: LazyStats | None = None
        self.chunk_reads = 0  # chunks decoded: for tests and statistics
        self.voxels_read = 0

    ndim = 3

    def __getstate__(self) -> dict:
        """Pickled (sent to another process) without the chunk cache."""
        state = dict(self.__dict__)
        state["_cache"], state["_cached"] = OrderedDict(), 0
        return state

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def nbytes(self) -> int:
        return self.size * self.dtype.itemsize

    @property
    def chunk_grid(self) -> tuple[int, int, int]:
        """Chunks along z, y and x."""
        return tuple(len(e) - 1 for e in self.edges)

    def __repr__(self) -> str:
        return f"LazyArray({type(self.source).__name__}, shape={self.shape}, dtype={self.dtype})"

    # -- reading -------------------------------------------------------------------------

    def _physical(self, lo, hi) -> tuple[list[int], list[int]]:
        """A logical region's box in the source's (unflipped) coordinates."""
        plo, phi = [], []
        for k in range(3):
            n = self.shape[k]
            a, b = (n - hi[k], n - lo[k]) if self.flip[k] else (lo[k], hi[k])
            plo.append(a)
            phi.append(b)
        return plo, phi

    def _source_read(self, plo, phi) -> np.ndarray:
        """The source's box ``plo..phi`` (z, y, x) as a ``[z][y][x]`` array, one indexing call
        (each chunk it touches decoded once)."""
        sel = [self.fixed.get(i, slice(None)) for i in range(len(self.source.shape))]
        for k, a in enumerate(self.axes):
            sel[a] = slice(plo[k], phi[k])
        part = np.asarray(self.source[tuple(sel)])
        kept = sorted(self.axes)
        part = part.transpose([kept.index(a) for a in self.axes])
        if part.dtype != self.dtype:
            part = part.astype(self.dtype)
        self.chunk_reads += math.prod(
            int(np.searchsorted(e, b, "left") - np.searchsorted(e, a, "right")) + 1
            for e, a, b in zip(self.edges, plo, phi, strict=True)
        )
        self.voxels_read += part.size
        return part

    def _chunk(self, idx: tuple[int, int, int]) -> np.ndarray:
        hit = self._cache.get(idx)
        if hit is not None:
            self._cache.move_to_end(idx)
            return hit
        lo = [int(self.edges[k][idx[k]]) for k in range(3)]
        hi = [int(self.edges[k][idx[k] + 1]) for k in range(3)]
        part = self._source_read(lo, hi)
        self._keep(idx, part)
        return part

    def _keep(self, idx, part: np.ndarray) -> None:
        """Cache chunk ``idx``, dropping the least recently used beyond the cache's bytes."""
        self._cache[idx] = part
        self._cached += part.nbytes
        while self._cached > self.cache_bytes and len(self._cache) > 1:
            _, old = self._cache.popitem(last=False)
            self._cached -= old.nbytes

    def _prefetch(self, ranges) -> None:
        """Read the chunks of ``ranges`` (chunk indices per axis) that the cache lacks in one
        call where they form a box (a brick's first read, or its row's next: indexing a zarr
        array costs milliseconds a call), each chunk still read once."""
        missing = [
            (iz, iy, ix)
            for iz in ranges[0]
            for iy in ranges[1]
            for ix in ranges[2]
            if (iz, iy, ix) not in self._cache
        ]
        if len(missing) < 2:
            return
        lo = [min(m[k] for m in missing) for k in range(3)]
        hi = [max(m[k] for m in missing) + 1 for k in range(3)]
        if math.prod(b - a for a, b in zip(lo, hi, strict=True)) != len(missing):
            return  # not a box: chunk by chunk
        plo = [int(self.edges[k][lo[k]]) for k in range(3)]
        phi = [int(self.edges[k][hi[k]]) for k in range(3)]
        box = self._source_read(plo, phi)
        for idx in missing:
            part = box[
                tuple(
                    slice(
                        int(self.edges[k][idx[k]]) - plo[k], int(self.edges[k][idx[k] + 1]) - plo[k]
                    )
                    for k in range(3)
                )
            ]
            self._keep(idx, part.copy())

    def read(self, lo: Sequence[int], hi: Sequence[int], cached: bool = True) -> np.ndarray:
        """Voxels ``lo .. hi`` (z, y, x; half-open) as a new ``[z][y][x]`` array: assembled
        from the chunks under the region (kept in the chunk cache), or with ``cached`` false
        read in one call past the cache."""
        lo = [max(0, int(a)) for a in lo]
        hi = [min(n, int(b)) for n, b in zip(self.shape, hi, strict=True)]
        if any(b <= a for a, b in zip(lo, hi, strict=True)):
            return np.zeros([max(0, b - a) for a, b in zip(lo, hi, strict=True)], self.dtype)
        plo, phi = self._physical(lo, hi)
        if not cached:
            out = self._source_read(plo, phi)
        else:
            out = np.empty([b - a for a, b in zip(plo, phi, strict=True)], dtype=self.dtype)
            ranges = [
                range(
                    int(np.searchsorted(self.edges[k], plo[k], "right")) - 1,
                    int(np.searchsorted(self.edges[k], phi[k], "left")),
                )
                for k in range(3)
            ]
            self._prefetch(ranges)
            for iz in ranges[0]:
                for iy in ranges[1]:
                    for ix in ranges[2]:
                        idx = (iz, iy, ix)
                        c0 = [int(self.edges[k][idx[k]]) for k in range(3)]
                        chunk = self._chunk(idx)
                        a = [max(plo[k], c0[k]) for k in range(3)]
                        b = [min(phi[k], c0[k] + chunk.shape[k]) for k in range(3)]
                        out[tuple(slice(a[k] - plo[k], b[k] - plo[k]) for k in range(3))] = chunk[
                            tuple(slice(a[k] - c0[k], b[k] - c0[k]) for k in range(3))
                        ]
        flips = tuple(k for k in range(3) if self.flip[k])
        return np.flip(out, flips).copy() if flips else out

    def __getitem__(self, key) -> np.ndarray:
        """NumPy basic indexing (slices, integers; strides read the region and thin it, and
        the sample :meth:`stats` collected is returned as it is)."""
        key = key if isinstance(key, tuple) else (key,)
        if any(k is Ellipsis for k in key):
            i = key.index(Ellipsis)
            key = key[:i] + (slice(None),) * (3 - len(key) + 1) + key[i + 1 :]
        if len(key) > 3:
            raise IndexError(f"too many indices for a 3-D array: {len(key)}")
        key = key + (slice(None),) * (3 - len(key))
        lo, hi, steps, drop = [], [], [], []
        for k, s in enumerate(key):
            n = self.shape[k]
            if isinstance(s, slice):
                a, b, st = s.indices(n)
                if st < 1:
                    raise IndexError("a lazy array reads forward strides only")
                lo.append(a)
                hi.append(max(a, b))
                steps.append(st)
            else:
                i = int(s) + (n if int(s) < 0 else 0)
                if not 0 <= i < n:
                    raise IndexError(f"index {s} out of range for an axis of {n}")
                lo.append(i)
                hi.append(i + 1)
                steps.append(1)
                drop.append(k)
        step = sample_step(self.size)
        full = lo == [0, 0, 0] and hi == list(self.shape)
        if full and steps == [step] * 3:  # the auto window's sample: from the one pass
            return self.stats().sample.copy()
        out = self.read(lo, hi, cached=False)
        if steps != [1, 1, 1]:
            out = out[:: steps[0], :: steps[1], :: steps[2]]
        return out.reshape([n for k, n in enumerate(out.shape) if k not in drop])

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        """The whole array (read past the cache); what the renderer never asks for."""
        out = self.read((0, 0, 0), self.shape, cached=False)
        return out if dtype is None else out.astype(dtype)

    # -- one pass over everything ----------------------------------------------------------

    def slabs(self, max_bytes: int | None = None):
        """``(z0, z1, slab)``: the array in z slabs of whole chunks (at least one chunk's
        height, at most ``max_bytes`` otherwise, default :data:`SLAB_BYTES`), each read once
        past the cache."""
        max_bytes = SLAB_BYTES if max_bytes is None else max_bytes
        nz = self.shape[0]
        plane = max(1, self.shape[1] * self.shape[2] * self.dtype.itemsize)
        e = self.edges[0]
        bounds = (nz - e[::-1]) if self.flip[0] else e  # chunk boundaries in logical z
        z0 = 0
        while z0 < nz:
            later = bounds[bounds > z0]
            fits = later[(later - z0) * plane <= max_bytes]
            z1 = int(fits[-1]) if len(fits) else int(later[0])
            yield z0, z1, self.read((z0, 0, 0), (z1, *self.shape[1:]), cached=False)
            z0 = z1

    def stats(self) -> LazyStats:
        """Value range, NaN / Inf counts, the ``auto`` window's sample and the per-block
        min / max of the empty-space grid, from one pass (computed once, with a progress bar
        on a terminal when it takes more than a second)."""
        if self._stats is None:
            from .progress import Bar

            bar = Bar(f"scanning {self.label}", self.shape[0])
            try:
                self._stats = self._pass(bar)
            finally:
                bar.close()
        return self._stats

    def _pass(self, progress) -> LazyStats:
        from .emptyspace import BLOCK

        grid = [-(-n // BLOCK) for n in self.shape]
        bmin = np.full(grid, np.inf)
        bmax = np.full(grid, -np.inf)
        lo, hi, nan, inf = math.inf, -math.inf, 0, 0
        step = sample_step(self.size)
        samples = []
        is_float = self.dtype.kind == "f"
        for z0, z1, slab in self.slabs():
            if is_float:
                bad = ~np.isfinite(slab)
                nan += int(np.count_nonzero(np.isnan(slab)))
                inf += int(np.count_nonzero(np.isinf(slab)))
                finite = slab[~bad]
                vals = np.where(bad, slab.dtype.type(0), slab)
            else:
                finite = vals = slab
            if finite.size:
                lo, hi = min(lo, float(finite.min())), max(hi, float(finite.max()))
            samples.append(slab[(-z0) % step :: step, ::step, ::step].copy())  # not a view
            per = max(1, PIECE_BYTES // max(1, vals[0].nbytes))  # temporaries of a few MiB
            parts = [_plane_blocks(vals[k : k + per], BLOCK) for k in range(0, len(vals), per)]
            pmin = np.concatenate([p[0] for p in parts])
            pmax = np.concatenate([p[1] for p in parts])
            z = np.arange(z0, z1)
            rows = z // BLOCK
            for sel, r in (
                (slice(None), rows),
                (z % BLOCK == BLOCK - 1, rows + 1),  # the next block's grown voxel
                (z % BLOCK == 0, rows - 1),  # the previous block's
            ):
                r = r[sel]
                ok = (r >= 0) & (r < grid[0])
                np.minimum.at(bmin, r[ok], pmin[sel][ok])
                np.maximum.at(bmax, r[ok], pmax[sel][ok])
            progress(z1)
        rng = (lo, hi) if lo <= hi else (math.nan, math.nan)
        sample = np.concatenate(samples, axis=0) if samples else np.zeros((0, 0, 0))
        return LazyStats(rng, nan, inf, sample, bmin, bmax)

    def block_min_max(self, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """:func:`mspp.emptyspace.block_min_max` of the whole array, from :meth:`stats`
        (float data rounded to float32 after the division by ``scale``, as that function
        reduces it: the rounding is monotonic, so the extremes are the same)."""
        st = self.stats()
        if self.dtype.kind != "f":
            return st.block_min.copy(), st.block_max.copy()

        def rounded(m):
            with np.errstate(over="ignore"):
                r = (m / scale if scale != 1.0 else m).astype(np.float32)
            r = np.where(np.isfinite(r), r, np.float32(0)).astype(np.float64)
            return r * scale if scale != 1.0 else r

        return rounded(st.block_min), rounded(st.block_max)


def _plane_blocks(d: np.ndarray, block: int) -> tuple[np.ndarray, np.ndarray]:
    """Per plane of ``d`` (``[z][y][x]``), the min and max over each ``block``-voxel square
    grown by one voxel in y and x (the volume's edge voxels repeated beyond it), float64
    ``[z][by][bx]``."""
    nz = d.shape[0]
    pad = [(0, 0)] + [(1, (-s) % block + 1) for s in d.shape[1:]]
    p = np.pad(d, pad, mode="edge")
    mn, mx = p, p
    for axis in (1, 2):
        a = np.moveaxis(mn, axis, 0)
        b = np.moveaxis(mx, axis, 0)
        mn = np.moveaxis(np.minimum(np.minimum(a[:-2], a[1:-1]), a[2:]), 0, axis)
        mx = np.moveaxis(np.maximum(np.maximum(b[:-2], b[1:-1]), b[2:]), 0, axis)
    by, bx = (-(-s // block) for s in d.shape[1:])
    mn = mn.reshape(nz, by, block, bx, block).min(axis=(2, 4)).astype(np.float64)
    mx = mx.reshape(nz, by, block, bx, block).max(axis=(2, 4)).astype(np.float64)
    return mn, mx


class LazyBricks:
    """What the executor cuts bricks from for a lazy volume (``BrickLayout.extract``): a
    region of the lazy array, read from its chunks and converted to the texture's format
    (:attr:`mspp.gpu.upload.VolumeUpload.convert`)."""

    def __init__(self, array: LazyArray, convert, components: int) -> None:
        self.array, self.convert = array, convert
        self.ndim = 3 if components == 1 else 4

    def __getitem__(self, key) -> np.ndarray:
        lo = [s.start for s in key[:3]]
        hi = [s.stop for s in key[:3]]
        return self.convert(self.array.read(lo, hi))


def _from_dataarray(da, spacing):
    """A DataArray's lazy view and spacing (as :func:`mspp.arrays.as_volume` reads its dims
    and coordinates)."""
    from .arrays import _coordinate_step

    dims = tuple(str(d) for d in da.dims)
    if len(dims) != 3:
        raise InputError(f"volume data must be 3-D [z][y][x], got dims {dims}")
    order = (
        sorted(dims, key=lambda d: "zyx".index(d.lower()))
        if {d.lower() for d in dims} == {"x", "y", "z"}
        else list(dims)
    )
    axes = [dims.index(d) for d in order]
    steps = [_coordinate_step(da, d) for d in order]  # z, y, x
    flip = [s is not None and s < 0 for s in steps]
    if spacing is None:
        spacing = tuple(1.0 if s is None else abs(s) for s in reversed(steps))
    else:
        flip = [False] * 3
    source = da.data if hasattr(da.data, "chunks") and da.chunks is not None else da.variable
    chunks = da.chunks if da.chunks is not None else None
    name = da.name if isinstance(da.name, str) and da.name else "volume"
    return LazyArray(source, axes=axes, flip=flip, chunks=chunks), spacing, name


def lazy_volume(source, spacing: Sequence[float] | None = None, *, name: str | None = None):
    """A :class:`~mspp.scene.Volume` over ``source`` that reads it only where frames need it.

    Parameters
    ----------
    source : zarr.Array, dask.array.Array, xarray.DataArray or LazyArray
        A 3-D ``[z][y][x]`` array (a DataArray's dims named x, y, z are put in that order and
        its coordinates give the spacing, as :func:`mspp.arrays.as_volume` reads them).
    spacing : (sx, sy, sz), optional
        The voxel size (default: the coordinates', else 1).
    name : str, optional
        The label for messages.
    """
    from .arrays import _is_dataarray
    from .scene import Volume

    label = "volume"
    if isinstance(source, LazyArray):
        array = source
    elif _is_dataarray(source):
        array, spacing, label = _from_dataarray(source, spacing)
    else:
        if not hasattr(source, "shape") or not hasattr(source, "dtype"):
            raise InputError(
                f"a lazy volume needs a zarr, dask or xarray array, got {type(source).__name__}"
            )
        if len(source.shape) != 3:
            raise InputError(f"volume data must be 3-D [z][y][x], got shape {source.shape}")
        array = LazyArray(source)
    spacing = (1.0, 1.0, 1.0) if spacing is None else spacing
    return Volume(array, spacing=spacing, name=name or label)
