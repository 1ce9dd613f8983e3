"""Cropping and clip planes (RenderSettings.crop, clip_planes) against computed answers: what is
cut away is neither seen nor casts a shadow (the image of the data with it removed), a crop
renders as the cropped sub-volume does, MSPP and fused MSPP equal half-angle with clipping, the
planner's bounds and block grid never drop a kept sample; bad values are one line."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mspp import Camera, DirectionalLight, InputError, RenderSettings, Volume
from mspp.clipping import ClipRegion, clip_blocks, crop_bounds, kept_bounds, unit_planes
from mspp.emptyspace import BLOCK
from mspp.frame import FRAME
from mspp.methods import METHODS

from .test_render import (
    FLOOR_TF,
    LIGHTS,
    SHADOWED,
    SYN_TF,
    _floor_and_block,
    _synthetic,
    fit_ortho,
    synthetic_scene,
)

EXACT = dict(early_termination=1.0, skip_empty=False)

# -- the settings --------------------------------------------------------------------------------


def test_crop_and_planes_validate_and_convert():
    s = RenderSettings(crop=[0, 0.5, 0.25, 1, 0, 1], clip_planes=[[1, 0, 0, 0.1]])
    assert s.crop == (0.0, 0.5, 0.25, 1.0, 0.0, 1.0)
    assert s.clip_planes == ((1.0, 0.0, 0.0, 0.1),)
    assert RenderSettings(clip_planes=(0, 0, 2, 1)).clip_planes == ((0.0, 0.0, 2.0, 1.0),)
    bad = [
        (dict(crop=(0, 1, 0, 1, 0)), "six numbers"),
        (dict(crop=(0.5, 0.5, 0, 1, 0, 1)), "0 <= x0 < x1 <= 1"),
        (dict(crop=(0, 1, -0.1, 1, 0, 1)), "0 <= y0 < y1 <= 1"),
        (dict(crop=(0, 1, 0, 1, 0, math.nan)), "six numbers"),
        (dict(clip_planes=[(0, 0, 0, 1)]), "normal NX,NY,NZ must not be zero"),
        (dict(clip_planes=[(1, 0, 0)]), "four numbers"),
        (dict(clip_planes=[(1, 0, 0, math.inf)]), "four numbers"),
        (dict(clip_planes=[(1, 0, 0, 0)] * 7), "at most 6 planes"),
        (dict(clip_planes="1,0,0,0"), "sequence of planes"),
    ]
    for kw, message in bad:
        with pytest.raises(InputError, match=message):
            RenderSettings(**kw)


BAD_CLI = [
    (["--crop", "0,1,0,1,0"], "--crop must be 6 comma-separated numbers"),
    (["--crop", "0,1,0.7,0.2,0,1"], "--crop must have 0 <= y0 < y1 <= 1"),
    (["--crop", "0,1.5,0,1,0,1"], "0 <= x0 < x1 <= 1"),
    (["--clip", "0,0,0,1"], "--clip: the plane's normal NX,NY,NZ must not be zero"),
    (["--clip", "1,0,0"], "--clip must be 4 comma-separated numbers"),
    (["--clip", "1,0,0,x"], "--clip must be 4 comma-separated numbers"),
    (["--clip", "-1,0,0,0.2"] * 7, "clip planes: at most 6 planes, got 7"),
]


@pytest.mark.parametrize("argv,message", BAD_CLI, ids=[m for _, m in BAD_CLI])
def test_bad_crop_and_clip_are_one_line_exit_2(tmp_path, capsys, argv, message):
    from mspp.cli import main

    src, out = tmp_path / "v.npy", tmp_path / "out.png"
    np.save(src, np.ones((8, 8, 8), np.float32))
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(["render", str(src), "-o", str(out), "--size", "8x8", *argv]))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mspp: error:") and message in err, err
    assert not out.exists()


def test_the_cli_takes_crop_and_repeated_clip_planes(tmp_path, gl):
    from mspp.cli import build_parser, main
    from mspp.options import settings_from_args

    args = build_parser().parse_args(
        ["render", "in.npy", "-o", "o.png", "--crop", "0,1,0.2,0.8,0,1", "--clip=-1,0,0,0.2"]
    )
    s = RenderSettings(**settings_from_args(RenderSettings, args))
    assert s.crop == (0, 1, 0.2, 0.8, 0, 1)
    assert s.clip_planes == ((-1, 0, 0, 0.2),)
    more = build_parser().parse_args(["render", "i", "-o", "o.png", *["--clip", "1,0,0,0"] * 2])
    assert (
        RenderSettings(**settings_from_args(RenderSettings, more)).clip_planes
        == ((1, 0, 0, 0),) * 2
    )
    src, out = tmp_path / "v.npy", tmp_path / "out.png"
    np.save(src, np.ones((8, 8, 8), np.float32))
    argv = ["render", str(src), "-o", str(out), "--size", "16x16", "--slices", "8"]
    assert main([*argv, "--clip", "-1,0,0,-0.1", "--crop", "0,1,0,1,0,0.5"]) == 0  # negatives
    assert out.exists()


# -- NumPy: the kept region and the block grid -------------------------------------------------

EXTENTS = np.array([1.0, 0.75, 0.5])

plane = st.tuples(
    *[st.floats(-1, 1, allow_nan=False) for _ in range(3)], st.floats(-0.4, 0.4)
).filter(lambda p: math.hypot(*p[:3]) > 0.1)
fraction_pair = st.tuples(st.floats(0, 1), st.floats(0, 1)).filter(
    lambda p: abs(p[0] - p[1]) > 0.05
)


def _crop(pairs) -> tuple[float, ...]:
    return tuple(x for a, b in pairs for x in sorted((a, b)))


def _grid(lo, hi, n=24) -> np.ndarray:
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@given(st.lists(fraction_pair, min_size=3, max_size=3), st.lists(plane, max_size=4))
def test_kept_bounds_hold_every_kept_point(pairs, planes):
    box = crop_bounds(_crop(pairs), EXTENTS)
    p = unit_planes(planes) if planes else np.zeros((0, 4))
    kept = kept_bounds(box, p)
    pts = _grid(*box)
    keep = (pts @ p[:, :3].T + p[:, 3] >= 0).all(axis=1)
    if kept is None:
        assert not keep.any()
        return
    lo, hi = kept
    assert np.all(lo >= box[0] - 1e-12) and np.all(hi <= box[1] + 1e-12)
    inside = np.all((pts >= lo - 1e-9) & (pts <= hi + 1e-9), axis=1)
    assert inside[keep].all()  # nothing kept is outside the bounds (tight: the next test)


def test_kept_bounds_of_known_cuts():
    box = (-0.5 * np.ones(3), 0.5 * np.ones(3))
    lo, hi = kept_bounds(box, unit_planes([(0, 0, 1, 0)]))  # z >= 0
    assert np.allclose(lo, (-0.5, -0.5, 0)) and np.allclose(hi, 0.5)
    lo, hi = kept_bounds(box, unit_planes([(1, 1, 1, -1.2)]))  # the corner x + y + z >= 1.2
    assert np.allclose(lo, 0.2) and np.allclose(hi, 0.5)
    assert kept_bounds(box, unit_planes([(0, 0, 1, -0.6)])) is None  # z >= 0.6: nothing


@given(st.lists(fraction_pair, min_size=3, max_size=3), st.lists(plane, max_size=3))
def test_blocks_cut_away_hold_no_kept_sample(pairs, planes):
    """A block is set empty only when every point it answers for (its voxels grown by one) is
    cut away: checked on a grid of points through each such block."""
    dims = (20, 13, 9)  # x, y, z: partial blocks at the far ends
    ext = np.array(dims, dtype=np.float64) / max(dims)
    box = crop_bounds(_crop(pairs), ext)
    p = unit_planes(planes) if planes else np.zeros((0, 4))
    occ = np.ones([-(-d // BLOCK) for d in dims[::-1]], dtype=bool)
    out = clip_blocks(occ, dims, ext, box, p)
    for bz, by, bx in np.argwhere(~out):
        v_lo = np.clip(np.array([bx, by, bz]) * BLOCK - 1, 0, dims)
        v_hi = np.clip((np.array([bx, by, bz]) + 1) * BLOCK + 1, 0, dims)
        pts = _grid((v_lo / dims - 0.5) * ext, (v_hi / dims - 0.5) * ext, 6)
        in_box = np.all((pts >= box[0]) & (pts <= box[1]), axis=1)
        keep = in_box & (pts @ p[:, :3].T + p[:, 3] >= 0).all(axis=1)
        assert not keep.any()


def _area(stack) -> float:
    t = stack.vertices.reshape(-1, 3, 3).astype(np.float64)
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def test_the_planner_slices_the_crop_box_and_cuts_polygons_from_what_is_kept():
    from mspp.gpu.specs import Capabilities
    from mspp.planner import plan_frame, volume_info

    vol = _synthetic()
    info = volume_info(vol)
    caps = Capabilities()
    ext = vol.extents
    crop = (0.25, 0.75, 0.0, 0.5, 0.1, 0.9)
    planes = ((1, 1, 0, 0.05),)
    lo, hi = crop_bounds(crop, ext)
    for name in METHODS:
        s = RenderSettings(method=name, slices=64, slices_per_pass=4)
        full = plan_frame(info, s, (64, 64), caps, tf=SYN_TF)
        cut = plan_frame(info, replace(s, crop=crop), (64, 64), caps, tf=SYN_TF)
        both = replace(s, crop=crop, clip_planes=planes)
        clipped = plan_frame(info, both, (64, 64), caps, tf=SYN_TF)
        h = cut.frame.stack.normal
        # the 64 planes span the crop box along the slice normal, not the whole box
        corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
        d = np.sort(cut.frame.stack.distances)
        dh = np.ptp(corners @ h) / 64
        assert np.allclose(d, (corners @ h).min() + (np.arange(64) + 0.5) * dh)
        # every polygon vertex lies in the crop box (grown by the raster margin, whose
        # fragments outside it the shaders discard), and on the kept side of the plane
        for plan in (cut, clipped):
            v = plan.frame.stack.vertices
            e = plan.frame.stack.margin + 1e-6
            assert np.all(v >= lo - e) and np.all(v <= hi + e)
        v = clipped.frame.stack.vertices
        kept_lo, kept_hi = clipped.frame.stack.bounds
        assert np.all(v >= kept_lo - 1e-6) and np.all(v <= kept_hi + 1e-6)
        assert kept_lo[0] > lo[0] + 0.05  # the plane raised the bounds' x
        if name != "mspp-fused":  # smaller polygons: fragments cover less
            assert _area(cut.frame.stack) < _area(full.frame.stack)
        values = FRAME.unpack(clipped.uniforms)
        assert values["u_clip_count"] == 1
        assert np.allclose(values["u_crop_lo"], crop[0::2])
        assert np.allclose(values["u_crop_hi"], crop[1::2])
        assert np.allclose(values["u_clip"][0], np.array(planes[0]) / math.sqrt(2))
        assert np.all(values["u_clip"][1:] == 0)


def test_no_crop_leaves_the_frame_as_it_was():
    clip = ClipRegion((0, 1, 0, 1, 0, 1), (), EXTENTS)
    assert clip.box is None and not clip.active and clip.polygon_bounds(None) is None
    v = clip.frame_values()
    assert v["u_clip_count"] == 0 and np.all(np.asarray(v["u_crop_lo"]) < 0)
    assert np.all(np.asarray(v["u_crop_hi"]) > 1)  # no sample leaves that range


# -- on the GPU: what is cut away is neither seen nor casts a shadow -----------------------------

ABOVE_FLOOR = (0.0, 0.0, -1.0, 12 / 64 - 0.5)  # keeps z <= voxel 12: the floor, not the block


def _floor_scene(method: str, n: int) -> dict:
    """test_render's floor and block: the camera looks down -z, the light falls obliquely."""
    return dict(
        tf=FLOOR_TF,
        camera=fit_ortho(np.ones(3), 0.5, azimuth=0, elevation=0),
        light=DirectionalLight(direction=(1.0, 0.0, -1.0), ambient=0.3, space="world"),
        method=method,
        slices_per_pass=n,
        slices=192,
        background=(0, 0, 0),
        light_size=256,
    )


