"""Planning a frame: (volume description, scene, settings, capabilities) -> :class:`FramePlan`.

Pure NumPy, no GL: :func:`plan_frame` slices the box, orders and groups the slices, computes
the eye, light and caster projections, the steps and every frame constant, and has the method
emit its passes between the shared ones (surfaces, eye clear, resolve). ``Renderer.plan`` calls
it with the renderer's cached volume description; tests call it with
:func:`volume_info` and a :class:`~mspp.gpu.context.Capabilities`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .clipping import ClipRegion
from .emptyspace import BLOCK, block_min_max, dilate, occupancy, occupied_bounds
from .errors import InputError
from .frame import FRAME, Binding, Occluders
from .geometry import (
    box_corners,
    check_point_light,
    light_matrix,
    light_texel_size,
    point_light_matrix,
)
from .gpu.specs import Capabilities, TextureSpec
from .gpu.upload import VolumeUpload, plan_upload
from .mesh import SurfaceSet
from .methods import get_method
from .methods.common import clear_eye, declare_eye, resolve, surface_setup
from .plan import Frame, FramePlan, PlanBuilder, VolumeInfo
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

__all__ = ["plan_frame", "volume_info"]

SLICE_ATTRIBUTES = (("in_pos", "3f"), ("in_slice", "1i"))
_DEFAULTS = (Camera(), DirectionalLight(), Illumination())  # immutable: made once


def volume_info(
    volume: Volume,
    upload: VolumeUpload | None = None,
    blocks: tuple[np.ndarray, np.ndarray] | None = None,
    key: object = None,
    need_blocks: bool = True,
    cache: dict | None = None,
) -> VolumeInfo:
    """The description of ``volume`` that planning needs (``upload`` and ``blocks`` may come
    from a cache: :func:`~mspp.gpu.upload.plan_upload`, :func:`~mspp.emptyspace.block_min_max`;
    computed here otherwise; without ``need_blocks`` none are, and empty-space skipping is
    off)."""
    up = plan_upload(volume) if upload is None else upload
    lo, hi = volume.effective_window
    value_map = (up.texel_scale / (hi - lo), (up.texel_offset - lo) / (hi - lo))
    spec = TextureSpec("volume", volume.dims, up.components, up.dtype, linear=True, target=False)
    return VolumeInfo(
        key=("volume", id(volume.data)) if key is None else key,
        dims=volume.dims,
        extents=volume.extents,
        reference_step=volume.reference_step,
        window=(lo, hi),
        value_map=value_map,
        texture=spec,
        masked=up.masked,
        blocks=block_min_max(volume.data) if blocks is None and need_blocks else blocks,
        cache={} if cache is None else cache,
    )


def _occupancy(volume: VolumeInfo, lut: np.ndarray, clip: ClipRegion):
    """The occupied sub-box and the grown block grid the fused shaders read (fused_common.glsl)
    for the transfer function ``lut``, blocks cut away by ``clip`` counted empty; kept in the
    volume's cache per (window, opacities, clipping)."""
    key = ("occupancy", volume.window, lut[:, 3].tobytes(), clip.key)
    hit = volume.cache.get(key)
    if hit is None:
        occ = clip.clip_occupancy(occupancy(*volume.blocks, lut, volume.window), volume.dims)
        # Nothing occupied: an empty box still gets its (empty) slices through the box.
        bounds = occupied_bounds(occ, volume.dims, volume.extents)
        hit = (bounds, np.ascontiguousarray(dilate(occ).astype(np.uint8) * 255))
        for old in [k for k in volume.cache if k[0] == "occupancy"][:-3]:
            del volume.cache[old]  # a few transfer functions at most (an editor's recent ones)
        volume.cache[key] = hit
    return hit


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


def _blur_radius(illum: Illumination, light_step: float, light_vp, size: int) -> float:
    """Translucency: the per-slice blur radius in light texels (translucency times the
    light-path step, over the texel's world size)."""
    if illum.translucency <= 0:
        return 0.0
    texel = light_texel_size(light_vp, size)  # at the box centre
    return illum.translucency * light_step / texel


