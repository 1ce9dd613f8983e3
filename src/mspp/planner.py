"""Planning a frame: (volume description, scene, settings, capabilities) -> :class:`FramePlan`.

Pure NumPy, no GL: :func:`plan_frame` slices the box, orders and groups the slices, computes
the eye, light and caster projections, the steps and every frame constant, and has the method
emit its passes between the shared ones (surfaces, eye clear, resolve). ``Renderer.plan`` calls
it with the renderer's cached volume description; tests call it with
:func:`volume_info` and a :class:`~mspp.gpu.context.Capabilities`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .bricks import (
    BrickLayout,
    BudgetError,
    atlas_slots,
    band_bricks,
    brick_cells,
    needed_bricks,
    pool_capacity,
    stream_schedule,
)
from .clipping import ClipRegion
from .emptyspace import BLOCK, block_min_max, dilate, occupancy, occupied_bounds
from . import preintegration
from .errors import InputError
from .frame import FRAME, Binding, Composite, Occluders
from .geometry import (
    _corners,
    box_corners,
    brick_stack,
    check_point_light,
    light_matrix,
    light_texel_size,
    point_light_matrix,
    slab_reach,
    slice_distances,
)
from .gpu.specs import Capabilities, TextureSpec
from .gpu.upload import VolumeUpload, plan_upload
from .mesh import SurfaceSet
from .methods import get_method
from .lightvolume import ROLE as LIGHT_VOLUME
from .lightvolume import eye_map, light_volume_layers, plan_light_volume
from .methods.common import clear_eye, declare_eye, light_volume_surfaces, resolve, surface_setup
from .plan import BrickPlan, Frame, FramePlan, PlanBuilder, VolumeInfo
from .recent import Recent
from .settings import AUTO
from .scene import (
    Camera,
    DirectionalLight,
    Illumination,
    Light,
    PointLight,
    RenderSettings,
    TransferFunction,
    Volume,
    span_map,
    srgb_to_linear,
)

__all__ = ["auto_slices", "penumbra_width", "plan_frame", "scatter_variance", "volume_info"]

AUTO_SLICES_MIN = 16
"""The fewest slices an ``"auto"`` count gives (a volume a few voxels thick still gets a
smooth image, and a preview at a quarter of the quality at least this many)."""

SLICE_ATTRIBUTES = (("in_pos", "3f"), ("in_slice", "1i"))
_DEFAULTS = (Camera(), DirectionalLight(), Illumination())  # immutable: made once


def volume_info(
    volume: Volume,
    upload: VolumeUpload | None = None,
    blocks: tuple[np.ndarray, np.ndarray] | None = None,
    key: object = None,
    need_blocks: bool = True,
    cache: dict | None = None,
    layout: BrickLayout | None = None,
) -> VolumeInfo:
    """The description of ``volume`` that planning needs (``upload`` and ``blocks`` may come
    from a cache: :func:`~mspp.gpu.upload.plan_upload`, :func:`~mspp.emptyspace.block_min_max`;
    computed here otherwise; without ``need_blocks`` none are, and empty-space skipping is
    off; ``layout``: how the volume is bricked, :func:`mspp.bricks.choose_layout`)."""
    up = plan_upload(volume) if upload is None else upload
    if blocks is None and need_blocks:
        blocks = block_min_max(volume.data, up.texel_scale)
    lo, hi = volume.effective_window
    value_map = span_map(lo, hi, up.texel_scale, up.texel_offset)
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
        blocks=blocks,
        cache={} if cache is None else cache,
        layout=layout,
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


def occupancy_inputs(tf, settings, extents) -> tuple[np.ndarray, ClipRegion]:
    """The lookup table (MIP's for a MIP method) and the clip region that a frame classifies
    its blocks with."""
    lut = np.ascontiguousarray(tf.lut(), dtype=np.float32)
    if get_method(settings.method).composite == Composite.MIP:
        lut = mip_lut(lut)
    return lut, ClipRegion(settings.crop, settings.clip_planes, extents)


def warm_occupancy(volume: VolumeInfo, tf, settings) -> None:
    """Put into ``volume.cache`` the occupied blocks a frame with ``tf`` and ``settings`` looks
    up (a series' next step, by its reader thread while the step before is drawn: the
    frame then finds them)."""
    m = get_method(settings.method)
    if volume.blocks is not None and settings.skip_empty and m.uses_occupancy:
        _occupancy(volume, *occupancy_inputs(tf, settings, volume.extents))


def _aabb(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners of the box ``[lo, hi]``."""
    return _corners(None, (lo, hi))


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


def auto_slices(normal, extents, dims, quality: float = 1.0) -> int:
    """The ``"auto"`` slice count: about one slice per voxel crossed along the unit ``normal``
    of the slice planes, times ``quality``, within [:data:`AUTO_SLICES_MIN`, 8192].

    The box's extent along the normal, over the plane spacing that moves one voxel in the
    voxel-normalised metric (``1 / |normal / voxel|``: the voxel's side along an axis, and
    ``sqrt(3)`` times fewer planes per unit length than voxel-boundary crossings along a cube's
    diagonal would give). An axis-aligned view of an ``N`` voxel side gives ``N``; a cube of
    ``N^3`` seen along a diagonal ``sqrt(3) N``.
    """
    h = np.abs(np.asarray(normal, dtype=np.float64))
    ext = np.asarray(extents, dtype=np.float64)
    voxel = ext / np.asarray(dims, dtype=np.float64)
    span = float(h @ ext)
    spacing = 1.0 / float(np.linalg.norm(h / voxel))
    count = int(np.ceil(quality * span / spacing - 1e-9))
    return int(min(max(count, AUTO_SLICES_MIN), 8192))


SCATTER_TAN = 0.25
"""Translucency 1's spread: the tangent of a forward-scattering cone of 14 degrees half-angle
(ALGORITHMS.md §6, "Strength")."""

SCATTER_LENGTH = 3**0.5
"""The light path (world units: the box's largest side is 1) over which translucency's spread
equals its cone's, and beyond none: the diagonal of the largest box."""

EDGE_WIDTH = 2.5631031
"""The 10-90% width of a Gaussian-blurred edge in standard deviations (2 x 1.2816)."""

# The translucency kernel of disk.glsl: the centre, 6 taps at r/2, 12 at r (mirrored here).
_DISK = np.concatenate(
    [
        np.zeros((1, 2)),
        0.5 * np.stack([np.cos(a := 2 * np.pi * (np.arange(6) + 0.5) / 6), np.sin(a)], axis=1),
        np.stack([np.cos(b := 2 * np.pi * np.arange(12) / 12), np.sin(b)], axis=1),
    ]
)


def penumbra_width(translucency: float, distance) -> np.ndarray:
    """Translucency's penumbra: the 10-90% width (world units) of an opaque occluder's shadow
    edge on a receiver ``distance`` behind it along the light.

    The light buffer is blurred as it is carried, so the variances of the blurs add along the
    path: the edge is Gaussian with variance ``kappa(F) * distance``, ``kappa`` set so that the
    width is ``tan(cone(F)) * sqrt(distance * SCATTER_LENGTH)``, ``tan(cone(F)) = 0.25 F``: at
    ``F = 1`` at least the width of a 14-degree cone, ``0.25 distance``, on every light path the
    box holds (equal at its diagonal, wider nearer the occluder); growing from 0 with ``F``.
    """
    d = np.maximum(np.asarray(distance, dtype=np.float64), 0.0)
    return SCATTER_TAN * translucency * np.sqrt(d * SCATTER_LENGTH)


def scatter_variance(translucency: float, path: float) -> float:
    """The variance (world units squared, per axis) translucency adds over a light ``path``."""
    return (SCATTER_TAN * translucency / EDGE_WIDTH) ** 2 * SCATTER_LENGTH * path


def disk_variance(radius) -> float | np.ndarray:
    """The per-axis variance (texels squared) of disk.glsl's kernel of ``radius`` texels (a
    number or an array of them) as the GPU samples it: each tap bilinear, whose spread adds
    ``f (1 - f)`` per axis for the fractional offset ``f`` (a sample at a texel centre, as the
    blur passes take them)."""
    r = np.asarray(radius, dtype=np.float64)
    d = r[..., None, None] * _DISK
    f = d - np.floor(d)
    v = np.mean(d**2 + f * (1.0 - f), axis=(-2, -1))
    return float(v) if v.ndim == 0 else v


_DISK_RADII = np.linspace(0.0, 256.0, 256 * 64 + 1)  # 1/64 texel apart


@functools.lru_cache(maxsize=1)
def _disk_variances() -> np.ndarray:
    return disk_variance(_DISK_RADII)  # increasing (checked in tests/test_translucency.py)


def disk_radius(variance: float) -> float:
    """The disk radius (texels) whose kernel, bilinear taps and all, has ``variance``
    (texels squared, per axis): :func:`disk_variance` inverted, by interpolation in a table of
    radii 1/64 texel apart up to 256 texels (made once), beyond it by bisection (it grows
    with the radius, as ``r / 2`` for small ones and ``0.355 r^2`` for large)."""
    if variance <= 0:
        return 0.0
    table = _disk_variances()
    if variance <= table[-1]:
        return float(np.interp(variance, table, _DISK_RADII))
    lo, hi = _DISK_RADII[-1], 2.0 * _DISK_RADII[-1]
    while disk_variance(hi) < variance:
        lo, hi = hi, 2.0 * hi
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if disk_variance(mid) < variance else (lo, mid)
    return 0.5 * (lo + hi)


def _blur_radius(illum: Illumination, light_step: float, group: int, light_vp, size: int):
    """Translucency: the blur radius in light texels for one carry of the light buffer, over
    ``group`` slices of ``light_step`` world units each (half-angle: 1; MSPP and fused: the
    group's ``n``; a short last group's carry is never read), so that the blurs add up to
    :func:`scatter_variance` along the light path whatever the slice count and the light
    buffer's resolution."""
    if illum.translucency <= 0:
        return 0.0
    texel = light_texel_size(light_vp, size)  # at the box centre
    variance = scatter_variance(illum.translucency, group * light_step) / texel**2
    return disk_radius(variance)


def mip_lut(lut: np.ndarray) -> np.ndarray:
    """The lookup table a maximum intensity projection reads: the transfer colour, and the
    opacity relative to the function's largest (a pixel is ``mix(background, colour(s),
    alpha(s) / max alpha)`` at the largest ``s`` on its ray). A MIP is one sample, not an
    integral over steps, so the per-step scale of the opacities does not matter: a function
    and the same function with its opacities halved give the same MIP; an empty one gives the
    background."""
    top = float(lut[:, 3].max())
    out = lut.copy()
    out[:, 3] = lut[:, 3] / top if top > 0 else 0.0
    return out


_EYE4 = np.eye(4)
_EYE4.setflags(write=False)  # shared by every frame's constants


@functools.lru_cache(maxsize=64)
def _linear(color: tuple) -> np.ndarray:
    """:func:`srgb_to_linear` of a colour, made once per colour (read-only)."""
    out = srgb_to_linear(color)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=16)
