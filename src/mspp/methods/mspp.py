"""MSPP: multi-slice per pass (Luo, Lin, Zhang 2021; ALGORITHMS.md §5).

Slices are taken in consecutive groups of ``n``. Per group: one MRT light pass writes each
slice's light-step opacity into its own target ``L_i``; one eye pass draws the ``n`` slices,
slice ``i`` lit by ``A * prod_{j<i} (1 - L_j)``; one attenuation pass folds the group into ``A``.
3 passes per ``n`` slices instead of half-angle's ``2n``, the same samples and arithmetic (with
opaque surfaces a fourth, the surface pass, stores the group's transmittance at the surfaces
between its first plane and the next group's).

Without shadows there are no light buffers: a group is one eye pass that draws its ``n`` slices
in one draw call into the eye buffer, so ``n`` is not bound by the colour attachments there (the
paper's Table 1 runs MSPP with 16 slices per pass unshadowed); it is capped at
:data:`~mspp.scene.MAX_SLICES_PER_PASS` instead.
"""

from __future__ import annotations

import numpy as np

from ..frame import Binding, Shadow, Space, SurfaceRead
from ..plan import Pass, PlanBuilder, Program
from ..scene import MAX_SLICES_PER_PASS
from .base import HalfAngleSlicing
from .common import (
    COVER_ATTRIBUTES,
    AttenuationPair,
    cover_columns,
    light_buffers,
    light_regions,
    rect_records,
    slice_eye_pass,
    unshadowed,
    surface_covers,
    surface_pass,
)


class MSPP(HalfAngleSlicing):
    name = "mspp"
    description = "multi-slice per pass: 3 passes per n slices with n light targets (§5)"
    multi_slice = True
    comparable = True
    equals_half_angle = True
    default_slices_per_pass = 4

    def max_slices_per_pass(self, max_targets: int, shadows: bool = True) -> int:
        # With shadows the light pass writes one colour attachment per slice of the group.
        return max_targets if shadows else MAX_SLICES_PER_PASS

    def emit(self, b: PlanBuilder) -> None:
        f = b.frame
        n, g = f.n, np.arange(len(f.groups))
        rows = b.groups(f.groups[:, 0], f.groups[:, 1])
        if not f.shadows:  # or the light volume's shadows: eye passes only
            rows.column(slice_eye_pass(b, unshadowed(f))).emit()
            return
        pair = AttenuationPair(b)  # cleared to full transmittance
        roles = pair.roles
        current = g % 2 if f.blur else np.zeros_like(g)  # the pair swaps after each group
        lights = light_buffers(b, n)
        lj = tuple((Binding.L0 + j, role) for j, role in enumerate(lights))
        # The light buffers are cleared whole before each group: a full clear is the fast path
        # (lazy per tile on llvmpipe, a fast clear on GPUs), a scissored one a quad draw
        # (measured on llvmpipe: 27 us at 8x8, 300 us at 512x512, against 1 us).
        prog = Program.of(
            "slice.vert",
            "light.frag",
            {"SPACE": Space.LIGHT, "CUT": int(f.stack.cut)},
            N_TARGETS=n,
            CLIP=int(f.stack.margin > 0),
            **f.sampling_defines(),
        )
        mrt = Pass("light-mrt", "light.mrt", prog, "slices", "add", clear=(0.0, 0.0, 0.0, 0.0))
        rows.column(b.template(mrt))
        rows.column(np.take([slice_eye_pass(b, Shadow.MULTI, r, n) for r in roles], current))
        covers = surface_covers(b)
        if covers is not None:  # reads A and L_j, as the eye pass
            first, count = cover_columns(covers, len(g))
            surface = [surface_pass(b, SurfaceRead.MULTI, r, n) for r in roles]
            rows.column(np.take(surface, current), first, count, keep=count > 0)
        if f.blur:
            # translucency: A' = blur(A) * prod (1 - L_j) into the other buffer; n slices of
            # spread at once, a disk of radius r sqrt(n) (variances add)
            prog = Program.of("fullscreen.vert", "blur.frag", N_LIGHT=n)
            att = [
                b.template(
                    Pass(
                        "attenuation",
                        roles[1 - i],
                        prog,
                        "fullscreen",
                        textures=((Binding.T, r), *lj),
                    )
                )
                for i, r in enumerate(roles)
            ]
            rows.column(np.take(att, current), first=3 * g, count=3)
        elif not f.bricked:
            # A <- A * prod (1 - L_j) over a light-buffer rectangle holding what the group's
            # slices cover (outside it every L_j is 0), drawn as that rectangle: no scissor
            # state to change; rect.vert makes it from the group's planes, vertices 6g..6g+5
            prog = Program.of("rect.vert", "attenuate.frag", N_LIGHT=n)
            att = Pass("attenuation", roles[0], prog, "fullscreen", "multiply", textures=lj)
            rows.column(b.template(att), first=6 * g, count=6)
        else:
            # bricked: the rectangles of the pieces drawn, from their vertices on the CPU (a
            # sort-last rank's are widened to the union of the ranks', mpi._global_rects)
            records, first, count = rect_records(light_regions(f), f.light_size)
            b.vertex_data("rects", records, COVER_ATTRIBUTES)
            prog = Program.of("hull.vert", "attenuate.frag", N_LIGHT=n)
            att = Pass("attenuation", roles[0], prog, "rects", "multiply", textures=lj)
            rows.column(b.template(att), first, count)
        rows.emit()
        b.light_result = roles[len(g) % 2] if f.blur else roles[0]
