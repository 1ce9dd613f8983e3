"""The light volume (``light_volume=True``, mspp/lightvolume.py): a block's shadow falls where
half-angle's does, the images equal half-angle's within a PSNR, the volume is rebuilt exactly
when its key changes (counted), and its memory is counted and released."""

from __future__ import annotations

import numpy as np
import pytest

import mspp
from mspp import Camera, DirectionalLight, Illumination, PointLight
from mspp.figures import psnr
from mspp.lightvolume import ROLE
from mspp.methods import METHODS
from mspp.scene import srgb_to_linear

from .test_render import (
    FLOOR_TF,
    SYN_TF,
    _floor_and_block,
    _synthetic,
    block_shadow_regions,
    fit_ortho,
    to8,
)

EYE_METHODS = [m.name for m in METHODS.values() if m.composite == 0]
"""Every method that composites eye samples: each reads the light volume."""


@pytest.mark.parametrize("method", EYE_METHODS)
def test_block_shadow_falls_where_half_angle_s_does(make_renderer, method):
    ka = 0.3
    r = make_renderer((64, 64))
    cam = fit_ortho(np.ones(3), 0.5, azimuth=0, elevation=0)  # looks down -z, x right, y up
    light = DirectionalLight(direction=(1.0, 0.0, -1.0), ambient=ka, space="world")
    kw = dict(
        tf=FLOOR_TF, camera=cam, light=light, slices=192, background=(0, 0, 0), light_size=256
    )
    lv = dict(method=method, light_volume=True, light_volume_divisor=1)
    with_block = r.render(_floor_and_block(True), **kw, **lv)[..., :3].astype(int)
    floor_only = r.render(_floor_and_block(False), **kw, **lv)[..., :3].astype(int)
    floor_unlit = r.render(_floor_and_block(False), **{**kw, "shadows": False})[..., :3]
    half_angle = r.render(_floor_and_block(True), **kw, method="half-angle")[..., :3].astype(int)

    # as test_render.test_block_shadow_exactly_where_projected
    core, outside = block_shadow_regions()
    assert core.sum() > 100 and outside.sum() > 2000
    assert np.abs(with_block[outside] - floor_only[outside]).max() <= 1
    expected = to8(ka * srgb_to_linear(floor_unlit[core] / 255.0))
    assert np.abs(with_block[core] - expected).max() <= 2
    assert (floor_only[core] - with_block[core]).min() >= 40
    # and the image is half-angle's within the light volume's resolution: a voxel here, against
    # half-angle's light buffer of a quarter voxel; the floor and the block's top are sharp
    # surfaces that the light crosses within a layer (measured 33.5 dB view-aligned, 38.3
    # the others; Engine 47 dB: test_engine_equals_half_angle_within_psnr)
    assert psnr(with_block, half_angle) >= 32.0


@pytest.mark.parametrize("method", ["half-angle", "mspp", "mspp-fused"])
def test_engine_equals_half_angle_within_psnr(make_renderer, datasets, method):
    vol = mspp.load(datasets / "engine.nrrd")
    r = make_renderer((128, 128))
    kw = dict(tf="engine", slices=256, light_size=128)
    ref = r.render(vol, method="half-angle", **kw)
    img = r.render(vol, method=method, light_volume=True, **kw)
    assert r.stats.light_volume_built and r.stats.shadows
    assert psnr(img, ref) >= 40.0


@pytest.mark.parametrize(
    "light,illum,target",
    [
        (DirectionalLight((0.4, -0.8, -0.5), space="world"), Illumination(), 40.0),
        (PointLight((0.3, 0.9, 0.6), space="world"), Illumination(), 40.0),
        # coloured shadows: the tint is applied as the light volume is read
        (DirectionalLight(space="world"), Illumination(shadow_tint=(1.0, 0.5, 0.3)), 40.0),
        # translucency: the blur is carried between the build's groups (16 planes), not
        # between half-angle's slices: the same spread, a little less exactly
        (DirectionalLight(space="world"), Illumination(translucency=0.5), 35.0),
    ],
    ids=["directional", "point", "tint", "translucency"],
)
def test_synthetic_light_volume_equals_half_angle(make_renderer, light, illum, target):
    vol, r = _synthetic(), make_renderer((64, 64))
    kw = dict(tf=SYN_TF, slices=128, light_size=64, light=light, illumination=illum)
    ref = r.render(vol, method="half-angle", **kw)
    img = r.render(vol, method="mspp-fused", light_volume=True, **kw)
    assert psnr(img, ref) >= target
    unshadowed = r.render(vol, method="mspp-fused", shadows=False, **kw)
    assert psnr(unshadowed, ref) < psnr(img, ref) - 5  # the shadow is there to compare