def _volume_values(dims: tuple) -> tuple[np.ndarray, dict]:
    """The volume's dimensions as floats and the frame constants that only they decide, made
    once per shape (read-only)."""
    d = np.asarray(dims, dtype=np.float64)
    values = {
        "u_voxel": 1.0 / d,
        "u_occ_scale": d / (BLOCK * np.ceil(d / BLOCK)),
        # texture coordinate -> voxels over the block edge: the reach of one lookup of the
        # dilated grid is below 1 in these units
        "u_occ_blocks": d / BLOCK,
    }
    for v in (d, *values.values()):
        v.setflags(write=False)
    return d, values


ALL_SAMPLES = {"u_own": (-1e30, 1e30), "u_own_axis": 0}
"""The frame block's sort-last share (clip.glsl, ``owned``) of a single-process frame."""


def _atlas_size(bricks: BrickPlan) -> tuple[int, int, int]:
    return tuple(int(n * k) for n, k in zip(bricks.slots, bricks.layout.slot, strict=True))


def _brick_plan(volume: VolumeInfo, lut, clip: ClipRegion, m, s, reach: float, caps, share=None):
    """The bricks a frame needs resident and the atlas that holds them (ALGORITHMS.md §9).

    Skipping empty space (emission-absorption methods with ``skip_empty``): the bricks within
    reach of a block that the transfer function (and the clipping) leaves occupied; the reach is
    a pre-integrated slab's (twice a slab for the first plane) plus a gradient's voxel, so that
    no sample which may contribute reads a brick that is not resident (a sample elsewhere, fused
    MSPP's near an occupied block included, reads empty data there and nothing where a brick
    is not resident: no opacity either way). A maximum intensity projection needs every brick (its
    largest value may be one the transfer function makes transparent). A sort-last ``share``
    (:class:`mspp.mpi.Share`) keeps only the rank's bricks and their neighbours."""
    layout = volume.layout
    occupied = None
    if s.skip_empty and m.composite != Composite.MIP and volume.blocks is not None:
        occupied = clip.clip_occupancy(occupancy(*volume.blocks, lut, volume.window), volume.dims)
    voxel = float(np.min(np.asarray(volume.extents) / np.asarray(volume.dims)))
    needed = needed_bricks(layout, occupied, 2.0 * reach / voxel + 2.0)
    if share is not None:
        needed = share.resident(layout, needed, 2.0 * reach / voxel + 2.0)
    t = volume.texture
    per = TextureSpec("volume", (1, 1, 1), t.components, t.dtype).nbytes
    table = TextureSpec("volume", layout.grid, 4, "f4").nbytes
    capacity = pool_capacity(layout, per, s.max_volume_mib * 2**20 - table)
    slots = len(needed) if capacity is None else min(len(needed), capacity)
    if slots < 1 and len(needed):
        raise BudgetError(
            f"a brick of {' x '.join(map(str, layout.slot))} voxels exceeds the memory budget"
            f" of {s.max_volume_mib} MiB"
        )
    grid = atlas_slots(slots, layout.slot, caps.max_3d_texture_size)
    while capacity is not None and math.prod(grid) > capacity:  # the atlas within the budget
        slots -= 1
        grid = atlas_slots(slots, layout.slot, caps.max_3d_texture_size)
    return BrickPlan(layout, needed, grid)


