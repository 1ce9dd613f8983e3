"""Illumination (ALGORITHMS.md §6): translucency widens shadow edges monotonically, a tint
colours the shadow and nothing else, Blinn-Phong lights the side of a sphere facing the light,
and MSPP / fused MSPP stay close to half-angle with translucency."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mspp import DirectionalLight, Illumination, TransferFunction, Volume
from mspp.figures import psnr

from .test_render import FLOOR_TF, SHADOWED, _floor_and_block, _synthetic, SYN_TF, fit_ortho

TOP = fit_ortho(np.ones(3), 0.5, azimuth=0, elevation=0)  # looks down -z, x right, y up
SIDE_LIGHT = DirectionalLight(direction=(1.0, 0.0, -1.0), ambient=0.3, space="world")


def _floor_render(r, method="half-angle", n=1, **illum):
    return r.render(
        _floor_and_block(True),
        tf=FLOOR_TF,
        camera=TOP,
        light=SIDE_LIGHT,
        method=method,
        slices_per_pass=n,
        slices=160,
        background=(0, 0, 0),
        light_size=128,
        illumination=Illumination(**illum),
    )


@pytest.mark.parametrize("method,n", SHADOWED)
def test_shadow_edges_widen_with_translucency(make_renderer, method, n):
    r = make_renderer((64, 64))
    widths = []
    for f in (0.0, 0.15, 0.4, 0.8):
        img = _floor_render(r, method, n, translucency=f)[..., 0].astype(float)
        row = img[32, 44:64]  # along +x through the shadow, beyond the block (x > 40 voxels)
        lit, dark = row.max(), row.min()
        between = (row > dark + 0.1 * (lit - dark)) & (row < lit - 0.1 * (lit - dark))
        widths.append(int(between.sum()) + float(np.abs(np.diff(row)).max() < 40))
        if f == 0.0:
            hard_range = lit - dark
    # the converged contrast (point-sampled at 4000 slices, or pre-integrated at 160) is 54;
    # point sampling at 160 slices overshoots it (72)
    assert hard_range > 45
    assert all(b >= a for a, b in itertools.pairwise(widths)), widths
    assert widths[-1] > widths[0] + 2, widths


def test_tint_colours_the_shadow_and_nothing_else(make_renderer):
    r = make_renderer((64, 64))
    # a half-transparent block, so its shadow is partial and can take a colour
    a = np.zeros((64, 64, 64), np.float32)
    a[4:8] = 0.5
    a[16:28, 24:40, 24:40] = 0.3
    vol = Volume(a, window=(0.0, 1.0))
    tf = TransferFunction(
        color=((0, 1, 1, 1), (1, 1, 1, 1)),
        opacity=((0, 0), (0.2, 0.04), (0.3, 0.06), (0.5, 0.9), (1, 1)),
    )
    kw = dict(
        tf=tf,
        camera=TOP,
        light=SIDE_LIGHT,
        slices=160,
        background=(0, 0, 0),
        light_size=128,
        method="mspp",
    )
    grey = r.render(vol, **kw).astype(int)
    tinted = r.render(vol, illumination=Illumination(shadow_tint=(1.0, 0.5, 0.2)), **kw)
    tinted = tinted.astype(int)
    floor = a.copy()
    floor[8:] = 0
    no_block = r.render(Volume(floor, window=(0.0, 1.0)), **kw).astype(int)
    block = np.zeros((64, 64), bool)
    block[24:40, 24:40] = True  # seen from above; rows are y from the top, symmetric here
    shadowed = ~block & ((no_block[..., 0] - grey[..., 0]) > 8)
    # untouched by the block's shadow: the tint's exponent would amplify a 1/255 difference
    lit = ~block & (np.abs(no_block[..., :3] - grey[..., :3]).max(axis=-1) == 0)
    assert shadowed.sum() > 50 and lit.sum() > 1000
    # red is transmitted fully (tint 1): unchanged everywhere
    assert np.abs(tinted[..., 0] - grey[..., 0]).max() <= 1
    # where the block casts no shadow, the tinted scene is the tinted floor alone
    tint = Illumination(shadow_tint=(1.0, 0.5, 0.2))
    no_block_tinted = r.render(Volume(floor, window=(0.0, 1.0)), illumination=tint, **kw)
    assert np.abs(tinted[lit] - no_block_tinted[lit].astype(int)).max() <= 2
    # and light that nothing attenuates is not tinted at all
    plain = r.render(vol, shadows=False, **kw).astype(int)
    assert np.array_equal(plain, r.render(vol, shadows=False, illumination=tint, **kw))
    # in the shadow green and blue are absorbed more, blue most: the shadow turns red-orange
    g = grey[shadowed].astype(float)
    t = tinted[shadowed].astype(float)
    assert np.all(t[:, 1] <= g[:, 1] + 1) and np.all(t[:, 2] <= g[:, 2] + 1)
    assert (g[:, 1] - t[:, 1]).mean() > 3 and (g[:, 2] - t[:, 2]).mean() > (
        g[:, 1] - t[:, 1]
    ).mean()


@pytest.mark.parametrize("method", [name for name, _ in SHADOWED])
def test_phong_lights_the_side_facing_the_light(make_renderer, method):
    z, y, x = np.mgrid[0:48, 0:48, 0:48].astype(np.float32)
    ball = np.clip(1.0 - np.sqrt((x - 23.5) ** 2 + (y - 23.5) ** 2 + (z - 23.5) ** 2) / 16, 0, 1)
    vol = Volume(ball, window=(0.0, 1.0))
    tf = TransferFunction(
        color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 0), (0.05, 0.0), (0.1, 1.0), (1, 1))
    )
    light = DirectionalLight(direction=(-1.0, 0.0, -0.3), ambient=0.1, space="world")
    r = make_renderer((48, 48))
    img = r.render(
        vol,
        tf=tf,
        camera=TOP,
        light=light,
        method=method,
        slices=96,
        shadows=False,
        background=(0, 0, 0),
        illumination=Illumination(shading="phong", specular=0.0),
    )[..., 0]
    flat = r.render(
        vol,
        tf=tf,
        camera=TOP,
        light=light,
        method=method,
        slices=96,
        shadows=False,
        background=(0, 0, 0),
    )[..., 0]
    # light travels towards -x: it comes from +x; the +x side is lit, the -x side is not
    right, left = img[20:28, 34:40].astype(float).mean(), img[20:28, 8:14].astype(float).mean()
    assert right > left + 60
    # without local shading both sides look the same
    assert abs(float(flat[20:28, 34:40].mean()) - float(flat[20:28, 8:14].mean())) < 3


def test_translucent_mspp_and_fused_stay_close_to_half_angle(make_renderer):
    r = make_renderer((96, 80))
    kw = dict(tf=SYN_TF, slices=96, light_size=96, illumination=Illumination(translucency=0.5))
    ref = r.render(_synthetic(), method="half-angle", **kw)
    for method, n in (("mspp", 2), ("mspp", 6), ("mspp-fused", 16)):
        img = r.render(_synthetic(), method=method, slices_per_pass=n, **kw)
        assert psnr(ref, img) > 40, (method, n)
