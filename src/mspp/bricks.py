"""Bricks: a volume stored as a grid of sub-volumes in one atlas texture (ALGORITHMS.md §9).

NumPy only, no GL. A :class:`BrickLayout` cuts a ``(nx, ny, nz)`` volume into bricks of at
most ``brick`` voxels a side, each stored with :data:`GHOST` voxels of its neighbours (or of
its own edge, beyond the volume's faces, as clamp-to-edge filtering reads them) on every face.
The resident bricks sit in the slots of one 3-D atlas texture; a small table texture, one texel
per brick, gives each brick's offset into the atlas (``common.glsl``, ``sample_sv``).

Why an atlas read through a table: every volume read of every pass (the slab's front, middle
and back reads, the gradient's neighbours, fused MSPP's walks through a whole group) looks up
the brick that holds the point it reads, so it reads the voxels the unbricked texture would
have given it wherever its sample sits, and one voxel of ghost is all trilinear filtering
needs. Per-brick textures bound per draw would need ghost layers as deep as a slab reaches
(which grows as the slice count falls) and would not serve fused MSPP, whose rays cross many
bricks in one draw.

The slice polygons are still cut per brick (:func:`brick_cells`): each slice's pieces in the
bricks that can contribute, consecutively, so a run of slices stays one vertex range, the
bricks' pieces of a slice drawn together before the next slice and the light carried across
bricks exactly as without them. Bricks whose voxels the transfer function makes empty, and
that lie further than a slab's reach from any that are not (:func:`needed_bricks`), are
neither drawn nor resident: their table entry makes a read there a voxel without valid data
(validity 0, the masked-data path of ``slab_ends``), which contributes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .emptyspace import BLOCK
from .errors import InputError

__all__ = [
    "GHOST",
    "BrickLayout",
    "atlas_slots",
    "brick_cells",
    "choose_layout",
    "needed_bricks",
]

GHOST = 1
"""Voxels of ghost layer on every face of a brick: trilinear filtering at any point of a
brick's inner box (clamped to the volume's outermost voxel centres) reads only them."""


@dataclass(frozen=True)
class BrickLayout:
    """A volume of ``dims`` voxels ``(nx, ny, nz)`` cut into bricks of ``brick`` voxels a side
    (``(bx, by, bz)``; the last brick along an axis may be shorter).

    Brick ``i`` (flat, x fastest) covers voxels ``origin(i) .. origin(i) + brick`` of the
    volume; its slot in the atlas holds it with :data:`GHOST` voxels more on each side.
    """

    dims: tuple[int, int, int]
    brick: tuple[int, int, int]

    @property
    def grid(self) -> tuple[int, int, int]:
        """Bricks along x, y and z."""
        return tuple(-(-d // b) for d, b in zip(self.dims, self.brick, strict=True))

    @property
    def count(self) -> int:
        return int(np.prod(self.grid))

    @property
    def slot(self) -> tuple[int, int, int]:
        """A slot's size in the atlas: a brick and its ghost layers."""
        return tuple(b + 2 * GHOST for b in self.brick)

    def index(self, i: int) -> tuple[int, int, int]:
        """Brick ``i``'s grid position ``(ix, iy, iz)``."""
        gx, gy, _ = self.grid
        return i % gx, (i // gx) % gy, i // (gx * gy)

    def origin(self, i: int) -> tuple[int, int, int]:
        """Brick ``i``'s first voxel ``(x, y, z)``."""
        return tuple(int(k * b) for k, b in zip(self.index(i), self.brick, strict=True))

    def extract(self, array: np.ndarray, i: int) -> np.ndarray:
        """Brick ``i`` of ``array`` (``[z][y][x]`` or ``[z][y][x][c]``) with its ghost layers,
        beyond the volume's faces its edge voxels repeated (what clamp-to-edge reads)."""
        lo = np.asarray(self.origin(i))
        hi = np.minimum(lo + self.brick, self.dims)
        a, b = np.maximum(lo - GHOST, 0), np.minimum(hi + GHOST, self.dims)
        part = array[a[2] : b[2], a[1] : b[1], a[0] : b[0]]
        pad = [(int(a[k] - (lo[k] - GHOST)), int(hi[k] + GHOST - b[k])) for k in (2, 1, 0)]
        if any(p != (0, 0) for p in pad):
            pad += [(0, 0)] * (array.ndim - 3)
            part = np.pad(part, pad, mode="edge")
        return np.ascontiguousarray(part)

    def describe(self, bytes_per_voxel: int) -> str:
        """``mspp info``'s line: the grid, the brick size and the atlas memory."""
        gx, gy, gz = self.grid
        size = " x ".join(map(str, self.brick))
        mib = self.count * int(np.prod(self.slot)) * bytes_per_voxel / 2**20
        return (
            f"{self.count} bricks ({gx} x {gy} x {gz}) of {size} voxels + {GHOST} ghost,"
            f" {mib:.1f} MiB when all are resident"
        )


def choose_layout(
    dims, bytes_per_voxel: int, max_3d: int, budget: int | None, brick_size, lazy: bool = False
) -> BrickLayout | None:
    """How a volume of ``dims`` is bricked, or None when it is one texture.

    ``brick_size``: ``"auto"`` bricks only a volume beyond the 3-D texture limit ``max_3d``
    (bricks as large as the limit allows, ghosts included) or, with ``budget`` (bytes), one
    whose texture exceeds it (bricks of up to 128 voxels, small enough for the budget to hold
    64 of them: the empty ones need no memory, the rest stream through it); an integer
    forces bricks of that many voxels a side (at most ``max_3d - 2 * GHOST``). A ``lazy``
    volume (:mod:`mspp.lazy`, read brick by brick) is bricked always, "auto" as over the
    budget.
    """
    dims = tuple(int(d) for d in dims)
    limit = max_3d - 2 * GHOST
    if brick_size == "auto":
        over_limit = max(dims) > max_3d
        over_budget = budget is not None and int(np.prod(dims)) * bytes_per_voxel > budget
        if not (over_limit or over_budget or lazy):
            return None
        b = limit
        if over_budget or lazy:  # small enough that the budget holds a few dozen slots at least
            b = next(
                (
                    k
                    for k in (128, 64, 32, 16)
                    if budget is None or (k + 2 * GHOST) ** 3 * bytes_per_voxel * 64 <= budget
                ),
                8,
            )
            b = min(b, limit)
    else:
        b = int(brick_size)
        if b > limit:
            raise InputError(
                f"brick size {b} exceeds this GPU's 3-D texture size {max_3d} less"
                f" {2 * GHOST} ghost voxels; use at most {limit}"
            )
    return BrickLayout(dims, tuple(min(b, d) for d in dims))


def atlas_slots(count: int, slot, max_3d: int) -> tuple[int, int, int]:
    """Slots per axis of an atlas that holds ``count`` slots of ``slot`` voxels within the
    3-D texture limit, as near a cube in voxels as the limit lets it be."""
    count = max(int(count), 1)
    cap = [max(max_3d // s, 1) for s in slot]
    if math.prod(cap) < count:
        raise InputError(
            f"{count} bricks of {' x '.join(map(str, slot))} voxels do not fit one"
            f" {max_3d}^3 atlas; use a larger --brick-size"
        )
    n = [1, 1, 1]
    while math.prod(n) < count:
        # grow the axis whose atlas side is shortest and can still grow
        axes = [k for k in range(3) if n[k] < cap[k]]
        k = min(axes, key=lambda a: (n[a] + 1) * slot[a])
        n[k] += 1
    return tuple(n)


def needed_bricks(layout: BrickLayout, occupied: np.ndarray | None, reach: float) -> np.ndarray:
    """The bricks (flat indices, increasing) that are drawn and resident: those within
    ``reach`` voxels (a slab's reach, fused MSPP's dilated lookup, a gradient's neighbours) of
    an occupied block of the empty-space grid ``occupied`` (``[bz][by][bx]``,
    :func:`~mspp.emptyspace.occupancy`); every brick when ``occupied`` is None."""
    if occupied is None:
        return np.arange(layout.count)
    occ = np.asarray(occupied, dtype=bool)
    keep = np.zeros(layout.grid[::-1], dtype=bool)  # [iz][iy][ix]
    if not occ.any():
        return np.zeros(0, dtype=np.int64)
    nz = np.nonzero(occ)
    # occupied blocks' voxel boxes (grown by the one voxel block_min_max covers), grown by reach
    r = math.ceil(reach) + 1
    idx = [np.asarray(nz[2 - k]) for k in range(3)]  # block indices along x, y, z
    lo = [np.clip(idx[k] * BLOCK - 1 - r, 0, layout.dims[k] - 1) for k in range(3)]
    hi = [np.clip((idx[k] + 1) * BLOCK + 1 + r, 1, layout.dims[k]) for k in range(3)]
    b_lo = [lo[k] // layout.brick[k] for k in range(3)]
    b_hi = [(hi[k] - 1) // layout.brick[k] for k in range(3)]
    for j in range(len(idx[0])):
        keep[
            b_lo[2][j] : b_hi[2][j] + 1,
            b_lo[1][j] : b_hi[1][j] + 1,
            b_lo[0][j] : b_hi[0][j] + 1,
        ] = True
    return np.flatnonzero(keep.ravel())


def brick_cells(layout: BrickLayout, extents, bricks: np.ndarray) -> np.ndarray:
    """World boxes ``(len(bricks), 2, 3)`` of ``bricks``' inner boxes, the outermost faces
    pushed out to infinity: cut with the box the polygons are cut from, they partition it
    between the bricks (adjacent cells share their faces exactly, so their polygon pieces
    meet without gaps or overlaps in the rasteriser)."""
    ext = np.asarray(extents, dtype=np.float64)
    dims = np.asarray(layout.dims, dtype=np.float64)
    out = np.empty((len(bricks), 2, 3))
    grid = layout.grid
    for n, i in enumerate(np.asarray(bricks).tolist()):
        ix = layout.index(i)
        for k in range(3):
            a = ix[k] * layout.brick[k]
            b = min(a + layout.brick[k], layout.dims[k])
            out[n, 0, k] = -np.inf if ix[k] == 0 else (a / dims[k] - 0.5) * ext[k]
            out[n, 1, k] = np.inf if ix[k] == grid[k] - 1 else (b / dims[k] - 0.5) * ext[k]
    return out


class BudgetError(InputError):
    """The memory budget holds fewer bricks than one pass of the frame reads at once."""


VOLUME_KINDS = frozenset({"eye", "light", "light-mrt", "fused-light", "fused-eye", "light-volume"})
"""The pass kinds whose programs read the volume."""


def pool_capacity(layout: BrickLayout, bytes_per_voxel: int, budget: int | None) -> int | None:
    """How many slots a ``budget`` (bytes) holds; None: no budget."""
    if budget is None:
        return None
    return int(budget // (int(np.prod(layout.slot)) * bytes_per_voxel))


def band_bricks(layout: BrickLayout, extents, bricks: np.ndarray, normal, reach: float):
    """Each brick's extent ``(K, 2)`` along the unit ``normal`` (world), grown by ``reach``:
    a read within ``reach`` of a point on a plane ``dot(normal, x) = d`` lies in a brick whose
    extent holds ``d``."""
    ext = np.asarray(extents, dtype=np.float64)
    dims = np.asarray(layout.dims, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    out = np.empty((len(bricks), 2))
    for j, i in enumerate(np.asarray(bricks).tolist()):
        lo = np.asarray(layout.origin(i), dtype=np.float64)
        hi = np.minimum(lo + layout.brick, dims)
        a, b = (lo / dims - 0.5) * ext, (hi / dims - 0.5) * ext
        centre, half = 0.5 * (a + b) @ n, 0.5 * (b - a) @ np.abs(n)
        out[j] = centre - half - reach, centre + half + reach
    return out


def stream_schedule(plan, bricks: np.ndarray, bands: np.ndarray, capacity: int):
    """Split ``plan``'s volume-reading slice passes so that each reads at most ``capacity``
    bricks (``bands``: :func:`band_bricks` of ``bricks``, grown by what a read reaches beyond
    the slabs between planes; a continuation draws on without the pass's clear) and say,
    before each volume-reading row, which bricks it reads: ``(rows, passes, schedule)`` with
    ``schedule`` a list of ``(row index, brick indices)``. Rows that cannot be split (fused
    MSPP's group passes, one slice) and read more: :class:`BudgetError`."""
    from dataclasses import replace

    from .plan import ROW

    d = plan.frame.stack.distances
    first = plan.frame.stack.first
    passes = list(plan.passes)
    clones: dict[int, int] = {}

    step = float(d[1] - d[0]) if len(d) > 1 else 0.0

    def reads(a: int, b: int) -> np.ndarray:
        # a pre-integrated slab runs from its plane to the next in drawing order (the first
        # plane's from the one before it too): its reads lie between those planes
        ends = [float(d[a]), float(d[b - 1]) + step] + ([float(d[0]) - step] if a == 0 else [])
        lo, hi = min(ends), max(ends)
        return bricks[(bands[:, 1] >= lo) & (bands[:, 0] <= hi)]

    out, schedule = [], []
    for row in plan.rows.tolist():
        t, start, stop, _, _ = row
        p = plan.passes[t]
        if p.kind not in VOLUME_KINDS or stop <= start:
            out.append(row)
            continue
        if p.geometry != "slices":
            need = reads(start, stop)
            if len(need) > capacity:
                raise BudgetError(
                    f"one {p.kind} pass reads {len(need)} bricks; the memory budget holds"
                    f" {capacity}"
                )
            schedule.append((len(out), need))
            out.append(row)
            continue
        a = start
        while a < stop:
            b = a + 1
            if len(reads(a, b)) > capacity:
                raise BudgetError(
                    f"slice {a} crosses {len(reads(a, b))} bricks; the memory budget holds"
                    f" {capacity}"
                )
            while b < stop and len(reads(a, b + 1)) <= capacity:
                b += 1
            tt = t
            if a > start:  # a continuation: the pass's clear is done
                if t not in clones:
                    clones[t] = len(passes)
                    passes.append(replace(p, clear=None, clear_depth=None))
                tt = clones[t]
            schedule.append((len(out), reads(a, b)))
            out.append((tt, a, b, int(first[a]), int(first[b] - first[a])))
            a = b
    rows = np.array(out, dtype=ROW) if out else np.zeros(0, dtype=ROW)
    return rows, tuple(passes), schedule
