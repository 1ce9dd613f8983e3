"""GPU resources that persist across frames: volume and transfer-function textures, the eye,
light and attenuation targets, and the slice vertex buffer.

Everything is created on first use and reused: a new frame writes into existing textures and
buffers and only re-allocates when a size, format or dtype changes. :meth:`Targets.release` frees
it all explicitly (never ``__del__``; see moderngl's notes on garbage collection).
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from ..scene import Volume

# Texture units, fixed so that programs bind their samplers once.
UNIT_VOLUME = 0
UNIT_LUT = 1
UNIT_T = 2  # half-angle T, or MSPP's attenuation A
UNIT_L0 = 3  # MSPP light buffers L_0..L_7 use units 3..10
UNIT_EYE = 12

_FLOAT = {"float32": "f4", "float16": "f2"}


@dataclass(frozen=True)
class VolumeUpload:
    """How a volume's values reach the GPU: texture dtype and the texel -> value scale."""

    dtype: str  # moderngl texture dtype
    texel_scale: float  # value = texel * texel_scale
    array: np.ndarray  # C-contiguous data in that dtype


def plan_upload(volume: Volume) -> VolumeUpload:
    """Choose a texture format that keeps the data's precision (8/16-bit unorm, else float32)."""
    data = volume.data
    if data.dtype == np.uint8:
        return VolumeUpload("f1", 255.0, np.ascontiguousarray(data))
    if data.dtype == np.uint16:
        return VolumeUpload("nu2", 65535.0, np.ascontiguousarray(data))
    arr = data.astype(np.float32)
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        # Non-finite voxels would poison trilinear filtering; show them as the window's low end.
        arr = np.where(np.isfinite(arr), arr, np.float32(volume.effective_window[0]))
    return VolumeUpload("f4", 1.0, np.ascontiguousarray(arr))


