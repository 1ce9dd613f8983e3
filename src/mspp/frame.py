"""What every pass of a frame shares, declared once for Python and GLSL.

- The integer modes the methods select shader variants with (:class:`Shadow`,
  :class:`SurfaceRead`, :class:`Composite`, :class:`Occluders`, :class:`Space`) and the fixed
  texture and image bindings (:class:`Binding`, :class:`ImageBinding`): defined here, emitted
  into every shader as ``#define SHADOW_MULTI 2``, ``#define BINDING_T 2`` ..., so GLSL says
  ``#if SHADOW == SHADOW_MULTI`` and ``layout(binding = BINDING_T) uniform sampler2D u_T``.
- :data:`FRAME`: the frame's constants as one std140 uniform block (matrices, steps, light,
  shading, slice planes, surfaces), uploaded once per frame. A pass sets no uniforms at all:
  what differs between the passes of a frame is the vertex range it draws, and a group's index
  comes with its vertices (``in_slice``, ``in_group``, or ``gl_VertexID / 3`` for full-screen
  passes), from which the shaders derive the group's planes (``groups.glsl``).
- :data:`SHADERS`: the shader library (``mspp/shaders``) composed with all of the above.
"""

from __future__ import annotations

from enum import IntEnum

from . import preintegration
from .gpu.block import UniformBlock
from .gpu.shader import ShaderLibrary
from .scene import MAX_CLIP_PLANES, MAX_SLICES_PER_PASS

__all__ = [
    "FRAME",
    "IMAGES",
    "SAMPLERS",
    "SHADERS",
    "Binding",
    "Composite",
    "ImageBinding",
    "Occluders",
    "Shadow",
    "Space",
    "SurfaceRead",
]


class Shadow(IntEnum):
    """Where an eye pass reads the light: nowhere, one buffer ``T`` (half-angle, §4), or ``A``
    and the group's ``n`` light buffers ``L_j`` (MSPP, §5)."""

    NONE = 0
    SINGLE = 1
    MULTI = 2
    VOLUME = 3  # the light volume (mspp.lightvolume): T at the sample's point, trilinear


class SurfaceRead(IntEnum):
    """Where a surface pass reads the transmittance at the surfaces (see ``surface_shadow.frag``):
    half-angle's ``T``, MSPP's ``A`` and ``L_j``, fused MSPP's layers."""

    SINGLE = 1
    MULTI = 2
    FUSED = 3
    VOLUME = 4  # the light volume, at every surface pixel in one pass


class Composite(IntEnum):
    """Eye compositing: emission-absorption, or maximum intensity projection."""

    EA = 0
    MIP = 1


class Occluders(IntEnum):
    """Bit flags: which opaque surfaces block the light for volume samples and surfaces."""

    NONE = 0
    GROUND = 1  # the ground square, analytically
    MESHES = 2  # meshes, through the caster map


SLAB_HULL = 16
"""The most vertices of a fused group's cover made in slab.geom: the slab's part of the box
has at most 12 (a polytope of 8 faces), growing it by a margin adds 4."""

SLAB_STRIP = 2 * SLAB_HULL - 3
"""The most vertices slab.geom emits per group: the fan of a :data:`SLAB_HULL`-gon as one
strip, every second triangle without area."""


class Space(IntEnum):
    """Which projection a vertex shader draws with: the eye's, the light's, the caster map's."""

    EYE = 0
    LIGHT = 1
    CASTER = 2


class Binding(IntEnum):
    """Texture units, fixed in the shader sources."""

    VOLUME = 0
    LUT = 1
    T = 2  # half-angle's T, MSPP's A (the current one of the pair when translucency blurs)
    L0 = 3  # MSPP's light buffers L_0..L_{n-1}: units 3 .. 3 + n - 1 (n <= 8)
    CASTER = 11  # the meshes' caster map
    EYE = 12
    OCCUPANCY = 13
    DEPTH = 14  # the opaque surfaces' depth
    SURFACE_AMBIENT = 15
    SURFACE_DIRECT = 16
    SURFACE_T = 17  # the volume's transmittance at each surface pixel
    LAYERS = 18  # fused MSPP: T_0..T_{n-1}, one texture-array layer per group slice
    PREINT = 19  # the pre-integration integrals (mspp.preintegration)
    BRICKS = 20  # bricked volumes: each brick's offset into the atlas (mspp.bricks)
    LIGHT_VOLUME = 21  # the light volume's transmittance (mspp.lightvolume)


