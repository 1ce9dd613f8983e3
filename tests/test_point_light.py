"""Point lights: the slice order every light ray agrees with, the perspective light projection,
a block's shadow of the size and place perspective projection gives it, and MSPP / fused MSPP
equal to half-angle with a point light."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mspp
from mspp import Camera, DirectionalLight, PointLight, TransferFunction, Volume
from mspp.geometry import (
    MIN_LIGHT_COSINE,
    box_corners,
    half_angle_direction,
    point_light_direction,
    point_light_matrix,
)
from mspp.scene import srgb_to_linear

from .test_geometry import _unit, directions, extents_st
from .test_render import SYN_TF, _synthetic, fit_ortho, to8


# -- geometry ------------------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(directions, directions, extents_st, st.floats(1.001, 6.0))
def test_point_light_slices_are_crossed_in_order(wv, towards, extents, factor):
    radius = 0.5 * np.linalg.norm(extents)
    p = _unit(towards) * radius * factor
    h, ftb = point_light_direction(_unit(wv), p, extents)
    rays = box_corners(extents) - p
    # every light ray goes towards increasing dot(h, x): the slice order carries the light
    assert np.all(rays @ h > 0)
    wc = _unit(-p)
    cos = (rays / np.linalg.norm(rays, axis=1, keepdims=True)) @ h
    assert (
        cos.min() >= min(MIN_LIGHT_COSINE, (rays @ wc / np.linalg.norm(rays, axis=1)).min()) - 1e-6
    )
    # the eye order is the half-angle rule's for the central direction
    assert ftb == (np.dot(_unit(wv), wc) >= 0)
    # h lies between the half-angle vector and wc
    h0, _ = half_angle_direction(wv, wc)
    assert np.dot(np.cross(h0, h), np.cross(h0, wc)) >= -1e-9


def test_point_light_direction_is_the_half_angle_when_that_suffices():
    ext = np.ones(3)
    p = np.array([0.0, 0.0, 6.0])  # far: rays within a few degrees of wc = -z
    wv = _unit([0.3, 0.0, -1.0])
    h, ftb = point_light_direction(wv, p, ext)
    h0, _ = half_angle_direction(wv, -p / 6.0)
    np.testing.assert_allclose(h, h0, atol=1e-12)
    assert ftb
    # close and opposite the view: the half-angle vector leaves some corner behind; fall back
    p, wv = np.array([0.0, 0.0, -0.9]), _unit([1.0, 0.0, 0.05])
    h0, _ = half_angle_direction(wv, -p / 0.9)
    assert ((box_corners(ext) - p) @ h0).min() <= 0  # the plain half-angle would not do
    h, ftb = point_light_direction(wv, p, ext)
    assert np.all((box_corners(ext) - p) @ h > 0) and ftb


def test_point_light_inside_the_bounding_sphere_is_refused():
    with pytest.raises(mspp.InputError, match="bounding sphere"):
        point_light_direction([0, 0, -1], [0.5, 0.5, 0.3], np.ones(3))


def test_point_light_matrix_is_a_perspective_from_the_light():
    p = np.array([0.4, 1.1, 0.9])
    corners = box_corners(np.array([1.0, 0.8, 0.6]))
    m = point_light_matrix(p, corners)
    clip = np.c_[corners, np.ones(8)] @ m.T
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.all(np.abs(ndc) <= 1.0) and np.abs(ndc[:, :2]).max() > 0.95
    # points on one ray from the light share their light-buffer coordinate
    far = p + 1.7 * (corners - p)
    clip2 = np.c_[far, np.ones(8)] @ m.T
    np.testing.assert_allclose(clip2[:, :2] / clip2[:, 3:], ndc[:, :2], atol=1e-12)


# -- rendering -----------------------------------------------------------------------------------

TOP = fit_ortho(np.ones(3), 0.5, azimuth=0, elevation=0)  # looks down -z, x right, y up
TF = TransferFunction(
    color=((0, 1, 1, 1), (1, 1, 1, 1)),
    opacity=((0.0, 0.0), (0.2, 0.0), (0.5, 0.9), (0.75, 1.0), (1.0, 1.0)),
)
BLOCK = (26, 38, 26, 38, 40, 56)  # voxels: x0, x1, y0, y1, z0, z1 (a raised block)


def _floor_and_raised_block(with_block: bool) -> Volume:
    a = np.zeros((64, 64, 64), np.float32)
    a[4:8] = 0.5  # floor: z voxels 4..7
    if with_block:
        x0, x1, y0, y1, z0, z1 = BLOCK
        a[z0:z1, y0:y1, x0:x1] = 1.0
    return Volume(a, window=(0.0, 1.0))


def _hull_distance(pts: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Signed distance of points ``q`` (k, 2) inside the convex hull of ``pts`` (positive
    inside): the smallest distance to the hull's edge lines."""
    from mspp.geometry import convex_hull_2d

    hull = pts[convex_hull_2d(pts)]
    a, b = hull, np.roll(hull, -1, axis=0)
    e = b - a
    inward = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
    return ((q[:, None, :] - a[None]) * inward[None]).sum(-1).min(axis=1)


