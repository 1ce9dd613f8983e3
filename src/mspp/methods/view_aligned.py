"""View-aligned slicing without shadows (ALGORITHMS.md §3), and its maximum intensity variant.

All slices go in one draw call, back-to-front with "over" blending; with the light volume
(:mod:`mspp.lightvolume`) each sample reads its shadow from it.
"""

from __future__ import annotations

from ..frame import Composite
from ..geometry import view_aligned_stack
from ..plan import PlanBuilder
from .base import Method
from .common import slice_eye_pass, unshadowed


class ViewAligned(Method):
    name = "view-aligned"
    description = "view-aligned slicing, one draw call, no shadows (§3)"

    def slices(
        self,
        wv,
        wl,
        extents,
        count,
        bounds=None,
        light_position=None,
        planes=None,
        rasters=(),
        box=None,
        slab=0.0,
        cut=False,
    ):
        return view_aligned_stack(wv, extents, count, box, bounds, slab, rasters, cut)

    def steps(self, stack, wv, wl):
        return stack.spacing, stack.spacing

    def group_size(self, slices_per_pass: int, count: int) -> int:
        return max(count, 1)  # one group: every slice in one draw call

    def emit(self, b: PlanBuilder) -> None:
        b.add(slice_eye_pass(b, unshadowed(b.frame)), 0, b.frame.stack.count)


class MaximumIntensity(ViewAligned):
    name = "mip"
    description = "maximum intensity projection over view-aligned slices"
    composite = Composite.MIP