def _stream(plan: FramePlan, volume: VolumeInfo) -> None:
    """Bricks through a pool smaller than the bricks needed: split the slice passes and
    schedule what each volume-reading row needs resident (mspp.bricks.stream_schedule; a read
    reaches beyond the slab between two planes by a gradient's voxel, and trilinear filtering
    by half a voxel more: two voxels' room)."""
    bp = plan.bricks
    f = plan.frame
    voxel = float(np.max(np.asarray(volume.extents) / np.asarray(volume.dims)))
    bands = band_bricks(bp.layout, f.extent, bp.needed, f.stack.normal, 2.0 * voxel)
    rows, passes, schedule = stream_schedule(plan, bp.needed, bands, bp.capacity)
    plan.rows, plan.passes = rows, passes
    plan.bricks = replace(bp, schedule=tuple(schedule))


def declare_volume(b: PlanBuilder, volume: VolumeInfo, bricks: BrickPlan | None) -> None:
    """The frame's volume texture: the volume as one texture, or (``bricks``) the atlas of
    its bricks and the table of where each lies in it (ALGORITHMS.md §9)."""
    if bricks is None:
        b.texture("volume", volume.texture)
    else:
        t = volume.texture
        b.texture(
            "volume",
            TextureSpec(
                "volume", _atlas_size(bricks), t.components, t.dtype, linear=True, target=False
            ),
        )
        b.texture("bricks", TextureSpec("volume", bricks.layout.grid, 4, "f4", target=False))
        b.external["bricks"] = volume.key  # written with the atlas, as its slots are filled
        b.bricks = bricks
        b.frame_textures.append((Binding.BRICKS, "bricks"))
    b.external["volume"] = volume.key


