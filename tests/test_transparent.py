"""Transparent output (``RenderSettings.transparent``, ``--transparent``): alpha is the volume's
opacity, computed in closed form for a constant slab; the straight colour composited over the
background in linear light is the opaque image, for every method; opaque surfaces are opaque."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import mspp
from mspp import DirectionalLight, Volume
from mspp.cli import main
from mspp.methods import METHODS
from mspp.scene import linear_to_srgb, srgb_to_linear

from .test_render import SYN_TF, _synthetic, fit_ortho, flat_tf

BG = (0.2, 0.3, 0.45)


def over_background(image: np.ndarray, background) -> np.ndarray:
    """An RGBA image (straight sRGB colour) composited over ``background`` in linear light,
    as 8-bit sRGB."""
    a = image[..., 3:4] / 255.0
    lin = srgb_to_linear(image[..., :3] / 255.0) * a + (1 - a) * srgb_to_linear(background)
    return np.round(linear_to_srgb(lin) * 255).astype(int)


@pytest.mark.parametrize("method", list(METHODS))
def test_transparent_over_the_background_is_the_opaque_image(make_renderer, method):
    r = make_renderer((56, 48))
    kw = dict(tf=SYN_TF, method=method, slices=48, light_size=48, background=BG)
    vol = _synthetic()
    opaque = r.render(vol, **kw)
    clear = r.render(vol, transparent=True, **kw)
    assert np.all(opaque[..., 3] == 255)
    a = clear[..., 3]
    assert a.min() == 0 and a.max() > 150  # the corners are empty, the ball nearly opaque
    # 8-bit straight colour scaled by alpha: within 2/255 of the opaque image
    assert np.abs(over_background(clear, BG) - opaque[..., :3]).max() <= 2
    empty = a == 0  # the background colour there, as in the opaque image
    assert np.abs(clear[empty][:, :3].astype(int) - opaque[empty][:, :3]).max() <= 1


@pytest.mark.parametrize("method", ["view-aligned", "half-angle", "mspp", "mspp-fused"])
@pytest.mark.parametrize("alpha0", [0.02, 0.1])
def test_slab_alpha_closed_form(make_renderer, method, alpha0):
    """A constant cube seen along z: each ray crosses 16 reference steps, so alpha is
    ``1 - (1 - alpha0)^16`` whatever the slices and the light."""
    vol = Volume(np.ones((16, 16, 16), np.float32))
    r = make_renderer((32, 32))
    img = r.render(
        vol,
        tf=flat_tf((0.9, 0.6, 0.3), alpha0),
        camera=fit_ortho(vol.extents, 0.5, azimuth=0, elevation=0),
        light=DirectionalLight(direction=(0, 0, -1)),
        method=method,
        slices=40,
        transparent=True,
    )
    expected = 255 * (1 - (1 - alpha0) ** 16)
    assert np.abs(img[8:24, 8:24, 3].astype(float) - expected).max() <= 1


def test_mip_alpha_is_the_transfer_opacity_of_the_maximum(make_renderer):
    vol = Volume(np.full((16, 16, 16), 0.5, np.float32))
    r = make_renderer((32, 32))
    tf = mspp.TransferFunction(color=((0, 1, 1, 1), (1, 1, 1, 1)), opacity=((0, 0), (1, 1)))
    img = r.render(
        vol,
        tf=tf,
        window=(0, 1),
        camera=fit_ortho(vol.extents, 0.5, azimuth=0, elevation=0),
        method="mip",
        slices=32,
        transparent=True,
    )
    # the function's largest opacity is 1 already: alpha is the opacity at s = 0.5
    assert np.abs(img[8:24, 8:24, 3].astype(int) - 128).max() <= 1


def test_the_ground_is_opaque(make_renderer):
    r = make_renderer((48, 40))
    kw = dict(tf=SYN_TF, slices=32, light_size=48, background=BG, transparent=True)
    alone = r.render(_synthetic(), **kw)[..., 3]
    grounded = r.render(_synthetic(), ground=True, **kw)[..., 3]
    assert (grounded == 255).sum() > (alone == 255).sum() + 100


def test_render_transparent_png(tmp_path, gl):
    src = tmp_path / "vol.npy"
    np.save(src, _synthetic().data)
    out = tmp_path / "clear.png"
    args = ["render", str(src), "-o", str(out), "--size", "40x32", "--slices", "24"]
    assert main([*args, "--transparent", "--background", "0,0,0"]) == 0
    img = np.asarray(Image.open(out))
    assert img.shape == (32, 40, 4) and img[0, 0, 3] == 0 and img[..., 3].max() > 100
    assert main([*args]) == 0
    assert np.all(np.asarray(Image.open(out))[..., 3] == 255)
