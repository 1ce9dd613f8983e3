"""Opaque surfaces with the volume (meshes and the ground), against computed answers: a quad in
front hides the volume, one behind it is hidden where the volume is opaque and shows where it is
empty, a surface inside a translucent slab is seen through the slab's closed form, a block's
shadow falls on the ground where the light projects it, a mesh's shadow falls into the volume
where the light projects it; every method, both compositing orders, and MSPP / fused MSPP equal
to half-angle with surfaces. Plus reading meshes (OBJ, PLY, STL) and the CLI options."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mspp
from mspp import Camera, DirectionalLight, Ground, Mesh, PointLight, TransferFunction, Volume
from mspp.mesh import mesh_transform
from mspp.methods import METHODS as REGISTRY
from mspp.scene import srgb_to_linear

from .test_render import (
    FLOOR_TF,
    SHADOWED,
    SYN_TF,
    _synthetic,
    fit_ortho,
    flat_tf,
    synthetic_scene,
    to8,
)

TOP = fit_ortho(np.ones(3), 0.5, azimuth=0, elevation=0)  # looks down -z, x right, y up
# every method but MIP (its image is no composite), at its example slices per pass
METHODS = [(m.name, m.default_slices_per_pass) for m in REGISTRY.values() if m.name != "mip"]
ORDERS = {  # light travelling along the view (front-to-back) or against it (back-to-front)
    "front-to-back": (0.3, 0.2, -1.0),
    "back-to-front": (0.3, 0.2, 1.0),
}
ALBEDO = (0.9, 0.35, 0.2)
KA = 0.3
v = 1 / 64  # a voxel of the 64^3 test volumes


def _pixels():
    """World x, y of the 64 x 64 pixel centres of TOP (row 0 = +y)."""
    c = (np.arange(64) + 0.5) / 64 - 0.5
    return np.meshgrid(c, c[::-1])


def _square(z: float, half: float, **kw) -> Mesh:
    return Mesh.quad([(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)], **kw)


def _quad_colour(wl) -> np.ndarray:
    """The quad's shaded colour lit by ``wl`` (world), seen from +z: its visible normal is +z."""
    wl = np.asarray(wl, dtype=float) / np.linalg.norm(wl)
    diffuse = max(-wl[2], 0.0)
    return srgb_to_linear(ALBEDO) * (KA + (1 - KA) * diffuse)


@pytest.mark.parametrize("order", list(ORDERS))
@pytest.mark.parametrize("method,n", METHODS)
def test_quad_in_front_hides_the_volume(make_renderer, method, n, order):
    vol = Volume(np.ones((16, 16, 16), np.float32))
    light = DirectionalLight(ORDERS[order], ambient=KA, space="world")
    quad = _square(0.7, 0.25, color=ALBEDO)  # above the box, facing the eye
    r = make_renderer((64, 64))
    kw = dict(
        tf=flat_tf((0.4, 0.7, 0.9), 0.2),
        camera=TOP,
        light=light,
        method=method,
        slices_per_pass=n,
        slices=48,
        background=(0, 0, 0),
        light_size=64,
    )
    img = r.render(vol, meshes=[quad], **kw)[..., :3].astype(int)
    bare = r.render(vol, **kw)[..., :3].astype(int)
    x, y = _pixels()
    under = (np.abs(x) < 0.25 - 1.5 * v) & (np.abs(y) < 0.25 - 1.5 * v)
    outside = (np.abs(x) > 0.25 + 1.5 * v) | (np.abs(y) > 0.25 + 1.5 * v)
    # nothing between the light and the quad: its colour is its shading alone
    assert np.abs(img[under] - to8(_quad_colour(light.direction))).max() <= 1
    assert np.abs(bare[under] - img[under]).min() >= 20  # the volume was really there
    if not r.stats.shadows:  # the quad shadows the volume under it only with shadows on
        assert np.abs(img[outside] - bare[outside]).max() <= 1


