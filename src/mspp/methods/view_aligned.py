"""View-aligned slicing without shadows (ALGORITHMS.md §3), and its maximum intensity variant.

All slices go in one draw call, back-to-front with "over" blending.
"""

from __future__ import annotations

from ..geometry import view_aligned_stack
from ..gpu.passes import COMPOSITE_MIP, Passes
from .base import Method


class ViewAligned(Method):
    name = "view-aligned"
    description = "view-aligned slicing, one draw call, no shadows (§3)"

    def slices(self, wv, wl, extents, count, bounds=None, light_position=None):
        return view_aligned_stack(wv, extents, count)

    def steps(self, stack, wv, wl):
        return stack.spacing, stack.spacing

    def run(self, p: Passes, shadows: bool, n: int) -> None:
        p.eye_pass(0, p.frame.stack.count)


class MaximumIntensity(ViewAligned):
    name = "mip"
    description = "maximum intensity projection over view-aligned slices"
    composite = COMPOSITE_MIP
