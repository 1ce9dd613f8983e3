"""Paper figures: PSNR, the attenuation inset, the half-angle / MSPP comparison."""

from __future__ import annotations

import numpy as np
import pytest

from mspp.figures import compare, difference_image, inset, psnr

from .test_render import SYN_TF, _synthetic


def test_psnr_closed_form():
    a = np.zeros((4, 4, 4), np.uint8)
    b = a.copy()
    assert psnr(a, b) == float("inf")
    b[..., :3] = 5  # every RGB channel off by 5: MSE 25
    assert psnr(a, b) == pytest.approx(10 * np.log10(255**2 / 25))


def test_inset_sits_bottom_left_and_difference_gain():
    img = np.zeros((100, 120, 4), np.uint8)
    out = inset(img, np.full((16, 16), 0.5, np.float32), fraction=0.25)
    grey = out[..., 0]
    assert grey[90, 10] == 128 and grey[10, 10] == 0 and grey[90, 110] == 0
    a = np.zeros((2, 2, 4), np.uint8)
    b = a.copy()
    b[0, 0, 1] = 3
    d = difference_image(a, b, gain=10)
    assert d[0, 0, 0] == 30 and d[1, 1, 0] == 0 and np.all(d[..., 3] == 255)


def test_compare_figure(make_renderer):
    r = make_renderer((48, 40))
    fig, scores = compare(
        r, _synthetic(), slices_per_pass=(2, 5), tf=SYN_TF, slices=48, light_size=48
    )
    assert fig.shape == (80, 3 * 48, 4)
    assert set(scores) == {2, 5} and all(s > 45 for s in scores.values())
    assert r.light_buffer().shape == (48, 48)
    r.render(_synthetic(), tf=SYN_TF, slices=16, shadows=False)
    assert r.light_buffer() is None


def test_compare_with_the_light_volume_keeps_the_exact_reference(make_renderer):
    """With the light volume on, only the compared method takes it: the reference is the
    half-angle image with its own shadows, so the PSNR measures the light volume."""
    from mspp import RenderSettings

    kw = dict(tf=SYN_TF, slices=48, light_size=48, light_volume_divisor=1)
    r = make_renderer((48, 40))
    exact = r.render(_synthetic(), method="half-angle", **kw)
    approx = r.render(_synthetic(), method="half-angle", light_volume=True, **kw)
    lv = r.render(_synthetic(), method="mspp", slices_per_pass=4, light_volume=True, **kw)
    assert r.stats.light_volume_bytes > 0 and psnr(exact, lv) != psnr(approx, lv)
    on_settings = make_renderer((48, 40), settings=RenderSettings(light_volume=True))
    for renderer, on in ((r, dict(light_volume=True)), (on_settings, {})):
        _, scores = compare(renderer, _synthetic(), slices_per_pass=(4,), **kw, **on)
        assert scores[4] == pytest.approx(psnr(exact, lv))