class ImageBinding(IntEnum):
    """Image units, fixed in the shader sources (fused MSPP's load/store)."""

    EYE = 0
    A = 1
    LAYERS = 2
    LIGHT_VOLUME = 3  # the light volume, written by its build's light passes


SAMPLERS: dict[str, int] = {
    "u_volume": Binding.VOLUME,
    "u_lut": Binding.LUT,
    "u_T": Binding.T,
    "u_L": Binding.L0,
    "u_caster_map": Binding.CASTER,
    "u_eye": Binding.EYE,
    "u_occupancy": Binding.OCCUPANCY,
    "u_depth": Binding.DEPTH,
    "u_surface_ambient": Binding.SURFACE_AMBIENT,
    "u_surface_direct": Binding.SURFACE_DIRECT,
    "u_surface_T": Binding.SURFACE_T,
    "u_layers": Binding.LAYERS,
    "u_preint": Binding.PREINT,
    "u_bricks": Binding.BRICKS,
    "u_light_volume": Binding.LIGHT_VOLUME,
}
"""Every sampler a shader may declare, by name, and the unit its source must fix."""

IMAGES: dict[str, int] = {
    "u_eye_img": ImageBinding.EYE,
    "u_A": ImageBinding.A,
    "u_T_layers": ImageBinding.LAYERS,
    "u_light_volume_img": ImageBinding.LIGHT_VOLUME,
}
"""Every image a shader may declare, by name, and its unit."""

FRAME_BINDING = 0  # the uniform-buffer binding point of FRAME

