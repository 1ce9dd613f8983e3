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

from ..gpu.passes import SHADOW_MULTI, SHADOW_NONE, SURFACE_MULTI, Passes
from ..scene import MAX_SLICES_PER_PASS
from .base import HalfAngleSlicing


class MSPP(HalfAngleSlicing):
    name = "mspp"
    description = "multi-slice per pass: 3 passes per n slices with n light targets (§5)"
    multi_slice = True
    comparable = True
    equals_half_angle = True
    example_slices_per_pass = 4

    def max_slices_per_pass(self, max_targets: int, shadows: bool = True) -> int:
        # With shadows the light pass writes one colour attachment per slice of the group.
        return max_targets if shadows else MAX_SLICES_PER_PASS

    def light_targets(self, shadows: bool, n: int) -> int:
        return n + 1 if shadows else 0  # L_0..L_{n-1} and the attenuation buffer A

    def run(self, p: Passes, shadows: bool, n: int) -> None:
        count = p.frame.stack.count
        groups = [(start, min(start + n, count)) for start in range(0, count, n)]
        if shadows:
            p.clear_light()
            p.plan_surfaces(groups)
        for start, stop in groups:
            if shadows:
                p.light_mrt_pass(start, n)
                p.eye_pass(start, stop, SHADOW_MULTI, n)
                p.surface_pass(start, stop, SURFACE_MULTI, n)  # reads A and L_j, as the eye
                p.attenuation_pass(start, n)
            else:
                p.eye_pass(start, stop, SHADOW_NONE)