def test_point_light_shadow_has_the_perspective_size_and_place(make_renderer):
    ka = 0.3
    v = 1 / 64
    p = np.array([0.2, 0.1, 1.0])  # world, above the block and off its centre
    light = PointLight(position=tuple(p), ambient=ka, space="world")
    r = make_renderer((64, 64))
    kw = dict(
        tf=TF,
        camera=TOP,
        light=light,
        method="half-angle",
        slices=192,
        background=(0, 0, 0),
        light_size=256,
    )
    with_block = r.render(_floor_and_raised_block(True), **kw)[..., :3].astype(int)
    floor_only = r.render(_floor_and_raised_block(False), **kw)[..., :3].astype(int)
    floor_unlit = r.render(_floor_and_raised_block(False), **{**kw, "shadows": False})[..., :3]

    # the block's corners projected from the light onto the floor's planes z_f (similar
    # triangles: q' = p + (q - p) (p_z - z_f) / (p_z - q_z)); the floor faces the light at
    # voxel heights 4..8
    x0, x1, y0, y1, z0, z1 = (np.array(BLOCK) * v - 0.5).tolist()
    corners = np.array([(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
    c = (np.arange(64) + 0.5) / 64 - 0.5
    q = np.stack(np.meshgrid(c, c[::-1]), axis=-1).reshape(-1, 2)  # pixel centres, row 0 = +y
    inside = []
    for zf in (4 * v - 0.5, 8 * v - 0.5):
        s = (p[2] - zf) / (p[2] - corners[:, 2])
        proj = p[:2] + (corners[:, :2] - p[:2]) * s[:, None]
        inside.append(_hull_distance(proj, q).reshape(64, 64))
    m = 2.5 * v  # margin for trilinear ramps and slice spacing
    x, y = q[:, 0].reshape(64, 64), q[:, 1].reshape(64, 64)
    in_block = (x > x0 - m) & (x < x1 + m) & (y > y0 - m) & (y < y1 + m)
    core = ~in_block & (np.minimum(*inside) > m)
    outside = ~in_block & (np.maximum(*inside) < -m)
    # magnified 2.2x and shifted away from the light: a ring around the block, wider on the
    # side away from the light (an orthographic light would hide it under the block)
    assert core.sum() > 150 and outside.sum() > 1500
    assert core[x < x0 - 6 * v].sum() > 30 and core[x > x1 + 2 * v].sum() == 0

    assert np.abs(with_block[outside] - floor_only[outside]).max() <= 1
    expected = to8(ka * srgb_to_linear(floor_unlit[core] / 255.0))
    assert np.abs(with_block[core] - expected).max() <= 2
    assert (floor_only[core] - with_block[core]).min() >= 40


@pytest.mark.parametrize(
    "light",
    [PointLight((0.3, 0.9, 0.6), space="world"), PointLight((1.2, -0.3, -0.4), space="world")],
)
def test_mspp_and_fused_equal_half_angle_with_a_point_light(make_renderer, light):
    vol, r = _synthetic(), make_renderer((96, 80))
    kw = dict(
        tf=SYN_TF, camera=Camera(azimuth=35, elevation=25), light=light, slices=96, light_size=96
    )
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    for method, n in (("mspp", 4), ("mspp", 8), ("mspp-fused", 16)):
        img = r.render(vol, method=method, slices_per_pass=n, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, (method, n)
    dark = r.render(vol, method="half-angle", **{**kw, "shadows": False}).astype(int)
    assert (dark - ref)[..., :3].max() >= 40  # the shadows are really there


def test_a_far_point_light_is_a_directional_light(make_renderer):
    vol, r = _synthetic(), make_renderer((64, 56))
    wl = _unit([1.0, -1.0, -1.0])
    kw = dict(tf=SYN_TF, camera=Camera(azimuth=35, elevation=25), slices=64, light_size=64)
    ref = r.render(vol, light=DirectionalLight(tuple(wl), space="world"), **kw).astype(int)
    far = r.render(vol, light=PointLight(tuple(-400 * wl), space="world"), **kw).astype(int)
    assert np.abs(far - ref).max() <= 2


def test_point_light_in_view_space_turns_with_the_camera(make_renderer):
    cam = Camera(azimuth=70, elevation=-20, target=(0.1, 0.0, 0.0))
    light = PointLight((0.5, 1.0, 1.5), space="view")
    world = cam.target + cam.basis().T @ np.array([0.5, 1.0, 1.5])
    np.testing.assert_allclose(light.world_position(cam), world)
    r = make_renderer((32, 32))
    kw = dict(tf=SYN_TF, camera=cam, slices=32, light_size=32)
    a = r.render(_synthetic(), light=light, **kw)
    b = r.render(_synthetic(), light=PointLight(tuple(world), space="world"), **kw)
    assert np.array_equal(a, b)
    with pytest.raises(mspp.InputError, match="bounding sphere"):
        r.render(_synthetic(), light=PointLight((0.1, 0.2, 0.3)), **kw)


def test_cli_light_pos(tmp_path, gl, capsys):
    from PIL import Image

    from mspp.cli import main

    src, out = tmp_path / "syn.npy", tmp_path / "out.png"
    np.save(src, np.asarray(_synthetic().data))
    argv = ["render", str(src), "-o", str(out), "--size", "32x32", "--slices", "32"]
    assert main([*argv, "--light-pos", "0.3,0.9,1.2", "--method", "half-angle"]) == 0
    assert np.asarray(Image.open(out)).shape == (32, 32, 4)
    out.unlink()
    assert main([*argv, "--light-pos", "0.1,0.1,0.1"]) == 2
    assert main([*argv, "--light-pos", "0,0,3", "--light-dir", "0,0,-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "bounding sphere" in err[0] and "not both" in err[1]
    assert not out.exists()


def test_viewer_drag_swings_a_point_light_about_the_target():
    from mspp.viewer.controls import move_light

    cam = Camera(azimuth=30, elevation=10, target=(0.1, 0.0, 0.0))
    for space in ("view", "world"):
        light = PointLight((0.4, 1.0, 1.2), space=space)
        moved = move_light(light, cam, 40.0, -25.0)
        assert moved.space == space and moved.position != light.position
        target = np.asarray(cam.target)
        before = np.linalg.norm(light.world_position(cam) - target)
        after = np.linalg.norm(moved.world_position(cam) - target)
        assert after == pytest.approx(before)  # a swing, not a push
