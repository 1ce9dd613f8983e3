"""The crop box widget as pure functions: where the box's edges and face handles are on the
screen, which handle the pointer picks, and the crop a drag of a face gives.

As ParaView's and Slicer's box widgets: a handle at the centre of each of the crop box's six
faces; dragging one moves that face along its axis, following the pointer's motion along the
axis' direction on the screen. Shared by the window (:mod:`.app`, which draws the box with
imgui) and the tests; no GL, no GUI.
"""

from __future__ import annotations

import numpy as np

from ..geometry import BOX_EDGES
from ..scene import Camera

__all__ = ["MIN_SIZE", "PICK_RADIUS", "drag_face", "edges", "handles", "pick", "project"]

PICK_RADIUS = 12.0
"""How close (pixels) to a face handle a press must be to grab it."""

MIN_SIZE = 0.02
"""The smallest crop a drag leaves along an axis (fraction of the box)."""


def _corners(crop, extents) -> np.ndarray:
    """The crop box's 8 corners (world), in :func:`~mspp.geometry.box_corners` order."""
    c = np.asarray(crop, dtype=np.float64).reshape(3, 2)
    lo, hi = (c[:, 0] - 0.5) * extents, (c[:, 1] - 0.5) * extents
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
    return np.where(bits == 1, hi, lo)


def _face_centres(crop, extents) -> np.ndarray:
    """Face ``2 * axis + side`` (side 0: the low face, 1: the high one): its centre (6, 3)."""
    c = np.asarray(crop, dtype=np.float64).reshape(3, 2)
    mid = (c.mean(axis=1) - 0.5) * extents
    out = np.repeat(mid[None], 6, axis=0)
    for f in range(6):
        out[f, f // 2] = (c[f // 2, f % 2] - 0.5) * extents[f // 2]
    return out


def project(points, camera: Camera, extents, size) -> tuple[np.ndarray, np.ndarray]:
    """World points ``(k, 3)`` -> window pixels ``(k, 2)`` (x right, y down, as the mouse
    reports them) and whether each is in front of the eye."""
    w, h = size
    extents = np.asarray(extents, dtype=np.float64)
    vp = camera.projection_matrix(extents, w / h) @ camera.view_matrix(extents)
    p = np.concatenate([np.asarray(points, dtype=np.float64), np.ones((len(points), 1))], axis=1)
    clip = p @ vp.T
    front = clip[:, 3] > 1e-9
    ndc = clip[:, :2] / np.where(front, clip[:, 3], 1.0)[:, None]
    px = np.stack([(ndc[:, 0] + 1) * 0.5 * w, (1 - ndc[:, 1]) * 0.5 * h], axis=1)
    return px, front


def edges(crop, camera: Camera, extents, size) -> np.ndarray:
    """The crop box's 12 edges on the screen: ``(12, 2, 2)`` pixel segments (edges with an end
    behind the eye are left out)."""
    px, front = project(_corners(crop, np.asarray(extents, float)), camera, extents, size)
    keep = front[BOX_EDGES].all(axis=1)
    return px[BOX_EDGES[keep]]


def handles(crop, camera: Camera, extents, size) -> tuple[np.ndarray, np.ndarray]:
    """The six face handles on the screen (pixels ``(6, 2)``) and which are in front of the
    eye; face ``2 * axis + side`` is the low (0) or high (1) face along x, y, z."""
    return project(_face_centres(crop, np.asarray(extents, float)), camera, extents, size)


def pick(crop, camera: Camera, extents, size, x: float, y: float) -> int | None:
    """The face whose handle is nearest ``(x, y)`` within :data:`PICK_RADIUS`, else None."""
    px, front = handles(crop, camera, extents, size)
    d = np.hypot(px[:, 0] - x, px[:, 1] - y)
    d = np.where(front, d, np.inf)
    f = int(np.argmin(d))
    return f if d[f] <= PICK_RADIUS else None


def drag_face(
    crop, face: int, dx: float, dy: float, camera: Camera, extents, size
) -> tuple[float, ...]:
    """The crop after dragging face ``face``'s handle by ``(dx, dy)`` pixels: the face moves
    along its axis by the part of the motion along that axis' direction on the screen (so the
    handle follows the pointer where it can), kept within the box and at least
    :data:`MIN_SIZE` from the opposite face."""
    extents = np.asarray(extents, dtype=np.float64)
    axis, side = divmod(int(face), 2)
    c = np.asarray(crop, dtype=np.float64).reshape(3, 2).copy()
    centre = _face_centres(c, extents)[face]
    step = np.zeros(3)
    step[axis] = 0.01 * extents[axis]  # a hundredth of the box along the axis
    (p0, p1), front = project(np.stack([centre, centre + step]), camera, extents, size)
    screen = p1 - p0  # pixels per hundredth of the box
    length2 = float(screen @ screen)
    if not front.all() or length2 < 1e-6:  # the axis points at the eye: nothing to follow
        return tuple(float(x) for x in c.ravel())
    delta = 0.01 * float(np.array([dx, dy]) @ screen) / length2
    lo, hi = c[axis]
    if side == 0:
        c[axis, 0] = min(max(lo + delta, 0.0), hi - MIN_SIZE)
    else:
        c[axis, 1] = max(min(hi + delta, 1.0), lo + MIN_SIZE)
    return tuple(float(x) for x in c.ravel())
