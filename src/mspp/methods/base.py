"""What a rendering method is: how it slices the box, how it groups the slices, and which
passes it emits into a frame plan (:class:`~mspp.plan.PlanBuilder`)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..frame import Composite
from ..geometry import SliceStack, half_angle_direction, half_angle_stack, point_light_direction
from ..plan import PlanBuilder


class Method:
    """A rendering method: an entry of :data:`mspp.methods.METHODS`.

    Subclasses set the class attributes and implement :meth:`slices` and :meth:`emit`; the
    frame around them (eye buffer, surfaces, resolve) and its execution are shared.
    """

    name: str = ""
    description: str = ""
    casts_shadows: bool = False  # whether ``shadows=True`` means anything
    multi_slice: bool = False  # whether ``slices_per_pass`` means anything
    composite: int = Composite.EA
    uses_occupancy: bool = False  # reads the empty-space block grid
    comparable: bool = False  # offered by ``mspp compare`` (set against half-angle, n = 2..6)
    equals_half_angle: bool = False  # with hard shadows, its image equals half-angle's
    # the n a frame uses when slices_per_pass is "auto" (the fastest on llvmpipe), and the
    # examples and tests; capped by what the GPU takes (default_n)
    default_slices_per_pass: int = 1
    # the polygons of polygon_planes are only for covers the method can make in the vertex
    # shader too: plan_frame(gpu_cut=True) then cuts none (fused MSPP, slab.geom)
    gpu_covers: bool = False

    def max_slices_per_pass(self, max_targets: int, shadows: bool = True) -> int:
        """Largest ``n`` this method can draw per pass.

        Parameters
        ----------
        max_targets : int
            The GPU's colour attachments (bounds passes that write one target per slice).
        shadows : bool
            Whether the frame is shadowed; a method may allow more without shadows.
        """
        return 1

    def default_n(self, max_targets: int, shadows: bool = True) -> int:
        """The ``n`` of ``slices_per_pass="auto"``: :attr:`default_slices_per_pass`, within
        what this GPU takes."""
        return min(self.default_slices_per_pass, self.max_slices_per_pass(max_targets, shadows))

    def check(self, slices_per_pass: int, max_targets: int, shadows: bool = True) -> None:
        """Raise :class:`InputError` if ``slices_per_pass`` is out of range for this method."""
        if not self.multi_slice:
            return
        hi = self.max_slices_per_pass(max_targets, shadows)
        if not 1 <= slices_per_pass <= hi:
            where = "on this GPU" if shadows and self.casts_shadows else "without shadows"
            raise InputError(
                f"{self.name} takes 1..{hi} slices per pass {where}, got {slices_per_pass}"
            )

    def slices(
        self,
        wv: np.ndarray,
        wl: np.ndarray,
        extents: np.ndarray,
        count: int,
        bounds=None,
        light_position: np.ndarray | None = None,
        planes: np.ndarray | None = None,
        rasters=(),
        box=None,
        slab=0.0,
        cut=False,
    ) -> SliceStack:
        """The slice stack of one frame, in drawing order (``bounds``: the sub-box that
        polygons are cut from: what the crop and the clip planes keep, and for methods that
        skip empty space what is occupied; ``light_position``: a point light's position, whose
        rays replace ``wl`` in ordering the slices; ``planes``: the planes that need polygons,
        :meth:`polygon_planes`; ``rasters``: the ``(clip matrix, size)`` of each rasterisation
        the polygons go through, for methods whose samples must not depend on its rounding,
        :func:`~mspp.geometry.raster_margin`; ``box``: the sub-box the planes span, the
        crop; ``slab``: plane spacings to grow the polygons' box by, for pre-integrated slabs
        that start outside it, :func:`~mspp.geometry.slab_reach`; ``cut``: leave the polygons
        to the vertex shader, :attr:`~mspp.geometry.SliceStack.cut`)."""
        raise NotImplementedError

    def normal(self, wv: np.ndarray, wl: np.ndarray, extents: np.ndarray, light_position=None):
        """The slice planes' unit normal (what :meth:`slices` slices along; the ``"auto"``
        slice count follows the voxels crossed along it)."""
        return np.asarray(wv, dtype=np.float64) / np.linalg.norm(wv)

    def polygon_planes(self, groups: np.ndarray) -> np.ndarray | None:
        """The planes whose slice polygons the method's passes use (None: all of them)."""
        return None

    def steps(self, stack: SliceStack, wv: np.ndarray, wl: np.ndarray) -> tuple[float, float]:
        """Eye and light path lengths of one slice step: ``dh / |dot(w, h)|`` (§4)."""
        h = stack.normal
        eye = stack.spacing / max(abs(float(np.dot(wv, h))), 1e-6)
        light = stack.spacing / max(abs(float(np.dot(wl, h))), 1e-6)
        return eye, light

    def group_size(self, slices_per_pass: int, count: int) -> int:
        """Slices per group: the frame's slices are processed in consecutive groups of this
        many (the last may be short)."""
        return slices_per_pass if self.multi_slice else 1

    def emit(self, b: PlanBuilder) -> None:
        """Emit the method's passes into ``b`` (the eye buffer is declared and cleared; the
        resolve follows)."""
        raise NotImplementedError


class HalfAngleSlicing(Method):
    """Base for methods that slice along the half-angle vector (§4, §5)."""

    casts_shadows = True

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
        return half_angle_stack(
            wv, wl, extents, count, bounds, light_position, planes, rasters, box, slab, cut
        )

    def normal(self, wv, wl, extents, light_position=None):
        if light_position is None:
            return half_angle_direction(wv, wl)[0]
        return point_light_direction(wv, light_position, extents)[0]
