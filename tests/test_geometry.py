"""Slice geometry (NumPy): polygons lie on the plane and the box, are convex and ordered; slice
stacks have the right count, spacing and order for any direction (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mspp.geometry import (
    box_corners,
    half_angle_direction,
    half_angle_stack,
    plane_box_polygon,
    slice_distances,
    view_aligned_stack,
)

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
