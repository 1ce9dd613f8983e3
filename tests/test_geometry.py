"""Slice geometry (NumPy): polygons lie on the plane and the box, are convex and ordered; slice
stacks have the right count, spacing and order for any direction (hypothesis)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mspp.geometry import (
    BOX_EDGES,
    SliceStack,
    _corners,
    band_covers,
    box_corners,
    convex_hull_2d,
    half_angle_direction,
    half_angle_stack,
    light_matrix,
    plane_box_polygon,
    raster_margin,
    raster_margins,
    slab_hulls,
    slab_hulls_seen,
    slice_distances,
    view_aligned_stack,
)
from mspp.scene import Camera

finite = st.floats(-1.0, 1.0, allow_nan=False)
directions = st.tuples(finite, finite, finite).filter(lambda v: np.linalg.norm(v) > 1e-3)
extents_st = st.tuples(*[st.floats(0.05, 1.0) for _ in range(3)])


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


@settings(max_examples=300, deadline=None)
@given(directions, extents_st, st.floats(0.001, 0.999))
def test_polygon_on_plane_and_box_convex_ordered(normal, extents, frac):
    n = _unit(normal)
    proj = box_corners(extents) @ n
    d = proj.min() + frac * (proj.max() - proj.min())
    poly = plane_box_polygon(n, d, extents)
    assert 3 <= len(poly) <= 6
    tol = 1e-9
    # on the plane
    np.testing.assert_allclose(poly @ n, d, atol=1e-9)
    # on the box surface: inside, and on at least one face
    half = 0.5 * np.asarray(extents)
    assert np.all(np.abs(poly) <= half + tol)
    assert np.all(np.any(np.isclose(np.abs(poly), half, atol=1e-9), axis=1))
    # distinct
    dists = np.linalg.norm(poly[:, None] - poly[None], axis=-1) + np.eye(len(poly))
    assert dists.min() > 1e-9
    # convex and counter-clockwise about n: every consecutive edge turns left
    e = np.roll(poly, -1, axis=0) - poly
    turns = np.cross(e, np.roll(e, -1, axis=0)) @ n
    area_scale = np.linalg.norm(e, axis=1).max() ** 2
    assert np.all(turns > -1e-9 * area_scale)


def test_axis_aligned_square():
    poly = plane_box_polygon([0, 0, 1], 0.1, [1.0, 0.5, 0.5])
    assert len(poly) == 4
    np.testing.assert_allclose(
        sorted(map(tuple, np.round(poly[:, :2], 12))),
        [(-0.5, -0.25), (-0.5, 0.25), (0.5, -0.25), (0.5, 0.25)],
    )


def test_hexagon_through_centre_along_diagonal():
    poly = plane_box_polygon([1, 1, 1], 0.0, [1, 1, 1])
    assert len(poly) == 6
    # a regular hexagon: all vertices at the same distance from the centre
    r = np.linalg.norm(poly, axis=1)
    np.testing.assert_allclose(r, r[0])


def test_triangle_near_corner_and_miss():
    assert len(plane_box_polygon([1, 1, 1], 1.4, [1, 1, 1])) == 3
    assert len(plane_box_polygon([1, 1, 1], 1.6, [1, 1, 1])) == 0


@settings(max_examples=200, deadline=None)
@given(directions, extents_st, st.integers(1, 300))
def test_slice_count_and_spacing(normal, extents, count):
    n = _unit(normal)
    d, dh = slice_distances(n, extents, count)
    proj = box_corners(extents) @ n
    assert len(d) == count
    np.testing.assert_allclose(dh, (proj.max() - proj.min()) / count)
    np.testing.assert_allclose(np.diff(d), dh, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(d[0] - proj.min(), dh / 2, atol=1e-12)
    np.testing.assert_allclose(proj.max() - d[-1], dh / 2, atol=1e-12)


@settings(max_examples=150, deadline=None)
@given(directions, directions, extents_st, st.integers(1, 64))
def test_half_angle_stack_order(wv, wl, extents, count):
    wv, wl = _unit(wv), _unit(wl)
    stack = half_angle_stack(wv, wl, extents, count)
    h = stack.normal
    assert np.dot(h, wl) > 0  # nearest the light first means increasing d along h
    assert np.all(np.diff(stack.distances) > 0)
    assert stack.front_to_back == (np.dot(wv, wl) >= 0)
    if stack.front_to_back:
        assert np.dot(h, wv) >= -1e-12  # increasing d moves away from the eye
    else:
        assert np.dot(h, wv) <= 1e-12
    # vertices of slice k lie on plane k; ids are sorted and ranges contiguous
    assert stack.first[-1] == len(stack.vertices) == len(stack.slice_ids)
    for k in range(count):
        a, b = stack.first[k], stack.first[k + 1]
        assert (b - a) % 3 == 0 and 3 <= b - a <= 12
        np.testing.assert_allclose(stack.vertices[a:b] @ h, stack.distances[k], atol=1e-5)
        assert np.all(stack.slice_ids[a:b] == k)


@settings(max_examples=100, deadline=None)
@given(directions, extents_st, st.integers(1, 64))
def test_view_aligned_back_to_front_and_area(wv, extents, count):
    wv = _unit(wv)
    stack = view_aligned_stack(wv, extents, count)
    assert not stack.front_to_back
    assert np.all(np.diff(stack.distances) < 0)  # far (large dot(wv, x)) first
    # the triangles of each slice cover the polygon's area exactly
    for k in (0, count // 2, count - 1):
        a, b = stack.first[k], stack.first[k + 1]
        tri = stack.vertices[a:b].astype(float).reshape(-1, 3, 3)
        area = (
            0.5
            * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
        )
        poly = plane_box_polygon(wv, stack.distances[k], extents)
        e = poly - poly.mean(axis=0)
        ref = 0.5 * abs(np.cross(e, np.roll(e, -1, axis=0)) @ wv).sum()
        assert area == pytest.approx(ref, rel=1e-4, abs=1e-7)


def test_half_angle_direction_rule():
    h, ftb = half_angle_direction([0, 0, -1], [0, 0, -1])
    np.testing.assert_allclose(h, [0, 0, -1])
    assert ftb
    h, ftb = half_angle_direction([0, 0, -1], [0, 0, 1])  # light against the view
    assert not ftb and np.dot(h, [0, 0, 1]) > 0
    h, ftb = half_angle_direction([0, 0, -1], [1, 0, 0])  # perpendicular: front-to-back
    assert ftb
    np.testing.assert_allclose(h, _unit([1, 0, -1]))


# --- References: the implementations before they were vectorised, kept verbatim -------------


def _ref_edge_hits(normal, d, extents, bounds=None):
    c = _corners(extents, bounds)
    p0, p1 = c[BOX_EDGES[:, 0]], c[BOX_EDGES[:, 1]]
    a, b = p0 @ normal, p1 @ normal  # (12,)
    denom = b - a
    parallel = np.abs(denom) < 1e-9
    t = (d[:, None] - a[None, :]) / np.where(parallel, 1.0, denom)[None, :]
    valid = (~parallel)[None, :] & (t >= -1e-9) & (t <= 1 + 1e-9)
    t = np.clip(t, 0.0, 1.0)
    pts = p0[None] + t[..., None] * (p1 - p0)[None]
    return pts, valid


def _ref_plane_basis(normal):
    n = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _ref_order(normal, pts, valid):
    u, v = _ref_plane_basis(normal)
    w = valid[..., None].astype(np.float64)
    count = valid.sum(axis=1)
    centroid = (pts * w).sum(axis=1) / np.maximum(count, 1)[:, None]
    rel = pts - centroid[:, None, :]
    angle = np.arctan2(rel @ v, rel @ u)
    angle = np.where(valid, angle, np.inf)
    order = np.argsort(angle, axis=1, kind="stable")
    return np.take_along_axis(pts, order[..., None], axis=1), count


def _ref_stack(normal, distances, spacing, front_to_back, extents, bounds=None):
    normal = np.asarray(normal, dtype=np.float64)
    extents = np.asarray(extents, dtype=np.float64)
    pts, valid = _ref_edge_hits(normal, distances, extents, bounds)
    ordered, count = _ref_order(normal, pts, valid)
    slot = np.arange(pts.shape[1])[None, :]
    live = slot < count[:, None]
    tol = 1e-9 * float(extents.max())
    dup = np.zeros_like(live)
    dup[:, 1:] = np.linalg.norm(ordered[:, 1:] - ordered[:, :-1], axis=-1) < tol
    last = np.take_along_axis(ordered, np.maximum(count - 1, 0)[:, None, None], axis=1)[:, 0]
    wrap = (np.linalg.norm(last - ordered[:, 0], axis=-1) < tol) & (count > 1)
    dup[np.arange(len(count)), np.maximum(count - 1, 0)] |= wrap
    keep = live & ~dup
    order = np.argsort(~keep, axis=1, kind="stable")
    ordered = np.take_along_axis(ordered, order[..., None], axis=1)
    count = keep.sum(axis=1)
    j = np.arange(1, 11)
    tri_ok = (j[None, :] + 1) < count[:, None]  # (N, 10)
    idx = np.stack([np.zeros_like(j), j, j + 1], axis=1)  # (10, 3)
    tris = ordered[:, idx, :]  # (N, 10, 3, 3)
    verts = tris[tri_ok].reshape(-1, 3).astype(np.float32)
    per_slice = tri_ok.sum(axis=1) * 3
    first = np.concatenate([[0], np.cumsum(per_slice)]).astype(np.int64)
    ids = np.repeat(np.arange(len(distances), dtype=np.int32), per_slice)
    return SliceStack(normal, distances, float(spacing), front_to_back, verts, ids, first, bounds)


def _ref_half_angle_stack(wv, wl, extents, count, bounds=None):
    h, front_to_back = half_angle_direction(wv, wl)
    d, dh = slice_distances(h, extents, count)
    return _ref_stack(h, d, dh, front_to_back, extents, bounds)


def _ref_view_aligned_stack(wv, extents, count):
    wv = np.asarray(wv, dtype=np.float64)
    wv = wv / np.linalg.norm(wv)
    d, dh = slice_distances(wv, extents, count)
    return _ref_stack(wv, d[::-1].copy(), dh, False, extents)


# --- The stack equals the reference, bit for bit -----------------------------------------------


def _assert_same_stack(new, ref):
    for name in ("normal", "distances", "vertices", "slice_ids", "first"):
        a, b = getattr(new, name), getattr(ref, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert a.tobytes() == b.tobytes(), name  # bit for bit, signed zeros included
    assert new.spacing == ref.spacing and new.front_to_back == ref.front_to_back
    assert new.bounds is ref.bounds


# Directions that put planes through box edges and corners (the de-duplicating path) as well as
# arbitrary ones.
special_dirs = st.sampled_from(
    [(1, 1, 0), (1, 1, 1), (1, -1, 1), (0, 0, 1), (-1, 0, 0), (1, 2, 0), (1, 1, 2), (3, 1, 0)]
)
any_dir = st.one_of(directions, special_dirs)
special_extents = st.sampled_from([(1.0, 1.0, 1.0), (1.0, 1.0, 0.5), (0.3, 0.7, 0.3), (2, 1, 1)])
any_extents = st.one_of(extents_st, special_extents)
slice_counts = st.one_of(st.integers(1, 70), st.sampled_from([127, 255, 512, 1024, 2048]))


@st.composite
def sub_boxes(draw, extents):
    half = 0.5 * np.asarray(extents, dtype=float)
    lo = -half + np.array([draw(st.floats(0.0, 0.45)) for _ in range(3)]) * 2 * half
    hi = half - np.array([draw(st.floats(0.0, 0.45)) for _ in range(3)]) * 2 * half
    return lo, hi


@settings(max_examples=300, deadline=None)
@given(any_dir, any_dir, any_extents, slice_counts, st.data())
def test_stacks_equal_the_reference_bit_for_bit(wv, wl, extents, count, data):
    _assert_same_stack(
        view_aligned_stack(wv, extents, count), _ref_view_aligned_stack(wv, extents, count)
    )
    wv, wl = _unit(wv), _unit(wl)
    bounds = data.draw(st.one_of(st.none(), sub_boxes(extents)))
    _assert_same_stack(
        half_angle_stack(wv, wl, extents, count, bounds),
        _ref_half_angle_stack(wv, wl, extents, count, bounds),
    )


def test_stack_through_box_edges_and_corners_equals_the_reference():
    # odd counts put the middle plane through an edge (1, 1, 0) or a corner (1, 1, 1) of the cube
    for wv in ([1, 1, 0], [1, 1, 1], [1, -1, 0], [0, 1, 1]):
        for count in (1, 3, 5, 7, 9, 33, 513):
            _assert_same_stack(
                view_aligned_stack(wv, [1, 1, 1], count),
                _ref_view_aligned_stack(wv, [1, 1, 1], count),
            )
    # a flat sub-box: no generic planes at all
    bounds = (np.array([-0.5, -0.5, 0.1]), np.array([0.5, 0.5, 0.1]))
    _assert_same_stack(
        half_angle_stack([0, 0, -1], [1, -1, -1], [1, 1, 0.5], 64, bounds),
        _ref_half_angle_stack([0, 0, -1], [1, -1, -1], [1, 1, 0.5], 64, bounds),
    )


def test_stack_corner_planes_take_the_full_path(monkeypatch):
    from mspp import geometry

    seen = []
    full = geometry._polygons_sorted

    def spy(normal, d, extents, bounds):
        seen.append(len(d))
        return full(normal, d, extents, bounds)

    monkeypatch.setattr(geometry, "_polygons_sorted", spy)
    view_aligned_stack([1, 1, 0], [1, 1, 1], 7)  # the middle plane holds a z edge
    assert seen == [1]
    seen.clear()
    half_angle_stack([-0.5, -0.34, -0.8], [1, -1, -1], [1, 1, 0.5], 512)  # no plane near a corner
    assert seen == []


# --- Slab and band covers ----------------------------------------------------------------------


def _ref_convex_hull_2d(points):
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


def _ref_slab_points(stack, start, stop, extents):
    a, b = stack.first[start], stack.first[start + 1]
    c, d = stack.first[stop - 1], stack.first[stop]
    pts = [stack.vertices[a:b], stack.vertices[c:d]]
    lo, hi = sorted((stack.distances[start], stack.distances[stop - 1]))
    corners = _corners(extents, stack.bounds)
    proj = corners @ stack.normal
    pts.append(corners[(proj > lo) & (proj < hi)])
    return np.concatenate(pts).astype(np.float64)


def _ref_cover(p, clip, margin):
    full = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    h = np.c_[p, np.ones(len(p))] @ clip.T
    if np.any(h[:, 3] <= 1e-9):
        return full
    ndc = h[:, :2] / h[:, 3:4]
    if margin > 0:
        shift = margin * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], dtype=np.float64)
        ndc = (ndc[:, None, :] + shift[None]).reshape(-1, 2)
    hull = ndc[_ref_convex_hull_2d(ndc)]
    if len(hull) < 3:
        return None
    k = np.arange(1, len(hull) - 1)
    return hull[np.stack([np.zeros_like(k), k, k + 1], axis=1).reshape(-1)]


def _ref_pack(covers):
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


def _ref_slab_hulls(stack, groups, extents, clip, margin=0.0):
    covers = []
    for start, stop in groups:
        p = _ref_slab_points(stack, start, stop, extents)
        covers.append(_ref_cover(p, clip, margin) if len(p) else None)
    return _ref_pack(covers)


def _ref_band_covers(normal, lo, hi, bands, clip, margin=0.0):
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
        pts, valid = _ref_edge_hits(n, np.array([d0, d1]), None, bounds)
        p = np.concatenate([pts[valid], corners[(proj >= d0) & (proj <= d1)]])
        covers.append(_ref_cover(p, clip, margin) if len(p) else None)
    return _ref_pack(covers)


def _assert_same_covers(new, ref):
    (verts, ranges), (ref_verts, ref_ranges) = new, ref
    assert ranges == ref_ranges
    assert all(isinstance(a, int) and isinstance(c, int) for a, c in ranges)
    assert verts.dtype == ref_verts.dtype == np.float32 and verts.shape == ref_verts.shape
    assert verts.tobytes() == ref_verts.tobytes()


def _eye(cam_args, extents):
    cam = Camera(**cam_args)
    return cam.view_direction(), cam.projection_matrix(extents, 1.0) @ cam.view_matrix(extents)


angles = st.floats(-180, 180) | st.sampled_from([0.0, 45.0, 90.0, 180.0, -90.0])
cameras = st.fixed_dictionaries(
    {
        "azimuth": angles,
        "elevation": st.floats(-89, 89) | st.sampled_from([0.0, 45.0, 30.0]),
        "projection": st.sampled_from(["perspective", "orthographic"]),
        "distance": st.none() | st.sampled_from([0.3, 0.8, 3.0]),  # 0.3: the eye in the box
        "fov": st.floats(10, 90),
    }
)
lights = directions | st.sampled_from([(1, -1, -1), (0, 0, -1), (1, 0, 0)])
margins = st.sampled_from([0.0, 5.0 / 512, 2.0 / 64]) | st.floats(1e-3, 0.1)


@settings(max_examples=150, deadline=None)
@given(cameras, lights, any_extents, st.integers(1, 300), st.integers(1, 70), margins, st.data())
def test_slab_hulls_equal_the_reference(cam, wl, extents, count, per, margin, data):
    wv, eye_vp = _eye(cam, extents)
    bounds = data.draw(st.one_of(st.none(), sub_boxes(extents)))
    stack = half_angle_stack(wv, _unit(wl), extents, count, bounds)
    groups = [(s, min(s + per, count)) for s in range(0, count, per)]
    light_vp = light_matrix(_unit(wl), extents)
    for clip in (eye_vp, light_vp):
        _assert_same_covers(
            slab_hulls(stack, groups, extents, clip, margin),
            _ref_slab_hulls(stack, groups, extents, clip, margin),
        )


@settings(max_examples=100, deadline=None)
@given(cameras, lights, any_extents, st.integers(1, 300), st.integers(1, 70), margins, margins)
def test_covers_of_several_views_in_one_pass_equal_the_reference(
    cam, wl, extents, count, per, margin, other
):
    # the fused frame's eye (no margin) and light (a margin) covers, planned in one pass with a
    # margin per row, are each view's own covers
    wv, eye_vp = _eye(cam, extents)
    stack = half_angle_stack(wv, _unit(wl), extents, count)
    groups = [(s, min(s + per, count)) for s in range(0, count, per)]
    views = [(eye_vp, 0.0), (light_matrix(_unit(wl), extents), margin), (eye_vp, other)]
    for (clip, m), new in zip(views, slab_hulls_seen(stack, groups, extents, views), strict=True):
        _assert_same_covers(new, _ref_slab_hulls(stack, groups, extents, clip, m))


@settings(max_examples=100, deadline=None)
@given(cameras, lights, any_extents, st.integers(2, 300), st.integers(1, 70), margins, st.data())
def test_band_covers_equal_the_reference(cam, wl, extents, count, per, margin, data):
    wv, eye_vp = _eye(cam, extents)
    stack = half_angle_stack(wv, _unit(wl), extents, count)
    d = stack.distances
    groups = [(s, min(s + per, count)) for s in range(0, count, per)]
    bands = [(-np.inf if a == 0 else d[a], np.inf if b >= count else d[b]) for a, b in groups]
    half = 0.5 * np.asarray(extents)
    lo = -half * data.draw(st.floats(0.2, 1.5))
    hi = half * data.draw(st.floats(0.2, 1.5))
    _assert_same_covers(
        band_covers(stack.normal, lo, hi, bands, eye_vp, margin),
        _ref_band_covers(stack.normal, lo, hi, bands, eye_vp, margin),
    )


def test_covers_of_degenerate_views_equal_the_reference():
    extents = np.array([1.0, 1.0, 0.5])
    for cam in (
        {"azimuth": 0.0, "elevation": 0.0, "projection": "orthographic"},  # box: a rectangle
        {"azimuth": 90.0, "elevation": 0.0},
        {"azimuth": 45.0, "elevation": 0.0, "projection": "orthographic"},
        {"azimuth": 30.0, "elevation": 20.0, "distance": 0.2},  # the eye inside the box
    ):
        wv, eye_vp = _eye(cam, extents)
        for wl in ([1, -1, -1], [0, 0, -1], [0, -1, 0]):  # diagonal and axis-aligned edges
            stack = half_angle_stack(wv, _unit(wl), extents, 64)
            for groups in ([(s, s + 1) for s in range(64)], [(0, 64)], [(0, 5), (5, 64)]):
                for clip, margin in (
                    (eye_vp, 0.0),
                    (eye_vp, 0.03),
                    (light_matrix(wl, extents), 0.01),
                ):
                    _assert_same_covers(
                        slab_hulls(stack, groups, extents, clip, margin),
                        _ref_slab_hulls(stack, groups, extents, clip, margin),
                    )
    # a light along an axis: slice vertices (float32) within 1e-8 of the box corners (float64)
    extents = np.array([0.3, 0.7, 0.3])
    wv, eye_vp = _eye({"azimuth": 0.0, "elevation": 17.0, "fov": 10.0}, extents)
    for count in (2, 64):
        stack = half_angle_stack(wv, [0, 0, -1], extents, count)
        for groups in ([(0, count)], [(s, s + 1) for s in range(count)]):
            for margin in (0.0, 1 / 32):
                clip = light_matrix([0, 0, -1], extents)
                _assert_same_covers(
                    slab_hulls(stack, groups, extents, clip, margin),
                    _ref_slab_hulls(stack, groups, extents, clip, margin),
                )
    # no groups; a sub-box between two planes of a group, missed by both its slices
    extents = np.array([1.0, 1.0, 0.5])
    stack = half_angle_stack(
        [0, 0, -1], [0, 0, -1], extents, 8, (np.full(3, -0.01), np.full(3, 0.01))
    )
    wv, eye_vp = _eye({"azimuth": 10.0, "elevation": 5.0}, extents)
    for groups in ([], [(0, 8)], [(0, 4), (4, 8)], [(3, 4), (4, 5)]):
        _assert_same_covers(
            slab_hulls(stack, groups, extents, eye_vp),
            _ref_slab_hulls(stack, groups, extents, eye_vp),
        )


def _fan_area_and_hull_area(tri, points):
    t = tri.astype(np.float64).reshape(-1, 3, 2)
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    signed = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    hull = points[_ref_convex_hull_2d(points)]
    x, y = hull[:, 0], hull[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    return signed, area


@settings(max_examples=60, deadline=None)
@given(cameras, lights, extents_st, st.integers(16, 300), st.integers(1, 40), margins)
def test_covers_are_fans_covering_the_hull_once(cam, wl, extents, count, per, margin):
    wv, eye_vp = _eye(cam, extents)
    stack = half_angle_stack(wv, _unit(wl), extents, count)
    groups = [(s, min(s + per, count)) for s in range(0, count, per)]
    verts, ranges = slab_hulls(stack, groups, extents, eye_vp, margin)
    assert ranges[0][0] == 0 and sum(c for _, c in ranges) == len(verts)
    for (a, c), (start, stop) in zip(ranges, groups, strict=True):
        assert c % 3 == 0
        if c == 0:
            continue
        tri = verts[a : a + c]
        p = _ref_slab_points(stack, start, stop, extents)
        h = np.c_[p, np.ones(len(p))] @ eye_vp.T
        if np.any(h[:, 3] <= 1e-9):  # reaches behind the eye: the full screen
            assert c == 6 and np.abs(tri).max() == 1.0
            continue
        ndc = h[:, :2] / h[:, 3:4]
        if margin > 0:
            ndc = (ndc[:, None] + margin * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])).reshape(
                -1, 2
            )
        signed, area = _fan_area_and_hull_area(tri, ndc)
        # one fan from vertex 0, every triangle counter-clockwise: no overlap and no gap (up to
        # float32 rounding: a vertex the hull keeps nearly collinear with its neighbours, as on
        # an edge parallel to a diagonal of the margin's diamond, can make a sliver of either
        # orientation once the vertices are float32, in the reference as here)
        assert np.all(tri.reshape(-1, 3, 2)[:, 0] == tri[0])
        size = float(np.abs(tri).max()) ** 2  # float32 rounding of the vertices scales with it
        assert np.all(signed > -1e-7 * size)
        assert signed.sum() == pytest.approx(area, rel=1e-5, abs=1e-6 * size * len(signed))


def test_generic_views_take_the_vectorised_path(monkeypatch):
    from mspp import geometry

    calls = []
    monkeypatch.setattr(geometry, "_cover", lambda *a: calls.append(1) or _ref_cover(*a))
    extents = np.array([1.0, 1.0, 0.5])
    for azimuth in range(30, 390, 45):  # the benchmark's orbit
        wv, eye_vp = _eye({"azimuth": float(azimuth), "elevation": 20.0}, extents)
        wl = _unit([1, -1, -1])
        stack = half_angle_stack(wv, wl, extents, 512)
        groups = [(s, s + 16) for s in range(0, 512, 16)]
        new = slab_hulls(stack, groups, extents, eye_vp)
        assert new[1] == _ref_slab_hulls(stack, groups, extents, eye_vp)[1]
        slab_hulls(stack, groups, extents, light_matrix(wl, extents), margin=5.0 / 512)
    assert calls == []
    # exactly diagonal edges under a margin: left to the sequential algorithm
    wv, eye_vp = _eye({"azimuth": 0.0, "elevation": 0.0}, extents)
    stack = half_angle_stack(wv, _unit([1, -1, -1]), extents, 64)
    groups = [(s, s + 16) for s in range(0, 64, 16)]
    _assert_same_covers(
        slab_hulls(stack, groups, extents, eye_vp, 0.03),
        _ref_slab_hulls(stack, groups, extents, eye_vp, 0.03),
    )
    assert len(calls) > 0


def _pixels(points, clip, size):
    """Raster coordinates (pixels) of world points through ``clip``."""
    h = np.c_[points, np.ones(len(points))] @ clip.T
    return (h[:, :2] / h[:, 3:4] * 0.5 + 0.5) * np.asarray(size, dtype=float)


def test_raster_margin_computed():
    # ndc = 2 * world: 100 x 50 pixels per world unit on a 100 x 50 raster
    clip = np.diag([2.0, 2.0, 1.0, 1.0])
    box = (np.full(3, -0.5), np.full(3, 0.5))
    assert raster_margin(clip, (100, 50), [0, 0, 1], box) == pytest.approx(0.25 / 50)
    assert raster_margin(clip, (100, 50), [0, 0, 1], box, pixels=0.4) == pytest.approx(0.4 / 50)
    # a plane seen edge-on (the view axis lies in it), the box behind the eye: the cap
    assert raster_margin(clip, (100, 50), [1, 0, 0], box) == pytest.approx(0.01)
    behind = clip.copy()
    behind[3] = [0.0, 0.0, 1.0, 0.2]  # w < 0 at z = -0.5
    assert raster_margin(behind, (100, 50), [0, 0, 1], box) == pytest.approx(0.01)


@settings(max_examples=60, deadline=None)
@given(cameras, lights, extents_st, st.sampled_from([(64, 48), (8, 8), (512, 512)]))
def test_raster_margins_is_the_largest_margin_bit_for_bit(cam, wl, extents, size):
    """The batched margin of a frame's rasters (eye and light) is the largest single one,
    exactly: the slice polygons, and so the images, are those of one margin at a time."""
    wv, eye_vp = _eye(cam, extents)
    wl = _unit(wl)
    half = 0.5 * np.asarray(extents, dtype=np.float64)
    behind = np.diag([2.0, 2.0, 1.0, 1.0])
    behind[3] = [0.0, 0.0, 1.0, 0.2]  # w < 0 somewhere in the box: the cap
    for rasters in (
        [(eye_vp, size), (light_matrix(wl, extents), (size[0], size[0]))],
        [(eye_vp, size)],
        [(behind, size), (eye_vp, size)],
    ):
        for normal in (wl, half_angle_direction(wv, wl)[0]):
            want = max(raster_margin(c, s, normal, (-half, half)) for c, s in rasters)
            assert raster_margins(rasters, normal, (-half, half)) == want


def _numpy_margin(clip, size, normal, box, pixels=0.25):
    """raster_margin as NumPy arrays of the eight corners (its definition before the floats)."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in box)
    corners = np.where(((np.arange(8)[:, None] >> np.arange(3)) & 1) == 1, hi, lo)
    cap = 0.01 * float(np.max(hi - lo))
    c = np.c_[corners, np.ones(8)] @ clip.T
    w = c[:, 3]
    if np.any(w <= 1e-9):
        return cap
    jac = (clip[None, :2, :3] * w[:, None, None] - c[:, :2, None] * clip[None, 3:4, :3]) / (
        w[:, None, None] ** 2
    )
    jac *= 0.5 * np.asarray(size, dtype=np.float64)[None, :, None]
    n = np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal)
    u = np.cross([1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0], n)
    u /= np.linalg.norm(u)
    a, b = jac @ u, jac @ np.cross(n, u)
    frob = (a * a).sum(axis=1) + (b * b).sum(axis=1)
    det = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    small = 2.0 * det * det / (frob + np.sqrt(np.maximum(frob * frob - 4.0 * det * det, 0.0)))
    stretch = float(np.sqrt(np.maximum(small, 0.0)).min())
    return cap if stretch * cap <= pixels else pixels / stretch


