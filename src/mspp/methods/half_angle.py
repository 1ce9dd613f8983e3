"""Half-angle slicing (Kniss), the baseline for volume shadows (ALGORITHMS.md §4).

Per slice: an eye pass that reads the light buffer T, then a light pass that attenuates T by the
slice: 2 render-target switches per slice (and, with opaque surfaces, a surface pass that stores
T for the surface points between this slice and the next). Without shadows it keeps one draw per
slice (the paper's Table 1 case B).
"""

from __future__ import annotations

from ..gpu.passes import SHADOW_NONE, SHADOW_SINGLE, SURFACE_SINGLE, Passes
from .base import HalfAngleSlicing


class HalfAngle(HalfAngleSlicing):
    name = "half-angle"
    description = "half-angle slicing: eye and light pass per slice (§4)"

    def run(self, p: Passes, shadows: bool, n: int) -> None:
        count = p.frame.stack.count
        if shadows:
            p.clear_light()
            p.plan_surfaces([(k, k + 1) for k in range(count)])
        for k in range(count):
            p.eye_pass(k, k + 1, SHADOW_SINGLE if shadows else SHADOW_NONE)
            if shadows:
                if p.frame.blur_radius > 0:  # translucency: T' = blur(T), then the slice
                    p.blur_pass()
                p.light_pass(k, k + 1)
                p.surface_pass(k, k + 1, SURFACE_SINGLE)  # opaque surfaces behind slice k