@pytest.mark.parametrize("order", list(ORDERS))
@pytest.mark.parametrize("method,n", METHODS)
def test_quad_behind_is_hidden_where_the_volume_is_opaque(make_renderer, method, n, order):
    a = np.zeros((64, 64, 64), np.float32)
    a[16:48, 24:40, 24:40] = 1.0  # an opaque block: x, y voxels 24..39
    vol = Volume(a, window=(0.0, 1.0))
    light = DirectionalLight(ORDERS[order], ambient=KA, space="world")
    quad = _square(-0.7, 0.8, color=ALBEDO)  # below the box, covering the whole view
    r = make_renderer((64, 64))
    kw = dict(
        tf=FLOOR_TF,
        camera=TOP,
        light=light,
        method=method,
        slices_per_pass=n,
        slices=96,
        background=(0, 0, 0),
        shadows=False,
    )
    img = r.render(vol, meshes=[quad], **kw)[..., :3].astype(int)
    bare = r.render(vol, **kw)[..., :3].astype(int)
    x, y = _pixels()
    block = (np.abs(x) < 0.125 - 1.5 * v) & (np.abs(y) < 0.125 - 1.5 * v)
    empty = (np.abs(x) > 0.125 + 1.5 * v) | (np.abs(y) > 0.125 + 1.5 * v)
    assert np.abs(img[block] - bare[block]).max() <= 1  # the opaque block hides the quad
    assert bare[block].min() >= 40
    assert np.abs(img[empty] - to8(_quad_colour(light.direction))).max() <= 1


@pytest.mark.parametrize("order", list(ORDERS))
@pytest.mark.parametrize("method,n", METHODS)
def test_surface_inside_the_volume_is_seen_through_it(make_renderer, method, n, order):
    """A quad halfway down a constant slab: C + (1 - A) * S with C, A the closed form of the
    16 slices in front of it (light along the view: axis-aligned slices)."""
    vol = Volume(np.ones((16, 16, 16), np.float32))  # d0 = 1/16: the box is 16 steps deep
    rgb, alpha0, slices = (0.8, 0.7, 0.5), 0.1, 32
    wl = (0.0, 0.0, -1.0) if order == "front-to-back" else (0.0, 0.0, 1.0)
    light = DirectionalLight(wl, ambient=KA, space="world")
    quad = _square(0.0, 0.3, color=ALBEDO)  # exactly between slices 15 and 16
    r = make_renderer((32, 32))
    img = r.render(
        vol,
        tf=flat_tf(rgb, alpha0),
        camera=fit_ortho(vol.extents, 0.5, azimuth=0, elevation=0),
        light=light,
        method=method,
        slices_per_pass=n,
        slices=slices,
        background=(0, 0, 0),
        shadows=False,
        meshes=[quad],
    )
    a_front = 1 - (1 - alpha0) ** 8  # 16 of 32 slices of half a reference step each
    expected = srgb_to_linear(rgb) * a_front + (1 - a_front) * _quad_colour(wl)
    got = img[8:24, 8:24, :3].reshape(-1, 3).astype(int)
    assert np.abs(got - to8(expected)).max() <= 1


def _block_only() -> Volume:
    a = np.zeros((64, 64, 64), np.float32)
    a[16:28, 24:40, 24:40] = 1.0  # x, y voxels 24..39, z 16..27
    return Volume(a, window=(0.0, 1.0))