@pytest.mark.parametrize("method,n", SHADOWED)
def test_a_clipped_occluder_is_gone_with_its_shadow(make_renderer, method, n):
    """The block above the floor clipped away (a plane between them, or a crop below it): the
    image is that of the floor alone, the data without the block."""
    r = make_renderer((64, 64))
    kw = _floor_scene(method, n)
    block, floor = _floor_and_block(True), _floor_and_block(False)
    floor_only = r.render(floor, **kw).astype(int)
    assert np.abs(r.render(block, **kw).astype(int) - floor_only).max() >= 40  # its shadow
    clipped = r.render(block, clip_planes=[ABOVE_FLOOR], **kw).astype(int)
    assert np.abs(clipped - floor_only).max() == 0
    # a crop to z <= voxel 12 (the slices span the crop, so compare crop with crop)
    crop = (0, 1, 0, 1, 0, 12 / 64)
    cropped = r.render(block, crop=crop, **kw).astype(int)
    assert np.abs(cropped - r.render(floor, crop=crop, **kw).astype(int)).max() == 0


@pytest.mark.parametrize("lighting", list(LIGHTS))
def test_mspp_and_fused_equal_half_angle_with_clipping(make_renderer, lighting):
    vol, r = _synthetic(), make_renderer((96, 80))
    kw = synthetic_scene(LIGHTS[lighting])
    kw.update(
        crop=(0.1, 0.85, 0.0, 0.8, 0.15, 1.0), clip_planes=[(1, 0, 1, 0.15), (0, -1, 0.3, 0.2)]
    )
    ref = r.render(vol, method="half-angle", **kw).astype(int)
    unclipped = r.render(vol, method="half-angle", **synthetic_scene(LIGHTS[lighting]))
    assert np.abs(ref - unclipped).max() > 50  # clipping changed the picture
    for name, n in [("mspp", 1), ("mspp", 3), ("mspp", 8), ("mspp-fused", 5), ("mspp-fused", 32)]:
        img = r.render(vol, method=name, slices_per_pass=n, **EXACT, **kw).astype(int)
        assert np.abs(img - ref).max() <= 2, (name, n)
    # fused MSPP's empty-space skipping, with the blocks cut away counted empty, stays exact
    fused = dict(method="mspp-fused", slices_per_pass=16, early_termination=1.0, **kw)
    a = r.render(vol, skip_empty=False, **fused).astype(int)
    assert np.abs(r.render(vol, skip_empty=True, **fused).astype(int) - a).max() == 0


