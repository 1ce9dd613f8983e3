"""Half-angle slicing (Kniss), the baseline for volume shadows (ALGORITHMS.md §4).

Per slice: an eye pass that reads the light buffer T, then a light pass that attenuates T by the
slice: 2 render-target switches per slice (and, with opaque surfaces, a surface pass that stores
T for the surface points between this slice and the next; with translucency a blur pass before
the light pass). Without shadows it keeps one draw per slice (the paper's Table 1 case B).
"""

from __future__ import annotations

import numpy as np

from ..frame import Binding, Shadow, Space, SurfaceRead
from ..plan import Pass, PlanBuilder, Program
from .base import HalfAngleSlicing
from .common import (
    AttenuationPair,
    cover_columns,
    slice_eye_pass,
    surface_covers,
    surface_pass,
    unshadowed,
)


class HalfAngle(HalfAngleSlicing):
    name = "half-angle"
    description = "half-angle slicing: eye and light pass per slice (§4)"

    def emit(self, b: PlanBuilder) -> None:
        f = b.frame
        k = np.arange(f.stack.count)
        rows = b.groups(k, k + 1)
        if not f.shadows:  # or the light volume's shadows: eye passes only
            rows.column(slice_eye_pass(b, unshadowed(f))).emit()
            return
        pair = AttenuationPair(b)  # cleared to full transmittance
        roles = pair.roles
        # which of the pair is current at slice k's eye pass, and after its blur
        before = k % 2 if f.blur else np.zeros_like(k)
        after = 1 - before if f.blur else before
        rows.column(np.take([slice_eye_pass(b, Shadow.SINGLE, r) for r in roles], before))
        if f.blur:  # translucency: T' = blur(T) into the other buffer, then the slice
            prog = Program.of("fullscreen.vert", "blur.frag", N_LIGHT=0)
            blur = [
                b.template(
                    Pass("blur", roles[1 - i], prog, "fullscreen", textures=((Binding.T, r),))
                )
                for i, r in enumerate(roles)
            ]
            rows.column(np.take(blur, before), first=3 * k, count=3)
        prog = Program.of(
            "slice.vert",
            "light.frag",
            {"SPACE": Space.LIGHT, "CUT": int(f.stack.cut)},
            N_TARGETS=0,
            CLIP=int(f.stack.margin > 0),
            **f.sampling_defines(),
        )
        light = [b.template(Pass("light", r, prog, "slices", "multiply")) for r in roles]
        rows.column(np.take(light, after))
        covers = surface_covers(b)
        if covers is not None:  # opaque surfaces behind slice k
            first, count = cover_columns(covers, len(k))
            surface = [surface_pass(b, SurfaceRead.SINGLE, r) for r in roles]
            rows.column(np.take(surface, after), first, count, keep=count > 0)
        rows.emit()
        b.light_result = roles[int(after[-1])] if len(k) else roles[0]