@settings(max_examples=60, deadline=None)
@given(cameras, lights, extents_st, st.sampled_from([(64, 48), (8, 8), (512, 512)]))
def test_raster_margin_in_floats_is_numpys_to_rounding(cam, wl, extents, size):
    """The margin worked in Python floats is the one of NumPy arrays to rounding: NumPy's
    products of matrices add in their own order, and where a corner's map is nearly
    isotropic the closed form's sqrt(frob^2 - 4 det^2) keeps only half the digits of either
    (a relative difference up to about sqrt(eps), 1.5e-8)."""
    wv, eye_vp = _eye(cam, extents)
    wl = _unit(wl)
    half = 0.5 * np.asarray(extents, dtype=np.float64)
    box = (-half * 0.9, half)
    for clip, raster in ((eye_vp, size), (light_matrix(wl, extents), (size[0], size[0]))):
        for normal in (wl, half_angle_direction(wv, wl)[0], (0.0, 0.0, 1.0)):
            want = _numpy_margin(clip, raster, normal, box)
            assert raster_margin(clip, raster, normal, box) == pytest.approx(want, rel=1e-7)


@settings(max_examples=60, deadline=None)
@given(
    cameras.filter(lambda c: c["distance"] != 0.3),
    lights,
    extents_st,
    st.integers(1, 24),
    st.sampled_from([(64, 48), (512, 512)]),
)
def test_grown_slices_contain_the_box_polygons_by_a_quarter_pixel(cam, wl, extents, count, size):
    """Cut from the box grown by the rasters' margin, every slice polygon holds its exact
    plane/box polygon with a quarter of a pixel to spare in each raster: no rounding of a
    rasteriser (1/16 pixel at GL's minimum) loses a pixel centre whose ray meets the plane in
    the box. The planes are those of the box."""
    wv, eye_vp = _eye(cam, extents)
    wl = _unit(wl)
    rasters = [(eye_vp, size), (light_matrix(wl, extents), (size[0], size[0]))]
    stack = half_angle_stack(wv, wl, extents, count, rasters=rasters)
    plain = half_angle_stack(wv, wl, extents, count)
    np.testing.assert_array_equal(stack.distances, plain.distances)
    assert stack.margin > 0 and plain.margin == 0
    half = 0.5 * np.asarray(extents)
    cap = 0.01 * float(np.max(extents))
    for clip, raster in rasters:
        own = raster_margin(clip, raster, stack.normal, (-half, half))
        if own >= cap:  # capped: no pixel promise
            continue
        for k in range(count):
            exact = plane_box_polygon(stack.normal, stack.distances[k], extents)
            if len(exact) < 3:
                continue
            grown = _pixels(stack.vertices[stack.first[k] : stack.first[k + 1]], clip, raster)
            hull = grown[convex_hull_2d(grown)]
            if len(hull) < 3:
                continue
            edges = np.roll(hull, -1, axis=0) - hull
            normals = np.c_[edges[:, 1], -edges[:, 0]] / np.linalg.norm(edges, axis=1)[:, None]
            inside = -((_pixels(exact, clip, raster)[:, None, :] - hull[None]) * normals).sum(-1)
            assert inside.min() >= 0.2 * stack.margin / own, (k, inside.min())


