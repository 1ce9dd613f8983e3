"""Bricked volumes (ALGORITHMS.md §9, mspp.bricks): every method renders a volume forced into
1, 2, 8 and 27 bricks equal to the unbricked image within 1/255; so do shadows from a point
light, surfaces, crops and clip planes; bricks the transfer function makes empty are neither
drawn nor uploaded; a volume beyond llvmpipe's 3-D texture size renders at full resolution."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from mspp import Camera, PointLight, TransferFunction, Volume
from mspp.bricks import GHOST, BrickLayout, atlas_slots, brick_cells, choose_layout
from mspp.cli import main
from mspp.errors import InputError
from mspp.geometry import brick_stack, half_angle_stack
from mspp.methods import METHODS

CAMERA = Camera(azimuth=33.0, elevation=21.0)  # off the axes: no ray grazes a face at a plane


def wavy(nx=24, ny=18, nz=18) -> np.ndarray:
    """Structure on every scale, zero (empty under the TF) over part of the box."""
    z, y, x = np.mgrid[0:nz, 0:ny, 0:nx].astype(np.float64)
    a = (np.sin(x / 3.0) + np.cos(y / 4.0) + np.sin(z / 5.0 + x / 7.0) + 3.0) / 6.0
    a[a < 0.45] = 0.0
    return (a * 255).astype(np.uint8)


TF = TransferFunction(
    color=((0.0, 0.9, 0.5, 0.2), (0.5, 0.2, 0.6, 0.9), (1.0, 1.0, 1.0, 0.8)),
    opacity=((0.0, 0.0), (0.2, 0.0), (0.6, 0.3), (1.0, 0.8)),
)


@pytest.mark.parametrize("method", list(METHODS))
def test_bricked_equals_unbricked(make_renderer, method):
    """24 x 18 x 18 voxels in bricks of 24, 18, 12 and 8: 1, 2, 8 and 27 bricks."""
    vol = Volume(wavy(), window=(0, 255))
    r = make_renderer((48, 48))
    ref = r.render(vol, tf=TF, method=method, camera=CAMERA)
    for size, count in ((24, 1), (18, 2), (12, 8), (8, 27)):
        plan = r.plan(vol, tf=TF, method=method, camera=CAMERA, brick_size=size)
        assert plan.bricks is not None and plan.bricks.layout.count == count
        img = r.execute(plan)
        diff = int(np.abs(img.astype(int) - ref).max())
        assert diff <= 1, (method, count, diff)


@pytest.mark.parametrize("method", ["half-angle", "mspp", "mspp-fused"])
def test_bricked_point_light_surfaces_clipping(make_renderer, method):
    """Shadows from a point light onto the ground, Phong shading (gradient reads across brick
    faces), a crop and a clip plane: 27 bricks equal one texture."""
    from mspp import Illumination

    vol = Volume(wavy(), window=(0, 255))
    r = make_renderer((48, 48))
    kw = dict(
        tf=TF,
        method=method,
        camera=CAMERA,
        light=PointLight(position=(1.5, 1.2, 1.0), space="world"),
        illumination=Illumination(shading="phong", translucency=0.3),
        ground=True,
        crop=(0.05, 0.95, 0.0, 1.0, 0.1, 1.0),
        clip_planes=((0.3, -1.0, 0.2, 0.1),),
    )
    ref = r.render(vol, **kw)
    img = r.render(vol, brick_size=8, **kw)
    assert int(np.abs(img.astype(int) - ref).max()) <= 1


@pytest.mark.parametrize("method", ["half-angle", "mspp-fused", "view-aligned"])
def test_bricked_point_sampled_and_masked(make_renderer, method):
    """Without pre-integration, and float data with NaN voxels (the masked two-channel
    texture): 27 bricks equal one texture."""
    a = wavy().astype(np.float32) / 255.0
    a[5:8, 4:9, 10:13] = np.nan
    vol = Volume(a, window=(0.0, 1.0))
    r = make_renderer((48, 48))
    for kw in (dict(preintegrate=False), dict()):
        ref = r.render(vol, tf=TF, method=method, camera=CAMERA, **kw)
        plan = r.plan(vol, tf=TF, method=method, camera=CAMERA, brick_size=8, **kw)
        assert plan.textures["volume"].components == 2
        img = r.execute(plan)
        assert int(np.abs(img.astype(int) - ref).max()) <= 1, kw


def test_empty_bricks_neither_drawn_nor_uploaded(make_renderer):
    """A blob in one corner of a 32^3 box of zeros, bricks of 8: only the bricks near it are
    resident and drawn, and the image equals the unbricked one."""
    a = np.zeros((32, 32, 32), np.uint8)
    a[1:6, 2:7, 1:5] = 200  # within the first 8^3 block of the empty-space grid
    vol = Volume(a, window=(0, 255))
    r = make_renderer((48, 48))
    for method in ("half-angle", "mspp-fused"):
        ref = r.render(vol, tf=TF, method=method, camera=CAMERA)
        before = r.executor.brick_uploads
        plan = r.plan(vol, tf=TF, method=method, camera=CAMERA, brick_size=8)
        needed = plan.bricks.needed
        assert 0 < len(needed) <= 8 < plan.bricks.layout.count  # 64 bricks, few near the blob
        img = r.execute(plan)
        assert r.executor.brick_uploads - before <= len(needed)
        assert int(np.abs(img.astype(int) - ref).max()) <= 1
    # no empty skipping: every brick is resident
    plan = r.plan(vol, tf=TF, method="half-angle", camera=CAMERA, brick_size=8, skip_empty=False)
    assert len(plan.bricks.needed) == 64


def test_beyond_texture_limit_full_resolution(make_renderer, rng):
    """2100 x 64 x 64 voxels (over llvmpipe's 2048): bricked, not downsampled; the
    orthographic MIP along z equals a.max(axis=0), column for column."""
    a = rng.integers(0, 256, size=(64, 64, 2100), dtype=np.uint8)
    vol = Volume(a, window=(0, 255))
    gray = TransferFunction(color=((0, 0, 0, 0), (1, 1, 1, 1)), opacity=((0, 1), (1, 1)))
    ext = vol.extents
    fov = 30.0
    cam = Camera(
        projection="orthographic",
        fov=fov,
        distance=ext[1] / 2 / math.tan(math.radians(fov / 2)),
        azimuth=0,
        elevation=0,
    )
    r = make_renderer((2100, 64))
    if r.max_texture_size >= 2100:
        pytest.skip("this GPU holds 2100 voxels in one texture")
    plan = r.plan(vol, tf=gray, method="mip", slices=64, camera=cam)
    assert plan.bricks is not None and plan.bricks.layout.grid[0] == 2
    img = r.execute(plan)
    expected = a.max(axis=0)[::-1]
    assert np.abs(img[..., 0].astype(int) - expected).max() <= 1
    assert np.mean(img[..., 0] == expected) > 0.99


# -- NumPy only -------------------------------------------------------------------------------


def test_extract_ghosts_equal_the_neighbours_and_the_edges():
    a = np.arange(10 * 7 * 5, dtype=np.int32).reshape(5, 7, 10)  # nz, ny, nx
    layout = BrickLayout((10, 7, 5), (4, 4, 4))
    assert layout.grid == (3, 2, 2)
    padded = np.pad(a, GHOST, mode="edge")
    for i in range(layout.count):
        x, y, z = layout.origin(i)
        b = layout.extract(a, i)
        nz, ny, nx = b.shape
        assert np.array_equal(b, padded[z : z + nz, y : y + ny, x : x + nx])
        assert all(s <= 4 + 2 * GHOST for s in b.shape)


def test_pieces_partition_each_slice():
    """The pieces of every slice in all the bricks cover its polygon once: equal areas."""
    ext = np.array([1.0, 0.75, 0.6])
    stack = half_angle_stack((0.3, -0.2, -0.93), (0.5, -0.7, -0.5), ext, 40, slab=1.2)
    layout = BrickLayout((24, 18, 15), (8, 8, 8))
    cells = brick_cells(layout, ext, np.arange(layout.count))
    cut = brick_stack(stack, ext, cells)

    def areas(s):
        t = s.vertices.reshape(-1, 3, 3).astype(np.float64)
        a = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        return np.bincount(s.slice_ids[::3], weights=a, minlength=s.count)

    np.testing.assert_allclose(areas(cut), areas(stack), rtol=1e-5, atol=1e-9)
    assert np.all(np.diff(cut.slice_ids) >= 0)  # a run of slices is one vertex range


def test_choose_layout_and_atlas():
    assert choose_layout((256, 256, 128), 1, 2048, None, "auto") is None
    big = choose_layout((2100, 64, 64), 1, 2048, None, "auto")
    assert big.brick == (2046, 64, 64) and big.grid == (2, 1, 1)
    assert choose_layout((24, 24, 24), 1, 2048, None, 8).grid == (3, 3, 3)
    with pytest.raises(InputError, match="brick size"):
        choose_layout((24, 24, 24), 1, 64, None, 100)
    slots = atlas_slots(27, (10, 10, 10), 2048)
    assert math.prod(slots) >= 27 and max(slots) <= 3
    assert atlas_slots(2, (2048, 66, 66), 2048) == (1, 2, 1)


def test_bricked_plan_pickles(make_renderer):
    vol = Volume(wavy(), window=(0, 255))
    r = make_renderer((32, 32))
    plan = r.plan(vol, tf=TF, method="mspp", brick_size=8)
    back = pickle.loads(pickle.dumps(plan))
    assert np.array_equal(back.bricks.needed, plan.bricks.needed)
    img = r.execute(plan)
    assert np.array_equal(r.execute(back), img)
    other = make_renderer((32, 32))  # another renderer, given the volume
    assert np.array_equal(other.execute(back, volume=vol), img)
    # a frame without bricks afterwards releases the atlas and the table
    r.render(vol, tf=TF, method="mspp")
    assert {role for role, _ in r.executor.pool._textures} >= {"volume"}
    assert "bricks" not in {role for role, _ in r.executor.pool._textures}


def test_cli_brick_size(tmp_path, capsys):
    src = tmp_path / "v.npy"
    np.save(src, wavy())
    out = tmp_path / "o.png"
    args = ["render", str(src), "-o", str(out), "--size", "32x32", "--slices", "24"]
    assert main([*args, "--brick-size", "8"]) == 0 and out.exists()
    assert main(["info", str(src), "--brick-size", "8"]) == 0
    assert "27 bricks (3 x 3 x 3) of 8 x 8 x 8 voxels" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:  # argparse: out of range
        main([*args, "--brick-size", "2"])
    assert exit_info.value.code == 2
    assert main([*args, "--brick-size", "5000"]) == 2  # beyond the GPU's 3-D texture size
    err = capsys.readouterr().err
    assert err.count("mspp: error:") == 2 and "brick size 5000 exceeds" in err


# -- a memory budget that holds ---------------------------------------------------------------


def big_wavy() -> np.ndarray:
    """128 x 128 x 96 voxels, 1.5 MiB of uint8: more than a 1 MiB budget."""
    z, y, x = np.mgrid[0:96, 0:128, 0:128].astype(np.float64)
    a = (np.sin(x / 9.0) + np.cos(y / 11.0) + np.sin(z / 13.0 + x / 17.0) + 3.0) / 6.0
    a[a < 0.45] = 0.0
    return (a * 255).astype(np.uint8)


@pytest.mark.parametrize("method", ["half-angle", "mspp", "view-aligned", "mip"])
def test_bricks_stream_through_a_budget(make_renderer, method):
    """With a 1 MiB budget the bricks stream through a pool of fewer slots than the frame
    needs, within the frame; the resident volume memory stays within the budget and the image
    equals the unlimited one."""
    vol = Volume(big_wavy(), window=(0, 255))
    r = make_renderer((48, 48))
    kw = dict(tf=TF, method=method, camera=CAMERA)
    ref = r.render(vol, **kw)
    before = r.executor.brick_uploads
    plan = r.plan(vol, max_volume_mib=1, **kw)
    bp = plan.bricks
    assert bp is not None, r._fallback
    assert bp.schedule is not None and bp.capacity < len(bp.needed)
    img = r.execute(plan)
    assert r.stats.volume_bytes <= 2**20
    assert r.executor.brick_uploads - before >= len(bp.needed) > bp.capacity
    assert int(np.abs(img.astype(int) - ref).max()) <= 1


def test_fused_streams_with_fewer_slices_per_pass(make_renderer):
    """Fused MSPP reads a whole group's slab of bricks in one pass: where its 16 slices per
    pass read more bricks than 1 MiB holds, "auto" takes fewer (here the image is the same)."""
    vol = Volume(big_wavy(), window=(0, 255))
    r = make_renderer((48, 48))
    kw = dict(tf=TF, method="mspp-fused", camera=CAMERA)
    ref = r.render(vol, **kw)
    plan = r.plan(vol, max_volume_mib=1, **kw)
    assert plan.bricks is not None and plan.bricks.schedule is not None, r._fallback
    assert plan.frame.n < 16
    img = r.execute(plan)
    assert r.stats.volume_bytes <= 2**20
    assert int(np.abs(img.astype(int) - ref).max()) <= 1


def test_budget_too_small_for_one_pass_downsamples_announced(make_renderer):
    """Bricks of 16 and a slice count that crosses more of them than 1 MiB holds, at n = 1:
    the volume is downsampled, announced, as without bricks."""
    from mspp.errors import MsppWarning

    vol = Volume(big_wavy(), window=(0, 255))
    r = make_renderer((32, 32))
    with pytest.warns(MsppWarning, match="downsampled"):
        plan = r.plan(vol, tf=TF, method="half-angle", camera=CAMERA, max_volume_mib=1, slices=24)
    assert plan.bricks is None
    r.execute(plan)
    assert r.stats.volume_bytes <= 2**20