class Targets:
    """Owner of all textures, framebuffers and buffers a renderer uses."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        # moderngl re-binds "the last used framebuffer" after creating or clearing one; before a
        # framebuffer is freed the default one is bound, so a freed name is never re-bound.
        self._home = ctx.detect_framebuffer(0)
        self._texel_scale = 1.0
        self._volume_tex: moderngl.Texture3D | None = None
        self._volume_key: tuple | None = None
        self._volume_data: np.ndarray | None = None
        self.value_map = (1.0, 0.0)
        self._lut_tex: moderngl.Texture | None = None
        self._lut: np.ndarray | None = None
        self._eye: tuple | None = None  # (key, texture, fbo)
        self._resolve: tuple | None = None
        self._light_key: tuple | None = None
        self._attenuation: moderngl.Texture | None = None
        self._attenuation_fbo: moderngl.Framebuffer | None = None
        self._light: list[moderngl.Texture] = []
        self._light_fbos: dict[int, moderngl.Framebuffer] = {}
        self.vbo: moderngl.Buffer | None = None
        self.vbo_generation = 0  # bumps when the buffer is re-allocated (VAOs must follow)

    # -- volume and transfer function --------------------------------------------------------

    def set_volume(self, volume: Volume) -> None:
        """Upload ``volume`` unless it is the one already on the GPU; set the value mapping."""
        if self._volume_data is not volume.data:
            up = plan_upload(volume)
            key = (volume.dims, up.dtype)
            if self._volume_tex is None or self._volume_key != key:
                if self._volume_tex is not None:
                    self._volume_tex.release()
                tex = self.ctx.texture3d(volume.dims, 1, dtype=up.dtype, alignment=1)
                tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
                tex.repeat_x = tex.repeat_y = tex.repeat_z = False
                self._volume_tex, self._volume_key = tex, key
            self._volume_tex.write(up.array)
            self._volume_data = volume.data
            self._texel_scale = up.texel_scale
        lo, hi = volume.effective_window
        self.value_map = (self._texel_scale / (hi - lo), -lo / (hi - lo))

    def set_lut(self, lut: np.ndarray) -> None:
        """Write the transfer-function table when it changed."""
        lut = np.ascontiguousarray(lut, dtype=np.float32)
        if self._lut_tex is None:
            self._lut_tex = self.ctx.texture((lut.shape[0], 1), 4, dtype="f4")
            self._lut_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._lut_tex.repeat_x = self._lut_tex.repeat_y = False
        if self._lut is None or not np.array_equal(self._lut, lut):
            self._lut_tex.write(lut)
            self._lut = lut.copy()

    def bind_scene(self) -> None:
        """Bind the volume and lookup table to their texture units."""
        self._volume_tex.use(UNIT_VOLUME)
        self._lut_tex.use(UNIT_LUT)

    # -- eye side ----------------------------------------------------------------------------

    def eye(self, size: tuple[int, int], precision: str) -> moderngl.Framebuffer:
        """The RGBA eye buffer (float32 or float16) of ``size``, bound to its texture unit."""
        key = (size, precision)
        if self._eye is None or self._eye[0] != key:
            self._release_pair(self._eye)
            tex = self.ctx.texture(size, 4, dtype=_FLOAT[precision])
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._eye = (key, tex, self.ctx.framebuffer(color_attachments=[tex]))
        self._eye[1].use(UNIT_EYE)
        return self._eye[2]

    def resolve(self, size: tuple[int, int]) -> moderngl.Framebuffer:
        """The RGBA8 target the final sRGB image is resolved into."""
        if self._resolve is None or self._resolve[0] != size:
            self._release_pair(self._resolve)
            tex = self.ctx.texture(size, 4, dtype="f1")
            self._resolve = (size, tex, self.ctx.framebuffer(color_attachments=[tex]))
        return self._resolve[2]

    # -- light side --------------------------------------------------------------------------

    def _light_texture(self, size: int, precision: str) -> moderngl.Texture:
        tex = self.ctx.texture((size, size), 1, dtype=_FLOAT[precision])
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        return tex

    def _ensure_light(self, size: int, precision: str) -> None:
        key = (size, precision)
        if self._light_key != key:
            self._release_light()
            self._light_key = key
        if self._attenuation is None:
            self._attenuation = self._light_texture(size, precision)
            self._attenuation_fbo = self.ctx.framebuffer(color_attachments=[self._attenuation])

    def attenuation(self, size: int, precision: str) -> moderngl.Framebuffer:
        """The light / attenuation buffer (``T`` of §4, ``A`` of §5), bound to its unit."""
        self._ensure_light(size, precision)
        self._attenuation.use(UNIT_T)
        return self._attenuation_fbo

    def light_mrt(self, n: int, size: int, precision: str) -> moderngl.Framebuffer:
        """A framebuffer of the ``n`` light buffers ``L_0..L_{n-1}`` (MSPP), bound to units."""
        self._ensure_light(size, precision)
        while len(self._light) < n:
            self._light.append(self._light_texture(size, precision))
        if n not in self._light_fbos:
            self._light_fbos[n] = self.ctx.framebuffer(color_attachments=self._light[:n])
        for j in range(n):
            self._light[j].use(UNIT_L0 + j)
        return self._light_fbos[n]

    # -- geometry ----------------------------------------------------------------------------

    def upload_vertices(self, records: np.ndarray) -> None:
        """Write this frame's slice vertices, growing the buffer (by doubling) only when full."""
        nbytes = records.nbytes
        if self.vbo is None or self.vbo.size < nbytes:
            if self.vbo is not None:
                self.vbo.release()
            self.vbo = self.ctx.buffer(reserve=max(1 << 16, 1 << (nbytes - 1).bit_length()))
            self.vbo_generation += 1
        self.vbo.write(records.tobytes())

    # -- release -----------------------------------------------------------------------------

    def _release_pair(self, entry) -> None:
        if entry is not None:
            self._home.use()
            entry[2].release()
            entry[1].release()

    def _release_light(self) -> None:
        self._home.use()
        for fbo in self._light_fbos.values():
            fbo.release()
        for tex in self._light:
            tex.release()
        if self._attenuation is not None:
            self._attenuation_fbo.release()
            self._attenuation.release()
        self._light, self._light_fbos = [], {}
        self._attenuation = self._attenuation_fbo = None
        self._light_key = None

    def release(self) -> None:
        """Free every GL object this owns."""
        self._release_light()
        self._release_pair(self._eye)
        self._release_pair(self._resolve)
        self._eye = self._resolve = None
        for obj in (self._volume_tex, self._lut_tex, self.vbo):
            if obj is not None:
                obj.release()
        self._volume_tex = self._lut_tex = self.vbo = None
        self._volume_data = self._lut = None
        self._volume_key = None
