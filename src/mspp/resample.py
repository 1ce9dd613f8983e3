"""Shrinking volumes that are too large for the GPU: integer block averaging, announced.

A volume whose largest axis exceeds the 3-D texture limit (``GL_MAX_3D_TEXTURE_SIZE``), a
``--max-size``, or whose texture would exceed a memory budget is averaged over blocks of
``f`` voxels per axis (finite values only, so NaN/Inf stay masked) and keeps its physical box:
the spacing grows by ``dims / new dims``. Integer data is rounded back to its type. The caller
is warned (:class:`~mspp.errors.MsppWarning`) with what was done.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from .errors import InputError, MsppWarning
from .scene import Volume


def _block_sums(a: np.ndarray, fy: int, fx: int) -> np.ndarray:
    """Sum a ``(k, ny, nx)`` slab over its first axis and over ``fy x fx`` blocks."""
    s = a.sum(axis=0)
    s = np.add.reduceat(s, np.arange(0, s.shape[0], fy), axis=0)
    return np.add.reduceat(s, np.arange(0, s.shape[1], fx), axis=1)


def downsample(volume: Volume, factors: tuple[int, int, int]) -> Volume:
    """Average ``volume`` over blocks of ``factors = (fx, fy, fz)`` voxels.

    The last block on an axis may be shorter; it averages the voxels it has. Non-finite values
    are left out of the averages (a block with none finite stays NaN).
    """
    fx, fy, fz = (int(f) for f in factors)
    if min(fx, fy, fz) < 1:
        raise InputError(f"downsampling factors must be positive, got {factors}")
    data = volume.data
    nz, ny, nx = data.shape
    out_shape = (-(-nz // fz), -(-ny // fy), -(-nx // fx))
    is_float = data.dtype.kind == "f"
    out = np.empty(out_shape, dtype=np.float32 if is_float else data.dtype.newbyteorder("="))
    # One output slab at a time: memory stays at fz input slices in float64.
    for k in range(out_shape[0]):
        slab = np.asarray(data[k * fz : (k + 1) * fz], dtype=np.float64)
        ok = np.isfinite(slab)
        total = _block_sums(np.where(ok, slab, 0.0), fy, fx)
        count = _block_sums(ok.astype(np.float64), fy, fx)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        out[k] = mean if is_float else np.rint(mean).astype(out.dtype)
    old = np.asarray(volume.dims, dtype=np.float64)
    new = np.array(out_shape[::-1], dtype=np.float64)
    spacing = tuple(float(s) for s in np.asarray(volume.spacing) * old / new)
    meta = dict(volume.meta)
    meta["downsampled"] = (
        f"{' x '.join(map(str, volume.dims))} -> {' x '.join(map(str, out_shape[::-1]))}"
    )
    return replace(volume, data=out, spacing=spacing, meta=meta)


def _dims(d) -> str:
    return " x ".join(map(str, d))


def texture_bytes_per_voxel(dtype: np.dtype) -> int:
    """GPU bytes per voxel for data of ``dtype`` (see :func:`mspp.gpu.upload.plan_upload`)."""
    return 1 if np.dtype(dtype).itemsize == 1 else 2 if np.dtype(dtype).itemsize == 2 else 4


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
    if volume.data.dtype.kind == "f" and not np.isfinite(volume.data).all():
        per_voxel = 8  # masked: value and validity (plan_upload)
    f = 1
    while True:
        shape = [-(-d // f) for d in dims]
        too_big = max_size is not None and max(shape) > max_size
        too_heavy = max_bytes is not None and math.prod(shape) * per_voxel > max_bytes
        if not (too_big or too_heavy):
            break
        f += 1
        if f > max(dims):
            raise InputError(f"cannot fit volume {volume.name} into {max_bytes} bytes")
    if f == 1:
        return volume
    out = downsample(volume, (f, f, f))
    limits = []
    if max_size is not None:
        limits.append(f"{max_size} voxels per axis")
    if max_bytes is not None:
        limits.append(f"{max_bytes / 2**20:g} MiB")
    warnings.warn(
        f"{volume.name}: {' x '.join(map(str, dims))} voxels exceed {reason or 'the limit'}"
        f" ({' and '.join(limits)}): downsampled by {f} to {' x '.join(map(str, out.dims))}",
        MsppWarning,
        stacklevel=2,
    )
    return out
