"""Pass emitters every method shares: the eye and output buffers, the slice eye pass, the light
attenuation buffers, the opaque surfaces' passes and the final resolve (ALGORITHMS.md §2-5).

Each function declares the resources it uses on the :class:`~mspp.plan.PlanBuilder` and
returns a pass template (or appends commands). Opaque surfaces (meshes and the ground,
:mod:`mspp.mesh`) join a frame in three kinds of pass:

- **caster pass** (shadows on, meshes present): the meshes drawn from the light into the caster
  map, each light texel keeping the distance of the nearest mesh surface from the light. Every
  volume sample, every light-pass fragment and every surface point looks it up
  (``occluders.glsl``, with the ground's shadow computed analytically): behind a surface from
  the light, ``T = 0``. The light buffers keep holding the volume's transmittance alone; every
  reader multiplies the two, as the transmittances of independent occluders multiply. Per
  sample that is exact, where folding the surfaces into the light buffers would lag by a slice
  and let a surface inside the volume shadow itself through the buffers' bilinear reads.
- **geometry pass**, before the method's passes: the surfaces' depth and their shading apart
  from the volume's shadow, as an ambient and a direct term. The eye passes draw slices with
  the depth test against that depth and no depth writes, so slices behind a surface are hidden;
  the fused eye pass reads the depth and stops its walk there.
- **surface passes**, one per slice (half-angle) or group (MSPP, fused MSPP): after the light
  buffers hold a group, the geometry pixels whose surface point lies between the group's first
  plane and the next group's along ``h`` (the screen-space cover of that band of the surfaces'
  bounding box) read the transmittance there exactly as a volume sample would and store it per
  pixel. So a surface inside the volume is shadowed by the volume between it and the light,
  not by the whole volume.

The resolve then composites ``C + (1 - A) * S`` with ``S`` the surface colour (ambient + direct
* ``T^(2 - tint)``) where there is a surface and the background elsewhere: right for both
compositing orders, since the eye buffer holds only the samples in front of the surface.
"""

from __future__ import annotations

import numpy as np

from ..frame import Binding, Composite, Occluders, Shadow, Space, SurfaceRead
from ..geometry import band_covers, crossing_bounds
from ..gpu.specs import TextureSpec
from ..lightvolume import ROLE as LIGHT_VOLUME
from ..plan import Frame, Pass, PlanBuilder, Program

COVER_ATTRIBUTES = (("in_ndc", "2f"), ("in_group", "1i"))
"""Vertex layout of covers: NDC position and the group covered."""

COVER_RECORD = np.dtype([("p", "<f4", 2), ("g", "<i4")])


def cover_records(verts: np.ndarray, ranges) -> np.ndarray:
    """Cover vertices ``(M, 2)`` with each vertex's group (from the groups' ``(first, count)``
    ranges, in group order)."""
    rec = np.empty(len(verts), dtype=COVER_RECORD)
    rec["p"] = verts
    counts = np.array([c for _, c in ranges], dtype=np.int64)
    rec["g"] = np.repeat(np.arange(len(ranges), dtype=np.int32), counts)
    return rec


_RECT_CORNERS = np.array([[0, 1], [2, 1], [2, 3], [0, 1], [2, 3], [0, 3]])
"""Per vertex of :func:`rect_records`' two triangles, its x and y among ``(x0, y0, x1, y1)``."""