def _polygon_area(p: np.ndarray) -> float:
    if len(p) < 3:
        return 0.0
    return 0.5 * float(np.linalg.norm(np.cross(p[1:-1] - p[0], p[2:] - p[0]).sum(axis=0)))


@pytest.mark.parametrize("seed", range(4))
def test_cut_polygons_are_the_cpu_polygons(seed):
    """The vertex shader's cut (geometry.cut_polygons, its NumPy reference): the same vertices
    as the CPU's de-duplicated polygons, the same area (repeated vertices add triangles of none),
    also for planes through corners and along edges, and nothing for planes off the box."""
    from mspp.geometry import _polygons, cut_polygons

    rng = np.random.default_rng(seed)
    normals = [rng.normal(size=3) for _ in range(12)]
    normals += [np.array(v, dtype=float) for v in ((1, 1, 0), (0, 0, -1), (1, -1, 1), (0, 1, 2))]
    for n in normals:
        n = n / np.linalg.norm(n)
        ext = rng.uniform(0.3, 1.0, 3)
        lo, hi = -ext / 2 - rng.uniform(0, 0.02), ext / 2 + rng.uniform(0, 0.02)
        d, _ = slice_distances(n, ext, 37)
        proj = np.array(list(itertools.product(*zip(lo, hi, strict=True)))) @ n
        # through corners (those between the extremes: a plane that only touches the box
        # gets no area, where the CPU may keep a face), and off the box
        inner = proj[(proj > proj.min() + 1e-12) & (proj < proj.max() - 1e-12)]
        d = np.concatenate([d, inner, [proj.min() - 0.1, proj.max() + 0.1]])
        rows, counts = _polygons(n, d, ext, (lo, hi))
        poly = cut_polygons(n, d, lo, hi)
        live = (d >= proj.min()) & (d <= proj.max())  # the planes that meet the box
        start = np.cumsum(counts) - counts
        for k in range(len(d)):
            ref = rows[start[k] : start[k] + counts[k]]
            assert abs(_polygon_area(poly[k]) - _polygon_area(ref)) < 1e-12
            assert live[k] >= (counts[k] >= 3)
            if counts[k] >= 3:
                gap = np.linalg.norm(poly[k][:, None] - ref[None], axis=-1)
                assert gap.min(axis=1).max() < 1e-12 and gap.min(axis=0).max() < 1e-12
            want = d[k] if live[k] else poly[k][0] @ n  # off the box: one corner, repeated
            np.testing.assert_allclose(poly[k] @ n, want, atol=1e-12)


def test_a_cut_stack_holds_no_vertices():
    """A stack left to the vertex shader: 12 vertices a slice, no CPU arrays; its ``vertices``
    (the fans of cut_polygons) cover what the CPU stack covers."""
    wv, wl, ext = _unit([0.3, -0.2, -0.9]), _unit([0.5, -0.7, -0.5]), np.array([1.0, 0.8, 0.6])
    cut = half_angle_stack(wv, wl, ext, 40, slab=1.2, cut=True)
    cpu = half_angle_stack(wv, wl, ext, 40, slab=1.2)
    assert cut.cut and not cpu.cut and cut.cpu_vertices is None
    np.testing.assert_array_equal(cut.first, 12 * np.arange(41))
    from mspp.geometry import _grown

    np.testing.assert_allclose(cut.bounds, _grown(ext, cpu.bounds, 0.0))
    assert cut.margin == cpu.margin and len(cut.vertices) == 12 * 40

    def areas(s):
        t = s.vertices.reshape(-1, 3, 3).astype(np.float64)
        a = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        return np.bincount(s.slice_ids[::3], weights=a, minlength=s.count)

    np.testing.assert_allclose(areas(cut), areas(cpu), atol=1e-6)