@pytest.mark.parametrize("method,n", SHADOWED)
def test_ground_shadow_of_a_block_falls_where_projected(make_renderer, method, n):
    half = 0.75  # the view: x, y in [-0.75, 0.75], beyond the box
    cam = Camera(
        projection="orthographic",
        fov=30,
        distance=half / math.tan(math.radians(15)),
        azimuth=0,
        elevation=90,
        up="+z",
    )
    light = DirectionalLight((1.0, 0.0, -1.0), ambient=KA, space="world")
    ground = Ground(color=(0.7, 0.7, 0.7))  # the plane z = -0.5 under the box
    r = make_renderer((96, 96))
    kw = dict(
        tf=FLOOR_TF,
        camera=cam,
        light=light,
        method=method,
        slices_per_pass=n,
        slices=128,
        background=(0, 0, 0),
        light_size=256,
        ground=ground,
    )
    img = r.render(_block_only(), **kw)[..., :3].astype(int)
    empty = Volume(np.zeros((4, 4, 4), np.float32), window=(0, 1))  # 0 at s = 0: clear
    plain = r.render(empty, **kw)[..., :3].astype(int)
    c = ((np.arange(96) + 0.5) / 96 * 2 - 1) * half
    x, y = np.meshgrid(c, c[::-1])
    # A ground point (x, y, -1/2) is in the block's shadow when its ray towards the light,
    # (x - s, y, -1/2 + s), meets the block: s in [1/4, 7/16] (the block's heights) and x - s in
    # [-1/8, 1/8]: x in [1/8, 9/16], |y| < 1/8. Beyond the box (x > 1/2) too.
    m = 2.5 * v
    in_block = (np.abs(x) < 0.125 + m) & (np.abs(y) < 0.125 + m)
    core = (x > 0.125 + m) & (x < 0.5625 - m) & (np.abs(y) < 0.125 - m)
    outside = ~in_block & ((x < 0.125 - m) | (x > 0.5625 + m) | (np.abs(y) > 0.125 + m))
    assert core.sum() > 200 and (core & (x > 0.5)).sum() > 8
    lit = to8(srgb_to_linear(ground.color) * (KA + (1 - KA) * math.sqrt(0.5)))
    shadowed = to8(srgb_to_linear(ground.color) * KA)
    assert np.abs(plain[outside] - lit).max() <= 1  # the ground alone: Lambert, computed
    assert np.abs(img[outside] - plain[outside]).max() <= 1  # unchanged outside the shadow
    assert np.abs(img[core] - shadowed).max() <= 1  # only ambient light in the shadow


@pytest.mark.parametrize("method,n", SHADOWED)
def test_mesh_casts_its_shadow_into_the_volume(make_renderer, method, n):
    a = np.zeros((64, 64, 64), np.float32)
    a[4:8] = 0.5  # a floor: z voxels 4..7
    floor = Volume(a, window=(0.0, 1.0))
    light = DirectionalLight((0.5, 0.0, -1.0), ambient=KA, space="world")
    quad = _square(0.0, 0.15, color=ALBEDO)  # halfway up the box, over the floor
    r = make_renderer((64, 64))
    kw = dict(
        tf=FLOOR_TF,
        camera=TOP,
        light=light,
        method=method,
        slices_per_pass=n,
        slices=128,
        background=(0, 0, 0),
        light_size=128,
    )
    img = r.render(floor, meshes=[quad], **kw)[..., :3].astype(int)
    bare = r.render(floor, **kw)[..., :3].astype(int)
    unlit = r.render(floor, **{**kw, "shadows": False})[..., :3]
    x, y = _pixels()
    # A floor sample at height z_f (voxels 4..8 face the light) is in the quad's shadow when
    # its ray towards the light, (x - s/2, y, z_f + s), meets the quad at z = 0: x - z_f / 2...
    # shifted by -z_f / 2 in [3/16, 7/32] from the quad's [-0.15, 0.15].
    m = 2.5 * v
    hidden = (np.abs(x) < 0.15 + m) & (np.abs(y) < 0.15 + m)  # the quad itself, seen from above
    core = ~hidden & (x > -0.15 + 7 / 32 + m) & (x < 0.15 + 3 / 16 - m) & (np.abs(y) < 0.15 - m)
    outside = ~hidden & (
        (x < -0.15 + 3 / 16 - m) | (x > 0.15 + 7 / 32 + m) | (np.abs(y) > 0.15 + m)
    )
    assert core.sum() > 60 and outside.sum() > 2000
    assert np.abs(img[outside] - bare[outside]).max() <= 1
    expected = to8(KA * srgb_to_linear(unlit[core] / 255.0))
    assert np.abs(img[core] - expected).max() <= 2
    assert (bare[core] - img[core]).min() >= 40


