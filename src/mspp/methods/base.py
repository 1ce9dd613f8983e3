"""What a rendering method is: how it slices the box and which passes it issues."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry import SliceStack, half_angle_stack
from ..gpu.passes import COMPOSITE_EA, Passes


class Method:
    """A rendering method: an entry of :data:`mspp.methods.METHODS`.

    Subclasses set the class attributes and implement :meth:`slices` and :meth:`run`; everything
    else (targets, programs, counting, read-back) is shared.
    """

    name: str = ""
    description: str = ""
    casts_shadows: bool = False  # whether ``shadows=True`` means anything
    multi_slice: bool = False  # whether ``slices_per_pass`` means anything
    composite: int = COMPOSITE_EA
    uses_occupancy: bool = False  # reads the empty-space block grid
    comparable: bool = False  # offered by ``mspp compare`` (set against half-angle, n = 2..6)
    equals_half_angle: bool = False  # with hard shadows, its image equals half-angle's
    example_slices_per_pass: int = 1  # the n that examples and tests use for this method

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

    def light_targets(self, shadows: bool, n: int) -> int:
        """How many light-resolution buffers a frame uses (for memory statistics)."""
        return 0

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
    ) -> SliceStack:
        """The slice stack of one frame, in drawing order (``bounds``: the occupied sub-box
        that polygons may be cut from, for methods that skip empty space; ``light_position``:
        a point light's position, whose rays replace ``wl`` in ordering the slices)."""
        raise NotImplementedError

    def steps(self, stack: SliceStack, wv: np.ndarray, wl: np.ndarray) -> tuple[float, float]:
        """Eye and light path lengths of one slice step: ``dh / |dot(w, h)|`` (§4)."""
        h = stack.normal
        eye = stack.spacing / max(abs(float(np.dot(wv, h))), 1e-6)
        light = stack.spacing / max(abs(float(np.dot(wl, h))), 1e-6)
        return eye, light

    def run(self, p: Passes, shadows: bool, n: int) -> None:
        """Issue the frame's passes (the eye buffer is cleared, the light buffer is not)."""
        raise NotImplementedError


class HalfAngleSlicing(Method):
    """Base for methods that slice along the half-angle vector (§4, §5)."""

    casts_shadows = True

    def light_targets(self, shadows: bool, n: int) -> int:
        return 1 if shadows else 0  # the light buffer T

    def slices(self, wv, wl, extents, count, bounds=None, light_position=None):
        return half_angle_stack(wv, wl, extents, count, bounds, light_position)
