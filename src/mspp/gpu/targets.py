"""GPU resources that persist across frames: volume and transfer-function textures, the eye,
light and attenuation targets, the opaque surfaces' targets (geometry buffer, per-pixel volume
transmittance, caster map), and the vertex buffers.

Everything is created on first use and reused: a new frame writes into existing textures and
buffers and only re-allocates when a size, format or dtype changes. :meth:`Targets.release` frees
it all explicitly (never ``__del__``; see moderngl's notes on garbage collection).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import moderngl
import numpy as np

from ..emptyspace import block_min_max, dilate, occupancy
from ..errors import GLError, MsppWarning
from ..scene import Volume

# Texture units, fixed so that programs bind their samplers once.
UNIT_VOLUME = 0
UNIT_LUT = 1
UNIT_T = 2  # half-angle T, or MSPP's attenuation A
UNIT_L0 = 3  # MSPP light buffers L_0..L_7 use units 3..10
UNIT_CASTER = 11  # the meshes' caster map (distance from the light)
UNIT_EYE = 12
UNIT_OCCUPANCY = 13
UNIT_DEPTH = 14  # the opaque surfaces' depth
UNIT_SURFACE_AMBIENT = 15
UNIT_SURFACE_DIRECT = 16
UNIT_SURFACE_T = 17  # the volume's transmittance at each surface pixel
UNIT_LAYERS = 18  # fused MSPP: T_0..T_{n-1}, one layer of a texture array per group slice
IMAGE_EYE = 0  # image units (fused MSPP)
IMAGE_A = 1
IMAGE_LAYERS = 2


_FLOAT = {"float32": "f4", "float16": "f2"}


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

    @property
    def bytes_per_voxel(self) -> int:
        return self.array.dtype.itemsize * self.components


EXACT_FLOAT_INTS = 2**24
"""float32 holds every integer of magnitude up to 2**24 exactly."""


def plan_upload(volume: Volume) -> VolumeUpload:
    """Choose a texture format that keeps the data's precision.

    - uint8 / int8: 8-bit unorm (int8 offset by 128): exact.
    - uint16 / int16: 16-bit unorm (int16 offset by 32768; snorm would merge -32768 and
      -32767): exact.
    - 32/64-bit integers: offset by the minimum; a span under 2**16 goes to 16-bit unorm, under
      2**24 to float32, both exact; a wider span is rounded to float32 with a warning.
    - float32, float16: float32, exact. float64: float32 (about 7 significant digits); values
      beyond float32's range are clipped, with a warning.
    - NaN / Inf: masked (two channels: value x validity, validity), never filtered into their
      neighbours, drawn transparent; counted by ``mspp info``.
    """
    data = volume.data
    dt = data.dtype.newbyteorder("=") if data.dtype.byteorder not in ("=", "|") else data.dtype
    kind, size = dt.kind, dt.itemsize
    if kind in "ui" and size <= 2:
        bits = 8 * size
        offset = -(2 ** (bits - 1)) if kind == "i" else 0
        unsigned = np.dtype(f"u{size}")
        arr = data.astype(dt, copy=False)
        if offset:
            arr = (arr.astype(np.int32) - offset).astype(unsigned)
        else:
            arr = arr.astype(unsigned, copy=False)
        fmt = "f1" if size == 1 else "nu2"
        desc = f"{bits}-bit unorm" + (f" (offset {-offset})" if offset else "") + ", exact"
        return VolumeUpload(
            fmt, float(2**bits - 1), np.ascontiguousarray(arr), float(offset), description=desc
        )
    if kind in "ui":
        lo, hi = volume.value_range
        span = hi - lo
        shifted = data.astype(np.int64) - int(lo) if kind == "i" or size < 8 else None
        if shifted is None:  # uint64: subtract in unsigned arithmetic
            shifted = (data.astype(np.uint64) - np.uint64(lo)).astype(np.int64)
        if span < 2**16:
            return VolumeUpload(
                "nu2",
                65535.0,
                np.ascontiguousarray(shifted.astype(np.uint16)),
                float(lo),
                description=f"16-bit unorm (offset {-lo:g}), exact",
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
        return VolumeUpload(
            "f4", 1.0, np.ascontiguousarray(shifted.astype(np.float32)), float(lo), description=desc
        )
    arr = data.astype(np.float32)
    desc = "float32, exact" if size <= 4 else "float32 (from float64, ~7 significant digits)"
    if size > 4:
        big = np.abs(data[np.isfinite(data)]).max(initial=0.0)
        if big > np.finfo(np.float32).max:
            warnings.warn(
                f"{volume.name}: float64 values up to {big:.3g} exceed float32; clipped",
                MsppWarning,
                stacklevel=3,
            )
            with np.errstate(over="ignore", invalid="ignore"):
                f32 = np.finfo(np.float32).max
                arr = np.where(np.isfinite(data), np.clip(data, -f32, f32), data).astype(np.float32)
    finite = np.isfinite(arr)
    if not finite.all():
        valid = finite.astype(np.float32)
        rg = np.stack([np.where(finite, arr, np.float32(0.0)), valid], axis=-1)
        n = int(finite.size - np.count_nonzero(finite))
        return VolumeUpload(
            "f4",
            1.0,
            np.ascontiguousarray(rg),
            components=2,
            masked=True,
            description=f"{desc.split(',')[0]} + validity channel ({n} NaN/Inf voxels masked)",
        )
    return VolumeUpload("f4", 1.0, np.ascontiguousarray(arr), description=desc)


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
        self._texel_offset = 0.0
        self.masked = False
        self._lut_tex: moderngl.Texture | None = None
        self._lut: np.ndarray | None = None
        self._eye: tuple | None = None  # (key, texture, fbo)
        self._resolve: tuple | None = None
        self._rasters: dict[str, tuple] = {}  # role -> (size, renderbuffer, fbo)
        self._light_key: tuple | None = None
        self._attenuation: moderngl.Texture | None = None
        self._attenuation_fbo: moderngl.Framebuffer | None = None
        self._back: tuple | None = None  # (texture, fbo): the second buffer for blurring
        self._light: list[moderngl.Texture] = []
        self._light_fbos: dict[int, moderngl.Framebuffer] = {}
        self._layers: tuple | None = None  # (texture array, layered framebuffer to clear it)
        self._occ_tex: moderngl.Texture3D | None = None
        self._blocks: tuple | None = None  # (data, min, max) per block
        self._occ_key: np.ndarray | None = None
        self._occ: np.ndarray | None = None
        self._surfaces: tuple | None = None  # (key, ambient, direct, depth, fbo, eye+depth fbo)
        self._surface_t: tuple | None = None  # (key, texture, fbo)
        self._caster: tuple | None = None  # (size, texture, renderbuffer, fbo)
        self.vbo: moderngl.Buffer | None = None
        self.aux_vbo: moderngl.Buffer | None = None
        self.surface_vbo: moderngl.Buffer | None = None
        self.cover_vbo: moderngl.Buffer | None = None
        self._surface_source: object = None  # the SurfaceSet in surface_vbo
        self.vbo_generation = 0  # bumps when the buffer is re-allocated (VAOs must follow)

    # -- volume and transfer function --------------------------------------------------------

    def set_volume(self, volume: Volume) -> None:
        """Upload ``volume`` unless it is the one already on the GPU; set the value mapping."""
        if self._volume_data is not volume.data:
            up = plan_upload(volume)
            key = (volume.dims, up.dtype, up.components)
            if self._volume_tex is None or self._volume_key != key:
                if self._volume_tex is not None:
                    self._volume_tex.release()
                    self._volume_tex = self._volume_key = None
                self._volume_data = None
                try:
                    tex = self.ctx.texture3d(
                        volume.dims, up.components, dtype=up.dtype, alignment=1
                    )
                except moderngl.Error as exc:
                    raise GLError(
                        f"cannot create a {' x '.join(map(str, volume.dims))} volume texture"
                        f" ({exc}); try a smaller --max-size"
                    ) from None
                tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
                tex.repeat_x = tex.repeat_y = tex.repeat_z = False
                self._volume_tex, self._volume_key = tex, key
            self._volume_tex.write(up.array)
            self._volume_data = volume.data
            self._texel_scale, self._texel_offset = up.texel_scale, up.texel_offset
            self.masked = up.masked
        lo, hi = volume.effective_window
        self.value_map = (
            self._texel_scale / (hi - lo),
            (self._texel_offset - lo) / (hi - lo),
        )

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

    @property
    def lut(self) -> np.ndarray:
        """The transfer-function table last written."""
        return self._lut

    @property
    def texel_scale(self) -> float:
        """value = texel * texel_scale for the uploaded volume."""
        return self._texel_scale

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

    # -- opaque surfaces ---------------------------------------------------------------------

    def surfaces(self, size: tuple[int, int], precision: str) -> moderngl.Framebuffer:
        """The geometry buffer of ``size``: the surfaces' ambient and direct terms and their
        depth (a depth texture), bound to their units."""
        key = (size, precision)
        if self._surfaces is None or self._surfaces[0] != key:
            self._release_surfaces()
            amb = self.ctx.texture(size, 4, dtype=_FLOAT[precision])
            direct = self.ctx.texture(size, 4, dtype=_FLOAT[precision])
            depth = self.ctx.depth_texture(size)
            for t in (amb, direct, depth):
                t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            fbo = self.ctx.framebuffer(color_attachments=[amb, direct], depth_attachment=depth)
            self._surfaces = (key, amb, direct, depth, fbo, None)
        _, amb, direct, depth, fbo, _ = self._surfaces
        amb.use(UNIT_SURFACE_AMBIENT)
        direct.use(UNIT_SURFACE_DIRECT)
        depth.use(UNIT_DEPTH)
        return fbo

    def eye_depth(self, size: tuple[int, int], precision: str) -> moderngl.Framebuffer:
        """The eye buffer with the surfaces' depth attached, depth writes off: slices drawn
        into it with the depth test on are hidden behind the surfaces."""
        fbo = self.eye(size, precision)
        self.surfaces(size, precision)
        key, amb, direct, depth, gfbo, both = self._surfaces
        if both is None:
            both = self.ctx.framebuffer(
                color_attachments=fbo.color_attachments, depth_attachment=depth
            )
            both.depth_mask = False
            self._surfaces = (key, amb, direct, depth, gfbo, both)
        depth.use(UNIT_DEPTH)
        return both

    def surface_t(self, size: tuple[int, int], precision: str) -> moderngl.Framebuffer:
        """The per-pixel volume transmittance at the surfaces, bound to its unit."""
        key = (size, precision)
        if self._surface_t is None or self._surface_t[0] != key:
            self._release_pair(self._surface_t)
            tex = self.ctx.texture(size, 1, dtype=_FLOAT[precision])
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._surface_t = (key, tex, self.ctx.framebuffer(color_attachments=[tex]))
        self._surface_t[1].use(UNIT_SURFACE_T)
        return self._surface_t[2]

    def caster_map(self, size: int) -> moderngl.Framebuffer:
        """The meshes' caster map (R x R, float32 distance from the light, with a depth buffer
        that keeps the nearest), bound to its unit."""
        if self._caster is None or self._caster[0] != size:
            self._release_caster()
            tex = self.ctx.texture((size, size), 1, dtype="f4")
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            tex.repeat_x = tex.repeat_y = False
            rb = self.ctx.depth_renderbuffer((size, size))
            fbo = self.ctx.framebuffer(color_attachments=[tex], depth_attachment=rb)
            self._caster = (size, tex, rb, fbo)
        self._caster[1].use(UNIT_CASTER)
        return self._caster[3]

    def upload_surfaces(self, surfaces) -> None:
        """Write the frame's surface triangles (:class:`mspp.mesh.SurfaceSet`) unless they are
        those already uploaded."""
        if surfaces is not self._surface_source:
            self.surface_vbo = self._write(self.surface_vbo, surfaces.records, 1 << 12)
            self._surface_source = surfaces

    def upload_covers(self, data: np.ndarray) -> None:
        """Write the surface passes' screen-space covers."""
        self.cover_vbo = self._write(self.cover_vbo, data, 1 << 12)

    def _release_surfaces(self) -> None:
        if self._surfaces is not None:
            self._home.use()
            _, amb, direct, depth, fbo, both = self._surfaces
            for obj in (both, fbo, amb, direct, depth):
                if obj is not None:
                    obj.release()
            self._surfaces = None

    def _release_caster(self) -> None:
        if self._caster is not None:
            self._home.use()
            _, tex, rb, fbo = self._caster
            for obj in (fbo, tex, rb):
                obj.release()
            self._caster = None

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

    def attenuation_back(self, size: int, precision: str) -> moderngl.Framebuffer:
        """The second light / attenuation buffer, to write a blurred copy of the first (bound
        to its unit as the source); :meth:`swap_attenuation` makes it the current one."""
        self._ensure_light(size, precision)
        if self._back is None:
            tex = self._light_texture(size, precision)
            self._back = (tex, self.ctx.framebuffer(color_attachments=[tex]))
        self._attenuation.use(UNIT_T)
        return self._back[1]

    def swap_attenuation(self) -> None:
        """Exchange the current and the back light / attenuation buffers."""
        tex, fbo = self._back
        self._back = (self._attenuation, self._attenuation_fbo)
        self._attenuation, self._attenuation_fbo = tex, fbo

    def read_attenuation(self) -> np.ndarray | None:
        """The light / attenuation buffer as float32 ``(R, R)`` (row 0 = light-clip y = -1),
        or None before any shadowed frame."""
        if self._attenuation is None:
            return None
        r = self._attenuation.size[0]
        raw = self._attenuation.read(alignment=1)
        dtype = np.float32 if self._light_key[1] == "float32" else np.float16
        return np.frombuffer(raw, dtype=dtype).reshape(r, r).astype(np.float32)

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

    def light_layers(self, n: int, size: int, precision: str, blur: bool = False) -> None:
        """Fused MSPP: a texture array of at least ``n`` one-channel layers holding
        ``T_0..T_{n-1}``, bound to its unit (read, filtered) and to its image unit (written);
        the attenuation buffer is bound as an image (with ``blur``: the current one as the
        blur source, the back one as the image written)."""
        self._ensure_light(size, precision)
        if self._layers is None or self._layers[0].layers < n:
            self._release_pair(self._layers)
            tex = self.ctx.texture_array((size, size, n), 1, dtype=_FLOAT[precision])
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            self._layers = (tex, self.ctx.framebuffer(color_attachments=[tex]))
        tex = self._layers[0]
        tex.use(UNIT_LAYERS)
        tex.bind_to_image(IMAGE_LAYERS, read=False, write=True)
        if blur:
            self.attenuation_back(size, precision)
            self._back[0].bind_to_image(IMAGE_A, read=True, write=True)
        else:
            self._attenuation.bind_to_image(IMAGE_A, read=True, write=True)

    def clear_light_layers(self, value: float) -> None:
        """Set every texel of every layer of :meth:`light_layers`' array to ``value``."""
        self._layers[1].clear(value, value, value, value)

    def raster(self, size: tuple[int, int], role: str = "eye") -> moderngl.Framebuffer:
        """A framebuffer of ``size`` whose only attachment is a dummy 8-bit renderbuffer: a
        raster target for passes that write images instead (llvmpipe overwrites image stores
        into a texture that is also the bound colour attachment). One per ``role`` (``eye``,
        ``light``), replaced when its size changes."""
        size = tuple(size)
        entry = self._rasters.get(role)
        if entry is None or entry[0] != size:
            self._release_pair(entry)
            rb = self.ctx.renderbuffer(size, 1, dtype="f1")
            self._rasters[role] = (size, rb, self.ctx.framebuffer(color_attachments=[rb]))
        return self._rasters[role][2]

    def bind_eye_image(self) -> None:
        """The eye buffer as a read/write image (fused MSPP composites by load/store)."""
        self._eye[1].bind_to_image(IMAGE_EYE, read=True, write=True)

    def set_occupancy(self, volume: Volume, lut: np.ndarray) -> np.ndarray:
        """Upload the coarse block grid for empty-space skipping (:func:`mspp.emptyspace.
        occupancy`) unless it is unchanged; returns the grid ``[bz][by][bx]`` of bools."""
        if self._blocks is None or self._blocks[0] is not volume.data:
            self._blocks = (volume.data, *block_min_max(volume.data))
            self._occ_key = None
            if self._occ_tex is not None:
                self._occ_tex.release()
                self._occ_tex = None
        window = volume.effective_window
        key = np.concatenate([lut[:, 3], np.asarray(window, dtype=np.float64)])
        if self._occ_key is None or not np.array_equal(self._occ_key, key):
            _, bmin, bmax = self._blocks
            self._occ = occupancy(bmin, bmax, lut, window)
            # the shaders look up the grid grown by a block (fused_common.glsl)
            data = np.ascontiguousarray(dilate(self._occ).astype(np.uint8) * 255)
            if self._occ_tex is None:
                nz, ny, nx = data.shape
                self._occ_tex = self.ctx.texture3d((nx, ny, nz), 1, dtype="f1", alignment=1)
                self._occ_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
                self._occ_tex.repeat_x = self._occ_tex.repeat_y = self._occ_tex.repeat_z = False
            self._occ_tex.write(data)
            self._occ_key = key
        self._occ_tex.use(UNIT_OCCUPANCY)
        return self._occ

    # -- geometry ----------------------------------------------------------------------------

    def _write(self, buf: moderngl.Buffer | None, data: np.ndarray, least: int):
        """Write ``data`` into ``buf``, re-allocating (doubling) only when it does not fit."""
        nbytes = data.nbytes
        if buf is None or buf.size < nbytes:
            if buf is not None:
                buf.release()
            buf = self.ctx.buffer(reserve=max(least, 1 << max(nbytes - 1, 1).bit_length()))
            self.vbo_generation += 1
        if nbytes:
            buf.write(data.tobytes())
        return buf

    def upload_vertices(self, records: np.ndarray) -> None:
        """Write this frame's slice vertices (:meth:`SliceStack.interleaved`)."""
        self.vbo = self._write(self.vbo, records, 1 << 16)

    def upload_aux(self, data: np.ndarray) -> None:
        """Write the second, small per-frame vertex buffer (fused MSPP's slab covers)."""
        self.aux_vbo = self._write(self.aux_vbo, data, 1 << 14)

    # -- release -----------------------------------------------------------------------------

    def _release_pair(self, entry) -> None:
        """Release an entry ending in ``(texture or renderbuffer, framebuffer)`` (a key may
        come first), the framebuffer first."""
        if entry is not None:
            self._home.use()
            entry[-1].release()
            entry[-2].release()

    def _release_light(self) -> None:
        self._home.use()
        for fbo in self._light_fbos.values():
            fbo.release()
        for tex in self._light:
            tex.release()
        self._release_pair(self._layers)
        self._layers = None
        if self._attenuation is not None:
            self._attenuation_fbo.release()
            self._attenuation.release()
        if self._back is not None:
            self._back[1].release()
            self._back[0].release()
            self._back = None
        self._light, self._light_fbos = [], {}
        self._attenuation = self._attenuation_fbo = None
        self._light_key = None

    def release(self) -> None:
        """Free every GL object this owns."""
        self._release_light()
        self._release_pair(self._eye)
        self._release_pair(self._resolve)
        for pair in self._rasters.values():
            self._release_pair(pair)
        self._rasters = {}
        self._release_surfaces()
        self._release_pair(self._surface_t)
        self._release_caster()
        self._eye = self._resolve = self._surface_t = None
        for obj in (
            self._volume_tex,
            self._lut_tex,
            self.vbo,
            self.aux_vbo,
            self._occ_tex,
            self.surface_vbo,
            self.cover_vbo,
        ):
            if obj is not None:
                obj.release()
        self._volume_tex = self._lut_tex = self.vbo = self.aux_vbo = self._occ_tex = None
        self.surface_vbo = self.cover_vbo = self._surface_source = None
        self._blocks = self._occ_key = self._occ = None
        self._volume_data = self._lut = None
        self._volume_key = None