def declare_tables(b: PlanBuilder, volume: VolumeInfo, lut: np.ndarray, occ_grid) -> None:
    """The frame's data textures besides the volume, bound for the whole frame: the transfer
    function, its pre-integration integrals and, for empty-space skipping, the grown block
    grid ``occ_grid`` (None: none)."""
    b.texture("lut", TextureSpec("texture", (lut.shape[0], 1), 4, "f4", linear=True, target=False))
    b.data["lut"] = (lut, lut.tobytes())
    b.frame_textures += [(Binding.VOLUME, "volume"), (Binding.LUT, "lut")]
    # the pre-integration integrals: step-independent, rebuilt (and uploaded) with the TF
    integrals = preintegration.texture(lut)
    spec = TextureSpec("texture", (preintegration.SIZE, 2), 4, "f4", linear=True, target=False)
    b.texture("preint", spec)
    b.data["preint"] = (integrals, ("preint", lut.tobytes()))
    b.frame_textures.append((Binding.PREINT, "preint"))
    if occ_grid is not None:
        nz, ny, nx = occ_grid.shape
        b.texture("occupancy", TextureSpec("volume", (nx, ny, nz), 1, "f1", target=False))
        b.data["occupancy"] = (occ_grid, (volume.key, volume.window, lut[:, 3].tobytes()))
        b.frame_textures.append((Binding.OCCUPANCY, "occupancy"))


