"""How a scalar volume's values reach a 3-D texture without losing precision.

:func:`plan_upload` chooses the texture format for a volume's dtype and value range and builds
the array to write; the shaders map texels back to data values with ``texel_scale`` and
``texel_offset``. NumPy only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import MsppWarning
from ..lazy import is_lazy
from ..scene import Volume, pow2_scale


@dataclass(frozen=True)
class VolumeUpload:
    """How a volume's values reach the GPU.

    The shader reads ``texel`` (the red channel, in [0, 1] for normalised formats) and the data
    value is ``texel * texel_scale + texel_offset``. A masked upload has two channels: red holds
    the value premultiplied by the green channel, the fraction of finite data, so trilinear
    filtering mixes only finite voxels (the shader divides red by green).
    """

    dtype: str  # moderngl texture dtype
    texel_scale: float  # value = texel * texel_scale + texel_offset
    array: np.ndarray  # C-contiguous data in that dtype
    texel_offset: float = 0.0
    components: int = 1
    masked: bool = False
    description: str = ""  # for mspp info: format and whether it is exact
    convert: Callable[[np.ndarray], np.ndarray] | None = field(
        default=None, compare=False, repr=False
    )  # a block of data to texels (a lazy volume's bricks)

    @property
    def bytes_per_voxel(self) -> int:
        return self.array.dtype.itemsize * self.components


EXACT_FLOAT_INTS = 2**24
"""float32 holds every integer of magnitude up to 2**24 exactly."""


SLAB_VALUES = 1 << 20
"""Voxels converted at a time, so a conversion's temporaries stay a few megabytes."""