LIGHTS = {
    "front-to-back": DirectionalLight((1, -1, -1)),
    "back-to-front": DirectionalLight((0.4, -0.3, 1.0)),
    "point": PointLight((0.5, 1.1, 0.7), space="world"),
}


@pytest.mark.parametrize("lighting", list(LIGHTS))
def test_mspp_and_fused_equal_half_angle_with_surfaces(make_renderer, lighting):
    vol, r = _synthetic(), make_renderer((96, 80))
    meshes = [
        Mesh.quad(
            [(-0.6, -0.2, 0.1), (0.6, -0.2, 0.1), (0.6, 0.1, 0.1), (-0.6, 0.1, 0.1)],
            color=(0.9, 0.3, 0.2),
        ),
        Mesh.box((-0.15, -0.15, -0.15), (0.15, 0.15, 0.15), color=(0.2, 0.6, 0.9)),
    ]
    kw = dict(synthetic_scene(LIGHTS[lighting]), meshes=meshes, ground=True)
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    cases = (("mspp", 4), ("mspp", 8), ("mspp-fused", 8), ("mspp-fused", 32), ("mspp-fused", 48))
    for method, n in cases:
        img = r.render(vol, method=method, slices_per_pass=n, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, (method, n)
    dark = r.render(vol, method="half-angle", **{**kw, "shadows": False}).astype(int)
    assert (dark - ref)[..., :3].max() >= 40  # shadows are really there


def test_frame_statistics_with_surfaces(make_renderer):
    r = make_renderer((32, 32))
    box = Mesh.box((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1))
    kw = dict(tf=SYN_TF, slices=40, meshes=[box], ground=True)
    r.render(_synthetic(), method="half-angle", **kw)
    # caster + geometry + per slice (eye, light, surface) + resolve
    assert r.stats.passes == 2 + 3 * 40 + 1
    r.render(_synthetic(), method="mspp", slices_per_pass=4, **kw)
    assert r.stats.passes == 2 + 4 * 10 + 1
    ls = r.stats.light_size
    assert ls == 128  # the image's larger side, at least 128
    light = 4 * ls**2 * 5  # A and L_0..L_3, float32
    surfaces = 32 * 32 * (16 + 16 + 4 + 4) + ls**2 * 8  # geometry buffer, T; caster map
    assert r.stats.buffer_bytes == 32 * 32 * (16 + 4) + light + surfaces
    r.render(_synthetic(), method="mspp", slices_per_pass=4, shadows=False, **kw)
    assert r.stats.passes == 1 + 10 + 1  # no caster map, no surface passes
    assert r.stats.buffer_bytes == 32 * 32 * (16 + 4) + 32 * 32 * 40


# -- meshes from files, the API's checks and the CLI ---------------------------------------------


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl"])
def test_mesh_load_reads_obj_ply_stl(tmp_path, suffix):
    import trimesh

    path = tmp_path / f"box{suffix}"
    trimesh.creation.box((0.2, 0.4, 0.6)).export(path)
    t = mesh_transform(0.5, (0.1, 0.0, -0.2), (0, 0, 90))
    m = Mesh.load(path, color=(1, 0, 0), transform=t)
    assert len(m.faces) == 12 and m.name == path.name
    w = m.world_vertices()
    # scaled by 1/2, turned 90 degrees about z (x <-> y), moved
    np.testing.assert_allclose(w.max(axis=0) - w.min(axis=0), [0.2, 0.1, 0.3], atol=1e-6)
    np.testing.assert_allclose((w.max(axis=0) + w.min(axis=0)) / 2, [0.1, 0.0, -0.2], atol=1e-6)


def test_bad_meshes_are_refused(tmp_path):
    with pytest.raises(mspp.InputError, match="not found"):
        Mesh.load(tmp_path / "nope.obj")
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00" * 7)
    with pytest.raises(mspp.InputError, match=r"bad\.stl"):
        Mesh.load(bad)
    with pytest.raises(mspp.InputError, match="expected one of"):
        Mesh.load(tmp_path.joinpath("x.txt").write_text("hi") and tmp_path / "x.txt")
    with pytest.raises(mspp.InputError, match="face indices"):
        Mesh(np.zeros((3, 3)), [[0, 1, 3]])
    with pytest.raises(mspp.InputError, match="scale must be positive"):
        mesh_transform(0.0)
    with pytest.raises(mspp.InputError, match=r"mspp\.Mesh"):
        mspp.render(_synthetic(), size=(8, 8), slices=4, meshes=["a.obj"])


def test_cli_meshes_and_ground(tmp_path, gl, capsys):
    import trimesh
    from PIL import Image

    from mspp.cli import main

    src, out, obj = tmp_path / "syn.npy", tmp_path / "out.png", tmp_path / "box.obj"
    np.save(src, np.asarray(_synthetic().data))
    trimesh.creation.box((0.3, 0.3, 0.3)).export(obj)
    argv = ["render", str(src), "-o", str(out), "--size", "40x32", "--slices", "24"]
    geo = [
        "--mesh",
        str(obj),
        "--mesh-color",
        "200,60,40",
        "--mesh-scale",
        "0.8",
        "--mesh-rotate",
        "0,30,0",
        "--mesh-offset",
        "0.3,0,0.2",
        "--mesh",
        str(obj),
        "--ground",
        "--ground-color",
        "0.5,0.6,0.5",
    ]
    assert main([*argv, *geo]) == 0
    with_geo = np.asarray(Image.open(out)).astype(int)
    assert main(argv) == 0
    assert np.abs(with_geo - np.asarray(Image.open(out)).astype(int)).max() > 50
    out.unlink()
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--mesh-color", "1,0,0"])
    assert exc.value.code == 2
    assert main([*argv, "--mesh", str(tmp_path / "nope.ply")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "give --mesh FILE first" in err[0] and "not found" in err[1]
    assert not out.exists()


def test_ground_follows_the_up_axis():
    g = Ground(gap=0.1)
    ext = np.array([1.0, 0.8, 0.6])
    centre, normal, _, _ = g.frame(Camera(up="+z"), ext)
    np.testing.assert_allclose(normal, [0, 0, 1])
    np.testing.assert_allclose(centre, [0, 0, -0.4])
    centre, normal, _, _ = g.frame(Camera(up="-y"), ext)
    np.testing.assert_allclose(normal, [0, -1, 0])
    np.testing.assert_allclose(centre, [0, 0.5, 0])
    with pytest.raises(mspp.InputError, match="ground size"):
        Ground(size=0)


def test_floor_tf_is_opaque():  # the computed answers above rely on it
    assert TransferFunction.lut(FLOOR_TF)[-1, 3] == 1.0


def test_surfaces_are_built_and_uploaded_once(make_renderer):
    r = make_renderer((24, 24))
    box = Mesh.box((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1))
    kw = dict(tf=SYN_TF, slices=16, meshes=[box], ground=True)
    a = r.render(_synthetic(), **kw)
    pool = r.executor.pool
    built, vbo, held = r._surfaces[2], pool.get_buffer("surfaces"), r.executor._uploaded
    key = held["vertices", "surfaces"]
    for az in (40, 80):  # the camera orbits: same triangles, same buffer, not written again
        r.render(_synthetic(), camera=Camera(azimuth=az), **kw)
    assert r._surfaces[2] is built and pool.get_buffer("surfaces") is vbo
    assert r.executor._uploaded["vertices", "surfaces"] is key
    assert np.array_equal(a, r.render(_synthetic(), **kw))
    r.render(_synthetic(), **{**kw, "meshes": box, "ground": None})  # one mesh, no ground
    assert r._surfaces[2] is not built and r._surfaces[2].ground is None