def test_rebuilt_only_when_its_key_changes(make_renderer):
    vol, r = _synthetic(), make_renderer((48, 48))
    ex = r.executor
    base = dict(
        tf=SYN_TF,
        slices=64,
        light_size=48,
        light_volume=True,
        light=DirectionalLight((0.3, -0.5, -1.0), space="world"),
    )

    def frame(**kw) -> bool:
        before = ex.derived_builds
        r.render(vol, **{**base, **kw})
        assert ex.derived_builds - before == int(r.stats.light_volume_built)
        return r.stats.light_volume_built

    assert frame()
    # camera-only changes: an orbit, another method or slice count, another image size
    for az in (10, 60, 150, 300):
        assert not frame(camera=Camera(azimuth=az, elevation=20))
    assert not frame(method="view-aligned", camera=Camera(azimuth=60))
    assert not frame(slices=96)
    assert not frame(illumination=Illumination(shadow_tint=(1.0, 0.6, 0.4)))
    # what the light's transport depends on
    assert frame(light=DirectionalLight((0.5, -0.5, -1.0), space="world"))
    assert not frame(light=DirectionalLight((0.5, -0.5, -1.0), space="world"))
    assert frame(tf=mspp.TransferFunction.preset("ct-bone"))
    assert frame(window=(0.1, 0.9))
    assert frame(clip_planes=[(0, 0, 1, 0)])
    assert frame(light_volume_divisor=4)
    assert frame(illumination=Illumination(translucency=0.5))
    assert frame(precision="float16")
    # a light fixed to the camera moves with it: every camera move rebuilds
    view = DirectionalLight(space="view")
    assert frame(light=view, camera=Camera(azimuth=10))
    assert frame(light=view, camera=Camera(azimuth=20))
    assert not frame(light=view, camera=Camera(azimuth=20))
    # what the executor will build (sort-last ranks agree on it), and forgetting it
    plan = r.plan(vol, **{**base, "light": view, "camera": Camera(azimuth=20)})
    assert ex.stale(plan) == []
    ex.invalidate(ROLE)
    assert ex.stale(plan) == [ROLE]
    assert frame(light=view, camera=Camera(azimuth=20))
    assert ex.stale(plan) == []


def test_memory_counted_and_released_when_the_mode_is_left(make_renderer):
    vol, r = _synthetic(), make_renderer((40, 30))
    kw = dict(tf=SYN_TF, slices=40, light_size=48, method="mspp-fused")
    r.render(vol, light_volume=True, **kw)
    held = r.executor.pool.resident_bytes((ROLE,))
    assert held > 0 and r.stats.light_volume_bytes == held
    # counted with the frame's targets: the eye buffer, the output and fused MSPP's 8-bit
    # raster target besides it
    assert r.stats.buffer_bytes == 40 * 30 * (16 + 4 + 1) + held
    # 24 voxels per axis over 2: 12 layers, the light plane's side over 2 texels across
    nx, ny, nz = r.stats.light_volume_shape
    assert nx == ny and nz >= 12 and held == nx * ny * nz * 4
    r.render(vol, **kw)
    assert r.executor.pool.resident_bytes((ROLE,)) == 0
    assert r.stats.light_volume_bytes == 0


def test_mode_without_shadows_or_for_mip_changes_nothing(make_renderer):
    vol, r = _synthetic(), make_renderer((48, 48))
    kw = dict(tf=SYN_TF, slices=64, light_size=48)
    for method in METHODS:
        a = r.render(vol, method=method, shadows=False, **kw)
        b = r.render(vol, method=method, shadows=False, light_volume=True, **kw)
        assert np.array_equal(a, b)
    a = r.render(vol, method="mip", **kw)
    assert np.array_equal(a, r.render(vol, method="mip", light_volume=True, **kw))


def test_ground_shadow_from_the_light_volume(make_renderer):
    vol, r = _synthetic(), make_renderer((64, 64))
    kw = dict(
        tf=SYN_TF,
        slices=128,
        light_size=64,
        ground=True,
        light=PointLight((0.8, 1.2, 0.6), space="world"),
    )
    ref = r.render(vol, method="half-angle", **kw)
    img = r.render(vol, method="mspp-fused", light_volume=True, **kw)
    assert psnr(img, ref) >= 38.0


@pytest.mark.parametrize("method", ["half-angle", "mspp-fused", "view-aligned"])
@pytest.mark.parametrize(
    "light",
    [
        DirectionalLight((0.4, -0.8, -0.5), space="world"),
        PointLight((1.5, 1.2, 1.0), space="world"),
    ],
    ids=["directional", "point"],
)
def test_bricked_light_volume_equals_unbricked(make_renderer, method, light):
    """ALGORITHMS.md §9: the build's light walks and the eye passes read the same brick atlas;
    8 and 27 bricks give one texture's image within 1/255 (each layout builds its own)."""
    from .test_bricks import CAMERA, TF, wavy

    vol = mspp.Volume(wavy(), window=(0, 255))
    r = make_renderer((48, 48))
    kw = dict(tf=TF, method=method, camera=CAMERA, light=light, light_volume=True)
    ref = r.render(vol, **kw)
    for size, count in ((12, 8), (8, 27)):
        plan = r.plan(vol, brick_size=size, **kw)
        assert plan.bricks is not None and plan.bricks.layout.count == count
        assert plan.meta["light_volume"].build.bricks is not None
        img = r.execute(plan)
        assert r.stats.light_volume_built
        assert int(np.abs(img.astype(int) - ref).max()) <= 1, (size, method)


