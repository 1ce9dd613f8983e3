"""Slice geometry in NumPy: plane/box polygons, slice stacks and their order (ALGORITHMS.md §3-5).

The volume's box is centred at the origin with the given extents. A slice is the polygon where a
plane ``dot(normal, x) = d`` cuts the box: 3 to 6 vertices, ordered counter-clockwise about the
normal. A :class:`SliceStack` is the ``N`` slices an algorithm draws, in the order it draws them,
triangulated into one vertex array where each vertex carries its slice number.

Lights: a directional light gets an orthographic light projection along its direction
(:func:`light_matrix`); a point light a perspective one from its position
(:func:`point_light_matrix`), and its slices a normal that every light ray crosses in increasing
order (:func:`point_light_direction`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError

__all__ = [
    "BOX_EDGES",
    "SliceStack",
    "band_covers",
    "box_corners",
    "half_angle_direction",
    "half_angle_stack",
    "light_matrix",
    "plane_box_polygon",
    "point_light_direction",
    "point_light_matrix",
    "slice_distances",
    "view_aligned_stack",
]

# Corner i has coordinate bit k set when it lies on the + side of axis k.
BOX_EDGES = np.array(
    [(a, a | (1 << k)) for a in range(8) for k in range(3) if not a & (1 << k)], dtype=np.int64
)
"""The 12 box edges as pairs of corner indices into :func:`box_corners`."""

_EPS = 1e-9


def box_corners(extents: np.ndarray) -> np.ndarray:
    """The 8 corners ``(8, 3)`` of the origin-centred box with the given extents."""
    half = 0.5 * np.asarray(extents, dtype=np.float64)
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
    return (2 * bits - 1) * half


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
    bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
    return np.where(bits == 1, hi, lo)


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


def slice_distances(normal, extents, count: int) -> tuple[np.ndarray, float]:
    """Offsets ``d_k = d_min + (k + 1/2) dh`` of ``count`` planes across the box along ``normal``.

    Returns the increasing offsets and the spacing ``dh``; ``[d_min, d_max]`` is the box's extent
    along the unit ``normal`` (ALGORITHMS.md §4).
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    proj = box_corners(extents) @ n
    d_min, d_max = proj.min(), proj.max()
    dh = (d_max - d_min) / count
    return d_min + (np.arange(count) + 0.5) * dh, float(dh)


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
    vertices : numpy.ndarray, shape (M, 3), float32
        Triangle-list positions; slice ``k``'s triangles are ``vertices[first[k]:first[k+1]]``.
    slice_ids : numpy.ndarray, shape (M,), int32
        Each vertex's slice number in drawing order.
    first : numpy.ndarray, shape (N + 1,), int64
        Vertex offsets of each slice; a run of slices is one contiguous range.
    bounds : tuple of numpy.ndarray or None
        The sub-box ``(lo, hi)`` the polygons were cut from (None: the whole box). The planes
        are always those of the whole box, so the samples do not depend on it.
    """

    normal: np.ndarray
    distances: np.ndarray
    spacing: float
    front_to_back: bool
    vertices: np.ndarray
    slice_ids: np.ndarray
    first: np.ndarray
    bounds: tuple | None = None

    @property
    def count(self) -> int:
        """Number of slices ``N``."""
        return len(self.distances)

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
    edge, which = np.nonzero(vg)  # the valid points, edge by edge
    if len(edge) >= 2:
        cnt = vg.sum(axis=0)
        w = vg.astype(np.float64)
        xyz = [p0[:, k, None] + tg * diff[:, k, None] for k in range(3)]  # (12, n) each
        inv = np.maximum(cnt, 1)
        rel = np.stack([x[vg] - ((x * w).sum(axis=0) / inv)[which] for x in xyz], axis=1)
        u, v = _plane_basis(normal)
        angle = np.full((12, n), np.inf)
        angle[edge, which] = np.arctan2(rel @ v, rel @ u)
        order = np.argsort(angle.T, axis=1, kind="stable")  # (n, 12) edge numbers
        slot = (order * n + np.arange(n)[:, None])[np.arange(12)[None, :] < cnt[:, None]]
        counts[gen] = cnt
        parts.append((gen, np.stack([x.ravel()[slot] for x in xyz], axis=1)))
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


# Vertex j of a fan's triangle list, as a vertex of its polygon: triangles (0, k, k + 1).
_FAN = np.array([0 if j % 3 == 0 else j // 3 + j % 3 for j in range(30)], dtype=np.int64)


def _fan(counts: np.ndarray) -> np.ndarray:
    """Indices of the fans ``(0, j, j + 1)`` of polygons stored one after another with
    ``counts`` (at most 12) vertices each, none for fewer than 3: 3 per triangle, polygon after
    polygon."""
    per = 3 * np.maximum(counts - 2, 0)
    start = np.cumsum(counts) - counts
    base = np.repeat(np.stack([start, np.cumsum(per) - per]), per, axis=1)
    return base[0] + _FAN[np.arange(base.shape[1]) - base[1]]


def _stack(normal, distances, spacing, front_to_back, extents, bounds=None) -> SliceStack:
    normal = np.asarray(normal, dtype=np.float64)
    extents = np.asarray(extents, dtype=np.float64)
    distances = np.asarray(distances, dtype=np.float64)
    rows, counts = _polygons(normal, distances, extents, bounds)
    # Fan (0, j, j+1) over each slice's kept points (up to 6 after de-duplication; the fan allows
    # all 12 edge points so near-coincident points never drop a sliver).
    verts = rows.astype(np.float32)[_fan(counts)]
    per_slice = 3 * np.maximum(counts - 2, 0)
    first = np.concatenate([[0], np.cumsum(per_slice)]).astype(np.int64)
    ids = np.repeat(np.arange(len(distances), dtype=np.int32), per_slice)
    return SliceStack(normal, distances, float(spacing), front_to_back, verts, ids, first, bounds)


def view_aligned_stack(wv, extents, count: int) -> SliceStack:
    """``count`` planes perpendicular to ``wv``, back-to-front (ALGORITHMS.md §3)."""
    wv = np.asarray(wv, dtype=np.float64)
    wv = wv / np.linalg.norm(wv)
    d, dh = slice_distances(wv, extents, count)
    return _stack(wv, d[::-1].copy(), dh, False, extents)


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


def half_angle_stack(wv, wl, extents, count: int, bounds=None, light_position=None) -> SliceStack:
    """``count`` planes perpendicular to the half-angle vector, nearest the light first (§4).

    ``bounds = (lo, hi)`` cuts the polygons from that sub-box only (empty-space skipping: the
    planes stay those of the whole box). With ``light_position`` (a point light) the normal is
    :func:`point_light_direction`'s and ``wl`` is not used.
    """
    if light_position is None:
        h, front_to_back = half_angle_direction(wv, wl)
    else:
        h, front_to_back = point_light_direction(wv, light_position, extents)
    d, dh = slice_distances(h, extents, count)
    return _stack(h, d, dh, front_to_back, extents, bounds)


def light_matrix(
    wl: np.ndarray, extents: np.ndarray, margin: float = 1.01, points=None
) -> np.ndarray:
    """World -> light clip: orthographic along ``wl`` covering the box's shadow (§4).

    The light plane is square (isotropic texels), centred on the box's projection, slightly
    larger than the projection so bilinear reads at the edge stay inside. ``points`` (k, 3)
    replaces the box corners as what the projection must cover.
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
    half_d = margin * (pd.max() - pd.min()) / 2
    m = np.zeros((4, 4))
    m[0, :3], m[0, 3] = u / half, -cu / half
    m[1, :3], m[1, 3] = v / half, -cv / half
    m[2, :3], m[2, 3] = wl / half_d, -cd / half_d
    m[3, 3] = 1.0
    return m


