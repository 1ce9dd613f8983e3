"""The renderer: owns the GL context's resources, runs a method, collects statistics, reads back.

``Renderer`` is a context manager. Textures, framebuffers, programs and buffers are created on
first use and reused by later frames; :meth:`Renderer.release` (or leaving the ``with`` block)
frees them. :func:`render` is the one-shot form.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import moderngl
import numpy as np

from .errors import InputError
from .emptyspace import occupied_bounds
from .geometry import (
    box_corners,
    check_point_light,
    light_matrix,
    light_texel_size,
    point_light_matrix,
)
from .gpu.context import create_context, describe, max_color_attachments
from .gpu.passes import Frame, Passes
from .gpu.targets import Targets
from .mesh import Ground, Mesh, scene_surfaces
from .methods import get_method
from .resample import fit
from .scene import (
    Camera,
    DirectionalLight,
    Illumination,
    Light,
    PointLight,
    RenderSettings,
    TransferFunction,
    Volume,
    srgb_to_linear,
)

__all__ = ["FrameStats", "Renderer", "render"]


@dataclass(frozen=True)
class FrameStats:
    """Statistics of one frame.

    Attributes
    ----------
    passes : int
        Rendering passes: one target bound with one blend state and drawn into (the final
        resolve included).
    target_switches : int
        Times the bound framebuffer changed.
    draw_calls : int
        Draw calls issued.
    gpu_ms : float
        GPU time of the frame from a timer query (NaN where the driver gave none: llvmpipe's
        first timed frame of a context).
    wall_ms : float
        CPU wall time of the frame, read-back included.
    breakdown : dict of str to float, optional
        ms by pass kind (eye, light, light-mrt, attenuation, blur, fused-light, fused-eye,
        resolve) when the renderer's ``profile`` is on, each pass bracketed by ``glFinish``
        and timed on the CPU clock; then ``gpu_ms`` is their sum.
    buffer_bytes : int
        GPU memory of the render targets the frame used: the eye buffer, the 8-bit resolve
        target and the light-resolution buffers its method needs (half-angle: ``T``; MSPP:
        ``L_0..L_{n-1}`` and ``A``); with opaque surfaces also the geometry buffer (ambient
        and direct terms, depth), the per-pixel transmittance and the caster map (distance and
        depth). The volume and transfer-function textures are not counted.
    """

    method: str
    slices: int
    slices_per_pass: int
    shadows: bool
    size: tuple[int, int]
    light_size: int
    passes: int
    target_switches: int
    draw_calls: int
    gpu_ms: float
    wall_ms: float
    buffer_bytes: int
    breakdown: dict[str, float] | None = None

    def as_rows(self) -> list[tuple[str, str]]:
        """``(label, value)`` pairs for printing."""
        return [
            ("method", self.method),
            ("slices", str(self.slices)),
            ("slices per pass", str(self.slices_per_pass)),
            ("shadows", "on" if self.shadows else "off"),
            ("image", f"{self.size[0]}x{self.size[1]}"),
            ("light buffer", f"{self.light_size}x{self.light_size}"),
            ("passes", str(self.passes)),
            ("render-target switches", str(self.target_switches)),
            ("draw calls", str(self.draw_calls)),
            ("GPU time", f"{self.gpu_ms:.2f} ms"),
            ("wall time", f"{self.wall_ms:.2f} ms"),
            ("buffer memory", f"{self.buffer_bytes / 2**20:.1f} MiB"),
        ]


def _size(size: Sequence[int]) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in size)
    except (TypeError, ValueError):
        raise InputError(f"size must be two integers (W, H), got {size!r}") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise InputError(f"image size must be 1..16384 on each side, got {w}x{h}")
    return w, h


class Renderer:
    """Offscreen volume renderer that keeps its GPU resources between frames.

    Parameters
    ----------
    size : tuple of int
        Image size ``(W, H)``.
    ctx : moderngl.Context, optional
        An existing context to render with (not released by this object). By default a
        standalone EGL context is created and owned.
    settings : RenderSettings, optional
        Default settings for :meth:`render`; keywords given there override them.

    Examples
    --------
    >>> with mspp.Renderer(size=(512, 512)) as r:          # doctest: +SKIP
    ...     img = r.render(volume, method="mspp", slices_per_pass=4)
    ...     print(r.stats.gpu_ms)
    """

    def __init__(
        self,
        size: Sequence[int] = (512, 512),
        *,
        ctx: moderngl.Context | None = None,
        settings: RenderSettings | None = None,
    ):
        self.size = _size(size)
        self.settings = settings or RenderSettings()
        self._owns_ctx = ctx is None
        self.ctx = create_context() if ctx is None else ctx
        self.targets = Targets(self.ctx)
        self.passes = Passes(self.ctx, self.targets)
        self.max_targets = max_color_attachments(self.ctx)
        self.stats: FrameStats | None = None
        self.profile = False  # time each pass (FrameStats.breakdown) instead of the frame
        self._query = self.ctx.query(time=True)
        self._fitted: tuple[np.ndarray, int, Volume] | None = None
        self._surfaces: tuple | None = None  # (key, meshes, SurfaceSet): reused while unchanged
        self._output: moderngl.Framebuffer | None = None

    @property
    def framebuffer(self) -> moderngl.Framebuffer | None:
        """The 8-bit sRGB target the last frame was resolved into (GL orientation: row 0 at
        the bottom), owned by this renderer and reused by the next frame; None before the
        first frame. A window blits it with ``ctx.copy_framebuffer(ctx.screen, fb)``."""
        return self._output

    @property
    def gl_description(self) -> str:
        """``renderer / version`` of the GL context."""
        return describe(self.ctx)

    # -- context manager -------------------------------------------------------------------

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        """Free all GL resources (and the context, when this renderer created it)."""
        if self.ctx is None:
            return
        self.passes.release()
        self.targets.release()
        self._output = None
        if self._owns_ctx:
            self.ctx.release()
        self.ctx = None

    def light_buffer(self) -> np.ndarray | None:
        """The last frame's final light transmittance (half-angle's ``T`` after the last slice,
        MSPP's attenuation ``A``) as float32 ``(R, R)`` in [0, 1], row 0 at the top as seen
        from the light; None when the last frame had no shadows."""
        if self.stats is None or not self.stats.shadows:
            return None
        a = self.targets.read_attenuation()
        return None if a is None else np.clip(a[::-1], 0.0, 1.0)

    @staticmethod
    def _blur_radius(illum: Illumination, light_step: float, light_vp, size: int) -> float:
        """Translucency: the per-slice blur radius in light texels (translucency times the
        light-path step, over the texel's world size)."""
        if illum.translucency <= 0:
            return 0.0
        texel = light_texel_size(light_vp, size)  # at the box centre
        return illum.translucency * light_step / texel

    def _scene_surfaces(self, meshes, ground, camera: Camera, extents: np.ndarray):
        """:func:`mspp.mesh.scene_surfaces`, cached while the same (immutable) meshes, ground,
        up axis and box come back, so their triangles are built and uploaded once."""
        meshes = (meshes,) if isinstance(meshes, Mesh) else tuple(meshes)
        key = (tuple(map(id, meshes)), ground, camera.up, tuple(float(x) for x in extents))
        if self._surfaces is None or self._surfaces[0] != key:
            surfaces = scene_surfaces(meshes, ground, camera, extents)
            self._surfaces = (key, meshes, surfaces)  # the meshes keep their ids valid
        return self._surfaces[2]

    @staticmethod
    def _surface_bytes(frame: Frame, texel: int) -> int:
        """GPU memory of the opaque surfaces' targets (see :attr:`FrameStats.buffer_bytes`)."""
        if frame.surfaces is None:
            return 0
        w, h = frame.size
        total = w * h * (2 * texel + 4 + texel // 4)  # ambient, direct, depth, transmittance
        if frame.caster_vp is not None:
            total += frame.light_size**2 * 8  # distance (float32) and depth
        return total

    def _gpu_ms(self) -> float:
        ns = self._query.elapsed
        # llvmpipe answers the first timed frame of a context with 2**32 - 1 ns: not a time.
        return float("nan") if ns >= 2**32 - 1 or ns < 0 else ns / 1e6

    # -- rendering -------------------------------------------------------------------------

    @property
    def max_texture_size(self) -> int:
        """The driver's largest 3-D texture side (``GL_MAX_3D_TEXTURE_SIZE``)."""
        return int(self.ctx.info["GL_MAX_3D_TEXTURE_SIZE"])

    def fit_volume(self, volume: Volume, budget_mib: int | None = None) -> Volume:
        """``volume``, or its announced downsampling when it exceeds the 3-D texture limit or
        the memory budget (``RenderSettings.max_volume_mib``). Cached per data array."""
        budget = (budget_mib or self.settings.max_volume_mib) * 2**20
        c = self._fitted
        if c is None or c[0] is not volume.data or c[1] != budget:
            fitted = fit(
                volume,
                self.max_texture_size,
                budget,
                reason="the GPU's 3-D texture size or the volume memory budget",
            )
            self._fitted = c = (volume.data, budget, fitted)
        fitted = c[2]
        if fitted.data is volume.data:
            return volume
        return fitted.with_window(volume.effective_window)

    def resolve_settings(self, **overrides) -> RenderSettings:
        """This renderer's settings with the non-``None`` keywords replaced (validated)."""
        given = {k: v for k, v in overrides.items() if v is not None}
        if "background" in given:
            given["background"] = tuple(given["background"])
        return replace(self.settings, **given)

    def render(
        self,
        volume: Volume,
        *,
        tf: TransferFunction | str | None = None,
        camera: Camera | None = None,
        light: Light | None = None,
        illumination: Illumination | None = None,
        method: str | None = None,
        slices: int | None = None,
        slices_per_pass: int | None = None,
        shadows: bool | None = None,
        size: Sequence[int] | None = None,
        background: Sequence[float] | None = None,
        light_size: int | None = None,
        precision: str | None = None,
        early_termination: float | None = None,
        skip_empty: bool | None = None,
        max_volume_mib: int | None = None,
        meshes: Sequence[Mesh] = (),
        ground: Ground | bool | None = None,
        readback: bool = True,
    ) -> np.ndarray | None:
        """Render one frame.

        Parameters
        ----------
        volume : Volume
            The data; uploaded once and reused while the same array is passed.
        tf : TransferFunction or str, optional
            Transfer function or preset name (default ``grayscale``).
        camera : Camera, optional
            Default :class:`Camera`.
        light : DirectionalLight or PointLight, optional
            Default :class:`DirectionalLight`. A :class:`PointLight` must lie outside the
            volume's bounding sphere.
        illumination : Illumination, optional
            Translucency, shadow tint and local shading (default: hard grey shadows, no
            local shading).
        method, slices, slices_per_pass, shadows, background, light_size, precision, \
early_termination, skip_empty, max_volume_mib
            Override the :class:`RenderSettings` fields of the same names.
        size : tuple of int, optional
            Image size; changes this renderer's size.
        meshes : sequence of Mesh
            Opaque meshes in the scene: drawn with correct depth against the volume, shadowed
            by it and shadowing it (shadowed methods with shadows on).
        ground : Ground or bool, optional
            A ground plane under the volume (``True``: the default :class:`Ground`).
        readback : bool
            Read the image back to the CPU (default). ``False`` leaves it only in
            :attr:`framebuffer` (the viewer blits it to its window) and returns ``None``.

        Returns
        -------
        numpy.ndarray or None
            ``(H, W, 4)`` uint8 sRGB image, row 0 at the top (``None`` without ``readback``).
            :attr:`stats` holds the frame's :class:`FrameStats`.
        """
        if self.ctx is None:
            raise InputError("this Renderer was released; create a new one")
        if not isinstance(volume, Volume):
            raise InputError(f"render() needs a mspp.Volume, got {type(volume).__name__}")
        if size is not None:
            self.size = _size(size)
        s = self.resolve_settings(
            method=method,
            slices=slices,
            slices_per_pass=slices_per_pass,
            shadows=shadows,
            background=background,
            light_size=light_size,
            precision=precision,
            early_termination=early_termination,
            skip_empty=skip_empty,
            max_volume_mib=max_volume_mib,
        )
        tf = TransferFunction.preset(tf) if isinstance(tf, str) else tf
        tf = tf or TransferFunction.preset("grayscale")
        camera = camera or Camera()
        light = light or DirectionalLight()
        illum = illumination or Illumination()
        if ground is True:
            ground = Ground()
        elif ground is False:
            ground = None
        if ground is not None and not isinstance(ground, Ground):
            raise InputError(f"ground must be a mspp.Ground or a bool, got {type(ground).__name__}")
        m = get_method(s.method)
        shadows_on = s.shadows and m.casts_shadows
        m.check(s.slices_per_pass, self.max_targets, shadows_on)
        n = s.slices_per_pass if m.multi_slice else 1

        volume = self.fit_volume(volume, s.max_volume_mib)
        t0 = time.perf_counter()
        extents = volume.extents
        wv = camera.view_direction()
        wl = light.world_direction(camera)  # a point light's: to the box centre
        light_pos = light.world_position(camera) if isinstance(light, PointLight) else None
        if light_pos is not None:
            check_point_light(light_pos, extents)
        self.targets.set_volume(volume)
        self.targets.set_lut(tf.lut())
        skip_empty = s.skip_empty and m.uses_occupancy
        bounds = None
        if skip_empty:
            occ = self.targets.set_occupancy(volume, self.targets.lut)
            # Nothing occupied: an empty box still gets its (empty) slices through the box.
            bounds = occupied_bounds(occ, volume.dims, extents)
        stack = m.slices(wv, wl, extents, s.slices, bounds, light_pos)
        eye_step, light_step = m.steps(stack, wv, wl)
        d0 = volume.reference_step
        # A point light's light step varies over the box (dh / |dot(wl(x), h)|): the shaders
        # take dh and divide per fragment.
        light_exponent = (stack.spacing if light_pos is not None else light_step) / d0
        w, h = self.size
        surfaces = self._scene_surfaces(meshes, ground, camera, extents)
        depth_radius = None
        if surfaces is not None:  # near and far around the surfaces too
            corners = np.concatenate([box_corners(extents), _aabb(surfaces.lo, surfaces.hi)])
            depth_radius = float(np.linalg.norm(corners, axis=1).max())
        eye_vp = camera.projection_matrix(extents, w / h, depth_radius) @ camera.view_matrix(
            extents
        )

        if light_pos is None:
            light_vp = light_matrix(wl, extents)
        else:
            light_vp = point_light_matrix(light_pos, box_corners(extents))
        caster_vp, caster_texel = None, 0.0
        if surfaces is not None and surfaces.caster_count and shadows_on:
            caster_vp, caster_texel = _caster_projection(
                light_vp, wl, light_pos, extents, surfaces, s.light_size
            )
        frame = Frame(
            size=self.size,
            light_size=s.light_size,
            precision=s.precision,
            stack=stack,
            eye_vp=eye_vp,
            light_vp=light_vp,
            extent=extents,
            eye_exponent=eye_step / d0,
            light_exponent=light_exponent,
            light_color=srgb_to_linear(light.color),
            ambient=light.ambient,
            background=srgb_to_linear(s.background),
            value_map=self.targets.value_map,
            composite=m.composite,
            volume_dims=volume.dims,
            early_termination=s.early_termination,
            skip_empty=skip_empty,
            masked=self.targets.masked,
            shading=1 if illum.shading == "phong" else 0,
            tint_exponent=tuple(2.0 - t for t in illum.shadow_tint),
            blur_radius=self._blur_radius(illum, light_step, light_vp, s.light_size)
            if shadows_on
            else 0.0,
            phong=(illum.diffuse, illum.specular, illum.shininess),
            to_light=tuple(-wl),
            light_position=None if light_pos is None else tuple(light_pos),
            eye_pos=tuple(camera.eye(extents)),
            view_dir=tuple(wv),
            orthographic=camera.projection == "orthographic",
            surfaces=surfaces,
            surface_shadows=shadows_on,
            caster_vp=caster_vp,
            caster_texel=caster_texel,
        )
        p = self.passes
        p.profiling = self.profile
        if self.profile:  # every pass timed on its own (see Passes.pass_times)
            self.ctx.finish()
            p.begin_frame(frame)
            p.surface_setup()
            p.clear_eye()
            m.run(p, shadows_on, n)
            fbo = p.resolve()
            breakdown = p.pass_times()
            gpu_ms = sum(breakdown.values())
        else:
            with self._query:
                p.begin_frame(frame)
                p.surface_setup()
                p.clear_eye()
                m.run(p, shadows_on, n)
                fbo = p.resolve()
            breakdown = None
        self._output = fbo
        image = None
        if readback:
            data = fbo.read(components=4, alignment=1)
            image = np.frombuffer(data, dtype=np.uint8).reshape(h, w, 4)[::-1].copy()
        wall = (time.perf_counter() - t0) * 1e3
        c = p.counts
        texel = 16 if s.precision == "float32" else 8  # RGBA eye texel; light texels are R
        self.stats = FrameStats(
            method=m.name,
            slices=s.slices,
            slices_per_pass=n,
            shadows=shadows_on,
            size=self.size,
            light_size=s.light_size,
            passes=c.passes,
            target_switches=c.target_switches,
            draw_calls=c.draw_calls,
            gpu_ms=self._gpu_ms() if breakdown is None else gpu_ms,
            breakdown=breakdown,
            wall_ms=wall,
            buffer_bytes=m.light_targets(shadows_on, n) * s.light_size**2 * (texel // 4)
            + w * h * texel
            + w * h * 4
            + self._surface_bytes(frame, texel),
        )
        return image


def _aabb(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners of the box ``[lo, hi]``."""
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
    return np.where(bits == 1, hi, lo)


def _caster_projection(light_vp, wl, light_pos, extents, surfaces, size: int):
    """The caster map's projection, covering the box and the meshes from the light, and its
    texel size (world units for a directional light, per unit distance for a point light).

    A point light among the meshes (some of their bounding box behind it) keeps the box's
    frustum: only the meshes inside it cast shadows then.
    """
    points = np.concatenate([box_corners(extents), _aabb(surfaces.caster_lo, surfaces.caster_hi)])
    if light_pos is None:
        vp = light_matrix(wl, extents, points=points)
        return vp, light_texel_size(vp, size)
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    ahead = (points - light_pos) @ (centre - light_pos)
    vp = light_vp
    if ahead.min() > 1e-6 * float(np.linalg.norm(centre - light_pos)) ** 2:
        vp = point_light_matrix(light_pos, points)
    at = centre if vp is not light_vp else np.zeros(3)
    return vp, light_texel_size(vp, size, at) / float(np.linalg.norm(at - light_pos))


def render(volume: Volume, *, size: Sequence[int] = (512, 512), **kwargs) -> np.ndarray:
    """Render one image with a temporary :class:`Renderer` (keywords as :meth:`Renderer.render`).

    Returns an ``(H, W, 4)`` uint8 sRGB array.
    """
    with Renderer(size=size) as r:
        return r.render(volume, **kwargs)