EMISSIONS = Recent(16)  # a viewer's preview and still frames, the bench's interleaved cases
"""What :func:`plan_frame` reuses: the declarations and commands of the frame's passes."""


def emission_key(f: Frame) -> tuple | None:
    """What the passes a frame emits (its eye buffer, the method's passes, the resolve:
    their templates, resources and command rows) depend on, or None where they depend on the
    view: they read the frame's settings, sizes and groups, never its matrices, except for
    what is left out here (covers and rectangles planned on the CPU, opaque surfaces, bricks,
    sort-last shares, the light volume, slice polygons cut on the CPU, whose vertex ranges the
    rows hold)."""
    st = f.stack
    if not st.cut or f.surfaces is not None or f.bricked or f.sort_last or f.light_volume:
        return None
    return (
        f.method,
        f.size,
        f.light_size,
        f.precision,
        f.shadows,
        f.n,
        f.groups.shape,
        f.groups.tobytes(),
        st.count,
        st.front_to_back,
        st.margin > 0,
        f.composite,
        f.shading,
        f.tinted,
        f.blur,
        f.skip_empty,
        f.early_termination,
        f.point_light,
        f.occluders,
        f.transparent,
        f.preintegrate,
        f.masked,
        f.clipping,
    )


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
    share=None,
    gpu_cut: bool = True,
    reuse: bool = True,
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
    share : mspp.mpi.Share, optional
        Sort-last rendering (ALGORITHMS.md §10): the frame is the global one (slices, groups,
        matrices), drawn over this rank's box of bricks only: its bricks and their neighbours
        resident, its box the crop every sample is tested against (clip.glsl).
    gpu_cut : bool
        Cut the slice polygons in the vertex shader (slice.vert, ``CUT``; the plan then holds
        no slice vertices) rather than in NumPy; the same triangles either way
        (:attr:`mspp.Renderer.slice_cut`). For fused MSPP (unbricked): its slabs' covers are
        made on the GPU too (slab.geom, once per group), no polygons are cut.
    reuse : bool
        Take the frame's passes (templates, resources, command rows) from a recent frame
        whose passes depend on nothing that differs (:func:`emission_key`: another view of
        the same scene and settings) instead of emitting them again; the plan is the same
        byte for byte either way.
    """
    s = settings
    camera = camera or _DEFAULTS[0]
    light = light or _DEFAULTS[1]
    illum = illumination or _DEFAULTS[2]
    w, h = (int(x) for x in size)
    m = get_method(s.method)
    # the light volume replaces the method's light passes (mspp.lightvolume)
    light_volume = bool(s.light_volume and s.shadows and m.composite == Composite.EA)
    shadows = s.shadows and m.casts_shadows and not light_volume
    n = s.slices_per_pass
    if n == AUTO:
        n = m.default_n(caps.max_color_attachments, shadows)
    m.check(n, caps.max_color_attachments, shadows)
    light_size = s.light_size_for((w, h))
    if s.light_size == AUTO:
        light_size = min(light_size, caps.max_texture_size)
    elif light_size > caps.max_texture_size:
        raise InputError(
            f"light buffer {light_size} exceeds this GPU's texture size"
            f" {caps.max_texture_size}; use a smaller light size"
        )

    extents = volume.extents
    wv = camera.view_direction()
    wl = light.world_direction(camera)  # a point light's: to the box centre
    light_pos = light.world_position(camera) if isinstance(light, PointLight) else None
    if light_pos is not None:
        check_point_light(light_pos, extents)
    slices = s.slices
    if slices == AUTO:
        normal = m.normal(wv, wl, extents, light_pos)
        slices = auto_slices(normal, extents, volume.dims, s.quality)
    # the crop and the clip planes: the slices span the crop box, their polygons are cut from
    # what is kept (clipping.py); every sample is tested (clip.glsl)
    lut, clip = occupancy_inputs(tf, s, extents)
    skip_empty = s.skip_empty and m.uses_occupancy and volume.blocks is not None
    occupied = occ_grid = None
    if skip_empty:
        occupied, occ_grid = _occupancy(volume, lut, clip)
        if occupied is not None and s.preintegrate:
            # A slab reaches one plane further along its ray than its sample: slices begin that
            # far outside the occupied blocks (twice the largest plane spacing, for rays up to
            # 60 degrees off the slice normal).
            reach = 2.0 * float(np.linalg.norm(extents)) / max(slices - 1, 1)
            half = 0.5 * np.asarray(extents, dtype=np.float64)
            occupied = (
                np.maximum(occupied[0] - reach, -half),
                np.minimum(occupied[1] + reach, half),
            )
    bounds = clip.polygon_bounds(occupied)

    group = m.group_size(n, slices)
    starts = np.arange(0, slices, group, dtype=np.int64)
    groups = np.stack([starts, np.minimum(starts + group, slices)], axis=1).reshape(-1, 2)
    planes = m.polygon_planes(groups)
    if planes is not None and gpu_cut and volume.layout is None and m.gpu_covers:
        planes = None  # the covers are made on the GPU: no polygons cut (slab.geom)

    # A pre-integrated slab runs from its plane to the next along its ray: the polygons reach
    # as far outside the box as a slab does (`reach`, world units), so the slab of the plane
    # before a ray enters the box (or the crop, or a clip plane) covers the part of the ray in
    # front of the first plane; the eye's and the light's depth ranges hold them.
    slab = reach = 0.0
    if s.preintegrate and m.composite != Composite.MIP:
        normal = m.normal(wv, wl, extents, light_pos)
        slab = slab_reach(
            normal,
            extents,
            eye=None if camera.projection == "orthographic" else camera.eye(extents),
            view=wv,
            light_position=light_pos if shadows else None,
            light=wl if shadows else None,
        )
        reach = slab * slice_distances(normal, extents, slices, clip.box)[1]

    depth_radius = None
    if surfaces is not None:  # near and far around the surfaces too
        corners = np.concatenate([box_corners(extents), _aabb(surfaces.lo, surfaces.hi)])
        depth_radius = float(np.linalg.norm(corners, axis=1).max())
    if reach > 0:
        radius = 0.5 * float(np.linalg.norm(extents)) if depth_radius is None else depth_radius
        depth_radius = radius + math.sqrt(3.0) * reach
    eye_vp = camera.projection_matrix(extents, w / h, depth_radius) @ camera.view_matrix(extents)
    # the light projection covers the box the slices span
    sliced = box_corners(extents) if clip.box is None else _aabb(*clip.box)
    if light_pos is None:
        light_vp = light_matrix(wl, extents, points=sliced, depth_pad=math.sqrt(3.0) * reach)
    else:
        light_vp = point_light_matrix(light_pos, sliced, depth_pad=math.sqrt(3.0) * reach)

    # The slice polygons go through the eye's rasteriser and, shadowed, the light's.
    rasters = [(eye_vp, (w, h))] + ([(light_vp, (light_size,) * 2)] if shadows else [])
    # the slice passes' polygons are cut in the vertex shader (slice.vert), bricked ones below
    stack = m.slices(
        wv, wl, extents, slices, bounds, light_pos, planes, rasters, clip.box, slab, gpu_cut
    )
    layers = None
    if light_volume:
        layers = light_volume_layers(volume, s, caps, wl, light_pos, clip)
    bricks = None
    if volume.layout is not None:
        # the light volume's build reads the same atlas: the bricks within its slabs' reach too
        lv_reach = 0.0 if layers is None else layers.reach(extents, wl, light_pos)
        bricks = _brick_plan(volume, lut, clip, m, s, max(reach, lv_reach), caps, share)
        if planes is None:  # the slice passes draw each slice's pieces in the needed bricks
            cells = brick_cells(volume.layout, extents, bricks.needed)
            stack = brick_stack(stack, extents, cells)
    eye_step, light_step = m.steps(stack, wv, wl)
    d0 = volume.reference_step
    # A point light's light step varies over the box (dh / |dot(wl(x), h)|): the shaders
    # take dh and divide per fragment.
    light_exponent = (stack.spacing if light_pos is not None else light_step) / d0
    caster_vp, caster_texel = None, 0.0
    occluders = Occluders.NONE
    if surfaces is not None and (shadows or light_volume):
        if surfaces.caster_count:
            caster_vp, caster_texel = _caster_projection(
                light_vp, wl, light_pos, extents, surfaces, light_size
            )
            occluders |= Occluders.MESHES
        if surfaces.ground is not None:
            occluders |= Occluders.GROUND

    count = stack.count
    blur_radius = 0.0
    if shadows:
        carried = group if m.multi_slice else 1
        blur_radius = _blur_radius(illum, light_step, carried, light_vp, light_size)
    frame = Frame(
        method=m.name,
        size=(w, h),
        light_size=light_size,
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
        surface_shadows=surfaces is not None and shadows,  # per group (the light volume: once)
        occluders=int(occluders),
        caster_vp=caster_vp,
        transparent=s.transparent,
        preintegrate=bool(s.preintegrate),
        bricked=volume.layout is not None,
        sort_last=share is not None,
        light_volume=light_volume,
        masked=volume.masked,
        clipping=clip.active,
    )

    dims, per_volume = _volume_values(volume.dims)
    # the box the polygons are cut from (slice.vert's CUT, MSPP's rect.vert)
    half = 0.5 * np.asarray(extents, dtype=np.float64)
    cut_box = (-half, half) if stack.bounds is None else stack.bounds
    ground = surfaces.ground if surfaces is not None else None
    zero3 = (0.0, 0.0, 0.0)
    d = stack.distances
    values = {
        "u_eye_vp": eye_vp,
        "u_inv_eye_vp": np.linalg.inv(eye_vp),
        "u_light_vp": light_vp,
        "u_inv_light_vp": np.linalg.inv(light_vp),
        "u_caster_vp": _EYE4 if caster_vp is None else caster_vp,
        "u_extent": extents,
        "u_eye_exponent": eye_step / d0,
        "u_h": stack.normal,
        "u_light_exponent": light_exponent,
        "u_wl": wl,
        "u_ambient": light.ambient,
        "u_light_pos": zero3 if light_pos is None else light_pos,
        "u_point_light": int(light_pos is not None),
        "u_light_color": _linear(tuple(light.color)),
        "u_tint_exponent": tuple(2.0 - t for t in illum.shadow_tint),
        "u_ert": s.early_termination,
        "u_background": _linear(tuple(s.background)),
        "u_orthographic": int(camera.projection == "orthographic"),
        "u_eye_pos": camera.eye(extents),
        "u_light_size": light_size,
        "u_view_dir": wv,
        "u_diffuse": illum.diffuse,
        **per_volume,  # u_voxel, u_occ_scale, u_occ_blocks
        "u_specular": illum.specular,
        "u_shininess": illum.shininess,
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
        "u_dims": dims,
        "u_brick": (1.0, 1.0, 1.0) if bricks is None else bricks.layout.brick,
        "u_brick_last": zero3 if bricks is None else np.asarray(bricks.layout.grid) - 1.0,
        "u_atlas": (1.0, 1.0, 1.0) if bricks is None else _atlas_size(bricks),
        **(ALL_SAMPLES if share is None else share.frame_values(volume.layout)),
        "u_lv_vp": _EYE4,
        "u_lv_plane": (0.0, 0.0, 0.0),
        "u_lv_offset": 0.0,
        "u_lv_map": _EYE4,
        "u_lv_d": (0.0, 0.0, 0.0),
        "u_cut_reverse": int(stack.cut and stack.span[2]),
        "u_cut_d": stack.span[:2] if stack.cut else (0.0, 0.0),
        "u_cut_h": stack.normal,
        "u_cut_lo": cut_box[0],
        "u_cut_hi": cut_box[1],
    }
    lvol = None
    if light_volume:
        build_occupancy = occ_grid
        if build_occupancy is None and s.skip_empty and volume.blocks is not None:
            build_occupancy = _occupancy(volume, lut, clip)[1]
        lvol = plan_light_volume(
            volume,
            s,
            values,
            layers,
            wl=wl,
            light_pos=light_pos,
            lut=lut,
            illumination=illum,
            clip=clip,
            occupancy=build_occupancy,
            bricks=bricks,
            share=share,
        )
        values.update(lvol.values)
        if light_pos is None:
            # half-angle slicing: read on the sample's plane, as half-angle's buffer holds it
            values["u_lv_map"], values["u_lv_d"] = eye_map(lvol, stack.normal, wl, m.casts_shadows)

    b = PlanBuilder(frame)
    b.meta["surfaces_key"] = surfaces_key
    b.meta["slices"] = slices  # the count asked for or worked out (the stack may hold fewer)
    declare_volume(b, volume, bricks)
    declare_tables(b, volume, lut, occ_grid)
    if stack.cut:  # drawn from gl_VertexID alone
        b.vertex_data("slices", None, ())
    else:
        b.vertex_data("slices", stack.interleaved(), SLICE_ATTRIBUTES)
    key = emission_key(frame) if reuse else None  # None with a light volume
    emitted = EMISSIONS.get(key) if key is not None else None
    if emitted is not None:
        b.replay(emitted)
    else:
        mark = b.mark()
        declare_eye(b)
        if lvol is not None:  # built before the frame when it does not hold its key
            b.texture(LIGHT_VOLUME, lvol.spec)
            b.derived[LIGHT_VOLUME] = (lvol.key, lvol.build)
            b.meta["light_volume"] = lvol
        surface_setup(b)
        clear_eye(b)
        m.emit(b)
        light_volume_surfaces(b)
        resolve(b)
        if key is not None:
            EMISSIONS.put(key, b.recorded(mark))
    plan = b.finish(FRAME.pack(values), "output")
    if bricks is not None and bricks.capacity < len(bricks.needed):
        _stream(plan, volume)
    return plan
