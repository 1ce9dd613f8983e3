"""Fused MSPP (ALGORITHMS.md §7, beyond the paper): 2 passes per group of ``n`` slices with one
fragment per pixel per pass.

Light pass: one light-space pass in which each texel walks its light ray through the group's
planes and writes the transmittance before each slice (``T_0..T_{n-1}``, one layer of a
texture array per slice, by image stores, so ``n`` is not bound by the colour attachments: up
to 64) and folds the group into the attenuation ``A`` in place.
Eye pass: one pass over the screen-space cover of the group's slab in which each pixel walks its
eye ray through the same planes, composites the samples in registers (reading ``T_j`` at each
sample's light coordinate) and folds the slab into the eye buffer once. Same samples as §4.
With opaque surfaces the eye walk stops at their depth, and a surface pass after each light pass
stores the group's transmittance at the surfaces it serves.

Inside the loops: early ray termination (front-to-back only: stop once the eye opacity reaches
the threshold) and empty-space skipping (a coarse block grid of the volume against the transfer
function), each switchable in :class:`~mspp.scene.RenderSettings`.

Both passes write images, not colour attachments: they draw into a dummy 8-bit renderbuffer
target (llvmpipe overwrites image stores into a texture that is also the bound attachment).
"""

from __future__ import annotations

import numpy as np

from ..frame import Binding, ImageBinding, Occluders, Shadow, Space, SurfaceRead
from ..geometry import slab_hulls_seen
from ..gpu.specs import TextureSpec
from ..lightvolume import ROLE as LIGHT_VOLUME
from ..plan import Pass, PlanBuilder, Program
from ..scene import MAX_SLICES_PER_PASS
from .base import HalfAngleSlicing
from .common import (
    COVER_ATTRIBUTES,
    AttenuationPair,
    cover_columns,
    cover_records,
    surface_covers,
    surface_pass,
)


