"""Slice geometry in NumPy: plane/box polygons, slice stacks and their order (ALGORITHMS.md §3-5).

The volume's box is centred at the origin with the given extents. A slice is the polygon where a
plane ``dot(normal, x) = d`` cuts the box: 3 to 6 vertices, ordered counter-clockwise about the
normal. A :class:`SliceStack` is the ``N`` slices an algorithm draws, in the order it draws them,
triangulated into one vertex array where each vertex carries its slice number, or (a ``cut``
stack) only the planes and the box, which slice.vert cuts the same triangles from on the GPU:
:func:`cut_polygons` is that cut in NumPy, :func:`cut_fans` what it draws.

Lights: a directional light gets an orthographic light projection along its direction
(:func:`light_matrix`); a point light a perspective one from its position
(:func:`point_light_matrix`), and its slices a normal that every light ray crosses in increasing
order (:func:`point_light_direction`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError

__all__ = [
    "BOX_EDGES",
    "SliceStack",
    "band_covers",
    "box_corners",
    "brick_stack",
    "crossing_bounds",
    "cut_fans",
    "cut_polygons",
    "half_angle_direction",
    "half_angle_stack",
    "light_matrix",
    "plane_box_polygon",
    "point_light_direction",
    "point_light_matrix",
    "raster_margin",
    "raster_margins",
    "slab_reach",
    "slice_distances",
    "view_aligned_stack",
]

# Corner i has coordinate bit k set when it lies on the + side of axis k.
BOX_EDGES = np.array(
    [(a, a | (1 << k)) for a in range(8) for k in range(3) if not a & (1 << k)], dtype=np.int64
)
"""The 12 box edges as pairs of corner indices into :func:`box_corners`."""

_EPS = 1e-9


_BITS = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
"""Corner ``i``'s bit ``k`` ``(8, 3)``: set on the + side of axis ``k`` (made once)."""
_SIGNS, _HIGH = 2 * _BITS - 1, _BITS == 1


def box_corners(extents: np.ndarray) -> np.ndarray:
    """The 8 corners ``(8, 3)`` of the origin-centred box with the given extents."""
    half = 0.5 * np.asarray(extents, dtype=np.float64)
    return _SIGNS * half


