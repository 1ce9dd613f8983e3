"""The defaults that follow the data, the method and the image (issue 13, items 2 and 4): the
``"auto"`` slice count (about one slice per voxel crossed along the slicing direction, times
``quality``), each method's own slices per pass, the light buffer from the image's larger side;
and that the CLI, the API and the viewer's preview frames all take them."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mspp
from mspp.gpu.specs import Capabilities
from mspp.methods import METHODS
from mspp.planner import AUTO_SLICES_MIN, auto_slices, plan_frame, volume_info
from mspp.scene import LIGHT_SIZE_AUTO
from mspp.settings import specs

CAPS = Capabilities()  # no context: the GL 4.3 minimums, 8 colour attachments
TF = mspp.TransferFunction.preset("grayscale")


def _volume(shape=(40, 48, 64), spacing=(1.0, 1.0, 1.0)) -> mspp.Volume:
    return mspp.Volume(np.ones(shape, np.float32), spacing=spacing)


def _plan(volume, size=(64, 48), **settings) -> mspp.FramePlan:
    kw = {k: settings.pop(k) for k in ("camera", "light") if k in settings}
    return plan_frame(volume_info(volume), mspp.RenderSettings(**settings), size, CAPS, tf=TF, **kw)


def test_the_defaults_are_auto_and_the_fused_method():
    s = mspp.RenderSettings()
    assert (s.method, s.slices, s.slices_per_pass, s.light_size, s.quality) == (
        "mspp-fused",
        "auto",
        "auto",
        "auto",
        1.0,
    )
    assert METHODS["mspp-fused"].default_slices_per_pass == 16
    assert METHODS["mspp"].default_slices_per_pass == 4  # the paper's Table 2 case


def test_auto_slices_closed_forms():
    cube = np.ones(3)
    assert auto_slices([1, 0, 0], cube, (64, 64, 64)) == 64  # one per voxel along an axis
    assert auto_slices([0, 0, -1], cube, (64, 64, 200)) == 200
    diagonal = np.ones(3) / math.sqrt(3)
    assert auto_slices(diagonal, cube, (64, 64, 64)) == math.ceil(64 * math.sqrt(3))
    # anisotropic voxels (z twice as thick, the box half as deep): along z, one per voxel
    ext = np.array([1.0, 1.0, 0.5])
    assert auto_slices([0, 0, 1], ext, (128, 128, 32)) == 32
    assert auto_slices([1, 0, 0], ext, (128, 128, 32)) == 128
    # quality scales it; a thin volume still gets AUTO_SLICES_MIN
    assert auto_slices([1, 0, 0], cube, (64, 64, 64), quality=2.0) == 128
    assert auto_slices([1, 0, 0], cube, (64, 64, 64), quality=0.5) == 32
    assert auto_slices([1, 0, 0], cube, (4, 4, 4)) == AUTO_SLICES_MIN
    assert auto_slices([1, 0, 0], cube, (8192, 4, 4), quality=4.0) == 8192


@pytest.mark.parametrize("name", list(METHODS))
def test_a_plan_slices_the_volume_along_each_methods_normal(name):
    vol = _volume()
    m = METHODS[name]
    camera = mspp.Camera(azimuth=35, elevation=25)
    light = mspp.DirectionalLight()
    p = _plan(vol, method=name, camera=camera, light=light)
    wv, wl = camera.view_direction(), light.world_direction(camera)
    expected = auto_slices(m.normal(wv, wl, vol.extents), vol.extents, vol.dims)
    assert p.frame.stack.count == p.meta["slices"] == expected
    assert np.allclose(p.frame.stack.normal, m.normal(wv, wl, vol.extents)) or name in (
        "view-aligned",
        "mip",
    )
    # between the shortest and the longest voxel path through the box, 64 .. sqrt(3) * 64
    assert 64 <= expected <= math.ceil(64 * math.sqrt(3))
    assert _plan(vol, method=name, slices=77).frame.stack.count == 77  # a number overrides


@pytest.mark.parametrize("name", list(METHODS))
def test_each_method_has_its_own_default_n(name):
    m = METHODS[name]
    p = _plan(_volume(), method=name)
    expected = m.default_n(CAPS.max_color_attachments) if m.multi_slice else 1
    assert p.frame.n == expected
    assert expected == (m.default_slices_per_pass if m.multi_slice else 1)
    if m.multi_slice:
        assert _plan(_volume(), method=name, slices_per_pass=3).frame.n == 3
    # a GPU with fewer colour attachments caps MSPP's default, not fused MSPP's
    few = Capabilities(max_color_attachments=2)
    n = plan_frame(volume_info(_volume()), mspp.RenderSettings(method=name), (8, 8), few, tf=TF)
    assert n.frame.n == (
        min(m.default_slices_per_pass, m.max_slices_per_pass(2)) if m.multi_slice else 1
    )


@pytest.mark.parametrize(
    "size,expected", [((64, 48), 128), ((300, 200), 300), ((200, 700), 700), ((4096, 64), 1024)]
)
def test_the_light_buffer_follows_the_image(size, expected):
    assert LIGHT_SIZE_AUTO == (128, 1024)
    p = _plan(_volume(), size=size)
    assert p.frame.light_size == expected
    assert p.textures["light.A0"].size == (expected, expected)
    assert _plan(_volume(), size=size, light_size=96).frame.light_size == 96  # overridden


def test_auto_is_the_only_word_a_number_setting_takes():
    for name in ("slices", "slices_per_pass", "light_size"):
        spec = specs(mspp.RenderSettings)[name]
        assert spec.auto and spec.check("auto") == "auto"
        with pytest.raises(mspp.InputError, match="or auto"):
            spec.check("many")
    with pytest.raises(mspp.InputError, match="quality must lie in"):
        mspp.RenderSettings(quality=0.0)


def test_the_renderer_and_render_take_auto(make_renderer):
    vol = _volume((24, 24, 24))
    r = make_renderer((40, 40))
    img = r.render(vol, slices="auto", light_size="auto", slices_per_pass="auto")
    assert img.shape == (40, 40, 4)
    st = r.stats
    m = METHODS["mspp-fused"]
    cam, light = mspp.Camera(), mspp.DirectionalLight()
    h = m.normal(cam.view_direction(), light.world_direction(cam), vol.extents)
    assert (st.method, st.slices_per_pass, st.light_size) == ("mspp-fused", 16, 128)
    assert st.slices == auto_slices(h, vol.extents, vol.dims)
    r.render(vol, quality=2.0)
    assert r.stats.slices == auto_slices(h, vol.extents, vol.dims, quality=2.0)
    assert np.array_equal(r.render(vol), img)  # the defaults are these


def test_the_viewers_preview_divides_the_quality_and_the_light_buffer():
    from mspp.viewer.state import ViewerState

    vol = _volume((24, 64, 64))
    st = ViewerState(
        frames=[vol],
        tf=TF,
        camera=mspp.Camera(),
        light=mspp.DirectionalLight(),
        illumination=mspp.Illumination(),
        settings=mspp.RenderSettings(),
    )
    still, preview = st.render_kwargs(False, (600, 400)), st.render_kwargs(True, (600, 400))
    assert (still["slices"], still["quality"], still["light_size"]) == ("auto", 1.0, "auto")
    assert (preview["slices"], preview["quality"], preview["light_size"]) == ("auto", 0.25, 150)
    full = _plan(vol, slices=still["slices"], quality=still["quality"])
    quick = _plan(vol, slices=preview["slices"], quality=preview["quality"])
    assert quick.frame.stack.count == max(AUTO_SLICES_MIN, math.ceil(full.meta["slices"] / 4))
