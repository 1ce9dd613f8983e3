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
"""

from __future__ import annotations

import numpy as np

from ..geometry import slab_hulls
from ..gpu.passes import SURFACE_FUSED, Passes
from ..scene import MAX_SLICES_PER_PASS
from .base import HalfAngleSlicing


class MSPPFused(HalfAngleSlicing):
    name = "mspp-fused"
    description = "fused MSPP: 2 passes per n slices, rays through the group's planes (§7)"
    multi_slice = True
    uses_occupancy = True
    comparable = True
    equals_half_angle = True
    example_slices_per_pass = 16

    def max_slices_per_pass(self, max_targets: int, shadows: bool = True) -> int:
        # T_j are layers of one texture array: nothing bounds n but the loop length
        return MAX_SLICES_PER_PASS

    def light_targets(self, shadows: bool, n: int) -> int:
        # the layers T_0..T_{n-1} and the attenuation buffer A
        return n + 1 if shadows else 0

    def run(self, p: Passes, shadows: bool, n: int) -> None:
        f = p.frame
        count = f.stack.count
        groups = [(s, min(s + n, count)) for s in range(0, count, n)]
        eye_verts, eye_covers = slab_hulls(f.stack, groups, f.extent, f.eye_vp)
        # Light covers grow by 2.5 texels: the eye pass's bilinear reads of T_j reach one texel
        # beyond the slices' own footprint, and those texels must hold this group's values.
        light_verts, light_covers = slab_hulls(
            f.stack, groups, f.extent, f.light_vp, margin=5.0 / f.light_size
        )
        offset = len(eye_verts)
        light_covers = [(a + offset, c) for a, c in light_covers]
        p.targets.upload_aux(np.concatenate([eye_verts, light_verts]))
        if shadows:
            p.clear_light()
            p.plan_surfaces(groups)
        for (start, stop), eye, light in zip(groups, eye_covers, light_covers, strict=True):
            if shadows:
                p.fused_light_pass(start, stop, light)
                p.surface_pass(start, stop, SURFACE_FUSED)
            p.fused_eye_pass(start, stop, eye, shadows)