def _cross(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors, the same products and differences (bit for bit) without
    its dozens of microseconds of overhead."""
    a0, a1, a2 = (float(x) for x in a)
    b0, b1, b2 = (float(x) for x in b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``u, v`` with ``(u, v, normal)`` right-handed and orthonormal."""
    n = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = _cross(helper, n)
    u /= np.linalg.norm(u)
    return u, _cross(n, u)


def _corners(extents, bounds=None) -> np.ndarray:
    """Corners of the box, or of the sub-box ``bounds = (lo, hi)`` inside it."""
    if bounds is None:
        return box_corners(extents)
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    return np.where(_HIGH, hi, lo)


def _edge_hits(normal: np.ndarray, d: np.ndarray, extents: np.ndarray, bounds=None):
    """Points where planes ``dot(normal, x) = d[i]`` cross each box edge: ``(N, 12, 3)``, mask."""
    c = _corners(extents, bounds)
    p0, p1 = c[BOX_EDGES[:, 0]], c[BOX_EDGES[:, 1]]
    a, b = p0 @ normal, p1 @ normal  # (12,)
    denom = b - a
    parallel = np.abs(denom) < _EPS
    t = (d[:, None] - a[None, :]) / np.where(parallel, 1.0, denom)[None, :]
    valid = (~parallel)[None, :] & (t >= -_EPS) & (t <= 1 + _EPS)
    t = np.clip(t, 0.0, 1.0)
    pts = p0[None] + t[..., None] * (p1 - p0)[None]
    return pts, valid


def _order(normal: np.ndarray, pts: np.ndarray, valid: np.ndarray):
    """Sort each plane's valid points by angle about their centroid (invalid ones last)."""
    u, v = _plane_basis(normal)
    w = valid[..., None].astype(np.float64)
    count = valid.sum(axis=1)
    centroid = (pts * w).sum(axis=1) / np.maximum(count, 1)[:, None]
    rel = pts - centroid[:, None, :]
    angle = np.arctan2(rel @ v, rel @ u)
    angle = np.where(valid, angle, np.inf)
    order = np.argsort(angle, axis=1, kind="stable")
    return np.take_along_axis(pts, order[..., None], axis=1), count


def plane_box_polygon(normal, d: float, extents) -> np.ndarray:
    """The polygon where the plane ``dot(normal, x) = d`` cuts the box.

    Parameters
    ----------
    normal : array_like, shape (3,)
        Plane normal (need not be unit; ``d`` is measured in its units).
    d : float
        Plane offset.
    extents : array_like, shape (3,)
        Box size; the box is centred at the origin.

    Returns
    -------
    numpy.ndarray, shape (k, 3)
        ``k`` in 3..6 distinct vertices ordered counter-clockwise about ``normal``, or
        ``k == 0`` when the plane misses the box or only touches it.
    """
    normal = np.asarray(normal, dtype=np.float64)
    pts, valid = _edge_hits(normal, np.array([float(d)]), np.asarray(extents, dtype=np.float64))
    pts = pts[0][valid[0]]
    if len(pts) == 0:
        return np.zeros((0, 3))
    scale = float(np.max(np.abs(extents)))
    keep: list[np.ndarray] = []
    for p in pts:  # at most 12 points: drop duplicates at corners
        if all(np.linalg.norm(p - q) > 1e-7 * scale for q in keep):
            keep.append(p)
    if len(keep) < 3:
        return np.zeros((0, 3))
    ordered, _ = _order(normal, np.array(keep)[None], np.ones((1, len(keep)), dtype=bool))
    return ordered[0]


def slice_distances(normal, extents, count: int, box=None) -> tuple[np.ndarray, float]:
    """Offsets ``d_k = d_min + (k + 1/2) dh`` of ``count`` planes across the box along ``normal``.

    Returns the increasing offsets and the spacing ``dh``; ``[d_min, d_max]`` is the box's extent
    along the unit ``normal`` (ALGORITHMS.md §4), or that of the sub-box ``box = (lo, hi)`` (a
    crop: the planes span what is kept).
    """
    d_min, dh = _slice_span(normal, extents, count, box)
    return d_min + (np.arange(count) + 0.5) * dh, dh


def _slice_span(normal, extents, count: int, box=None) -> tuple[float, float]:
    """``d_min`` and ``dh`` of :func:`slice_distances` (its offsets, the way it computes them:
    ``d_min + (k + 1/2) dh``, as slice.vert does from these two in float64)."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    proj = _corners(extents, box) @ n
    d_min, d_max = proj.min(), proj.max()
    return float(d_min), float((d_max - d_min) / count)


def half_angle_direction(wv, wl) -> tuple[np.ndarray, bool]:
    """The half-angle slice normal ``h`` and whether eye compositing is front-to-back.

    ``h = normalize(wv + wl)`` (front-to-back) when ``dot(wv, wl) >= 0``, else
    ``normalize(-wv + wl)`` (back-to-front); either way ``dot(h, wl) > 0`` (ALGORITHMS.md §4).
    """
    wv = np.asarray(wv, dtype=np.float64)
    wl = np.asarray(wl, dtype=np.float64)
    wv, wl = wv / np.linalg.norm(wv), wl / np.linalg.norm(wl)
    front_to_back = bool(np.dot(wv, wl) >= 0)
    h = (wv if front_to_back else -wv) + wl
    norm = np.linalg.norm(h)
    if norm < 1e-6:  # light exactly against the view: any plane through wl works, use wl
        return wl, front_to_back
    return h / norm, front_to_back


@dataclass(frozen=True)
class SliceStack:
    """The slices one frame draws, in drawing order, triangulated.

    Attributes
    ----------
    normal : numpy.ndarray
        Unit plane normal shared by all slices.
    distances : numpy.ndarray
        Plane offsets in drawing order.
    spacing : float
        Distance ``dh`` between neighbouring planes.
    front_to_back : bool
        Eye compositing order: "under" (True) or "over" (False).
    cpu_vertices : numpy.ndarray, shape (M, 3), float32, or None
        Triangle-list positions cut on the CPU; slice ``k``'s triangles are
        ``cpu_vertices[first[k]:first[k+1]]``. None: the polygons are cut in the vertex shader
        (:attr:`cut`), :data:`FAN_VERTICES` vertices a slice, from the plane index alone.
    cpu_slice_ids : numpy.ndarray, shape (M,), int32, or None
        Each CPU vertex's slice number in drawing order (None with :attr:`cut`).
    first : numpy.ndarray, shape (N + 1,), int64
        Vertex offsets of each slice; a run of slices is one contiguous range.
    bounds : tuple of numpy.ndarray or None
        The sub-box ``(lo, hi)`` the polygons were cut from (None: the whole box; always set
        with :attr:`cut`). The planes are always those of the whole box, so the samples do
        not depend on it.
    margin : float
        How far that box was grown beyond the box (or the sub-box) so that the rasteriser's
        rounding never drops a sample inside (:func:`raster_margin`); 0: not grown. With a
        margin the passes that draw the polygons discard the fragments outside the box.
    span : tuple or None
        With :attr:`cut`: ``(d_min, dh, reversed)``, slice ``k`` lies on plane ``j = k`` (or
        ``N - 1 - k`` reversed) at ``d_min + (j + 1/2) dh``, which slice.vert computes so in
        float64 (the values of :attr:`distances`).
    """

    normal: np.ndarray
    distances: np.ndarray
    spacing: float
    front_to_back: bool
    cpu_vertices: np.ndarray | None
    cpu_slice_ids: np.ndarray | None
    first: np.ndarray
    bounds: tuple | None = None
    margin: float = 0.0
    span: tuple | None = None

    @property
    def count(self) -> int:
        """Number of slices ``N``."""
        return len(self.distances)

    @property
    def cut(self) -> bool:
        """Whether the polygons are cut in the vertex shader (slice.vert with ``CUT``): the
        stack then holds no vertices, and nothing is uploaded for it."""
        return self.span is not None

    @functools.cached_property
    def vertices(self) -> np.ndarray:
        """Triangle-list positions ``(M, 3)`` float32 as drawn: the CPU's, or for a
        :attr:`cut` stack what slice.vert draws, :func:`cut_fans`."""
        if self.cpu_vertices is not None:
            return self.cpu_vertices
        return cut_fans(self.normal, self.distances, *self.bounds).reshape(-1, 3)

    @functools.cached_property
    def slice_ids(self) -> np.ndarray:
        """Each vertex's slice number in drawing order ``(M,)`` int32."""
        if self.cpu_slice_ids is not None:
            return self.cpu_slice_ids
        return np.repeat(np.arange(self.count, dtype=np.int32), FAN_VERTICES)

    def vertex_range(self, start: int, stop: int) -> tuple[int, int]:
        """``(first_vertex, vertex_count)`` of slices ``start..stop-1``."""
        a, b = int(self.first[start]), int(self.first[stop])
        return a, b - a

    def interleaved(self) -> np.ndarray:
        """Vertex records ``(x, y, z, slice)`` as float32 / int32 bytes for one vertex buffer."""
        rec = np.empty(len(self.vertices), dtype=[("p", "<f4", 3), ("s", "<i4")])
        rec["p"] = self.vertices
        rec["s"] = self.slice_ids
        return rec


FAN_VERTICES = 12
"""Vertices of a slice cut in the vertex shader: the 4 triangles ``(0, j, j + 1)`` of the fan
over :func:`cut_polygons`' 6 vertices (slice.vert, ``CUT``)."""

_FAN = np.array([0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5])


def cut_polygons(normal, distances, lo, hi) -> np.ndarray:
    """The slice polygons as slice.vert cuts them (``CUT``): ``(N, 6, 3)`` float64, the NumPy
    reference of the vertex shader (Rezk-Salama and Kolb's box-plane intersection, GPU Gems 1
    ch. 39).

    From the box corner ``F`` of ``[lo, hi]`` least along ``normal``, three paths of three
    edges each run to the opposite corner (path ``a`` flips axes ``a, a + 1, a + 2`` in turn),
    and along each the offset grows monotonically, so every plane between the two corners
    crosses each path once: vertices 0, 2, 4. Vertex ``2a + 1`` is the crossing with the one
    edge between paths ``a`` and ``a + 1`` that no path takes (from ``F`` flipped in axis
    ``a + 1`` to path ``a``'s third corner) where the plane crosses it, else vertex ``2a``
    again. That is the polygon of the box's edges the plane crosses, in order around it, with
    repeated vertices where it has fewer than 6 (a plane through a corner repeats that corner:
    the fan's triangles there have no area, as the CPU cut's de-duplicated points give none); a
    plane that misses the box gives 6 copies of one corner, and one that only touches it (at
    its least or greatest corner, or along a face there) a polygon of no area.
    """
    n = np.asarray(normal, dtype=np.float64)
    d = np.asarray(distances, dtype=np.float64)
    corners = _corners(None, (lo, hi))
    proj = corners @ n
    front = int((n[0] < 0) | ((n[1] < 0) << 1) | ((n[2] < 0) << 2))
    out = np.empty((len(d), 6, 3))

    def crossing(i, j, where):
        """Where each plane crosses the edge between corners ``i`` and ``j`` (index arrays),
        as the CPU cut computes it (:func:`_edge_hits`: from the corner of the lower index)."""
        i, j = np.minimum(i, j), np.maximum(i, j)
        a, den = proj[i], proj[j] - proj[i]
        t = np.clip((d - a) / np.where(den != 0, den, 1.0), 0.0, 1.0)[:, None]
        return np.where(where[:, None], corners[i] + t * (corners[j] - corners[i]), 0.0)

    every = np.ones(len(d), dtype=bool)
    for a in range(3):
        b = (a + 1) % 3
        c1 = front ^ (1 << a)
        path = np.array([front, c1, c1 ^ (1 << b), front ^ 7])
        k = (d > proj[path[1]]).astype(np.int64) + (d > proj[path[2]])  # the edge crossed
        pa = crossing(path[k], path[k + 1], every)
        # a plane off the box, or touching it at an end: that end (no area)
        pa[d <= proj[front]] = corners[front]
        pa[d >= proj[front ^ 7]] = corners[front ^ 7]
        out[:, 2 * a] = pa
        q0, q1 = front ^ (1 << b), path[2]  # the edge between paths a and a + 1
        r0, r1 = proj[q0], proj[q1]
        crosses = (d >= r0) & (d <= r1) & (r1 > r0)  # an end too: a plane along an edge
        q = crossing(np.full(len(d), q0), np.full(len(d), q1), crosses)
        out[:, 2 * a + 1] = np.where(crosses[:, None], q, pa)
    return out


def cut_fans(normal, distances, lo, hi) -> np.ndarray:
    """What slice.vert draws for each plane: ``(N, 12, 3)`` float32, the fan of 4 triangles
    ``(0, j, j + 1)`` over the CPU's polygon (:func:`_polygons`: its 3 to 6 distinct vertices by
    angle about their centroid), the vertex past the last repeated (triangles of no area); a
    plane that misses the box repeats :func:`cut_polygons`' first vertex."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    d = np.asarray(distances, dtype=np.float64)
    rows, counts = _polygons(np.asarray(normal, dtype=np.float64), d, hi - lo, (lo, hi))
    rows = rows.astype(np.float32)
    start = np.cumsum(counts) - counts
    pick = start[:, None] + np.minimum(_FAN[None, :], np.maximum(counts, 1)[:, None] - 1)
    out = rows[np.minimum(pick, max(len(rows) - 1, 0))] if len(rows) else np.zeros((len(d), 12, 3))
    empty = counts < 3
    if empty.any():
        out[empty] = cut_polygons(normal, d[empty], lo, hi)[:, :1].astype(np.float32)
    return out.astype(np.float32)


def crossing_bounds(normal, distances, lo, hi, clip: np.ndarray, size):
    """Per plane, the pixel rectangle of its polygon's vertices (where it crosses the edges of
    the box ``[lo, hi]``) projected through ``clip`` onto a ``size = (W, H)`` raster: ``(lo,
    hi)``, each ``(N, 2)``; ``inf`` and ``-inf`` for a plane that misses the box. From the
    ``(12, N)`` edge parameters alone, no polygon: a point's projection is linear in its
    parameter along its edge."""
    p0, diff, a, den, parallel = _edge_frame(np.asarray(normal, dtype=np.float64), None, (lo, hi))
    t = (np.asarray(distances, dtype=np.float64)[None, :] - a[:, None]) / den[:, None]
    valid = (~parallel)[:, None] & (t >= -_EPS) & (t <= 1 + _EPS)
    t = np.clip(t, 0.0, 1.0)
    m = np.asarray(clip, dtype=np.float64)[[0, 1, 3]]
    base, step = p0 @ m[:, :3].T + m[:, 3], diff @ m[:, :3].T  # (12, 3): x, y, w
    w = base[:, 2, None] + t * step[:, 2, None]
    # x and y at once, (12, 2, N): each element's arithmetic as one coordinate at a time
    scale = np.asarray(size, dtype=np.float64)[None, :, None]
    px = (
        (base[:, :2, None] + t[:, None, :] * step[:, :2, None]) / w[:, None, :] * 0.5 + 0.5
    ) * scale
    keep = valid[:, None, :]
    lo = np.where(keep, px, np.inf).min(axis=0).T
    hi = np.where(keep, px, -np.inf).max(axis=0).T
    return lo, hi


def _edge_frame(normal: np.ndarray, extents, bounds=None):
    """The box edges' start points ``p0`` and directions ``p1 - p0`` ``(12, 3)``, the offsets
    ``a`` of their start points along ``normal``, the divisors of the edge parameter and which
    edges are parallel to the planes (:func:`_edge_hits` computes the same values)."""
    c = _corners(extents, bounds)
    p0, p1 = c[BOX_EDGES[:, 0]], c[BOX_EDGES[:, 1]]
    a, b = p0 @ normal, p1 @ normal  # (12,)
    denom = b - a
    parallel = np.abs(denom) < _EPS
    return p0, p1 - p0, a, np.where(parallel, 1.0, denom), parallel


def _polygons_sorted(normal, distances, extents, bounds):
    """:func:`_stack`'s polygons the way it always computed them: all slices at once through
    ``(N, 12, 3)`` arrays, with the de-duplication of points at box corners.

    Returns the ordered points ``(N, 12, 3)`` (the kept ones first) and their counts."""
    pts, valid = _edge_hits(normal, distances, extents, bounds)
    ordered, count = _order(normal, pts, valid)
    # A plane through a box corner meets it on several edges: after the angular sort the copies
    # are neighbours (or first and last). Drop them so each slice has its 3..6 vertices.
    slot = np.arange(pts.shape[1])[None, :]
    live = slot < count[:, None]
    tol = 1e-9 * float(np.max(extents))
    dup = np.zeros_like(live)
    dup[:, 1:] = np.linalg.norm(ordered[:, 1:] - ordered[:, :-1], axis=-1) < tol
    last = np.take_along_axis(ordered, np.maximum(count - 1, 0)[:, None, None], axis=1)[:, 0]
    wrap = (np.linalg.norm(last - ordered[:, 0], axis=-1) < tol) & (count > 1)
    dup[np.arange(len(count)), np.maximum(count - 1, 0)] |= wrap
    keep = live & ~dup
    order = np.argsort(~keep, axis=1, kind="stable")
    ordered = np.take_along_axis(ordered, order[..., None], axis=1)
    return ordered, keep.sum(axis=1)


def _polygons(normal, distances, extents, bounds):
    """Each slice's polygon vertices, ordered: ``(M, 3)`` float64 rows, slice by slice, and the
    count of each slice (the values :func:`_polygons_sorted` gives, bit for bit).

    A plane that crosses every edge it meets at least ``delta`` (a few de-duplication
    tolerances) away from the edge's ends has its points at least that far apart, so nothing is
    de-duplicated and its polygon is its points in angular order: those "generic" planes take a
    short path through ``(12, N)`` arrays and only the valid points. The arithmetic is the same
    operation for operation: a sum over axis 0 of a ``(12, N)`` array adds in the same order as
    one over axis 1 of ``(N, 12, 3)``, and BLAS gives each row of a matrix-vector product the
    same bits wherever it sits in a matrix of two rows or more. The planes near a corner take
    the full path (:func:`_polygons_sorted`).
    """
    n_planes = len(distances)
    p0, diff, a, den, parallel = _edge_frame(normal, extents, bounds)
    t = (distances[None, :] - a[:, None]) / den[:, None]  # (12, N)
    valid = (~parallel)[:, None] & (t >= -_EPS) & (t <= 1 + _EPS)
    c = _corners(extents, bounds)
    shortest = float(np.min(c[7] - c[0]))  # the shortest edge
    delta = 4e-9 * float(np.max(extents)) / shortest if shortest > 0 else np.inf
    if delta < 0.25:
        generic = ~np.any(valid & (np.abs(t - 0.5) > 0.5 - delta), axis=0)
    else:
        generic = np.zeros(n_planes, dtype=bool)
    counts = np.zeros(n_planes, dtype=np.int64)
    parts: list[tuple[np.ndarray, np.ndarray]] = []  # (slice numbers, their rows)
    gen = np.flatnonzero(generic)
    if len(gen) == n_planes:
        tg, vg = np.clip(t, 0.0, 1.0), valid
    else:
        tg, vg = np.clip(t[:, gen], 0.0, 1.0), valid[:, gen]
    n = len(gen)
    flat = np.flatnonzero(vg)  # the valid points, edge by edge: edge * n + slice
    if len(flat) >= 2:
        which = flat % n
        cnt = vg.sum(axis=0)
        w = vg.astype(np.float64)
        xyz = [p0[:, k, None] + tg * diff[:, k, None] for k in range(3)]  # (12, n) each
        inv = np.maximum(cnt, 1)
        rel = np.stack(
            [x.take(flat) - ((x * w).sum(axis=0) / inv).take(which) for x in xyz], axis=1
        )
        u, v = _plane_basis(normal)
        angle = np.full((12, n), np.inf)
        angle.put(flat, np.arctan2(rel @ v, rel @ u))
        order = np.argsort(angle.T, axis=1, kind="stable")  # (n, 12) edge numbers
        slot = (order * n + np.arange(n)[:, None])[np.arange(12)[None, :] < cnt[:, None]]
        counts[gen] = cnt
        parts.append((gen, np.stack([x.take(slot) for x in xyz], axis=1)))
    else:
        generic[:] = False
    rest = np.flatnonzero(~generic)
    if len(rest):
        ordered, cnt = _polygons_sorted(normal, distances[rest], extents, bounds)
        counts[rest] = cnt
        parts.append((rest, ordered[np.arange(12)[None, :] < cnt[:, None]]))
    if len(parts) == 1:
        return parts[0][1], counts
    rows = np.empty((int(counts.sum()), 3))
    start = np.cumsum(counts) - counts
    for which, r in parts:
        c_w = counts[which]
        rows[np.repeat(start[which] - (np.cumsum(c_w) - c_w), c_w) + np.arange(len(r))] = r
    return rows, counts


def _fan_local(counts: np.ndarray):
    """The fans ``(0, j, j + 1)`` of polygons with ``counts`` vertices each (none for fewer
    than 3): for each fan vertex, 3 per triangle, polygon after polygon, its polygon and its
    vertex number there."""
    tris = np.maximum(counts - 2, 0)
    owner = np.repeat(np.arange(len(counts)), tris)
    j = np.arange(1, len(owner) + 1) - np.repeat(np.cumsum(tris) - tris, tris)
    return np.repeat(owner, 3), np.stack([np.zeros_like(j), j, j + 1], axis=1).ravel()


def _fan(counts: np.ndarray) -> np.ndarray:
    """Indices of the fans of polygons stored one after another with ``counts`` vertices each
    (:func:`_fan_local`)."""
    tris = np.maximum(counts - 2, 0)
    start = np.cumsum(counts) - counts
    zero = np.repeat(start, tris)
    j = zero + np.arange(1, len(zero) + 1) - np.repeat(np.cumsum(tris) - tris, tris)
    return np.stack([zero, j, j + 1], axis=1).ravel()


def _stack(
    normal,
    distances,
    spacing,
    front_to_back,
    extents,
    bounds=None,
    planes=None,
    margin=0.0,
    span=None,
) -> SliceStack:
    normal = np.asarray(normal, dtype=np.float64)
    extents = np.asarray(extents, dtype=np.float64)
    distances = np.asarray(distances, dtype=np.float64)
    if span is not None and planes is None:  # cut in slice.vert: no vertices, a fan a slice
        first = np.arange(len(distances) + 1, dtype=np.int64) * FAN_VERTICES
        box = _grown(extents, bounds, 0.0)
        return SliceStack(
            normal, distances, float(spacing), front_to_back, None, None, first, box, margin, span
        )
    if planes is None:
        rows, counts = _polygons(normal, distances, extents, bounds)
    else:  # polygons for these planes only (increasing); the others get none
        planes = np.unique(np.asarray(planes, dtype=np.int64))
        rows, some = _polygons(normal, distances[planes], extents, bounds)
        counts = np.zeros(len(distances), dtype=np.int64)
        counts[planes] = some
    # Fan (0, j, j+1) over each slice's kept points (up to 6 after de-duplication; the fan allows
    # all 12 edge points so near-coincident points never drop a sliver).
    verts = rows.astype(np.float32).take(_fan(counts), axis=0)
    per_slice = 3 * np.maximum(counts - 2, 0)
    first = np.concatenate([[0], np.cumsum(per_slice)]).astype(np.int64)
    ids = np.repeat(np.arange(len(distances), dtype=np.int32), per_slice)
    return SliceStack(
        normal, distances, float(spacing), front_to_back, verts, ids, first, bounds, margin
    )


def brick_stack(stack: SliceStack, extents, cells: np.ndarray) -> SliceStack:
    """``stack`` with each slice's polygon cut into one piece per cell of ``cells``
    (``(K, 2, 3)`` world boxes that partition space, :func:`mspp.bricks.brick_cells`; the
    pieces in cells not given are dropped): the pieces of slice ``k`` are consecutive, so a run
    of slices is still one vertex range, and pieces of neighbouring cells share their edges bit
    for bit (the same box edges, the same arithmetic), so no pixel is drawn twice or missed.
    The planes and everything else stay those of ``stack`` (ALGORITHMS.md §9)."""
    ext = np.asarray(extents, dtype=np.float64)
    cut = _grown(ext, stack.bounds, 0.0)
    verts, ids = [], []
    for lo, hi in np.asarray(cells, dtype=np.float64):
        a, b = np.maximum(lo, cut[0]), np.minimum(hi, cut[1])
        if np.any(a >= b):
            continue
        # only the planes that cross the cell (its corners' extent along the normal, with the
        # edge test's tolerance to spare)
        centre, half = 0.5 * (a + b) @ stack.normal, 0.5 * (b - a) @ np.abs(stack.normal)
        tol = 1e-6 * float(np.max(ext))
        which = np.flatnonzero(np.abs(stack.distances - centre) <= half + tol)
        if not len(which):
            continue
        rows, some = _polygons(stack.normal, stack.distances[which], ext, (a, b))
        if not len(rows):
            continue
        verts.append(rows.astype(np.float32).take(_fan(some), axis=0))
        per = 3 * np.maximum(some - 2, 0)
        ids.append(np.repeat(which.astype(np.int32), per))
    if verts:
        v, s = np.concatenate(verts), np.concatenate(ids)
    else:
        v, s = np.zeros((0, 3), np.float32), np.zeros(0, np.int32)
    # triangles stay whole: sort them (not vertices) by slice, cells in order within a slice
    order = np.argsort(s[::3], kind="stable")
    tri = (3 * order[:, None] + np.arange(3)[None, :]).ravel()
    v, s = v[tri], s[tri]
    per_slice = np.bincount(s, minlength=stack.count)
    first = np.concatenate([[0], np.cumsum(per_slice)]).astype(np.int64)
    return SliceStack(
        stack.normal,
        stack.distances,
        stack.spacing,
        stack.front_to_back,
        np.ascontiguousarray(v),
        np.ascontiguousarray(s),
        first,
        stack.bounds,
        stack.margin,
    )


def _grown(extents, bounds, distance: float):
    """``bounds`` (None: the box) grown by ``distance`` on every side."""
    half = 0.5 * np.asarray(extents, dtype=np.float64)
    cut = (-half, half) if bounds is None else bounds
    return (np.asarray(cut[0]) - distance, np.asarray(cut[1]) + distance)


def _polygon_bounds(normal, extents, bounds, reach: float, rasters):
    """The box the slice polygons are cut from and how far it is grown: ``bounds`` (None: the
    box) grown by ``reach`` (pre-integrated slabs, :func:`slab_reach`), then by the largest
    :func:`raster_margin` of ``rasters``; unchanged (and margin 0) when neither applies."""
    margin = reach
    if margin > 0:
        bounds = _grown(extents, bounds, margin)
    if len(rasters):
        cut = _grown(extents, bounds, 0.0)
        grow = raster_margins(rasters, normal, cut)
        bounds = _grown(extents, cut, grow)
        margin += grow
    return bounds, margin


def view_aligned_stack(
    wv,
    extents,
    count: int,
    box=None,
    bounds=None,
    slab: float = 0.0,
    rasters=(),
    cut: bool = False,
) -> SliceStack:
    """``count`` planes perpendicular to ``wv``, back-to-front (ALGORITHMS.md §3), spanning
    the sub-box ``box`` (a crop; None: the whole box), their polygons cut from ``bounds``
    grown by ``slab`` plane spacings (:func:`slab_reach`; recorded as the margin) and by the
    largest :func:`raster_margin` of ``rasters`` (as :func:`half_angle_stack`; ``cut`` as
    there)."""
    wv = np.asarray(wv, dtype=np.float64)
    wv = wv / np.linalg.norm(wv)
    d_min, dh = _slice_span(wv, extents, count, box)
    d = d_min + (np.arange(count) + 0.5) * dh
    bounds, margin = _polygon_bounds(wv, extents, bounds, slab * dh, rasters)
    span = (d_min, dh, True) if cut else None
    return _stack(wv, d[::-1].copy(), dh, False, extents, bounds, None, margin, span)


def slab_reach(normal, extents, eye=None, view=None, light_position=None, light=None) -> float:
    """How far, in plane spacings, a pre-integrated slab (from a plane to the next along a ray)
    reaches: ``1 / |cos|`` of the steepest ray against the unit ``normal``, over the eye's rays
    (from ``eye`` through the box's corners, or along ``view`` if orthographic) and the light's
    (from ``light_position``, or along ``light``), with a tenth to spare (between corners a
    perspective ray may be a little steeper). Slice polygons cut from the box grown by that
    many spacings hold every plane point whose slab reaches into the box (common.glsl,
    kept_segment), also where it enters the box between two planes."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    corners = box_corners(extents)
    rays = []
    for origin, direction in ((eye, view), (light_position, light)):
        if origin is not None:
            rays.append(corners - np.asarray(origin, dtype=np.float64))
        elif direction is not None:
            rays.append(np.asarray(direction, dtype=np.float64)[None, :])
    if not rays:
        return 0.0
    r = np.concatenate(rays)
    cos = np.abs(r @ n) / np.linalg.norm(r, axis=1)
    return 1.1 / max(float(cos.min()), 0.05)


MIN_LIGHT_COSINE = 0.5
"""A point light's slice normal keeps every light ray within 60 degrees of it where the light
is far enough for that (:func:`point_light_direction`)."""


def check_point_light(position, extents) -> None:
    """Raise :class:`InputError` unless ``position`` lies outside the box's bounding sphere
    (inside it, no slice order has every light ray crossing the slices in increasing order)."""
    radius = 0.5 * float(np.linalg.norm(extents))
    dist = float(np.linalg.norm(position))
    if dist <= radius * (1 + 1e-6):
        raise InputError(
            f"point light at distance {dist:.3g} from the volume centre is inside the volume's"
            f" bounding sphere (radius {radius:.3g}); move it further out"
        )


def point_light_direction(wv, position, extents) -> tuple[np.ndarray, bool]:
    """The slice normal ``h`` for a point light at ``position`` and the eye compositing order.

    Starts from the half-angle vector between ``wv`` and the direction ``wc`` from the light to
    the box centre (:func:`half_angle_direction`), and turns it towards ``wc`` only as far as
    needed for every box corner ``x`` to satisfy ``dot(h, x - p) > 0`` with every light ray
    within 60 degrees of ``h`` (or, for a light so close that no normal does that, as close to
    it as ``h = wc`` gets). Then every light ray crosses the slice planes in increasing order,
    so processing the slices in increasing order carries the light correctly. ``h = wc`` always
    qualifies for a light outside the bounding sphere (:func:`check_point_light`).
    """
    p = np.asarray(position, dtype=np.float64)
    check_point_light(p, extents)
    wc = -p / np.linalg.norm(p)
    h0, front_to_back = half_angle_direction(wv, wc)
    rays = box_corners(extents) - p
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    need = min(MIN_LIGHT_COSINE, float((rays @ wc).min()))
    # Along the great circle from h0 to wc the worst ray's cosine is continuous and reaches
    # `need` at wc: take the first of a fine sweep that satisfies it.
    for t in np.linspace(0.0, 1.0, 257):
        h = (1 - t) * h0 + t * wc
        h /= np.linalg.norm(h)
        if float((rays @ h).min()) >= need * (1 - 1e-9):
            return h, front_to_back
    return wc, front_to_back


def half_angle_stack(
    wv,
    wl,
    extents,
    count: int,
    bounds=None,
    light_position=None,
    planes=None,
    rasters=(),
    box=None,
    slab: float = 0.0,
    cut: bool = False,
) -> SliceStack:
    """``count`` planes perpendicular to the half-angle vector, nearest the light first (§4).

    The planes span the box, or the sub-box ``box = (lo, hi)`` (a crop). ``bounds = (lo, hi)``
    cuts the polygons from that sub-box only (empty-space skipping, clipping: the planes stay
    those of the box). With ``light_position`` (a point light) the normal is
    :func:`point_light_direction`'s and ``wl`` is not used. ``planes`` (indices) limits the
    polygons to those planes, for a method that draws no slice polygons (fused MSPP needs the
    first and last of each group, for its slabs' covers); the others have none. ``rasters``:
    ``(clip matrix, (W, H))`` of each rasterisation the polygons go through; the polygons are
    then cut from the box (or ``bounds``) grown by the largest :func:`raster_margin` of them,
    recorded as :attr:`SliceStack.margin` (the fragments outside the box are to be discarded).
    ``slab``: the box (or ``bounds``) is grown by that many plane spacings first
    (:func:`slab_reach`, for pre-integrated slabs that enter the box between two planes).
    ``cut``: the polygons are left to the vertex shader (:attr:`SliceStack.cut`,
    :func:`cut_polygons`) unless ``planes`` asks for some.
    """
    if light_position is None:
        h, front_to_back = half_angle_direction(wv, wl)
    else:
        h, front_to_back = point_light_direction(wv, light_position, extents)
    d_min, dh = _slice_span(h, extents, count, box)
    d = d_min + (np.arange(count) + 0.5) * dh
    bounds, margin = _polygon_bounds(h, extents, bounds, slab * dh, rasters)
    span = (d_min, dh, False) if cut else None
    return _stack(h, d, dh, front_to_back, extents, bounds, planes, margin, span)


def light_matrix(
    wl: np.ndarray,
    extents: np.ndarray,
    margin: float = 1.01,
    points=None,
    depth_pad: float = 0.0,
) -> np.ndarray:
    """World -> light clip: orthographic along ``wl`` covering the box's shadow (§4).

    The light plane is square (isotropic texels), centred on the box's projection, slightly
    larger than the projection so bilinear reads at the edge stay inside. ``points`` (k, 3)
    replaces the box corners as what the projection must cover. The depth range reaches
    ``depth_pad`` further on both sides (slice polygons beyond the box, pre-integration).
    """
    wl = np.asarray(wl, dtype=np.float64)
    wl = wl / np.linalg.norm(wl)
    helper = np.array([0.0, 1.0, 0.0]) if abs(wl[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = _cross(helper, wl)
    u /= np.linalg.norm(u)
    v = _cross(wl, u)
    c = box_corners(extents) if points is None else np.asarray(points, dtype=np.float64)
    pu, pv, pd = c @ u, c @ v, c @ wl
    cu, cv, cd = (pu.max() + pu.min()) / 2, (pv.max() + pv.min()) / 2, (pd.max() + pd.min()) / 2
    half = margin * max(pu.max() - pu.min(), pv.max() - pv.min()) / 2
    half_d = margin * (pd.max() - pd.min()) / 2 + depth_pad
    m = np.zeros((4, 4))
    m[0, :3], m[0, 3] = u / half, -cu / half
    m[1, :3], m[1, 3] = v / half, -cv / half
    m[2, :3], m[2, 3] = wl / half_d, -cd / half_d
    m[3, 3] = 1.0
    return m


def point_light_matrix(
    position, points, margin: float = 1.01, depth_pad: float = 0.0
) -> np.ndarray:
    """World -> light clip: a perspective projection from ``position`` covering ``points``.

    The view axis points from the light to the centre of the points' bounding box; the
    (square) frustum is centred on the points' projection and slightly larger, like
    :func:`light_matrix`'s plane. Every point must lie in front of the light. The depth
    range reaches ``depth_pad`` further on both sides (near stays in front of the light).
    """
    p = np.asarray(position, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    f = 0.5 * (pts.min(axis=0) + pts.max(axis=0)) - p
    f /= np.linalg.norm(f)
    helper = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = _cross(f, helper)
    u /= np.linalg.norm(u)
    v = _cross(u, f)
    rel = pts - p
    x, y, z = rel @ u, rel @ v, rel @ f
    if z.min() <= 1e-9:
        raise InputError("a point light's projection needs everything in front of the light")
    a, b = x / z, y / z
    ca, cb = (a.max() + a.min()) / 2, (b.max() + b.min()) / 2
    half = margin * max(a.max() - a.min(), b.max() - b.min()) / 2
    near = max(z.min() / margin - depth_pad, 0.5 * z.min() / margin)
    far = z.max() * margin + depth_pad
    m = np.zeros((4, 4))
    m[0, :3] = (u - ca * f) / half
    m[1, :3] = (v - cb * f) / half
    m[2, :3] = f * (far + near) / (far - near)
    m[3, :3] = f
    m[:, 3] = -m[:, :3] @ p
    m[2, 3] -= 2 * far * near / (far - near)
    return m


def light_texel_size(light_vp: np.ndarray, size: int, at=(0.0, 0.0, 0.0)) -> float:
    """World size of one light-buffer texel (of ``size x size``) at the point ``at``,
    across the light's ray there (for a perspective light it grows with the distance)."""
    at = np.asarray(at, dtype=np.float64)
    clip = light_vp @ np.r_[at, 1.0]
    # d(ndc.x)/d(world) along the row's direction, at `at`: (row0 * w - row3 * x) / w^2
    grad = (light_vp[0, :3] * clip[3] - light_vp[3, :3] * clip[0]) / clip[3] ** 2
    return 2.0 / (size * float(np.linalg.norm(grad)))


def raster_margin(clip: np.ndarray, size, normal, box, pixels: float = 0.25) -> float:
    """How far (world units) to grow the box that slice polygons are cut from so that their
    rasterisation through ``clip`` onto a ``size = (W, H)`` raster covers every pixel centre
    whose ray meets the plane inside ``box = (lo, hi)``, with ``pixels`` to spare.

    A rasteriser snaps vertices to its sub-pixel grid (1/256 pixel on llvmpipe, 1/16 at
    GL's minimum), so a polygon cut exactly from the box covers or misses the pixel centres
    within that distance of its edges as the rounding falls; a sample there sits on the box's
    face, and taking it or not changes the pixel by that whole sample. Cut from a box grown by
    this margin, the polygons cover those pixels for sure, and the fragment shaders keep the
    samples inside the box by the test fused MSPP's rays use (``CLIP``, common.glsl).

    The margin is ``pixels`` over the smallest stretch (pixels per world unit) of directions
    in the plane at the box's corners; capped at 1% of the box where the plane is nearly
    edge-on or the box reaches behind the eye.
    """
    return raster_margins([(clip, size)], normal, box, pixels)


def raster_margins(rasters, normal, box, pixels: float = 0.25) -> float:
    """The largest :func:`raster_margin` of ``rasters``, a sequence of ``(clip, size)``, the
    same bits as ``max(raster_margin(clip, size, normal, box) ...)``. Each raster's eight
    corners are worked in Python floats: in NumPy, some 30 calls on arrays of eight cost a
    frame more than their arithmetic."""
    lo = [float(x) for x in box[0]]
    hi = [float(x) for x in box[1]]
    cap = 0.01 * max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    corners = [
        (hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2])
        for i in range(8)
    ]
    u, v = _plane_basis_floats([float(x) for x in normal])
    out = None
    for clip, size in rasters:
        m = _margin(np.asarray(clip, dtype=np.float64).tolist(), size, corners, u, v, cap, pixels)
        out = m if out is None else max(out, m)
    return out


def _plane_basis_floats(n: list[float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """:func:`_plane_basis` in Python floats (the same vectors to rounding)."""
    norm = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    n0, n1, n2 = n[0] / norm, n[1] / norm, n[2] / norm
    h0, h1, h2 = (1.0, 0.0, 0.0) if abs(n0) < 0.9 else (0.0, 1.0, 0.0)
    u0, u1, u2 = h1 * n2 - h2 * n1, h2 * n0 - h0 * n2, h0 * n1 - h1 * n0
    norm = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    u0, u1, u2 = u0 / norm, u1 / norm, u2 / norm
    return (u0, u1, u2), (n1 * u2 - n2 * u1, n2 * u0 - n0 * u2, n0 * u1 - n1 * u0)


def _margin(clip, size, corners, u, v, cap: float, pixels: float) -> float:
    """:func:`raster_margin` of one raster: ``clip`` as nested lists, the box's ``corners``
    and the plane's basis ``u, v`` as floats (eight corners' 2 x 2 maps are cheaper in
    Python floats than in NumPy calls on arrays of eight)."""
    r0, r1, _, r3 = clip
    sx, sy = 0.5 * float(size[0]), 0.5 * float(size[1])
    u0, u1, u2 = u
    v0, v1, v2 = v
    stretch = []
    for x, y, z in corners:
        w = r3[0] * x + r3[1] * y + r3[2] * z + r3[3]
        if w <= 1e-9:  # the box reaches behind the eye
            return cap
        c0 = r0[0] * x + r0[1] * y + r0[2] * z + r0[3]
        c1 = r1[0] * x + r1[1] * y + r1[2] * z + r1[3]
        # d(ndc)/d(world) in pixels per world unit: (row_i * w - row_3 * clip_i) / w^2
        w2 = w * w
        j00 = (r0[0] * w - c0 * r3[0]) / w2 * sx
        j01 = (r0[1] * w - c0 * r3[1]) / w2 * sx
        j02 = (r0[2] * w - c0 * r3[2]) / w2 * sx
        j10 = (r1[0] * w - c1 * r3[0]) / w2 * sy
        j11 = (r1[1] * w - c1 * r3[1]) / w2 * sy
        j12 = (r1[2] * w - c1 * r3[2]) / w2 * sy
        # the corner's map of the plane onto the raster, columns (a0, a1) and (b0, b1), and
        # its smaller singular value in closed form
        a0, a1 = j00 * u0 + j01 * u1 + j02 * u2, j10 * u0 + j11 * u1 + j12 * u2
        b0, b1 = j00 * v0 + j01 * v1 + j02 * v2, j10 * v0 + j11 * v1 + j12 * v2
        frob = (a0 * a0 + a1 * a1) + (b0 * b0 + b1 * b1)
        det = a0 * b1 - a1 * b0
        denom = frob + math.sqrt(max(frob * frob - 4.0 * det * det, 0.0))
        # denom 0: a, b and so det all 0, which NumPy's 0 / 0 makes NaN (max and sqrt keep it)
        small = 2.0 * det * det / denom if denom else math.nan
        stretch.append(math.sqrt(max(small, 0.0)))
    least = math.nan if any(s != s for s in stretch) else min(stretch)
    return cap if least * cap <= pixels else pixels / least


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Indices of the 2-D convex hull of ``points`` ``(k, 2)``, counter-clockwise
    (Andrew's monotone chain; collinear points dropped)."""
    pts = np.asarray(points, dtype=np.float64)
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    if len(order) < 3:
        return order

    def half(idx):
        chain: list[int] = []
        for i in idx:
            while len(chain) >= 2:
                o, a = pts[chain[-2]], pts[chain[-1]]
                b = pts[i]
                if (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]) > 0:
                    break
                chain.pop()
            chain.append(int(i))
        return chain

    lower, upper = half(order), half(order[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=np.int64)


def slab_points(stack: SliceStack, start: int, stop: int, extents) -> np.ndarray:
    """World points whose convex hull is the part of the box between slices ``start`` and
    ``stop - 1``: both slice polygons and the box corners between their planes."""
    a, b = stack.first[start], stack.first[start + 1]
    c, d = stack.first[stop - 1], stack.first[stop]
    pts = [stack.vertices[a:b], stack.vertices[c:d]]
    lo, hi = sorted((stack.distances[start], stack.distances[stop - 1]))
    corners = _corners(extents, stack.bounds)
    proj = corners @ stack.normal
    pts.append(corners[(proj > lo) & (proj < hi)])
    return np.concatenate(pts).astype(np.float64)


def _cover(p: np.ndarray, clip: np.ndarray, margin: float) -> np.ndarray | None:
    """Triangles (k, 2) in NDC covering the projection of points ``p`` (k, 3), grown by
    ``margin``; the full screen when a point reaches behind the eye; None when degenerate.

    The sequential definition of one cover: :func:`slab_hulls` and :func:`band_covers` compute
    the same for all groups at once and call this where their hulls are not sure of that."""
    full = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    h = np.c_[p, np.ones(len(p))] @ clip.T
    if np.any(h[:, 3] <= 1e-9):
        return full
    ndc = h[:, :2] / h[:, 3:4]
    if margin > 0:
        shift = margin * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.float64)
        ndc = (ndc[:, None, :] + shift[None]).reshape(-1, 2)
    hull = ndc[convex_hull_2d(ndc)]
    if len(hull) < 3:
        return None
    k = np.arange(1, len(hull) - 1)
    return hull[np.stack([np.zeros_like(k), k, k + 1], axis=1).reshape(-1)]


_TOL = 1e-9
"""Relative tolerance under which the vectorised hulls call a configuration degenerate (an
angle in radians, a length relative to the point set's size) and leave it to the sequential
algorithm."""


@functools.lru_cache(maxsize=64)
def _pair_masks(k: int) -> tuple[np.ndarray, np.ndarray]:
    """``(k, k)`` masks: ``[i, j]`` for ``j != i`` and for ``j < i``."""
    j = np.arange(k)
    return j[None, :] != j[:, None], j[None, :] < j[:, None]


def _convex_hulls(p: np.ndarray, live: np.ndarray):
    """Convex hulls of ``G`` padded point sets at once (the vertices :func:`convex_hull_2d`
    keeps).

    Parameters
    ----------
    p : numpy.ndarray, shape (G, K, 2)
        Points; those not ``live`` are padding (any finite values).
    live : numpy.ndarray, shape (G, K), bool

    Returns
    -------
    hull : numpy.ndarray, shape (G, K), int64
        Each set's hull vertices counter-clockwise from its lexicographically smallest point
        (x, then y), then padding; collinear points are dropped, duplicates kept once.
    size : numpy.ndarray, shape (G,), int64
        The number of hull vertices (1 for a single point, 2 for a segment).
    sound : numpy.ndarray, shape (G,), bool
        False where the set comes within a rounding-size tolerance of a tie (points
        near-coincident, a point near the line through two others other than exactly on a
        horizontal or vertical hull edge): the floating-point sequential algorithm may decide
        those either way, so the caller hands them to it. Elsewhere ``hull`` is the exact hull
        of the given points, which is what the sequential algorithm returns.
    scale : numpy.ndarray, shape (G,)
        The largest coordinate magnitude of each set.

    Notes
    -----
    Seen from a point, the angles of the directions to all the others, measured from the
    direction to the centroid, span less than a half-turn exactly when the point is a hull
    vertex (the centroid lies inside the hull, so inside the vertex's cone; a point that is no
    vertex has directions in no open half-plane). The most clockwise of them is the next vertex
    counter-clockwise (the farthest of several exactly on one horizontal or vertical line).
    The vertices are ordered by their angle about the centroid, and that order must agree with
    those successors.
    """
    g_count, k_count = live.shape
    other, lower = _pair_masks(k_count)
    gi, ii = np.arange(g_count)[:, None], np.arange(k_count)[None, :]
    x, y = p[..., 0], p[..., 1]
    dx = x[:, None, :] - x[:, :, None]  # [g, i, j] = x_j - x_i
    dy = y[:, None, :] - y[:, :, None]
    span = np.abs(dx) + np.abs(dy)
    twin = (span == 0) & live[:, None, :] & lower
    if twin.any():  # exact duplicates: keep the first copy
        live = live & ~np.any(twin, axis=2)
    pair = live[:, :, None] & live[:, None, :] & other
    scale = np.max(np.where(live, np.maximum(np.abs(x), np.abs(y)), 0.0), axis=1)
    close = pair & (span <= _TOL * scale[:, None, None])
    sound = ~np.any(close, axis=(1, 2)) if close.any() else np.ones(g_count, dtype=bool)
    total = live.sum(axis=1)
    n = np.where(live, total[:, None] - 1, 0)  # directions seen from each point
    inv = 1.0 / np.maximum(total, 1)
    cx = np.where(live, x, 0.0).sum(axis=1) * inv
    cy = np.where(live, y, 0.0).sum(axis=1) * inv
    phi = np.arctan2(cy[:, None] - y, cx[:, None] - x)  # towards the centroid
    rel = np.arctan2(dy, dx) - phi[..., None]  # in [-2 pi, 2 pi]: wrap into [-pi, pi)
    rel = np.where(rel >= np.pi, rel - 2 * np.pi, np.where(rel < -np.pi, rel + 2 * np.pi, rel))
    succ = np.argmin(np.where(pair, rel, np.inf), axis=2)
    pred = np.argmax(np.where(pair, rel, -np.inf), axis=2)
    lo = rel[gi, ii, succ]
    width = rel[gi, ii, pred] - lo
    vertex = live & ((n == 0) | (width < np.pi - _TOL))
    border = live & (n > 0) & ~vertex & (width <= np.pi + _TOL)
    if border.any():  # exactly on a horizontal or vertical edge between two others: dropped
        exact = ((dx[gi, ii, succ] == 0) & (dx[gi, ii, pred] == 0)) | (
            (dy[gi, ii, succ] == 0) & (dy[gi, ii, pred] == 0)
        )
        sound &= ~np.any(border & ~exact, axis=1)
    # several points (nearly) in the successor's direction: the farthest, if exactly on an axis
    near = pair & (rel - lo[..., None] < _TOL) & vertex[..., None]
    if np.count_nonzero(near) > np.count_nonzero(vertex & (n > 0)):
        tied = near.sum(axis=2) > 1
        axis_line = (rel == lo[..., None]) & ((dx == 0) | (dy == 0))
        sound &= ~np.any(tied & np.any(near & ~axis_line, axis=2), axis=1)
        succ = np.where(tied, np.argmax(np.where(near, span, -1.0), axis=2), succ)
    # counter-clockwise about the centroid, from the lexicographically smallest point
    size = vertex.sum(axis=1)
    hull = np.argsort(np.where(vertex, np.arctan2(y - cy[:, None], x - cx[:, None]), np.inf), 1)
    xm = np.where(live, x, np.inf)
    low = live & (xm == xm[gi[:, 0], np.argmin(xm, axis=1)][:, None])
    first = np.argmin(np.where(low, y, np.inf), axis=1)
    at = np.argmax(hull == first[:, None], axis=1)
    slot = ii
    hull = hull[gi, (slot + at[:, None]) % np.maximum(size, 1)[:, None]]
    nxt = hull[gi, np.where(slot + 1 < size[:, None], slot + 1, 0)]
    wrong = (slot < size[:, None]) & (succ[gi, hull] != nxt) & (size[:, None] > 1)
    if wrong.any():
        sound &= ~np.any(wrong, axis=1)
    sound &= vertex[gi[:, 0], first] | (size == 0)
    return hull, size, sound, scale


# Margin shifts as _cover makes them; the diamond's corners right, up, left, down (counter-
# clockwise) are its rows 0, 2, 1, 3.
_SHIFTS = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.float64)
_DIAMOND = np.array([0, 2, 1, 3])
_FULL_SCREEN = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], dtype=np.float64)


def _covers(ndc: np.ndarray, live: np.ndarray, margin: np.ndarray):
    """Fans of the hulls of padded NDC point sets ``(G, K, 2)``, each grown by its ``margin``
    ``(G,)`` as :func:`_cover` grows them: the hull of each point shifted by ``+-margin`` along
    both axes (none where the margin is not positive).

    That hull is the Minkowski sum of the points' hull and the diamond of the shifts, whose
    vertices pair each hull vertex with the diamond corners whose normal cones overlap its own:
    the outward normal of a hull edge lies in one corner's quarter-turn sector (exactly decided
    by comparing ``|e_x|`` and ``|e_y|``), and a vertex takes the corners from its incoming
    edge's sector to its outgoing edge's, counter-clockwise. It starts, as :func:`_cover`'s
    does, at its lexicographically smallest vertex. An edge within a tolerance of a diagonal
    (parallel to a diamond edge: the shifted copies nearly collinear) or too short for the
    rounding of the shifted copies makes the set unsound.

    Returns the fan vertices ``(M, 2)`` float64 of all sets one after another, each set's
    vertex count (0: no cover) and which sets are sound (:func:`_convex_hulls`).
    """
    g_count = len(live)
    if g_count == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    hull, size, sound, scale = _convex_hulls(ndc, live)
    gid = np.repeat(np.arange(g_count), size)
    k_count = ndc.shape[1]
    at = gid * k_count + hull[np.arange(k_count)[None, :] < size[:, None]]
    pts = ndc.reshape(-1, 2).take(at, axis=0)  # set after set
    start = np.cumsum(size) - size  # each set's first (lexicographically smallest) vertex
    grown = margin > 0
    if grown.any() and len(pts):
        own = np.arange(len(pts))
        last = (start + size - 1)[gid]
        e = pts[np.where(own < last, own + 1, start[gid])] - pts  # edge to the next vertex
        ax, ay = np.abs(e[:, 0]), np.abs(e[:, 1])
        # The shifted copies are rounded (to about 1e-16 of the scale): an edge shorter than
        # 1e-6 of it turns by up to 1e-10 there, so it is left to the sequential algorithm, as
        # is an edge within a tolerance of a diagonal.
        shaky = (np.abs(ax - ay) <= _TOL * (ax + ay)) | (ax + ay <= 1e-6 * scale[gid])
        sound[gid[shaky & (size[gid] > 1) & grown[gid]]] = False
        sound &= ~grown | (margin >= 1e-5 * scale)
        # sector of the edge's outward normal (e_y, -e_x): right, up, left, down
        sector = np.where(ay > ax, np.where(e[:, 1] > 0, 0, 2), np.where(e[:, 0] < 0, 1, 3))
        s_in = sector[np.where(own > start[gid], own - 1, last)]
        single = size[gid] == 1
        many = np.where(single, 4, (sector - s_in) % 4 + 1)  # corners of each vertex
        many = np.where(grown[gid], many, 1)  # not grown: the vertex itself
        s_in = np.where(single, 0, s_in)
        src = np.repeat(own, many)
        corner = (s_in[src] + np.arange(len(src)) - np.repeat(np.cumsum(many) - many, many)) % 4
        shift = margin[gid[src], None] * _SHIFTS.take(_DIAMOND[corner], axis=0)
        base = pts.take(src, axis=0)
        poly = np.where(grown[gid[src], None], base + shift, base)
        count = np.bincount(gid, weights=many, minlength=g_count).astype(np.int64)
        # start at the lexicographically smallest corner (after rounding: two corners of a
        # near-vertical edge may share x); a hull not grown starts at its first vertex
        owner = np.repeat(np.arange(g_count), count)
        place = np.arange(len(poly)) - (np.cumsum(count) - count)[owner]
        grid = np.full((2, g_count, int(count.max(initial=1))), np.inf)
        grid[:, owner, place] = poly.T
        low = grid[0] == grid[0, np.arange(g_count), np.argmin(grid[0], axis=1)][:, None]
        rot = np.where(grown, np.argmin(np.where(low, grid[1], np.inf), axis=1), 0)
    else:
        poly, count, rot = pts, size, np.zeros(g_count, dtype=np.int64)
    layout = np.cumsum(count) - count
    count = np.where(count >= 3, count, 0)
    per = 3 * np.maximum(count - 2, 0)
    k = _fan_local(np.array([int(count.max(initial=0))]))[1][None, :]  # (1, max per)
    at = layout[:, None] + (k + rot[:, None]) % np.maximum(count, 1)[:, None]
    return poly.take(at[np.arange(k.shape[1])[None, :] < per[:, None]], axis=0), per, sound


def _pack_covers(groups_count, fast, fast_count, usable, fallback):
    """Covers of all groups in order: ``fast`` (the fans of the groups with ``usable``, one
    after another, ``fast_count`` vertices each) and ``fallback(i)`` (:func:`_cover`'s answer)
    for the others. Returns the vertices ``(M, 2)`` float32 and each group's ``(first,
    count)`` as Python ints."""
    if usable.all():
        count = fast_count
        verts = fast.astype(np.float32)
    else:
        starts = np.cumsum(fast_count) - fast_count
        pieces = []
        for i in range(groups_count):
            if usable[i]:
                pieces.append(fast[starts[i] : starts[i] + fast_count[i]])
            else:
                tri = fallback(i)
                pieces.append(np.zeros((0, 2)) if tri is None else tri)
        count = np.array([len(q) for q in pieces], dtype=np.int64)
        verts = np.concatenate(pieces).astype(np.float32)
    offset = np.cumsum(count) - count
    return verts, list(zip(offset.tolist(), count.tolist(), strict=True))


def _project(points: np.ndarray, clip: np.ndarray):
    """Clip ``w`` and NDC ``(k, 2)`` of world points ``(k, 3)``, with :func:`_cover`'s
    arithmetic (one matrix product: BLAS gives each row the same bits in any product of two
    or more rows)."""
    homogeneous = np.empty((len(points), 4))
    homogeneous[:, :3], homogeneous[:, 3] = points, 1.0
    h = homogeneous @ clip.T
    with np.errstate(divide="ignore", invalid="ignore"):
        return h[:, 3], h[:, :2] / h[:, 3:4]


def _set_covers(points, index_in, live_in, old_len, views, fallbacks):
    """Covers of point sets given as rows ``index_in`` ``(G, K)`` (where ``live_in``) of the
    world ``points`` through each ``(clip, margin)`` of ``views``, all in one vectorised pass
    (a margin per row); ``fallbacks`` holds each view's ``fallback``. ``old_len`` is the length
    of the point list :func:`_cover` gets for each set (0: no cover; 1: left to ``fallback``,
    whose one-row product rounds differently). Returns one :func:`_pack_covers` per view."""
    g_count, v_count = len(live_in), len(views)
    # compact: live points first, no more columns than the largest set needs
    place = np.cumsum(live_in, axis=1) - 1
    total = place[:, -1] + 1
    k = max(int(total.max(initial=0)), 1)
    rows = np.repeat(np.arange(g_count), total)
    index = np.zeros((g_count, k), dtype=np.int64)
    live = np.arange(k)[None, :] < total[:, None]
    index[rows, place[live_in]] = index_in[live_in]
    projected = [_project(points, np.asarray(clip, dtype=np.float64)) for clip, _ in views]
    w = np.concatenate([p[0] for p in projected])
    ndc = np.concatenate([p[1] for p in projected])
    index = (index[None] + len(points) * np.arange(v_count)[:, None, None]).reshape(-1, k)
    live = np.tile(live, (v_count, 1))
    old_len = np.tile(old_len, v_count)
    margin = np.repeat(np.array([float(m) for _, m in views]), g_count)
    behind = np.any(live & (w.take(index) <= 1e-9), axis=1)
    pts = np.where(live[..., None], ndc.take(index, axis=0), 0.0)
    todo = (old_len > 0) & ~behind
    fast, fast_count, sound = _covers(pts[todo], live[todo], margin[todo])
    usable = np.ones(len(live), dtype=bool)
    usable[todo] = sound
    usable &= old_len != 1
    count = np.zeros(len(live), dtype=np.int64)
    count[todo] = fast_count
    ends = np.cumsum(np.where(todo, count, 0))
    count[behind] = len(_FULL_SCREEN)
    out = []
    for v in range(v_count):
        lo, hi = v * g_count, (v + 1) * g_count
        at = int(ends[lo - 1]) if lo else 0
        mine = fast[at : int(ends[hi - 1]) if g_count else at]
        if behind[lo:hi].any():  # splice in the full-screen covers
            pieces, at = [], 0
            for i in range(lo, hi):
                if behind[i]:
                    pieces.append(_FULL_SCREEN)
                elif todo[i]:
                    c = count[i]
                    pieces.append(mine[at : at + c])
                    at += c
            mine = np.concatenate(pieces) if pieces else np.zeros((0, 2))
        out.append(_pack_covers(g_count, mine, count[lo:hi], usable[lo:hi], fallbacks[v]))
    return out


def _polygon_rows(first: np.ndarray, slices: np.ndarray):
    """Rows of the stack's vertex array holding each slice's polygon vertices once (its fan
    ``(0, j, j+1)`` lists vertex 0, then 1, 2, then one new vertex per triangle): ``(S, C)``
    padded, and the mask of the real ones."""
    a = first[slices]
    m = (first[slices + 1] - a)[:, None]  # 3 per triangle: m / 3 + 2 vertices
    j = np.arange(int(m.max(initial=0)) // 3 + 2)[None, :]
    return a[:, None] + np.clip(3 * j - 2, 0, m - 1), (m > 0) & (3 * j < m + 6)


def slab_hulls(
    stack: SliceStack, groups, extents, clip: np.ndarray, margin: float = 0.0
) -> tuple[np.ndarray, list]:
    """Screen-space covers of each group's slab: one triangle list in NDC ``(M, 2)`` float32
    and each group's ``(first, count)`` vertex range.

    ``margin`` (NDC units) grows each cover by at least that much in every direction (the
    hull of the points shifted by ``+-margin`` along both axes). A group whose slab reaches
    behind the eye (clip ``w <= 0``) gets the full screen.

    All groups are planned at once (:func:`_convex_hulls`); the result is the same as running
    :func:`_cover` on each group's :func:`slab_points`, which is what a group gets when its
    points come too close to a tie for the vectorised hull to be sure of that.
    """
    return slab_hulls_seen(stack, groups, extents, [(clip, margin)])[0]


def slab_hulls_seen(stack: SliceStack, groups, extents, views) -> list[tuple[np.ndarray, list]]:
    """:func:`slab_hulls` of the same groups through each ``(clip, margin)`` of ``views`` (a
    fused frame's eye and light): the groups' point sets are gathered once and the hulls of
    all views found in one vectorised pass (:func:`_set_covers`)."""
    spans = np.asarray(groups, dtype=np.int64).reshape(-1, 2)
    start, last = spans[:, 0], spans[:, 1] - 1
    proper = (last >= start) & (start >= 0) & (spans[:, 1] <= stack.count)
    start, last = np.where(proper, start, 0), np.where(proper, last, 0)
    corners = _corners(extents, stack.bounds)
    proj = corners @ stack.normal
    d = stack.distances
    lo, hi = np.minimum(d[start], d[last]), np.maximum(d[start], d[last])
    between = (proj[None, :] > lo[:, None]) & (proj[None, :] < hi[:, None])  # (G, 8)
    rows, live = _polygon_rows(stack.first, np.concatenate([start, last]))
    g_count = len(spans)
    live[g_count:] &= (last != start)[:, None]  # one slice: its polygon once
    width = 2 * rows.shape[1]  # columns: slice a's polygon, slice b's, the 8 corners
    rows = np.concatenate([rows[:g_count], rows[g_count:]], axis=1)
    live = np.concatenate([live[:g_count], live[g_count:], between], axis=1)
    source = stack.vertices if len(stack.vertices) else np.zeros((1, 3), np.float32)
    rows = np.where(live[:, :width], rows, 0)
    points = np.concatenate([source.take(rows.ravel(), axis=0), corners]).astype(np.float64)
    index = np.empty((g_count, width + 8), dtype=np.int64)
    index[:, :width] = np.arange(g_count * width).reshape(g_count, width)
    index[:, width:] = g_count * width + np.arange(8)
    first = stack.first
    old_len = (first[start + 1] - first[start]) + (first[last + 1] - first[last]) + between.sum(1)
    old_len = np.where(proper, old_len, 1)  # anything unusual: the sequential path

    def fallback(clip, margin):
        clip = np.asarray(clip, dtype=np.float64)

        def one(i):
            p = slab_points(stack, int(spans[i, 0]), int(spans[i, 1]), extents)
            return _cover(p, clip, margin) if len(p) else None

        return one

    fallbacks = [fallback(clip, margin) for clip, margin in views]
    return _set_covers(points, index, live, old_len, views, fallbacks)


def band_covers(
    normal, lo, hi, bands, clip: np.ndarray, margin: float = 0.0
) -> tuple[np.ndarray, list]:
    """Screen-space covers of the parts of the box ``[lo, hi]`` between pairs of planes.

    ``bands`` holds ``(d_lo, d_hi)`` offsets along the unit ``normal`` (``-inf`` / ``inf`` for
    an open side); each cover contains the projection of ``{x in box: d_lo <= dot(normal, x)
    <= d_hi}``. Returns the triangles in NDC ``(M, 2)`` float32 and each band's
    ``(first, count)``, as :func:`slab_hulls` (and planned at once as it is).
    """
    n = np.asarray(normal, dtype=np.float64)
    clip = np.asarray(clip, dtype=np.float64)
    bounds = (np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
    corners = _corners(None, bounds)
    proj = corners @ n
    a_min, a_max = proj.min(), proj.max()
    spans = np.asarray(bands, dtype=np.float64).reshape(-1, 2)
    # as max(d_lo, a_min), min(d_hi, a_max) of Python (which keep the first of equals)
    d0 = np.where(a_min > spans[:, 0], a_min, spans[:, 0])
    d1 = np.where(a_max < spans[:, 1], a_max, spans[:, 1])
    empty = d0 > d1
    pts, valid = _edge_hits(n, np.stack([d0, d1], axis=1).ravel(), None, bounds)
    b_count = len(spans)
    inside = (proj[None, :] >= d0[:, None]) & (proj[None, :] <= d1[:, None])
    points = np.concatenate([pts.reshape(-1, 3), corners])
    index = np.concatenate(
        [
            np.arange(24)[None, :] + 24 * np.arange(b_count)[:, None],
            np.broadcast_to(len(points) - 8 + np.arange(8), (b_count, 8)),
        ],
        axis=1,
    )
    live = np.concatenate([valid.reshape(b_count, 24), inside], axis=1) & ~empty[:, None]
    old_len = live.sum(axis=1)

    def fallback(i):
        q, ok = _edge_hits(n, np.array([d0[i], d1[i]]), None, bounds)
        p = np.concatenate([q[ok], corners[(proj >= d0[i]) & (proj <= d1[i])]])
        return _cover(p, clip, margin) if len(p) else None

    return _set_covers(points, index, live, old_len, [(clip, margin)], [fallback])[0]