def point_light_matrix(position, points, margin: float = 1.01) -> np.ndarray:
    """World -> light clip: a perspective projection from ``position`` covering ``points``.

    The view axis points from the light to the centre of the points' bounding box; the
    (square) frustum is centred on the points' projection and slightly larger, like
    :func:`light_matrix`'s plane. Every point must lie in front of the light.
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
    near, far = z.min() / margin, z.max() * margin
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
    ``margin``; the full screen when a point reaches behind the eye; None when degenerate."""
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


def _pack(covers) -> tuple[np.ndarray, list]:
    out, ranges, offset = [], [], 0
    for tri in covers:
        if tri is None:
            ranges.append((offset, 0))
            continue
        out.append(tri)
        ranges.append((offset, len(tri)))
        offset += len(tri)
    verts = np.concatenate(out).astype(np.float32) if out else np.zeros((0, 2), np.float32)
    return verts, ranges


def slab_hulls(
    stack: SliceStack, groups, extents, clip: np.ndarray, margin: float = 0.0
) -> tuple[np.ndarray, list]:
    """Screen-space covers of each group's slab: one triangle list in NDC ``(M, 2)`` float32
    and each group's ``(first, count)`` vertex range.

    ``margin`` (NDC units) grows each cover by at least that much in every direction (the
    hull of the points shifted by ``+-margin`` along both axes). A group whose slab reaches
    behind the eye (clip ``w <= 0``) gets the full screen.
    """
    covers = []
    for start, stop in groups:
        p = slab_points(stack, start, stop, extents)
        covers.append(_cover(p, clip, margin) if len(p) else None)
    return _pack(covers)


def band_covers(
    normal, lo, hi, bands, clip: np.ndarray, margin: float = 0.0
) -> tuple[np.ndarray, list]:
    """Screen-space covers of the parts of the box ``[lo, hi]`` between pairs of planes.

    ``bands`` holds ``(d_lo, d_hi)`` offsets along the unit ``normal`` (``-inf`` / ``inf`` for
    an open side); each cover contains the projection of ``{x in box: d_lo <= dot(normal, x)
    <= d_hi}``. Returns the triangles in NDC ``(M, 2)`` float32 and each band's
    ``(first, count)``, as :func:`slab_hulls`.
    """
    n = np.asarray(normal, dtype=np.float64)
    bounds = (np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))
    corners = _corners(None, bounds)
    proj = corners @ n
    a_min, a_max = proj.min(), proj.max()
    covers = []
    for d_lo, d_hi in bands:
        d0, d1 = max(d_lo, a_min), min(d_hi, a_max)
        if d0 > d1:
            covers.append(None)
            continue
        pts, valid = _edge_hits(n, np.array([d0, d1]), None, bounds)
        p = np.concatenate([pts[valid], corners[(proj >= d0) & (proj <= d1)]])
        covers.append(_cover(p, clip, margin) if len(p) else None)
    return _pack(covers)