def _convert(data: np.ndarray, dtype, fn, build: bool, channels: int = 1):
    """``fn`` applied to ``data`` slab by slab into a new C-contiguous array of ``dtype`` (with
    ``channels`` > 1, a last axis of that length): no full-size temporary. Without ``build``,
    an empty array of that type (a plan only). Returns the array and the conversion itself
    (for a lazy volume's bricks: :attr:`VolumeUpload.convert`)."""

    def convert(block) -> np.ndarray:
        shape = block.shape + ((channels,) if channels > 1 else ())
        out = np.empty(shape, dtype=dtype)
        step = max(1, SLAB_VALUES // max(1, math.prod(block.shape[1:])))
        for k in range(0, block.shape[0], step):
            out[k : k + step] = fn(np.asarray(block[k : k + step]))
        return out

    if not build:
        return np.empty((0,) * (data.ndim + (channels > 1)), dtype=dtype), convert
    return convert(data), convert


def _nonfinite(data: np.ndarray) -> int:
    stats = getattr(data, "stats", None)  # a lazy array: from its one pass
    if stats is not None:
        return stats().nan + stats().inf
    step = max(1, SLAB_VALUES // max(1, math.prod(data.shape[1:])))
    return sum(
        int(np.count_nonzero(~np.isfinite(np.asarray(data[k : k + step]))))
        for k in range(0, data.shape[0], step)
    )


def plan_upload(volume: Volume, build: bool = True) -> VolumeUpload:
    """Choose a texture format that keeps the data's precision.

    - uint8 / int8: 8-bit unorm (int8 offset by 128): exact.
    - uint16 / int16: 16-bit unorm (int16 offset by 32768; snorm would merge -32768 and
      -32767): exact.
    - 8- and 16-bit data spanning at most half the format's levels (a mask, a label array):
      offset by the minimum and multiplied by the largest integer that keeps them in range,
      exact, so that texture filtering, whose output some drivers (llvmpipe) keep to the
      format's levels, interpolates between them as it does for float data.
    - 32/64-bit integers: offset by the minimum; a span under 2**16 goes to 16-bit unorm, under
      2**24 to float32, both exact; a wider span is rounded to float32 with a warning.
    - float32, float16: float32, exact. float64: float32 (about 7 significant digits).
      Values whose magnitude lies beyond 2**64 (or all below 2**-64) are scaled by a power of
      two first (:func:`~mspp.scene.pow2_scale`, exact), so float64's range fits float32 and
      the shader's value map stays a normal float32 number.
    - NaN / Inf: masked (two channels: value x validity, validity), never filtered into their
      neighbours, drawn transparent; counted by ``mspp info``.

    Conversions run slab by slab: memory is the array to upload and a few megabytes. With
    ``build`` false only the plan is made (``mspp info``): its array is empty.
    """
    data = volume.data
    build = build and not is_lazy(data)  # a lazy volume's bricks are converted one by one
    dt = data.dtype.newbyteorder("=") if data.dtype.byteorder not in ("=", "|") else data.dtype
    kind, size = dt.kind, dt.itemsize
    if kind in "ui" and size <= 2:
        bits = 8 * size
        lo, hi = volume.value_range
        unsigned = np.dtype(f"u{size}")
        fmt = "f1" if size == 1 else "nu2"
        stretch = int((2**bits - 1) // max(hi - lo, 1))
        if stretch >= 2:  # few levels (a mask, labels): spread them over the format's range
            base = int(lo)
            arr, conv = _convert(
                data, unsigned, lambda s: (s.astype(np.int32) - base) * stretch, build
            )
            return VolumeUpload(
                fmt,
                float(2**bits - 1) / stretch,
                arr,
                float(lo),
                description=f"{bits}-bit unorm (offset {-lo:g}, x{stretch}), exact",
                convert=conv,
            )
        offset = -(2 ** (bits - 1)) if kind == "i" else 0
        if offset:
            arr, conv = _convert(data, unsigned, lambda s: s.astype(np.int32) - offset, build)
        else:
            direct = isinstance(data, np.ndarray) and data.flags.c_contiguous
            same = direct and data.dtype == unsigned
            arr, conv = _convert(data, unsigned, lambda s: s, build and not same)
            if same:
                arr = data if build else data[:0, :0, :0]
        desc = f"{bits}-bit unorm" + (f" (offset {-offset})" if offset else "") + ", exact"
        return VolumeUpload(
            fmt, float(2**bits - 1), arr, float(offset), description=desc, convert=conv
        )
    if kind in "ui":
        lo, hi = volume.value_range
        span = hi - lo
        if kind == "i" or size < 8:
            base = int(lo)

            def shifted(s):
                return s.astype(np.int64) - base
        else:  # uint64: subtract in unsigned arithmetic
            ubase = np.uint64(lo)

            def shifted(s):
                return (s.astype(np.uint64) - ubase).astype(np.int64)

        if span < 2**16:
            arr, conv = _convert(data, np.uint16, shifted, build)
            return VolumeUpload(
                "nu2",
                65535.0,
                arr,
                float(lo),
                description=f"16-bit unorm (offset {-lo:g}), exact",
                convert=conv,
            )
        desc = f"float32 (offset {-lo:g}), exact"
        if span > EXACT_FLOAT_INTS:
            desc = f"float32 (offset {-lo:g}), rounded to 24 significant bits"
            warnings.warn(
                f"{volume.name}: {dt} values span {span:.0f} > 2**24; on the GPU they are"
                " float32 and lose their lowest bits (relative error up to 6e-8)",
                MsppWarning,
                stacklevel=3,
            )
        arr, conv = _convert(data, np.float32, shifted, build)
        return VolumeUpload("f4", 1.0, arr, float(lo), description=desc, convert=conv)
    lo, hi = volume.value_range
    scale = pow2_scale(lo, hi) if volume.has_finite_values else 1.0

    def scaled(s):
        return s * s.dtype.type(scale) if scale != 1.0 else s

    desc = "float32, exact" if size <= 4 else "float32 (from float64, ~7 significant digits)"
    if scale != 1.0:
        head, _, tail = desc.partition(",")
        desc = f"{head} scaled by 2**{math.log2(scale):.0f}" + (f",{tail}" if tail else "")
    n = _nonfinite(data)
    if n:

        def masked(s):
            v = scaled(s).astype(np.float32)
            ok = np.isfinite(v)
            return np.stack([np.where(ok, v, np.float32(0.0)), ok.astype(np.float32)], -1)

        arr, conv = _convert(data, np.float32, masked, build, channels=2)
        return VolumeUpload(
            "f4",
            1.0 / scale,
            arr,
            components=2,
            masked=True,
            description=f"{desc.split(',')[0]} + validity channel ({n} NaN/Inf voxels masked)",
            convert=conv,
        )
    arr, conv = _convert(data, np.float32, scaled, build)
    return VolumeUpload("f4", 1.0 / scale, arr, description=desc, convert=conv)