class MSPPFused(HalfAngleSlicing):
    name = "mspp-fused"
    description = "fused MSPP: 2 passes per n slices, rays through the group's planes (§7)"
    multi_slice = True
    uses_occupancy = True
    comparable = True
    equals_half_angle = True
    default_slices_per_pass = 16

    def max_slices_per_pass(self, max_targets: int, shadows: bool = True) -> int:
        # T_j are layers of one texture array: nothing bounds n but the loop length
        return MAX_SLICES_PER_PASS

    gpu_covers = True  # its covers can be made on the GPU (slab.geom)

    def polygon_planes(self, groups: np.ndarray) -> np.ndarray:
        # no slice polygons are drawn: the slabs' covers need each group's first and last
        return np.concatenate([groups[:, 0], groups[:, 1] - 1])

    def emit(self, b: PlanBuilder) -> None:
        f = b.frame
        groups = f.groups.tolist()
        g = np.arange(len(groups))
        if f.stack.cut:
            # the covers made in slab.geom from the group's planes, once per group (no polygons
            # were cut): one triangle of group.vert each
            drawn = "fullscreen"
            eye_vert = ("group.vert", None, ("slab.geom", {"SPACE": Space.EYE, "MARGIN_TEXELS": 0}))
            light_vert = (
                "group.vert",
                None,
                ("slab.geom", {"SPACE": Space.LIGHT, "MARGIN_TEXELS": 2.5}),
            )
            eye_first = light_first = 3 * g
            eye_count = light_count = np.full(len(g), 3, dtype=np.int64)
        else:
            drawn = "covers"
            eye_vert = light_vert = ("hull.vert", None, None)
            # Light covers grow by 2.5 texels: the eye pass's bilinear reads of T_j reach one
            # texel beyond the slices' own footprint, and those texels must hold this group's
            # values.
            views = [(f.eye_vp, 0.0), (f.light_vp, 5.0 / f.light_size)]
            (eye_verts, eye_covers), (light_verts, light_covers) = slab_hulls_seen(
                f.stack, groups, f.extent, views
            )
            offset = len(eye_verts)
            light_covers = [(a + offset, c) for a, c in light_covers]
            records = np.concatenate(
                [cover_records(eye_verts, eye_covers), cover_records(light_verts, light_covers)]
            )
            b.vertex_data("covers", records, COVER_ATTRIBUTES)
            eye_first, eye_count = cover_columns(eye_covers, len(g))
            light_first, light_count = cover_columns(light_covers, len(g))
        b.texture("raster.eye", TextureSpec("renderbuffer", f.size, 1, "f1"))
        b.framebuffer("raster.eye", ["raster.eye"])
        image_fmt = "32f" if f.precision == "float32" else "16f"
        eye_images = ((ImageBinding.EYE, "eye", "rw"),)
        eye_textures = []
        lit = f.shadows or f.light_volume
        if f.shadows:
            eye_textures.append((Binding.LAYERS, "light.layers"))
        elif f.light_volume:
            eye_textures.append((Binding.LIGHT_VOLUME, LIGHT_VOLUME))
        if lit and f.occluders & Occluders.MESHES:
            eye_textures.append((Binding.CASTER, "caster"))
        geometry = f.surfaces is not None
        if geometry:
            eye_textures.append((Binding.DEPTH, "surfaces.depth"))
        ftb = f.stack.front_to_back
        eye_prog = Program.of(
            eye_vert[0],
            "fused_eye.frag",
            eye_vert[1],
            eye_vert[2],
            SHADOW=int(Shadow.VOLUME) if f.light_volume else int(f.shadows),
            LV_POINT=int(f.light_volume and f.point_light),
            LV_AT_PLANE=1,  # half-angle slicing: on the sample's plane (light_volume_sample)
            FTB=int(ftb),
            ERT=int(ftb and f.early_termination < 1.0),
            EYE_FORMAT=f"rgba{image_fmt}",
            ESS=int(f.skip_empty),
            SHADING=f.shading,
            TINT=f.tinted,
            GEOMETRY=int(geometry),
            OCCLUDERS=f.occluders if lit else 0,
            **f.sampling_defines(),
        )
        eye = b.template(
            Pass(
                "fused-eye",
                "raster.eye",
                eye_prog,
                drawn,
                textures=tuple(eye_textures),
                images=eye_images,
                barrier=True,
            )
        )
        rows = b.groups(f.groups[:, 0], f.groups[:, 1])
        if not f.shadows:
            rows.column(eye, eye_first, eye_count).emit()
            return
        pair = AttenuationPair(b)  # cleared to full transmittance
        roles = pair.roles
        current = g % 2 if f.blur else np.zeros_like(g)  # the pair swaps after each light pass
        layers = int((f.groups[:, 1] - f.groups[:, 0]).max())
        size = (f.light_size, f.light_size)
        b.texture(
            "light.layers",
            TextureSpec("array", size, 1, f.float_format, layers=layers, linear=True),
        )
        b.texture("raster.light", TextureSpec("renderbuffer", size, 1, "f1"))
        b.framebuffer("raster.light", ["raster.light"])
        covers = surface_covers(b)
        if covers is not None:  # what the light pass does not write: -1 (surface_shadow.frag)
            b.framebuffer("light.layers", ["light.layers"])
            rows.column(b.template(Pass("clear", "light.layers", clear=(-1.0, -1.0, -1.0, -1.0))))
        # a blur changes every texel: the light pass covers the whole buffer then
        vert = ("fullscreen.vert", None, None) if f.blur else light_vert
        prog = Program.of(
            vert[0],
            "fused_light.frag",
            vert[1],
            vert[2],
            A_FORMAT=f"r{image_fmt}",
            ESS=int(f.skip_empty),
            BLUR=int(f.blur),
            **f.sampling_defines(),
            VOLUME_OUT=0,
        )
        light = []
        for i, role in enumerate(roles):
            written = roles[1 - i] if f.blur else role
            light.append(
                Pass(
                    "fused-light",
                    "raster.light",
                    prog,
                    "fullscreen" if f.blur else drawn,
                    textures=((Binding.T, role),) if f.blur else (),
                    images=(
                        (ImageBinding.LAYERS, "light.layers", "w"),
                        (ImageBinding.A, written, "rw"),
                    ),
                    barrier=True,
                )
            )
        light = [b.template(p) for p in light]
        if f.blur:
            rows.column(np.take(light, current), first=3 * g, count=3)
        else:
            rows.column(light[0], light_first, light_count)
        after = 1 - current if f.blur else current
        if covers is not None:
            first, count = cover_columns(covers, len(g))
            surface = [surface_pass(b, SurfaceRead.FUSED, r) for r in roles]
            rows.column(np.take(surface, after), first, count, keep=count > 0)
        rows.column(eye, eye_first, eye_count)
        rows.emit()
        b.light_result = roles[len(g) % 2] if f.blur else roles[0]