def rect_records(rects: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two triangles per texel rectangle ``(x, y, w, h)`` of a ``size`` x ``size`` target,
    in NDC, each vertex carrying its rectangle's index: drawn, they cover exactly the pixels a
    scissor of the rectangle lets through (the edges lie on pixel boundaries, never on a
    pixel centre). Returns the records and each rectangle's first vertex and vertex count
    (0 for an empty rectangle)."""
    r = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    # the corners' NDC (x0, y0, x1, y1) per rectangle, at once
    ndc = np.concatenate([r[:, :2], r[:, :2] + r[:, 2:]], axis=1) / size * 2 - 1
    rec = np.empty(6 * len(r), dtype=COVER_RECORD)
    # triangles (x0 y0, x1 y0, x1 y1), (x0 y0, x1 y1, x0 y1)
    rec["p"].reshape(len(r), 6, 2)[:] = ndc[:, _RECT_CORNERS]
    rec["g"] = np.repeat(np.arange(len(r), dtype=np.int32), 6)
    first = 6 * np.arange(len(r), dtype=np.int64)
    count = np.where((r[:, 2] > 0) & (r[:, 3] > 0), 6, 0)
    return rec, first, count


def light_texture(f: Frame) -> TextureSpec:
    """A light-resolution one-channel buffer, bilinear (``T``, ``A``, ``L_j``)."""
    return TextureSpec("texture", (f.light_size, f.light_size), 1, f.float_format, linear=True)


# -- eye side ----------------------------------------------------------------------------------


def declare_eye(b: PlanBuilder) -> None:
    """The eye buffer (RGBA, float), the 8-bit output and, with surfaces, the geometry
    buffer (ambient, direct, depth), the eye buffer with that depth attached (no depth
    writes) and the per-pixel transmittance at the surfaces."""
    f = b.frame
    b.texture("eye", TextureSpec("texture", f.size, 4, f.float_format))
    b.framebuffer("eye", ["eye"])
    b.texture("output", TextureSpec("texture", f.size, 4, "f1", linear=True))
    b.framebuffer("output", ["output"])
    if f.surfaces is not None:
        for role in ("surfaces.ambient", "surfaces.direct"):
            b.texture(role, TextureSpec("texture", f.size, 4, f.float_format))
        b.texture("surfaces.depth", TextureSpec("depth", f.size))
        b.framebuffer("surfaces", ["surfaces.ambient", "surfaces.direct"], "surfaces.depth")
        b.framebuffer("eye+depth", ["eye"], "surfaces.depth", depth_mask=False)
        b.texture("surfaces.T", TextureSpec("texture", f.size, 1, f.float_format))
        b.framebuffer("surfaces.T", ["surfaces.T"])


def eye_target(f: Frame) -> str:
    """The framebuffer slices are drawn into: with surfaces, the one with their depth."""
    return "eye" if f.surfaces is None else "eye+depth"


def unshadowed(f: Frame) -> Shadow:
    """Where an eye pass without the method's own light passes reads the light: the light
    volume (:mod:`mspp.lightvolume`) when the frame has one, else nowhere."""
    return Shadow.VOLUME if f.light_volume else Shadow.NONE


def slice_eye_pass(b: PlanBuilder, shadow: Shadow, light: str | None = None, n: int = 1) -> int:
    """The template of an eye pass drawing slices (§3-5): ``shadow`` says where the light is
    read (``light``: the role of ``T`` or ``A``; ``n``: MSPP's group size; ``Shadow.VOLUME``:
    the light volume)."""
    from . import get_method  # (the registry imports this module)

    f = b.frame
    if f.composite == Composite.MIP:
        blend = "max"
    else:
        blend = "under" if f.stack.front_to_back else "over"
    textures = []
    occluders = f.occluders if shadow != Shadow.NONE else 0
    if shadow in (Shadow.SINGLE, Shadow.MULTI):
        textures.append((Binding.T, light))
    elif shadow == Shadow.VOLUME:
        textures.append((Binding.LIGHT_VOLUME, LIGHT_VOLUME))
    if shadow == Shadow.MULTI:
        textures += [(Binding.L0 + j, f"light.L{j}") for j in range(n)]
    if occluders & Occluders.MESHES:
        textures.append((Binding.CASTER, "caster"))
    prog = Program.of(
        "slice.vert",
        "eye.frag",
        {"SPACE": Space.EYE, "CUT": int(f.stack.cut)},
        SHADOW=int(shadow),
        LV_POINT=int(shadow == Shadow.VOLUME and f.point_light),
        # half-angle slicing reads the light volume on the sample's plane (light_volume_sample)
        LV_AT_PLANE=int(get_method(f.method).casts_shadows),
        N_LIGHT=n if shadow == Shadow.MULTI else 1,
        COMPOSITE=f.composite,
        SHADING=f.shading if f.composite == Composite.EA else 0,
        TINT=f.tinted,
        OCCLUDERS=occluders,
        CLIP=int(f.stack.margin > 0),
        **f.sampling_defines(),
    )
    target = eye_target(f)
    return b.template(
        Pass("eye", target, prog, "slices", blend, f.surfaces is not None, tuple(textures))
    )


def clear_eye(b: PlanBuilder) -> None:
    """Eye buffer to transparent black (C = 0, A = 0)."""
    b.clear("eye", (0.0, 0.0, 0.0, 0.0))


def resolve(b: PlanBuilder) -> None:
    """Composite the eye buffer over the background (or the surfaces) into the 8-bit output;
    a transparent frame leaves the background out (its alpha: the opacity)."""
    f = b.frame
    geometry = f.surfaces is not None
    textures = [(Binding.EYE, "eye")]
    if geometry:
        textures += [
            (Binding.DEPTH, "surfaces.depth"),
            (Binding.SURFACE_AMBIENT, "surfaces.ambient"),
            (Binding.SURFACE_DIRECT, "surfaces.direct"),
            (Binding.SURFACE_T, "surfaces.T"),
        ]
    prog = Program.of(
        "fullscreen.vert",
        "resolve.frag",
        COMPOSITE=f.composite,
        **f.sampling_defines(clip=False),
        GEOMETRY=int(geometry),
        TRANSPARENT=int(f.transparent),
    )
    t = b.template(Pass("resolve", "output", prog, "fullscreen", textures=tuple(textures)))
    b.add(t, 0, 0, 0, 3)


# -- light side --------------------------------------------------------------------------------


class AttenuationPair:
    """The light / attenuation buffer (``T`` of §4, ``A`` of §5), cleared to full
    transmittance, and with translucency a second one: a blur writes the other buffer from the
    current one, then they swap."""

    def __init__(self, b: PlanBuilder):
        f = b.frame
        self.roles = ["light.A0", "light.A1"] if f.blur else ["light.A0"]
        for role in self.roles:
            b.texture(role, light_texture(f))
            b.framebuffer(role, [role])
        self.current_index = 0
        b.clear(self.current, (1.0, 1.0, 1.0, 1.0))

    @property
    def current(self) -> str:
        return self.roles[self.current_index]

    @property
    def other(self) -> str:
        return self.roles[1 - self.current_index]

    def swap(self) -> None:
        self.current_index = 1 - self.current_index


def light_buffers(b: PlanBuilder, n: int) -> list[str]:
    """MSPP's ``L_0..L_{n-1}`` and the framebuffer writing all of them at once."""
    roles = [b.texture(f"light.L{j}", light_texture(b.frame)) for j in range(n)]
    b.framebuffer("light.mrt", roles)
    return roles


def light_regions(f: Frame) -> np.ndarray:
    """Per group, the light-buffer rectangle ``(x, y, w, h)`` its slices cover, grown by two
    texels for the 2 x 2 footprint of the bilinear reads (``(0, 0, 0, 0)`` for none)."""
    st, r = f.stack, f.light_size
    out = np.zeros((len(f.groups), 4), dtype=np.int64)
    if not f.bricked:  # from each plane's edge crossings: its polygon's vertices, unordered
        half = 0.5 * np.asarray(f.extent, dtype=np.float64)
        lo, hi = (-half, half) if st.bounds is None else st.bounds
        plo, phi = crossing_bounds(st.normal, st.distances, lo, hi, f.light_vp, (r, r))
        if len(plo):  # the groups are consecutive runs of slices from slice 0
            lo = np.minimum.reduceat(plo, f.groups[:, 0], axis=0)
            hi = np.maximum.reduceat(phi, f.groups[:, 0], axis=0)
            live = np.isfinite(lo[:, 0])
            lo = np.clip(np.floor(lo[live]) - 2, 0, r).astype(np.int64)
            hi = np.clip(np.ceil(hi[live]) + 2, 0, r).astype(np.int64)
            out[live] = np.concatenate([lo, hi - lo], axis=1)
        return out
    # bricked: the pieces drawn. float32 is plenty: the rectangle grows by two texels
    m = f.light_vp[[0, 1, 3]].astype(np.float32)
    clip = st.vertices @ m[:, :3].T + m[:, 3]
    texels = (clip[:, :2] / clip[:, 2:] * 0.5 + 0.5) * r
    a, b = st.first[f.groups[:, 0]], st.first[f.groups[:, 1]]
    live = b > a
    if len(texels) and live.any():
        # the groups' vertex ranges follow one another (empty ones hold nothing), so each
        # non-empty range runs to the next one's start, as reduceat takes it
        starts = a[live]
        lo = np.minimum.reduceat(texels, starts, axis=0)
        hi = np.maximum.reduceat(texels, starts, axis=0)
        lo = np.clip(np.floor(lo) - 2, 0, r).astype(np.int64)
        hi = np.clip(np.ceil(hi) + 2, 0, r).astype(np.int64)
        out[live] = np.concatenate([lo, hi - lo], axis=1)
    return out


# -- opaque surfaces ---------------------------------------------------------------------------


def surface_setup(b: PlanBuilder) -> None:
    """The frame's opaque surfaces before the method's passes: the caster map (meshes that
    shadow), the geometry buffer, and the per-pixel transmittance cleared to 1."""
    f = b.frame
    s = f.surfaces
    if s is None:
        return
    b.vertex_data(
        "surfaces",
        s.records,
        (("in_pos", "3f"), ("in_normal", "3f"), ("in_color", "3f")),
        key=b.meta.get("surfaces_key"),
    )
    if f.occluders & Occluders.MESHES:
        size = (f.light_size, f.light_size)
        b.texture("caster", TextureSpec("texture", size, 1, "f4"))
        b.texture("caster.depth", TextureSpec("depth_renderbuffer", size))
        b.framebuffer("caster", ["caster"], "caster.depth")
        b.clear("caster", (1e30, 1e30, 1e30, 1e30), depth=1.0)
        prog = Program.of("surface.vert", "caster.frag", {"SPACE": Space.CASTER})
        t = b.template(Pass("caster", "caster", prog, "surfaces", depth=True))
        b.add(t, 0, 0, 0, s.caster_count)
    b.clear("surfaces", (0.0, 0.0, 0.0, 0.0), depth=1.0)
    textures = ((Binding.CASTER, "caster"),) if f.occluders & Occluders.MESHES else ()
    prog = Program.of("surface.vert", "geometry.frag", {"SPACE": Space.EYE}, OCCLUDERS=f.occluders)
    t = b.template(Pass("geometry", "surfaces", prog, "surfaces", depth=True, textures=textures))
    b.add(t, 0, 0, 0, len(s.records))
    b.clear("surfaces.T", (1.0, 1.0, 1.0, 1.0))


def surface_covers(b: PlanBuilder) -> list[tuple[int, int]] | None:
    """The screen-space covers of the surface passes of the frame's groups (uploaded as the
    ``bands`` vertices): group ``g`` serves surface points whose offset along ``h`` lies in
    ``(d[start], d[stop]]`` (open below for the first group, above for the last). None
    without surfaces or shadows."""
    f = b.frame
    if f.surfaces is None or not f.surface_shadows:
        return None
    d = f.stack.distances
    count = f.stack.count
    bands = [
        (-np.inf if a == 0 else float(d[a]), np.inf if e >= count else float(d[e]))
        for a, e in f.groups.tolist()
    ]
    margin = 2.0 / min(f.size)
    verts, ranges = band_covers(
        f.stack.normal, f.surfaces.lo, f.surfaces.hi, bands, f.eye_vp, margin
    )
    b.vertex_data("bands", cover_records(verts, ranges), COVER_ATTRIBUTES)
    return ranges


def light_volume_surfaces(b: PlanBuilder) -> None:
    """With the light volume and opaque surfaces: one pass storing the light volume's
    transmittance at every surface pixel (the light passes that would serve them by groups
    are not in the frame)."""
    f = b.frame
    if f.surfaces is None or not f.light_volume:
        return
    prog = Program.of(
        "fullscreen.vert", "surface_shadow.frag", MODE=int(SurfaceRead.VOLUME), N_LIGHT=1
    )
    textures = ((Binding.DEPTH, "surfaces.depth"), (Binding.LIGHT_VOLUME, LIGHT_VOLUME))
    t = b.template(Pass("surface", "surfaces.T", prog, "fullscreen", textures=textures))
    b.add(t, 0, 0, 0, 3)


def cover_columns(covers, groups: int) -> tuple[np.ndarray, np.ndarray]:
    """Per group, the first vertex and the vertex count of its cover (zero without covers)."""
    if covers is None:
        return np.zeros(groups, dtype=np.int64), np.zeros(groups, dtype=np.int64)
    a = np.asarray(covers, dtype=np.int64).reshape(-1, 2)
    return a[:, 0], a[:, 1]


def surface_pass(b: PlanBuilder, mode: int, light: str, n: int = 1) -> int:
    """The template of a surface pass: store the volume's transmittance at the surface pixels a
    group serves, read as its volume samples read it (``mode``: a
    :class:`~mspp.frame.SurfaceRead`; ``light``: the role of ``T`` / ``A``)."""
    textures = [(Binding.DEPTH, "surfaces.depth"), (Binding.T, light)]
    n_light = 1
    if mode == SurfaceRead.MULTI:
        textures += [(Binding.L0 + j, f"light.L{j}") for j in range(n)]
        n_light = n
    elif mode == SurfaceRead.FUSED:
        textures.append((Binding.LAYERS, "light.layers"))
    prog = Program.of("hull.vert", "surface_shadow.frag", MODE=int(mode), N_LIGHT=n_light)
    return b.template(Pass("surface", "surfaces.T", prog, "bands", textures=tuple(textures)))
