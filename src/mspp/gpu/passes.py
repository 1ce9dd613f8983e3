"""The few pass primitives every method is built from (ALGORITHMS.md §3-5).

A method is a sequence of passes; a pass binds one render target with one blend state and draws
slices or a full-screen triangle into it. :class:`Passes` offers those steps by their meaning
(eye pass, light pass, MRT light pass, attenuation pass, resolve), keeps the programs and vertex
arrays cached by their defines, and counts what a frame did: passes, render-target switches and
draw calls.

Opaque surfaces (meshes and the ground, :mod:`mspp.mesh`) join a frame in three more passes:

- **caster pass** (shadows on, meshes present): the meshes drawn from the light into the caster
  map, each light texel keeping the distance of the nearest mesh surface from the light. Every
  volume sample, every light-pass fragment and every surface point looks it up
  (``occluders.glsl``, with the ground's shadow computed analytically): behind a surface from the
  light, ``T = 0``. The light buffers keep holding the volume's transmittance alone; every reader
  (the eye passes of all methods, the surface passes, the geometry pass) multiplies the two, as
  the transmittances of independent occluders multiply. Per sample that is exact, where folding
  the surfaces into the light buffers would lag by a slice and let a surface inside the volume
  shadow itself through the buffers' bilinear reads.
- **geometry pass**, before the method's passes: the surfaces' depth and their shading apart
  from the volume's shadow, as an ambient and a direct term. The eye passes draw slices with the
  depth test against that depth and no depth writes, so slices behind a surface are hidden; the
  fused eye pass reads the depth and stops its walk there.
- **surface passes**, one per slice (half-angle) or group (MSPP, fused MSPP): after the light
  buffers hold a group, the geometry pixels whose surface point lies between the group's first
  plane and the next group's along ``h`` (the screen-space cover of that band of the surfaces'
  bounding box) read the transmittance there exactly as a volume sample would and store it per
  pixel. So a surface inside the volume is shadowed by the volume between it and the light, not
  by the whole volume.

The resolve then composites ``C + (1 - A) * S`` with ``S`` the surface colour (ambient + direct
* ``T^(2 - tint)``) where there is a surface and the background elsewhere: right for both
compositing orders, since the eye buffer holds only the samples in front of the surface.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from ..geometry import SliceStack, band_covers
from ..mesh import SurfaceSet
from .shader import compose
from ..emptyspace import BLOCK
from .targets import (
    IMAGE_A,
    IMAGE_EYE,
    UNIT_CASTER,
    UNIT_DEPTH,
    UNIT_EYE,
    UNIT_L0,
    UNIT_LAYERS,
    UNIT_LUT,
    UNIT_OCCUPANCY,
    UNIT_SURFACE_AMBIENT,
    UNIT_SURFACE_DIRECT,
    UNIT_SURFACE_T,
    UNIT_T,
    UNIT_VOLUME,
    Targets,
)

# Blend states by name: ((src factor, dst factor), equation).
_BLEND = {
    # front-to-back "under": C += (1 - A) * a * c, A += (1 - A) * a
    "under": ((moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE), moderngl.FUNC_ADD),
    # back-to-front "over": C = a * c + (1 - a) * C
    "over": ((moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA), moderngl.FUNC_ADD),
    # light attenuation: dst = dst * src
    "multiply": ((moderngl.ZERO, moderngl.SRC_COLOR), moderngl.FUNC_ADD),
    # MSPP light targets: a slice adds its alpha to its own target and 0 to the others
    "add": ((moderngl.ONE, moderngl.ONE), moderngl.FUNC_ADD),
    # maximum intensity projection
    "max": ((moderngl.ONE, moderngl.ONE), moderngl.MAX),
}

SHADOW_NONE, SHADOW_SINGLE, SHADOW_MULTI = 0, 1, 2
SURFACE_SINGLE, SURFACE_MULTI, SURFACE_FUSED = 1, 2, 3  # where a surface pass reads T
COMPOSITE_EA, COMPOSITE_MIP = 0, 1


@dataclass
class Frame:
    """Per-frame inputs of the passes: matrices, steps, shading constants and the slices."""

    size: tuple[int, int]
    light_size: int
    precision: str
    stack: SliceStack
    eye_vp: np.ndarray
    light_vp: np.ndarray
    extent: np.ndarray
    eye_exponent: float  # eye step / reference step
    light_exponent: float  # light step / reference step
    light_color: np.ndarray  # linear RGB
    ambient: float
    background: np.ndarray  # linear RGB
    value_map: tuple[float, float]
    composite: int = COMPOSITE_EA
    volume_dims: tuple[int, int, int] = (1, 1, 1)
    early_termination: float = 1.0  # eye opacity at which fused rays stop (1: never)
    skip_empty: bool = False  # fused passes skip empty blocks
    masked: bool = False  # the volume texture carries a validity channel (NaN/Inf)
    shading: int = 0  # 0: none, 1: Blinn-Phong
    tint_exponent: tuple[float, float, float] = (1.0, 1.0, 1.0)  # 2 - shadow tint
    blur_radius: float = 0.0  # translucency: light-buffer blur per slice, in texels
    phong: tuple[float, float, float] = (1.0, 0.3, 24.0)  # diffuse, specular, shininess
    to_light: tuple[float, float, float] = (0.0, 0.0, 1.0)  # unit, world: -wl (central ray)
    light_position: tuple[float, float, float] | None = None  # a point light's, world
    eye_pos: tuple[float, float, float] = (0.0, 0.0, 3.0)
    view_dir: tuple[float, float, float] = (0.0, 0.0, -1.0)
    orthographic: bool = False
    surfaces: SurfaceSet | None = None  # opaque meshes and ground
    surface_shadows: bool = False  # shadows between surfaces and volume (shadows on)
    caster_vp: np.ndarray | None = None  # world -> caster-map clip
    caster_texel: float = 0.0  # caster-map texel: world size (directional), per distance (point)

    @property
    def tinted(self) -> int:
        """1 where the shadow tint is not grey (an exponent differs from 1), else 0."""
        return int(any(x != 1.0 for x in self.tint_exponent))


@dataclass
class PassCounts:
    """What a frame did on the GPU, counted as it is issued."""

    passes: int = 0
    target_switches: int = 0
    draw_calls: int = 0
    _bound: object = field(default=None, repr=False)


def stop_n(start: int, n: int, f: Frame) -> int:
    """Number of slices in the group starting at ``start`` (the last may be short)."""
    return min(start + n, f.stack.count) - start


def _mat(m: np.ndarray) -> bytes:
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()  # GL wants column-major


class Passes:
    """Issues the passes of a frame and counts them."""

    def __init__(self, ctx: moderngl.Context, targets: Targets):
        self.ctx = ctx
        self.targets = targets
        self._programs: dict[tuple, moderngl.Program] = {}
        self._vaos: dict[tuple, moderngl.VertexArray] = {}
        self._empty_vaos: dict[tuple, moderngl.VertexArray] = {}
        self.frame: Frame | None = None
        self._common: dict = {}
        self._light_texels = np.zeros((0, 2))
        self._covers: dict[int, tuple[int, int]] = {}  # surface-pass covers by group start
        self.counts = PassCounts()
        self.profiling = False  # time every pass (finish-bracketed CPU clock)
        self._times: dict[str, float] = {}
        self._timed_kind: str | None = None
        self._t0 = 0.0

    # -- programs ----------------------------------------------------------------------------

    def program(self, vert: str, frag: str, **defines: int) -> moderngl.Program:
        """A compiled program, cached by its files and defines, with samplers bound to units."""
        key = (vert, frag, tuple(sorted(defines.items())))
        prog = self._programs.get(key)
        if prog is None:
            vdefs = {}  # vertex shaders take no defines
            prog = self.ctx.program(
                vertex_shader=compose(vert, **vdefs), fragment_shader=compose(frag, **defines)
            )
            units = {
                "u_volume": UNIT_VOLUME,
                "u_lut": UNIT_LUT,
                "u_T": UNIT_T,
                "u_eye": UNIT_EYE,
                "u_occupancy": UNIT_OCCUPANCY,
                "u_eye_img": IMAGE_EYE,
                "u_A": IMAGE_A,
                "u_caster_map": UNIT_CASTER,
                "u_depth": UNIT_DEPTH,
                "u_surface_ambient": UNIT_SURFACE_AMBIENT,
                "u_surface_direct": UNIT_SURFACE_DIRECT,
                "u_surface_T": UNIT_SURFACE_T,
                "u_layers": UNIT_LAYERS,
            }
            for name, unit in units.items():
                if name in prog:
                    prog[name].value = unit
            for name in ("u_L",):
                if name in prog:
                    n = prog[name].array_length
                    prog[name].value = [UNIT_L0 + j for j in range(n)] if n > 1 else UNIT_L0
            self._programs[key] = prog
        return prog

    def _vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        key = (id(prog), self.targets.vbo_generation)
        vao = self._vaos.get(key)
        if vao is None:
            for old in [k for k in self._vaos if k[0] == id(prog)]:
                self._vaos.pop(old).release()
            # A program that never reads the slice number has it optimised away: skip it.
            layout = (
                (self.targets.vbo, "3f 1i", "in_pos", "in_slice")
                if "in_slice" in prog
                else (self.targets.vbo, "3f 4x", "in_pos")
            )
            vao = self.ctx.vertex_array(prog, [layout])
            self._vaos[key] = vao
        return vao

    def _surface_vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        key = (id(prog), "surface", self.targets.vbo_generation)
        vao = self._vaos.get(key)
        if vao is None:
            for old in [k for k in self._vaos if k[:2] == (id(prog), "surface")]:
                self._vaos.pop(old).release()
            names = ("in_pos", "in_normal", "in_color")
            fmt = " ".join("3f" if n in prog else "12x" for n in names)
            used = [n for n in names if n in prog]
            vao = self.ctx.vertex_array(prog, [(self.targets.surface_vbo, fmt, *used)])
            self._vaos[key] = vao
        return vao

    def _cover_vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        key = (id(prog), "cover", self.targets.vbo_generation)
        vao = self._vaos.get(key)
        if vao is None:
            for old in [k for k in self._vaos if k[:2] == (id(prog), "cover")]:
                self._vaos.pop(old).release()
            vao = self.ctx.vertex_array(prog, [(self.targets.cover_vbo, "2f", "in_ndc")])
            self._vaos[key] = vao
        return vao

    def _empty_vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        key = (id(prog),)
        vao = self._empty_vaos.get(key)
        if vao is None:
            vao = self._empty_vaos[key] = self.ctx.vertex_array(prog, [])
        return vao

    # -- frame -------------------------------------------------------------------------------

    def begin_frame(self, frame: Frame) -> None:
        """Upload the frame's slices and reset the counters."""
        self.frame = frame
        self.counts = PassCounts()
        self._covers = {}
        self.targets.upload_vertices(frame.stack.interleaved())
        self.targets.bind_scene()
        self._common = self._frame_uniforms(frame)
        # Light-buffer texel coordinates of every slice vertex, for per-group light regions.
        v = frame.stack.vertices.astype(np.float64)
        clip = v @ frame.light_vp[:, :3].T + frame.light_vp[:, 3]
        self._light_texels = (clip[:, :2] / clip[:, 3:] * 0.5 + 0.5) * frame.light_size

    def light_region(self, start: int, stop: int) -> tuple[int, int, int, int]:
        """The light-buffer rectangle ``(x, y, w, h)`` that slices ``start..stop-1`` cover,
        grown by two texels for the 2 x 2 footprint of the bilinear reads."""
        first, count = self.frame.stack.vertex_range(start, stop)
        r = self.frame.light_size
        if count == 0:
            return (0, 0, 0, 0)
        t = self._light_texels[first : first + count]
        lo = np.clip(np.floor(t.min(axis=0)) - 2, 0, r).astype(int)
        hi = np.clip(np.ceil(t.max(axis=0)) + 2, 0, r).astype(int)
        return (int(lo[0]), int(lo[1]), int(hi[0] - lo[0]), int(hi[1] - lo[1]))

    def _frame_uniforms(self, f: Frame) -> dict:
        return {
            "u_light_vp": _mat(f.light_vp),
            "u_extent": tuple(float(x) for x in f.extent),
            "u_value_map": tuple(float(x) for x in f.value_map),
            "u_masked": int(f.masked),
            "u_light_color": tuple(float(x) for x in f.light_color),
            "u_ambient": float(f.ambient),
            "u_background": tuple(float(x) for x in f.background),
            "u_eye_exponent": float(f.eye_exponent),
            "u_light_exponent": float(f.light_exponent),
            "u_eye_mvp": _mat(f.eye_vp),
            "u_inv_eye_vp": _mat(np.linalg.inv(f.eye_vp)),
            "u_inv_light_vp": _mat(np.linalg.inv(f.light_vp)),
            "u_h": tuple(float(x) for x in f.stack.normal),
            "u_size": (float(f.size[0]), float(f.size[1])),
            "u_light_size": int(f.light_size),
            "u_ert": float(f.early_termination),
            "u_tint_exponent": tuple(float(x) for x in f.tint_exponent),
            "u_wl": tuple(-float(x) for x in f.to_light),
            "u_point_light": int(f.light_position is not None),
            "u_light_pos": tuple(float(x) for x in (f.light_position or (0.0, 0.0, 0.0))),
            "u_eye_pos": tuple(float(x) for x in f.eye_pos),
            "u_view_dir": tuple(float(x) for x in f.view_dir),
            "u_orthographic": int(f.orthographic),
            "u_voxel": tuple(1.0 / d for d in f.volume_dims),
            "u_diffuse": float(f.phong[0]),
            "u_specular": float(f.phong[1]),
            "u_shininess": float(f.phong[2]),
            "u_occ_scale": tuple(d / (BLOCK * ((d + BLOCK - 1) // BLOCK)) for d in f.volume_dims),
            # texture coordinate -> voxels over the block edge: the reach of one lookup of
            # the dilated grid is below 1 in these units
            "u_occ_blocks": tuple(float(d) / BLOCK for d in f.volume_dims),
            **self._surface_uniforms(f),
        }

    @staticmethod
    def _surface_uniforms(f: Frame) -> dict:
        s = f.surfaces
        if s is None:
            return {}
        out = {
            "u_has_casters": int(s.caster_count > 0 and f.caster_vp is not None),
            "u_caster_texel": float(f.caster_texel),
            "u_ground_on": int(s.ground is not None),
        }
        if f.caster_vp is not None:
            out["u_caster_vp"] = _mat(f.caster_vp)
        if s.ground is not None:
            c, n, u, v, half = s.ground
            out.update(
                u_ground_centre=tuple(float(x) for x in c),
                u_ground_n=tuple(float(x) for x in n),
                u_ground_u=tuple(float(x) for x in u),
                u_ground_v=tuple(float(x) for x in v),
                u_ground_half=float(half),
            )
        return out

    @property
    def occluders(self) -> int:
        """The OCCLUDERS define of this frame: 1 when surfaces shadow the volume."""
        f = self.frame
        return int(f.surfaces is not None and f.surface_shadows)

    def _uniforms(self, prog: moderngl.Program, **values) -> None:
        common = {**self._common, **values}
        for name, value in common.items():
            if name in prog:
                if isinstance(value, bytes):
                    prog[name].write(value)
                else:
                    prog[name].value = value

    def _bind(
        self,
        fbo: moderngl.Framebuffer,
        viewport,
        blend: str | None,
        kind: str,
        depth: bool = False,
    ) -> None:
        c = self.counts
        c.passes += 1
        if self.profiling:
            self._time_pass(kind)
        if c._bound is not fbo:
            c.target_switches += 1
            c._bound = fbo
        fbo.use()
        self.ctx.viewport = viewport
        if depth:
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.depth_func = "<"
        else:
            self.ctx.disable(moderngl.DEPTH_TEST)
        if blend is None:
            self.ctx.disable(moderngl.BLEND)
        else:
            func, eq = _BLEND[blend]
            self.ctx.enable(moderngl.BLEND)
            self.ctx.blend_func = func
            self.ctx.blend_equation = eq

    # -- per-pass timing --------------------------------------------------------------------
    # Each pass is bracketed by glFinish and timed on the CPU clock. Timer queries cannot be
    # trusted per pass on a deferred renderer: llvmpipe bins a pass's draws and rasterises them
    # at a later flush, outside the query (measured: a 240 ms view-aligned pass timed as 4 ms).

    def _time_pass(self, kind: str) -> None:
        self._close_pass_timer()
        self._timed_kind = kind
        self._t0 = time.perf_counter()

    def _close_pass_timer(self) -> None:
        if self._timed_kind is not None:
            self.ctx.finish()
            ms = (time.perf_counter() - self._t0) * 1e3
            self._times[self._timed_kind] = self._times.get(self._timed_kind, 0.0) + ms
            self._timed_kind = None

    def pass_times(self) -> dict[str, float]:
        """Close the last pass timer; the frame's ms by pass kind (then start afresh)."""
        self._close_pass_timer()
        out, self._times = self._times, {}
        return out

    def _draw_slices(self, prog, start: int, stop: int) -> None:
        first, count = self.frame.stack.vertex_range(start, stop)
        if count:
            self._vao(prog).render(moderngl.TRIANGLES, vertices=count, first=first)
            self.counts.draw_calls += 1

    def _draw_fullscreen(self, prog) -> None:
        self._empty_vao(prog).render(moderngl.TRIANGLES, vertices=3)
        self.counts.draw_calls += 1

    # -- targets -----------------------------------------------------------------------------

    def _eye_fbo(self):
        f = self.frame
        return self.targets.eye(f.size, f.precision), (0, 0, *f.size)

    def _light_viewport(self):
        r = self.frame.light_size
        return (0, 0, r, r)

    def clear_eye(self) -> None:
        """Eye buffer to transparent black (C = 0, A = 0)."""
        fbo, _ = self._eye_fbo()
        fbo.clear(0.0, 0.0, 0.0, 0.0)

    def clear_light(self) -> None:
        """Light / attenuation buffer to full transmittance 1."""
        f = self.frame
        self.targets.attenuation(f.light_size, f.precision).clear(1.0, 1.0, 1.0, 1.0)

    # -- passes ------------------------------------------------------------------------------

    def eye_pass(self, start: int, stop: int, shadow: int = SHADOW_NONE, n: int = 1) -> None:
        """Draw slices ``start..stop-1`` into the eye buffer in one draw call.

        ``shadow`` selects where ``T`` comes from (none, the single buffer, or ``A`` and the
        group's ``n`` light buffers with ``start`` as the group's first slice).
        """
        f = self.frame
        fbo, viewport = self._eye_fbo()
        geometry = f.surfaces is not None
        if geometry:  # slices behind an opaque surface fail the depth test
            fbo = self.targets.eye_depth(f.size, f.precision)
        if shadow == SHADOW_SINGLE:
            self.targets.attenuation(f.light_size, f.precision)
        elif shadow == SHADOW_MULTI:
            self.targets.attenuation(f.light_size, f.precision)
            self.targets.light_mrt(n, f.light_size, f.precision)
        if f.composite == COMPOSITE_MIP:
            blend = "max"
        else:
            blend = "under" if f.stack.front_to_back else "over"
        self._bind(fbo, viewport, blend, "eye", depth=geometry)
        if shadow != SHADOW_NONE:
            self._bind_casters()
        prog = self.program(
            "slice.vert",
            "eye.frag",
            SHADOW=shadow,
            N_LIGHT=n if shadow == SHADOW_MULTI else 1,
            COMPOSITE=f.composite,
            SHADING=f.shading if f.composite == COMPOSITE_EA else 0,
            TINT=f.tinted,
            OCCLUDERS=self.occluders if shadow != SHADOW_NONE else 0,
        )
        self._uniforms(prog, u_mvp=self._common["u_eye_mvp"], u_group_first=start)
        self._draw_slices(prog, start, stop)

    def light_pass(self, start: int, stop: int) -> None:
        """Attenuate the single light buffer by slices ``start..stop-1`` (half-angle, §4)."""
        f = self.frame
        fbo = self.targets.attenuation(f.light_size, f.precision)
        self._bind(fbo, self._light_viewport(), "multiply", "light")
        prog = self.program("slice.vert", "light.frag", N_TARGETS=0)
        self._uniforms(prog, u_mvp=self._common["u_light_vp"])
        self._draw_slices(prog, start, stop)

    def light_mrt_pass(self, start: int, n: int) -> None:
        """Render the group's slices ``start..start+n-1`` into ``L_0..L_{n-1}`` at once (§5)."""
        f = self.frame
        stop = min(start + n, f.stack.count)
        fbo = self.targets.light_mrt(n, f.light_size, f.precision)
        # Only the group's region needs zeros: every later read of L_j (eye pass, attenuation
        # pass) stays inside it.
        region = self.light_region(start, stop)
        if f.blur_radius > 0:  # the blurred attenuation pass reads all of every L_j
            region = (0, 0, f.light_size, f.light_size)
        self._bind(fbo, self._light_viewport(), "add", "light-mrt")
        fbo.clear(0.0, 0.0, 0.0, 0.0, viewport=region)
        prog = self.program("slice.vert", "light.frag", N_TARGETS=n)
        self._uniforms(prog, u_mvp=self._common["u_light_vp"], u_group_first=start)
        self._draw_slices(prog, start, stop)

    def blur_pass(self) -> None:
        """Translucency for half-angle: the light buffer carried to the next slice is blurred
        (into the second buffer, which then becomes the current one)."""
        f = self.frame
        fbo = self.targets.attenuation_back(f.light_size, f.precision)
        self._bind(fbo, self._light_viewport(), None, "blur")
        prog = self.program("fullscreen.vert", "blur.frag", N_LIGHT=0)
        self._uniforms(prog, u_radius=float(f.blur_radius))
        self._draw_fullscreen(prog)
        self.targets.swap_attenuation()

    def attenuation_pass(self, start: int, n: int) -> None:
        """``A <- A * prod_j (1 - L_j)`` for the group starting at ``start``: one full-screen
        pass in light space (§5), scissored to the group's region (outside it all L_j = 0)."""
        f = self.frame
        self.targets.light_mrt(n, f.light_size, f.precision)
        if f.blur_radius > 0:
            # translucency: A' = blur(A) * prod (1 - L_j) into the second buffer; n slices of
            # spread at once, a disk of radius r sqrt(n) (variances add)
            fbo = self.targets.attenuation_back(f.light_size, f.precision)
            self._bind(fbo, self._light_viewport(), None, "attenuation")
            prog = self.program("fullscreen.vert", "blur.frag", N_LIGHT=n)
            self._uniforms(prog, u_radius=float(f.blur_radius * (stop_n(start, n, f) ** 0.5)))
            self._draw_fullscreen(prog)
            self.targets.swap_attenuation()
            return
        fbo = self.targets.attenuation(f.light_size, f.precision)
        self._bind(fbo, self._light_viewport(), "multiply", "attenuation")
        fbo.scissor = self.light_region(start, min(start + n, f.stack.count))
        self._draw_fullscreen(self.program("fullscreen.vert", "attenuate.frag", N_LIGHT=n))
        fbo.scissor = None

    # -- fused MSPP (§7) --------------------------------------------------------------------

    def _group_uniforms(self, start: int, stop: int) -> dict:
        st = self.frame.stack
        step = float(st.distances[1] - st.distances[0]) if st.count > 1 else 0.0
        return {"u_d_first": float(st.distances[start]), "u_d_step": step, "u_count": stop - start}

    def fused_light_pass(self, start: int, stop: int, cover: tuple[int, int]) -> None:
        """Walk each covered light texel's ray through slices ``start..stop-1``: write ``T_j``
        into layer ``j`` of the light layers and fold the group into ``A`` in place (image
        stores, one fragment per texel; outside the cover the group attenuates nothing)."""
        f = self.frame
        blur = f.blur_radius > 0
        self.targets.light_layers(stop - start, f.light_size, f.precision, blur=blur)
        if f.surfaces is not None and f.surface_shadows:
            self.targets.clear_light_layers(-1.0)  # what the pass does not write (surfaces)
        fbo = self.targets.raster((f.light_size, f.light_size), role="light")
        self._bind(fbo, self._light_viewport(), None, "fused-light")
        fmt = "r32f" if f.precision == "float32" else "r16f"
        vert = "fullscreen.vert" if blur else "hull.vert"  # a blur changes every texel
        prog = self.program(
            vert,
            "fused_light.frag",
            A_FORMAT=fmt,
            ESS=int(f.skip_empty),
            BLUR=int(blur),
        )
        radius = f.blur_radius * (stop - start) ** 0.5
        self._uniforms(prog, u_radius=float(radius), **self._group_uniforms(start, stop))
        first, count = cover
        if blur:
            self._draw_fullscreen(prog)
        elif count:
            self._aux_vao(prog).render(moderngl.TRIANGLES, vertices=count, first=first)
            self.counts.draw_calls += 1
        self.ctx.memory_barrier()
        if blur:
            self.targets.swap_attenuation()

    def fused_eye_pass(self, start: int, stop: int, cover: tuple[int, int], shadow: bool) -> None:
        """Walk each covered pixel's ray through slices ``start..stop-1``, composite in
        registers and fold the slab into the eye buffer once (image load/store)."""
        f = self.frame
        if shadow:
            self.targets.light_layers(stop - start, f.light_size, f.precision)
            self._bind_casters()
        geometry = f.surfaces is not None
        if geometry:
            self.targets.surfaces(f.size, f.precision)
        self.targets.eye(f.size, f.precision)
        self.targets.bind_eye_image()
        fbo = self.targets.raster(f.size)
        self._bind(fbo, (0, 0, *f.size), None, "fused-eye")
        fmt = "rgba32f" if f.precision == "float32" else "rgba16f"
        ftb = f.stack.front_to_back
        prog = self.program(
            "hull.vert",
            "fused_eye.frag",
            SHADOW=int(shadow),
            FTB=int(ftb),
            ERT=int(ftb and f.early_termination < 1.0),
            EYE_FORMAT=fmt,
            ESS=int(f.skip_empty),
            SHADING=f.shading,
            TINT=f.tinted,
            GEOMETRY=int(geometry),
            OCCLUDERS=self.occluders if shadow else 0,
        )
        self._uniforms(prog, **self._group_uniforms(start, stop))
        first, count = cover
        if count:
            self._aux_vao(prog).render(moderngl.TRIANGLES, vertices=count, first=first)
            self.counts.draw_calls += 1
        self.ctx.memory_barrier()

    def _aux_vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        key = (id(prog), "aux", self.targets.vbo_generation)
        vao = self._vaos.get(key)
        if vao is None:
            for old in [k for k in self._vaos if k[:2] == (id(prog), "aux")]:
                self._vaos.pop(old).release()
            vao = self.ctx.vertex_array(prog, [(self.targets.aux_vbo, "2f", "in_ndc")])
            self._vaos[key] = vao
        return vao

    # -- opaque surfaces ------------------------------------------------------------------------

    def _bind_casters(self) -> None:
        if self.occluders and self.frame.caster_vp is not None:
            self.targets.caster_map(self.frame.light_size)

    def surface_setup(self) -> None:
        """The frame's opaque surfaces before the method's passes: the caster map (shadows on,
        meshes present), the geometry buffer, and the per-pixel transmittance cleared to 1.
        Nothing without surfaces."""
        f = self.frame
        s = f.surfaces
        if s is None:
            return
        self.targets.upload_surfaces(s)
        if self.occluders and s.caster_count and f.caster_vp is not None:
            fbo = self.targets.caster_map(f.light_size)
            fbo.clear(1e30, 1e30, 1e30, 1e30, depth=1.0)
            self._bind(fbo, self._light_viewport(), None, "caster", depth=True)
            prog = self.program("surface.vert", "caster.frag")
            self._uniforms(prog, u_mvp=_mat(f.caster_vp))
            self._surface_vao(prog).render(moderngl.TRIANGLES, vertices=s.caster_count)
            self.counts.draw_calls += 1
        fbo = self.targets.surfaces(f.size, f.precision)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self._bind(fbo, (0, 0, *f.size), None, "geometry", depth=True)
        self._bind_casters()
        prog = self.program("surface.vert", "geometry.frag", OCCLUDERS=self.occluders)
        self._uniforms(prog, u_mvp=self._common["u_eye_mvp"])
        self._surface_vao(prog).render(moderngl.TRIANGLES, vertices=len(s.records))
        self.counts.draw_calls += 1
        self.targets.surface_t(f.size, f.precision).clear(1.0, 1.0, 1.0, 1.0)

    def plan_surfaces(self, groups) -> None:
        """The screen-space covers of the surface passes of ``groups`` (``(start, stop)``
        pairs in processing order): group ``g`` serves surface points whose offset along
        ``h`` lies in ``(d[start], d[stop]]`` (open below for the first group, above for the
        last). Nothing without surfaces or shadows."""
        f = self.frame
        if f.surfaces is None or not f.surface_shadows:
            return
        d = f.stack.distances
        count = f.stack.count
        bands = [
            (-np.inf if a == 0 else float(d[a]), np.inf if b >= count else float(d[b]))
            for a, b in groups
        ]
        margin = 2.0 / min(f.size)
        verts, ranges = band_covers(
            f.stack.normal, f.surfaces.lo, f.surfaces.hi, bands, f.eye_vp, margin
        )
        self.targets.upload_covers(verts)
        self._covers = {a: r for (a, _), r in zip(groups, ranges, strict=True)}

    def surface_pass(self, start: int, stop: int, mode: int, n: int = 1) -> None:
        """Store the volume's transmittance at the surface pixels the group ``start..stop-1``
        serves (:meth:`plan_surfaces`), read as its volume samples read it: ``mode``
        SURFACE_SINGLE (half-angle, after the slice's light pass), SURFACE_MULTI (MSPP, before
        the attenuation pass, ``n`` light buffers) or SURFACE_FUSED (after the fused light
        pass). Nothing without surfaces or shadows."""
        f = self.frame
        cover = self._covers.get(start)
        if f.surfaces is None or not f.surface_shadows or cover is None or cover[1] == 0:
            return
        if mode == SURFACE_SINGLE:
            self.targets.attenuation(f.light_size, f.precision)
            n_light = 1
        elif mode == SURFACE_MULTI:
            self.targets.attenuation(f.light_size, f.precision)
            self.targets.light_mrt(n, f.light_size, f.precision)
            n_light = n
        else:
            n_light = 1
            self.targets.light_layers(stop - start, f.light_size, f.precision)
            self.targets.attenuation(f.light_size, f.precision)
        self.targets.surfaces(f.size, f.precision)
        fbo = self.targets.surface_t(f.size, f.precision)
        self._bind(fbo, (0, 0, *f.size), None, "surface")
        prog = self.program("hull.vert", "surface_shadow.frag", MODE=mode, N_LIGHT=n_light)
        d = f.stack.distances
        planes = np.zeros(prog["u_planes"].array_length, dtype=np.float32)
        planes[: stop - start] = d[start:stop]
        self._uniforms(
            prog,
            u_d_lo=float(d[start]),
            u_d_hi=float(d[stop]) if stop < f.stack.count else 0.0,
            u_lo_open=int(start == 0),
            u_hi_open=int(stop >= f.stack.count),
            u_planes=planes.tobytes(),
            u_count=stop - start,
        )
        self._cover_vao(prog).render(moderngl.TRIANGLES, vertices=cover[1], first=cover[0])
        self.counts.draw_calls += 1

    def resolve(self) -> moderngl.Framebuffer:
        """Composite the eye buffer over the background into the sRGB 8-bit target."""
        f = self.frame
        self.targets.eye(f.size, f.precision)
        geometry = f.surfaces is not None
        if geometry:
            self.targets.surfaces(f.size, f.precision)
            self.targets.surface_t(f.size, f.precision)
        fbo = self.targets.resolve(f.size)
        self._bind(fbo, (0, 0, *f.size), None, "resolve")
        prog = self.program(
            "fullscreen.vert", "resolve.frag", COMPOSITE=f.composite, GEOMETRY=int(geometry)
        )
        self._uniforms(prog)
        self._draw_fullscreen(prog)
        return fbo

    def release(self) -> None:
        """Free programs and vertex arrays."""
        for vao in (*self._vaos.values(), *self._empty_vaos.values()):
            vao.release()
        for prog in self._programs.values():
            prog.release()
        self._vaos, self._empty_vaos, self._programs = {}, {}, {}
