"""The light volume: the light's transmittance computed once into a 3-D texture and read by
every eye sample while the light, the transfer function and the volume stay as they are
(``RenderSettings.light_volume``).

Today's shadowed methods re-derive the shadow every frame, but an orbit of the camera around a
volume whose light is fixed to it (``--light-space world``) changes nothing of the light's
transport. The light volume holds it: MSPP light passes along the light (fused MSPP's, §7:
``n`` planes per pass, one fragment per light texel walking its ray through the group's planes,
the attenuation ``A`` carried from group to group as in §5, blurred between groups under
translucency as in §6) store the transmittance before each plane into one layer of a 3-D
texture by image stores (``imageStore`` into an ``image3D``, so ``n`` is not bound by the colour
attachments and no layer has to be attached to a framebuffer or copied). The planes are
perpendicular to the light: a directional light's direction, a point light's central ray (the
axis of its perspective projection, so a layer is a plane of the light's perspective and its
texels the light's diverging rays: the same projection, texel grid and ray walk as the
point-light light buffers of the other methods; spheres around the light would need a ray walk
of their own and a non-affine layer lookup). Layer ``k`` of ``L`` lies on plane ``k`` of ``L``
spanning the box's extent along the light, its first on the face the light enters by (where
the light is whole) and its last on the face it leaves by.

Every eye sample (view-aligned, half-angle, MSPP and fused MSPP alike: ``Shadow.VOLUME``) reads
the transmittance at its point trilinearly (``light_volume.glsl``); the shadow tint, the light
colour, the ambient term and local shading are applied as they read, so they need no rebuild.
A frame plan declares the light volume texture and names the plan that builds it, with its key
(:attr:`~mspp.plan.FramePlan.derived`): the executor runs the build only when the texture does
not hold that key. The key is what the light's transport depends on: the light (direction or
position, in the world: a light fixed to the camera moves with every camera move), the transfer
function, the value window, the crop and clip planes, the volume, the resolution and precision,
translucency, pre-integration, empty-space skipping and early termination.

Resolution: the volume's voxels per axis over ``light_volume_divisor`` (default 2), across the
light and along it (:func:`light_volume_shape`), the divisor grown until the texture fits half
the volume memory budget (``max_volume_mib``); float16 or float32 as ``precision``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import SliceStack, box_corners, light_matrix, light_texel_size, point_light_matrix
from .gpu.specs import TextureSpec

__all__ = [
    "Layers",
    "LightVolume",
    "eye_map",
    "light_volume_layers",
    "light_volume_shape",
    "plan_light_volume",
]

ROLE = "light.volume"
"""The texture role of the light volume in the frame plans that read and build it."""

BUILD_SLICES_PER_PASS = 16
"""Planes per light pass of the build (fused MSPP's default n)."""

MIN_LAYERS = 8
"""The fewest layers (and texels across) a light volume gets."""


@dataclass(frozen=True, eq=False)
class LightVolume:
    """A frame's light volume: its texture, the frame constants an eye pass reads it with
    (``u_lv_vp``, ``u_lv_plane``), the key of its content and the plan that builds it."""

    key: tuple
    spec: TextureSpec
    values: dict
    build: object  # FramePlan
    divisor: int

    @property
    def nbytes(self) -> int:
        return self.spec.nbytes


def eye_map(lv: LightVolume, normal: np.ndarray, wl: np.ndarray, at_plane: bool):
    """For a directional light, where an eye sample at ``x`` on the slice plane
    ``dot(normal, x) = d`` reads the light volume (``light_volume_sample.glsl``), as one affine
    map: the light ray's crossing with the plane, ``x - wl (dot(normal, x) - d) / dot(normal,
    wl)`` (``at_plane``; else ``x`` itself), then its texture coordinate, both affine. Returns
    the 4 x 4 matrix of ``(x, 1)`` and the vector that multiplies ``d`` (``u_lv_map``,
    ``u_lv_d``): a dozen multiply-adds per sample instead of the projection's."""
    vp = lv.values["u_lv_vp"]
    k = np.zeros((3, 4))
    k[:2, :3] = 0.5 * vp[:2, :3]  # orthographic: w = 1
    k[:2, 3] = 0.5 * vp[:2, 3] + 0.5
    k[2, :3] = lv.values["u_lv_plane"]
    k[2, 3] = lv.values["u_lv_offset"]
    m = np.eye(4)
    d = np.zeros(3)
    if at_plane:
        wl = np.asarray(wl, dtype=np.float64)
        c = float(np.dot(normal, wl))
        m[:3, :3] = k[:, :3] @ (np.eye(3) - np.outer(wl, normal) / c)
        d = k[:, :3] @ wl / c
    else:
        m[:3, :3] = k[:, :3]
    m[:3, 3] = k[:, 3]
    return m, d


def _projection(wl, light_pos, points, extents) -> tuple[np.ndarray, np.ndarray]:
    """The layers' light projection (world -> light clip) and the planes' unit normal."""
    if light_pos is None:
        vp = light_matrix(wl, extents, points=points)
        return vp, np.asarray(wl, dtype=np.float64) / np.linalg.norm(wl)
    vp = point_light_matrix(light_pos, points)
    axis = vp[3, :3] / np.linalg.norm(vp[3, :3])  # the perspective's w row: the central ray
    return vp, axis


def light_volume_shape(
    vp: np.ndarray,
    normal: np.ndarray,
    points: np.ndarray,
    dims,
    extents,
    divisor: int,
    budget_bytes: float,
    itemsize: int,
    max_size: int,
) -> tuple[int, int, int]:
    """``(texels across, layers, divisor)``: the voxels the light projection's side spans at
    the box centre and the voxels crossed along ``normal`` (as the ``"auto"`` slice count
    counts them), each over the divisor, which grows until the texture fits ``budget_bytes``
    (and the driver's 3-D texture size)."""
    from .planner import auto_slices

    voxel = float(np.min(np.asarray(extents, dtype=np.float64) / np.asarray(dims)))
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    side = light_texel_size(vp, 1, centre)  # one texel of a 1-texel buffer: the whole side
    across_voxels = side / voxel
    along_voxels = auto_slices(normal, extents, dims)
    d = max(int(divisor), 1)
    while True:
        across = max(math.ceil(across_voxels / d), MIN_LAYERS)
        layers = max(math.ceil(along_voxels / d), MIN_LAYERS)
        fits = across * across * layers * itemsize <= budget_bytes
        if (fits and max(across, layers) <= max_size) or (across, layers) == (MIN_LAYERS,) * 2:
            return across, layers, d
        d += 1


@dataclass(frozen=True, eq=False)
class Layers:
    """Where a light volume's layers lie: the light projection ``vp``, the planes' unit
    ``normal``, the texels ``across``, the ``layers`` from ``d_min`` every ``step`` along the
    normal (world units), and the ``divisor`` the resolution took."""

    vp: np.ndarray
    normal: np.ndarray
    across: int
    layers: int
    divisor: int
    d_min: float
    step: float

    def reach(self, extents, wl, light_pos) -> float:
        """How far (world units) a pre-integrated light slab of the build reaches from its
        plane (:func:`mspp.geometry.slab_reach` of the light's rays, times the step): the
        bricks a bricked build reads lie within it of an occupied block."""
        from .geometry import slab_reach

        return self.step * slab_reach(self.normal, extents, light_position=light_pos, light=wl)


def light_volume_layers(volume, settings, caps, wl, light_pos, clip) -> Layers:
    """The layers of ``volume``'s light volume for the light ``wl`` (``light_pos``: a point
    light's position) within the crop of ``clip`` (:func:`light_volume_shape`)."""
    s = settings
    extents = np.asarray(volume.extents, dtype=np.float64)
    points = box_corners(extents) if clip.box is None else _corners(*clip.box)
    vp, normal = _projection(wl, light_pos, points, extents)
    itemsize = 4 if s.precision == "float32" else 2
    across, layers, divisor = light_volume_shape(
        vp,
        normal,
        points,
        volume.dims,
        extents,
        s.light_volume_divisor,
        s.max_volume_mib * 2**20 / 2,
        itemsize,
        caps.max_3d_texture_size,
    )
    proj = points @ normal
    d_min, d_max = float(proj.min()), float(proj.max())
    return Layers(vp, normal, across, layers, divisor, d_min, (d_max - d_min) / (layers - 1))


def plan_light_volume(
    volume,
    settings,
    values: dict,
    geometry: Layers,
    *,
    wl: np.ndarray,
    light_pos: np.ndarray | None,
    lut: np.ndarray,
    illumination,
    clip,
    occupancy: np.ndarray | None,
    bricks=None,
    share=None,
):
    """The light volume of a frame: its shape, key and build plan (the build cached in the
    volume's cache per key, so an orbit plans it once). ``values`` are the eye frame's
    constants, which the build takes with its own planes, projection and sizes in place;
    ``geometry``: :func:`light_volume_layers`; ``occupancy``: the grown block grid of the
    transfer function (empty-space skipping); ``bricks``: a bricked volume's
    :class:`~mspp.plan.BrickPlan`, the eye frame's (the build reads the same atlas; where its
    pool holds fewer bricks than are needed, the build's passes stream them, fewer planes a
    pass where a group reads more than the pool holds: :class:`BudgetError` when one plane
    does); ``share``: a sort-last rank's (:class:`mspp.mpi.Share`), whose build walks only the
    samples of its slab (``values`` holds its ``u_own``) and is completed across the ranks
    between passes (:class:`mspp.mpi.FrameSync`)."""
    from .frame import FRAME, Binding, ImageBinding
    from .methods.common import AttenuationPair
    from .plan import Frame, Pass, PlanBuilder, Program
    from .bricks import BudgetError
    from .planner import _blur_radius, _stream, declare_tables, declare_volume

    s = settings
    extents = np.asarray(volume.extents, dtype=np.float64)
    g = geometry
    vp, normal, across, layers, divisor = g.vp, g.normal, g.across, g.layers, g.divisor
    d_min, step = g.d_min, g.step
    distances = d_min + step * np.arange(layers)
    fmt = "f4" if s.precision == "float32" else "f2"
    spec = TextureSpec("volume", (across, across, layers), 1, fmt, linear=True)
    # layer k's texel centres at w = (k + 1/2) / L: w = dot(n, x) / (step L) + (1/2 - d_min /
    # step) / L
    plane = normal / (step * layers)
    offset = (0.5 - d_min / step) / layers
    illum = illumination
    blur = _blur_radius(illum, step, BUILD_SLICES_PER_PASS, vp, across)
    skip = occupancy is not None
    # bricks through a pool that holds fewer than the build reads: streamed (below)
    streamed = bricks is not None and bricks.capacity is not None
    streamed = streamed and bricks.capacity < len(bricks.needed)
    key = (
        "light-volume",
        volume.key,
        volume.window,
        volume.value_map,
        lut.tobytes(),
        clip.key,
        tuple(np.round(wl, 12)),
        None if light_pos is None else tuple(np.round(light_pos, 12)),
        spec,
        blur,
        bool(s.preintegrate),
        skip,
        s.early_termination,
        # the content does not depend on which bricks are resident (the build's own plan,
        # cached with the key, reads those it was planned with), only on how the volume is held
        None if bricks is None else bricks.layout,
        None if share is None else (share.rank, share.ranks),  # a rank's build is partial
        bricks.capacity if streamed else None,  # how many planes a pass then takes
    )
    eye_values = {"u_lv_vp": vp, "u_lv_plane": plane, "u_lv_offset": offset}
    cached = volume.cache.get(key)
    if cached is not None:
        return LightVolume(key, spec, eye_values, cached, divisor)

    stack = SliceStack(
        normal,
        distances,
        step,
        True,
        np.zeros((0, 3), dtype=np.float32),
        np.zeros(0, dtype=np.int32),
        np.zeros(layers + 1, dtype=np.int64),
    )

    def build_plan(n: int):
        # the build's plan with n planes a pass
        blur_n = _blur_radius(illum, step, n, vp, across)
        starts = np.arange(0, layers, n, dtype=np.int64)
        groups = np.stack([starts, np.minimum(starts + n, layers)], axis=1)
        frame = Frame(
            method="light-volume",
            size=(across, across),
            light_size=across,
            precision=s.precision,
            shadows=True,
            n=n,
            stack=stack,
            groups=groups,
            eye_vp=vp,
            light_vp=vp,
            extent=extents,
            composite=0,
            shading=0,
            tinted=0,
            blur_radius=blur_n,
            skip_empty=skip,
            early_termination=s.early_termination,
            point_light=light_pos is not None,
            preintegrate=bool(s.preintegrate),
            bricked=bricks is not None,
            sort_last=share is not None,
            masked=volume.masked,
            clipping=clip.active,
        )
        build_values = {
            **values,
            "u_eye_vp": vp,
            "u_inv_eye_vp": np.linalg.inv(vp),
            "u_light_vp": vp,
            "u_inv_light_vp": np.linalg.inv(vp),
            "u_h": normal,
            # the light step of a plane: step / |dot(w, n)| (a point light divides per ray)
            "u_light_exponent": step / volume.reference_step,  # directional: along the light
            "u_light_size": across,
            "u_d0": d_min,
            "u_d_step": step,
            "u_blur_radius": blur_n,
            "u_size": (float(across), float(across)),
            "u_slice_count": layers,
            "u_group_size": n,
            **eye_values,
        }

        b = PlanBuilder(frame)
        declare_volume(b, volume, bricks)
        declare_tables(b, volume, lut, occupancy)
        b.texture(ROLE, spec)
        b.texture("raster.light", TextureSpec("renderbuffer", (across, across), 1, "f1"))
        b.framebuffer("raster.light", ["raster.light"])
        pair = AttenuationPair(b)  # cleared to full transmittance
        roles = pair.roles
        image_fmt = "32f" if s.precision == "float32" else "16f"
        prog = Program.of(
            "fullscreen.vert",
            "fused_light.frag",
            A_FORMAT=f"r{image_fmt}",
            ESS=int(skip),
            BLUR=int(frame.blur),
            **frame.sampling_defines(),
            VOLUME_OUT=1,
        )
        passes = []
        for i, role in enumerate(roles):
            written = roles[1 - i] if frame.blur else role
            passes.append(
                b.template(
                    Pass(
                        "light-volume",
                        "raster.light",
                        prog,
                        "fullscreen",
                        textures=((Binding.T, role),) if frame.blur else (),
                        images=(
                            (ImageBinding.LIGHT_VOLUME, ROLE, "w"),
                            (ImageBinding.A, written, "rw"),
                        ),
                        barrier=True,
                    )
                )
            )
        g = np.arange(len(groups))
        current = g % 2 if frame.blur else np.zeros_like(g)
        rows = b.groups(groups[:, 0], groups[:, 1])
        rows.column(np.take(passes, current), first=3 * g, count=3)
        rows.emit()
        return b.finish(FRAME.pack(build_values), "raster.light")

    # over the budget, the build's passes stream the bricks between their planes through the
    # atlas as the eye passes do (mspp.bricks.stream_schedule); a group whose planes read more
    # bricks than the pool holds takes fewer planes a pass
    n = BUILD_SLICES_PER_PASS
    build = build_plan(n)
    while streamed:
        try:
            _stream(build, volume)
            break
        except BudgetError:
            if n == 1:
                raise
            n //= 2
            build = build_plan(n)
    for old in [k for k in volume.cache if isinstance(k, tuple) and k[:1] == ("light-volume",)]:
        del volume.cache[old]  # one light volume's build at a time
    volume.cache[key] = build
    return LightVolume(key, spec, eye_values, build, divisor)


def _corners(lo, hi) -> np.ndarray:
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
    return np.where(bits == 1, hi, lo)