CROP_TOLERANCE = 1
"""Crop against the cropped sub-volume, in 1/255 (8-bit rounding; measured on llvmpipe: 0)."""


def _crop_pair() -> tuple[Volume, Volume, tuple[float, ...]]:
    """The synthetic volume (56 x 40 x 48 voxels, x the largest side), the sub-volume of the
    voxels y 10..29, z 12..35, and the crop that keeps them.

    Within half a voxel of a crop face trilinear filtering reads the voxel beyond the face too
    (as in VTK's cropping: the data are not cut), where the sub-volume's texture clamps to its
    last voxel; so the voxels on either side of each crop face are made equal here, and the two
    must agree to the rounding. (On the synthetic volume as it is, its opaque ball cut by the
    z face, they differ by up to 73/255 in that half-voxel band only.)"""
    vol = _synthetic()
    a = np.array(vol.data)
    a[:, 30], a[:, 9], a[36], a[11] = a[:, 29], a[:, 10], a[35], a[12]
    window = vol.effective_window
    full = Volume(a, spacing=vol.spacing, window=window)
    sub = Volume(a[12:36, 10:30, :], spacing=vol.spacing, window=window)
    return full, sub, (0.0, 1.0, 10 / 40, 30 / 40, 12 / 48, 36 / 48)


@pytest.mark.parametrize("method", list(METHODS))
def test_a_crop_renders_as_the_cropped_sub_volume(make_renderer, method):
    """A crop centred on the two smaller axes keeps the box's frame (its largest side, so the
    scale and the reference step, and its centre): the sub-volume is drawn in the same place,
    with the same slice planes (they span the crop box) and the same light projection."""
    vol, sub, crop = _crop_pair()
    assert np.allclose(crop_bounds(crop, vol.extents), (-sub.extents / 2, sub.extents / 2))
    r = make_renderer((96, 80))
    kw = synthetic_scene(LIGHTS["front-to-back"])
    kw.update(method=method, camera=Camera(azimuth=35, elevation=25, distance=2.2))
    kw["slices_per_pass"] = METHODS[method].default_slices_per_pass
    cropped = r.render(vol, crop=crop, **kw).astype(int)
    expected = r.render(sub, **kw).astype(int)
    assert np.abs(cropped - expected).max() <= CROP_TOLERANCE
    assert np.abs(r.render(vol, **kw).astype(int) - cropped).max() > 30  # the crop shows
