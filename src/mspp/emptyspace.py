"""Empty-space skipping in NumPy: a coarse grid of blocks that can be skipped because the
transfer function is zero over every value they hold (ALGORITHMS.md §7).

Blocks are BLOCK^3 voxels, grown by one voxel on each side: trilinear filtering at
any point of a block reads only voxels of the grown block, so skipping is exact.
"""

from __future__ import annotations

import numpy as np

from .scene import span_map

BLOCK = 8  # voxels per block edge


def block_min_max(
    data: np.ndarray, scale: float = 1.0, block: int = BLOCK
) -> tuple[np.ndarray, np.ndarray]:
    """Per-block min and max over ``block``-voxel blocks grown by one voxel on each side (the
    reach of trilinear filtering) and clamped to the volume, as float64 arrays ``[bz][by][bx]``.

    Float data is reduced in float32, as its texture holds it: values divided by ``scale``
    (the upload's ``texel_scale``, a power of two for float64 beyond float32's range), the
    results multiplied back; NaN and Inf count as 0 (the masked texture's value channel).

    The reduction is separable (a box's min is the min over z of the min over y of the min over
    x), taken a block's slab of z planes at a time: its min plane, then its max plane (the slab
    read from memory once, the second time from the cache), each plane's rows at once while it
    is in the cache, and at the end x over the block rows (CPU time, Engine 256 x 256 x 128
    uint8: 3.6 ms, 512^3 uint8: 33 ms, where reducing the rows and x of all the slabs' planes
    at once took 4.3 and 63 ms; the GPU's version is
    :meth:`mspp.gpu.occupancy.BlockReducer.min_max`). Blocks
    along y and x are taken by combining ``block`` strided views, never reducing over a short
    inner axis (which costs NumPy a loop call per block). A lazy array
    (:class:`mspp.lazy.LazyArray`) answers from its one pass over the data."""
    if hasattr(data, "block_min_max"):
        return data.block_min_max(scale)
    if data.dtype.kind == "f":
        with np.errstate(over="ignore"):  # finite values fit once scaled; Inf is zeroed
            d = (data / scale if scale != 1.0 else data).astype(np.float32)
        d = np.where(np.isfinite(d), d, np.float32(0))
    else:
        d = np.asarray(data)
    nz, ny, nx = d.shape
    count = -(-nz // block)
    rows = np.empty((2, count, -(-ny // block), nx), dtype=d.dtype)  # min, max
    plane = np.empty((ny, nx), dtype=d.dtype)
    ops = (np.minimum, np.maximum)
    for b in range(count):  # z: each block's planes grown by one on either side
        slab = d[max(b * block - 1, 0) : min(b * block + block + 1, nz)]
        for k, op in enumerate(ops):
            op.reduce(slab, axis=0, out=plane)
            _grown_reduce(plane, 0, op, block, rows[k, b])
    out = []
    for k, op in enumerate(ops):
        r = _grown_reduce(rows[k], 2, op, block).astype(np.float64)
        if data.dtype.kind == "f" and scale != 1.0:
            r *= scale
        out.append(r)
    return out[0], out[1]


def _grown_reduce(
    a: np.ndarray, axis: int, op: np.ufunc, block: int, out: np.ndarray | None = None
) -> np.ndarray:
    """``op`` (minimum or maximum) of ``a`` over blocks of ``block`` along ``axis``, each grown
    by the element on either side that exists (into ``out`` when given)."""
    n = a.shape[axis]
    full, count = n // block, -(-n // block)
    at = (slice(None),) * axis
    if out is None:
        out = np.empty((*a.shape[:axis], count, *a.shape[axis + 1 :]), dtype=a.dtype)
    if full:  # element k of every full block, k < block
        head = out[(*at, slice(0, full))]
        head[...] = a[(*at, slice(0, full * block, block))]
        for k in range(1, block):
            op(head, a[(*at, slice(k, full * block, block))], out=head)
    if full < count:  # the short last block
        last = out[(*at, slice(full, count))]
        op.reduce(a[(*at, slice(full * block, n))], axis=axis, out=last, keepdims=True)
    if count > 1:  # the ghosts: the last element of the block below, the first of the one above
        o = out[(*at, slice(1, count))]
        op(o, a[(*at, slice(block - 1, block * (count - 1), block))], out=o)
        o = out[(*at, slice(0, count - 1))]
        op(o, a[(*at, slice(block, block * (count - 1) + 1, block))], out=o)
    return out


def occupancy(bmin: np.ndarray, bmax: np.ndarray, lut: np.ndarray, window) -> np.ndarray:
    """Which blocks can contribute: a non-zero opacity somewhere in their value range.

    Values map onto ``s = (v - lo) / (hi - lo)`` through ``window``; the lookup table
    interpolates entries ``floor(255 s)`` and ``ceil(255 s)``, so a range covers entries
    ``floor(255 s_lo)`` to ``ceil(255 s_hi)``, widened by one entry on each side for the
    shader's float rounding.
    """
    a, b = span_map(*window)
    s_lo = np.clip(bmin * a + b, 0.0, 1.0)
    s_hi = np.clip(bmax * a + b, 0.0, 1.0)
    nonzero = np.concatenate([[0], np.cumsum(lut[:, 3] > 0)])
    i_lo = np.maximum(np.floor(s_lo * 255).astype(int) - 1, 0)
    i_hi = np.minimum(np.ceil(s_hi * 255).astype(int) + 1, 255)
    return (nonzero[i_hi + 1] - nonzero[i_lo]) > 0


def dilate(occ: np.ndarray) -> np.ndarray:
    """``occ`` grown by one block in every direction (26-neighbourhood): a cell is set where
    it or any block touching it is. A lookup there answers for every point within less than
    ``BLOCK`` voxels (per axis) of the point looked up, which lets a ray test occupancy once
    for several consecutive samples."""
    out = np.pad(np.asarray(occ, dtype=bool), 1)
    for axis in range(3):
        a = np.moveaxis(out, axis, 0)
        grown = a.copy()
        grown[1:] |= a[:-1]
        grown[:-1] |= a[1:]
        out = np.moveaxis(grown, 0, axis)
    return out[1:-1, 1:-1, 1:-1]


def occupied_bounds(occ: np.ndarray, dims, extents) -> tuple[np.ndarray, np.ndarray] | None:
    """World-space box ``(lo, hi)`` around every occupied (grown) block, or None if none is."""
    if not occ.any():
        return None
    idx = np.nonzero(occ)
    lo_b = np.array([i.min() for i in idx])[::-1]  # (bx, by, bz)
    hi_b = np.array([i.max() for i in idx])[::-1] + 1
    dims = np.asarray(dims, dtype=np.float64)
    lo_v = np.clip(lo_b * BLOCK - 1, 0, dims)
    hi_v = np.clip(hi_b * BLOCK + 1, 0, dims)
    ext = np.asarray(extents, dtype=np.float64)
    return (lo_v / dims - 0.5) * ext, (hi_v / dims - 0.5) * ext
