"""Cropping and clip planes in NumPy: the kept part of the box, for the planner.

:attr:`~mspp.scene.RenderSettings.crop` keeps a sub-box, given as fractions of the box along the
data's x, y and z axes; :attr:`~mspp.scene.RenderSettings.clip_planes` keep the points ``p``
with ``dot(n, p) + d >= 0`` for each plane ``(n, d)``, in the volume's frame (the box centred at
the origin, its largest side 1). The shaders test every sample (``clip.glsl``), so what is cut
away is neither seen nor attenuates the light; what is computed here makes the frame cheaper
and never changes a sample:

- the slices span the cropped box (:func:`crop_bounds`), so a crop renders as the cropped
  sub-volume would;
- the slice polygons and the fused covers are cut from the bounding box of what is kept
  (:func:`kept_bounds`: the crop box cut by the planes);
- blocks of the empty-space grid that are wholly cut away count as empty (:func:`clip_blocks`).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

import numpy as np

from .emptyspace import BLOCK
from .scene import FULL_BOX, MAX_CLIP_PLANES

__all__ = ["ClipRegion", "clip_blocks", "crop_bounds", "kept_bounds", "unit_planes"]

Bounds = tuple[np.ndarray, np.ndarray]


def crop_bounds(crop: Sequence[float], extents) -> Bounds:
    """The world box ``(lo, hi)`` of the crop ``(x0, x1, y0, y1, z0, z1)`` (fractions)."""
    c = np.asarray(crop, dtype=np.float64).reshape(3, 2)
    ext = np.asarray(extents, dtype=np.float64)
    return (c[:, 0] - 0.5) * ext, (c[:, 1] - 0.5) * ext


def unit_planes(planes: Sequence[Sequence[float]]) -> np.ndarray:
    """The planes ``(k, 4)`` with unit normals (the same half-spaces)."""
    p = np.asarray(planes, dtype=np.float64).reshape(-1, 4)
    return p / np.linalg.norm(p[:, :3], axis=1, keepdims=True)


def kept_bounds(box: Bounds, planes: np.ndarray) -> Bounds | None:
    """The bounding box of the part of ``box`` on the kept side of every plane (``(k, 4)``,
    :func:`unit_planes`), or None when nothing is kept.

    The kept part is a convex polytope; its vertices are among the points where three of the
    bounding planes (the box's six faces and the clip planes) meet, so the bounding box is that
    of the intersection points that satisfy every inequality.
    """
    lo, hi = (np.asarray(b, dtype=np.float64) for b in box)
    if len(planes) == 0:
        return lo, hi
    eye = np.eye(3)
    faces = np.concatenate(
        [np.concatenate([eye, -lo[:, None]], axis=1), np.concatenate([-eye, hi[:, None]], axis=1)]
    )
    half = np.concatenate([faces, np.asarray(planes, dtype=np.float64)])
    scale = float(np.max(np.abs(np.concatenate([lo, hi])))) or 1.0
    triples = np.array(list(combinations(range(len(half)), 3)))
    a = half[triples, :3]  # (T, 3, 3)
    b = -half[triples, 3]
    with np.errstate(all="ignore"):  # parallel planes: a zero determinant, skipped
        solvable = np.abs(np.linalg.det(a)) > 1e-12
    pts = np.linalg.solve(a[solvable], b[solvable][..., None])[..., 0]
    inside = (pts @ half[:, :3].T + half[:, 3] >= -1e-9 * scale).all(axis=1)
    pts = pts[inside]
    if len(pts) == 0:
        return None
    return np.maximum(pts.min(axis=0), lo), np.minimum(pts.max(axis=0), hi)


def clip_blocks(occ: np.ndarray, dims, extents, box: Bounds, planes: np.ndarray) -> np.ndarray:
    """``occ`` (``[bz][by][bx]``, :func:`~mspp.emptyspace.occupancy`) with the blocks that
    the crop box ``box`` or one of the ``planes`` cuts away entirely set empty.

    A block covers its voxels grown by one (the reach of trilinear filtering), as
    :func:`~mspp.emptyspace.block_min_max` does; a sample cut away contributes nothing, so a
    block of such samples may be skipped like an empty one.
    """
    dims = np.asarray(dims, dtype=np.float64)
    ext = np.asarray(extents, dtype=np.float64)
    shape = occ.shape[::-1]  # (bx, by, bz)
    axes = []
    for i in range(3):  # per axis: the blocks' world lo and hi
        b = np.arange(shape[i], dtype=np.float64)
        v_lo = np.clip(b * BLOCK - 1, 0, dims[i])
        v_hi = np.clip((b + 1) * BLOCK + 1, 0, dims[i])
        axes.append(((v_lo / dims[i] - 0.5) * ext[i], (v_hi / dims[i] - 0.5) * ext[i]))
    (x0, x1), (y0, y1), (z0, z1) = axes
    zl, yl, xl = np.meshgrid(z0, y0, x0, indexing="ij")
    zh, yh, xh = np.meshgrid(z1, y1, x1, indexing="ij")
    lo_b, hi_b = np.stack([xl, yl, zl]), np.stack([xh, yh, zh])  # (3 = x, y, z, bz, by, bx)
    lo, hi = (np.asarray(b, dtype=np.float64)[:, None, None, None] for b in box)
    gone = ((hi_b < lo) | (lo_b > hi)).any(axis=0)
    centre, half = (lo_b + hi_b) / 2, (hi_b - lo_b) / 2
    for n0, n1, n2, d in np.asarray(planes, dtype=np.float64).reshape(-1, 4):
        n = np.array([n0, n1, n2])[:, None, None, None]
        reach = (n * centre).sum(axis=0) + (np.abs(n) * half).sum(axis=0) + d
        gone |= reach < 0  # even the block's corner furthest along n is cut away
    return occ & ~gone


class ClipRegion:
    """What the crop and the clip planes of one frame keep, for the planner.

    Attributes
    ----------
    box : tuple of numpy.ndarray or None
        The crop box ``(lo, hi)``, world; None for the whole box.
    sliced : tuple of numpy.ndarray
        The box the slices span: the crop box, or the whole box.
    planes : numpy.ndarray
        The clip planes ``(k, 4)`` with unit normals.
    kept : tuple of numpy.ndarray or None
        The bounding box of what is kept; None when nothing is.
    active : bool
        Whether anything is cut away.
    """

    def __init__(self, crop: Sequence[float], clip_planes, extents):
        self.extents = np.asarray(extents, dtype=np.float64)
        self.crop = tuple(float(x) for x in crop)
        self.box = None if self.crop == FULL_BOX else crop_bounds(self.crop, self.extents)
        self.planes = unit_planes(clip_planes) if len(clip_planes) else np.zeros((0, 4))
        self.active = self.box is not None or len(self.planes) > 0
        self.sliced = (-0.5 * self.extents, 0.5 * self.extents) if self.box is None else self.box
        self.kept = kept_bounds(self.sliced, self.planes)

    @property
    def key(self) -> tuple:
        """What the block grid's clipping depends on (a cache key)."""
        return self.crop, self.planes.tobytes()

    def clip_occupancy(self, occ: np.ndarray, dims) -> np.ndarray:
        """The block grid ``occ`` with the blocks wholly cut away set empty."""
        if not self.active:
            return occ
        return clip_blocks(occ, dims, self.extents, self.sliced, self.planes)

    def polygon_bounds(self, occupied: Bounds | None) -> Bounds | None:
        """The sub-box the slice polygons are cut from: what is kept, within the ``occupied``
        bounds (empty-space skipping; None: not skipping or nothing occupied). None: the whole
        box. Where nothing is kept, the crop box (every sample is cut away by the shaders)."""
        bounds = self.kept if self.active else None
        if self.active and bounds is None:
            bounds = self.box
        if occupied is None:
            return bounds
        if bounds is None:
            return occupied
        lo, hi = np.maximum(bounds[0], occupied[0]), np.minimum(bounds[1], occupied[1])
        return (lo, hi) if np.all(lo < hi) else bounds

    def frame_values(self) -> dict:
        """The frame block's clipping constants (``clip.glsl``)."""
        if self.box is None:  # a range no sample leaves: the whole box is tested elsewhere
            lo, hi = (-1.0, -1.0, -1.0), (2.0, 2.0, 2.0)
        else:
            c = np.asarray(self.crop).reshape(3, 2)
            lo, hi = tuple(c[:, 0]), tuple(c[:, 1])
        planes = np.zeros((MAX_CLIP_PLANES, 4))
        planes[: len(self.planes)] = self.planes
        return {
            "u_crop_lo": lo,
            "u_clip_count": len(self.planes),
            "u_crop_hi": hi,
            "u_clip": planes,
        }