@pytest.mark.parametrize("method", ["mspp-fused", "half-angle"])
def test_light_volume_streams_through_the_budget(make_renderer, method):
    """Over the budget the build streams the bricks between its planes through the atlas, as
    the eye passes do, taking fewer planes a pass where a group's read more than the pool
    holds: not downsampled, within the budget, the image of the unlimited frame whose light
    volume has the same resolution (the budget also bounds the light volume's size)."""
    import warnings

    from .test_bricks import CAMERA, TF, big_wavy

    vol = mspp.Volume(big_wavy(), window=(0, 255))
    r = make_renderer((48, 48))
    light = DirectionalLight((0.4, -0.6, -0.7), space="world")
    kw = dict(tf=TF, method=method, camera=CAMERA, light=light, light_volume=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no downsampling announced
        plan = r.plan(vol, max_volume_mib=1, **kw)
    lv = plan.meta["light_volume"]
    bp, build = plan.bricks, lv.build
    assert bp is not None and bp.capacity < len(bp.needed)
    assert build.bricks.schedule is not None and 1 <= build.frame.n < 16
    # each group's rows read at most the pool's bricks, and every needed brick is read
    reads = [set(np.asarray(b).tolist()) for _, b in build.bricks.schedule]
    assert max(map(len, reads)) <= bp.capacity and set().union(*reads) <= set(bp.needed.tolist())
    before = r.executor.brick_uploads
    img = r.execute(plan)
    assert r.stats.light_volume_built and r.stats.volume_bytes <= 2**20
    assert r.executor.brick_uploads - before > bp.capacity
    ref = r.render(vol, light_volume_divisor=lv.divisor, **kw)
    assert r.stats.light_volume_shape == tuple(lv.spec.size)
    assert int(np.abs(img.astype(int) - ref).max()) <= 1


def test_light_volume_beyond_what_one_plane_reads_downsamples_announced(make_renderer):
    """Bricks so large that one plane of the build reads more of them than the budget holds:
    the volume is downsampled, announced."""
    from mspp.errors import MsppWarning

    from .test_bricks import CAMERA, TF, big_wavy

    vol = mspp.Volume(big_wavy(), window=(0, 255))
    r = make_renderer((32, 32))
    kw = dict(tf=TF, method="mspp-fused", camera=CAMERA, max_volume_mib=1, light_volume=True)
    with pytest.warns(MsppWarning, match="downsampled"):
        plan = r.plan(vol, brick_size=64, **kw)
    assert "light-volume pass reads" in r._fallback, r._fallback
    if plan.bricks is not None:  # the downsampled volume, in the bricks asked for
        assert all(a < b for a, b in zip(plan.bricks.layout.dims, vol.dims, strict=True))
    r.execute(plan)
    assert r.stats.light_volume_built and r.stats.volume_bytes <= 2**20


def test_lazy_light_volume_equals_eager(tmp_path, make_renderer):
    """A lazy volume (always bricked) reads its light volume from the bricks cut from its
    chunks: the eager volume's image within 1/255."""
    from mspp.lazy import lazy_volume

    from .test_lazy import TF, _blob, _store

    a = _blob((48, 48, 48), (0.4, 0.5, 0.45), radius=0.3)
    z, _ = _store(tmp_path / "b.zarr", a, (16, 16, 16))
    kw = dict(tf=TF, window=(0, 255), slices=72, light_volume=True)
    kw["light"] = DirectionalLight((0.3, -0.6, -0.7), space="world")
    r = make_renderer((48, 48))
    want = r.render(mspp.Volume(a), **kw)
    got = r.render(lazy_volume(z), brick_size=16, **kw)
    assert r.stats.light_volume_built
    assert np.abs(got.astype(int) - want).max() <= 1


def test_cli_light_volume_stats_and_refusals(tmp_path, capsys):
    from mspp.cli import main

    src = tmp_path / "v.npy"
    np.save(src, np.asarray(_synthetic().data))
    out = tmp_path / "lv.png"
    common = ["--size", "48x48", "--slices", "48", "--light-space", "world"]
    assert main(["render", str(src), "-o", str(out), "--light-volume", "--stats", *common]) == 0
    assert out.is_file()
    assert "light volume" in capsys.readouterr().out
    # a bricked volume takes it too
    bricked = tmp_path / "bricked.png"
    argv = ["render", str(src), "-o", str(bricked), "--light-volume", "--brick-size", "16"]
    assert main([*argv, "--stats", *common]) == 0
    assert bricked.is_file() and "light volume" in capsys.readouterr().out
    bad = tmp_path / "bad.png"
    argv = ["render", str(src), "-o", str(bad), "--light-volume-divisor", "0", *common]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and not bad.exists()
    assert "--light-volume-divisor must be an integer in [1, 16]" in capsys.readouterr().err