def plan_frame(
    volume: VolumeInfo,
    settings: RenderSettings,
    size: Sequence[int],
    caps: Capabilities,
    *,
    tf: TransferFunction,
    camera: Camera | None = None,
    light: Light | None = None,
    illumination: Illumination | None = None,
    surfaces: SurfaceSet | None = None,
    surfaces_key: object = None,
) -> FramePlan:
    """Plan one frame (no GL).

    Parameters
    ----------
    volume : VolumeInfo
        The volume's description (:func:`volume_info`).
    settings : RenderSettings
        Method and its parameters.
    size : (int, int)
        Image size.
    caps : Capabilities
        What the context that will execute the plan offers.
    tf, camera, light, illumination
        The scene (defaults: :class:`Camera`, :class:`DirectionalLight`,
        :class:`Illumination`).
    surfaces : SurfaceSet, optional
        The frame's opaque surfaces (:func:`mspp.mesh.scene_surfaces`), with a key that
        identifies them (an executor uploads them again only when it changes).
    """
    s = settings
    camera = camera or _DEFAULTS[0]
    light = light or _DEFAULTS[1]
    illum = illumination or _DEFAULTS[2]
    w, h = (int(x) for x in size)
    m = get_method(s.method)
    shadows = s.shadows and m.casts_shadows
    m.check(s.slices_per_pass, caps.max_color_attachments, shadows)
    if s.light_size > caps.max_texture_size:
        raise InputError(
            f"light buffer {s.light_size} exceeds this GPU's texture size"
            f" {caps.max_texture_size}; use a smaller light size"
        )

    extents = volume.extents
    wv = camera.view_direction()
    wl = light.world_direction(camera)  # a point light's: to the box centre
    light_pos = light.world_position(camera) if isinstance(light, PointLight) else None
    if light_pos is not None:
        check_point_light(light_pos, extents)
    lut = np.ascontiguousarray(tf.lut(), dtype=np.float32)

    # the crop and the clip planes: the slices span the crop box, their polygons are cut from
    # what is kept (clipping.py); every sample is tested (clip.glsl)
    clip = ClipRegion(s.crop, s.clip_planes, extents)
    skip_empty = s.skip_empty and m.uses_occupancy and volume.blocks is not None
    occupied = occ_grid = None
    if skip_empty:
        occupied, occ_grid = _occupancy(volume, lut, clip)
    bounds = clip.polygon_bounds(occupied)

    group = m.group_size(s.slices_per_pass, s.slices)
    starts = np.arange(0, s.slices, group, dtype=np.int64)
    groups = np.stack([starts, np.minimum(starts + group, s.slices)], axis=1).reshape(-1, 2)
    planes = m.polygon_planes(groups)
    stack = m.slices(wv, wl, extents, s.slices, bounds, light_pos, planes, clip.box)
    eye_step, light_step = m.steps(stack, wv, wl)
    d0 = volume.reference_step
    # A point light's light step varies over the box (dh / |dot(wl(x), h)|): the shaders
    # take dh and divide per fragment.
    light_exponent = (stack.spacing if light_pos is not None else light_step) / d0

    depth_radius = None
    if surfaces is not None:  # near and far around the surfaces too
        corners = np.concatenate([box_corners(extents), _aabb(surfaces.lo, surfaces.hi)])
        depth_radius = float(np.linalg.norm(corners, axis=1).max())
    eye_vp = camera.projection_matrix(extents, w / h, depth_radius) @ camera.view_matrix(extents)
    # the light projection covers the box the slices span
    sliced = box_corners(extents) if clip.box is None else _aabb(*clip.box)
    if light_pos is None:
        light_vp = light_matrix(wl, extents, points=sliced)
    else:
        light_vp = point_light_matrix(light_pos, sliced)
    caster_vp, caster_texel = None, 0.0
    occluders = Occluders.NONE
    if surfaces is not None and shadows:
        if surfaces.caster_count:
            caster_vp, caster_texel = _caster_projection(
                light_vp, wl, light_pos, extents, surfaces, s.light_size
            )
            occluders |= Occluders.MESHES
        if surfaces.ground is not None:
            occluders |= Occluders.GROUND

    count = stack.count
    blur_radius = _blur_radius(illum, light_step, light_vp, s.light_size) if shadows else 0.0
    frame = Frame(
        method=m.name,
        size=(w, h),
        light_size=s.light_size,
        precision=s.precision,
        shadows=shadows,
        n=group if m.multi_slice else 1,
        stack=stack,
        groups=groups,
        eye_vp=eye_vp,
        light_vp=light_vp,
        extent=extents,
        composite=m.composite,
        shading=1 if illum.shading == "phong" else 0,
        tinted=int(any(t != 1.0 for t in illum.shadow_tint)),
        blur_radius=blur_radius,
        skip_empty=skip_empty,
        early_termination=s.early_termination,
        point_light=light_pos is not None,
        surfaces=surfaces,
        surface_shadows=surfaces is not None and shadows,
        occluders=int(occluders),
        caster_vp=caster_vp,
    )

    dims = np.asarray(volume.dims, dtype=np.float64)
    ground = surfaces.ground if surfaces is not None else None
    zero3 = (0.0, 0.0, 0.0)
    d = stack.distances
    values = {
        "u_eye_vp": eye_vp,
        "u_inv_eye_vp": np.linalg.inv(eye_vp),
        "u_light_vp": light_vp,
        "u_inv_light_vp": np.linalg.inv(light_vp),
        "u_caster_vp": np.eye(4) if caster_vp is None else caster_vp,
        "u_extent": extents,
        "u_eye_exponent": eye_step / d0,
        "u_h": stack.normal,
        "u_light_exponent": light_exponent,
        "u_wl": wl,
        "u_ambient": light.ambient,
        "u_light_pos": zero3 if light_pos is None else light_pos,
        "u_point_light": int(light_pos is not None),
        "u_light_color": srgb_to_linear(light.color),
        "u_masked": int(volume.masked),
        "u_tint_exponent": tuple(2.0 - t for t in illum.shadow_tint),
        "u_ert": s.early_termination,
        "u_background": srgb_to_linear(s.background),
        "u_orthographic": int(camera.projection == "orthographic"),
        "u_eye_pos": camera.eye(extents),
        "u_light_size": s.light_size,
        "u_view_dir": wv,
        "u_diffuse": illum.diffuse,
        "u_voxel": 1.0 / dims,
        "u_specular": illum.specular,
        "u_occ_scale": dims / (BLOCK * np.ceil(dims / BLOCK)),
        "u_shininess": illum.shininess,
        # texture coordinate -> voxels over the block edge: the reach of one lookup of the
        # dilated grid is below 1 in these units
        "u_occ_blocks": dims / BLOCK,
        "u_caster_texel": caster_texel,
        "u_ground_centre": zero3 if ground is None else ground[0],
        "u_ground_half": 0.0 if ground is None else ground[4],
        "u_ground_n": zero3 if ground is None else ground[1],
        "u_d0": float(d[0]) if count else 0.0,
        "u_ground_u": zero3 if ground is None else ground[2],
        "u_d_step": float(d[1] - d[0]) if count > 1 else 0.0,
        "u_ground_v": zero3 if ground is None else ground[3],
        "u_blur_radius": blur_radius,
        **clip.frame_values(),
        "u_value_map": volume.value_map,
        "u_size": (float(w), float(h)),
        "u_slice_count": count,
        "u_group_size": group,
    }

    b = PlanBuilder(frame)
    b.meta["surfaces_key"] = surfaces_key
    b.texture("volume", volume.texture)
    b.external["volume"] = volume.key
    b.texture("lut", TextureSpec("texture", (lut.shape[0], 1), 4, "f4", linear=True, target=False))
    b.data["lut"] = (lut, lut.tobytes())
    b.frame_textures += [(Binding.VOLUME, "volume"), (Binding.LUT, "lut")]
    if occ_grid is not None:
        nz, ny, nx = occ_grid.shape
        b.texture("occupancy", TextureSpec("volume", (nx, ny, nz), 1, "f1", target=False))
        b.data["occupancy"] = (occ_grid, (volume.key, volume.window, lut[:, 3].tobytes()))
        b.frame_textures.append((Binding.OCCUPANCY, "occupancy"))
    b.vertex_data("slices", stack.interleaved(), SLICE_ATTRIBUTES)
    declare_eye(b)
    surface_setup(b)
    clear_eye(b)
    m.emit(b)
    resolve(b)
    return b.finish(FRAME.pack(values), "output")
