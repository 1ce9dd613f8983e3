"""Empty-space blocks on the GPU: the per-block min and max of a volume computed from its
resident texture by a compute pass (``shaders/block_minmax.comp``), equal to
:func:`mspp.emptyspace.block_min_max` (ALGORITHMS.md §7).

The reduction is separable: one dispatch reduces x reading the texture, two more reduce y and
z from the previous dispatch's (min, max) texture, and the small ``[bz][by][bx]`` grid is read
back for the planner, which stays GL-free. (On llvmpipe the compute pass runs on the same CPU
cores as NumPy's separable reduction, and texel fetches cost more than NumPy's contiguous
``minimum``: Engine 45-65 ms against 2.5 ms, so the renderer takes NumPy's there, see
:attr:`mspp.renderer.Renderer.occupancy`.) Texels are mapped back to data values exactly (normalised
integers by rounding to their level, float32 as they are), so the grid is the NumPy one; a
texture that does not hold the data exactly (integers spanning more than 2**24 as float32) has
no GPU grid (:func:`gpu_exact` is False) and the caller keeps NumPy's.
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..emptyspace import BLOCK
from .upload import EXACT_FLOAT_INTS, VolumeUpload

__all__ = ["BlockReducer", "gpu_exact"]

_GROUP = 8  # local_size_x and _y of block_minmax.comp


def _levels(upload: VolumeUpload) -> int | None:
    """The normalised format's largest integer (255, 65535), None for float32."""
    return {"f1": 255, "nu2": 65535}.get(upload.dtype)


def gpu_exact(upload: VolumeUpload, volume) -> bool:
    """Whether the texture of ``upload`` gives back every value of ``volume`` (a
    :class:`~mspp.scene.Volume`) exactly."""
    if _levels(upload) is not None or volume.data.dtype.kind == "f":
        return True  # normalised integers, or float data (as NumPy reduces it: float32)
    lo, hi = volume.value_range  # integers offset by their minimum into float32
    return hi - lo <= EXACT_FLOAT_INTS


class BlockReducer:
    """The compute programs and textures of the GPU block reduction, on one context.

    Parameters
    ----------
    ctx : moderngl.Context
    library : ShaderLibrary
        Where ``block_minmax.comp`` is (mspp's :data:`~mspp.frame.SHADERS`).
    """

    def __init__(self, ctx: moderngl.Context, library) -> None:
        self.ctx = ctx
        self._programs = {
            axis: ctx.compute_shader(
                library.compose("block_minmax.comp", AXIS=axis, FIRST=int(axis == 0))
            )
            for axis in (0, 1, 2)
        }
        self._targets: dict[tuple[int, tuple], moderngl.Texture3D] = {}

    def _target(self, axis: int, shape: tuple) -> moderngl.Texture3D:
        """The (min, max) texture a dispatch writes (one per axis, re-made for a new size)."""
        old = self._targets.get(axis)
        if old is None or old.size != shape:
            if old is not None:
                old.release()
            tex = self._targets[axis] = self.ctx.texture3d(shape, 2, dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return self._targets[axis]

    def min_max(
        self, texture, dims, upload: VolumeUpload, block: int = BLOCK
    ) -> tuple[np.ndarray, np.ndarray]:
        """The per-block ``(min, max)`` of the volume ``texture`` (``dims`` x, y, z, filled
        from ``upload``) as float64 arrays ``[bz][by][bx]`` in data values, as
        :func:`~mspp.emptyspace.block_min_max` gives them (``upload`` must be
        :func:`gpu_exact`)."""
        shape = tuple(int(d) for d in dims)
        source = texture
        for axis in (0, 1, 2):
            out_shape = list(shape)
            out_shape[axis] = -(-shape[axis] // block)
            out_shape = tuple(out_shape)
            result = self._target(axis, out_shape)
            prog = self._programs[axis]
            prog["u_in_shape"] = shape
            prog["u_out_shape"] = out_shape
            prog["u_block"] = block
            source.use(0)
            prog["u_source"] = 0
            result.bind_to_image(0, read=False, write=True)
            x, y, z = out_shape  # sides <= the 3-D texture limit: within the group counts
            prog.run(-(-x // _GROUP), -(-y // _GROUP), z)
            self.ctx.memory_barrier()
            shape, source = out_shape, result
        gx, gy, gz = shape
        grid = np.frombuffer(source.read(), dtype=np.float32).reshape(gz, gy, gx, 2)
        mn, mx = grid[..., 0].astype(np.float64), grid[..., 1].astype(np.float64)
        levels = _levels(upload)
        if levels is not None:  # texel k / levels: the integer k, then the upload's map
            stretch = round(levels / upload.texel_scale)  # 1, or a few levels' spread
            mn = np.rint(mn * levels) / stretch + upload.texel_offset
            mx = np.rint(mx * levels) / stretch + upload.texel_offset
        else:
            mn = mn * upload.texel_scale + upload.texel_offset
            mx = mx * upload.texel_scale + upload.texel_offset
        return mn, mx

    def release(self) -> None:
        """Free the programs and textures."""
        for obj in [*self._programs.values(), *self._targets.values()]:
            obj.release()
        self._programs, self._targets = {}, {}