FRAME = UniformBlock(
    "Frame",
    FRAME_BINDING,
    [
        ("u_eye_vp", "mat4", "world -> eye clip"),
        ("u_inv_eye_vp", "mat4", "eye clip -> world"),
        ("u_light_vp", "mat4", "world -> light clip"),
        ("u_inv_light_vp", "mat4", "light clip -> world"),
        ("u_caster_vp", "mat4", "world -> caster-map clip"),
        ("u_extent", "vec3", "box size; texture coordinates map linearly onto the box"),
        ("u_eye_exponent", "float", "eye step / reference step"),
        ("u_h", "vec3", "unit slice normal"),
        ("u_light_exponent", "float", "directional: light step / reference step; point: dh / d0"),
        ("u_wl", "vec3", "unit, world: the direction a directional light travels"),
        ("u_ambient", "float", "unshadowed fraction of the light"),
        ("u_light_pos", "vec3", "a point light's position, world"),
        ("u_point_light", "int", "1: point light at u_light_pos; 0: directional along u_wl"),
        ("u_light_color", "vec3", "linear RGB"),
        ("u_tint_exponent", "vec3", "2 - shadow tint"),
        ("u_ert", "float", "fused: early termination threshold on the opacity"),
        ("u_background", "vec3", "linear RGB"),
        ("u_orthographic", "int", "1: orthographic eye projection"),
        ("u_eye_pos", "vec3", "world eye position (perspective)"),
        ("u_light_size", "int", "light buffer side, texels"),
        ("u_view_dir", "vec3", "unit wv (orthographic)"),
        ("u_diffuse", "float", "Blinn-Phong diffuse weight"),
        ("u_voxel", "vec3", "texture-space size of one voxel"),
        ("u_specular", "float", "Blinn-Phong specular weight"),
        ("u_occ_scale", "vec3", "texture coordinate -> block-grid coordinate"),
        ("u_shininess", "float", "Blinn-Phong exponent"),
        ("u_occ_blocks", "vec3", "texture coordinate -> voxels / block edge"),
        ("u_caster_texel", "float", "caster-map texel: world size (directional), per distance"),
        ("u_ground_centre", "vec3", "the ground square's centre"),
        ("u_ground_half", "float", "the ground square's half side"),
        ("u_ground_n", "vec3", "unit, up"),
        ("u_d0", "float", "offset of slice plane 0 along u_h"),
        ("u_ground_u", "vec3", "the ground square's first axis"),
        ("u_d_step", "float", "offset from one slice plane to the next"),
        ("u_ground_v", "vec3", "the ground square's second axis"),
        ("u_blur_radius", "float", "translucency: light-buffer blur per group carried, texels"),
        ("u_crop_lo", "vec3", "crop: the kept box's low corner, texture coordinates"),
        ("u_clip_count", "int", "clip planes in u_clip"),
        ("u_crop_hi", "vec3", "crop: the kept box's high corner, texture coordinates"),
        (
            "u_clip",
            f"vec4[{MAX_CLIP_PLANES}]",
            "clip planes (unit n, d), world: kept where n.x + d >= 0",
        ),
        ("u_value_map", "vec2", "s = texel * x + y maps the value window onto [0, 1]"),
        ("u_size", "vec2", "image size, pixels"),
        ("u_slice_count", "int", "slices N"),
        ("u_group_size", "int", "slices per group n (the last group may be short)"),
        ("u_dims", "vec3", "the volume's voxels along x, y, z"),
        ("u_brick", "vec3", "bricked (BRICKED): voxels per brick along x, y, z"),
        ("u_brick_last", "vec3", "bricked: the last brick's grid index along x, y, z"),
        ("u_atlas", "vec3", "bricked: the atlas texture's size, voxels"),
        (
            "u_own",
            "vec2",
            "sort-last (mspp.mpi): the samples this rank draws, [x, y) along u_own_axis,"
            " texture coordinates",
        ),
        ("u_own_axis", "int", "sort-last: the axis the volume is cut along between ranks"),
        ("u_lv_vp", "mat4", "world -> light-volume clip (its layers' x, y)"),
        ("u_lv_plane", "vec3", "light volume: layer texture coordinate = dot(u_lv_plane, x)"),
        ("u_lv_offset", "float", "... + u_lv_offset"),
        ("u_lv_map", "mat4", "directional: (x, 1) -> light volume texture coordinate of the"),
        ("u_lv_d", "vec3", "... light ray's crossing with plane d: + u_lv_d * d"),
        ("u_cut_reverse", "int", "slice.vert (CUT): 1: slice k is plane N - 1 - k"),
        ("u_cut_d", "dvec2", "CUT: plane j's offset along u_cut_h is x + (j + 1/2) y"),
        ("u_cut_h", "dvec3", "CUT: the unit slice normal, float64 as the CPU cuts"),
        ("u_cut_lo", "dvec3", "the box the polygons are cut from (CUT, rect.vert), low corner"),
        ("u_cut_hi", "dvec3", "CUT: ... its high corner"),
    ],
)
"""The frame's constants (see :func:`mspp.plan.frame_values` for how they are computed)."""


SHADERS = ShaderLibrary(
    "mspp",
    "shaders",
    constants={
        **{f"SHADOW_{m.name}": int(m) for m in Shadow},
        **{f"SURFACE_{m.name}": int(m) for m in SurfaceRead},
        **{f"COMPOSITE_{m.name}": int(m) for m in Composite},
        **{f"OCCLUDE_{m.name}": int(m) for m in Occluders},
        **{f"SPACE_{m.name}": int(m) for m in Space},
        **{f"BINDING_{m.name}": int(m) for m in Binding},
        **{f"IMAGE_{m.name}": int(m) for m in ImageBinding},
        "MAX_SLICES_PER_PASS": MAX_SLICES_PER_PASS,
        "SLAB_HULL": SLAB_HULL,
        "SLAB_STRIP": SLAB_STRIP,
        "PREINT_SIZE": preintegration.SIZE,
        "PREINT_EPSILON": preintegration.EPSILON,
        "PREINT_ALPHA_MAX": preintegration.ALPHA_MAX,
    },
    blocks=(FRAME,),
)
"""mspp's shaders (``src/mspp/shaders``), composed with the constants and the frame block."""
